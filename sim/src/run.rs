//! One run of a bench: the options, the payload models, the sample loop both benches share,
//! and the Runge-Kutta integrator.
//!
//! A bench plugs into the loop by implementing [`Plant`]; [`run`] does the rest. Per sample
//! (control cycle) `k`, at `t = k / sample_rate_hz`:
//!
//! 1. report progress (about every 0.1 s of simulated time; the callback may cancel);
//! 2. parts whose onset has come work loose ([`work_loose`]);
//! 3. the sensors are read at the sample instant ([`Plant::sense`]) and the measured pose is
//!    forward kinematics of the measured legs, warm-started from the previous sample
//!    ([`MeasuredPose`]);
//! 4. the set point of the cycle is fetched and the controllers run ([`Plant::control`]);
//! 5. the plant is advanced over the cycle in `substeps` classical RK4 steps ([`rk4_step`]),
//!    with what the bench holds over each step ([`Plant::hold`]) and its
//!    [`Plant::derivative`];
//! 6. the cycle's row is recorded and handed to the observer (if any), which may end the run;
//! 7. the state is checked for divergence ([`Plant::end_cycle`]).
//!
//! The arithmetic of every step is the bench's own (the state type's [`PlantState`] axpy
//! operations, the bench's derivative): the loop only orders the steps.

use nalgebra::{Matrix3, Vector3, Vector6};

use crate::error::SimError;
use crate::kinematics::{FkOptions, Hexapod, LegState, Pose};
use crate::mechanics::{MechState, Mechanics, PartModel, PartState, STANDARD_GRAVITY_M_S2};
use crate::output::{CycleObserver, RunOutput, RunStats, Signal};
use crate::payload::{MAX_LOOSE_PARTS, MassProperties, Payload};
use crate::sensors::NoiseSource;
use crate::trajectory::{Setpoint, Trajectory};

/// Options of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Sample rate = control rate, in Hz.
    pub sample_rate_hz: f64,
    /// Factor on every sensor noise (1 = the bench's own noise).
    pub noise_scale: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Also record simulator truth channels (tests and diagnostics only).
    pub record_truth: bool,
}

/// Mechanics of a payload on a plate: the true plant (with loose parts) and the
/// controller's rigid model (every part merged, as the operator knows only the total).
#[derive(Debug)]
pub(crate) struct PayloadModels {
    /// The true plant: carrier (plate + body P) and the loose parts on their mounts.
    pub plant: Mechanics,
    /// The nominal rigid model the controllers are designed on.
    pub nominal: Mechanics,
    /// Per part slot, when it works loose (s): `None` loose from the start,
    /// `Some(f64::INFINITY)` never (a rigid part).
    pub onset_s: [Option<f64>; MAX_LOOSE_PARTS],
}

/// The carrier (plate and the payload's rigid body P, without its loose parts) of a payload
/// on a plate whose tool centre point is `tcp` (in the platform frame), about the tcp.
pub(crate) fn rigid_carrier(plate: MassProperties, tcp: Vector3<f64>, payload: &Payload) -> MassProperties {
    let p_inertia = payload.inertia_kg_m2.unwrap_or_else(|| crate::payload::steel_cube_inertia(payload.mass_kg));
    let body_p = MassProperties::new(payload.mass_kg, Vector3::from(payload.cog_m), p_inertia);
    let mut carrier = plate.merge(&body_p);
    carrier.cog_m -= tcp;
    carrier
}

/// The payload models of a payload on a plate whose tool centre point is `tcp` (in the
/// platform frame): parts with an onset, and rigid parts, start locked to the carrier.
pub(crate) fn payload_models(plate: MassProperties, tcp: Vector3<f64>, payload: &Payload) -> PayloadModels {
    let g = Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2);
    let carrier = rigid_carrier(plate, tcp, payload);
    let parts: Vec<PartModel> = payload
        .loose_parts
        .iter()
        .map(|lp| PartModel {
            mount_m: Vector3::from(lp.position_m) - tcp,
            mass_kg: lp.mass_kg,
            inertia_kg_m2: Matrix3::from_diagonal(&Vector3::from(lp.inertia())),
            stiffness: lp.stiffness(),
            damping: lp.damping(),
            gap_m: lp.gap_m.unwrap_or(0.0),
        })
        .collect();
    let mut plant = Mechanics::new(carrier, &parts, g);
    let mut onset_s = [None; MAX_LOOSE_PARTS];
    for (k, lp) in payload.loose_parts.iter().enumerate() {
        if lp.rigid {
            plant.set_loose(k, false);
            onset_s[k] = Some(f64::INFINITY);
        } else if let Some(t) = lp.onset_s.filter(|t| *t > 0.0) {
            plant.set_loose(k, false);
            onset_s[k] = Some(t);
        }
    }
    let all = parts.iter().fold(carrier, |b, p| b.merge(&p.rigid_mass()));
    PayloadModels { plant, nominal: Mechanics::new(all, &[], g), onset_s }
}

/// A state the integrator advances: the mechanics plus the bench's own states (pressures and
/// spools, or winding currents). The two operations are the only arithmetic [`rk4_step`] does
/// on states; each bench writes them once, element by element.
pub(crate) trait PlantState: Copy + Default {
    /// The mechanical part of the state.
    fn mech(&self) -> &MechState;
    /// The mechanical part of the state, to change.
    fn mech_mut(&mut self) -> &mut MechState;
    /// `self = s + h d` over the platform, the first `parts` part slots and the bench's own
    /// states (other part slots are left as they are).
    fn set_axpy(&mut self, s: &Self, d: &Self, h: f64, parts: usize);
    /// `self += h d`, over the same elements as [`PlantState::set_axpy`].
    fn add_scaled(&mut self, d: &Self, h: f64, parts: usize);
}

/// `out = s + h d` for the platform and the first `parts` part slots of a mechanical state.
#[inline(always)]
pub(crate) fn mech_set_axpy(out: &mut MechState, s: &MechState, d: &MechState, h: f64, parts: usize) {
    out.q = s.q + d.q * h;
    out.qd = s.qd + d.qd * h;
    for k in 0..parts {
        out.parts[k].q = s.parts[k].q + d.parts[k].q * h;
        out.parts[k].qd = s.parts[k].qd + d.parts[k].qd * h;
    }
}

/// `s += h d` for the platform and the first `parts` part slots of a mechanical state.
#[inline(always)]
pub(crate) fn mech_add_scaled(s: &mut MechState, d: &MechState, h: f64, parts: usize) {
    s.q += d.q * h;
    s.qd += d.qd * h;
    for k in 0..parts {
        s.parts[k].q += d.parts[k].q * h;
        s.parts[k].qd += d.parts[k].qd * h;
    }
}

/// Stage derivatives and the stage state of [`rk4_step`], allocated once per run.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Rk4Buffers<S> {
    k: [S; 4],
    stage: S,
}

/// One classical fourth-order Runge-Kutta step of length `h` over `s`:
///
/// ```text
/// k1 = f(s), k2 = f(s + h/2 k1), k3 = f(s + h/2 k2), k4 = f(s + h k3),
/// s += h/6 k1 + h/3 k2 + h/3 k3 + h/6 k4   (added in this order)
/// ```
///
/// `derivative(stage, x, d)` writes `d = f(x)` for stage `0..4`; stage 0 is `s` itself, so a
/// derivative may reuse what it already computed for the state at the start of the step.
pub(crate) fn rk4_step<S: PlantState>(
    s: &mut S,
    h: f64,
    parts: usize,
    buf: &mut Rk4Buffers<S>,
    mut derivative: impl FnMut(usize, &S, &mut S),
) {
    derivative(0, s, &mut buf.k[0]);
    for (stage, hs) in [(1, h / 2.0), (2, h / 2.0), (3, h)] {
        buf.stage.set_axpy(s, &buf.k[stage - 1], hs, parts);
        derivative(stage, &buf.stage, &mut buf.k[stage]);
    }
    s.add_scaled(&buf.k[0], h / 6.0, parts);
    s.add_scaled(&buf.k[1], h / 3.0, parts);
    s.add_scaled(&buf.k[2], h / 3.0, parts);
    s.add_scaled(&buf.k[3], h / 6.0, parts);
}

/// What the sensors gave at one sample instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Measured<A> {
    /// Measured leg lengths, m.
    pub legs_m: Vector6<f64>,
    /// The bench's actuator readings (pressures or phase currents).
    pub actuators: A,
    /// Measured pose: forward kinematics of `legs_m`.
    pub pose: Pose,
}

/// The channels a run records, as a bench lays them out (see each bench's `channels`
/// module): measured channels in row order, commands per DOF, and truth on request.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Channels {
    /// Measured channels, in the order of the bench's row.
    pub measured: Vec<Signal>,
    /// Commanded motion per DOF relative to the neutral pose (`cmd_x .. cmd_yaw`).
    pub commands: Vec<Signal>,
    /// Simulator truth (empty unless asked for).
    pub truth: Vec<Signal>,
}

impl Channels {
    /// Appends one sample: the measured row (in channel order) and the command.
    #[inline(always)]
    fn push(&mut self, row: &[f64], command: &Vector6<f64>) {
        for (c, v) in self.measured.iter_mut().zip(row) {
            c.samples.push(*v);
        }
        for (c, v) in self.commands.iter_mut().zip(command.iter()) {
            c.samples.push(*v);
        }
    }
}

/// A bench as the run loop sees it. Each method is one step of the loop (module doc); the
/// bench keeps what lives from cycle to cycle (controllers, filters, sensor models) in its
/// [`Plant::Cycle`].
pub(crate) trait Plant {
    /// The state [`rk4_step`] integrates.
    type State: PlantState;
    /// Controllers, filters and sensor memories, from one cycle to the next.
    type Cycle;
    /// The actuator readings of one sample.
    type Actuators: Copy;
    /// One sample of every measured channel, in channel order.
    type Row: AsRef<[f64]>;
    /// What the bench holds over one integration step (commands, frozen matrices).
    type Held;

    /// The kinematic model.
    fn hexapod(&self) -> &Hexapod;
    /// The plate (everything on the platform besides the payload), relative to the platform
    /// frame's origin.
    fn plate(&self) -> MassProperties;
    /// Integration steps per sample.
    fn substeps(&self) -> usize;
    /// Tolerances of the forward kinematics of the measured legs.
    fn fk_options(&self) -> FkOptions;
    /// The recorded channels, each with room for `n` samples (truth for `parts` parts when
    /// `record_truth`).
    fn channels(&self, n: usize, record_truth: bool, parts: usize) -> Channels;
    /// Completes the initial state `s` (its mechanics already at rest on the first set point
    /// `sp0`, parts sagged) with the bench's own states holding the statics of the `nominal`
    /// model, and builds the controllers.
    fn start(&self, nominal: &Mechanics, sp0: &Setpoint, s: &mut Self::State, opts: &RunOptions) -> Result<Self::Cycle, SimError>;
    /// Reads the leg and actuator sensors at the sample instant (true leg lengths `legs_m`);
    /// records the actuator range in `stats`.
    fn sense(
        &self,
        c: &mut Self::Cycle,
        s: &Self::State,
        legs_m: &Vector6<f64>,
        noise: &mut NoiseSource,
        stats: &mut RunStats,
    ) -> (Vector6<f64>, Self::Actuators);
    /// Appends one sample of every truth channel.
    fn record_truth(&self, c: &Self::Cycle, s: &Self::State, legs_m: &Vector6<f64>, parts: usize, truth: &mut [Signal]);
    /// Runs the controllers on the measurements of cycle `t` and its set point; returns the
    /// commanded leg lengths (for the tracking statistics).
    fn control(
        &self,
        c: &mut Self::Cycle,
        nominal: &Mechanics,
        t: f64,
        sp: &Setpoint,
        m: &Measured<Self::Actuators>,
    ) -> Result<Vector6<f64>, SimError>;
    /// What is held over integration step `sub` of the cycle, starting at `t_s` from `s`
    /// (whose inverse kinematics is `legs`).
    fn hold(&self, c: &mut Self::Cycle, plant: &Mechanics, s: &Self::State, legs: &LegState, sub: usize, t_s: f64) -> Self::Held;
    /// `d = ds/dt` at `s` (whose inverse kinematics is `legs`) with `held` held.
    fn derivative(&self, plant: &Mechanics, held: &Self::Held, s: &Self::State, legs: &LegState, d: &mut Self::State);
    /// The cycle's row: the measurements at the sample instant and what the bench logged over
    /// the cycle.
    fn row(&self, c: &Self::Cycle, m: &Measured<Self::Actuators>) -> Self::Row;
    /// Ends the cycle: state limits, and `Err(what)` when the state is no longer finite.
    fn end_cycle(&self, s: &mut Self::State) -> Result<(), &'static str>;
}

/// Parts whose onset has come (`t >= onset_s`) work loose, starting at rest on their mounts.
pub(crate) fn work_loose(plant: &mut Mechanics, onset_s: &[Option<f64>; MAX_LOOSE_PARTS], t: f64, s: &mut MechState) {
    for k in 0..plant.part_count() {
        if let Some(t_on) = onset_s[k]
            && !plant.is_loose(k)
            && t >= t_on
        {
            plant.set_loose(k, true);
            s.parts[k] = PartState::default();
        }
    }
}

/// Forward kinematics of the measured legs, warm-started from the previous sample.
#[derive(Debug, Clone)]
pub(crate) struct MeasuredPose {
    pose: Pose,
    /// Inverse kinematics of `pose`.
    legs: LegState,
    opts: FkOptions,
}

impl MeasuredPose {
    /// Starts from a known pose.
    pub fn new(hex: &Hexapod, pose: Pose, opts: FkOptions) -> Self {
        Self { pose, legs: hex.legs(&pose), opts }
    }

    /// The pose of measured legs at time `t` (for the error), from the last one; records the
    /// Newton iterations in `stats`.
    pub fn update(&mut self, hex: &Hexapod, legs_m: &Vector6<f64>, t: f64, stats: &mut RunStats) -> Result<Pose, SimError> {
        let (pose, iters) = hex
            .forward_warm(legs_m, &self.pose, &mut self.legs, &self.opts)
            .map_err(|e| SimError::Diverged { time_s: t, what: format!("forward kinematics of the measured legs: {e}") })?;
        self.pose = pose;
        stats.max_fk_iterations = stats.max_fk_iterations.max(iters);
        Ok(pose)
    }
}

/// The initial state: at rest on the first set point, loose parts sagged on their mounts
/// (the bench completes it in [`Plant::start`]).
fn at_rest<S: PlantState>(plant: &Mechanics, pose: &Pose) -> S {
    let mut s = S::default();
    s.mech_mut().q = *pose;
    let g_k = Matrix3::identity() * plant.gravity();
    for k in 0..plant.part_count() {
        if plant.is_loose(k) {
            s.mech_mut().parts[k].q = plant.part(k).static_deflection(&g_k);
        }
    }
    s
}

/// The cycle's integrator: `substeps` RK4 steps of `h`, with their buffers.
#[derive(Debug, Clone, Copy)]
struct Integrator<S> {
    substeps: usize,
    /// Step, s.
    h: f64,
    buf: Rk4Buffers<S>,
}

impl<S: PlantState> Integrator<S> {
    fn new(substeps: usize, dt: f64) -> Self {
        Self { substeps, h: dt / substeps as f64, buf: Rk4Buffers::default() }
    }

    /// Advances `s` over the cycle from `t`, each step with what the bench holds over it.
    /// `legs` is the inverse kinematics of `s` at `t`.
    fn advance<P: Plant<State = S>>(&mut self, bench: &P, c: &mut P::Cycle, plant: &Mechanics, s: &mut S, legs_t: &LegState, t: f64) {
        let hex = bench.hexapod();
        let parts = plant.part_count();
        let mut later;
        for sub in 0..self.substeps {
            let legs = if sub == 0 {
                legs_t
            } else {
                later = hex.legs(&s.mech().q);
                &later
            };
            let held = bench.hold(c, plant, s, legs, sub, t + sub as f64 * self.h);
            rk4_step(s, self.h, parts, &mut self.buf, |stage, x, d| {
                if stage == 0 {
                    bench.derivative(plant, &held, x, legs, d);
                } else {
                    bench.derivative(plant, &held, x, &hex.legs(&x.mech().q), d);
                }
            });
        }
    }
}

/// Runs a trajectory with a payload on a bench: the loop of the module doc.
///
/// `progress` gets the fraction done about every 0.1 s of simulated time and returns `false`
/// to cancel; the observer (if any) gets every cycle's row once it is complete and returns
/// `false` to end the run. Either way the samples so far are returned, `completed = false`.
/// Without an observer the numbers are the same, bit for bit.
///
/// # Errors
/// [`SimError::Diverged`] when the state becomes non-finite, forward kinematics of the measured
/// legs fails or a controller meets a singular Jacobian; what the bench's `start` returns.
pub(crate) fn run<P: Plant>(
    bench: &P,
    payload: &Payload,
    traj: &dyn Trajectory,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64) -> bool,
    mut observer: Option<&mut dyn CycleObserver>,
) -> Result<RunOutput, SimError> {
    let hex = bench.hexapod();
    let dt = 1.0 / opts.sample_rate_hz;
    let n = (traj.duration_s() * opts.sample_rate_hz).round() as usize + 1;
    let PayloadModels { mut plant, nominal, onset_s } = payload_models(bench.plate(), Vector3::from(hex.geometry().tcp_offset_m), payload);
    let neutral = hex.neutral_pose();

    let sp0 = traj.setpoint(0.0);
    let mut s: P::State = at_rest(&plant, &sp0.pose);
    let mut c = bench.start(&nominal, &sp0, &mut s, opts)?;
    let mut noise = NoiseSource::new(opts.seed);
    let mut out = bench.channels(n, opts.record_truth, plant.part_count());
    let mut fk = MeasuredPose::new(hex, sp0.pose, bench.fk_options());
    let mut stats = RunStats { actuator_range: (f64::INFINITY, f64::NEG_INFINITY), ..RunStats::default() };
    let mut integrator = Integrator::new(bench.substeps(), dt);
    let report_every = ((0.1 * opts.sample_rate_hz) as usize).max(1);
    let mut completed = true;

    for step in 0..n {
        let t = step as f64 * dt;
        if step % report_every == 0 && !progress(step as f64 / n as f64) {
            completed = false;
            break;
        }
        work_loose(&mut plant, &onset_s, t, s.mech_mut());
        // Sensors (the inverse kinematics of the true pose also serves the first
        // Runge-Kutta stage).
        let legs = hex.legs(&s.mech().q);
        let (legs_m, actuators) = bench.sense(&mut c, &s, &legs.lengths_m, &mut noise, &mut stats);
        let pose = fk.update(hex, &legs_m, t, &mut stats)?;
        let m = Measured { legs_m, actuators, pose };
        let sp = traj.setpoint(t);
        if opts.record_truth {
            bench.record_truth(&c, &s, &legs.lengths_m, plant.part_count(), &mut out.truth);
        }

        let legs_d = bench.control(&mut c, &nominal, t, &sp, &m)?;
        for i in 0..6 {
            stats.max_leg_error_m = stats.max_leg_error_m.max((legs_d[i] - legs_m[i]).abs());
        }
        integrator.advance(bench, &mut c, &plant, &mut s, &legs, t);

        let row = bench.row(&c, &m);
        out.push(row.as_ref(), &(sp.pose - neutral));
        if let Some(obs) = observer.as_deref_mut()
            && !obs.cycle(step, row.as_ref())
        {
            completed = false;
            break;
        }
        bench.end_cycle(&mut s).map_err(|what| SimError::Diverged { time_s: t, what: what.into() })?;
        stats.cycles += 1;
    }
    if completed {
        progress(1.0);
    }
    Ok(RunOutput {
        sample_rate_hz: opts.sample_rate_hz,
        channels: out.measured,
        commands: out.commands,
        truth: out.truth,
        completed,
        stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scalar test state `x` in the platform's first coordinate.
    #[derive(Debug, Clone, Copy, Default)]
    struct X(MechState);

    impl PlantState for X {
        fn mech(&self) -> &MechState {
            &self.0
        }
        fn mech_mut(&mut self) -> &mut MechState {
            &mut self.0
        }
        fn set_axpy(&mut self, s: &Self, d: &Self, h: f64, parts: usize) {
            mech_set_axpy(&mut self.0, &s.0, &d.0, h, parts);
        }
        fn add_scaled(&mut self, d: &Self, h: f64, parts: usize) {
            mech_add_scaled(&mut self.0, &d.0, h, parts);
        }
    }

    #[test]
    fn rk4_step_of_exponential_growth_is_the_fourth_order_taylor_polynomial() {
        // x' = x from x = 1: one step of h gives 1 + h + h^2/2 + h^3/6 + h^4/24.
        let mut s = X::default();
        s.0.q[0] = 1.0;
        let mut buf = Rk4Buffers::default();
        let mut stages = Vec::new();
        rk4_step(&mut s, 0.5, 0, &mut buf, |stage, x, d| {
            stages.push(stage);
            d.0.q[0] = x.0.q[0];
        });
        assert_eq!(stages, [0, 1, 2, 3]);
        let h: f64 = 0.5;
        let taylor = 1.0 + h + h * h / 2.0 + h.powi(3) / 6.0 + h.powi(4) / 24.0;
        assert!((s.0.q[0] - taylor).abs() < 1e-15, "{} vs {taylor}", s.0.q[0]);
    }

    #[test]
    fn rk4_step_touches_only_the_part_slots_in_use() {
        // x' = 1 in every element: after a step of h each integrated element grew by h, and
        // part slots past `parts` are left alone.
        let mut s = X::default();
        s.0.parts[1].q[0] = 7.0;
        let mut buf = Rk4Buffers::default();
        rk4_step(&mut s, 0.25, 1, &mut buf, |_, _, d| {
            d.0.q[0] = 1.0;
            for p in &mut d.0.parts {
                p.q[0] = 1.0;
            }
        });
        assert!((s.0.q[0] - 0.25).abs() < 1e-15);
        assert!((s.0.parts[0].q[0] - 0.25).abs() < 1e-15);
        assert_eq!(s.0.parts[1].q[0], 7.0);
    }

    #[test]
    fn parts_with_an_onset_work_loose_at_it_and_rigid_ones_never() {
        let payload: Payload = serde_json::from_str(
            r#"{"mass_kg": 20, "loose_parts": [
                {"mass_kg": 0.5, "position_m": [0.1, 0, 0.07], "freq_hz": {"x": 40, "y": 40, "z": 11, "roll": 40, "pitch": 40, "yaw": 40},
                 "damping_ratio": 0.02, "onset_s": 2.0},
                {"mass_kg": 0.5, "position_m": [0, 0, 0.07], "freq_hz": {"x": 40, "y": 40, "z": 11, "roll": 40, "pitch": 40, "yaw": 40},
                 "damping_ratio": 0.02, "rigid": true},
                {"mass_kg": 0.5, "position_m": [0, 0.1, 0.07], "freq_hz": {"x": 40, "y": 40, "z": 11, "roll": 40, "pitch": 40, "yaw": 40},
                 "damping_ratio": 0.02}]}"#,
        )
        .unwrap();
        let plate = MassProperties::new(6.0, Vector3::zeros(), [0.045, 0.045, 0.087]);
        let models = payload_models(plate, Vector3::zeros(), &payload);
        let mut plant = models.plant;
        assert_eq!(models.onset_s, [Some(2.0), Some(f64::INFINITY), None, None]);
        assert!((models.nominal.total_mass_kg() - 27.5).abs() < 1e-12 && models.nominal.part_count() == 0);
        let mut s = MechState::default();
        s.parts[0].q[2] = 1.0;
        work_loose(&mut plant, &models.onset_s, 1.999, &mut s);
        assert!(!plant.is_loose(0) && !plant.is_loose(1) && plant.is_loose(2));
        work_loose(&mut plant, &models.onset_s, 2.0, &mut s);
        assert!(plant.is_loose(0) && !plant.is_loose(1));
        assert_eq!(s.parts[0].q[2], 0.0, "a part works loose at rest on its mount");
    }
}
