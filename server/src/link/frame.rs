//! Owned frames over the bench link's codec. The wire format and the codec itself live in
//! `hexbench-core` ([`hexbench_core::frame`], no allocation, shared with a controller's
//! firmware); this module adds frames that own their strings and values, for the host and the
//! virtual controller, which keep frames past the buffer they were read from.

use hexbench_core::frame as wire;

pub use wire::{
    AbortLimits, Code, EncodeError, FrameError, HEADER_LEN, MAGIC, MAX_CHANNELS, MAX_CHUNK, MAX_PAYLOAD, PROTOCOL_VERSION, PayloadError,
    SETPOINT_ACCELERATION, SETPOINT_POSE, SETPOINT_VALUES, SETPOINT_VELOCITY, State,
};

/// One channel a bench streams.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// Name (`leg_1`, `pressure_1`, `x`, ...).
    pub name: String,
    /// Unit (`m`, `Pa`, `A`, `rad`).
    pub unit: String,
}

impl ChannelInfo {
    /// The channels of a bench's declared layout, in sample order.
    pub fn of_layout(layout: &hexbench_core::BenchLayout) -> Vec<ChannelInfo> {
        layout.channels.iter().map(|c| ChannelInfo { name: c.name.to_owned(), unit: c.unit.to_owned() }).collect()
    }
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

/// Every message (see [`wire::Frame`]).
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

impl Frame {
    /// The message's name, for logs.
    pub fn name(&self) -> &'static str {
        let ty = match self {
            Frame::Hello { .. } => wire::ty::HELLO,
            Frame::Welcome(_) => wire::ty::WELCOME,
            Frame::Load(_) => wire::ty::LOAD,
            Frame::Chunk(_) => wire::ty::CHUNK,
            Frame::Credit { .. } => wire::ty::CREDIT,
            Frame::Start => wire::ty::START,
            Frame::Stop => wire::ty::STOP,
            Frame::Abort { .. } => wire::ty::ABORT,
            Frame::EStop => wire::ty::ESTOP,
            Frame::Samples(_) => wire::ty::SAMPLES,
            Frame::Heartbeat { .. } => wire::ty::HEARTBEAT,
            Frame::Status { .. } => wire::ty::STATUS,
            Frame::Error { .. } => wire::ty::ERROR,
        };
        wire::message_name(ty)
    }

    /// Calls `f` with this frame as the codec's borrowed frame.
    ///
    /// # Errors
    /// Set points that are not whole, or samples whose values are not one per channel.
    fn with_wire<R>(&self, f: impl FnOnce(&wire::Frame<'_>) -> R) -> Result<R, EncodeError> {
        let names: Vec<wire::ChannelName<'_>>;
        let w = match self {
            Frame::Hello { client } => wire::Frame::Hello { client },
            Frame::Welcome(h) => {
                names = h.channels.iter().map(|c| wire::ChannelName { name: &c.name, unit: &c.unit }).collect();
                wire::Frame::Welcome(wire::Welcome {
                    bench_id: &h.bench_id,
                    model: &h.model,
                    geometry_json: &h.geometry_json,
                    min_leg_m: h.min_leg_m,
                    max_leg_m: h.max_leg_m,
                    max_leg_velocity_m_s: h.max_leg_velocity_m_s,
                    max_leg_acceleration_m_s2: h.max_leg_acceleration_m_s2,
                    actuator_min: h.actuator_min,
                    actuator_max: h.actuator_max,
                    sample_rate_hz: h.sample_rate_hz,
                    window: h.window,
                    heartbeat_timeout_ms: h.heartbeat_timeout_ms,
                    channels: wire::Channels::Names(&names),
                })
            }
            Frame::Load(l) => wire::Frame::Load(wire::Load {
                job_id: l.job_id,
                total: l.total,
                sample_rate_hz: l.sample_rate_hz,
                limits: l.limits,
                setup_json: &l.setup_json,
            }),
            Frame::Chunk(c) => wire::Frame::Chunk(wire::Chunk::new(c.first, &c.values)?),
            Frame::Credit { next, window } => wire::Frame::Credit { next: *next, window: *window },
            Frame::Start => wire::Frame::Start,
            Frame::Stop => wire::Frame::Stop,
            Frame::Abort { code } => wire::Frame::Abort { code: *code },
            Frame::EStop => wire::Frame::EStop,
            Frame::Samples(s) => wire::Frame::Samples(wire::Samples::new(s.first, s.channels, &s.timestamps_us, &s.values)?),
            Frame::Heartbeat { seq, time_us } => wire::Frame::Heartbeat { seq: *seq, time_us: *time_us },
            Frame::Status { state, code, samples, message } => {
                wire::Frame::Status { state: *state, code: *code, samples: *samples, message }
            }
            Frame::Error { code, message } => wire::Frame::Error { code: *code, message },
        };
        Ok(f(&w))
    }

    /// The owned copy of a decoded frame.
    pub fn from_wire(f: &wire::Frame<'_>) -> Frame {
        match *f {
            wire::Frame::Hello { client } => Frame::Hello { client: client.to_owned() },
            wire::Frame::Welcome(h) => Frame::Welcome(Welcome {
                bench_id: h.bench_id.to_owned(),
                model: h.model.to_owned(),
                geometry_json: h.geometry_json.to_owned(),
                min_leg_m: h.min_leg_m,
                max_leg_m: h.max_leg_m,
                max_leg_velocity_m_s: h.max_leg_velocity_m_s,
                max_leg_acceleration_m_s2: h.max_leg_acceleration_m_s2,
                actuator_min: h.actuator_min,
                actuator_max: h.actuator_max,
                sample_rate_hz: h.sample_rate_hz,
                window: h.window,
                heartbeat_timeout_ms: h.heartbeat_timeout_ms,
                channels: h.channels.iter().map(|c| ChannelInfo { name: c.name.to_owned(), unit: c.unit.to_owned() }).collect(),
            }),
            wire::Frame::Load(l) => Frame::Load(Load {
                job_id: l.job_id,
                total: l.total,
                sample_rate_hz: l.sample_rate_hz,
                limits: l.limits,
                setup_json: l.setup_json.to_owned(),
            }),
            wire::Frame::Chunk(c) => Frame::Chunk(Chunk { first: c.first, values: c.values().iter().collect() }),
            wire::Frame::Credit { next, window } => Frame::Credit { next, window },
            wire::Frame::Start => Frame::Start,
            wire::Frame::Stop => Frame::Stop,
            wire::Frame::Abort { code } => Frame::Abort { code },
            wire::Frame::EStop => Frame::EStop,
            wire::Frame::Samples(s) => {
                let c = s.channels() as usize;
                let mut values = Vec::with_capacity(s.len() * c);
                for k in 0..s.len() {
                    values.extend(s.row(k).iter());
                }
                Frame::Samples(Samples {
                    first: s.first,
                    channels: s.channels(),
                    timestamps_us: (0..s.len()).map(|k| s.timestamp_us(k)).collect(),
                    values,
                })
            }
            wire::Frame::Heartbeat { seq, time_us } => Frame::Heartbeat { seq, time_us },
            wire::Frame::Status { state, code, samples, message } => Frame::Status { state, code, samples, message: message.to_owned() },
            wire::Frame::Error { code, message } => Frame::Error { code, message: message.to_owned() },
        }
    }

    /// Encodes with this build's protocol version.
    ///
    /// # Errors
    /// Set points that are not whole (18 values each, at most 4096), samples whose values are
    /// not one per channel, or a frame over the protocol's limits.
    pub fn encode(&self) -> Result<Vec<u8>, EncodeError> {
        self.encode_version(PROTOCOL_VERSION)
    }

    /// Encodes with a given version in the header (tests of version handling).
    ///
    /// # Errors
    /// As [`Frame::encode`].
    pub fn encode_version(&self, version: u8) -> Result<Vec<u8>, EncodeError> {
        self.with_wire(|w| {
            let mut buf = vec![0u8; w.encoded_len()];
            w.encode_version_into(version, &mut buf).map(|_| buf)
        })?
    }
}

/// Decodes one frame from the front of `buf`. `Ok(None)` when more bytes are needed;
/// otherwise the frame and the bytes it took. Never panics, whatever the input.
///
/// # Errors
/// A bad header (magic, version, length) or a payload that does not match its type.
pub fn decode(buf: &[u8]) -> Result<Option<(Frame, usize)>, FrameError> {
    Ok(wire::decode(buf)?.map(|(f, n)| (Frame::from_wire(&f), n)))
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

    /// FNV-1a over every frame's bytes, as the Vec-based encoder this codec replaced wrote
    /// them (the wire format must not change).
    const WIRE_BYTES_FNV: u64 = 0xc7b3_ab30_c73f_910c;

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
            let bytes = f.encode().unwrap();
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
    fn the_bytes_are_those_of_protocol_version_1() {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for f in every_frame() {
            for b in f.encode().unwrap() {
                h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
        assert_eq!(h, WIRE_BYTES_FNV, "{h:#018x}");
    }

    #[test]
    fn shapes_that_are_no_frame_are_refused() {
        let c = Frame::Chunk(Chunk { first: 0, values: vec![0.0; 17] });
        assert!(matches!(c.encode(), Err(EncodeError::Shape(_))));
        let s = Frame::Samples(Samples { first: 0, channels: 2, timestamps_us: vec![1], values: vec![0.0; 3] });
        assert!(matches!(s.encode(), Err(EncodeError::Shape(_))));
    }

    #[test]
    fn bad_headers_are_named() {
        let mut b = Frame::Start.encode().unwrap();
        b[2] = 2;
        assert_eq!(decode(&b), Err(FrameError::Version { got: 2 }));
        assert_eq!(decode(&Frame::Start.encode_version(9).unwrap()).unwrap_err().code(), Code::VersionMismatch);
        assert!(matches!(decode(b"GET / HTTP/1.1\r\n"), Err(FrameError::BadMagic(_))));
        let mut b = Frame::Start.encode().unwrap();
        b[4..8].copy_from_slice(&(MAX_PAYLOAD as u32 + 1).to_le_bytes());
        assert!(matches!(decode(&b), Err(FrameError::TooLong(_))));
        let mut b = Frame::Credit { next: 1, window: 2 }.encode().unwrap();
        b[4] = 4;
        b.truncate(12);
        assert!(matches!(decode(&b), Err(FrameError::Payload { .. })));
        let mut b = Frame::Start.encode().unwrap();
        b[3] = 0x66;
        assert_eq!(decode(&b), Err(FrameError::UnknownType(0x66)));
    }

    #[test]
    fn non_finite_set_points_are_refused() {
        let b = Frame::Chunk(Chunk { first: 0, values: vec![f64::INFINITY; SETPOINT_VALUES] }).encode().unwrap();
        assert!(matches!(decode(&b), Err(FrameError::Payload { .. })));
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 2_000, ..ProptestConfig::default() })]

        /// Mutating one byte of a valid frame gives a frame, an error or "need more", never a
        /// panic (the codec's own fuzzing is in hexbench-core).
        #[test]
        fn mutated_frames_never_panic(k in 0usize..13, pos in any::<prop::sample::Index>(), byte in any::<u8>()) {
            let mut b = every_frame()[k].encode().unwrap();
            let i = pos.index(b.len());
            b[i] = byte;
            let _ = decode(&b);
        }
    }
}
