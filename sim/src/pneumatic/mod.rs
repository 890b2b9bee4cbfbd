//! The pneumatic muscle hexapod of seed 001: muscles, valves, centre spring and controllers,
//! and the bench that runs them in the shared loop of `sim/src/run.rs`.
//!
//! | file | concept | seed 001 |
//! |---|---|---|
//! | [`muscle`] | muscle force (eq. 15), contraction (eq. 14), chamber volume, a leg | eqs. 14-15 |
//! | [`valve`] | ISO 6358 flow, spool, polytropic chamber, the valve look-up table | |
//! | [`control`] | position controller (feed-forward + pose PID) and pressure controllers | Fig. 4 |
//! | [`channels`](mod@channels) | the recorded channels and the row layout | |
//! | [`preset`] | named parameter sets ([`PneumaticPreset`]): `seed001-fig5` (the default), `damped-servo` | Fig. 5 |
//! | this module | [`PneumaticParams`], [`PneumaticBench`]: plant derivative, sensors, the `Plant` the shared loop drives | |
//!
//! # Integration scheme
//! The controller runs once per sample (the control cycle, 1 ms at the default 1 kHz) on the
//! sensor readings taken at the start of the cycle; its valve commands are held for the
//! cycle (zero-order hold). The plant (mechanics, six chamber pressures, six spool positions)
//! is integrated over the cycle by classical fourth-order Runge-Kutta (`run::rk4_step`)
//! with `substeps` fixed steps (default 1). Muscle forces, flows and volumes are re-evaluated at
//! every Runge-Kutta stage.

pub mod channels;
pub mod control;
pub mod muscle;
pub mod preset;
pub mod valve;

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

pub use control::{ControlModel, Pid, PidGains, PneumaticControl, PositionController, PressureController, PressureDemand};
pub use muscle::{MuscleForce, MuscleGeometry, MuscleLeg, contraction_pct};
pub use preset::PneumaticPreset;
pub use valve::{ValveLut, ValveParams};

use crate::error::SimError;
use crate::excitation::LegLimits;
use crate::geometry::Geometry;
use crate::kinematics::{FkOptions, Hexapod, LegState, Pose};
use crate::mechanics::{MechState, Mechanics, PartState};
use crate::output::{CycleObserver, RunOutput, RunStats, Signal};
use crate::payload::{MassProperties, Payload};
use crate::run::{self, Channels, Measured, Plant, PlantState, RunOptions, mech_add_scaled, mech_set_axpy};
use crate::sensors::{NoiseSource, SensorModel};
use crate::spring::CentreSpring;
use crate::trajectory::{Setpoint, Trajectory};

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
        // The resolutions are the ones the bench's layout declares.
        let layout = &hexbench_core::layout::PNEUMATIC;
        let declared = |kind| layout.resolution(kind).expect("the pneumatic layout declares its sensors' resolution");
        Self {
            leg_noise_m: 2e-6,
            leg_resolution_m: declared(hexbench_core::ChannelKind::Leg),
            pressure_noise_pa: 300.0,
            pressure_resolution_pa: declared(hexbench_core::ChannelKind::Actuator),
        }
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
    /// Viscous damping of each muscle along its leg, in N s/m (default: `0`, as the seed
    /// models the muscle; the `damped-servo` preset: `100`, the internal friction of real
    /// fluidic muscles).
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
            muscle_damping_n_s_per_m: 0.0,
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

/// The pneumatic plant's integrated state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct State {
    mech: MechState,
    /// Absolute chamber pressures, Pa.
    p: Vector6<f64>,
    /// Spool positions.
    spool: Vector6<f64>,
}

impl PlantState for State {
    fn mech(&self) -> &MechState {
        &self.mech
    }

    fn mech_mut(&mut self) -> &mut MechState {
        &mut self.mech
    }

    #[inline(always)]
    fn set_axpy(&mut self, s: &State, d: &State, h: f64, parts: usize) {
        mech_set_axpy(&mut self.mech, &s.mech, &d.mech, h, parts);
        self.p = s.p + d.p * h;
        self.spool = s.spool + d.spool * h;
    }

    #[inline(always)]
    fn add_scaled(&mut self, d: &State, h: f64, parts: usize) {
        mech_add_scaled(&mut self.mech, &d.mech, h, parts);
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
    /// Rigid leg hardware in series with each muscle.
    leg: MuscleLeg,
    q_free: Pose,
}

/// What a pneumatic run carries from cycle to cycle.
#[derive(Debug, Clone)]
pub(crate) struct Cycle {
    position: PositionController,
    pressure: PressureController,
    /// Spool commands held over the cycle.
    u: Vector6<f64>,
    leg_sensor: SensorModel,
    pressure_sensor: SensorModel,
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
        let leg = MuscleLeg { fixed_length_m, nominal_length_m: params.muscle.nominal_length_m };
        Ok(Self { params, lut: ValveLut::calibrate(&params.valve), hex, leg, q_free: params.spring.free_pose(&neutral) })
    }

    /// What acts on the platform besides the muscles' pressure-derived pull, at the neutral
    /// pose, for a payload whose rigid body (its declared mass, centre of gravity and inertia;
    /// not its loose parts) rides on the plate: the generalized mass matrix `M(q0)` of plate
    /// and payload (seed 001 eq. 13), the muscles' viscous damping `c J^T J` (N s/m per leg
    /// through the Jacobian `J(q0)`), and the centre spring's linear stiffness `diag(K)`
    /// (seed 001 eq. 9), each 6x6 in pose coordinates (x, y, z, roll, pitch, yaw).
    pub fn passive_reaction(&self, payload: &Payload) -> [nalgebra::Matrix6<f64>; 3] {
        let q0 = self.hex.neutral_pose();
        let tcp = Vector3::from(self.hex.geometry().tcp_offset_m);
        let carrier = run::rigid_carrier(self.plate(), tcp, payload);
        let g = Vector3::new(0.0, 0.0, -crate::mechanics::STANDARD_GRAVITY_M_S2);
        let (mass, _) = Mechanics::new(carrier, &[], g).rigid_mass_and_inverse_dynamics(&q0, &Vector6::zeros(), &Vector6::zeros());
        let j = self.hex.jacobian(&q0);
        let damping = j.transpose() * j * self.params.muscle_damping_n_s_per_m;
        let stiffness = nalgebra::Matrix6::from_diagonal(&Vector6::from(self.params.spring.stiffness));
        [mass, damping, stiffness]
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
            min_length_m: self.leg.fixed_length_m + l0 * (1.0 - self.params.max_contraction_pct / 100.0),
            max_length_m: self.leg.fixed_length_m + l0 * (1.0 - self.params.min_contraction_pct / 100.0),
            max_velocity_m_s: self.params.max_leg_velocity_m_s,
            max_acceleration_m_s2: self.params.max_leg_acceleration_m_s2,
        }
    }

    /// Contraction (%) of the muscle in a leg of a given length.
    pub fn contraction_pct(&self, leg_length_m: f64) -> f64 {
        self.leg.contraction_pct(leg_length_m)
    }

    /// Pulling force of a muscle from the leg length and the gauge pressure (eq. 15, clipped
    /// at zero), N. This is the force model analysis is given for this bench.
    pub fn muscle_pull_n(&self, leg_length_m: f64, gauge_pressure_pa: f64) -> f64 {
        self.params.force.pull_n(self.contraction_pct(leg_length_m), gauge_pressure_pa)
    }

    /// Plant derivative `d` for spool commands `u`, given the inverse kinematics `legs` of
    /// the platform pose `s.mech.q`. Writes the platform, the model's part slots, pressures
    /// and spools of `d` (other part slots are left as they are).
    fn plant_derivative(&self, mech: &Mechanics, s: &State, legs: &LegState, u: &Vector6<f64>, d: &mut State) {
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

    /// What the controllers are designed on, with the nominal rigid model `nominal`.
    fn control_model<'a>(&'a self, nominal: &'a Mechanics) -> ControlModel<'a> {
        let p = &self.params;
        ControlModel {
            hexapod: &self.hex,
            nominal,
            spring: &p.spring,
            spring_free_pose: &self.q_free,
            leg: &self.leg,
            force: &p.force,
            muscle: &p.muscle,
            valve: &p.valve,
            lut: &self.lut,
        }
    }

    /// Runs a trajectory with a payload (the shared loop of `sim/src/run.rs`).
    ///
    /// `progress` is called about every 0.1 s of simulated time with the fraction done; it
    /// returns `false` to cancel (the samples so far are returned with `completed = false`).
    /// The channels are listed in [`channels`](mod@channels).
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
        run::run(self, payload, traj, opts, progress, None)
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
        observer: Option<&mut dyn CycleObserver>,
    ) -> Result<RunOutput, SimError> {
        run::run(self, payload, traj, opts, progress, observer)
    }
}

/// The pneumatic bench in the shared run loop: sensors with noise and quantisation, the
/// position and pressure controllers once per cycle, the spool commands held over it.
impl Plant for PneumaticBench {
    type State = State;
    type Cycle = Cycle;
    /// Measured gauge pressures, Pa.
    type Actuators = Vector6<f64>;
    type Row = channels::Row;
    /// Spool commands.
    type Held = Vector6<f64>;

    fn hexapod(&self) -> &Hexapod {
        &self.hex
    }

    fn plate(&self) -> MassProperties {
        MassProperties::new(self.params.platform_mass_kg, Vector3::from(self.params.platform_cog_m), self.params.platform_inertia_kg_m2)
    }

    fn substeps(&self) -> usize {
        self.params.substeps
    }

    fn fk_options(&self) -> FkOptions {
        FkOptions { tolerance_m: 1e-10, max_iterations: 30, singular_rcond: 1e-9 }
    }

    fn channels(&self, n: usize, record_truth: bool, parts: usize) -> Channels {
        channels::channels(n, record_truth, parts)
    }

    /// Pressures holding the statics of the nominal model on the first set point; spools
    /// closed.
    fn start(&self, nominal: &Mechanics, sp0: &Setpoint, s: &mut State, opts: &RunOptions) -> Result<Cycle, SimError> {
        let p = &self.params;
        let ctl = &p.control;
        let pull0 = self.feed_forward_pull(nominal, &sp0.pose, &Vector6::zeros(), &Vector6::zeros())?;
        let legs0 = self.hex.leg_lengths(&sp0.pose);
        for i in 0..6 {
            let h = self.contraction_pct(legs0[i]);
            let pg = p.force.pressure_for_pa(h, pull0[i]).unwrap_or(0.0).clamp(ctl.min_pressure_pa, ctl.max_pressure_pa);
            s.p[i] = pg + p.valve.ambient_pressure_pa;
        }
        let dt = 1.0 / opts.sample_rate_hz;
        let q_static =
            nominal.rigid_inverse_dynamics(&sp0.pose, &Vector6::zeros(), &Vector6::zeros()) - p.spring.force(&sp0.pose, &self.q_free);
        let ns = opts.noise_scale;
        Ok(Cycle {
            position: PositionController::new(ctl, dt, q_static),
            pressure: PressureController::new(ctl, dt, &p.valve),
            u: Vector6::zeros(),
            leg_sensor: SensorModel { noise_sd: p.sensors.leg_noise_m * ns, resolution: p.sensors.leg_resolution_m },
            pressure_sensor: SensorModel { noise_sd: p.sensors.pressure_noise_pa * ns, resolution: p.sensors.pressure_resolution_pa },
        })
    }

    /// The six leg sensors, then the six pressure sensors (gauge).
    fn sense(
        &self,
        c: &mut Cycle,
        s: &State,
        legs_m: &Vector6<f64>,
        noise: &mut NoiseSource,
        stats: &mut RunStats,
    ) -> (Vector6<f64>, Vector6<f64>) {
        let mut legs_meas = Vector6::zeros();
        let mut p_meas = Vector6::zeros();
        for i in 0..6 {
            legs_meas[i] = c.leg_sensor.read(legs_m[i], noise);
        }
        for i in 0..6 {
            p_meas[i] = c.pressure_sensor.read(s.p[i] - self.params.valve.ambient_pressure_pa, noise);
        }
        for i in 0..6 {
            stats.actuator_range.0 = stats.actuator_range.0.min(p_meas[i]);
            stats.actuator_range.1 = stats.actuator_range.1.max(p_meas[i]);
        }
        (legs_meas, p_meas)
    }

    fn record_truth(&self, _c: &Cycle, s: &State, _legs_m: &Vector6<f64>, parts: usize, truth: &mut [Signal]) {
        channels::record_truth(truth, &s.mech, parts);
    }

    /// Position controller (feed-forward plus pose-space PID, to pressure set points), then
    /// the pressure controllers (to spool commands).
    fn control(
        &self,
        c: &mut Cycle,
        nominal: &Mechanics,
        t: f64,
        sp: &Setpoint,
        m: &Measured<Vector6<f64>>,
    ) -> Result<Vector6<f64>, SimError> {
        let model = self.control_model(nominal);
        let demand = c.position.update(&model, t, sp, &m.pose, &m.legs_m)?;
        c.u = c.pressure.update(&model, &demand, &m.actuators, &m.legs_m);
        Ok(demand.legs_m)
    }

    fn hold(&self, c: &mut Cycle, _plant: &Mechanics, _s: &State, _legs: &LegState, _sub: usize, _t_s: f64) -> Vector6<f64> {
        c.u
    }

    fn derivative(&self, plant: &Mechanics, u: &Vector6<f64>, s: &State, legs: &LegState, d: &mut State) {
        self.plant_derivative(plant, s, legs, u, d);
    }

    fn row(&self, _c: &Cycle, m: &Measured<Vector6<f64>>) -> channels::Row {
        channels::row(m)
    }

    /// Chamber pressures stay above 1 Pa (absolute).
    fn end_cycle(&self, s: &mut State) -> Result<(), &'static str> {
        for i in 0..6 {
            s.p[i] = s.p[i].max(1.0);
        }
        if s.mech.q.iter().all(|x| x.is_finite()) && s.p.iter().all(|x| x.is_finite()) { Ok(()) } else { Err("non-finite platform state") }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Hold;

    #[test]
    fn the_passive_reaction_is_the_rigid_mass_the_muscle_damping_and_the_spring() {
        let mut params = PneumaticParams { platform_cog_m: [0.0; 3], ..PneumaticParams::default() };
        params.muscle_damping_n_s_per_m = 100.0;
        let bench = PneumaticBench::new(params).unwrap();
        // A 14 kg point payload at the platform centre: 6 + 14 = 20 kg in each translation,
        // no translation-rotation coupling, the plate's inertia in rotation.
        let payload = Payload { mass_kg: 14.0, cog_m: [0.0; 3], inertia_kg_m2: Some([0.0; 3]), loose_parts: Vec::new() };
        let [m, c, k] = bench.passive_reaction(&payload);
        for i in 0..3 {
            assert!((m[(i, i)] - 20.0).abs() < 1e-9, "{m}");
            assert!(m[(i, 4)].abs() < 1e-9 && m[(i, 3)].abs() < 1e-9, "{m}");
            assert!((m[(i + 3, i + 3)] - params.platform_inertia_kg_m2[i]).abs() < 1e-9, "{m}");
        }
        let j = bench.hexapod().jacobian(&bench.hexapod().neutral_pose());
        assert!((c - j.transpose() * j * 100.0).norm() < 1e-9);
        assert_eq!(k, nalgebra::Matrix6::from_diagonal(&Vector6::from(params.spring.stiffness)));
    }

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
        // With the bench's own sensor noise it stays within a few tens of micrometres (the
        // default's 2 Hz position loop lets the noise move it: 24 um here; the 8 Hz loop of
        // `damped-servo`, under 20 um).
        let out = hold(1.0, 5.0);
        let z = &out.channel("true_z").unwrap().samples;
        let dev = z.iter().map(|v| (v - 0.4).abs()).fold(0.0, f64::max);
        assert!(dev < 4e-5, "z wandered by {dev:e} m under noise");
    }

    #[test]
    fn muscles_pull_and_pressures_stay_in_band_during_a_hold() {
        let out = hold(1.0, 2.0);
        let (lo, hi) = out.stats.actuator_range;
        assert!(lo > 0.0 && hi < 6.0e5, "pressures {lo}..{hi} Pa");
    }

    /// The nominal model of `payload()` on the bench's plate.
    fn nominal(bench: &PneumaticBench) -> Mechanics {
        crate::run::payload_models(Plant::plate(bench), Vector3::from(bench.params.geometry.tcp_offset_m), &payload()).nominal
    }

    #[test]
    fn on_its_set_point_the_position_controller_asks_for_the_pressures_of_the_statics() {
        let bench = PneumaticBench::new(PneumaticParams::default()).unwrap();
        let nominal = nominal(&bench);
        let model = bench.control_model(&nominal);
        let pose = bench.hexapod().neutral_pose();
        let sp = Setpoint { pose, velocity: Vector6::zeros(), acceleration: Vector6::zeros() };
        let legs = bench.hexapod().leg_lengths(&pose);
        let ctl = PneumaticControl::default();
        let mut position = PositionController::new(&ctl, 1e-3, Vector6::zeros());
        let d = position.update(&model, 0.0, &sp, &pose, &legs).unwrap();
        // No error: the feedback is zero, the set points are the feed-forward pressures.
        assert_eq!(d.set_pa, d.feed_forward_pa);
        assert_eq!(d.legs_m, legs);
        // Those pressures pull the muscles so that, with the spring, they hold the weight:
        // J^T (-pull) + Q_spring = Q_gravity (the nominal model's inverse dynamics at rest).
        let pull = Vector6::from_fn(|i, _| bench.muscle_pull_n(legs[i], d.set_pa[i]));
        let q = bench.hexapod().jacobian(&pose).transpose() * (-pull) + bench.params.spring.force(&pose, &bench.q_free);
        let q_id = nominal.rigid_inverse_dynamics(&pose, &Vector6::zeros(), &Vector6::zeros());
        assert!((q - q_id).amax() < 1e-6 * q_id.amax(), "{q} vs {q_id}");
        assert!(d.set_pa.iter().all(|p| *p > ctl.min_pressure_pa && *p < ctl.max_pressure_pa));
    }

    #[test]
    fn the_pressure_controller_opens_the_supply_of_a_muscle_below_its_set_point_only() {
        let bench = PneumaticBench::new(PneumaticParams::default()).unwrap();
        let nominal = nominal(&bench);
        let model = bench.control_model(&nominal);
        let legs = bench.hexapod().leg_lengths(&bench.hexapod().neutral_pose());
        // The `damped-servo` gains (kp 500/s, ki 5000/s^2), which the numbers below use.
        let ctl = crate::pneumatic::PneumaticPreset::DampedServo.params().control;
        let p_d = Vector6::repeat(2.5e5);
        let demand = PressureDemand { set_pa: p_d, feed_forward_pa: p_d, legs_m: legs };
        // On the set point, legs at rest: no flow asked, every valve closed.
        let mut pressure = PressureController::new(&ctl, 1e-3, &bench.params.valve);
        assert_eq!(pressure.update(&model, &demand, &p_d, &legs), Vector6::zeros());
        // 0.1 bar low on muscle 1: p'_cmd = kp e + ki e dt = 500 * 1e4 + 5000 * 1e4 * 1e-3
        // = 5.05e6 Pa/s, m' = V p'_cmd / (n R T) (legs at rest: V' = 0), through the supply
        // side: the spool opens the fraction m' / (C rho_0 sqrt(T_0 / T) p_s psi(p / p_s)).
        let mut pressure = PressureController::new(&ctl, 1e-3, &bench.params.valve);
        let mut p = p_d;
        p[0] -= 1e4;
        let u = pressure.update(&model, &demand, &p, &legs);
        assert!(u[0] > 0.0 && u.iter().skip(1).all(|x| *x == 0.0), "{u}");
        let v = &bench.params.valve;
        let rt = valve::R_AIR_J_KG_K * v.temperature_k;
        let mdot = bench.params.muscle.volume_m3(bench.contraction_pct(legs[0])) / (v.polytropic_exponent * rt) * 5.05e6;
        let psi = valve::iso6358_psi((p[0] + v.ambient_pressure_pa) / v.supply_pressure_pa, v.critical_pressure_ratio);
        let cap =
            v.sonic_conductance_m3_s_pa * valve::RHO_ANR_KG_M3 * (valve::T_ANR_K / v.temperature_k).sqrt() * v.supply_pressure_pa * psi;
        let opening = v.opening(u[0]);
        assert!((opening / (mdot / cap) - 1.0).abs() < 1e-2, "open fraction {opening} for {}", mdot / cap);
    }
}
