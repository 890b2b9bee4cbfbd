//! Screw-nut transmission between the stepper shaft and the leg (seed 000 eq. 8).
//!
//! ```text
//! F_e = K_w T_e,   K_w = 2 pi i_p / h,   theta = K_w L,   theta' = K_w L'
//! ```
//!
//! The transmission is ideal (lossless, rigid, no backlash): power `T_e omega = F_e L'`.
//! `L` here is the leg *extension* from the zero pose, m; `theta` the shaft angle, rad.
//! With the seed's `K_w = 1.57e5 rad/m` one motor revolution moves the leg by
//! `2 pi / K_w = 40 um`, so the drive is extremely stiff and strong but slow.

use serde::{Deserialize, Serialize};

use super::error::ElectricError;
use super::stepper::StepperParams;

/// Screw-nut transmission parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TransmissionParams {
    /// Transmission coefficient `K_w = 2 pi i_p / h`, rad/m (shaft angle per metre of leg
    /// extension; also newtons of leg force per N m of shaft torque). Default 1.57e5 (seed).
    pub transmission_coefficient_rad_per_m: f64,
}

impl Default for TransmissionParams {
    fn default() -> Self {
        Self { transmission_coefficient_rad_per_m: 1.57e5 }
    }
}

impl TransmissionParams {
    /// From the screw lead `h` (m per screw revolution) and the gear reduction `i_p`
    /// (motor revolutions per screw revolution): `K_w = 2 pi i_p / h` (seed 000 eq. 8).
    pub fn from_lead(lead_m: f64, reduction: f64) -> Self {
        Self { transmission_coefficient_rad_per_m: 2.0 * std::f64::consts::PI * reduction / lead_m }
    }

    /// Checks `K_w` is finite and positive.
    pub fn validate(&self) -> Result<(), ElectricError> {
        let k = self.transmission_coefficient_rad_per_m;
        if k.is_finite() && k > 0.0 {
            Ok(())
        } else {
            Err(ElectricError::InvalidParameter { name: "transmission_coefficient_rad_per_m", value: k })
        }
    }

    /// `K_w`, rad/m.
    pub fn k_w(&self) -> f64 {
        self.transmission_coefficient_rad_per_m
    }

    /// Leg force from shaft torque, N: `F_e = K_w T_e` (seed 000 eq. 8).
    pub fn force_n(&self, torque_n_m: f64) -> f64 {
        self.k_w() * torque_n_m
    }

    /// Shaft angle from leg extension, rad: `theta = K_w L` (seed 000 eq. 8).
    pub fn shaft_angle_rad(&self, leg_extension_m: f64) -> f64 {
        self.k_w() * leg_extension_m
    }

    /// Shaft speed from leg velocity, rad/s: `theta' = K_w L'` (seed 000 eq. 8).
    pub fn shaft_speed_rad_s(&self, leg_velocity_m_s: f64) -> f64 {
        self.k_w() * leg_velocity_m_s
    }

    /// Leg extension from shaft angle, m: `L = theta / K_w`.
    pub fn leg_extension_m(&self, shaft_angle_rad: f64) -> f64 {
        shaft_angle_rad / self.k_w()
    }

    /// Leg velocity from shaft speed, m/s: `L' = theta' / K_w`.
    pub fn leg_velocity_m_s(&self, shaft_speed_rad_s: f64) -> f64 {
        shaft_speed_rad_s / self.k_w()
    }

    /// Rotor inertia reflected to the leg axis, kg: `J K_w^2` (6.9e5 kg with the defaults!).
    /// The hexapod integrator must add this as an effective axial mass of the leg.
    pub fn reflected_inertia_kg(&self, motor: &StepperParams) -> f64 {
        motor.rotor_inertia_kg_m2 * self.k_w() * self.k_w()
    }

    /// Rated leg force, N: `K_w K_m I_rated` (rated current 2.8 A, Fulling FL57STH56
    /// datasheet): 1.57e5 * 0.5 * 2.8 = 2.198e5 N with the defaults.
    pub fn rated_force_n(&self, motor: &StepperParams) -> f64 {
        self.force_n(motor.rated_torque_n_m())
    }

    /// Back-EMF leg-speed limit, m/s: `U / (K_m K_w)` = 3.82e-4 m/s (0.38 mm/s) with the
    /// defaults. The actual top speed under load is slightly lower (`R I_q` and `L p omega I_q`
    /// also take voltage).
    pub fn max_leg_speed_m_s(&self, motor: &StepperParams) -> f64 {
        self.leg_velocity_m_s(motor.back_emf_speed_limit_rad_s())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Eq. 8 hand case: lead 4 mm, i_p = 1 -> K_w = 2 pi / 0.004 = 1570.8 rad/m; 1 N m -> 1570.8 N;
    /// 1 mm -> 1.5708 rad.
    #[test]
    fn electric_transmission_eq8_hand_case() {
        let t = TransmissionParams::from_lead(0.004, 1.0);
        assert_relative_eq!(t.k_w(), 1_570.796_326_794_9, max_relative = 1e-12);
        assert_relative_eq!(t.force_n(1.0), 1_570.796_326_794_9, max_relative = 1e-12);
        assert_relative_eq!(t.shaft_angle_rad(1e-3), std::f64::consts::FRAC_PI_2, max_relative = 1e-12);
        assert_relative_eq!(t.shaft_speed_rad_s(2e-3), std::f64::consts::PI, max_relative = 1e-12);
        assert_relative_eq!(t.leg_extension_m(t.shaft_angle_rad(0.123)), 0.123, max_relative = 1e-12);
        assert_relative_eq!(t.leg_velocity_m_s(t.shaft_speed_rad_s(0.5)), 0.5, max_relative = 1e-12);
    }

    /// Seed defaults: rated force 2.198e5 N, reflected inertia 6.9e5 kg, max speed 0.382 mm/s.
    #[test]
    fn electric_transmission_seed_numbers() {
        let t = TransmissionParams::default();
        let m = StepperParams::default();
        assert_relative_eq!(t.rated_force_n(&m), 2.198e5, max_relative = 1e-12);
        assert_relative_eq!(t.reflected_inertia_kg(&m), 2.8e-5 * 1.57e5 * 1.57e5, max_relative = 1e-12);
        assert_relative_eq!(t.max_leg_speed_m_s(&m), 30.0 / (0.5 * 1.57e5), max_relative = 1e-12);
    }
}
