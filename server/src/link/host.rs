//! The host side of the link: runs one job on a networked controller (blocking; call it from
//! a blocking thread). Handshake, limit check against what the bench reported, trajectory
//! streamed in chunks inside the credit window, samples back, heartbeats both ways, the
//! service-side abort limits, stop/abort/e-stop, and a clear reason when the link drops.

use std::net::{TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use hexbench_core::BenchLayout;
use hexbench_core::layout::COMMANDS;
use hexbench_sim::excitation::{LegLimits, check_profile};
use hexbench_sim::output::RunStats;
use hexbench_sim::trajectory::Trajectory;
use hexbench_sim::{Geometry, Hexapod, RunOutput, Signal, ValidJob};

use super::conn::{ReadError, split};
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
        let p = self.layout.pose().start;
        let amp =
            ((row[p] - self.neutral[0]).powi(2) + (row[p + 1] - self.neutral[1]).powi(2) + (row[p + 2] - self.neutral[2]).powi(2)).sqrt();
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
    let stream = connect(&cfg.addr)?;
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
    let rate = job.spec().sample_rate_hz;
    let dt = 1.0 / rate;
    let n = job.sample_count();
    let limits = cfg.abort.limits((welcome.actuator_min, welcome.actuator_max));
    let setup = VirtualSetup {
        bench: job.spec().bench.clone(),
        payload: job.spec().payload.clone(),
        noise_scale: job.spec().noise.scale,
        seed: job.spec().seed,
    };
    let setup_json = serde_json::to_string(&setup).map_err(|e| hs(e.to_string()))?;
    wr.send(&Frame::Load(Load { job_id: job_id as u64, total: n as u32, sample_rate_hz: rate, limits, setup_json }))
        .map_err(|e| hs(e.to_string()))?;

    let hex = job.bench().hexapod().clone();
    let neutral = hex.neutral_pose();
    let layout = job.bench().layout();
    let nch = layout.len();
    let (legs, act) = (layout.legs(), layout.actuators());
    let watch = Watch { limits, layout, neutral };
    let mut values: Vec<Vec<f64>> = (0..nch).map(|_| Vec::with_capacity(n)).collect();
    let mut commands: Vec<Vec<f64>> = (0..6).map(|_| Vec::with_capacity(n)).collect();
    let mut legs_cmd: Vec<[f64; 6]> = Vec::with_capacity(n);
    let mut sent = 0usize;
    let mut allowed = 0usize;
    let mut received = 0usize;
    let mut stats = RunStats { actuator_range: (f64::INFINITY, f64::NEG_INFINITY), ..RunStats::default() };
    let mut last_heard = Instant::now();
    let mut last_hb = Instant::now();
    let mut hb_seq = 0u32;
    let t0 = Instant::now();
    let mut started = false;
    let mut stop_sent = false;
    let mut estop_sent = false;
    let mut abort_sent: Option<String> = None;
    let mut finished_ok = false;
    let mut failure: Option<String> = None;
    let mut last_progress = Instant::now();
    let hb_period = (cfg.heartbeat_timeout / 5).max(Duration::from_millis(10));
    let lost = |received: usize, why: String| format!("bench link lost at t = {:.3} s: {why}", received as f64 * dt);

    loop {
        // Stream set points up to the window.
        while sent < n && sent < allowed {
            let m = CHUNK.min(n - sent).min(allowed - sent);
            let mut v = Vec::with_capacity(m * SETPOINT_VALUES);
            for k in sent..sent + m {
                let sp = job.profile().setpoint(k as f64 * dt);
                v.extend(sp.pose.iter().chain(sp.velocity.iter()).chain(sp.acceleration.iter()));
            }
            if let Err(e) = wr.send(&Frame::Chunk(Chunk { first: sent as u32, values: v })) {
                failure = Some(lost(received, format!("sending set points: {e}")));
                break;
            }
            sent += m;
        }
        if failure.is_some() {
            break;
        }
        if !started && allowed > 0 && (sent == n || sent >= allowed) {
            if let Err(e) = wr.send(&Frame::Start) {
                failure = Some(lost(received, format!("sending START: {e}")));
                break;
            }
            started = true;
        }
        if last_hb.elapsed() >= hb_period {
            last_hb = Instant::now();
            hb_seq = hb_seq.wrapping_add(1);
            let _ = wr.send(&Frame::Heartbeat { seq: hb_seq, time_us: t0.elapsed().as_micros() as u64 });
        }
        if flags.estop.load(Ordering::Relaxed) && !estop_sent {
            estop_sent = true;
            tracing::warn!(job = job_id, "emergency stop sent to the bench");
            let _ = wr.send(&Frame::EStop);
        }
        if last_progress.elapsed() >= Duration::from_millis(100) {
            last_progress = Instant::now();
            if !progress(received as f64 / n as f64) && !stop_sent {
                stop_sent = true;
                let _ = wr.send(&Frame::Stop);
            }
        }
        match rd.read(Duration::from_millis(20)) {
            Ok(f) => {
                last_heard = Instant::now();
                match f {
                    Frame::Heartbeat { .. } => {}
                    Frame::Credit { next, window } => allowed = allowed.max(next as usize + window as usize).min(n),
                    Frame::Samples(s) => {
                        if s.first as usize != received || s.channels as usize != nch {
                            failure = Some(lost(received, format!("samples out of order: got {} expected {received}", s.first)));
                            break;
                        }
                        for (k, row) in s.values.chunks_exact(nch).enumerate() {
                            let idx = received + k;
                            if idx >= n {
                                break;
                            }
                            for (c, v) in row.iter().enumerate() {
                                values[c].push(*v);
                            }
                            let sp = job.profile().setpoint(idx as f64 * dt);
                            for d in 0..6 {
                                commands[d].push(sp.pose[d] - neutral[d]);
                            }
                            let lc = hex.leg_lengths(&sp.pose);
                            let lc = [lc[0], lc[1], lc[2], lc[3], lc[4], lc[5]];
                            for i in 0..6 {
                                stats.max_leg_error_m = stats.max_leg_error_m.max((lc[i] - row[legs.at(i)]).abs());
                            }
                            for v in &row[act.range()] {
                                stats.actuator_range.0 = stats.actuator_range.0.min(*v);
                                stats.actuator_range.1 = stats.actuator_range.1.max(*v);
                            }
                            legs_cmd.push(lc);
                            if abort_sent.is_none()
                                && !stop_sent
                                && let Some((code, why)) = watch.check(&lc, row, idx as f64 * dt)
                            {
                                tracing::warn!(job = job_id, reason = %why, "service-side abort limit: abort sent");
                                let _ = wr.send(&Frame::Abort { code });
                                abort_sent = Some(why);
                            }
                        }
                        received = values[0].len();
                    }
                    Frame::Status { state: State::Done, .. } => {
                        finished_ok = true;
                        break;
                    }
                    Frame::Status { state: State::Aborted | State::Safe, code, message, .. } => {
                        if !(stop_sent && code == Code::StopRequested) {
                            failure = Some(match (&abort_sent, code) {
                                (Some(why), _) => format!("aborted (service-side limit): {why}; the bench {message}"),
                                (None, Code::EmergencyStop) => {
                                    format!("emergency stop at t = {:.3} s; the bench {message}", received as f64 * dt)
                                }
                                (None, _) => format!("aborted by the bench at t = {:.3} s ({code}): {message}", received as f64 * dt),
                            });
                        }
                        break;
                    }
                    Frame::Status { .. } => {}
                    Frame::Error { code, message } => {
                        failure = Some(lost(received, format!("the controller reported {code}: {message}")));
                        break;
                    }
                    other => {
                        let why = format!("unexpected {} from the controller", other.name());
                        tracing::warn!(job = job_id, reason = %why, "bench link closed");
                        failure = Some(lost(received, why));
                        break;
                    }
                }
            }
            Err(ReadError::Timeout(_)) => {
                if last_heard.elapsed() > cfg.heartbeat_timeout {
                    failure = Some(lost(
                        received,
                        format!("no frame from the controller for {} ms (heartbeat timeout)", cfg.heartbeat_timeout.as_millis()),
                    ));
                    break;
                }
            }
            Err(ReadError::Malformed(e)) => {
                let _ = wr.send(&Frame::Error { code: e.code(), message: e.to_string() });
                failure = Some(lost(received, format!("malformed frame from the controller: {e}")));
                break;
            }
            Err(ReadError::Closed) => {
                failure = Some(lost(received, "the controller closed the connection".into()));
                break;
            }
            Err(ReadError::Io(e)) => {
                failure = Some(lost(received, format!("socket: {e}")));
                break;
            }
        }
    }
    if let Some(f) = &failure {
        tracing::warn!(job = job_id, reason = %f, samples = received, "bench run failed");
    }
    wr.shutdown();
    stats.cycles = received;
    let completed = finished_ok && received == n && failure.is_none();
    if finished_ok && received != n && failure.is_none() {
        failure = Some(format!("the bench reported done after {received} of {n} samples"));
    }
    let channels =
        layout.channels.iter().zip(values).map(|(c, samples)| Signal { name: c.name.into(), unit: c.unit.into(), samples }).collect();
    let commands = COMMANDS.iter().zip(commands).map(|(c, samples)| Signal { name: c.name.into(), unit: c.unit.into(), samples }).collect();
    if completed {
        progress(1.0);
    }
    Ok(LinkRun {
        output: RunOutput { sample_rate_hz: rate, channels, commands, truth: Vec::new(), completed, stats },
        failure,
        bench: welcome.bench_id,
    })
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
