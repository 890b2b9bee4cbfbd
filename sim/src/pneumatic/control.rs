//! The pneumatic bench's controllers (seed 001 Fig. 4), run every control cycle (1 ms) on the
//! sensor readings of the cycle:
//!
//! * [`PositionController`]: inverse-dynamics feed-forward of the nominal rigid model plus a
//!   PID in pose space scaled by the nominal mass matrix; the leg forces `J^-T Q` are turned
//!   into muscle pressure set points by inverting eq. 15 ([`PressureDemand`]);
//! * [`PressureController`]: per muscle, a PID on the pressure plus the set point's rate gives
//!   a pressure rate, the chamber equation the mass flow that yields it, and a look-up table
//!   inverting the valve characteristic the spool command.
//!
//! Both are designed on [`ControlModel`], the bench as its operator knows it (the payload as
//! one rigid body of the known total mass).

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

use super::muscle::{MuscleForce, MuscleGeometry, MuscleLeg};
use super::valve::{self, ValveLut, ValveParams};
use crate::error::SimError;
use crate::kinematics::{Hexapod, Pose};
use crate::mechanics::Mechanics;
use crate::spring::CentreSpring;
use crate::trajectory::Setpoint;

/// Gains and limits of the controllers.
///
/// The position loop is a PID in pose space scaled by the nominal mass matrix (a
/// computed-torque design): `Q_fb = M(q_d) (w^2 e + 2 zeta w e' + w^2 w_i int e)` with
/// `e = q_d - q_measured` (the pose from forward kinematics of the measured legs), so every
/// DOF gets the same bandwidth `w` whatever its inertia. The leg forces are
/// `J^-T (Q_ff + Q_fb)`, turned into pressures by inverting eq. 15.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PneumaticControl {
    /// Bandwidth `w / 2 pi` of the position loop, in Hz (default: `2`; the `damped-servo`
    /// preset: `8`).
    pub position_bandwidth_hz: f64,
    /// Damping ratio of the position loop (default: `0.5`; `damped-servo`: `0.7`).
    pub position_damping: f64,
    /// Corner frequency `w_i / 2 pi` of the integral action, in Hz (default: `0.5`).
    pub integral_corner_hz: f64,
    /// Corner frequency of the first-order filter on the measured pose rate, in Hz
    /// (default: `60`).
    pub velocity_filter_hz: f64,
    /// Pressure PID proportional gain: commanded pressure rate per pressure error, in 1/s
    /// (default: `300`; `damped-servo`: `500`).
    pub pressure_kp_per_s: f64,
    /// Pressure integral gain, in 1/s^2 (default: `2000`; `damped-servo`: `5000`).
    pub pressure_ki_per_s2: f64,
    /// Lowest pressure the position controller may ask for (gauge), in Pa (default: `0.2e5`).
    pub min_pressure_pa: f64,
    /// Highest pressure it may ask for (gauge), in Pa (default: `6.0e5`).
    pub max_pressure_pa: f64,
    /// Whether the position controller uses the inverse-dynamics feed-forward (default:
    /// `true`).
    pub feed_forward: bool,
}

impl Default for PneumaticControl {
    fn default() -> Self {
        Self {
            position_bandwidth_hz: 2.0,
            position_damping: 0.5,
            integral_corner_hz: 0.5,
            velocity_filter_hz: 60.0,
            pressure_kp_per_s: 300.0,
            pressure_ki_per_s2: 2000.0,
            min_pressure_pa: 0.2e5,
            max_pressure_pa: 6.0e5,
            feed_forward: true,
        }
    }
}

/// First-order low-pass coefficient for a corner frequency at a sample interval.
pub fn low_pass_alpha(corner_hz: f64, dt_s: f64) -> f64 {
    let rc = 1.0 / (std::f64::consts::TAU * corner_hz);
    dt_s / (rc + dt_s)
}

/// Gains of a PID.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// Derivative gain.
    pub kd: f64,
}

/// A discrete PID with a clamped integrator (anti-windup by conditional integration).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pid {
    /// Integral of the error.
    pub integral: f64,
}

impl Pid {
    /// `kp e + ki integral + kd de`, integrating `e` over `dt` only when `integrate` is true.
    pub fn update(&mut self, g: &PidGains, e: f64, de: f64, dt: f64, integrate: bool) -> f64 {
        if integrate {
            self.integral += e * dt;
        }
        g.kp * e + g.ki * self.integral + g.kd * de
    }
}

/// What the controllers know of their bench: kinematics, the nominal rigid model, centre
/// spring, muscles, valves and the valve look-up table (borrowed from the bench each cycle).
#[derive(Debug, Clone, Copy)]
pub struct ControlModel<'a> {
    /// The kinematic model.
    pub hexapod: &'a Hexapod,
    /// The nominal rigid model of platform and payload (every part merged).
    pub nominal: &'a Mechanics,
    /// The centre spring.
    pub spring: &'a CentreSpring,
    /// The centre spring's unloaded pose.
    pub spring_free_pose: &'a Pose,
    /// Leg hardware and muscle length (contraction from a leg length).
    pub leg: &'a MuscleLeg,
    /// The muscle force model (eq. 15).
    pub force: &'a MuscleForce,
    /// Muscle geometry (chamber volume).
    pub muscle: &'a MuscleGeometry,
    /// Valves and air supply.
    pub valve: &'a ValveParams,
    /// The valve characteristic's inverse.
    pub lut: &'a ValveLut,
}

/// A first-order low-pass filter on the finite-difference rate of a sampled vector.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RateFilter {
    /// Filter coefficient per sample ([`low_pass_alpha`]).
    alpha: f64,
    /// The previous sample (none before the first).
    prev: Option<Vector6<f64>>,
    /// The filtered rate.
    rate: Vector6<f64>,
}

impl RateFilter {
    fn new(alpha: f64) -> Self {
        Self { alpha, prev: None, rate: Vector6::zeros() }
    }

    /// Takes the next sample, `dt_s` after the previous one; returns the filtered rate.
    #[inline(always)]
    fn update(&mut self, x: &Vector6<f64>, dt_s: f64) -> Vector6<f64> {
        if let Some(prev) = self.prev {
            let raw = (x - prev) / dt_s;
            self.rate += (raw - self.rate) * self.alpha;
        }
        self.prev = Some(*x);
        self.rate
    }
}

/// What the position controller asks of the pressure controllers, per muscle (gauge, Pa).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureDemand {
    /// Pressure set point: feed-forward plus feedback, clamped to the allowed band.
    pub set_pa: Vector6<f64>,
    /// The feed-forward part alone at the set point's leg lengths (its rate feeds the
    /// pressure controllers forward).
    pub feed_forward_pa: Vector6<f64>,
    /// The set point's leg lengths, m.
    pub legs_m: Vector6<f64>,
}

/// The position controller: `Q_ff + Q_fb`, with `Q_ff` the nominal rigid model's inverse
/// dynamics at the set point less the centre spring (or, without feed-forward, the statics at
/// the start pose) and `Q_fb = M(q_d) (w^2 e + 2 zeta w e' + w^2 w_i int e)`, `e = q_d - q`
/// on the measured pose, `e'` on its low-pass-filtered rate. Leg forces `J^-T Q` become
/// pressures by inverting eq. 15 at the measured contraction; the integral runs only while no
/// pressure set point is saturated (anti-windup).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionController {
    /// Control period, s.
    dt_s: f64,
    /// `w^2` (1/s^2), `w = 2 pi position_bandwidth_hz`.
    w2: f64,
    /// `2 zeta w` (1/s).
    two_zeta_w: f64,
    /// `w^2 w_i` (1/s^3), `w_i = 2 pi integral_corner_hz`.
    w2_wi: f64,
    /// Whether `Q_ff` is the inverse dynamics at the set point.
    feed_forward: bool,
    /// `Q_ff` without feed-forward: the generalized force holding the start pose.
    q_static: Vector6<f64>,
    /// Pressure band of the set points (gauge), Pa.
    min_pressure_pa: f64,
    max_pressure_pa: f64,
    /// The measured pose's filtered rate.
    pose_rate: RateFilter,
    /// `int e dt`.
    integral: Vector6<f64>,
}

impl PositionController {
    /// A controller with gains `ctl` at control period `dt_s`, holding `q_static` when it runs
    /// without feed-forward.
    pub fn new(ctl: &PneumaticControl, dt_s: f64, q_static: Vector6<f64>) -> Self {
        let w = std::f64::consts::TAU * ctl.position_bandwidth_hz;
        let wi = std::f64::consts::TAU * ctl.integral_corner_hz;
        Self {
            dt_s,
            w2: w * w,
            two_zeta_w: 2.0 * ctl.position_damping * w,
            w2_wi: w * w * wi,
            feed_forward: ctl.feed_forward,
            q_static,
            min_pressure_pa: ctl.min_pressure_pa,
            max_pressure_pa: ctl.max_pressure_pa,
            pose_rate: RateFilter::new(low_pass_alpha(ctl.velocity_filter_hz, dt_s)),
            integral: Vector6::zeros(),
        }
    }

    /// One cycle at time `t` (for the error): the pressure demand for set point `sp` from the
    /// measured pose and legs.
    ///
    /// # Errors
    /// [`SimError::Diverged`] when the Jacobian at the set point is singular.
    pub fn update(
        &mut self,
        m: &ControlModel<'_>,
        t: f64,
        sp: &Setpoint,
        pose_m: &Pose,
        legs_m: &Vector6<f64>,
    ) -> Result<PressureDemand, SimError> {
        let legs_d = m.hexapod.legs(&sp.pose);
        let pose_rate = self.pose_rate.update(pose_m, self.dt_s);
        let e = sp.pose - pose_m;
        let de = sp.velocity - pose_rate;
        let tentative = e * self.dt_s;
        let (m_d, q_id) = m.nominal.rigid_mass_and_inverse_dynamics_with_legs(&legs_d, &sp.velocity, &sp.acceleration);
        let q_fb = m_d * (e * self.w2 + de * self.two_zeta_w + (self.integral + tentative) * self.w2_wi);
        let q_ff = if self.feed_forward { q_id - m.spring.force(&sp.pose, m.spring_free_pose) } else { self.q_static };
        let jt = m.hexapod.jacobian_from(&sp.pose, &legs_d).transpose().lu();
        let singular = || SimError::Diverged { time_s: t, what: "singular Jacobian at the set point".into() };
        let pull_ff = -jt.solve(&q_ff).ok_or_else(singular)?;
        let pull_cmd = -jt.solve(&(q_ff + q_fb)).ok_or_else(singular)?;
        let mut demand = PressureDemand { set_pa: Vector6::zeros(), feed_forward_pa: Vector6::zeros(), legs_m: legs_d.lengths_m };
        let mut saturated = false;
        for i in 0..6 {
            let h = m.leg.contraction_pct(legs_m[i]);
            let h_d = m.leg.contraction_pct(legs_d.lengths_m[i]);
            demand.feed_forward_pa[i] = m.force.pressure_for_pa(h_d, pull_ff[i]).unwrap_or(0.0);
            let p_raw = m.force.pressure_for_pa(h, pull_cmd[i]).unwrap_or(self.max_pressure_pa);
            saturated |= p_raw <= self.min_pressure_pa || p_raw >= self.max_pressure_pa;
            demand.set_pa[i] = p_raw.clamp(self.min_pressure_pa, self.max_pressure_pa);
        }
        if !saturated {
            self.integral += tentative;
        }
        Ok(demand)
    }
}

/// The pressure controllers of the six muscles. Per muscle: the pressure rate
/// `p'_cmd = p'_ff + kp e_p + ki int e_p` (`p'_ff` the finite-difference rate of the
/// feed-forward pressure), the mass flow that gives it in the polytropic chamber,
/// `m' = V / (n R T) p'_cmd + p V' / (R T)` (`V'` from the low-pass-filtered leg rate), and
/// the spool position whose ISO 6358 flow at the measured pressure is `m'`, through the
/// look-up table (supply side for `m' >= 0`, exhaust side otherwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PressureController {
    /// Control period, s.
    dt_s: f64,
    /// Gains of the pressure PIDs.
    gains: PidGains,
    /// One PID per muscle.
    pid: [Pid; 6],
    /// The measured legs' filtered rate.
    leg_rate: RateFilter,
    /// The previous cycle's feed-forward pressures (none before the first).
    prev_feed_forward_pa: Option<Vector6<f64>>,
    /// Gas constant times temperature `R T`, J/kg.
    rt: f64,
    /// The valve's flow coefficient `C rho_0 sqrt(T_0 / T)` (ISO 6358), kg/(s Pa).
    k_flow: f64,
}

impl PressureController {
    /// Controllers with gains `ctl` at control period `dt_s`, for valves `v`.
    pub fn new(ctl: &PneumaticControl, dt_s: f64, v: &ValveParams) -> Self {
        Self {
            dt_s,
            gains: PidGains { kp: ctl.pressure_kp_per_s, ki: ctl.pressure_ki_per_s2, kd: 0.0 },
            pid: [Pid::default(); 6],
            leg_rate: RateFilter::new(low_pass_alpha(ctl.velocity_filter_hz, dt_s)),
            prev_feed_forward_pa: None,
            rt: valve::R_AIR_J_KG_K * v.temperature_k,
            k_flow: v.sonic_conductance_m3_s_pa * valve::RHO_ANR_KG_M3 * (valve::T_ANR_K / v.temperature_k).sqrt(),
        }
    }

    /// One cycle: the spool commands (-1..1) for `demand` from the measured gauge pressures
    /// and legs.
    pub fn update(&mut self, m: &ControlModel<'_>, demand: &PressureDemand, p_m: &Vector6<f64>, legs_m: &Vector6<f64>) -> Vector6<f64> {
        let v = m.valve;
        let leg_rate = self.leg_rate.update(legs_m, self.dt_s);
        let (rt, k_flow) = (self.rt, self.k_flow);
        let mut u = Vector6::zeros();
        for i in 0..6 {
            let h = m.leg.contraction_pct(legs_m[i]);
            let pdot_ff = self.prev_feed_forward_pa.map_or(0.0, |pp| (demand.feed_forward_pa[i] - pp[i]) / self.dt_s);
            let ep = demand.set_pa[i] - p_m[i];
            let pdot_cmd = pdot_ff + self.pid[i].update(&self.gains, ep, 0.0, self.dt_s, true);
            let p_abs = p_m[i] + v.ambient_pressure_pa;
            let hdot = -leg_rate[i] / m.muscle.nominal_length_m * 100.0;
            let vol = m.muscle.volume_m3(h);
            let vdot = m.muscle.volume_slope_m3_per_pct() * hdot;
            let mdot = vol / (v.polytropic_exponent * rt) * pdot_cmd + p_abs * vdot / rt;
            u[i] = if mdot >= 0.0 {
                let cap = k_flow * v.supply_pressure_pa * valve::iso6358_psi(p_abs / v.supply_pressure_pa, v.critical_pressure_ratio);
                if cap > 0.0 { m.lut.spool_for(mdot / cap) } else { 1.0 }
            } else {
                let cap = k_flow
                    * p_abs
                    * valve::iso6358_psi(v.ambient_pressure_pa / p_abs.max(v.ambient_pressure_pa), v.critical_pressure_ratio);
                if cap > 0.0 { -m.lut.spool_for(-mdot / cap) } else { 0.0 }
            };
        }
        self.prev_feed_forward_pa = Some(demand.feed_forward_pa);
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn pid_is_hand_checkable() {
        let mut p = Pid::default();
        let g = PidGains { kp: 2.0, ki: 10.0, kd: 0.5 };
        assert_relative_eq!(p.update(&g, 1.0, 4.0, 0.1, true), 2.0 + 10.0 * 0.1 + 2.0);
        assert_relative_eq!(p.update(&g, 1.0, 0.0, 0.1, false), 2.0 + 1.0);
    }

    #[test]
    fn low_pass_alpha_at_the_corner() {
        // dt = RC gives alpha = 1/2.
        let dt = 1.0 / std::f64::consts::TAU;
        assert_relative_eq!(low_pass_alpha(1.0, dt), 0.5);
    }
}
