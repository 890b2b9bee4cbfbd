//! The bench-link wire format (docs/PROTOCOL.md): pure encode/decode, no I/O, so the decoder
//! can be fuzzed. Every frame is an 8-byte header and a payload, all little-endian:
//!
//! | offset | size | field                                   |
//! |--------|------|-----------------------------------------|
//! | 0      | 2    | magic `HB` (0x48 0x42)                  |
//! | 2      | 1    | protocol version ([`PROTOCOL_VERSION`]) |
//! | 3      | 1    | message type                            |
//! | 4      | 4    | payload length, u32, <= [`MAX_PAYLOAD`] |
//! | 8      | n    | payload                                 |

use std::fmt;

/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u8 = 1;
/// Frame magic.
pub const MAGIC: [u8; 2] = *b"HB";
/// Header length in bytes.
pub const HEADER_LEN: usize = 8;
/// Largest payload accepted, in bytes (1 MiB).
pub const MAX_PAYLOAD: usize = 1 << 20;
/// Values per set point in a trajectory chunk: pose, velocity, acceleration (6 each).
pub const SETPOINT_VALUES: usize = 18;
/// Most set points or samples in one chunk.
pub const MAX_CHUNK: usize = 4096;
/// Most channels a bench may declare.
pub const MAX_CHANNELS: usize = 64;

/// Status and error codes (the `code` of STATUS, ABORT and ERROR frames).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Code {
    /// Nothing wrong.
    Ok = 0,
    /// The peer speaks another protocol version.
    VersionMismatch = 1,
    /// A frame could not be decoded.
    MalformedFrame = 2,
    /// A valid frame that is not allowed in the current state.
    UnexpectedMessage = 3,
    /// The LOAD frame's setup was refused.
    BadSetup = 4,
    /// The trajectory leaves the bench's limits.
    LimitViolation = 5,
    /// The set-point buffer ran empty while running (the host did not keep up).
    Underrun = 10,
    /// No frame from the peer within the heartbeat timeout.
    HeartbeatTimeout = 11,
    /// Response amplitude over its abort limit.
    AbortAmplitude = 20,
    /// Leg tracking error over its abort limit.
    AbortTracking = 21,
    /// Actuator reading (pressure or current) out of its band.
    AbortActuator = 22,
    /// The host asked for an abort.
    AbortRequested = 23,
    /// The host asked for a stop.
    StopRequested = 24,
    /// Emergency stop.
    EmergencyStop = 25,
    /// The controller's own control loop failed.
    ControllerFault = 30,
    /// Any code this build does not know.
    Unknown = 0xFFFF,
}

impl Code {
    /// The code of a number.
    pub fn from_u16(v: u16) -> Code {
        use Code::*;
        match v {
            0 => Ok,
            1 => VersionMismatch,
            2 => MalformedFrame,
            3 => UnexpectedMessage,
            4 => BadSetup,
            5 => LimitViolation,
            10 => Underrun,
            11 => HeartbeatTimeout,
            20 => AbortAmplitude,
            21 => AbortTracking,
            22 => AbortActuator,
            23 => AbortRequested,
            24 => StopRequested,
            25 => EmergencyStop,
            30 => ControllerFault,
            _ => Unknown,
        }
    }
}

/// Controller states reported in STATUS frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum State {
    /// Connected, nothing loaded.
    Idle = 0,
    /// A trajectory is loaded (set points may be buffered), not started.
    Loaded = 1,
    /// Following the trajectory.
    Running = 2,
    /// Ramping down to neutral after a stop, abort or e-stop.
    Ramping = 3,
    /// The trajectory ran to its end.
    Done = 4,
    /// Ended early (see the code); at neutral.
    Aborted = 5,
    /// At neutral with the actuators held safe (after a link loss or an e-stop).
    Safe = 6,
}

impl State {
    fn from_u8(v: u8) -> Option<State> {
        Some(match v {
            0 => State::Idle,
            1 => State::Loaded,
            2 => State::Running,
            3 => State::Ramping,
            4 => State::Done,
            5 => State::Aborted,
            6 => State::Safe,
            _ => return None,
        })
    }
}

/// One channel a bench streams.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Name (`leg_1`, `pressure_1`, `x`, ...).
    pub name: String,
    /// Unit (`m`, `Pa`, `A`, `rad`).
    pub unit: String,
}

/// What the controller declares in its handshake.
#[derive(Debug, Clone, PartialEq)]
pub struct Welcome {
    /// Bench identity (serial or name).
    pub bench_id: String,
    /// Bench model (`pneumatic`, `electric`).
    pub model: String,
    /// Geometry as JSON (the `Geometry` document of the job spec).
    pub geometry_json: String,
    /// Shortest leg, m.
    pub min_leg_m: f64,
    /// Longest leg, m.
    pub max_leg_m: f64,
    /// Leg speed limit, m/s.
    pub max_leg_velocity_m_s: f64,
    /// Leg acceleration limit, m/s^2.
    pub max_leg_acceleration_m_s2: f64,
    /// Lowest allowed actuator reading (gauge Pa or A).
    pub actuator_min: f64,
    /// Highest allowed actuator reading.
    pub actuator_max: f64,
    /// Control and sample rate, Hz.
    pub sample_rate_hz: f64,
    /// Set points the host may send ahead of the controller's consumption.
    pub window: u32,
    /// The controller's heartbeat timeout, ms.
    pub heartbeat_timeout_ms: u32,
    /// Streamed channels, in sample order.
    pub channels: Vec<ChannelInfo>,
}

/// Abort limits the host sends with a trajectory (the controller applies them in its loop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AbortLimits {
    /// Largest measured translation from neutral, m.
    pub amplitude_m: f64,
    /// Largest leg tracking error (commanded minus measured), m.
    pub tracking_error_m: f64,
    /// Lowest allowed actuator reading.
    pub actuator_min: f64,
    /// Highest allowed actuator reading.
    pub actuator_max: f64,
    /// Duration of the abort ramp to neutral, s.
    pub ramp_s: f64,
}

/// A trajectory announcement.
#[derive(Debug, Clone, PartialEq)]
pub struct Load {
    /// The host's job id.
    pub job_id: u64,
    /// Set points in the whole trajectory.
    pub total: u32,
    /// Their rate, Hz (must equal the controller's).
    pub sample_rate_hz: f64,
    /// Abort limits.
    pub limits: AbortLimits,
    /// Setup of a virtual bench (JSON: bench, payload, noise, seed); a hardware controller ignores it.
    pub setup_json: String,
}

/// A block of set points (18 values each).
#[derive(Debug, Clone, PartialEq)]
pub struct Chunk {
    /// Index of the first set point.
    pub first: u32,
    /// `count * 18` values.
    pub values: Vec<f64>,
}

/// A block of measured samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Samples {
    /// Index of the first sample.
    pub first: u32,
    /// Channels per sample.
    pub channels: u16,
    /// Controller time of each sample, µs since the start.
    pub timestamps_us: Vec<u64>,
    /// `timestamps.len() * channels` values.
    pub values: Vec<f64>,
}

/// Every message.
#[derive(Debug, Clone, PartialEq)]
pub enum Frame {
    /// Host -> controller: opens the session.
    Hello {
        /// Host name and software.
        client: String,
    },
    /// Controller -> host: the handshake.
    Welcome(Welcome),
    /// Host -> controller: a trajectory follows.
    Load(Load),
    /// Host -> controller: set points.
    Chunk(Chunk),
    /// Controller -> host: flow control. The host may send set points up to `next + window - 1`.
    Credit {
        /// Next set point the controller will use.
        next: u32,
        /// Window, in set points.
        window: u32,
    },
    /// Host -> controller: start following.
    Start,
    /// Host -> controller: stop (ramp to neutral).
    Stop,
    /// Host -> controller: abort (ramp to neutral) with a reason.
    Abort {
        /// Why.
        code: Code,
    },
    /// Host -> controller: emergency stop (fast ramp, then safe).
    EStop,
    /// Controller -> host: measured samples.
    Samples(Samples),
    /// Both ways: alive.
    Heartbeat {
        /// Counter.
        seq: u32,
        /// Sender's monotonic time, µs.
        time_us: u64,
    },
    /// Controller -> host: state change.
    Status {
        /// New state.
        state: State,
        /// Why (for Aborted/Safe).
        code: Code,
        /// Samples taken so far.
        samples: u32,
        /// Human-readable detail.
        message: String,
    },
    /// Either way: an error; the sender closes after it.
    Error {
        /// Code.
        code: Code,
        /// Detail.
        message: String,
    },
}

mod ty {
    pub const HELLO: u8 = 0x01;
    pub const WELCOME: u8 = 0x02;
    pub const LOAD: u8 = 0x10;
    pub const CHUNK: u8 = 0x11;
    pub const CREDIT: u8 = 0x12;
    pub const START: u8 = 0x20;
    pub const STOP: u8 = 0x21;
    pub const ABORT: u8 = 0x22;
    pub const ESTOP: u8 = 0x23;
    pub const SAMPLES: u8 = 0x30;
    pub const HEARTBEAT: u8 = 0x40;
    pub const STATUS: u8 = 0x50;
    pub const ERROR: u8 = 0x7F;
}

/// Why a frame could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// The first two bytes are not `HB`.
    #[error("bad magic {0:02x?}")]
    BadMagic([u8; 2]),
    /// Another protocol version.
    #[error("protocol version {got}, this side speaks {PROTOCOL_VERSION}")]
    Version {
        /// The version in the header.
        got: u8,
    },
    /// The length field is over [`MAX_PAYLOAD`].
    #[error("payload length {0} over the maximum {MAX_PAYLOAD}")]
    TooLong(u32),
    /// Unknown message type.
    #[error("unknown message type 0x{0:02x}")]
    UnknownType(u8),
    /// The payload does not match its message's layout.
    #[error("message 0x{ty:02x}: {what}")]
    Payload {
        /// Message type.
        ty: u8,
        /// What is wrong.
        what: String,
    },
}

impl FrameError {
    /// The code to report to the peer.
    pub fn code(&self) -> Code {
        match self {
            FrameError::Version { .. } => Code::VersionMismatch,
            _ => Code::MalformedFrame,
        }
    }
}

struct W(Vec<u8>);

impl W {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        let b = &s.as_bytes()[..s.len().min(u16::MAX as usize)];
        self.u16(b.len() as u16);
        self.0.extend_from_slice(b);
    }
    /// Long strings (JSON): u32 length.
    fn text(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
}

struct R<'a> {
    b: &'a [u8],
    ty: u8,
}

impl<'a> R<'a> {
    fn err(&self, what: impl Into<String>) -> FrameError {
        FrameError::Payload { ty: self.ty, what: what.into() }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], FrameError> {
        if self.b.len() < n {
            return Err(self.err(format!("truncated: needs {n} more bytes, has {}", self.b.len())));
        }
        let (h, t) = self.b.split_at(n);
        self.b = t;
        Ok(h)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N], FrameError> {
        let s = self.take(N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8, FrameError> {
        Ok(self.take(1)?[0])
    }
    fn u16(&mut self) -> Result<u16, FrameError> {
        Ok(u16::from_le_bytes(self.arr()?))
    }
    fn u32(&mut self) -> Result<u32, FrameError> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    fn u64(&mut self) -> Result<u64, FrameError> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    fn f64(&mut self) -> Result<f64, FrameError> {
        Ok(f64::from_le_bytes(self.arr()?))
    }
    fn bytes_str(&mut self, n: usize) -> Result<String, FrameError> {
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.err("string is not UTF-8"))
    }
    fn str(&mut self) -> Result<String, FrameError> {
        let n = self.u16()? as usize;
        self.bytes_str(n)
    }
    fn text(&mut self) -> Result<String, FrameError> {
        let n = self.u32()? as usize;
        self.bytes_str(n)
    }
    fn finite(&mut self, what: &str) -> Result<f64, FrameError> {
        let v = self.f64()?;
        if v.is_finite() { Ok(v) } else { Err(self.err(format!("{what} is not finite"))) }
    }
    fn count(&mut self, max: usize, what: &str) -> Result<usize, FrameError> {
        let n = self.u16()? as usize;
        if n > max {
            return Err(self.err(format!("{what} {n} over the maximum {max}")));
        }
        Ok(n)
    }
    fn end(&self) -> Result<(), FrameError> {
        if self.b.is_empty() { Ok(()) } else { Err(self.err(format!("{} trailing bytes", self.b.len()))) }
    }
}

impl Frame {
    fn type_byte(&self) -> u8 {
        match self {
            Frame::Hello { .. } => ty::HELLO,
            Frame::Welcome(_) => ty::WELCOME,
            Frame::Load(_) => ty::LOAD,
            Frame::Chunk(_) => ty::CHUNK,
            Frame::Credit { .. } => ty::CREDIT,
            Frame::Start => ty::START,
            Frame::Stop => ty::STOP,
            Frame::Abort { .. } => ty::ABORT,
            Frame::EStop => ty::ESTOP,
            Frame::Samples(_) => ty::SAMPLES,
            Frame::Heartbeat { .. } => ty::HEARTBEAT,
            Frame::Status { .. } => ty::STATUS,
            Frame::Error { .. } => ty::ERROR,
        }
    }

    /// The message's name, for logs.
    pub fn name(&self) -> &'static str {
        match self {
            Frame::Hello { .. } => "HELLO",
            Frame::Welcome(_) => "WELCOME",
            Frame::Load(_) => "LOAD",
            Frame::Chunk(_) => "CHUNK",
            Frame::Credit { .. } => "CREDIT",
            Frame::Start => "START",
            Frame::Stop => "STOP",
            Frame::Abort { .. } => "ABORT",
            Frame::EStop => "ESTOP",
            Frame::Samples(_) => "SAMPLES",
            Frame::Heartbeat { .. } => "HEARTBEAT",
            Frame::Status { .. } => "STATUS",
            Frame::Error { .. } => "ERROR",
        }
    }

    /// Encodes with this build's protocol version.
    pub fn encode(&self) -> Vec<u8> {
        self.encode_version(PROTOCOL_VERSION)
    }

    /// Encodes with a given version in the header (tests of version handling).
    pub fn encode_version(&self, version: u8) -> Vec<u8> {
        let mut w = W(Vec::with_capacity(64));
        w.0.extend_from_slice(&MAGIC);
        w.u8(version);
        w.u8(self.type_byte());
        w.u32(0);
        match self {
            Frame::Hello { client } => w.str(client),
            Frame::Welcome(h) => {
                w.str(&h.bench_id);
                w.str(&h.model);
                w.text(&h.geometry_json);
                for v in [
                    h.min_leg_m,
                    h.max_leg_m,
                    h.max_leg_velocity_m_s,
                    h.max_leg_acceleration_m_s2,
                    h.actuator_min,
                    h.actuator_max,
                    h.sample_rate_hz,
                ] {
                    w.f64(v);
                }
                w.u32(h.window);
                w.u32(h.heartbeat_timeout_ms);
                w.u16(h.channels.len() as u16);
                for c in &h.channels {
                    w.str(&c.name);
                    w.str(&c.unit);
                }
            }
            Frame::Load(l) => {
                w.u64(l.job_id);
                w.u32(l.total);
                w.f64(l.sample_rate_hz);
                let a = &l.limits;
                for v in [a.amplitude_m, a.tracking_error_m, a.actuator_min, a.actuator_max, a.ramp_s] {
                    w.f64(v);
                }
                w.text(&l.setup_json);
            }
            Frame::Chunk(c) => {
                w.u32(c.first);
                w.u16((c.values.len() / SETPOINT_VALUES) as u16);
                for v in &c.values {
                    w.f64(*v);
                }
            }
            Frame::Credit { next, window } => {
                w.u32(*next);
                w.u32(*window);
            }
            Frame::Start | Frame::Stop | Frame::EStop => {}
            Frame::Abort { code } => w.u16(*code as u16),
            Frame::Samples(s) => {
                w.u32(s.first);
                w.u16(s.timestamps_us.len() as u16);
                w.u16(s.channels);
                for (k, t) in s.timestamps_us.iter().enumerate() {
                    w.u64(*t);
                    let c = s.channels as usize;
                    for v in &s.values[k * c..(k + 1) * c] {
                        w.f64(*v);
                    }
                }
            }
            Frame::Heartbeat { seq, time_us } => {
                w.u32(*seq);
                w.u64(*time_us);
            }
            Frame::Status { state, code, samples, message } => {
                w.u8(*state as u8);
                w.u16(*code as u16);
                w.u32(*samples);
                w.str(message);
            }
            Frame::Error { code, message } => {
                w.u16(*code as u16);
                w.str(message);
            }
        }
        let len = (w.0.len() - HEADER_LEN) as u32;
        w.0[4..8].copy_from_slice(&len.to_le_bytes());
        w.0
    }
}

/// Decodes one frame from the front of `buf`. `Ok(None)` when more bytes are needed;
/// otherwise the frame and the bytes it took. Never panics, whatever the input.
///
/// # Errors
/// A bad header (magic, version, length) or a payload that does not match its type.
pub fn decode(buf: &[u8]) -> Result<Option<(Frame, usize)>, FrameError> {
    if buf.len() >= 2 && buf[..2] != MAGIC {
        return Err(FrameError::BadMagic([buf[0], buf[1]]));
    }
    if buf.len() < HEADER_LEN {
        return Ok(None);
    }
    if buf[2] != PROTOCOL_VERSION {
        return Err(FrameError::Version { got: buf[2] });
    }
    let t = buf[3];
    let len = u32::from_le_bytes([buf[4], buf[5], buf[6], buf[7]]);
    if len as usize > MAX_PAYLOAD {
        return Err(FrameError::TooLong(len));
    }
    let total = HEADER_LEN + len as usize;
    if buf.len() < total {
        return Ok(None);
    }
    let frame = decode_payload(t, &buf[HEADER_LEN..total])?;
    Ok(Some((frame, total)))
}

fn decode_payload(t: u8, payload: &[u8]) -> Result<Frame, FrameError> {
    let mut r = R { b: payload, ty: t };
    let f = match t {
        ty::HELLO => Frame::Hello { client: r.str()? },
        ty::WELCOME => {
            let bench_id = r.str()?;
            let model = r.str()?;
            let geometry_json = r.text()?;
            let min_leg_m = r.finite("min_leg_m")?;
            let max_leg_m = r.finite("max_leg_m")?;
            let max_leg_velocity_m_s = r.finite("max_leg_velocity_m_s")?;
            let max_leg_acceleration_m_s2 = r.finite("max_leg_acceleration_m_s2")?;
            let actuator_min = r.finite("actuator_min")?;
            let actuator_max = r.finite("actuator_max")?;
            let sample_rate_hz = r.finite("sample_rate_hz")?;
            if sample_rate_hz <= 0.0 {
                return Err(r.err("sample_rate_hz must be positive"));
            }
            let window = r.u32()?;
            let heartbeat_timeout_ms = r.u32()?;
            let n = r.count(MAX_CHANNELS, "channel count")?;
            let mut channels = Vec::with_capacity(n);
            for _ in 0..n {
                channels.push(ChannelInfo { name: r.str()?, unit: r.str()? });
            }
            Frame::Welcome(Welcome {
                bench_id,
                model,
                geometry_json,
                min_leg_m,
                max_leg_m,
                max_leg_velocity_m_s,
                max_leg_acceleration_m_s2,
                actuator_min,
                actuator_max,
                sample_rate_hz,
                window,
                heartbeat_timeout_ms,
                channels,
            })
        }
        ty::LOAD => {
            let job_id = r.u64()?;
            let total = r.u32()?;
            let sample_rate_hz = r.finite("sample_rate_hz")?;
            let limits = AbortLimits {
                amplitude_m: r.finite("amplitude_m")?,
                tracking_error_m: r.finite("tracking_error_m")?,
                actuator_min: r.finite("actuator_min")?,
                actuator_max: r.finite("actuator_max")?,
                ramp_s: r.finite("ramp_s")?,
            };
            Frame::Load(Load { job_id, total, sample_rate_hz, limits, setup_json: r.text()? })
        }
        ty::CHUNK => {
            let first = r.u32()?;
            let n = r.count(MAX_CHUNK, "set point count")?;
            let mut values = Vec::with_capacity(n * SETPOINT_VALUES);
            for _ in 0..n * SETPOINT_VALUES {
                values.push(r.finite("set point value")?);
            }
            Frame::Chunk(Chunk { first, values })
        }
        ty::CREDIT => Frame::Credit { next: r.u32()?, window: r.u32()? },
        ty::START => Frame::Start,
        ty::STOP => Frame::Stop,
        ty::ESTOP => Frame::EStop,
        ty::ABORT => Frame::Abort { code: Code::from_u16(r.u16()?) },
        ty::SAMPLES => {
            let first = r.u32()?;
            let n = r.count(MAX_CHUNK, "sample count")?;
            let channels = r.count(MAX_CHANNELS, "channel count")? as u16;
            let mut timestamps_us = Vec::with_capacity(n);
            let mut values = Vec::with_capacity(n * channels as usize);
            for _ in 0..n {
                timestamps_us.push(r.u64()?);
                for _ in 0..channels {
                    values.push(r.f64()?);
                }
            }
            Frame::Samples(Samples { first, channels, timestamps_us, values })
        }
        ty::HEARTBEAT => Frame::Heartbeat { seq: r.u32()?, time_us: r.u64()? },
        ty::STATUS => {
            let s = r.u8()?;
            let state = State::from_u8(s).ok_or_else(|| r.err(format!("unknown state {s}")))?;
            Frame::Status { state, code: Code::from_u16(r.u16()?), samples: r.u32()?, message: r.str()? }
        }
        ty::ERROR => Frame::Error { code: Code::from_u16(r.u16()?), message: r.str()? },
        other => return Err(FrameError::UnknownType(other)),
    };
    r.end()?;
    Ok(f)
}

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self:?} ({})", *self as u16)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn every_frame() -> Vec<Frame> {
        vec![
            Frame::Hello { client: "hexbench 0.1".into() },
            Frame::Welcome(Welcome {
                bench_id: "virtual-1".into(),
                model: "pneumatic".into(),
                geometry_json: "{\"a\":1}".into(),
                min_leg_m: 0.4,
                max_leg_m: 0.5,
                max_leg_velocity_m_s: 0.3,
                max_leg_acceleration_m_s2: 40.0,
                actuator_min: 0.0,
                actuator_max: 6e5,
                sample_rate_hz: 1000.0,
                window: 2000,
                heartbeat_timeout_ms: 500,
                channels: vec![ChannelInfo { name: "leg_1".into(), unit: "m".into() }],
            }),
            Frame::Load(Load {
                job_id: 7,
                total: 2001,
                sample_rate_hz: 1000.0,
                limits: AbortLimits { amplitude_m: 0.02, tracking_error_m: 0.005, actuator_min: 0.0, actuator_max: 6e5, ramp_s: 1.0 },
                setup_json: "{}".into(),
            }),
            Frame::Chunk(Chunk { first: 100, values: (0..36).map(f64::from).collect() }),
            Frame::Credit { next: 5, window: 2000 },
            Frame::Start,
            Frame::Stop,
            Frame::Abort { code: Code::AbortTracking },
            Frame::EStop,
            Frame::Samples(Samples { first: 3, channels: 2, timestamps_us: vec![1, 2], values: vec![0.5, -1.0, f64::NAN, 3.0] }),
            Frame::Heartbeat { seq: 9, time_us: 123_456 },
            Frame::Status { state: State::Aborted, code: Code::HeartbeatTimeout, samples: 42, message: "lost".into() },
            Frame::Error { code: Code::VersionMismatch, message: "v2".into() },
        ]
    }

    fn same(a: &Frame, b: &Frame) -> bool {
        // NaN samples compare by bits.
        match (a, b) {
            (Frame::Samples(x), Frame::Samples(y)) => {
                x.first == y.first
                    && x.channels == y.channels
                    && x.timestamps_us == y.timestamps_us
                    && x.values.iter().map(|v| v.to_bits()).eq(y.values.iter().map(|v| v.to_bits()))
            }
            _ => a == b,
        }
    }

    #[test]
    fn every_frame_type_round_trips() {
        for f in every_frame() {
            let bytes = f.encode();
            let (g, n) = decode(&bytes).unwrap().unwrap();
            assert_eq!(n, bytes.len());
            assert!(same(&f, &g), "{f:?} != {g:?}");
            // Every strict prefix is incomplete, never an error or a wrong frame.
            for k in 0..bytes.len() {
                assert_eq!(decode(&bytes[..k]), Ok(None), "{} prefix {k}", f.name());
            }
        }
    }

    #[test]
    fn bad_headers_are_named() {
        let mut b = Frame::Start.encode();
        b[2] = 2;
        assert_eq!(decode(&b), Err(FrameError::Version { got: 2 }));
        assert_eq!(decode(&Frame::Start.encode_version(9)).unwrap_err().code(), Code::VersionMismatch);
        assert!(matches!(decode(b"GET / HTTP/1.1\r\n"), Err(FrameError::BadMagic(_))));
        let mut b = Frame::Start.encode();
        b[4..8].copy_from_slice(&(MAX_PAYLOAD as u32 + 1).to_le_bytes());
        assert!(matches!(decode(&b), Err(FrameError::TooLong(_))));
        let mut b = Frame::Credit { next: 1, window: 2 }.encode();
        b[4] = 4;
        b.truncate(12);
        assert!(matches!(decode(&b), Err(FrameError::Payload { .. })));
        let mut b = Frame::Start.encode();
        b[3] = 0x66;
        assert_eq!(decode(&b), Err(FrameError::UnknownType(0x66)));
    }

    #[test]
    fn non_finite_set_points_are_refused() {
        let b = Frame::Chunk(Chunk { first: 0, values: vec![f64::INFINITY; SETPOINT_VALUES] }).encode();
        assert!(matches!(decode(&b), Err(FrameError::Payload { .. })));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        /// Arbitrary bytes never panic the decoder; a decoded frame never claims more bytes than given.
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            if let Ok(Some((_, n))) = decode(&bytes) {
                prop_assert!(n <= bytes.len());
            }
        }

        /// A valid header with an arbitrary payload never panics either (reaches every payload decoder).
        #[test]
        fn arbitrary_payloads_never_panic(t in prop::sample::select(vec![0x01u8, 0x02, 0x10, 0x11, 0x12, 0x20, 0x21, 0x22, 0x23, 0x30, 0x40, 0x50, 0x7F]),
                                          payload in proptest::collection::vec(any::<u8>(), 0..400)) {
            let mut b = vec![b'H', b'B', PROTOCOL_VERSION, t];
            b.extend_from_slice(&(payload.len() as u32).to_le_bytes());
            b.extend_from_slice(&payload);
            let _ = decode(&b);
        }

        /// Mutating one byte of a valid frame gives a frame, an error or "need more", never a panic.
        #[test]
        fn mutated_frames_never_panic(k in 0usize..13, pos in any::<prop::sample::Index>(), byte in any::<u8>()) {
            let mut b = every_frame()[k].encode();
            let i = pos.index(b.len());
            b[i] = byte;
            let _ = decode(&b);
        }
    }
}
