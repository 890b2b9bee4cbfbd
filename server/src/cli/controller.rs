//! `hexbench controller`: the virtual real-time controller, a stand-in for the bench's own
//! board (seed 001: a dSpace board running a 1 ms loop). It runs the simulated bench cycle by
//! cycle, paced against a monotonic clock, behind the bench-link protocol (docs/PROTOCOL.md),
//! and applies the abort limits in its loop as a real vibration controller does.
//!
//! Threads per session: the reader (frames from the host, watchdog on the host's heartbeat),
//! the heartbeat sender, and the control loop (the simulator with a paced observer).

use std::collections::VecDeque;
use std::io::Write;
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU16, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use hexbench_sim::RunOptions;
use hexbench_sim::trajectory::{Setpoint, Trajectory};
use hexbench_sim::{Bench, BenchSpec, CycleObserver, Pose};
use nalgebra::Vector6;

use crate::cli::CliError;
use crate::link::conn::{FrameReader, FrameWriter, ReadError, split};
use crate::link::frame::{
    self, ChannelInfo, Chunk, Load, SETPOINT_ACCELERATION, SETPOINT_POSE, SETPOINT_VALUES, SETPOINT_VELOCITY, Samples, State, Welcome,
};
use crate::link::ramp::Ramp;
use crate::link::{Code, Frame, VirtualSetup, actuator_band};

/// The bench model of the virtual controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Model {
    /// The pneumatic muscle hexapod (seed 001).
    Pneumatic,
    /// The electric stepper hexapod (seed 000).
    Electric,
}

/// Flags of `hexbench controller`.
#[derive(Debug, clap::Args)]
#[command(after_help = super::ENVIRONMENT_HELP)]
pub struct ControllerArgs {
    /// Listen address, `IP:PORT` (port 0: any free port; the address is printed as `listening on ADDR`).
    #[arg(long)]
    pub listen: String,
    /// Pace factor on the real-time clock: 1 = a 1 ms cycle takes 1 ms; 20 = 20 times faster (tests).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// The bench model simulated.
    #[arg(long, value_enum, default_value_t = Model::Pneumatic)]
    pub bench: Model,
    /// Without a frame from the host for this long, the controller ramps to its safe state.
    #[arg(long, default_value_t = 500)]
    pub heartbeat_timeout_ms: u64,
    /// Set points the host may send ahead (credit window).
    #[arg(long, default_value_t = 2000)]
    pub window: u32,
    /// Bench identity reported in the handshake.
    #[arg(long, default_value = "virtual-1")]
    pub name: String,
    /// Write the pacing figures of each run (JSON) to this file.
    #[arg(long)]
    pub pacing_report: Option<PathBuf>,
    /// Fault injection for tests: `stall@N` (after sample N send nothing, keep the socket),
    /// `garbage@N` (after sample N send bytes that are no frame), `version` (answer the
    /// handshake with protocol version 2).
    #[arg(long)]
    pub inject: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Inject {
    Stall(usize),
    Garbage(usize),
    Version,
}

fn parse_inject(s: &str) -> Result<Inject, CliError> {
    let bad = || CliError::Input(format!("--inject: expected stall@N, garbage@N or version, got `{s}`"));
    if s == "version" {
        return Ok(Inject::Version);
    }
    let (k, n) = s.split_once('@').ok_or_else(bad)?;
    let n: usize = n.parse().map_err(|_| bad())?;
    match k {
        "stall" => Ok(Inject::Stall(n)),
        "garbage" => Ok(Inject::Garbage(n)),
        _ => Err(bad()),
    }
}

#[derive(Debug)]
struct Opts {
    speed: f64,
    heartbeat_timeout: Duration,
    window: u32,
    name: String,
    pacing_report: Option<PathBuf>,
    inject: Option<Inject>,
    bench: Bench,
}

/// Runs the controller until killed.
///
/// # Errors
/// Bad flags (exit code 2) or a failure to bind.
pub fn controller(args: ControllerArgs) -> Result<(), CliError> {
    super::init_logging();
    if !(args.speed.is_finite() && args.speed > 0.0 && args.speed <= 1000.0) {
        return Err(CliError::Input(format!("--speed must be within (0, 1000], got {}", args.speed)));
    }
    if !(20..=60_000).contains(&args.heartbeat_timeout_ms) {
        return Err(CliError::Input(format!("--heartbeat-timeout-ms must be within 20..=60000, got {}", args.heartbeat_timeout_ms)));
    }
    if !(100..=1_000_000).contains(&args.window) {
        return Err(CliError::Input(format!("--window must be within 100..=1000000, got {}", args.window)));
    }
    let inject = args.inject.as_deref().map(parse_inject).transpose()?;
    let spec = match args.bench {
        Model::Pneumatic => BenchSpec::Pneumatic { preset: None, params: Default::default() },
        Model::Electric => BenchSpec::Electric { params: Default::default() },
    };
    let bench = spec.build().map_err(|e| CliError::Other(e.into()))?;
    let listener = TcpListener::bind(&args.listen).map_err(|e| CliError::Input(format!("--listen {}: {e}", args.listen)))?;
    let addr = listener.local_addr().map_err(|e| CliError::Other(e.into()))?;
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening on {addr}");
        let _ = out.flush();
    }
    tracing::info!(%addr, speed = args.speed, model = spec.model(), "virtual controller ready");
    let opts = Opts {
        speed: args.speed,
        heartbeat_timeout: Duration::from_millis(args.heartbeat_timeout_ms),
        window: args.window,
        name: args.name,
        pacing_report: args.pacing_report,
        inject,
        bench,
    };
    // One host at a time, like a real board.
    for stream in listener.incoming() {
        match stream {
            Ok(s) => {
                let peer = s.peer_addr().map(|a| a.to_string()).unwrap_or_default();
                tracing::info!(%peer, "host connected");
                match session(s, &opts) {
                    Ok(()) => tracing::info!(%peer, "session ended"),
                    Err(reason) => tracing::warn!(%peer, %reason, "session closed"),
                }
            }
            Err(e) => tracing::warn!(error = %e, "accept failed"),
        }
    }
    Ok(())
}

/// Set points as they arrive, shared by the reader and the control loop.
#[derive(Debug, Default)]
struct Buffer {
    points: VecDeque<Setpoint>,
    /// Index of `points[0]`.
    base: usize,
    /// Set points received in total.
    received: usize,
    /// The `next` of the last CREDIT sent: the host may send up to `credit_next + window`.
    credit_next: usize,
}

#[derive(Debug)]
struct Shared {
    buf: Mutex<Buffer>,
    arrived: Condvar,
    /// Pending stop request (a [`Code`] as u16; 0 = none).
    request: AtomicU16,
    /// The link is gone: stop streaming.
    link_lost: AtomicBool,
    /// Control loop finished.
    finished: AtomicBool,
}

fn now_us(t0: Instant) -> u64 {
    t0.elapsed().as_micros() as u64
}

fn setpoint_of(v: &[f64]) -> Setpoint {
    Setpoint {
        pose: Pose::from_row_slice(&v[SETPOINT_POSE]),
        velocity: Vector6::from_row_slice(&v[SETPOINT_VELOCITY]),
        acceleration: Vector6::from_row_slice(&v[SETPOINT_ACCELERATION]),
    }
}

fn session(stream: TcpStream, opts: &Opts) -> Result<(), String> {
    let (mut rd, wr) = split(stream).map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let close = |wr: &FrameWriter, code: Code, msg: String| {
        let _ = wr.send(&Frame::Error { code, message: msg.clone() });
        wr.shutdown();
        msg
    };
    match rd.read(Duration::from_secs(5)) {
        Ok(Frame::Hello { client }) => tracing::info!(%client, "handshake"),
        Ok(f) => return Err(close(&wr, Code::UnexpectedMessage, format!("expected HELLO, got {}", f.name()))),
        Err(ReadError::Malformed(e)) => return Err(close(&wr, e.code(), format!("handshake: {e}"))),
        Err(e) => return Err(format!("handshake: {e}")),
    }
    let geometry = match &opts.bench {
        Bench::Pneumatic(b) => serde_json::to_string(&b.params().geometry),
        Bench::Electric(b) => serde_json::to_string(&b.params().geometry),
    }
    .map_err(|e| e.to_string())?;
    let limits = opts.bench.leg_limits();
    let band = actuator_band(&opts.bench);
    let welcome = Frame::Welcome(Welcome {
        bench_id: opts.name.clone(),
        model: opts.bench.layout().model.into(),
        geometry_json: geometry,
        min_leg_m: limits.min_length_m,
        max_leg_m: limits.max_length_m,
        max_leg_velocity_m_s: limits.max_velocity_m_s,
        max_leg_acceleration_m_s2: limits.max_acceleration_m_s2,
        actuator_min: band.0,
        actuator_max: band.1,
        sample_rate_hz: 1000.0,
        window: opts.window,
        heartbeat_timeout_ms: opts.heartbeat_timeout.as_millis() as u32,
        channels: ChannelInfo::of_layout(opts.bench.layout()),
    });
    let bytes =
        if opts.inject == Some(Inject::Version) { welcome.encode_version(2) } else { welcome.encode() }.map_err(|e| e.to_string())?;
    wr.send_raw(&bytes).map_err(|e| e.to_string())?;

    let shared = Arc::new(Shared {
        buf: Mutex::new(Buffer::default()),
        arrived: Condvar::new(),
        request: AtomicU16::new(0),
        link_lost: AtomicBool::new(false),
        finished: AtomicBool::new(false),
    });
    let silent = Arc::new(AtomicBool::new(false));
    let hb_stop = Arc::new(AtomicBool::new(false));
    let hb = {
        let (wr, stop, silent) = (wr.clone(), hb_stop.clone(), silent.clone());
        let period = (opts.heartbeat_timeout / 4).max(Duration::from_millis(5));
        std::thread::spawn(move || {
            let mut seq = 0u32;
            while !stop.load(Ordering::Relaxed) {
                if !silent.load(Ordering::Relaxed) && wr.send(&Frame::Heartbeat { seq, time_us: now_us(t0) }).is_err() {
                    break;
                }
                seq = seq.wrapping_add(1);
                std::thread::sleep(period);
            }
        })
    };
    let result = serve_session(&mut rd, &wr, opts, &shared, &silent, t0);
    hb_stop.store(true, Ordering::Relaxed);
    let _ = hb.join();
    wr.shutdown();
    result
}

/// Serves one session after the handshake: LOAD, CHUNKs, START (the control loop in its own
/// thread), STOP/ABORT/E-STOP, until the host leaves or the link is lost (then the loop ramps
/// down by itself to the safe state).
fn serve_session(
    rd: &mut FrameReader,
    wr: &FrameWriter,
    opts: &Opts,
    shared: &Arc<Shared>,
    silent: &Arc<AtomicBool>,
    t0: Instant,
) -> Result<(), String> {
    let mut s = SessionState { opts, shared, wr, load: None, run: None };
    let mut last_heard = Instant::now();
    let poll = Duration::from_millis(10).min(opts.heartbeat_timeout / 4);
    let outcome = loop {
        s.reap_finished_run();
        match rd.read(poll) {
            Ok(f) => {
                last_heard = Instant::now();
                if let Err(why) = s.on_frame(f, silent, t0) {
                    break Err(s.lose(why));
                }
            }
            Err(ReadError::Timeout(_)) => {
                if last_heard.elapsed() > opts.heartbeat_timeout {
                    break Err(s.lose(format!(
                        "no frame from the host for {} ms (heartbeat timeout): safe state",
                        opts.heartbeat_timeout.as_millis()
                    )));
                }
            }
            Err(ReadError::Malformed(e)) => {
                let _ = wr.send(&Frame::Error { code: e.code(), message: e.to_string() });
                break Err(s.lose(format!("malformed frame from the host: {e}")));
            }
            Err(ReadError::Closed) if s.run.as_ref().is_none_or(|h| h.is_finished()) => break Ok(()),
            Err(ReadError::Closed) => break Err(s.lose("the host closed the link".into())),
            Err(ReadError::Io(e)) => break Err(s.lose(format!("socket: {e}"))),
        }
    };
    shared.link_lost.store(true, Ordering::Relaxed);
    shared.arrived.notify_all();
    if let Some(h) = s.run.take() {
        let _ = h.join();
    }
    if let Err(why) = &outcome {
        tracing::warn!(reason = %why, "link lost: at neutral, actuators held (safe state)");
    }
    outcome
}

/// What one session holds between frames: the loaded job and the running control loop.
struct SessionState<'a> {
    opts: &'a Opts,
    shared: &'a Arc<Shared>,
    wr: &'a FrameWriter,
    load: Option<(Load, VirtualSetup)>,
    run: Option<std::thread::JoinHandle<()>>,
}

impl SessionState<'_> {
    /// Link lost: the control loop ramps down by itself, then holds the safe state.
    fn lose(&self, why: String) -> String {
        self.shared.link_lost.store(true, Ordering::Relaxed);
        let _ = self.shared.request.compare_exchange(0, Code::HeartbeatTimeout as u16, Ordering::Relaxed, Ordering::Relaxed);
        self.shared.arrived.notify_all();
        why
    }

    /// After a finished run the session serves on: the host may stop, or load the next job.
    fn reap_finished_run(&mut self) {
        if self.run.as_ref().is_some_and(|h| h.is_finished()) && self.shared.finished.load(Ordering::Relaxed) {
            if let Some(h) = self.run.take() {
                let _ = h.join();
            }
            self.load = None;
        }
    }

    /// Handles one frame from the host; `Err` (why) when the session must end.
    fn on_frame(&mut self, f: Frame, silent: &Arc<AtomicBool>, t0: Instant) -> Result<(), String> {
        match f {
            Frame::Heartbeat { .. } => {}
            Frame::Load(l) if self.load.is_none() && self.run.is_none() => self.on_load(l),
            Frame::Chunk(Chunk { first, values }) if self.load.is_some() => self.on_chunk(first, &values)?,
            Frame::Start if self.run.is_none() => self.on_start(silent, t0),
            Frame::Stop => request(self.shared, Code::StopRequested),
            Frame::Abort { code } => request(self.shared, if code == Code::Ok { Code::AbortRequested } else { code }),
            Frame::EStop => {
                tracing::warn!("emergency stop");
                request(self.shared, Code::EmergencyStop);
                if self.run.is_none() {
                    let _ = self.wr.send(&status(State::Safe, Code::EmergencyStop, 0, "emergency stop: safe state"));
                }
            }
            other => {
                let msg = format!("unexpected {} in this state", other.name());
                let _ = self.wr.send(&Frame::Error { code: Code::UnexpectedMessage, message: msg.clone() });
                return Err(msg);
            }
        }
        Ok(())
    }

    /// LOAD: checks the setup and the rate (an ERROR frame, and the session serves on, when
    /// they do not fit this bench), clears the buffer, and grants the first credit.
    fn on_load(&mut self, l: Load) {
        let setup: VirtualSetup = match serde_json::from_str(&l.setup_json) {
            Ok(s) => s,
            Err(e) => {
                let _ = self.wr.send(&Frame::Error { code: Code::BadSetup, message: format!("setup: {e}") });
                return;
            }
        };
        if (l.sample_rate_hz - 1000.0).abs() > 1e-9 || l.total == 0 {
            let _ = self.wr.send(&Frame::Error {
                code: Code::BadSetup,
                message: format!("this bench runs at 1000 Hz with at least one set point; got {} Hz, {}", l.sample_rate_hz, l.total),
            });
            return;
        }
        *self.shared.buf.lock().unwrap_or_else(|e| e.into_inner()) = Buffer::default();
        self.shared.request.store(0, Ordering::Relaxed);
        self.shared.finished.store(false, Ordering::Relaxed);
        tracing::info!(job = l.job_id, samples = l.total, "trajectory loaded");
        let _ = self.wr.send(&Frame::Credit { next: 0, window: self.opts.window });
        let _ = self.wr.send(&status(State::Loaded, Code::Ok, 0, "loaded"));
        self.load = Some((l, setup));
    }

    /// CHUNK: appends its set points to the buffer; `Err` when it is out of order or over the
    /// credit window.
    fn on_chunk(&mut self, first: u32, values: &[f64]) -> Result<(), String> {
        let total = self.load.as_ref().map_or(0, |l| l.0.total as usize);
        let mut b = self.shared.buf.lock().unwrap_or_else(|e| e.into_inner());
        let n = values.len() / SETPOINT_VALUES;
        let allowed = b.credit_next + self.opts.window as usize;
        if first as usize != b.received || b.received + n > total || b.received + n > allowed {
            return Err(format!(
                "chunk {first}+{n} out of order or over the window (expected {}, window up to {allowed}, total {total})",
                b.received
            ));
        }
        b.points.extend(values.chunks_exact(SETPOINT_VALUES).map(setpoint_of));
        b.received += n;
        drop(b);
        self.shared.arrived.notify_all();
        Ok(())
    }

    /// START: the control loop, in its own thread (an ERROR frame when nothing is loaded).
    fn on_start(&mut self, silent: &Arc<AtomicBool>, t0: Instant) {
        let Some((l, setup)) = self.load.clone() else {
            let _ = self.wr.send(&Frame::Error { code: Code::UnexpectedMessage, message: "START before LOAD".into() });
            return;
        };
        let (shared, wr, silent) = (self.shared.clone(), self.wr.clone(), silent.clone());
        let o = self.opts;
        let cfg = RunCfg { speed: o.speed, window: o.window, inject: o.inject, pacing_report: o.pacing_report.clone() };
        self.run = Some(std::thread::spawn(move || control_loop(&l, &setup, &cfg, &shared, &wr, &silent, t0)));
    }
}

fn request(shared: &Shared, code: Code) {
    // An e-stop overrides any earlier request; others keep the first.
    if code == Code::EmergencyStop {
        shared.request.store(code as u16, Ordering::Relaxed);
    } else {
        let _ = shared.request.compare_exchange(0, code as u16, Ordering::Relaxed, Ordering::Relaxed);
    }
    shared.arrived.notify_all();
}

fn status(state: State, code: Code, samples: u32, message: &str) -> Frame {
    Frame::Status { state, code, samples, message: message.into() }
}

#[derive(Debug, Clone)]
struct RunCfg {
    speed: f64,
    window: u32,
    inject: Option<Inject>,
    pacing_report: Option<PathBuf>,
}

/// Why the loop is ramping down.
#[derive(Debug, Clone, Copy)]
struct Abort {
    code: Code,
    ramp: Ramp,
}

/// The streamed trajectory: set points from the buffer, the ramp once aborted.
struct Streamed<'a> {
    shared: &'a Shared,
    total: usize,
    dt_s: f64,
    limits: frame::AbortLimits,
    neutral: Pose,
    /// Wall-clock deadline of cycle 0 (set by the observer).
    start: &'a std::cell::Cell<Option<Instant>>,
    period: Duration,
    abort: &'a std::cell::Cell<Option<Abort>>,
    /// Set by the observer when an abort limit trips.
    tripped: &'a std::cell::Cell<Option<Code>>,
    last: std::cell::Cell<Setpoint>,
}

impl Streamed<'_> {
    fn begin_abort(&self, code: Code, t_s: f64) {
        if self.abort.get().is_some() {
            return;
        }
        let ramp_s = if code == Code::EmergencyStop { self.limits.ramp_s.min(0.25) } else { self.limits.ramp_s };
        let ramp = Ramp::new(&self.last.get(), self.neutral, t_s, ramp_s);
        tracing::warn!(code = %code, t_s, ramp_s, "abort: ramping to neutral");
        self.abort.set(Some(Abort { code, ramp }));
    }
}

impl Trajectory for Streamed<'_> {
    fn setpoint(&self, t_s: f64) -> Setpoint {
        let k = (t_s / self.dt_s).round() as usize;
        if let Some(c) = self.tripped.take() {
            self.begin_abort(c, t_s);
        }
        let req = self.shared.request.load(Ordering::Relaxed);
        if req != 0 {
            self.begin_abort(Code::from_u16(req), t_s);
        }
        if let Some(a) = self.abort.get() {
            if a.code == Code::EmergencyStop || req == Code::EmergencyStop as u16 {
                // An e-stop during a slower ramp shortens it from where it is.
                if a.code != Code::EmergencyStop {
                    let from = a.ramp.setpoint(t_s);
                    let ramp = Ramp::new(&from, self.neutral, t_s, self.limits.ramp_s.min(0.25));
                    self.abort.set(Some(Abort { code: Code::EmergencyStop, ramp }));
                }
            }
            let sp = self.abort.get().map_or(self.last.get(), |a| a.ramp.setpoint(t_s));
            self.last.set(sp);
            return sp;
        }
        // Wait for set point k until this cycle's deadline; past it, the buffer has run dry.
        let deadline = self.start.get().map(|s| s + self.period.mul_f64(k as f64));
        let mut b = self.shared.buf.lock().unwrap_or_else(|e| e.into_inner());
        while k >= b.base + b.points.len() && k < self.total && !self.shared.link_lost.load(Ordering::Relaxed) {
            let wait = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => Duration::from_secs(5),
            };
            if wait.is_zero() {
                break;
            }
            b = self.shared.arrived.wait_timeout(b, wait).unwrap_or_else(|e| e.into_inner()).0;
        }
        while b.base < k && !b.points.is_empty() {
            b.points.pop_front();
            b.base += 1;
        }
        let got = (b.base == k).then(|| b.points.front().copied()).flatten();
        drop(b);
        match got {
            Some(sp) => {
                self.last.set(sp);
                sp
            }
            None => {
                let code = if self.shared.link_lost.load(Ordering::Relaxed) { Code::HeartbeatTimeout } else { Code::Underrun };
                self.begin_abort(code, t_s);
                let sp = self.abort.get().map_or(self.last.get(), |a| a.ramp.setpoint(t_s));
                self.last.set(sp);
                sp
            }
        }
    }

    fn duration_s(&self) -> f64 {
        (self.total - 1) as f64 * self.dt_s
    }
}

/// Paces the loop, checks the abort limits, streams the samples.
struct Pacer<'a> {
    start: &'a std::cell::Cell<Option<Instant>>,
    period: Duration,
    t0: Instant,
    wr: &'a FrameWriter,
    shared: &'a Shared,
    silent: &'a AtomicBool,
    inject: Option<Inject>,
    window: u32,
    channels: u16,
    batch_ts: Vec<u64>,
    batch_values: Vec<f64>,
    batch_first: usize,
    last_flush: Instant,
    lateness_us: Vec<f64>,
    prev_at: Option<Instant>,
    intervals_us: Vec<f64>,
    missed: usize,
    // Abort-limit checks.
    hex: &'a hexbench_sim::Hexapod,
    traj: &'a Streamed<'a>,
    limits: frame::AbortLimits,
    layout: &'static hexbench_core::BenchLayout,
    neutral: Pose,
    abort: &'a std::cell::Cell<Option<Abort>>,
    tripped: &'a std::cell::Cell<Option<Code>>,
    trip_detail: Option<String>,
    dt_s: f64,
    sent_garbage: bool,
}

impl Pacer<'_> {
    fn flush(&mut self) {
        let n = self.batch_ts.len();
        if n == 0 {
            return;
        }
        if self.silent.load(Ordering::Relaxed) {
            self.batch_ts.clear();
            self.batch_values.clear();
        } else {
            let f = Frame::Samples(Samples {
                first: self.batch_first as u32,
                channels: self.channels,
                timestamps_us: std::mem::take(&mut self.batch_ts),
                values: std::mem::take(&mut self.batch_values),
            });
            let next = (self.batch_first + n) as u32;
            self.shared.buf.lock().unwrap_or_else(|e| e.into_inner()).credit_next = next as usize;
            if self.wr.send(&f).is_err() || self.wr.send(&Frame::Credit { next, window: self.window }).is_err() {
                self.shared.link_lost.store(true, Ordering::Relaxed);
                let _ = self.shared.request.compare_exchange(0, Code::HeartbeatTimeout as u16, Ordering::Relaxed, Ordering::Relaxed);
            }
        }
        self.batch_first += n;
        self.last_flush = Instant::now();
    }
}

impl CycleObserver for Pacer<'_> {
    fn cycle(&mut self, step: usize, measured: &[f64]) -> bool {
        let start = *self.start.get().get_or_insert_with(Instant::now);
        self.start.set(Some(start));
        // Sleep until this cycle's deadline, spinning the last 100 µs.
        let deadline = start + self.period.mul_f64(step as f64);
        loop {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            let left = deadline - now;
            if left > Duration::from_micros(150) {
                std::thread::sleep(left - Duration::from_micros(100));
            } else {
                std::hint::spin_loop();
            }
        }
        let now = Instant::now();
        let late = now.saturating_duration_since(deadline);
        self.lateness_us.push(late.as_secs_f64() * 1e6);
        if late > self.period {
            self.missed += 1;
        }
        if let Some(p) = self.prev_at {
            self.intervals_us.push((now - p).as_secs_f64() * 1e6);
        }
        self.prev_at = Some(now);
        // Abort limits, checked every cycle against the commanded set point of this cycle.
        if self.abort.get().is_none() && self.tripped.get().is_none() {
            let sp = self.traj.last.get();
            let legs_cmd = self.hex.leg_lengths(&sp.pose);
            let legs = self.layout.legs();
            let track = (0..6).map(|i| (legs_cmd[i] - measured[legs.at(i)]).abs()).fold(0.0, f64::max);
            let amp = crate::link::response_amplitude_m(self.layout, measured, &self.neutral);
            let act = &measured[self.layout.actuators().range()];
            let t = step as f64 * self.dt_s;
            if amp > self.limits.amplitude_m {
                let (v, lim) = crate::link::value_vs_limit(amp, self.limits.amplitude_m);
                self.trip_detail = Some(format!("response amplitude {v} m over {lim} m at t = {t:.3} s"));
                self.tripped.set(Some(Code::AbortAmplitude));
            } else if track > self.limits.tracking_error_m {
                let (v, lim) = crate::link::value_vs_limit(track, self.limits.tracking_error_m);
                self.trip_detail = Some(format!("tracking error {v} m over {lim} m at t = {t:.3} s"));
                self.tripped.set(Some(Code::AbortTracking));
            } else if let Some(v) = act.iter().find(|v| **v < self.limits.actuator_min || **v > self.limits.actuator_max) {
                self.trip_detail = Some(format!(
                    "actuator reading {v:.1} out of [{}, {}] at t = {t:.3} s",
                    self.limits.actuator_min, self.limits.actuator_max
                ));
                self.tripped.set(Some(Code::AbortActuator));
            }
            if let Some(d) = &self.trip_detail {
                tracing::warn!(detail = %d, "abort limit");
            }
        }
        self.batch_ts.push(now_us(self.t0));
        self.batch_values.extend_from_slice(measured);
        match self.inject {
            Some(Inject::Stall(n)) if step >= n => self.silent.store(true, Ordering::Relaxed),
            Some(Inject::Garbage(n)) if step >= n && !self.sent_garbage => {
                self.flush();
                self.sent_garbage = true;
                let _ = self.wr.send_raw(b"\x00\x01garbage that is no frame\xff\xfe");
            }
            _ => {}
        }
        if self.batch_ts.len() >= 500 || self.last_flush.elapsed() >= Duration::from_millis(10) {
            self.flush();
        }
        // Stop once a ramp has reached neutral.
        let t = step as f64 * self.dt_s;
        !self.abort.get().is_some_and(|a| a.ramp.done(t))
    }
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn control_loop(l: &Load, setup: &VirtualSetup, cfg: &RunCfg, shared: &Shared, wr: &FrameWriter, silent: &AtomicBool, t0: Instant) {
    let fail = |msg: String| {
        tracing::error!(reason = %msg, "control loop failed");
        let _ = wr.send(&status(State::Aborted, Code::ControllerFault, 0, &msg));
        shared.finished.store(true, Ordering::Relaxed);
    };
    let bench = match setup.bench.build() {
        Ok(b) => b,
        Err(e) => return fail(format!("setup: {e}")),
    };
    let dt_s = 1.0 / l.sample_rate_hz;
    if let Err(e) = setup.payload.validate("setup.payload", (l.total as f64 - 1.0) * dt_s, l.sample_rate_hz / 2.0) {
        return fail(format!("setup: {e}"));
    }
    let period = Duration::from_secs_f64(dt_s / cfg.speed);
    let start = std::cell::Cell::new(None);
    let abort = std::cell::Cell::new(None);
    let tripped = std::cell::Cell::new(None);
    let neutral = bench.hexapod().neutral_pose();
    let traj = Streamed {
        shared,
        total: l.total as usize,
        dt_s,
        limits: l.limits,
        neutral,
        start: &start,
        period,
        abort: &abort,
        tripped: &tripped,
        last: std::cell::Cell::new(Setpoint { pose: neutral, velocity: Vector6::zeros(), acceleration: Vector6::zeros() }),
    };
    let channels = bench.layout().len() as u16;
    let mut pacer = Pacer {
        start: &start,
        period,
        t0,
        wr,
        shared,
        silent,
        inject: cfg.inject,
        window: cfg.window,
        channels,
        batch_ts: Vec::with_capacity(512),
        batch_values: Vec::with_capacity(512 * channels as usize),
        batch_first: 0,
        last_flush: Instant::now(),
        lateness_us: Vec::with_capacity(l.total as usize),
        prev_at: None,
        intervals_us: Vec::with_capacity(l.total as usize),
        missed: 0,
        hex: bench.hexapod(),
        traj: &traj,
        limits: l.limits,
        layout: bench.layout(),
        neutral,
        abort: &abort,
        tripped: &tripped,
        trip_detail: None,
        dt_s,
        sent_garbage: false,
    };
    let _ = wr.send(&status(State::Running, Code::Ok, 0, "running"));
    let opts = RunOptions { sample_rate_hz: l.sample_rate_hz, noise_scale: setup.noise_scale, seed: setup.seed, record_truth: false };
    let out = bench.run_observed(&setup.payload, &traj, &opts, &mut |_| true, &mut pacer);
    pacer.flush();
    let samples = pacer.batch_first as u32;
    let (mut late, mut iv) = (std::mem::take(&mut pacer.lateness_us), std::mem::take(&mut pacer.intervals_us));
    let report = serde_json::json!({
        "samples": late.len(),
        "speed": cfg.speed,
        "period_us": period.as_secs_f64() * 1e6,
        "interval_us": {"p50": percentile(&mut iv, 0.5), "p99": percentile(&mut iv, 0.99), "max": iv.last().copied().unwrap_or(0.0)},
        "lateness_us": {"p50": percentile(&mut late, 0.5), "p99": percentile(&mut late, 0.99), "max": late.last().copied().unwrap_or(0.0)},
        "missed_cycles": pacer.missed,
    });
    tracing::info!(pacing = %report, "run ended");
    if let Some(p) = &cfg.pacing_report
        && let Err(e) = std::fs::write(p, serde_json::to_string_pretty(&report).unwrap_or_default())
    {
        tracing::warn!(error = %e, path = %p.display(), "pacing report not written");
    }
    match out {
        Err(e) => {
            fail(format!("control loop: {e}"));
            return;
        }
        Ok(o) if o.completed && abort.get().is_none() => {
            let _ = wr.send(&status(State::Done, Code::Ok, samples, "trajectory complete"));
        }
        Ok(_) => {
            let code = abort.get().map_or(Code::AbortRequested, |a| a.code);
            let safe = matches!(code, Code::EmergencyStop | Code::HeartbeatTimeout);
            let detail = pacer.trip_detail.clone().unwrap_or_else(|| format!("{code:?}"));
            let msg = format!("ramped to neutral after {detail}");
            tracing::warn!(code = %code, %msg, "run aborted");
            let _ = wr.send(&status(if safe { State::Safe } else { State::Aborted }, code, samples, &msg));
        }
    }
    shared.finished.store(true, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inject_flags_parse() {
        assert_eq!(parse_inject("stall@100").unwrap(), Inject::Stall(100));
        assert_eq!(parse_inject("garbage@5").unwrap(), Inject::Garbage(5));
        assert_eq!(parse_inject("version").unwrap(), Inject::Version);
        assert!(parse_inject("boom").is_err() && parse_inject("stall@x").is_err());
    }
}
