//! The pneumatic muscle hexapod of seed 001: muscles, valves, centre spring, controllers and
//! the simulation loop.
//!
//! # Integration scheme
//! The controller runs once per sample (the control cycle, 1 ms at the default 1 kHz) on the
//! sensor readings taken at the start of the cycle; its valve commands are held for the
//! cycle (zero-order hold). The plant (mechanics, six chamber pressures, six spool positions)
//! is integrated over the cycle by classical fourth-order Runge-Kutta with `substeps` fixed
//! steps (default 1). Muscle forces, flows and volumes are re-evaluated at every Runge-Kutta
//! stage.

pub mod control;
pub mod muscle;
pub mod valve;

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

pub use control::{Pid, PidGains, PneumaticControl};
pub use muscle::{MuscleForce, MuscleGeometry, contraction_pct};
pub use valve::{ValveLut, ValveParams};

use crate::error::SimError;
use crate::excitation::LegLimits;
use crate::geometry::Geometry;
use crate::kinematics::{FkOptions, Hexapod, LegState, Pose};
use crate::mechanics::{MechState, Mechanics, PartModel, PartState, STANDARD_GRAVITY_M_S2};
use crate::output::{CycleObserver, DOF_NAMES, DOF_UNITS, RunOutput, RunStats, Signal};
use crate::payload::{MAX_LOOSE_PARTS, MassProperties, Payload};
use crate::sensors::{NoiseSource, SensorModel};
use crate::spring::CentreSpring;
use crate::trajectory::Trajectory;

/// Sensor parameters of the pneumatic bench (noise is scaled by the job's noise factor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PneumaticSensors {
    /// Standard deviation of the leg-length noise, in m (default: `2e-6`).
    pub leg_noise_m: f64,
    /// Resolution of the leg-length sensor, in m (default: `1e-6`).
    pub leg_resolution_m: f64,
    /// Standard deviation of the pressure noise, in Pa (default: `300`).
    pub pressure_noise_pa: f64,
    /// Resolution of the pressure sensor, in Pa (default: `10`).
    pub pressure_resolution_pa: f64,
}

impl Default for PneumaticSensors {
    fn default() -> Self {
        Self { leg_noise_m: 2e-6, leg_resolution_m: 1e-6, pressure_noise_pa: 300.0, pressure_resolution_pa: 10.0 }
    }
}

/// Every parameter of the pneumatic bench. All have documented defaults; a job may override
/// any of them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PneumaticParams {
    /// Hexapod geometry (default: seed 000's dimensions, which seed 001 lacks).
    pub geometry: Geometry,
    /// Mass of the moving plate, in kg (default: `6.0`, an aluminium plate).
    pub platform_mass_kg: f64,
    /// Principal inertia of the plate about its centre of gravity, in kg m^2 (default:
    /// `[0.045, 0.045, 0.087]`, a 0.34 m disc).
    pub platform_inertia_kg_m2: [f64; 3],
    /// Plate centre of gravity in K, in m (default: `[0, 0, 0.01]`).
    pub platform_cog_m: [f64; 3],
    /// Muscle geometry.
    pub muscle: MuscleGeometry,
    /// Muscle force model (seed 001 eq. 15).
    pub force: MuscleForce,
    /// Viscous damping of each muscle along its leg, in N s/m (default: `100`; fluidic
    /// muscles have internal friction the seed does not model).
    pub muscle_damping_n_s_per_m: f64,
    /// Valves and air supply.
    pub valve: ValveParams,
    /// Centre spring.
    pub spring: CentreSpring,
    /// Controllers.
    pub control: PneumaticControl,
    /// Sensors.
    pub sensors: PneumaticSensors,
    /// Runge-Kutta steps per control cycle (default: `1`).
    pub substeps: usize,
    /// Highest contraction the legs may be driven to, in % (default: `22`).
    pub max_contraction_pct: f64,
    /// Lowest contraction, in % (default: `1`).
    pub min_contraction_pct: f64,
    /// Leg velocity limit, in m/s (default: `0.3`).
    pub max_leg_velocity_m_s: f64,
    /// Leg acceleration limit, in m/s^2 (default: `40`).
    pub max_leg_acceleration_m_s2: f64,
}

impl Default for PneumaticParams {
    fn default() -> Self {
        Self {
            geometry: Geometry::default(),
            platform_mass_kg: 6.0,
            platform_inertia_kg_m2: [0.045, 0.045, 0.087],
            platform_cog_m: [0.0, 0.0, 0.01],
            muscle: MuscleGeometry::default(),
            force: MuscleForce::default(),
            muscle_damping_n_s_per_m: 100.0,
            valve: ValveParams::default(),
            spring: CentreSpring::default(),
            control: PneumaticControl::default(),
            sensors: PneumaticSensors::default(),
            substeps: 1,
            max_contraction_pct: 22.0,
            min_contraction_pct: 1.0,
            max_leg_velocity_m_s: 0.3,
            max_leg_acceleration_m_s2: 40.0,
        }
    }
}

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

/// The plant state integrated by Runge-Kutta.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct PlantState {
    mech: MechState,
    /// Absolute chamber pressures, Pa.
    p: Vector6<f64>,
    /// Spool positions.
    spool: Vector6<f64>,
}

impl PlantState {
    /// `self = s + h d` over the platform, the first `parts` part slots, pressures and spools
    /// (other part slots are left as they are).
    fn set_axpy(&mut self, s: &PlantState, d: &PlantState, h: f64, parts: usize) {
        self.mech.q = s.mech.q + d.mech.q * h;
        self.mech.qd = s.mech.qd + d.mech.qd * h;
        for k in 0..parts {
            self.mech.parts[k].q = s.mech.parts[k].q + d.mech.parts[k].q * h;
            self.mech.parts[k].qd = s.mech.parts[k].qd + d.mech.parts[k].qd * h;
        }
        self.p = s.p + d.p * h;
        self.spool = s.spool + d.spool * h;
    }

    /// `self += h d` in place (as [`PlantState::axpy`], without copying the state).
    fn add_scaled(&mut self, d: &PlantState, h: f64, parts: usize) {
        self.mech.q += d.mech.q * h;
        self.mech.qd += d.mech.qd * h;
        for k in 0..parts {
            self.mech.parts[k].q += d.mech.parts[k].q * h;
            self.mech.parts[k].qd += d.mech.parts[k].qd * h;
        }
        self.p += d.p * h;
        self.spool += d.spool * h;
    }
}

/// A ready-to-run pneumatic bench.
#[derive(Debug, Clone)]
pub struct PneumaticBench {
    params: PneumaticParams,
    hex: Hexapod,
    lut: ValveLut,
    /// Rigid length of the leg hardware in series with the muscle, m.
    fixed_length_m: f64,
    q_free: Pose,
}

/// Mechanics of a payload on a plate: the true plant (with loose parts) and the
/// controller's rigid model (every part merged, as the operator knows only the total).
pub(crate) struct PayloadModels {
    pub plant: Mechanics,
    pub nominal: Mechanics,
    pub onset_s: [Option<f64>; MAX_LOOSE_PARTS],
}

pub(crate) fn payload_models(plate: MassProperties, tcp: Vector3<f64>, payload: &Payload) -> PayloadModels {
    let g = Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2);
    let p_inertia = payload.inertia_kg_m2.unwrap_or_else(|| crate::payload::steel_cube_inertia(payload.mass_kg));
    let body_p = MassProperties::new(payload.mass_kg, Vector3::from(payload.cog_m), p_inertia);
    let mut carrier = plate.merge(&body_p);
    carrier.cog_m -= tcp;
    let parts: Vec<PartModel> = payload
        .loose_parts
        .iter()
        .map(|lp| PartModel {
            mount_m: Vector3::from(lp.position_m) - tcp,
            mass_kg: lp.mass_kg,
            inertia_kg_m2: nalgebra::Matrix3::from_diagonal(&Vector3::from(lp.inertia())),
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

impl PneumaticBench {
    /// Validates the parameters and builds the bench.
    pub fn new(params: PneumaticParams) -> Result<Self, SimError> {
        params.geometry.validate("bench.params.geometry")?;
        let pos = [
            ("platform_mass_kg", params.platform_mass_kg),
            ("muscle.nominal_length_m", params.muscle.nominal_length_m),
            ("muscle.inner_diameter_m", params.muscle.inner_diameter_m),
            ("valve.sonic_conductance_m3_s_pa", params.valve.sonic_conductance_m3_s_pa),
            ("valve.spool_time_constant_s", params.valve.spool_time_constant_s),
            ("valve.supply_pressure_pa", params.valve.supply_pressure_pa),
            ("valve.temperature_k", params.valve.temperature_k),
            ("spring.stiffness[2]", params.spring.stiffness[2]),
            ("max_leg_velocity_m_s", params.max_leg_velocity_m_s),
            ("max_leg_acceleration_m_s2", params.max_leg_acceleration_m_s2),
            ("control.velocity_filter_hz", params.control.velocity_filter_hz),
        ];
        for (n, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::invalid(format!("bench.params.{n}"), format!("must be positive, got {v}")));
            }
        }
        if params.substeps == 0 || params.substeps > 64 {
            return Err(SimError::invalid("bench.params.substeps", format!("must be 1..=64, got {}", params.substeps)));
        }
        if !(params.min_contraction_pct < params.muscle.neutral_contraction_pct
            && params.muscle.neutral_contraction_pct < params.max_contraction_pct)
        {
            return Err(SimError::invalid(
                "bench.params.muscle.neutral_contraction_pct",
                "must lie between min_contraction_pct and max_contraction_pct",
            ));
        }
        if !(params.valve.ambient_pressure_pa > 0.0 && params.valve.ambient_pressure_pa < params.valve.supply_pressure_pa) {
            return Err(SimError::invalid("bench.params.valve.ambient_pressure_pa", "must be positive and below the supply pressure"));
        }
        let hex = Hexapod::new(params.geometry);
        let neutral = hex.neutral_pose();
        let l_neutral = hex.leg_lengths(&neutral)[0];
        let fixed_length_m = l_neutral - params.muscle.nominal_length_m * (1.0 - params.muscle.neutral_contraction_pct / 100.0);
        Ok(Self { params, lut: ValveLut::calibrate(&params.valve), hex, fixed_length_m, q_free: params.spring.free_pose(&neutral) })
    }

    /// The parameters.
    pub fn params(&self) -> &PneumaticParams {
        &self.params
    }

    /// The kinematic model.
    pub fn hexapod(&self) -> &Hexapod {
        &self.hex
    }

    /// Leg limits from the muscle's contraction range and the velocity/acceleration limits.
    pub fn leg_limits(&self) -> LegLimits {
        let l0 = self.params.muscle.nominal_length_m;
        LegLimits {
            min_length_m: self.fixed_length_m + l0 * (1.0 - self.params.max_contraction_pct / 100.0),
            max_length_m: self.fixed_length_m + l0 * (1.0 - self.params.min_contraction_pct / 100.0),
            max_velocity_m_s: self.params.max_leg_velocity_m_s,
            max_acceleration_m_s2: self.params.max_leg_acceleration_m_s2,
        }
    }

    /// Contraction (%) of the muscle in a leg of a given length.
    pub fn contraction_pct(&self, leg_length_m: f64) -> f64 {
        contraction_pct(leg_length_m - self.fixed_length_m, self.params.muscle.nominal_length_m)
    }

    /// Pulling force of a muscle from the leg length and the gauge pressure (eq. 15, clipped
    /// at zero), N. This is the force model analysis is given for this bench.
    pub fn muscle_pull_n(&self, leg_length_m: f64, gauge_pressure_pa: f64) -> f64 {
        self.params.force.pull_n(self.contraction_pct(leg_length_m), gauge_pressure_pa)
    }

    fn plate(&self) -> MassProperties {
        MassProperties::new(self.params.platform_mass_kg, Vector3::from(self.params.platform_cog_m), self.params.platform_inertia_kg_m2)
    }

    /// Plant derivative `d` for spool commands `u`, given the inverse kinematics `legs` of
    /// the platform pose `s.mech.q`. Writes the platform, the model's part slots, pressures
    /// and spools of `d` (other part slots are left as they are).
    fn derivative(&self, mech: &Mechanics, s: &PlantState, legs: &LegState, u: &Vector6<f64>, d: &mut PlantState) {
        let j = self.hex.jacobian_from(&s.mech.q, legs);
        let ldot = j * s.mech.qd;
        let v = &self.params.valve;
        let mg = &self.params.muscle;
        let mut f_push = Vector6::zeros();
        for i in 0..6 {
            let h = self.contraction_pct(legs.lengths_m[i]);
            let pull = self.params.force.pull_n(h, s.p[i] - v.ambient_pressure_pa);
            f_push[i] = -pull - self.params.muscle_damping_n_s_per_m * ldot[i];
            let hdot = -ldot[i] / mg.nominal_length_m * 100.0;
            let vol = mg.volume_m3(h);
            let vdot = mg.volume_slope_m3_per_pct() * hdot;
            let mflow = v.mass_flow_kg_s(s.spool[i], s.p[i]);
            d.p[i] = v.pressure_rate_pa_s(s.p[i], mflow, vol, vdot);
            d.spool[i] = (u[i].clamp(-1.0, 1.0) - s.spool[i]) / v.spool_time_constant_s;
        }
        let q_ext = j.transpose() * f_push + self.params.spring.force(&s.mech.q, &self.q_free);
        let acc = mech.accelerations_with_legs(&s.mech, &q_ext, legs);
        d.mech.q = s.mech.qd;
        d.mech.qd = acc.qdd;
        for k in 0..mech.part_count() {
            d.mech.parts[k] = PartState { q: s.mech.parts[k].qd, qd: acc.parts[k] };
        }
    }

    /// Muscle pulls (N) that hold the nominal rigid model on a set point, by inverse
    /// dynamics (seed 001 eq. 13 solved for `u` with `B(q)^-1`).
    fn feed_forward_pull(
        &self,
        nominal: &Mechanics,
        pose: &Pose,
        vel: &Vector6<f64>,
        acc: &Vector6<f64>,
    ) -> Result<Vector6<f64>, SimError> {
        let q_needed = nominal.rigid_inverse_dynamics(pose, vel, acc) - self.params.spring.force(pose, &self.q_free);
        let j = self.hex.jacobian(pose);
        // Q = J^T F_push; pull = -F_push.
        j.transpose().lu().solve(&q_needed).map(|f| -f).ok_or(SimError::Singular { iterations: 0, residual_m: 0.0 })
    }

    /// Runs a trajectory with a payload.
    ///
    /// `progress` is called about every 0.1 s of simulated time with the fraction done; it
    /// returns `false` to cancel (the samples so far are returned with `completed = false`).
    ///
    /// # Errors
    /// [`SimError::Diverged`] when the state becomes non-finite or forward kinematics of the
    /// measured legs fails.
    pub fn run(
        &self,
        payload: &Payload,
        traj: &dyn Trajectory,
        opts: &RunOptions,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<RunOutput, SimError> {
        self.run_observed(payload, traj, opts, progress, None)
    }

    /// [`Self::run`] with a [`CycleObserver`] called once per control cycle (the real-time
    /// controller's hook). Without an observer the numbers are those of `run`, bit for bit.
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn run_observed(
        &self,
        payload: &Payload,
        traj: &dyn Trajectory,
        opts: &RunOptions,
        progress: &mut dyn FnMut(f64) -> bool,
        mut observer: Option<&mut dyn CycleObserver>,
    ) -> Result<RunOutput, SimError> {
        let p = &self.params;
        let v = &p.valve;
        let ctl = &p.control;
        let dt = 1.0 / opts.sample_rate_hz;
        let n = (traj.duration_s() * opts.sample_rate_hz).round() as usize + 1;
        let models = payload_models(self.plate(), Vector3::from(p.geometry.tcp_offset_m), payload);
        let mut plant = models.plant;
        let nominal = &models.nominal;
        let neutral = self.hex.neutral_pose();

        // Initial state: at rest on the first set point, parts sagged on their mounts,
        // pressures holding the statics.
        let sp0 = traj.setpoint(0.0);
        let mut s = PlantState::default();
        s.mech.q = sp0.pose;
        let g_k = nalgebra::Matrix3::identity() * plant.gravity();
        for k in 0..plant.part_count() {
            if plant.is_loose(k) {
                s.mech.parts[k].q = plant.part(k).static_deflection(&g_k);
            }
        }
        let pull0 = self.feed_forward_pull(nominal, &sp0.pose, &Vector6::zeros(), &Vector6::zeros())?;
        let legs0 = self.hex.leg_lengths(&sp0.pose);
        for i in 0..6 {
            let h = self.contraction_pct(legs0[i]);
            let pg = p.force.pressure_for_pa(h, pull0[i]).unwrap_or(0.0).clamp(ctl.min_pressure_pa, ctl.max_pressure_pa);
            s.p[i] = pg + v.ambient_pressure_pa;
        }

        let ns = opts.noise_scale;
        let leg_sensor = SensorModel { noise_sd: p.sensors.leg_noise_m * ns, resolution: p.sensors.leg_resolution_m };
        let p_sensor = SensorModel { noise_sd: p.sensors.pressure_noise_pa * ns, resolution: p.sensors.pressure_resolution_pa };
        let mut noise = NoiseSource::new(opts.seed);

        let mut channels: Vec<Signal> = Vec::with_capacity(18);
        for i in 1..=6 {
            channels.push(Signal::with_capacity(&format!("leg_{i}"), "m", n));
        }
        for i in 1..=6 {
            channels.push(Signal::with_capacity(&format!("pressure_{i}"), "Pa", n));
        }
        for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
            channels.push(Signal::with_capacity(name, unit, n));
        }
        let mut commands: Vec<Signal> =
            DOF_NAMES.iter().zip(DOF_UNITS).map(|(d, u)| Signal::with_capacity(&format!("cmd_{d}"), u, n)).collect();
        let mut truth: Vec<Signal> = Vec::new();
        if opts.record_truth {
            for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
                truth.push(Signal::with_capacity(&format!("true_{name}"), unit, n));
            }
            for k in 0..plant.part_count() {
                truth.push(Signal::with_capacity(&format!("part{k}_w"), "m", n));
            }
        }

        let fk_opts = FkOptions { tolerance_m: 1e-10, max_iterations: 30, singular_rcond: 1e-9 };
        let alpha_v = control::low_pass_alpha(ctl.velocity_filter_hz, dt);
        let mut pose_meas = sp0.pose;
        let mut pose_meas_legs = self.hex.legs(&pose_meas);
        let mut prev_legs_meas: Option<Vector6<f64>> = None;
        let mut legvel_f = Vector6::zeros();
        let mut prev_pose_meas: Option<Pose> = None;
        let mut pose_rate_f = Vector6::zeros();
        let mut pose_integral = Vector6::zeros();
        let w = std::f64::consts::TAU * ctl.position_bandwidth_hz;
        let w2 = w * w;
        let wi = std::f64::consts::TAU * ctl.integral_corner_hz;
        let q_static =
            nominal.rigid_inverse_dynamics(&sp0.pose, &Vector6::zeros(), &Vector6::zeros()) - p.spring.force(&sp0.pose, &self.q_free);
        let mut p_pid = [Pid::default(); 6];
        let pressure_gains = PidGains { kp: ctl.pressure_kp_per_s, ki: ctl.pressure_ki_per_s2, kd: 0.0 };
        let mut prev_p_ff: Option<Vector6<f64>> = None;
        // Gas constant times temperature, and the valve's flow coefficient (ISO 6358).
        let rt = valve::R_AIR_J_KG_K * v.temperature_k;
        let k_flow = v.sonic_conductance_m3_s_pa * valve::RHO_ANR_KG_M3 * (valve::T_ANR_K / v.temperature_k).sqrt();
        let mut stats = RunStats { actuator_range: (f64::INFINITY, f64::NEG_INFINITY), ..RunStats::default() };
        let h_sub = dt / p.substeps as f64;
        // Runge-Kutta stage derivatives and stage state, allocated once for the run.
        let mut rk = [PlantState::default(); 4];
        let mut stage_state = PlantState::default();
        let report_every = ((0.1 * opts.sample_rate_hz) as usize).max(1);
        let mut completed = true;

        for step in 0..n {
            let t = step as f64 * dt;
            if step % report_every == 0 && !progress(step as f64 / n as f64) {
                completed = false;
                break;
            }
            for k in 0..plant.part_count() {
                if let Some(t_on) = models.onset_s[k]
                    && !plant.is_loose(k)
                    && t >= t_on
                {
                    plant.set_loose(k, true);
                    s.mech.parts[k] = PartState::default();
                }
            }
            // Sensors (the inverse kinematics of the true pose also serves the first
            // Runge-Kutta stage).
            let mut legs_now = self.hex.legs(&s.mech.q);
            let legs_true = legs_now.lengths_m;
            let mut legs_meas = Vector6::zeros();
            let mut p_meas = Vector6::zeros();
            for i in 0..6 {
                legs_meas[i] = leg_sensor.read(legs_true[i], &mut noise);
            }
            for i in 0..6 {
                p_meas[i] = p_sensor.read(s.p[i] - v.ambient_pressure_pa, &mut noise);
            }
            let (pose, iters) = self
                .hex
                .forward_warm(&legs_meas, &pose_meas, &mut pose_meas_legs, &fk_opts)
                .map_err(|e| SimError::Diverged { time_s: t, what: format!("forward kinematics of the measured legs: {e}") })?;
            pose_meas = pose;
            stats.max_fk_iterations = stats.max_fk_iterations.max(iters);

            let sp = traj.setpoint(t);
            for i in 0..6 {
                channels[i].samples.push(legs_meas[i]);
                channels[6 + i].samples.push(p_meas[i]);
                channels[12 + i].samples.push(pose_meas[i]);
                commands[i].samples.push(sp.pose[i] - neutral[i]);
                stats.actuator_range.0 = stats.actuator_range.0.min(p_meas[i]);
                stats.actuator_range.1 = stats.actuator_range.1.max(p_meas[i]);
            }
            if let Some(obs) = observer.as_deref_mut() {
                let mut row = [0.0; 18];
                for i in 0..6 {
                    row[i] = legs_meas[i];
                    row[6 + i] = p_meas[i];
                    row[12 + i] = pose_meas[i];
                }
                if !obs.cycle(step, &row) {
                    completed = false;
                    break;
                }
            }
            if opts.record_truth {
                for i in 0..6 {
                    truth[i].samples.push(s.mech.q[i]);
                }
                for k in 0..plant.part_count() {
                    truth[6 + k].samples.push(s.mech.parts[k].q[2]);
                }
            }

            // Position controller: feed-forward plus pose-space PID -> muscle pulls.
            let legs_d = self.hex.legs(&sp.pose);
            if let Some(prev) = prev_pose_meas {
                let raw = (pose_meas - prev) / dt;
                pose_rate_f += (raw - pose_rate_f) * alpha_v;
            }
            prev_pose_meas = Some(pose_meas);
            if let Some(prev) = prev_legs_meas {
                let raw = (legs_meas - prev) / dt;
                legvel_f += (raw - legvel_f) * alpha_v;
            }
            prev_legs_meas = Some(legs_meas);
            let e = sp.pose - pose_meas;
            let de = sp.velocity - pose_rate_f;
            let tentative = e * dt;
            let (m_d, q_id) = nominal.rigid_mass_and_inverse_dynamics_with_legs(&legs_d, &sp.velocity, &sp.acceleration);
            let q_fb = m_d * (e * w2 + de * (2.0 * ctl.position_damping * w) + (pose_integral + tentative) * (w2 * wi));
            let q_ff = if ctl.feed_forward { q_id - p.spring.force(&sp.pose, &self.q_free) } else { q_static };
            let j_d = self.hex.jacobian_from(&sp.pose, &legs_d);
            let jt = j_d.transpose().lu();
            let pull_ff =
                -jt.solve(&q_ff).ok_or_else(|| SimError::Diverged { time_s: t, what: "singular Jacobian at the set point".into() })?;
            let pull_cmd = -jt
                .solve(&(q_ff + q_fb))
                .ok_or_else(|| SimError::Diverged { time_s: t, what: "singular Jacobian at the set point".into() })?;
            let mut u = Vector6::zeros();
            let mut p_ff = Vector6::zeros();
            let mut saturated = false;
            let mut p_d = Vector6::zeros();
            for i in 0..6 {
                stats.max_leg_error_m = stats.max_leg_error_m.max((legs_d.lengths_m[i] - legs_meas[i]).abs());
                let h = self.contraction_pct(legs_meas[i]);
                let h_d = self.contraction_pct(legs_d.lengths_m[i]);
                p_ff[i] = p.force.pressure_for_pa(h_d, pull_ff[i]).unwrap_or(0.0);
                let p_raw = p.force.pressure_for_pa(h, pull_cmd[i]).unwrap_or(ctl.max_pressure_pa);
                saturated |= p_raw <= ctl.min_pressure_pa || p_raw >= ctl.max_pressure_pa;
                p_d[i] = p_raw.clamp(ctl.min_pressure_pa, ctl.max_pressure_pa);
            }
            // Anti-windup: integrate only while no pressure is saturated.
            if !saturated {
                pose_integral += tentative;
            }
            for i in 0..6 {
                let h = self.contraction_pct(legs_meas[i]);
                let p_d = p_d[i];
                // Pressure controller: PID on pressure -> mass flow -> LUT -> spool.
                let pdot_ff = prev_p_ff.map_or(0.0, |pp: Vector6<f64>| (p_ff[i] - pp[i]) / dt);
                let ep = p_d - p_meas[i];
                let pdot_cmd = pdot_ff + p_pid[i].update(&pressure_gains, ep, 0.0, dt, true);
                let p_abs = p_meas[i] + v.ambient_pressure_pa;
                let hdot = -legvel_f[i] / p.muscle.nominal_length_m * 100.0;
                let vol = p.muscle.volume_m3(h);
                let vdot = p.muscle.volume_slope_m3_per_pct() * hdot;
                let mdot = vol / (v.polytropic_exponent * rt) * pdot_cmd + p_abs * vdot / rt;
                u[i] = if mdot >= 0.0 {
                    let cap = k_flow * v.supply_pressure_pa * valve::iso6358_psi(p_abs / v.supply_pressure_pa, v.critical_pressure_ratio);
                    if cap > 0.0 { self.lut.spool_for(mdot / cap) } else { 1.0 }
                } else {
                    let cap = k_flow
                        * p_abs
                        * valve::iso6358_psi(v.ambient_pressure_pa / p_abs.max(v.ambient_pressure_pa), v.critical_pressure_ratio);
                    if cap > 0.0 { -self.lut.spool_for(-mdot / cap) } else { 0.0 }
                };
            }
            prev_p_ff = Some(p_ff);

            // Plant over one control cycle.
            let np = plant.part_count();
            for sub in 0..p.substeps {
                if sub > 0 {
                    legs_now = self.hex.legs(&s.mech.q);
                }
                self.derivative(&plant, &s, &legs_now, &u, &mut rk[0]);
                for (stage, h) in [(1, h_sub / 2.0), (2, h_sub / 2.0), (3, h_sub)] {
                    stage_state.set_axpy(&s, &rk[stage - 1], h, np);
                    let legs = self.hex.legs(&stage_state.mech.q);
                    self.derivative(&plant, &stage_state, &legs, &u, &mut rk[stage]);
                }
                s.add_scaled(&rk[0], h_sub / 6.0, np);
                s.add_scaled(&rk[1], h_sub / 3.0, np);
                s.add_scaled(&rk[2], h_sub / 3.0, np);
                s.add_scaled(&rk[3], h_sub / 6.0, np);
            }
            for i in 0..6 {
                s.p[i] = s.p[i].max(1.0);
            }
            if !(s.mech.q.iter().all(|x| x.is_finite()) && s.p.iter().all(|x| x.is_finite())) {
                return Err(SimError::Diverged { time_s: t, what: "non-finite platform state".into() });
            }
            stats.cycles += 1;
        }
        if completed {
            progress(1.0);
        }
        Ok(RunOutput { sample_rate_hz: opts.sample_rate_hz, channels, commands, truth, completed, stats })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Hold;

    fn payload() -> Payload {
        serde_json::from_str(
            r#"{"mass_kg": 20, "loose_parts": [{"mass_kg": 0.5, "position_m": [0.1, 0, 0.07],
            "freq_hz": {"x": 40, "y": 40, "z": 11, "roll": 40, "pitch": 40, "yaw": 40}, "damping_ratio": 0.02}]}"#,
        )
        .unwrap()
    }

    fn hold(noise_scale: f64, seconds: f64) -> RunOutput {
        let bench = PneumaticBench::new(PneumaticParams::default()).unwrap();
        let traj = Hold { pose: bench.hexapod().neutral_pose(), duration_s: seconds };
        let opts = RunOptions { sample_rate_hz: 1000.0, noise_scale, seed: 5, record_truth: true };
        bench.run(&payload(), &traj, &opts, &mut |_| true).unwrap()
    }

    #[test]
    fn without_excitation_the_platform_holds_its_pose_under_gravity() {
        // Noise-free: the run starts in the static equilibrium of the nominal rigid model; the
        // offset part's sag shifts its weight slightly, a micrometre transient the integral
        // action removes.
        let out = hold(0.0, 5.0);
        for (name, tol) in
            [("true_x", 5e-6), ("true_y", 5e-6), ("true_z", 5e-6), ("true_roll", 5e-5), ("true_pitch", 5e-5), ("true_yaw", 5e-5)]
        {
            let s = &out.channel(name).unwrap().samples;
            let dev = s.iter().map(|v| (v - s[0]).abs()).fold(0.0, f64::max);
            let end = (s[s.len() - 1] - s[0]).abs();
            assert!(dev < tol && end < tol / 5.0, "{name} moved by {dev:e}, ends {end:e} away");
        }
        let z = &out.channel("true_z").unwrap().samples;
        assert!((z[0] - 0.4).abs() < 1e-12 && (z[z.len() - 1] - 0.4).abs() < 1e-6);
        // With the bench's own sensor noise it stays within a few micrometres.
        let out = hold(1.0, 5.0);
        let z = &out.channel("true_z").unwrap().samples;
        let dev = z.iter().map(|v| (v - 0.4).abs()).fold(0.0, f64::max);
        assert!(dev < 2e-5, "z wandered by {dev:e} m under noise");
    }

    #[test]
    fn muscles_pull_and_pressures_stay_in_band_during_a_hold() {
        let out = hold(1.0, 2.0);
        let (lo, hi) = out.stats.actuator_range;
        assert!(lo > 0.0 && hi < 6.0e5, "pressures {lo}..{hi} Pa");
    }
}
