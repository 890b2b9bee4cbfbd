//! The electric hexapod of seed 000: six vector-controlled stepper linear drives
//! ([`super::LinearDrive`]'s models) carrying the platform, the payload and its loose parts.
//!
//! # Mechanics
//! The platform (plate + payload + loose parts, [`Mechanics`]) is driven by the axial drive
//! forces `F_i = K_w T_e,i - F_fr,i` along the legs, `Q = J^T F`. Each leg's axial motion is
//! tied to the platform (`L = IK(q)`), so the rotor's reflected inertia `m_r = J K_w^2`
//! (6.9e5 kg per leg with the seed's numbers) is an axial point mass on every leg:
//!
//! ```text
//! (M_p(q) + J^T diag(m_r) J) q'' = Q_p(q, q') + J^T (F - m_r (J' q'))
//! ```
//!
//! `M_p` is the rigid-composite block of [`Mechanics`]; the loose parts enter through
//! [`Mechanics::accelerations`] (their Schur complement cancels, see there), which is linear in
//! the external force: this module calls it once to get `Q_p` (as `M_p a_0`), solves the
//! augmented system, and — with loose parts — calls it a second time with the external force
//! that reproduces the augmented `q''`, so the parts' accelerations are consistent with it.
//! `J' q'` is `q'^T (d^2 L / dq^2) q'`, by a central second difference of the leg lengths along
//! `q'`. A clean change to `mechanics.rs` would be an `accelerations_with_leg_masses(state,
//! q_ext, j, m_r, bias)` that adds `J^T m_r J` to the platform block before its Cholesky
//! factorisation (one pass instead of two).
//!
//! **Legs** are cylinders. The upper leg (rod, moving with the nut) is lumped as a point mass at
//! its platform joint (merged into the plate: it follows the joint, axial motion included); the
//! lower leg (motor and screw housing) is lumped at its base joint, which does not move, so it
//! loads only the base. Leg rotation about the joints is neglected (legs swing by microradians
//! on this bench).
//!
//! # Integration scheme
//! Each sample period `1 / sample_rate_hz` is split into `substeps` steps `h` (default 10, i.e.
//! `h = 1e-4 s` at 1 kHz, the controller period). Per step:
//! * each drive's vector controller runs when due (every `drive.control.sample_time_s`) on the
//!   true shaft angle, speed and winding currents (ideal inner-loop sensors) and holds its phase
//!   voltages (ZOH);
//! * each drive's friction is advanced by its implicit bristle update with the leg velocity at
//!   the start of the step and held over the step (operator splitting, as in `LinearDrive`);
//! * the platform, the loose parts and the twelve winding currents are advanced together by
//!   classical RK4 (`run::rk4_step`): currents, back-EMF and torque see the leg length
//!   and speed of every stage.
//!   The mass matrix, Jacobian and `J' q'` (and, for a payload without loose parts, the
//!   rigid composite's gravity and velocity terms) are evaluated once per step: they change by
//!   < 1e-8 relative over 1e-4 s at the drives' 0.38 mm/s.
//!
//! # Sensors
//! `leg_i` comes from a motor encoder (`encoder_counts_per_rev` counts per shaft revolution,
//! default 4000, i.e. 1.0e-8 m of leg per count), `current_a_i`, `current_b_i` are the phase
//! currents with Gaussian noise (`current_noise_a`, default 5 mA) and quantisation
//! (`current_resolution_a`, default 1 mA), seeded. The measured pose is forward kinematics of
//! the measured legs, warm-started from the previous sample. The channels and their order are
//! in [`channels`](mod@super::channels).
//!
//! # The run
//! [`ElectricBench`] implements `run::Plant`: the loop itself (progress, onsets, sensors, forward
//! kinematics, observer, divergence check) is `sim/src/run.rs`'s, shared with the pneumatic
//! bench.

use nalgebra::{Cholesky, Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::channels::{self, PhaseCurrents};
use super::control::VectorController;
use super::error::ElectricError;
use super::friction::{FrictionParams, FrictionState};
use super::params::DriveParams;
use super::park::{AbFrame, DqFrame, inverse_park, park};
use super::stepper::{current_derivatives, detent_torque_n_m, electromagnetic_torque};
use crate::error::SimError;
use crate::excitation::LegLimits;
use crate::geometry::Geometry;
use crate::kinematics::{FkOptions, Hexapod, LegState, Pose};
use crate::mechanics::{MechState, Mechanics, PartState};
use crate::output::{CycleObserver, RunOutput, RunStats, Signal};
use crate::payload::{MassProperties, Payload};
use crate::run::{self, Channels, Measured, Plant, PlantState, RunOptions, mech_add_scaled, mech_set_axpy};
use crate::sensors::{NoiseSource, SensorModel};
use crate::trajectory::{Setpoint, Trajectory};

/// A solid cylinder (one half of a leg).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    /// Density, kg/m^3.
    pub density_kg_m3: f64,
    /// Radius, m.
    pub radius_m: f64,
    /// Length, m.
    pub length_m: f64,
}

impl Cylinder {
    /// Mass `rho pi r^2 l`, kg.
    pub fn mass_kg(&self) -> f64 {
        self.density_kg_m3 * std::f64::consts::PI * self.radius_m * self.radius_m * self.length_m
    }
}

/// Sensors of the electric bench (noise scaled by the job's noise factor).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElectricSensors {
    /// Motor encoder counts per shaft revolution (default: `4000`, i.e. 1.0e-8 m of leg).
    pub encoder_counts_per_rev: f64,
    /// Standard deviation of the phase-current noise, A (default: `0.005`).
    pub current_noise_a: f64,
    /// Resolution of the phase-current measurement, A (default: `0.001`).
    pub current_resolution_a: f64,
}

impl Default for ElectricSensors {
    fn default() -> Self {
        // The current resolution is the one the bench's layout declares for its phase currents.
        let current_resolution_a = hexbench_core::layout::ELECTRIC
            .resolution(hexbench_core::ChannelKind::Actuator)
            .expect("the electric layout declares the phase currents' resolution");
        Self { encoder_counts_per_rev: 4000.0, current_noise_a: 0.005, current_resolution_a }
    }
}

/// Every parameter of the electric bench; defaults are seed 000's where it gives them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElectricParams {
    /// Hexapod geometry (default: seed 000's).
    pub geometry: Geometry,
    /// Platform mass, kg (default: `100`, seed 000).
    pub platform_mass_kg: f64,
    /// Principal platform inertia about its centre of gravity, kg m^2 (default: seed 000's
    /// printed `[4900, 4900, 6300]`, implausibly large for a 0.3 m platform of 100 kg, whose
    /// solid-disc value would be about `[1.1, 1.1, 1.1]`; configurable).
    pub platform_inertia_kg_m2: [f64; 3],
    /// Platform centre of gravity in K, m (default: `[0, 0, 0]`).
    pub platform_cog_m: [f64; 3],
    /// Lower leg (motor and screw housing; lumped at the base joint) (default: aluminium,
    /// 2700 kg/m^3, r = 0.03 m, l = 0.25 m: 1.91 kg).
    pub lower_leg: Cylinder,
    /// Upper leg (rod moving with the nut; lumped at the platform joint) (default: steel,
    /// 7850 kg/m^3, r = 0.01 m, l = 0.25 m: 0.62 kg).
    pub upper_leg: Cylinder,
    /// The linear drive of every leg (motor, transmission, friction, controller).
    pub drive: DriveParams,
    /// Sensors.
    pub sensors: ElectricSensors,
    /// Integration steps per sample (default: `10`: 1e-4 s at 1 kHz; 1..=1000). The step must
    /// not exceed the drive controller's period.
    pub substeps: usize,
    /// Leg stroke, m, centred on the neutral leg length (default: `0.1`, i.e. +-50 mm).
    pub stroke_m: f64,
    /// Fraction of the back-EMF speed limit `U / (K_m K_w)` the trajectory may ask for
    /// (default: `0.9`: the rest is voltage headroom for `R I` and the current loops).
    pub speed_limit_fraction: f64,
    /// Fraction of the acceleration limit `K_w K_m I_max / (J K_w^2)` the trajectory may ask
    /// for (default: `0.5`).
    pub acceleration_limit_fraction: f64,
    /// Factor on the drive friction (default: `1`): scales `f_c`, `f_ba`, `sigma_0`, `sigma_1`
    /// and `sigma_2` together, so the pre-sliding range `z_ba`, `z_ss` is unchanged and the
    /// force scales; `0` is friction-free. The seed's remark "break-away 20-30 % of the rated
    /// force" is `0.25 K_w K_m I_rated / f_ba` = 1831.7 with the defaults.
    pub friction_scale: f64,
    /// Current feed-forward to the position loops: the set point's velocity through `K_d` and
    /// the nominal rigid model's inverse dynamics with the rotor inertia (default: `true`).
    pub feed_forward: bool,
}

impl Default for ElectricParams {
    fn default() -> Self {
        Self {
            geometry: Geometry::default(),
            platform_mass_kg: 100.0,
            platform_inertia_kg_m2: [4900.0, 4900.0, 6300.0],
            platform_cog_m: [0.0; 3],
            lower_leg: Cylinder { density_kg_m3: 2700.0, radius_m: 0.03, length_m: 0.25 },
            upper_leg: Cylinder { density_kg_m3: 7850.0, radius_m: 0.01, length_m: 0.25 },
            drive: DriveParams::default(),
            sensors: ElectricSensors::default(),
            substeps: 10,
            stroke_m: 0.1,
            speed_limit_fraction: 0.9,
            acceleration_limit_fraction: 0.5,
            friction_scale: 1.0,
            feed_forward: true,
        }
    }
}

/// A ready-to-run electric bench.
#[derive(Debug, Clone)]
pub struct ElectricBench {
    params: ElectricParams,
    hex: Hexapod,
    /// Leg length at zero extension (the neutral pose), m.
    l0: Vector6<f64>,
}

/// Plant state integrated by RK4: mechanics and the winding currents `(I_a, I_b)` per leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct State {
    mech: MechState,
    cur: [[f64; 2]; 6],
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
        for i in 0..6 {
            self.cur[i][0] = s.cur[i][0] + d.cur[i][0] * h;
            self.cur[i][1] = s.cur[i][1] + d.cur[i][1] * h;
        }
    }

    #[inline(always)]
    fn add_scaled(&mut self, d: &State, h: f64, parts: usize) {
        mech_add_scaled(&mut self.mech, &d.mech, h, parts);
        for i in 0..6 {
            self.cur[i][0] += d.cur[i][0] * h;
            self.cur[i][1] += d.cur[i][1] * h;
        }
    }
}

/// The drive's q-axis current telemetry: `I_q` averaged over each sample period centred on the
/// sample instant ([`sample_window_weights`]), with its own noise stream (so the other
/// channels' noise does not depend on it).
#[derive(Debug, Clone)]
struct IqTelemetry {
    /// Per substep, its weight in this sample's window and in the next one's.
    w_this: Vec<f64>,
    w_next: Vec<f64>,
    /// The substep after which this sample's window is complete.
    close_at: usize,
    /// Running sums of this window and the next.
    acc: [f64; 6],
    weight: f64,
    acc_next: [f64; 6],
    weight_next: f64,
    /// Noise of the average: the phase-current noise averaged over the substeps, A.
    noise_sd: f64,
    noise: NoiseSource,
    /// The last complete window's value per drive, A.
    sample_a: [f64; 6],
}

impl IqTelemetry {
    fn new(substeps: usize, noise_sd: f64, seed: u64) -> Self {
        let (w_this, w_next, close_at) = sample_window_weights(substeps);
        Self {
            w_this,
            w_next,
            close_at,
            acc: [0.0; 6],
            weight: 0.0,
            acc_next: [0.0; 6],
            weight_next: 0.0,
            noise_sd,
            noise: NoiseSource::new(seed),
            sample_a: [0.0; 6],
        }
    }

    /// Adds the drives' `I_q` at substep `sub`; closes the sample's window after its last
    /// substep.
    fn add(&mut self, sub: usize, iq: &[f64; 6]) {
        for i in 0..6 {
            self.acc[i] += self.w_this[sub] * iq[i];
            self.acc_next[i] += self.w_next[sub] * iq[i];
        }
        self.weight += self.w_this[sub];
        self.weight_next += self.w_next[sub];
        if sub == self.close_at {
            for i in 0..6 {
                self.sample_a[i] = self.acc[i] / self.weight + self.noise_sd * self.noise.normal();
            }
            self.acc = self.acc_next;
            self.weight = self.weight_next;
            self.acc_next = [0.0; 6];
            self.weight_next = 0.0;
        }
    }
}

/// What an electric run carries from cycle to cycle.
#[derive(Debug, Clone)]
pub(crate) struct Cycle {
    /// Integration step, s (the loop's: the sample period over `substeps`).
    h: f64,
    /// Each drive's vector controller, its next due time and its held phase voltages.
    ctl: [VectorController; 6],
    next_ctl_s: f64,
    voltages: [[f64; 2]; 6],
    /// Per sample: shaft-angle references and feed-forward currents.
    theta_ref: Vector6<f64>,
    i_ff: Vector6<f64>,
    /// Whether the drives have friction (`friction_scale > 0`), and each drive's bristle state.
    friction_on: bool,
    fric: [FrictionState; 6],
    /// Encoder step, rad.
    enc_step: f64,
    current_sensor: SensorModel,
    iq: IqTelemetry,
}

/// What stays fixed over one integration step.
#[derive(Debug, Clone)]
pub(crate) struct StepFrame {
    j: Matrix6<f64>,
    m_p: Matrix6<f64>,
    chol: Cholesky<f64, nalgebra::Const<6>>,
    /// `J^T m_r (J' q')`.
    bias_q: Vector6<f64>,
    /// `Q_p` of the rigid composite (gravity and velocity terms), used when no part is loose.
    q_rigid: Vector6<f64>,
    any_loose: bool,
    voltages: [[f64; 2]; 6],
    friction_n: Vector6<f64>,
}

impl ElectricBench {
    /// Validates the parameters and builds the bench.
    pub fn new(params: ElectricParams) -> Result<Self, SimError> {
        params.geometry.validate("bench.params.geometry")?;
        // Each part of the drive checked on its own, so that a refusal names the field.
        let d = &params.drive;
        let parts: [(&str, Result<(), ElectricError>); 4] = [
            ("motor", d.motor.validate()),
            ("transmission", d.transmission.validate()),
            ("friction", d.friction.validate()),
            ("control", d.control.validate()),
        ];
        for (part, r) in parts {
            r.map_err(|ElectricError::InvalidParameter { name, value }| {
                SimError::invalid(
                    format!("bench.params.drive.{part}.{name}"),
                    format!("out of its physical range (non-finite, negative, zero or misordered), got {value}"),
                )
            })?;
        }
        let pos = [
            ("platform_mass_kg", params.platform_mass_kg),
            ("platform_inertia_kg_m2[0]", params.platform_inertia_kg_m2[0]),
            ("platform_inertia_kg_m2[1]", params.platform_inertia_kg_m2[1]),
            ("platform_inertia_kg_m2[2]", params.platform_inertia_kg_m2[2]),
            ("stroke_m", params.stroke_m),
            ("speed_limit_fraction", params.speed_limit_fraction),
            ("acceleration_limit_fraction", params.acceleration_limit_fraction),
            ("sensors.encoder_counts_per_rev", params.sensors.encoder_counts_per_rev),
        ];
        for (n, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::invalid(format!("bench.params.{n}"), format!("must be positive, got {v}")));
            }
        }
        let non_neg = [
            ("friction_scale", params.friction_scale),
            ("sensors.current_noise_a", params.sensors.current_noise_a),
            ("sensors.current_resolution_a", params.sensors.current_resolution_a),
            ("lower_leg.density_kg_m3", params.lower_leg.density_kg_m3),
            ("lower_leg.radius_m", params.lower_leg.radius_m),
            ("lower_leg.length_m", params.lower_leg.length_m),
            ("upper_leg.density_kg_m3", params.upper_leg.density_kg_m3),
            ("upper_leg.radius_m", params.upper_leg.radius_m),
            ("upper_leg.length_m", params.upper_leg.length_m),
        ];
        for (n, v) in non_neg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::invalid(format!("bench.params.{n}"), format!("must be non-negative, got {v}")));
            }
        }
        if params.substeps == 0 || params.substeps > 1000 {
            return Err(SimError::invalid("bench.params.substeps", format!("must be 1..=1000, got {}", params.substeps)));
        }
        if params.speed_limit_fraction > 1.0 {
            return Err(SimError::invalid("bench.params.speed_limit_fraction", "must be at most 1"));
        }
        let hex = Hexapod::new(params.geometry);
        let l0 = hex.leg_lengths(&hex.neutral_pose());
        Ok(Self { params, hex, l0 })
    }

    /// The parameters.
    pub fn params(&self) -> &ElectricParams {
        &self.params
    }

    /// The kinematic model.
    pub fn hexapod(&self) -> &Hexapod {
        &self.hex
    }

    /// Leg lengths at zero drive extension (the neutral pose), m.
    pub fn zero_leg_lengths_m(&self) -> Vector6<f64> {
        self.l0
    }

    /// Leg limits: the stroke around the neutral length, `speed_limit_fraction` of the back-EMF
    /// speed limit `U / (K_m K_w)` and `acceleration_limit_fraction` of the rated force over the
    /// reflected rotor inertia.
    pub fn leg_limits(&self) -> LegLimits {
        let d = &self.params.drive;
        let l0 = self.l0[0];
        let a_max = d.transmission.k_w() * d.motor.torque_constant_n_m_per_a * d.control.current_limit_a / d.reflected_inertia_kg();
        LegLimits {
            min_length_m: l0 - 0.5 * self.params.stroke_m,
            max_length_m: l0 + 0.5 * self.params.stroke_m,
            max_velocity_m_s: self.params.speed_limit_fraction * d.max_leg_speed_m_s(),
            max_acceleration_m_s2: self.params.acceleration_limit_fraction * a_max,
        }
    }

    /// Axial drive force of leg `leg` (0-based) from its measured length and phase currents,
    /// `K_m I_q K_w` with `I_q` by the Park transform at the encoder angle
    /// `theta = K_w (L - L_0)`, N (positive pushing the platform away from the base). Detent and
    /// friction are not included. This is the force model analysis is given for this bench.
    pub fn leg_force_from_currents_n(&self, leg: usize, leg_length_m: f64, current_a_a: f64, current_b_a: f64) -> f64 {
        let d = &self.params.drive;
        let theta = d.transmission.shaft_angle_rad(leg_length_m - self.l0[leg]);
        let iq = park(AbFrame { a: current_a_a, b: current_b_a }, d.motor.electrical_angle_rad(theta)).q;
        d.transmission.force_n(d.motor.torque_constant_n_m_per_a * iq)
    }

    /// Axial drive force from the drive's q-axis current, `K_w K_m I_q`, N (detent and friction
    /// not included).
    pub fn leg_force_from_iq_n(&self, current_q_a: f64) -> f64 {
        let d = &self.params.drive;
        d.transmission.force_n(d.motor.torque_constant_n_m_per_a * current_q_a)
    }

    /// The friction parameters in effect (the drive's, scaled by `friction_scale`), or `None`
    /// when friction is off.
    pub fn effective_friction(&self) -> Option<FrictionParams> {
        let k = self.params.friction_scale;
        if k == 0.0 {
            return None;
        }
        let f = self.params.drive.friction;
        Some(FrictionParams {
            sigma0_n_per_m: f.sigma0_n_per_m * k,
            sigma1_n_s_per_m: f.sigma1_n_s_per_m * k,
            sigma2_n_s_per_m: f.sigma2_n_s_per_m * k,
            coulomb_force_n: f.coulomb_force_n * k,
            breakaway_force_n: f.breakaway_force_n * k,
            ..f
        })
    }

    /// Mass of the plate with the upper legs lumped at the platform joints (relative to the
    /// platform frame's origin).
    fn plate_with_upper_legs(&self) -> MassProperties {
        let p = &self.params;
        let mut plate = MassProperties::new(p.platform_mass_kg, Vector3::from(p.platform_cog_m), p.platform_inertia_kg_m2);
        let m_up = p.upper_leg.mass_kg();
        if m_up > 0.0 {
            let (_, joints) = p.geometry.joints();
            for b in joints {
                plate = plate.merge(&MassProperties { mass_kg: m_up, cog_m: b, inertia_kg_m2: nalgebra::Matrix3::zeros() });
            }
        }
        plate
    }

    /// `J' q' = q'^T (d^2 L / dq^2) q'` by a central second difference along `q'`.
    fn leg_bias(&self, q: &Pose, qd: &Vector6<f64>, l: &Vector6<f64>) -> Vector6<f64> {
        let n = qd.norm();
        if n == 0.0 {
            return Vector6::zeros();
        }
        let eps = 1e-3;
        let d = qd * (eps / n);
        let lp = self.hex.leg_lengths(&(q + d));
        let lm = self.hex.leg_lengths(&(q - d));
        (lp + lm - l * 2.0) * (n * n / (eps * eps))
    }

    fn frame(
        &self,
        plant: &Mechanics,
        s: &State,
        legs: &LegState,
        j: Matrix6<f64>,
        voltages: [[f64; 2]; 6],
        friction_n: Vector6<f64>,
    ) -> StepFrame {
        let m_r = self.params.drive.reflected_inertia_kg();
        let (m_p, id0) = plant.rigid_mass_and_inverse_dynamics(&s.mech.q, &s.mech.qd, &Vector6::zeros());
        let m_aug = m_p + j.transpose() * j * m_r;
        let chol = Cholesky::new(m_aug).expect("the augmented mass matrix is positive definite");
        let bias_q = j.transpose() * self.leg_bias(&s.mech.q, &s.mech.qd, &legs.lengths_m) * m_r;
        let any_loose = (0..plant.part_count()).any(|k| plant.is_loose(k));
        StepFrame { j, m_p, chol, bias_q, q_rigid: -id0, any_loose, voltages, friction_n }
    }

    /// Plant derivative over one step's frame, at `s` whose leg lengths are `l`.
    fn plant_derivative(&self, plant: &Mechanics, f: &StepFrame, s: &State, l: &Vector6<f64>) -> State {
        let d = &self.params.drive;
        let k_w = d.transmission.k_w();
        let ldot = f.j * s.mech.qd;
        let mut force = Vector6::zeros();
        let mut out = State::default();
        for i in 0..6 {
            let theta = k_w * (l[i] - self.l0[i]);
            let omega = k_w * ldot[i];
            out.cur[i] = current_derivatives(&d.motor, s.cur[i], f.voltages[i], theta, omega);
            force[i] = k_w * electromagnetic_torque(&d.motor, s.cur[i], theta) - f.friction_n[i];
        }
        let q_ext = f.j.transpose() * force;
        out.mech.q = s.mech.qd;
        if !f.any_loose {
            // Rigid payload: Q_p held over the step like M_p (velocity terms are ~1e-12 N).
            out.mech.qd = f.chol.solve(&(f.q_rigid + q_ext - f.bias_q));
        } else {
            let a0 = plant.accelerations(&s.mech, &q_ext);
            let qdd = f.chol.solve(&(f.m_p * a0.qdd - f.bias_q));
            out.mech.qd = qdd;
            let a = plant.accelerations(&s.mech, &(q_ext + f.m_p * (qdd - a0.qdd)));
            for k in 0..plant.part_count() {
                out.mech.parts[k] = PartState { q: s.mech.parts[k].qd, qd: a.parts[k] };
            }
        }
        out
    }

    /// Runs a trajectory with a payload (the shared loop of `sim/src/run.rs`). Same contract as the
    /// pneumatic bench's `run`: `progress` gets the fraction done about every 0.1 s of simulated
    /// time and returns `false` to cancel.
    ///
    /// Channels ([`channels`](mod@super::channels)): `leg_1..6` (m, encoder), `current_a_1..6`,
    /// `current_b_1..6` (A, phase currents sampled at the sample instant), the measured pose
    /// `x .. yaw`, `current_q_1..6` (A, the drive's q-axis current averaged over one sample
    /// period centred on the sample instant, see [`sample_window_weights`]); commands
    /// `cmd_x .. cmd_yaw`; truth (on request) `true_x .. true_yaw`, `true_leg_1..6`,
    /// `friction_1..6` (N) and `part{k}_w`.
    ///
    /// # Errors
    /// [`SimError::Diverged`] when the state becomes non-finite or forward kinematics fails.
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

/// The electric bench in the shared run loop: encoders and phase currents at the sample
/// instant, the set point turned into shaft-angle references and feed-forward currents once per
/// sample, and per integration step the drives' controllers (when due), friction and `I_q`
/// telemetry.
impl Plant for ElectricBench {
    type State = State;
    type Cycle = Cycle;
    type Actuators = PhaseCurrents;
    type Row = channels::Row;
    type Held = StepFrame;

    fn hexapod(&self) -> &Hexapod {
        &self.hex
    }

    fn plate(&self) -> MassProperties {
        self.plate_with_upper_legs()
    }

    fn substeps(&self) -> usize {
        self.params.substeps
    }

    fn fk_options(&self) -> FkOptions {
        FkOptions { tolerance_m: 1e-12, max_iterations: 30, singular_rcond: 1e-9 }
    }

    fn channels(&self, n: usize, record_truth: bool, parts: usize) -> Channels {
        channels::channels(n, record_truth, parts)
    }

    /// Winding currents holding the statics of the nominal model on the first set point
    /// (`I_d = 0`), the current loops' integrators preset to hold them.
    fn start(&self, nominal: &Mechanics, sp0: &Setpoint, s: &mut State, opts: &RunOptions) -> Result<Cycle, SimError> {
        let p = &self.params;
        let d = &p.drive;
        let k_w = d.transmission.k_w();
        let k_m = d.motor.torque_constant_n_m_per_a;
        let mut ctl = [VectorController::default(); 6];
        let friction = self.effective_friction();
        let j0 = self.hex.jacobian(&sp0.pose);
        let f0 = j0
            .transpose()
            .lu()
            .solve(&nominal.rigid_inverse_dynamics(&sp0.pose, &Vector6::zeros(), &Vector6::zeros()))
            .ok_or(SimError::Diverged { time_s: 0.0, what: "singular Jacobian at the start pose".into() })?;
        let legs0 = self.hex.leg_lengths(&sp0.pose);
        for i in 0..6 {
            let theta = k_w * (legs0[i] - self.l0[i]);
            let iq = (f0[i] / k_w - detent_torque_n_m(&d.motor, theta)) / k_m;
            let ab = inverse_park(DqFrame { d: 0.0, q: iq }, d.motor.electrical_angle_rad(theta));
            s.cur[i] = [ab.a, ab.b];
            ctl[i].integral_q_v = d.motor.resistance_ohm * iq;
        }
        let ns = opts.noise_scale;
        let iq_noise_sd = p.sensors.current_noise_a * ns / (p.substeps as f64).sqrt();
        let dt = 1.0 / opts.sample_rate_hz;
        Ok(Cycle {
            h: dt / p.substeps as f64,
            ctl,
            next_ctl_s: 0.0,
            voltages: [[0.0; 2]; 6],
            theta_ref: Vector6::zeros(),
            i_ff: Vector6::zeros(),
            friction_on: friction.is_some(),
            fric: [FrictionState::new(friction.unwrap_or(d.friction)); 6],
            enc_step: std::f64::consts::TAU / p.sensors.encoder_counts_per_rev,
            current_sensor: SensorModel { noise_sd: p.sensors.current_noise_a * ns, resolution: p.sensors.current_resolution_a },
            iq: IqTelemetry::new(p.substeps, iq_noise_sd, opts.seed ^ 0x4951_5f54_454c_454d),
        })
    }

    /// The encoders (quantised shaft angles, as leg lengths), then per drive phases A and B.
    fn sense(
        &self,
        c: &mut Cycle,
        s: &State,
        legs_m: &Vector6<f64>,
        noise: &mut NoiseSource,
        stats: &mut RunStats,
    ) -> (Vector6<f64>, PhaseCurrents) {
        let k_w = self.params.drive.transmission.k_w();
        let mut legs_meas = Vector6::zeros();
        for i in 0..6 {
            let theta = k_w * (legs_m[i] - self.l0[i]);
            legs_meas[i] = self.l0[i] + (theta / c.enc_step).round() * c.enc_step / k_w;
        }
        let mut cur = PhaseCurrents { a: [0.0; 6], b: [0.0; 6] };
        for i in 0..6 {
            cur.a[i] = c.current_sensor.read(s.cur[i][0], noise);
            cur.b[i] = c.current_sensor.read(s.cur[i][1], noise);
            for v in [cur.a[i], cur.b[i]] {
                stats.actuator_range.0 = stats.actuator_range.0.min(v);
                stats.actuator_range.1 = stats.actuator_range.1.max(v);
            }
        }
        (legs_meas, cur)
    }

    fn record_truth(&self, c: &Cycle, s: &State, legs_m: &Vector6<f64>, parts: usize, truth: &mut [Signal]) {
        channels::record_truth(truth, &s.mech, legs_m, &c.fric.map(|f| f.force_n), parts);
    }

    /// Set point -> shaft-angle references and feed-forward currents (held over the sample).
    fn control(
        &self,
        c: &mut Cycle,
        nominal: &Mechanics,
        t: f64,
        sp: &Setpoint,
        _m: &Measured<PhaseCurrents>,
    ) -> Result<Vector6<f64>, SimError> {
        let d = &self.params.drive;
        let k_w = d.transmission.k_w();
        let k_m = d.motor.torque_constant_n_m_per_a;
        let m_r = d.reflected_inertia_kg();
        let legs_d = self.hex.legs(&sp.pose);
        let j_d = self.hex.jacobian_from(&sp.pose, &legs_d);
        let ldot_d = j_d * sp.velocity;
        for i in 0..6 {
            c.theta_ref[i] = k_w * (legs_d.lengths_m[i] - self.l0[i]);
        }
        if self.params.feed_forward {
            let lddot_d = j_d * sp.acceleration + self.leg_bias(&sp.pose, &sp.velocity, &legs_d.lengths_m);
            let q_id = nominal.rigid_inverse_dynamics(&sp.pose, &sp.velocity, &sp.acceleration);
            let f_id = j_d
                .transpose()
                .lu()
                .solve(&q_id)
                .ok_or_else(|| SimError::Diverged { time_s: t, what: "singular Jacobian at the set point".into() })?;
            for i in 0..6 {
                let f = f_id[i] + m_r * lddot_d[i];
                c.i_ff[i] = f / (k_w * k_m) + d.control.position_kd_a_s_per_rad * k_w * ldot_d[i];
            }
        }
        Ok(legs_d.lengths_m)
    }

    /// At the start of each step: the `I_q` telemetry of this state, each drive's controller
    /// when due (on the true shaft angle, speed and currents), its friction advanced by one
    /// implicit bristle step, and the step's frame.
    fn hold(&self, c: &mut Cycle, plant: &Mechanics, s: &State, legs: &LegState, sub: usize, t_s: f64) -> StepFrame {
        let d = &self.params.drive;
        let k_w = d.transmission.k_w();
        let h = c.h;
        let j = self.hex.jacobian_from(&s.mech.q, legs);
        let l = legs.lengths_m;
        let ldot = j * s.mech.qd;
        let mut iq = [0.0; 6];
        for i in 0..6 {
            let theta = k_w * (l[i] - self.l0[i]);
            iq[i] = park(AbFrame { a: s.cur[i][0], b: s.cur[i][1] }, d.motor.electrical_angle_rad(theta)).q;
        }
        c.iq.add(sub, &iq);
        let ctl_period = d.control.sample_time_s;
        if t_s + 0.5 * h.min(ctl_period) >= c.next_ctl_s {
            for i in 0..6 {
                let out = c.ctl[i].update(
                    &d.control,
                    &d.motor,
                    c.theta_ref[i],
                    k_w * (l[i] - self.l0[i]),
                    k_w * ldot[i],
                    AbFrame { a: s.cur[i][0], b: s.cur[i][1] },
                    c.i_ff[i],
                );
                c.voltages[i] = out.voltage_ab_v.to_array();
            }
            c.next_ctl_s += ctl_period;
            if c.next_ctl_s <= t_s {
                c.next_ctl_s = t_s + ctl_period;
            }
        }
        let mut friction_n = Vector6::zeros();
        for i in 0..6 {
            if c.friction_on {
                friction_n[i] = c.fric[i].step(ldot[i], h);
            }
        }
        self.frame(plant, s, legs, j, c.voltages, friction_n)
    }

    fn derivative(&self, plant: &Mechanics, f: &StepFrame, s: &State, legs: &LegState, d: &mut State) {
        *d = self.plant_derivative(plant, f, s, &legs.lengths_m);
    }

    fn row(&self, c: &Cycle, m: &Measured<PhaseCurrents>) -> channels::Row {
        channels::row(m, &c.iq.sample_a)
    }

    fn end_cycle(&self, s: &mut State) -> Result<(), &'static str> {
        if s.mech.q.iter().all(|x| x.is_finite()) && s.cur.iter().flatten().all(|x| x.is_finite()) {
            Ok(())
        } else {
            Err("non-finite platform or current state")
        }
    }
}

/// Weights of the substep states in a sample-period average centred on the sample instant.
///
/// The states of one sample period are at `t_k + j h`, `j = 0 .. substeps` (`h = dt /
/// substeps`). The window of sample `k` is `[t_k - dt/2, t_k + dt/2]`, by the trapezoidal rule
/// for an even count (the states at `+-dt/2` weigh one half, shared with the neighbouring
/// window) and the midpoint rule for an odd one. Returns, per substep index, its weight in the
/// current sample's window and in the next sample's window, and the substep index after which
/// the current window is complete. One substep is a point sample.
pub fn sample_window_weights(substeps: usize) -> (Vec<f64>, Vec<f64>, usize) {
    let s = substeps.max(1);
    let m = s / 2;
    let (this, next): (Vec<f64>, Vec<f64>) = if s.is_multiple_of(2) {
        (0..s)
            .map(|j| match j.cmp(&m) {
                std::cmp::Ordering::Less => (1.0, 0.0),
                std::cmp::Ordering::Equal => (0.5, 0.5),
                std::cmp::Ordering::Greater => (0.0, 1.0),
            })
            .unzip()
    } else {
        (0..s).map(|j| if j <= m { (1.0, 0.0) } else { (0.0, 1.0) }).unzip()
    };
    (this, next, m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Hold;

    #[test]
    fn sample_window_weights_sum_to_one_period_and_are_centred() {
        for s in 1..=12usize {
            let (a, b, close) = sample_window_weights(s);
            // Window of sample k: this period's weights at offsets j, the previous period's
            // `next` weights at offsets j - s.
            let total: f64 = a.iter().sum::<f64>() + b.iter().sum::<f64>();
            assert!((total - s as f64).abs() < 1e-12, "substeps {s}");
            let centre: f64 = a.iter().enumerate().map(|(j, w)| w * j as f64).sum::<f64>()
                + b.iter().enumerate().map(|(j, w)| w * (j as f64 - s as f64)).sum::<f64>();
            assert!(centre.abs() < 1e-12, "substeps {s}: centre {centre}");
            assert!(a[close] > 0.0 && a[close + 1..].iter().all(|w| *w == 0.0));
        }
        assert_eq!(sample_window_weights(1), (vec![1.0], vec![0.0], 0));
        assert_eq!(sample_window_weights(4), (vec![1.0, 1.0, 0.5, 0.0], vec![0.0, 0.0, 0.5, 1.0], 2));
    }

    fn rigid() -> Payload {
        serde_json::from_str(r#"{"mass_kg": 20}"#).unwrap()
    }

    #[test]
    fn electric_bench_holds_the_neutral_pose_under_gravity() {
        let bench = ElectricBench::new(ElectricParams::default()).unwrap();
        let traj = Hold { pose: bench.hexapod().neutral_pose(), duration_s: 0.5 };
        let opts = RunOptions { sample_rate_hz: 1000.0, noise_scale: 0.0, seed: 1, record_truth: true };
        let out = bench.run(&rigid(), &traj, &opts, &mut |_| true).unwrap();
        for name in ["true_x", "true_y", "true_z", "true_roll", "true_pitch", "true_yaw"] {
            let s = &out.channel(name).unwrap().samples;
            let dev = s.iter().map(|v| (v - s[0]).abs()).fold(0.0, f64::max);
            println!("{name}: max deviation {dev:.3e}");
            assert!(dev < 1e-8, "{name} moved by {dev:e}");
        }
        assert_eq!(out.channels.len(), 30);
        assert!(out.channel("current_b_1").is_some());
        // Holding the statics: the drive's averaged I_q carries each leg's share of the weight,
        // K_w K_m I_q = the static leg force (within the detent term the currents also hold).
        let q = &out.channel("current_q_1").unwrap().samples;
        assert_eq!(q.len(), out.channel("leg_1").unwrap().samples.len());
        let f = bench.leg_force_from_iq_n(q[q.len() / 2]);
        assert!(f > 50.0 && f < 1000.0, "static leg force from I_q: {f} N");
    }
}
