//! The bench-link wire format (docs/PROTOCOL.md): encode and decode, no I/O and no
//! allocation, so a controller's firmware and the service use the same codec and the decoder
//! can be fuzzed. Every frame is an 8-byte header and a payload, all little-endian:
//!
//! | offset | size | field                                   |
//! |--------|------|-----------------------------------------|
//! | 0      | 2    | magic `HB` (0x48 0x42)                  |
//! | 2      | 1    | protocol version ([`PROTOCOL_VERSION`]) |
//! | 3      | 1    | message type                            |
//! | 4      | 4    | payload length, u32, <= [`MAX_PAYLOAD`] |
//! | 8      | n    | payload                                 |
//!
//! A [`Frame`] borrows what it carries: strings and values from the caller when it is built
//! to be sent ([`Frame::encode_into`] writes it into the caller's buffer), and from the
//! received bytes when [`decode`] returns it (the decoder checks the whole payload first, so
//! reading a decoded frame's values cannot fail).
//!
//! ```
//! use hexbench_core::frame::{decode, Chunk, Frame, F64s, HEADER_LEN, SETPOINT_VALUES};
//! let setpoints = [0.0; 2 * SETPOINT_VALUES];
//! let frame = Frame::Chunk(Chunk::new(100, &setpoints).unwrap());
//! let mut buf = [0u8; 512];
//! let n = frame.encode_into(&mut buf).unwrap();
//! assert_eq!(n, HEADER_LEN + 6 + 8 * setpoints.len());
//! let (back, used) = decode(&buf[..n]).unwrap().unwrap();
//! assert_eq!((back, used), (frame, n));
//! ```

use core::fmt;

use crate::layout::ChannelSpec;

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
/// Where a set point's pose (x .. yaw, m and rad) sits in its [`SETPOINT_VALUES`] values.
pub const SETPOINT_POSE: core::ops::Range<usize> = 0..6;
/// Where its velocity (m/s, rad/s) sits.
pub const SETPOINT_VELOCITY: core::ops::Range<usize> = 6..12;
/// Where its acceleration (m/s^2, rad/s^2) sits.
pub const SETPOINT_ACCELERATION: core::ops::Range<usize> = 12..18;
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

impl fmt::Display for Code {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{self:?} ({})", *self as u16)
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
    /// The state of a number, `None` for one this build does not know.
    pub fn from_u8(v: u8) -> Option<State> {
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

/// One channel a bench declares: its name and unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelName<'a> {
    /// Name (`leg_1`, `pressure_1`, `x`, ...).
    pub name: &'a str,
    /// Unit (`m`, `Pa`, `A`, `rad`).
    pub unit: &'a str,
}

/// The channel list of a WELCOME frame.
#[derive(Clone, Copy)]
pub enum Channels<'a> {
    /// A bench's declared layout ([`crate::layout`]), as a controller sends it.
    Layout(&'a [ChannelSpec]),
    /// Names and units from the caller.
    Names(&'a [ChannelName<'a>]),
    /// As received: `count` channels of `str` name, `str` unit, checked by [`decode`].
    Wire {
        /// Channels.
        count: u16,
        /// Their bytes.
        bytes: &'a [u8],
    },
}

impl<'a> Channels<'a> {
    /// Channels in the list.
    pub fn len(&self) -> usize {
        match self {
            Channels::Layout(s) => s.len(),
            Channels::Names(s) => s.len(),
            Channels::Wire { count, .. } => *count as usize,
        }
    }

    /// Whether the list is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The channels in sample order.
    pub fn iter(&self) -> impl Iterator<Item = ChannelName<'a>> + use<'a> {
        let this = *self;
        let mut wire = match this {
            Channels::Wire { bytes, .. } => bytes,
            _ => &[],
        };
        (0..this.len()).map(move |k| match this {
            Channels::Layout(s) => ChannelName { name: s[k].name, unit: s[k].unit },
            Channels::Names(s) => s[k],
            Channels::Wire { .. } => {
                // Checked by the decoder: two well-formed strings per channel.
                let name = split_str(&mut wire);
                let unit = split_str(&mut wire);
                ChannelName { name, unit }
            }
        })
    }
}

/// Splits a `str` (u16 length, UTF-8) off the front of bytes the decoder checked (an empty
/// string once they run out, for a list built by hand).
fn split_str<'a>(b: &mut &'a [u8]) -> &'a str {
    let field = match **b {
        [l0, l1, ref rest @ ..] => rest.get(..u16::from_le_bytes([l0, l1]) as usize),
        _ => None,
    };
    let Some(s) = field else {
        *b = &[];
        return "";
    };
    *b = &b[2 + s.len()..];
    core::str::from_utf8(s).unwrap_or("")
}

impl PartialEq for Channels<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.iter().eq(other.iter())
    }
}

impl fmt::Debug for Channels<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// A run of `f64` values: the caller's slice, or little-endian bytes of a decoded frame.
#[derive(Clone, Copy)]
pub enum F64s<'a> {
    /// Values from the caller.
    Slice(&'a [f64]),
    /// Little-endian binary64 values (8 bytes each), as received.
    Wire(&'a [u8]),
}

impl<'a> F64s<'a> {
    /// Values in the run.
    pub fn len(&self) -> usize {
        match self {
            F64s::Slice(s) => s.len(),
            F64s::Wire(b) => b.len() / 8,
        }
    }

    /// Whether the run is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `i`-th value, `None` past the end.
    pub fn get(&self, i: usize) -> Option<f64> {
        match self {
            F64s::Slice(s) => s.get(i).copied(),
            F64s::Wire(b) => b.get(8 * i..8 * i + 8).map(le_f64),
        }
    }

    /// The values in order.
    pub fn iter(&self) -> impl Iterator<Item = f64> + use<'a> {
        let this = *self;
        (0..this.len()).filter_map(move |i| this.get(i))
    }

    /// Copies the values into `out` (as many as fit); returns how many were copied.
    pub fn copy_to(&self, out: &mut [f64]) -> usize {
        let n = self.len().min(out.len());
        for (i, o) in out[..n].iter_mut().enumerate() {
            *o = self.get(i).unwrap_or(0.0);
        }
        n
    }

    /// The values `range` of the run.
    fn sub(&self, start: usize, len: usize) -> F64s<'a> {
        match *self {
            F64s::Slice(s) => F64s::Slice(&s[start..start + len]),
            F64s::Wire(b) => F64s::Wire(&b[8 * start..8 * (start + len)]),
        }
    }
}

fn le_f64(b: &[u8]) -> f64 {
    f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
}

fn le_u64(b: &[u8]) -> u64 {
    u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
}

/// Values compare as numbers (NaN differs from itself), as `[f64]` does.
impl PartialEq for F64s<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.iter().eq(other.iter())
    }
}

impl fmt::Debug for F64s<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// What the controller declares in its handshake.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Welcome<'a> {
    /// Bench identity (serial or name).
    pub bench_id: &'a str,
    /// Bench model (`pneumatic`, `electric`).
    pub model: &'a str,
    /// Geometry as JSON (the `Geometry` document of the job spec).
    pub geometry_json: &'a str,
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
    /// Streamed channels, in sample order (at most [`MAX_CHANNELS`]).
    pub channels: Channels<'a>,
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Load<'a> {
    /// The host's job id.
    pub job_id: u64,
    /// Set points in the whole trajectory.
    pub total: u32,
    /// Their rate, Hz (must equal the controller's).
    pub sample_rate_hz: f64,
    /// Abort limits.
    pub limits: AbortLimits,
    /// Setup of a virtual bench (JSON: bench, payload, noise, seed); a hardware controller ignores it.
    pub setup_json: &'a str,
}

/// A block of set points ([`SETPOINT_VALUES`] values each: pose, velocity, acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chunk<'a> {
    /// Index of the first set point.
    pub first: u32,
    values: F64s<'a>,
}

impl<'a> Chunk<'a> {
    /// A chunk of `values.len() / 18` set points.
    ///
    /// # Errors
    /// [`EncodeError::Shape`] when the values are not whole set points or more than
    /// [`MAX_CHUNK`] of them.
    pub fn new(first: u32, values: &'a [f64]) -> Result<Self, EncodeError> {
        if !values.len().is_multiple_of(SETPOINT_VALUES) || values.len() / SETPOINT_VALUES > MAX_CHUNK {
            return Err(EncodeError::Shape("a chunk holds whole set points of 18 values, at most 4096"));
        }
        Ok(Chunk { first, values: F64s::Slice(values) })
    }

    /// Set points in the chunk.
    pub fn len(&self) -> usize {
        self.values.len() / SETPOINT_VALUES
    }

    /// Whether the chunk holds no set point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All values, set point after set point.
    pub fn values(&self) -> F64s<'a> {
        self.values
    }

    /// The 18 values of the `k`-th set point (pose, velocity, acceleration).
    ///
    /// # Panics
    /// When `k` is not below [`Chunk::len`].
    pub fn setpoint(&self, k: usize) -> F64s<'a> {
        assert!(k < self.len(), "set point {k} of a chunk of {}", self.len());
        self.values.sub(k * SETPOINT_VALUES, SETPOINT_VALUES)
    }
}

/// Where the rows of a SAMPLES frame are.
#[derive(Clone, Copy)]
enum Rows<'a> {
    Slices { timestamps_us: &'a [u64], values: &'a [f64] },
    Wire(&'a [u8]),
}

/// A block of measured samples: per sample a controller timestamp and one value per channel.
#[derive(Clone, Copy)]
pub struct Samples<'a> {
    /// Index of the first sample.
    pub first: u32,
    channels: u16,
    count: u16,
    rows: Rows<'a>,
}

impl<'a> Samples<'a> {
    /// A block of `timestamps_us.len()` samples of `channels` values each (`values` row after
    /// row).
    ///
    /// # Errors
    /// [`EncodeError::Shape`] when `values` is not that long or the counts are over
    /// [`MAX_CHUNK`] or [`MAX_CHANNELS`].
    pub fn new(first: u32, channels: u16, timestamps_us: &'a [u64], values: &'a [f64]) -> Result<Self, EncodeError> {
        let n = timestamps_us.len();
        if n > MAX_CHUNK || channels as usize > MAX_CHANNELS || values.len() != n * channels as usize {
            return Err(EncodeError::Shape("a block holds at most 4096 samples of one value per channel (at most 64)"));
        }
        Ok(Samples { first, channels, count: n as u16, rows: Rows::Slices { timestamps_us, values } })
    }

    /// Channels per sample.
    pub fn channels(&self) -> u16 {
        self.channels
    }

    /// Samples in the block.
    pub fn len(&self) -> usize {
        self.count as usize
    }

    /// Whether the block holds no sample.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The controller time of the `k`-th sample, µs since the session start.
    ///
    /// # Panics
    /// When `k` is not below [`Samples::len`].
    pub fn timestamp_us(&self, k: usize) -> u64 {
        assert!(k < self.len(), "sample {k} of a block of {}", self.len());
        match self.rows {
            Rows::Slices { timestamps_us, .. } => timestamps_us[k],
            Rows::Wire(b) => le_u64(&b[k * self.row_bytes()..]),
        }
    }

    /// The values of the `k`-th sample, in channel order.
    ///
    /// # Panics
    /// When `k` is not below [`Samples::len`].
    pub fn row(&self, k: usize) -> F64s<'a> {
        assert!(k < self.len(), "sample {k} of a block of {}", self.len());
        let c = self.channels as usize;
        match self.rows {
            Rows::Slices { values, .. } => F64s::Slice(&values[k * c..(k + 1) * c]),
            Rows::Wire(b) => {
                let at = k * self.row_bytes() + 8;
                F64s::Wire(&b[at..at + 8 * c])
            }
        }
    }

    fn row_bytes(&self) -> usize {
        8 + 8 * self.channels as usize
    }
}

/// Values compare as numbers (NaN differs from itself).
impl PartialEq for Samples<'_> {
    fn eq(&self, other: &Self) -> bool {
        self.first == other.first
            && self.channels == other.channels
            && self.count == other.count
            && (0..self.len()).all(|k| self.timestamp_us(k) == other.timestamp_us(k) && self.row(k) == other.row(k))
    }
}

impl fmt::Debug for Samples<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Samples").field("first", &self.first).field("channels", &self.channels).field("count", &self.count).finish()
    }
}

/// Every message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Frame<'a> {
    /// Host -> controller: opens the session.
    Hello {
        /// Host name and software.
        client: &'a str,
    },
    /// Controller -> host: the handshake.
    Welcome(Welcome<'a>),
    /// Host -> controller: a trajectory follows.
    Load(Load<'a>),
    /// Host -> controller: set points.
    Chunk(Chunk<'a>),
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
    Samples(Samples<'a>),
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
        message: &'a str,
    },
    /// Either way: an error; the sender closes after it.
    Error {
        /// Code.
        code: Code,
        /// Detail.
        message: &'a str,
    },
}

/// The message type bytes.
pub mod ty {
    /// HELLO.
    pub const HELLO: u8 = 0x01;
    /// WELCOME.
    pub const WELCOME: u8 = 0x02;
    /// LOAD.
    pub const LOAD: u8 = 0x10;
    /// CHUNK.
    pub const CHUNK: u8 = 0x11;
    /// CREDIT.
    pub const CREDIT: u8 = 0x12;
    /// START.
    pub const START: u8 = 0x20;
    /// STOP.
    pub const STOP: u8 = 0x21;
    /// ABORT.
    pub const ABORT: u8 = 0x22;
    /// ESTOP.
    pub const ESTOP: u8 = 0x23;
    /// SAMPLES.
    pub const SAMPLES: u8 = 0x30;
    /// HEARTBEAT.
    pub const HEARTBEAT: u8 = 0x40;
    /// STATUS.
    pub const STATUS: u8 = 0x50;
    /// ERROR.
    pub const ERROR: u8 = 0x7F;
    /// Every type, for fuzzing.
    pub const ALL: [u8; 13] = [HELLO, WELCOME, LOAD, CHUNK, CREDIT, START, STOP, ABORT, ESTOP, SAMPLES, HEARTBEAT, STATUS, ERROR];
}

/// What is wrong with a payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PayloadError {
    /// The payload ends before a field.
    #[error("truncated: needs {needed} more bytes, has {has}")]
    Truncated {
        /// Bytes the field needs.
        needed: usize,
        /// Bytes left.
        has: usize,
    },
    /// A string is not UTF-8.
    #[error("string is not UTF-8")]
    NotUtf8,
    /// A value that must be finite is not (which value).
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    /// A count over its maximum.
    #[error("{what} {count} over the maximum {max}")]
    TooMany {
        /// What is counted.
        what: &'static str,
        /// The count in the frame.
        count: usize,
        /// Its maximum.
        max: usize,
    },
    /// Bytes after the last field.
    #[error("{0} trailing bytes")]
    Trailing(usize),
    /// WELCOME's sample rate is zero or negative.
    #[error("sample_rate_hz must be positive")]
    SampleRateNotPositive,
    /// A STATUS frame's state is not one this build knows.
    #[error("unknown state {0}")]
    UnknownState(u8),
}

/// Why a frame could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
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
        what: PayloadError,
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

/// Why a frame could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The caller's buffer is shorter than the frame.
    #[error("the frame needs {needed} bytes, the buffer has {available}")]
    BufferTooSmall {
        /// The frame's length ([`Frame::encoded_len`]).
        needed: usize,
        /// The buffer's.
        available: usize,
    },
    /// The payload is over [`MAX_PAYLOAD`] (a peer would refuse it).
    #[error("payload of {0} bytes over the maximum {MAX_PAYLOAD}")]
    TooLong(usize),
    /// Values that do not make up the message (what the message holds).
    #[error("{0}")]
    Shape(&'static str),
    /// More channels than [`MAX_CHANNELS`] in a WELCOME frame.
    #[error("{0} channels over the maximum {MAX_CHANNELS}")]
    TooManyChannels(usize),
}

/// The name of a message type, for logs (`UNKNOWN` for a type this build does not know).
pub fn message_name(ty: u8) -> &'static str {
    match ty {
        ty::HELLO => "HELLO",
        ty::WELCOME => "WELCOME",
        ty::LOAD => "LOAD",
        ty::CHUNK => "CHUNK",
        ty::CREDIT => "CREDIT",
        ty::START => "START",
        ty::STOP => "STOP",
        ty::ABORT => "ABORT",
        ty::ESTOP => "ESTOP",
        ty::SAMPLES => "SAMPLES",
        ty::HEARTBEAT => "HEARTBEAT",
        ty::STATUS => "STATUS",
        ty::ERROR => "ERROR",
        _ => "UNKNOWN",
    }
}

/// Bytes of a `str` field: strings are cut at 65535 bytes.
fn str_len(s: &str) -> usize {
    2 + s.len().min(u16::MAX as usize)
}

/// Writes fields into a buffer known to be long enough.
struct W<'b> {
    b: &'b mut [u8],
    at: usize,
}

impl W<'_> {
    fn bytes(&mut self, v: &[u8]) {
        self.b[self.at..self.at + v.len()].copy_from_slice(v);
        self.at += v.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        let b = &s.as_bytes()[..s.len().min(u16::MAX as usize)];
        self.u16(b.len() as u16);
        self.bytes(b);
    }
    /// Long strings (JSON): u32 length.
    fn text(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.bytes(s.as_bytes());
    }
    fn f64s(&mut self, v: F64s<'_>) {
        match v {
            F64s::Slice(s) => s.iter().for_each(|x| self.f64(*x)),
            F64s::Wire(b) => self.bytes(b),
        }
    }
}

impl<'a> Frame<'a> {
    /// The message type byte.
    pub fn type_byte(&self) -> u8 {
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
        message_name(self.type_byte())
    }

    /// The payload's length in bytes.
    fn payload_len(&self) -> usize {
        match self {
            Frame::Hello { client } => str_len(client),
            Frame::Welcome(h) => {
                str_len(h.bench_id)
                    + str_len(h.model)
                    + 4
                    + h.geometry_json.len()
                    + 7 * 8
                    + 4
                    + 4
                    + 2
                    + h.channels.iter().map(|c| str_len(c.name) + str_len(c.unit)).sum::<usize>()
            }
            Frame::Load(l) => 8 + 4 + 8 + 5 * 8 + 4 + l.setup_json.len(),
            Frame::Chunk(c) => 4 + 2 + 8 * c.values.len(),
            Frame::Credit { .. } => 8,
            Frame::Start | Frame::Stop | Frame::EStop => 0,
            Frame::Abort { .. } => 2,
            Frame::Samples(s) => 4 + 2 + 2 + s.len() * s.row_bytes(),
            Frame::Heartbeat { .. } => 12,
            Frame::Status { message, .. } => 1 + 2 + 4 + str_len(message),
            Frame::Error { message, .. } => 2 + str_len(message),
        }
    }

    /// The frame's length on the wire, header included.
    pub fn encoded_len(&self) -> usize {
        HEADER_LEN + self.payload_len()
    }

    /// Encodes with this build's protocol version into the front of `out`; returns the bytes
    /// written ([`Frame::encoded_len`]).
    ///
    /// # Errors
    /// `out` is too short, or the payload is over [`MAX_PAYLOAD`].
    pub fn encode_into(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        self.encode_version_into(PROTOCOL_VERSION, out)
    }

    /// [`Frame::encode_into`] with a given version in the header (tests of version handling).
    ///
    /// # Errors
    /// As [`Frame::encode_into`].
    pub fn encode_version_into(&self, version: u8, out: &mut [u8]) -> Result<usize, EncodeError> {
        if let Frame::Welcome(h) = self
            && h.channels.len() > MAX_CHANNELS
        {
            return Err(EncodeError::TooManyChannels(h.channels.len()));
        }
        let len = self.payload_len();
        if len > MAX_PAYLOAD {
            return Err(EncodeError::TooLong(len));
        }
        let total = HEADER_LEN + len;
        if out.len() < total {
            return Err(EncodeError::BufferTooSmall { needed: total, available: out.len() });
        }
        let mut w = W { b: &mut out[..total], at: 0 };
        w.bytes(&MAGIC);
        w.u8(version);
        w.u8(self.type_byte());
        w.u32(len as u32);
        match self {
            Frame::Hello { client } => w.str(client),
            Frame::Welcome(h) => {
                w.str(h.bench_id);
                w.str(h.model);
                w.text(h.geometry_json);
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
                for c in h.channels.iter() {
                    w.str(c.name);
                    w.str(c.unit);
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
                w.text(l.setup_json);
            }
            Frame::Chunk(c) => {
                w.u32(c.first);
                w.u16(c.len() as u16);
                w.f64s(c.values);
            }
            Frame::Credit { next, window } => {
                w.u32(*next);
                w.u32(*window);
            }
            Frame::Start | Frame::Stop | Frame::EStop => {}
            Frame::Abort { code } => w.u16(*code as u16),
            Frame::Samples(s) => {
                w.u32(s.first);
                w.u16(s.count);
                w.u16(s.channels);
                match s.rows {
                    Rows::Wire(b) => w.bytes(b),
                    Rows::Slices { .. } => {
                        for k in 0..s.len() {
                            w.u64(s.timestamp_us(k));
                            w.f64s(s.row(k));
                        }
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
        debug_assert_eq!(w.at, total);
        Ok(total)
    }
}

/// Reads and checks fields from the front of a payload.
struct R<'a> {
    b: &'a [u8],
    ty: u8,
}

impl<'a> R<'a> {
    fn err(&self, what: PayloadError) -> FrameError {
        FrameError::Payload { ty: self.ty, what }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], FrameError> {
        if self.b.len() < n {
            return Err(self.err(PayloadError::Truncated { needed: n, has: self.b.len() }));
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
    fn bytes_str(&mut self, n: usize) -> Result<&'a str, FrameError> {
        let b = self.take(n)?;
        core::str::from_utf8(b).map_err(|_| self.err(PayloadError::NotUtf8))
    }
    fn str(&mut self) -> Result<&'a str, FrameError> {
        let n = self.u16()? as usize;
        self.bytes_str(n)
    }
    fn text(&mut self) -> Result<&'a str, FrameError> {
        let n = self.u32()? as usize;
        self.bytes_str(n)
    }
    fn finite(&mut self, what: &'static str) -> Result<f64, FrameError> {
        let v = self.f64()?;
        if v.is_finite() { Ok(v) } else { Err(self.err(PayloadError::NotFinite(what))) }
    }
    fn count(&mut self, max: usize, what: &'static str) -> Result<usize, FrameError> {
        let n = self.u16()? as usize;
        if n > max {
            return Err(self.err(PayloadError::TooMany { what, count: n, max }));
        }
        Ok(n)
    }
    fn end(&self) -> Result<(), FrameError> {
        if self.b.is_empty() { Ok(()) } else { Err(self.err(PayloadError::Trailing(self.b.len()))) }
    }
}

/// Decodes one frame from the front of `buf`. `Ok(None)` when more bytes are needed;
/// otherwise the frame (borrowing from `buf`) and the bytes it took. Never panics, whatever
/// the input.
///
/// # Errors
/// A bad header (magic, version, length) or a payload that does not match its type.
pub fn decode(buf: &[u8]) -> Result<Option<(Frame<'_>, usize)>, FrameError> {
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

fn decode_payload(t: u8, payload: &[u8]) -> Result<Frame<'_>, FrameError> {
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
                return Err(r.err(PayloadError::SampleRateNotPositive));
            }
            let window = r.u32()?;
            let heartbeat_timeout_ms = r.u32()?;
            let count = r.count(MAX_CHANNELS, "channel count")?;
            let start = r.b;
            for _ in 0..count {
                r.str()?;
                r.str()?;
            }
            let bytes = &start[..start.len() - r.b.len()];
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
                channels: Channels::Wire { count: count as u16, bytes },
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
            let start = r.b;
            for _ in 0..n * SETPOINT_VALUES {
                r.finite("set point value")?;
            }
            Frame::Chunk(Chunk { first, values: F64s::Wire(&start[..8 * n * SETPOINT_VALUES]) })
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
            let start = r.b;
            for _ in 0..n {
                r.u64()?;
                for _ in 0..channels {
                    r.f64()?;
                }
            }
            let rows = Rows::Wire(&start[..n * (8 + 8 * channels as usize)]);
            Frame::Samples(Samples { first, channels, count: n as u16, rows })
        }
        ty::HEARTBEAT => Frame::Heartbeat { seq: r.u32()?, time_us: r.u64()? },
        ty::STATUS => {
            let s = r.u8()?;
            let state = State::from_u8(s).ok_or_else(|| r.err(PayloadError::UnknownState(s)))?;
            Frame::Status { state, code: Code::from_u16(r.u16()?), samples: r.u32()?, message: r.str()? }
        }
        ty::ERROR => Frame::Error { code: Code::from_u16(r.u16()?), message: r.str()? },
        other => return Err(FrameError::UnknownType(other)),
    };
    r.end()?;
    Ok(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::PNEUMATIC;
    use proptest::prelude::*;
    use std::vec::Vec;
    use std::{format, vec};

    #[test]
    fn a_setpoint_is_pose_velocity_acceleration_back_to_back() {
        assert_eq!((SETPOINT_POSE.start, SETPOINT_POSE.end, SETPOINT_VELOCITY.start), (0, 6, 6));
        assert_eq!((SETPOINT_VELOCITY.end, SETPOINT_ACCELERATION.start, SETPOINT_ACCELERATION.end), (12, 12, SETPOINT_VALUES));
    }

    const SETPOINTS: [f64; 36] = {
        let mut v = [0.0; 36];
        let mut i = 0;
        while i < 36 {
            v[i] = i as f64;
            i += 1;
        }
        v
    };
    const NAMES: [ChannelName<'static>; 1] = [ChannelName { name: "leg_1", unit: "m" }];
    const STAMPS: [u64; 2] = [1, 2];
    const VALUES: [f64; 4] = [0.5, -1.0, f64::NAN, 3.0];

    fn every_frame() -> Vec<Frame<'static>> {
        vec![
            Frame::Hello { client: "hexbench 0.1" },
            Frame::Welcome(Welcome {
                bench_id: "virtual-1",
                model: "pneumatic",
                geometry_json: "{\"a\":1}",
                min_leg_m: 0.4,
                max_leg_m: 0.5,
                max_leg_velocity_m_s: 0.3,
                max_leg_acceleration_m_s2: 40.0,
                actuator_min: 0.0,
                actuator_max: 6e5,
                sample_rate_hz: 1000.0,
                window: 2000,
                heartbeat_timeout_ms: 500,
                channels: Channels::Names(&NAMES),
            }),
            Frame::Load(Load {
                job_id: 7,
                total: 2001,
                sample_rate_hz: 1000.0,
                limits: AbortLimits { amplitude_m: 0.02, tracking_error_m: 0.005, actuator_min: 0.0, actuator_max: 6e5, ramp_s: 1.0 },
                setup_json: "{}",
            }),
            Frame::Chunk(Chunk::new(100, &SETPOINTS).unwrap()),
            Frame::Credit { next: 5, window: 2000 },
            Frame::Start,
            Frame::Stop,
            Frame::Abort { code: Code::AbortTracking },
            Frame::EStop,
            Frame::Samples(Samples::new(3, 2, &STAMPS, &VALUES).unwrap()),
            Frame::Heartbeat { seq: 9, time_us: 123_456 },
            Frame::Status { state: State::Aborted, code: Code::HeartbeatTimeout, samples: 42, message: "lost" },
            Frame::Error { code: Code::VersionMismatch, message: "v2" },
        ]
    }

    fn encode(f: &Frame<'_>) -> Vec<u8> {
        let mut b = vec![0u8; f.encoded_len()];
        assert_eq!(f.encode_into(&mut b), Ok(b.len()));
        b
    }

    /// Whether a frame carries a code this build does not know (it re-encodes as 0xFFFF).
    fn unknown_code(f: &Frame<'_>) -> bool {
        matches!(
            f,
            Frame::Abort { code: Code::Unknown } | Frame::Status { code: Code::Unknown, .. } | Frame::Error { code: Code::Unknown, .. }
        )
    }

    /// Equal, with samples compared by their bits (NaN included).
    fn same(a: &Frame<'_>, b: &Frame<'_>) -> bool {
        match (a, b) {
            (Frame::Samples(x), Frame::Samples(y)) => {
                x.first == y.first
                    && x.channels() == y.channels()
                    && x.len() == y.len()
                    && (0..x.len()).all(|k| {
                        x.timestamp_us(k) == y.timestamp_us(k) && x.row(k).iter().map(f64::to_bits).eq(y.row(k).iter().map(f64::to_bits))
                    })
            }
            _ => a == b,
        }
    }

    #[test]
    fn every_frame_type_round_trips() {
        for f in every_frame() {
            let bytes = encode(&f);
            let (g, n) = decode(&bytes).unwrap().unwrap();
            assert_eq!(n, bytes.len());
            assert!(same(&f, &g), "{f:?} != {g:?}");
            // A decoded frame encodes to the same bytes.
            assert_eq!(encode(&g), bytes, "{}", f.name());
            // Every strict prefix is incomplete, never an error or a wrong frame.
            for k in 0..bytes.len() {
                assert_eq!(decode(&bytes[..k]), Ok(None), "{} prefix {k}", f.name());
            }
        }
    }

    #[test]
    fn the_bytes_are_those_of_protocol_version_1() {
        // FNV-1a over every frame's bytes as the service's encoder wrote them before this
        // codec existed (server/src/link/frame.rs pins the same sum).
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for f in every_frame() {
            for b in encode(&f) {
                h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
        assert_eq!(h, 0xc7b3_ab30_c73f_910c, "{h:#018x}");
    }

    #[test]
    fn hand_checked_bytes() {
        // CREDIT {next 5, window 2000}: header HB 1 0x12, length 8, then two u32.
        assert_eq!(encode(&Frame::Credit { next: 5, window: 2000 }), [b'H', b'B', 1, 0x12, 8, 0, 0, 0, 5, 0, 0, 0, 0xD0, 0x07, 0, 0]);
        // ERROR {code 1, "v2"}: u16 code, u16 length, bytes.
        assert_eq!(
            encode(&Frame::Error { code: Code::VersionMismatch, message: "v2" }),
            [b'H', b'B', 1, 0x7F, 6, 0, 0, 0, 1, 0, 2, 0, b'v', b'2']
        );
    }

    #[test]
    fn a_layout_is_declared_as_its_names_and_units() {
        let w = |channels| {
            Frame::Welcome(Welcome {
                bench_id: "b",
                model: "pneumatic",
                geometry_json: "{}",
                min_leg_m: 0.4,
                max_leg_m: 0.5,
                max_leg_velocity_m_s: 0.3,
                max_leg_acceleration_m_s2: 40.0,
                actuator_min: 0.0,
                actuator_max: 6e5,
                sample_rate_hz: 1000.0,
                window: 2000,
                heartbeat_timeout_ms: 500,
                channels,
            })
        };
        let names: Vec<ChannelName<'_>> = PNEUMATIC.channels.iter().map(|c| ChannelName { name: c.name, unit: c.unit }).collect();
        let bytes = encode(&w(Channels::Layout(PNEUMATIC.channels)));
        assert_eq!(bytes, encode(&w(Channels::Names(&names))));
        let Some((Frame::Welcome(back), _)) = decode(&bytes).unwrap() else { panic!("a WELCOME") };
        assert_eq!(back.channels.len(), 18);
        assert!(back.channels.iter().map(|c| (c.name, c.unit)).eq(PNEUMATIC.channels.iter().map(|c| (c.name, c.unit))));
    }

    #[test]
    fn a_short_buffer_is_refused_without_writing_past_it() {
        let f = Frame::Hello { client: "host" };
        let mut b = [0u8; 9];
        assert_eq!(f.encode_into(&mut b), Err(EncodeError::BufferTooSmall { needed: 14, available: 9 }));
        let mut b = [0xAAu8; 20];
        assert_eq!(f.encode_into(&mut b), Ok(14));
        assert_eq!(&b[14..], &[0xAA; 6], "nothing written after the frame");
    }

    #[test]
    fn shapes_are_checked_when_built() {
        assert!(matches!(Chunk::new(0, &[0.0; 17]), Err(EncodeError::Shape(_))));
        assert!(Chunk::new(0, &[0.0; SETPOINT_VALUES * (MAX_CHUNK + 1)]).is_err());
        assert!(Samples::new(0, 2, &[1, 2], &[0.0; 3]).is_err());
        assert!(Samples::new(0, MAX_CHANNELS as u16 + 1, &[], &[]).is_err());
        let many = [ChannelName { name: "c", unit: "1" }; MAX_CHANNELS + 1];
        let w = Welcome {
            bench_id: "b",
            model: "m",
            geometry_json: "{}",
            min_leg_m: 0.0,
            max_leg_m: 1.0,
            max_leg_velocity_m_s: 1.0,
            max_leg_acceleration_m_s2: 1.0,
            actuator_min: 0.0,
            actuator_max: 1.0,
            sample_rate_hz: 1.0,
            window: 1,
            heartbeat_timeout_ms: 1,
            channels: Channels::Names(&many),
        };
        assert_eq!(Frame::Welcome(w).encode_into(&mut [0u8; 1024]), Err(EncodeError::TooManyChannels(65)));
        // A hand-built list that runs out of bytes reads as empty names, never panics.
        let odd = Channels::Wire { count: 2, bytes: &[3, 0, b'a'] };
        assert!(odd.iter().all(|c| c.name.is_empty()));
        let c = Chunk::new(4, &SETPOINTS).unwrap();
        assert_eq!((c.len(), c.setpoint(1).get(0), c.setpoint(1).get(17), c.setpoint(1).get(18)), (2, Some(18.0), Some(35.0), None));
        let s = Samples::new(0, 2, &STAMPS, &VALUES).unwrap();
        assert_eq!((s.timestamp_us(1), s.row(1).get(1)), (2, Some(3.0)));
        let mut out = [0.0; 3];
        assert_eq!(s.row(0).copy_to(&mut out), 2);
        assert_eq!(out, [0.5, -1.0, 0.0]);
    }

    #[test]
    fn bad_headers_are_named() {
        let mut b = encode(&Frame::Start);
        b[2] = 2;
        assert_eq!(decode(&b), Err(FrameError::Version { got: 2 }));
        let mut v9 = [0u8; HEADER_LEN];
        Frame::Start.encode_version_into(9, &mut v9).unwrap();
        assert_eq!(decode(&v9).unwrap_err().code(), Code::VersionMismatch);
        assert!(matches!(decode(b"GET / HTTP/1.1\r\n"), Err(FrameError::BadMagic(_))));
        let mut b = encode(&Frame::Start);
        b[4..8].copy_from_slice(&(MAX_PAYLOAD as u32 + 1).to_le_bytes());
        assert!(matches!(decode(&b), Err(FrameError::TooLong(_))));
        let mut b = encode(&Frame::Credit { next: 1, window: 2 });
        b[4] = 4;
        b.truncate(12);
        assert_eq!(decode(&b).map_err(|e| format!("{e}")), Err("message 0x12: truncated: needs 4 more bytes, has 0".into()));
        let mut b = encode(&Frame::Start);
        b[3] = 0x66;
        assert_eq!(decode(&b), Err(FrameError::UnknownType(0x66)));
    }

    #[test]
    fn payload_errors_read_as_before() {
        let e = |what| format!("{}", FrameError::Payload { ty: 0x30, what });
        assert_eq!(
            e(PayloadError::TooMany { what: "sample count", count: 5000, max: 4096 }),
            "message 0x30: sample count 5000 over the maximum 4096"
        );
        assert_eq!(e(PayloadError::NotFinite("set point value")), "message 0x30: set point value is not finite");
        assert_eq!(e(PayloadError::Trailing(3)), "message 0x30: 3 trailing bytes");
        assert_eq!(e(PayloadError::UnknownState(9)), "message 0x30: unknown state 9");
        assert_eq!(format!("{}", FrameError::BadMagic(*b"GE")), "bad magic [47, 45]");
    }

    #[test]
    fn non_finite_set_points_are_refused() {
        let v = [f64::INFINITY; SETPOINT_VALUES];
        let b = encode(&Frame::Chunk(Chunk::new(0, &v).unwrap()));
        assert_eq!(decode(&b), Err(FrameError::Payload { ty: ty::CHUNK, what: PayloadError::NotFinite("set point value") }));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        /// Arbitrary bytes never panic the decoder; a decoded frame never claims more bytes
        /// than given, and reading it does not panic either.
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
            if let Ok(Some((f, n))) = decode(&bytes) {
                prop_assert!(n <= bytes.len());
                if !unknown_code(&f) {
                    prop_assert_eq!(encode(&f), bytes[..n].to_vec());
                }
            }
        }

        /// A valid header with an arbitrary payload never panics either (reaches every payload
        /// decoder); what decodes re-encodes to the same bytes.
        #[test]
        fn arbitrary_payloads_never_panic(t in prop::sample::select(ty::ALL.to_vec()),
                                          payload in proptest::collection::vec(any::<u8>(), 0..400)) {
            let mut b = vec![b'H', b'B', PROTOCOL_VERSION, t];
            b.extend_from_slice(&(payload.len() as u32).to_le_bytes());
            b.extend_from_slice(&payload);
            if let Ok(Some((f, n))) = decode(&b) {
                if !unknown_code(&f) {
                    prop_assert_eq!(encode(&f), b[..n].to_vec());
                }
                let _ = std::format!("{f:?}");
            }
        }

        /// Mutating one byte of a valid frame gives a frame, an error or "need more", never a panic.
        #[test]
        fn mutated_frames_never_panic(k in 0usize..13, pos in any::<prop::sample::Index>(), byte in any::<u8>()) {
            let mut b = encode(&every_frame()[k]);
            let i = pos.index(b.len());
            b[i] = byte;
            let _ = decode(&b);
        }
    }
}
