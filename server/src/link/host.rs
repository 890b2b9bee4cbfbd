//! The host side of the link: runs one job on a networked controller (blocking; call it from
//! a blocking thread). Handshake, limit check against what the bench reported, trajectory
//! streamed in chunks inside the credit window, samples back, heartbeats both ways, the
//! service-side abort limits, stop/abort/e-stop, and a clear reason when the link drops.

use std::net::{TcpStream, ToSocketAddrs};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hexbench_core::BenchLayout;
use hexbench_core::layout::COMMANDS;
use hexbench_sim::excitation::{LegLimits, check_profile};
use hexbench_sim::output::RunStats;
use hexbench_sim::trajectory::Trajectory;
use hexbench_sim::{Geometry, Hexapod, RunOutput, Signal, ValidJob};

use super::conn::{FrameReader, FrameWriter, ReadError, split};
use super::frame::{Chunk, Load, SETPOINT_VALUES, State, Welcome};
use super::{AbortConfig, Code, Frame, VirtualSetup};

/// Set points per CHUNK frame.
const CHUNK: usize = 250;

/// How to reach a networked bench and what limits apply there.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// `host:port` of the controller.
    pub addr: String,
    /// Abort limits.
    pub abort: AbortConfig,
    /// Without a frame from the controller for this long, the link counts as lost (default 1 s).
    pub heartbeat_timeout: Duration,
}

/// The result of a run on a networked bench.
#[derive(Debug)]
pub struct LinkRun {
    /// What was recorded (`completed == false` when partial).
    pub output: RunOutput,
    /// Why the run failed (link lost, abort limit, bench error); `None` when it completed or
    /// was stopped on request.
    pub failure: Option<String>,
    /// The bench's identity from its handshake.
    pub bench: String,
}

/// Why a run could not even start.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// Connecting or the handshake failed.
    #[error("bench link: {0}")]
    Handshake(String),
    /// The trajectory leaves what the bench reported.
    #[error("the trajectory leaves the limits the bench reported: {0}")]
    Limits(String),
}

/// The e-stop flag of a running job (shared with the scheduler).
#[derive(Debug, Default)]
pub struct Flags {
    /// Emergency stop requested.
    pub estop: AtomicBool,
    /// The job's bench.
    pub bench_id: std::sync::atomic::AtomicU64,
}

/// The networked-controller driver of one job.
#[derive(Debug)]
pub struct NetworkDriver {
    /// Where and with which limits.
    pub cfg: LinkConfig,
    /// The job.
    pub job_id: i64,
    /// Its e-stop flag.
    pub flags: std::sync::Arc<Flags>,
}

impl crate::pipeline::BenchDriver for NetworkDriver {
    fn run(
        &self,
        job: &ValidJob,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<crate::pipeline::DriverRun, crate::pipeline::PipelineError> {
        let r = run_job(&self.cfg, self.job_id, job, &self.flags, progress)
            .map_err(|e| crate::pipeline::PipelineError::Bench(e.to_string()))?;
        Ok(crate::pipeline::DriverRun { output: r.output, failure: r.failure })
    }
}

fn connect(addr: &str) -> Result<TcpStream, LinkError> {
    let mut last = format!("`{addr}` resolves to no address");
    let addrs = addr.to_socket_addrs().map_err(|e| LinkError::Handshake(format!("address `{addr}`: {e}")))?;
    for a in addrs {
        match TcpStream::connect_timeout(&a, Duration::from_secs(3)) {
            Ok(s) => return Ok(s),
            Err(e) => last = format!("connect {a}: {e}"),
        }
    }
    Err(LinkError::Handshake(last))
}

/// Checks the handshake against the job: model, sample rate, window, geometry, the declared
/// channels against the model's layout, and the whole trajectory against the reported limits.
fn check_welcome(w: &Welcome, job: &ValidJob) -> Result<(), LinkError> {
    if w.model != job.spec().bench.model() {
        return Err(LinkError::Handshake(format!("the bench is a {} bench, the job is for {}", w.model, job.spec().bench.model())));
    }
    if (w.sample_rate_hz - job.spec().sample_rate_hz).abs() > 1e-9 {
        return Err(LinkError::Handshake(format!(
            "the bench samples at {} Hz, the job at {} Hz",
            w.sample_rate_hz,
            job.spec().sample_rate_hz
        )));
    }
    if w.window < CHUNK as u32 {
        return Err(LinkError::Handshake(format!("credit window {} is below one chunk ({CHUNK})", w.window)));
    }
    check_channels(w, job.bench().layout())?;
    let geometry: Geometry =
        serde_json::from_str(&w.geometry_json).map_err(|e| LinkError::Handshake(format!("geometry in the handshake: {e}")))?;
    geometry.validate("geometry").map_err(|e| LinkError::Handshake(format!("geometry in the handshake: {e}")))?;
    let limits = LegLimits {
        min_length_m: w.min_leg_m,
        max_length_m: w.max_leg_m,
        max_velocity_m_s: w.max_leg_velocity_m_s,
        max_acceleration_m_s2: w.max_leg_acceleration_m_s2,
    };
    check_profile(&Hexapod::new(geometry), job.profile(), &limits, job.spec().sample_rate_hz)
        .map_err(|e| LinkError::Limits(e.to_string()))?;
    Ok(())
}

/// The channels a bench declares must be its model's layout, in order (a recording is read by
/// name and its rows by the layout's index).
fn check_channels(w: &Welcome, layout: &BenchLayout) -> Result<(), LinkError> {
    if w.channels.len() != layout.len() {
        return Err(LinkError::Handshake(format!(
            "the bench streams {} channels, a {} bench has {}",
            w.channels.len(),
            w.model,
            layout.len()
        )));
    }
    for (c, want) in w.channels.iter().zip(layout.channels) {
        if c.name != want.name || c.unit != want.unit {
            return Err(LinkError::Handshake(format!(
                "the bench streams `{}` ({}) as channel {}, a {} bench has `{}` ({}) there",
                c.name, c.unit, want.index, layout.model, want.name, want.unit
            )));
        }
    }
    Ok(())
}

/// Service-side abort checks on the streamed samples.
struct Watch {
    limits: super::AbortLimits,
    layout: &'static BenchLayout,
    neutral: hexbench_sim::Pose,
}

impl Watch {
    fn check(&self, legs_cmd: &[f64; 6], row: &[f64], t: f64) -> Option<(Code, String)> {
        let legs = self.layout.legs();
        let track = (0..6).map(|i| (legs_cmd[i] - row[legs.at(i)]).abs()).fold(0.0, f64::max);
        let amp = super::response_amplitude_m(self.layout, row, &self.neutral);
        let l = &self.limits;
        if amp > l.amplitude_m {
            let (v, lim) = super::value_vs_limit(amp, l.amplitude_m);
            return Some((Code::AbortAmplitude, format!("response amplitude {v} m over the limit {lim} m at t = {t:.3} s")));
        }
        if track > l.tracking_error_m {
            let (v, lim) = super::value_vs_limit(track, l.tracking_error_m);
            return Some((Code::AbortTracking, format!("tracking error {v} m over the limit {lim} m at t = {t:.3} s")));
        }
        let act = &row[self.layout.actuators().range()];
        if let Some(v) = act.iter().find(|v| **v < l.actuator_min || **v > l.actuator_max) {
            return Some((
                Code::AbortActuator,
                format!("actuator reading {v:.1} out of [{}, {}] at t = {t:.3} s", l.actuator_min, l.actuator_max),
            ));
        }
        None
    }
}

/// Runs a job on the bench at `cfg.addr`. `progress` gets the fraction done and returns
/// `false` to stop (the bench ramps down; the run ends cancelled, not failed).
///
/// The steps: [`handshake`] (HELLO, WELCOME checked against the job), [`load`] (the
/// trajectory's header and the abort limits), then the [`Session`] loop (set points out
/// inside the credit window, samples in, heartbeats, stop/e-stop, the service-side abort
/// limits) until the bench reports done or aborted or the link drops, and the recording.
///
/// # Errors
/// When the run cannot start: no connection, a failed handshake (wrong protocol version,
/// another bench model or sample rate) or a trajectory outside the bench's reported limits.
pub fn run_job(
    cfg: &LinkConfig,
    job_id: i64,
    job: &ValidJob,
    flags: &Flags,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<LinkRun, LinkError> {
    let (mut rd, wr, welcome) = handshake(&cfg.addr, job_id, job)?;
    let limits = cfg.abort.limits((welcome.actuator_min, welcome.actuator_max));
    load(&wr, job_id, job, limits)?;
    let mut session = Session::new(cfg, job_id, job, flags, limits);
    while session.step(&mut rd, &wr, progress).is_continue() {}
    if let Some(f) = &session.failure {
        tracing::warn!(job = job_id, reason = %f, samples = session.received, "bench run failed");
    }
    wr.shutdown();
    Ok(session.finish(welcome.bench_id, progress))
}

/// Connects, sends HELLO and checks the WELCOME against the job (an ERROR frame to the
/// controller and a closed link when it does not fit).
fn handshake(addr: &str, job_id: i64, job: &ValidJob) -> Result<(FrameReader, FrameWriter, Welcome), LinkError> {
    let stream = connect(addr)?;
    let (mut rd, wr) = split(stream).map_err(|e| LinkError::Handshake(e.to_string()))?;
    let hs = |e: String| LinkError::Handshake(e);
    wr.send(&Frame::Hello { client: format!("hexbench {}", crate::SOFTWARE_VERSION) }).map_err(|e| hs(e.to_string()))?;
    let welcome = match rd.read(Duration::from_secs(5)) {
        Ok(Frame::Welcome(w)) => w,
        Ok(Frame::Error { code, message }) => return Err(hs(format!("the controller refused: {code}: {message}"))),
        Ok(f) => return Err(hs(format!("expected WELCOME, got {}", f.name()))),
        Err(ReadError::Malformed(e)) => {
            let _ = wr.send(&Frame::Error { code: e.code(), message: e.to_string() });
            wr.shutdown();
            tracing::warn!(job = job_id, reason = %e, "bench link closed: bad handshake");
            return Err(hs(match e {
                super::frame::FrameError::Version { got } => {
                    format!("protocol version mismatch: the controller speaks version {got}, this service {}", super::PROTOCOL_VERSION)
                }
                other => format!("malformed handshake: {other}"),
            }));
        }
        Err(e) => return Err(hs(format!("handshake: {e}"))),
    };
    if let Err(e) = check_welcome(&welcome, job) {
        let _ = wr.send(&Frame::Error { code: Code::LimitViolation, message: e.to_string() });
        wr.shutdown();
        return Err(e);
    }
    Ok((rd, wr, welcome))
}

/// Sends LOAD: the job's length, rate, abort limits and the setup a virtual bench needs.
fn load(wr: &FrameWriter, job_id: i64, job: &ValidJob, limits: super::AbortLimits) -> Result<(), LinkError> {
    let hs = |e: String| LinkError::Handshake(e);
    let setup = VirtualSetup {
        bench: job.spec().bench.clone(),
        payload: job.spec().payload.clone(),
        noise_scale: job.spec().noise.scale,
        seed: job.spec().seed,
    };
    let setup_json = serde_json::to_string(&setup).map_err(|e| hs(e.to_string()))?;
    let (rate, n) = (job.spec().sample_rate_hz, job.sample_count());
    wr.send(&Frame::Load(Load { job_id: job_id as u64, total: n as u32, sample_rate_hz: rate, limits, setup_json }))
        .map_err(|e| hs(e.to_string()))
}

/// One running job on the link: what was sent and received, the recording so far, and how
/// the run is ending.
struct Session<'a> {
    cfg: &'a LinkConfig,
    job_id: i64,
    job: &'a ValidJob,
    flags: &'a Flags,
    hex: Hexapod,
    neutral: hexbench_sim::Pose,
    layout: &'static BenchLayout,
    watch: Watch,
    /// Sample period, s.
    dt: f64,
    /// Set points of the job.
    n: usize,
    /// The measured channels, in the layout's order.
    values: Vec<Vec<f64>>,
    /// The commanded motion per DOF, relative to neutral.
    commands: Vec<Vec<f64>>,
    stats: RunStats,
    sent: usize,
    allowed: usize,
    received: usize,
    started: bool,
    stop_sent: bool,
    estop_sent: bool,
    abort_sent: Option<String>,
    finished_ok: bool,
    failure: Option<String>,
    t0: Instant,
    last_heard: Instant,
    last_hb: Instant,
    hb_seq: u32,
    hb_period: Duration,
    last_progress: Instant,
}

impl<'a> Session<'a> {
    fn new(cfg: &'a LinkConfig, job_id: i64, job: &'a ValidJob, flags: &'a Flags, limits: super::AbortLimits) -> Self {
        let hex = job.bench().hexapod().clone();
        let neutral = hex.neutral_pose();
        let layout = job.bench().layout();
        let n = job.sample_count();
        Session {
            cfg,
            job_id,
            job,
            flags,
            hex,
            neutral,
            layout,
            watch: Watch { limits, layout, neutral },
            dt: 1.0 / job.spec().sample_rate_hz,
            n,
            values: (0..layout.len()).map(|_| Vec::with_capacity(n)).collect(),
            commands: (0..COMMANDS.len()).map(|_| Vec::with_capacity(n)).collect(),
            stats: RunStats { actuator_range: (f64::INFINITY, f64::NEG_INFINITY), ..RunStats::default() },
            sent: 0,
            allowed: 0,
            received: 0,
            started: false,
            stop_sent: false,
            estop_sent: false,
            abort_sent: None,
            finished_ok: false,
            failure: None,
            t0: Instant::now(),
            last_heard: Instant::now(),
            last_hb: Instant::now(),
            hb_seq: 0,
            hb_period: (cfg.heartbeat_timeout / 5).max(Duration::from_millis(10)),
            last_progress: Instant::now(),
        }
    }

    /// One turn of the loop: set points out, START once the window is full, heartbeat,
    /// e-stop, progress (and stop), then one frame in (or none within 20 ms). `Break` when
    /// the run has ended (done, aborted, or the link failed: [`Session::failure`]).
    fn step(&mut self, rd: &mut FrameReader, wr: &FrameWriter, progress: &mut dyn FnMut(f64) -> bool) -> ControlFlow<()> {
        self.stream_setpoints(wr)?;
        self.start_when_loaded(wr)?;
        self.heartbeat(wr);
        self.forward_estop(wr);
        self.report_progress(wr, progress);
        match rd.read(Duration::from_millis(20)) {
            Ok(f) => {
                self.last_heard = Instant::now();
                self.on_frame(f, wr)
            }
            Err(e) => self.on_read_error(e, wr),
        }
    }

    /// Why the run ended, as a link failure at the current sample.
    fn lost(&self, why: String) -> String {
        format!("bench link lost at t = {:.3} s: {why}", self.received as f64 * self.dt)
    }

    /// Ends the run with a failure.
    fn fail(&mut self, why: String) -> ControlFlow<()> {
        self.failure = Some(self.lost(why));
        ControlFlow::Break(())
    }

    /// Streams set points in chunks up to the credit window.
    fn stream_setpoints(&mut self, wr: &FrameWriter) -> ControlFlow<()> {
        while self.sent < self.n && self.sent < self.allowed {
            let m = CHUNK.min(self.n - self.sent).min(self.allowed - self.sent);
            let mut v = Vec::with_capacity(m * SETPOINT_VALUES);
            for k in self.sent..self.sent + m {
                let sp = self.job.profile().setpoint(k as f64 * self.dt);
                v.extend(sp.pose.iter().chain(sp.velocity.iter()).chain(sp.acceleration.iter()));
            }
            if let Err(e) = wr.send(&Frame::Chunk(Chunk { first: self.sent as u32, values: v })) {
                return self.fail(format!("sending set points: {e}"));
            }
            self.sent += m;
        }
        ControlFlow::Continue(())
    }

    /// Sends START once, when the whole trajectory or a full window is with the bench.
    fn start_when_loaded(&mut self, wr: &FrameWriter) -> ControlFlow<()> {
        if !self.started && self.allowed > 0 && (self.sent == self.n || self.sent >= self.allowed) {
            if let Err(e) = wr.send(&Frame::Start) {
                return self.fail(format!("sending START: {e}"));
            }
            self.started = true;
        }
        ControlFlow::Continue(())
    }

    fn heartbeat(&mut self, wr: &FrameWriter) {
        if self.last_hb.elapsed() >= self.hb_period {
            self.last_hb = Instant::now();
            self.hb_seq = self.hb_seq.wrapping_add(1);
            let _ = wr.send(&Frame::Heartbeat { seq: self.hb_seq, time_us: self.t0.elapsed().as_micros() as u64 });
        }
    }

    /// Passes an e-stop request of the job on to the bench, once.
    fn forward_estop(&mut self, wr: &FrameWriter) {
        if self.flags.estop.load(Ordering::Relaxed) && !self.estop_sent {
            self.estop_sent = true;
            tracing::warn!(job = self.job_id, "emergency stop sent to the bench");
            let _ = wr.send(&Frame::EStop);
        }
    }

    /// Reports the fraction done every 100 ms; a `false` from `progress` sends STOP, once.
    fn report_progress(&mut self, wr: &FrameWriter, progress: &mut dyn FnMut(f64) -> bool) {
        if self.last_progress.elapsed() >= Duration::from_millis(100) {
            self.last_progress = Instant::now();
            if !progress(self.received as f64 / self.n as f64) && !self.stop_sent {
                self.stop_sent = true;
                let _ = wr.send(&Frame::Stop);
            }
        }
    }

    fn on_frame(&mut self, f: Frame, wr: &FrameWriter) -> ControlFlow<()> {
        match f {
            Frame::Heartbeat { .. } => ControlFlow::Continue(()),
            Frame::Credit { next, window } => {
                self.allowed = self.allowed.max(next as usize + window as usize).min(self.n);
                ControlFlow::Continue(())
            }
            Frame::Samples(s) => self.on_samples(&s, wr),
            Frame::Status { state: State::Done, .. } => {
                self.finished_ok = true;
                ControlFlow::Break(())
            }
            Frame::Status { state: State::Aborted | State::Safe, code, message, .. } => {
                self.on_aborted(code, &message);
                ControlFlow::Break(())
            }
            Frame::Status { .. } => ControlFlow::Continue(()),
            Frame::Error { code, message } => self.fail(format!("the controller reported {code}: {message}")),
            other => {
                let why = format!("unexpected {} from the controller", other.name());
                tracing::warn!(job = self.job_id, reason = %why, "bench link closed");
                self.fail(why)
            }
        }
    }

    /// Records a SAMPLES frame row by row: the measured channels, the commanded motion, the
    /// run's statistics, and the service-side abort check of each row.
    fn on_samples(&mut self, s: &super::frame::Samples, wr: &FrameWriter) -> ControlFlow<()> {
        let nch = self.layout.len();
        if s.first as usize != self.received || s.channels as usize != nch {
            return self.fail(format!("samples out of order: got {} expected {}", s.first, self.received));
        }
        for (k, row) in s.values.chunks_exact(nch).enumerate() {
            let idx = self.received + k;
            if idx >= self.n {
                break;
            }
            self.record_row(idx, row, wr);
        }
        self.received = self.values[0].len();
        ControlFlow::Continue(())
    }

    fn record_row(&mut self, idx: usize, row: &[f64], wr: &FrameWriter) {
        let (legs, act) = (self.layout.legs(), self.layout.actuators());
        for (c, v) in row.iter().enumerate() {
            self.values[c].push(*v);
        }
        let sp = self.job.profile().setpoint(idx as f64 * self.dt);
        for d in 0..6 {
            self.commands[d].push(sp.pose[d] - self.neutral[d]);
        }
        let lc = self.hex.leg_lengths(&sp.pose);
        let lc = [lc[0], lc[1], lc[2], lc[3], lc[4], lc[5]];
        for i in 0..6 {
            self.stats.max_leg_error_m = self.stats.max_leg_error_m.max((lc[i] - row[legs.at(i)]).abs());
        }
        for v in &row[act.range()] {
            self.stats.actuator_range.0 = self.stats.actuator_range.0.min(*v);
            self.stats.actuator_range.1 = self.stats.actuator_range.1.max(*v);
        }
        if self.abort_sent.is_none()
            && !self.stop_sent
            && let Some((code, why)) = self.watch.check(&lc, row, idx as f64 * self.dt)
        {
            tracing::warn!(job = self.job_id, reason = %why, "service-side abort limit: abort sent");
            let _ = wr.send(&Frame::Abort { code });
            self.abort_sent = Some(why);
        }
    }

    /// The bench ended the run in its safe state: a failure unless it was the stop asked for.
    fn on_aborted(&mut self, code: Code, message: &str) {
        if self.stop_sent && code == Code::StopRequested {
            return;
        }
        let t = self.received as f64 * self.dt;
        self.failure = Some(match (&self.abort_sent, code) {
            (Some(why), _) => format!("aborted (service-side limit): {why}; the bench {message}"),
            (None, Code::EmergencyStop) => format!("emergency stop at t = {t:.3} s; the bench {message}"),
            (None, _) => format!("aborted by the bench at t = {t:.3} s ({code}): {message}"),
        });
    }

    fn on_read_error(&mut self, e: ReadError, wr: &FrameWriter) -> ControlFlow<()> {
        match e {
            ReadError::Timeout(_) if self.last_heard.elapsed() > self.cfg.heartbeat_timeout => {
                self.fail(format!("no frame from the controller for {} ms (heartbeat timeout)", self.cfg.heartbeat_timeout.as_millis()))
            }
            ReadError::Timeout(_) => ControlFlow::Continue(()),
            ReadError::Malformed(e) => {
                let _ = wr.send(&Frame::Error { code: e.code(), message: e.to_string() });
                self.fail(format!("malformed frame from the controller: {e}"))
            }
            ReadError::Closed => self.fail("the controller closed the connection".into()),
            ReadError::Io(e) => self.fail(format!("socket: {e}")),
        }
    }

    /// The recording and how the run ended (a DONE before the last sample is a failure).
    fn finish(mut self, bench: String, progress: &mut dyn FnMut(f64) -> bool) -> LinkRun {
        let (received, n) = (self.received, self.n);
        self.stats.cycles = received;
        let completed = self.finished_ok && received == n && self.failure.is_none();
        if self.finished_ok && received != n && self.failure.is_none() {
            self.failure = Some(format!("the bench reported done after {received} of {n} samples"));
        }
        let channels = (self.layout.channels.iter().zip(self.values))
            .map(|(c, samples)| Signal { name: c.name.into(), unit: c.unit.into(), samples })
            .collect();
        let commands =
            COMMANDS.iter().zip(self.commands).map(|(c, samples)| Signal { name: c.name.into(), unit: c.unit.into(), samples }).collect();
        if completed {
            progress(1.0);
        }
        let rate = self.job.spec().sample_rate_hz;
        LinkRun {
            output: RunOutput { sample_rate_hz: rate, channels, commands, truth: Vec::new(), completed, stats: self.stats },
            failure: self.failure,
            bench,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_side_abort_limits_name_what_tripped() {
        let neutral = hexbench_sim::Pose::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let limits =
            super::super::AbortLimits { amplitude_m: 0.01, tracking_error_m: 0.001, actuator_min: 0.0, actuator_max: 5e5, ramp_s: 1.0 };
        let w = Watch { limits, layout: &hexbench_core::layout::PNEUMATIC, neutral };
        let cmd = [0.42; 6];
        let mut row = vec![0.42; 18];
        row[6..12].fill(2e5);
        row[12..18].copy_from_slice(neutral.as_slice());
        assert!(w.check(&cmd, &row, 1.0).is_none());
        let mut r = row.clone();
        r[3] += 0.002;
        assert_eq!(w.check(&cmd, &r, 1.5).map(|c| c.0), Some(Code::AbortTracking));
        let mut r = row.clone();
        r[14] += 0.02;
        let (code, why) = w.check(&cmd, &r, 2.0).unwrap();
        assert_eq!(code, Code::AbortAmplitude);
        assert!(why.contains("t = 2.000 s"), "{why}");
        let mut r = row;
        r[8] = 6e5;
        assert_eq!(w.check(&cmd, &r, 0.0).map(|c| c.0), Some(Code::AbortActuator));
    }

    #[test]
    fn a_bench_must_declare_its_models_layout() {
        use hexbench_core::layout::{ELECTRIC, PNEUMATIC};
        let mut w = Welcome {
            bench_id: "rig".into(),
            model: "electric".into(),
            geometry_json: "{}".into(),
            min_leg_m: 0.3,
            max_leg_m: 0.5,
            max_leg_velocity_m_s: 1.0,
            max_leg_acceleration_m_s2: 10.0,
            actuator_min: -5.0,
            actuator_max: 5.0,
            sample_rate_hz: 1000.0,
            window: 2000,
            heartbeat_timeout_ms: 500,
            channels: super::super::frame::ChannelInfo::of_layout(&ELECTRIC),
        };
        assert!(check_channels(&w, &ELECTRIC).is_ok());
        let e = check_channels(&w, &PNEUMATIC).unwrap_err().to_string();
        assert_eq!(e, "bench link: the bench streams 30 channels, a electric bench has 18");
        w.channels[6].name = "pressure_1".into();
        let e = check_channels(&w, &ELECTRIC).unwrap_err().to_string();
        assert!(e.contains("`pressure_1` (A) as channel 6, a electric bench has `current_a_1` (A)"), "{e}");
    }
}
