//! Two-phase hybrid stepper motor, electromagnetic subsystem (seed 000 eq. 3).
//!
//! State: winding currents `I_a`, `I_b` (A); inputs: winding voltages `U_a`, `U_b` (V) and the
//! shaft angle `theta` (rad) and speed `omega` (rad/s), which come from the mechanics.
//!
//! ```text
//! L I_a' = U_a - R I_a + K_m omega sin(p theta)
//! L I_b' = U_b - R I_b - K_m omega cos(p theta)
//! T_e    = -K_m I_a sin(p theta) + K_m I_b cos(p theta) - T_dm sin(n_detent p theta)
//! ```
//!
//! The back-EMF terms and the torque terms are power-conjugate: with `e = (-K_m omega sin(p
//! theta), K_m omega cos(p theta))` the winding equation reads `L I' = U - R I - e` and
//! `e . I = (T_e + T_dm sin(n p theta)) omega`, which is what the energy-balance test checks.

use serde::{Deserialize, Serialize};

use super::error::ElectricError;

/// Parameters of a two-phase hybrid stepper. Defaults: the seed's FL57STH56 (seed 000 §3).
///
/// Datasheet figures (rotor inertia, rated current, holding torque) are from the *Fulling Motor
/// FL57STH series datasheet*, row FL57STH56 (56 mm body length): rotor inertia 280 g cm^2
/// = 2.8e-5 kg m^2, holding torque 1.26 N m, rated current 2.8 A per phase. (These could not be
/// re-verified against an online copy while writing this module; they are quoted as given.)
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepperParams {
    /// Number of rotor pole pairs `p` (teeth), dimensionless. Default 50 (1.8 deg full step).
    pub pole_pairs: u32,
    /// Phase winding resistance `R`, Ohm. Default 1.8.
    pub resistance_ohm: f64,
    /// Phase winding inductance `L`, H. Default 0.0025.
    pub inductance_h: f64,
    /// Torque constant `K_m` (= back-EMF constant, V s/rad), N m/A. Default 0.5.
    pub torque_constant_n_m_per_a: f64,
    /// Supply (DC-link) voltage `U`, V: the largest voltage the PWM stage can put on a winding.
    /// Default 30.
    pub supply_voltage_v: f64,
    /// Detent (residual, cogging) torque amplitude `T_dm`, N m. Default 0.05.
    pub detent_torque_n_m: f64,
    /// Detent harmonic `n_detent` in `T_dm sin(n_detent p theta)`, dimensionless. Default 2, as
    /// printed in the seed (textbooks give 4 for a hybrid stepper).
    pub detent_harmonic: u32,
    /// Rotor moment of inertia `J`, kg m^2. Default 2.8e-5 (280 g cm^2, Fulling FL57STH56).
    pub rotor_inertia_kg_m2: f64,
    /// Rated phase current, A. Default 2.8 (Fulling FL57STH56).
    pub rated_current_a: f64,
    /// Datasheet holding torque at rated current, N m (informative only). Default 1.26.
    pub holding_torque_n_m: f64,
}

impl Default for StepperParams {
    fn default() -> Self {
        Self {
            pole_pairs: 50,
            resistance_ohm: 1.8,
            inductance_h: 0.0025,
            torque_constant_n_m_per_a: 0.5,
            supply_voltage_v: 30.0,
            detent_torque_n_m: 0.05,
            detent_harmonic: 2,
            rotor_inertia_kg_m2: 2.8e-5,
            rated_current_a: 2.8,
            holding_torque_n_m: 1.26,
        }
    }
}

impl StepperParams {
    /// Checks that every parameter is physically meaningful.
    pub fn validate(&self) -> Result<(), ElectricError> {
        let positive = [
            ("resistance_ohm", self.resistance_ohm),
            ("inductance_h", self.inductance_h),
            ("torque_constant_n_m_per_a", self.torque_constant_n_m_per_a),
            ("supply_voltage_v", self.supply_voltage_v),
            ("rotor_inertia_kg_m2", self.rotor_inertia_kg_m2),
            ("rated_current_a", self.rated_current_a),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ElectricError::InvalidParameter { name, value });
            }
        }
        if !(self.detent_torque_n_m.is_finite() && self.detent_torque_n_m >= 0.0) {
            return Err(ElectricError::InvalidParameter { name: "detent_torque_n_m", value: self.detent_torque_n_m });
        }
        if self.pole_pairs == 0 {
            return Err(ElectricError::InvalidParameter { name: "pole_pairs", value: 0.0 });
        }
        Ok(())
    }

    /// Pole pairs `p` as a float.
    pub fn p(&self) -> f64 {
        f64::from(self.pole_pairs)
    }

    /// Electrical angle `p theta`, rad, for a shaft angle `theta_rad`.
    pub fn electrical_angle_rad(&self, theta_rad: f64) -> f64 {
        self.p() * theta_rad
    }

    /// Rated torque `K_m I_rated`, N m (1.4 N m by default; the datasheet holding torque, 1.26 N m,
    /// is about 10 % lower because of saturation, which the linear model of eq. 3 ignores).
    pub fn rated_torque_n_m(&self) -> f64 {
        self.torque_constant_n_m_per_a * self.rated_current_a
    }

    /// No-load speed limit set by the back-EMF, `U / K_m`, rad/s (60 rad/s by default): at this
    /// speed the back-EMF amplitude equals the supply voltage and no torque can be produced.
    pub fn back_emf_speed_limit_rad_s(&self) -> f64 {
        self.supply_voltage_v / self.torque_constant_n_m_per_a
    }

    /// Electrical time constant `L / R`, s (1.39 ms by default).
    pub fn electrical_time_constant_s(&self) -> f64 {
        self.inductance_h / self.resistance_ohm
    }
}

/// Winding current derivatives `[I_a', I_b']`, A/s (seed 000 eq. 3, first two lines):
/// `L I_a' = U_a - R I_a + K_m omega sin(p theta)`, `L I_b' = U_b - R I_b - K_m omega cos(p theta)`.
pub fn current_derivatives(params: &StepperParams, current_a: [f64; 2], voltage_v: [f64; 2], theta_rad: f64, omega_rad_s: f64) -> [f64; 2] {
    let (s, c) = params.electrical_angle_rad(theta_rad).sin_cos();
    let emf = params.torque_constant_n_m_per_a * omega_rad_s;
    let r = params.resistance_ohm;
    let l = params.inductance_h;
    [(voltage_v[0] - r * current_a[0] + emf * s) / l, (voltage_v[1] - r * current_a[1] - emf * c) / l]
}

/// Back-EMF `[e_a, e_b]`, V, such that `L I' = U - R I - e` (the negated speed terms of eq. 3):
/// `e_a = -K_m omega sin(p theta)`, `e_b = K_m omega cos(p theta)`.
pub fn back_emf_v(params: &StepperParams, theta_rad: f64, omega_rad_s: f64) -> [f64; 2] {
    let (s, c) = params.electrical_angle_rad(theta_rad).sin_cos();
    let emf = params.torque_constant_n_m_per_a * omega_rad_s;
    [-emf * s, emf * c]
}

/// Detent torque `-T_dm sin(n_detent p theta)`, N m (the last term of seed 000 eq. 3).
pub fn detent_torque_n_m(params: &StepperParams, theta_rad: f64) -> f64 {
    let n = f64::from(params.detent_harmonic);
    -params.detent_torque_n_m * (n * params.electrical_angle_rad(theta_rad)).sin()
}

/// Potential energy of the detent torque, J: `E = -T_dm cos(n p theta) / (n p)`, so that
/// `detent_torque_n_m = -dE/dtheta`. Zero harmonic means no detent (returns 0).
pub fn detent_energy_j(params: &StepperParams, theta_rad: f64) -> f64 {
    let n = f64::from(params.detent_harmonic);
    if n == 0.0 {
        return 0.0;
    }
    -params.detent_torque_n_m * (n * params.electrical_angle_rad(theta_rad)).cos() / (n * params.p())
}

/// Electromagnetic torque on the shaft, N m, including detent (seed 000 eq. 3, third line):
/// `T_e = -K_m I_a sin(p theta) + K_m I_b cos(p theta) - T_dm sin(n_detent p theta)`.
pub fn electromagnetic_torque(params: &StepperParams, current_a: [f64; 2], theta_rad: f64) -> f64 {
    let (s, c) = params.electrical_angle_rad(theta_rad).sin_cos();
    let k = params.torque_constant_n_m_per_a;
    -k * current_a[0] * s + k * current_a[1] * c + detent_torque_n_m(params, theta_rad)
}

/// Electrical power drawn from the converter, W: `U_a I_a + U_b I_b`.
pub fn electrical_power_w(voltage_v: [f64; 2], current_a: [f64; 2]) -> f64 {
    voltage_v[0] * current_a[0] + voltage_v[1] * current_a[1]
}

/// Copper (Joule) loss, W: `R (I_a^2 + I_b^2)`.
pub fn copper_loss_w(params: &StepperParams, current_a: [f64; 2]) -> f64 {
    params.resistance_ohm * (current_a[0] * current_a[0] + current_a[1] * current_a[1])
}

/// Magnetic energy stored in the winding inductances, J: `L/2 (I_a^2 + I_b^2)`.
pub fn magnetic_energy_j(params: &StepperParams, current_a: [f64; 2]) -> f64 {
    0.5 * params.inductance_h * (current_a[0] * current_a[0] + current_a[1] * current_a[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn electric_stepper_defaults_are_the_seed_fl57sth56() {
        let p = StepperParams::default();
        assert_eq!(p.pole_pairs, 50);
        assert_eq!(p.resistance_ohm, 1.8);
        assert_eq!(p.inductance_h, 0.0025);
        assert_eq!(p.torque_constant_n_m_per_a, 0.5);
        assert_eq!(p.supply_voltage_v, 30.0);
        assert_eq!(p.detent_torque_n_m, 0.05);
        assert_eq!(p.detent_harmonic, 2);
        assert_eq!(p.rotor_inertia_kg_m2, 2.8e-5);
        p.validate().unwrap();
        assert_relative_eq!(p.rated_torque_n_m(), 1.4, max_relative = 1e-12);
        assert_relative_eq!(p.back_emf_speed_limit_rad_s(), 60.0, max_relative = 1e-12);
    }

    /// Eq. 3, hand case: theta = 0 (sin = 0, cos = 1), I = (1, 2) A, U = (10, 20) V,
    /// omega = 4 rad/s: I_a' = (10 - 1.8) / 0.0025 = 3280, I_b' = (20 - 3.6 - 2) / 0.0025 = 5760.
    #[test]
    fn electric_stepper_current_derivatives_hand_case() {
        let p = StepperParams::default();
        let d = current_derivatives(&p, [1.0, 2.0], [10.0, 20.0], 0.0, 4.0);
        assert_relative_eq!(d[0], 3280.0, max_relative = 1e-12);
        assert_relative_eq!(d[1], 5760.0, max_relative = 1e-12);
        // p theta = pi/2 (sin = 1, cos = 0): I_a' = (10 - 1.8 + 2) / L = 4080, I_b' = 16.4 / L.
        let theta = std::f64::consts::FRAC_PI_2 / 50.0;
        let d = current_derivatives(&p, [1.0, 2.0], [10.0, 20.0], theta, 4.0);
        assert_relative_eq!(d[0], 4080.0, max_relative = 1e-9);
        assert_relative_eq!(d[1], 6560.0, max_relative = 1e-9);
    }

    /// Eq. 3 torque, hand case: theta = 0, I_b = 2 A -> T_e = K_m * 2 = 1 N m (detent sin 0 = 0);
    /// at p theta = pi/4 with no current the detent gives -T_dm sin(pi/2) = -0.05 N m.
    #[test]
    fn electric_stepper_torque_hand_case() {
        let p = StepperParams::default();
        assert_relative_eq!(electromagnetic_torque(&p, [3.0, 2.0], 0.0), 1.0, max_relative = 1e-12);
        let theta = std::f64::consts::FRAC_PI_4 / 50.0;
        assert_relative_eq!(electromagnetic_torque(&p, [0.0, 0.0], theta), -0.05, max_relative = 1e-12);
        // Detent energy is the potential of the detent torque (central difference).
        let h = 1e-7;
        let de = (detent_energy_j(&p, theta + 0.003 + h) - detent_energy_j(&p, theta + 0.003 - h)) / (2.0 * h);
        assert_relative_eq!(-de, detent_torque_n_m(&p, theta + 0.003), max_relative = 1e-6);
    }

    /// Power helpers: U = (3, 4) V, I = (1, 2) A -> P = 11 W, copper 1.8 * 5 = 9 W,
    /// magnetic 0.00125 * 5 = 6.25 mJ.
    #[test]
    fn electric_stepper_power_helpers_hand_case() {
        let p = StepperParams::default();
        assert_relative_eq!(electrical_power_w([3.0, 4.0], [1.0, 2.0]), 11.0);
        assert_relative_eq!(copper_loss_w(&p, [1.0, 2.0]), 9.0, max_relative = 1e-12);
        assert_relative_eq!(magnetic_energy_j(&p, [1.0, 2.0]), 6.25e-3, max_relative = 1e-12);
    }

    /// The back-EMF is power-conjugate to the (non-detent) torque: e . I = (T_e - T_det) omega.
    #[test]
    fn electric_stepper_back_emf_is_power_conjugate_to_torque() {
        let p = StepperParams::default();
        let (i, theta, omega) = ([0.7, -1.3], 0.0123, 17.0);
        let e = back_emf_v(&p, theta, omega);
        let t = electromagnetic_torque(&p, i, theta) - detent_torque_n_m(&p, theta);
        assert_relative_eq!(e[0] * i[0] + e[1] * i[1], t * omega, max_relative = 1e-12);
    }
}
