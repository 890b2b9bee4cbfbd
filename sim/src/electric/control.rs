//! Vector (field-oriented) control of the stepper with a PWM voltage stage (seed 000 §2).
//!
//! Cascade, sampled every `sample_time_s` (default 1e-4 s = 10 kHz), outputs held (ZOH):
//!
//! 1. **Position loop** (PD): `I_q,ref = K_p (theta_ref - theta) - K_d theta' + I_ff`,
//!    saturated at `+-current_limit_a`; `I_d,ref = 0` (seed 000 §2).
//! 2. **Current loops**: measured `I_a, I_b` -> Park (eq. 4) -> `I_d, I_q`; one PI per axis,
//!    `U = K_p,i e + integral`, with back-calculation anti-windup
//!    `integral += T (K_i,i e + K_aw (U_sat - U))`; optional back-EMF / cross-coupling
//!    feed-forward `U_d += -L p omega I_q`, `U_q += K_m omega + L p omega I_d`.
//! 3. **Inverse Park** -> `U_a, U_b`.
//! 4. **PWM stage**: an average-value model (no switching ripple) of two H-bridges on the
//!    supply `U`. [`VoltageLimit::Circle`] (default) scales the voltage vector to magnitude
//!    `<= U`, which keeps its direction and guarantees `|U_a|, |U_b| <= U` per phase;
//!    [`VoltageLimit::PerPhase`] clamps each winding to `[-U, U]` independently.
//!
//! Default gains are derived from the motor ([`ControllerParams::from_motor`]):
//! current PI by pole-zero cancellation, `K_p,i = L w_c`, `K_i,i = R w_c`, which makes the
//! continuous current loop first order with bandwidth `w_c`; default `w_c = 2 pi 1 kHz`
//! (`K_p,i` = 15.71 V/A, `K_i,i` = 1.131e4 V/(A s), `w_c T` = 0.63 at 10 kHz);
//! `K_aw = K_i,i / K_p,i = R / L` = 720 1/s. Position PD places the shaft poles
//! (`J theta'' = K_m I_q`) at natural frequency `w_n = 2 pi 100 Hz`, damping 1:
//! `K_p = J w_n^2 / K_m` = 22.1 A/rad, `K_d = 2 zeta w_n J / K_m` = 0.0704 A s/rad. The servo
//! stiffness `K_m K_p` = 11 N m/rad then exceeds the detent stiffness `n p T_dm` = 5 N m/rad,
//! so the rotor is not captured by detent positions.

use serde::{Deserialize, Serialize};

use super::error::ElectricError;
use super::park::{AbFrame, DqFrame, inverse_park, park};
use super::stepper::StepperParams;

/// How the PWM stage limits the commanded voltage to the supply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum VoltageLimit {
    /// Scale the (d, q) voltage vector to magnitude `<= U` (direction preserved; implies
    /// `|U_a|, |U_b| <= U`).
    #[default]
    Circle,
    /// Clamp each phase voltage to `[-U, U]` independently (two independent H-bridges).
    PerPhase,
}

/// Vector-controller parameters; defaults from [`ControllerParams::from_motor`] with the
/// default motor, 1 kHz current bandwidth, 100 Hz position bandwidth, damping 1, 10 kHz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// Controller sample period `T` (current and position loop), s. Default 1e-4 (10 kHz).
    pub sample_time_s: f64,
    /// Current-loop proportional gain `K_p,i = L w_c`, V/A. Default 15.708.
    pub current_kp_v_per_a: f64,
    /// Current-loop integral gain `K_i,i = R w_c`, V/(A s). Default 11309.7.
    pub current_ki_v_per_a_s: f64,
    /// Back-calculation anti-windup gain `K_aw`, 1/s. Default `K_i,i / K_p,i = R / L` = 720.
    pub anti_windup_gain_per_s: f64,
    /// Position-loop proportional gain `K_p` (shaft angle error to `I_q,ref`), A/rad.
    /// Default `J w_n^2 / K_m` = 22.1079.
    pub position_kp_a_per_rad: f64,
    /// Position-loop derivative gain `K_d` (shaft speed to `I_q,ref`), A s/rad.
    /// Default `2 zeta w_n J / K_m` = 0.070372.
    pub position_kd_a_s_per_rad: f64,
    /// Saturation of `|I_q,ref|`, A. Default 2.8 (FL57STH56 rated current).
    pub current_limit_a: f64,
    /// Add back-EMF and d-q cross-coupling feed-forward to the PI outputs. Default false (the
    /// seed describes plain PI current controllers).
    pub back_emf_feedforward: bool,
    /// PWM voltage limiting. Default [`VoltageLimit::Circle`].
    pub voltage_limit: VoltageLimit,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self::from_motor(&StepperParams::default(), 1000.0, 100.0, 1.0, 1e-4)
    }
}

impl ControllerParams {
    /// Gains from the motor parameters and the desired bandwidths: `K_p,i = L w_c`,
    /// `K_i,i = R w_c`, `K_aw = R / L`, `K_p = J w_n^2 / K_m`, `K_d = 2 zeta w_n J / K_m`, with
    /// `w_c = 2 pi current_bandwidth_hz`, `w_n = 2 pi position_bandwidth_hz`; the current limit
    /// is the motor's rated current.
    pub fn from_motor(
        motor: &StepperParams,
        current_bandwidth_hz: f64,
        position_bandwidth_hz: f64,
        damping_ratio: f64,
        sample_time_s: f64,
    ) -> Self {
        let two_pi = 2.0 * std::f64::consts::PI;
        let w_c = two_pi * current_bandwidth_hz;
        let w_n = two_pi * position_bandwidth_hz;
        let j_over_k = motor.rotor_inertia_kg_m2 / motor.torque_constant_n_m_per_a;
        Self {
            sample_time_s,
            current_kp_v_per_a: motor.inductance_h * w_c,
            current_ki_v_per_a_s: motor.resistance_ohm * w_c,
            anti_windup_gain_per_s: motor.resistance_ohm / motor.inductance_h,
            position_kp_a_per_rad: j_over_k * w_n * w_n,
            position_kd_a_s_per_rad: 2.0 * damping_ratio * w_n * j_over_k,
            current_limit_a: motor.rated_current_a,
            back_emf_feedforward: false,
            voltage_limit: VoltageLimit::Circle,
        }
    }

    /// Checks that the gains and limits are finite and non-negative, `T > 0`.
    pub fn validate(&self) -> Result<(), ElectricError> {
        if !(self.sample_time_s.is_finite() && self.sample_time_s > 0.0) {
            return Err(ElectricError::InvalidParameter { name: "sample_time_s", value: self.sample_time_s });
        }
        let non_negative = [
            ("current_kp_v_per_a", self.current_kp_v_per_a),
            ("current_ki_v_per_a_s", self.current_ki_v_per_a_s),
            ("anti_windup_gain_per_s", self.anti_windup_gain_per_s),
            ("position_kp_a_per_rad", self.position_kp_a_per_rad),
            ("position_kd_a_s_per_rad", self.position_kd_a_s_per_rad),
            ("current_limit_a", self.current_limit_a),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ElectricError::InvalidParameter { name, value });
            }
        }
        Ok(())
    }
}

/// Position loop: `I_q,ref = K_p (theta_ref - theta) - K_d theta' + I_ff`, saturated at
/// `+-current_limit_a`, A (seed 000 §2, the `I_q^ref` equation).
pub fn position_current_reference_a(
    params: &ControllerParams,
    theta_ref_rad: f64,
    theta_rad: f64,
    omega_rad_s: f64,
    feedforward_current_a: f64,
) -> f64 {
    let raw =
        params.position_kp_a_per_rad * (theta_ref_rad - theta_rad) - params.position_kd_a_s_per_rad * omega_rad_s + feedforward_current_a;
    raw.clamp(-params.current_limit_a, params.current_limit_a)
}

/// PWM stage: limits the commanded rotor-frame voltage to the supply `supply_voltage_v` and
/// returns the applied phase voltages, the applied (d, q) voltage, and whether it limited.
pub fn pwm_saturate(limit: VoltageLimit, supply_voltage_v: f64, command: DqFrame, electrical_angle_rad: f64) -> (AbFrame, DqFrame, bool) {
    match limit {
        VoltageLimit::Circle => {
            let m = command.magnitude();
            if m > supply_voltage_v {
                let k = supply_voltage_v / m;
                let dq = DqFrame { d: command.d * k, q: command.q * k };
                (inverse_park(dq, electrical_angle_rad), dq, true)
            } else {
                (inverse_park(command, electrical_angle_rad), command, false)
            }
        }
        VoltageLimit::PerPhase => {
            let ab = inverse_park(command, electrical_angle_rad);
            let clamped =
                AbFrame { a: ab.a.clamp(-supply_voltage_v, supply_voltage_v), b: ab.b.clamp(-supply_voltage_v, supply_voltage_v) };
            let limited = clamped != ab;
            (clamped, park(clamped, electrical_angle_rad), limited)
        }
    }
}

/// One controller evaluation: references, measurements and outputs (all held until the next).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ControlOutput {
    /// Current references `(I_d,ref = 0, I_q,ref)`, A.
    pub current_ref_a: DqFrame,
    /// Measured currents in the rotor frame `(I_d, I_q)`, A.
    pub current_a: DqFrame,
    /// Applied (after PWM limiting) rotor-frame voltages `(U_d, U_q)`, V.
    pub voltage_dq_v: DqFrame,
    /// Applied phase voltages `(U_a, U_b)`, V.
    pub voltage_ab_v: AbFrame,
    /// Whether the PWM stage limited the voltage.
    pub voltage_saturated: bool,
}

/// State of the vector controller: the two PI integrators.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VectorController {
    /// d-axis PI integrator, V.
    pub integral_d_v: f64,
    /// q-axis PI integrator, V.
    pub integral_q_v: f64,
}

impl VectorController {
    /// Runs one sample of the cascade (module doc) and returns the voltages to hold for the
    /// next `sample_time_s`. `current_ab_a` are the measured winding currents; angles and
    /// speeds are shaft quantities (rad, rad/s). No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        params: &ControllerParams,
        motor: &StepperParams,
        theta_ref_rad: f64,
        theta_rad: f64,
        omega_rad_s: f64,
        current_ab_a: AbFrame,
        feedforward_current_a: f64,
    ) -> ControlOutput {
        let phi = motor.electrical_angle_rad(theta_rad);
        let i = park(current_ab_a, phi);
        let i_ref =
            DqFrame { d: 0.0, q: position_current_reference_a(params, theta_ref_rad, theta_rad, omega_rad_s, feedforward_current_a) };
        let e = DqFrame { d: i_ref.d - i.d, q: i_ref.q - i.q };
        let (ff_d, ff_q) = if params.back_emf_feedforward {
            let w_e = motor.p() * omega_rad_s;
            (-motor.inductance_h * w_e * i.q, motor.torque_constant_n_m_per_a * omega_rad_s + motor.inductance_h * w_e * i.d)
        } else {
            (0.0, 0.0)
        };
        let command = DqFrame {
            d: params.current_kp_v_per_a * e.d + self.integral_d_v + ff_d,
            q: params.current_kp_v_per_a * e.q + self.integral_q_v + ff_q,
        };
        let (u_ab, u_dq, saturated) = pwm_saturate(params.voltage_limit, motor.supply_voltage_v, command, phi);
        let t = params.sample_time_s;
        self.integral_d_v += t * (params.current_ki_v_per_a_s * e.d + params.anti_windup_gain_per_s * (u_dq.d - command.d));
        self.integral_q_v += t * (params.current_ki_v_per_a_s * e.q + params.anti_windup_gain_per_s * (u_dq.q - command.q));
        ControlOutput { current_ref_a: i_ref, current_a: i, voltage_dq_v: u_dq, voltage_ab_v: u_ab, voltage_saturated: saturated }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Default gains derived from R, L, J, K_m: K_p,i = 0.0025 * 2 pi 1000 = 15.708 V/A,
    /// K_i,i = 1.8 * 2 pi 1000 = 11309.7 V/(A s), K_p = 2.8e-5 (2 pi 100)^2 / 0.5 = 22.1079 A/rad.
    #[test]
    fn electric_control_default_gains_hand_case() {
        let c = ControllerParams::default();
        assert_relative_eq!(c.current_kp_v_per_a, 15.707_963, max_relative = 1e-6);
        assert_relative_eq!(c.current_ki_v_per_a_s, 11_309.734, max_relative = 1e-6);
        assert_relative_eq!(c.anti_windup_gain_per_s, 720.0, max_relative = 1e-12);
        assert_relative_eq!(c.position_kp_a_per_rad, 22.107_914, max_relative = 1e-6);
        assert_relative_eq!(c.position_kd_a_s_per_rad, 0.070_372, max_relative = 1e-4);
        c.validate().unwrap();
    }

    /// Position law hand case: K_p = 2, K_d = 0.5, error 0.3 rad, speed 0.2 rad/s, I_ff = 0.1:
    /// 0.6 - 0.1 + 0.1 = 0.6 A; a large error saturates at the 2.8 A limit.
    #[test]
    fn electric_control_position_law_hand_case() {
        let c = ControllerParams { position_kp_a_per_rad: 2.0, position_kd_a_s_per_rad: 0.5, ..ControllerParams::default() };
        assert_relative_eq!(position_current_reference_a(&c, 0.3, 0.0, 0.2, 0.1), 0.6);
        assert_eq!(position_current_reference_a(&c, 100.0, 0.0, 0.0, 0.0), 2.8);
        assert_eq!(position_current_reference_a(&c, -100.0, 0.0, 0.0, 0.0), -2.8);
    }

    /// PWM hand case: command (30, 40) V on a 30 V supply -> circle scales to (18, 24);
    /// per-phase at phi = 0 clamps to (30, 30).
    #[test]
    fn electric_control_pwm_limits_hand_case() {
        let cmd = DqFrame { d: 30.0, q: 40.0 };
        let (ab, dq, sat) = pwm_saturate(VoltageLimit::Circle, 30.0, cmd, 0.0);
        assert!(sat);
        assert_relative_eq!(dq.d, 18.0, max_relative = 1e-12);
        assert_relative_eq!(dq.q, 24.0, max_relative = 1e-12);
        assert_relative_eq!(ab.magnitude(), 30.0, max_relative = 1e-12);
        let (ab, _, sat) = pwm_saturate(VoltageLimit::PerPhase, 30.0, cmd, 0.0);
        assert!(sat);
        assert_eq!(ab, AbFrame { a: 30.0, b: 30.0 });
        let small = DqFrame { d: 1.0, q: 2.0 };
        let (_, dq, sat) = pwm_saturate(VoltageLimit::Circle, 30.0, small, 0.3);
        assert!(!sat);
        assert_eq!(dq, small);
    }

    /// One PI step hand case at theta = 0 (Park = identity): I = 0, I_q,ref saturated at 2.8 A
    /// -> U_q = 15.708 * 2.8 = 43.98 V, limited to 30 V; the integrator uses anti-windup.
    #[test]
    fn electric_control_pi_step_hand_case() {
        let c = ControllerParams::default();
        let m = StepperParams::default();
        let mut ctl = VectorController::default();
        let out = ctl.update(&c, &m, 10.0, 0.0, 0.0, AbFrame::default(), 0.0);
        assert_eq!(out.current_ref_a.q, 2.8);
        assert!(out.voltage_saturated);
        assert_relative_eq!(out.voltage_dq_v.q, 30.0, max_relative = 1e-12);
        assert_relative_eq!(out.voltage_ab_v.b, 30.0, max_relative = 1e-12);
        let cmd = c.current_kp_v_per_a * 2.8;
        let expected = 1e-4 * (c.current_ki_v_per_a_s * 2.8 + 720.0 * (30.0 - cmd));
        assert_relative_eq!(ctl.integral_q_v, expected, max_relative = 1e-12);
        assert_eq!(ctl.integral_d_v, 0.0);
    }
}
