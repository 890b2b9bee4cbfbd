//! The parameters of one linear drive, gathered from its parts' modules.

use serde::{Deserialize, Serialize};

use super::control::ControllerParams;
use super::error::ElectricError;
use super::friction::FrictionParams;
use super::stepper::StepperParams;
use super::transmission::TransmissionParams;

/// All parameters of one linear drive (motor + transmission + friction + controller).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveParams {
    /// Stepper motor (default FL57STH56).
    pub motor: StepperParams,
    /// Screw-nut transmission (default K_w = 1.57e5 rad/m).
    pub transmission: TransmissionParams,
    /// Elasto-plastic friction of the drive (seed values).
    pub friction: FrictionParams,
    /// Vector controller (gains derived from the default motor).
    pub control: ControllerParams,
}

impl DriveParams {
    /// Validates every sub-struct.
    pub fn validate(&self) -> Result<(), ElectricError> {
        self.motor.validate()?;
        self.transmission.validate()?;
        self.friction.validate()?;
        self.control.validate()
    }

    /// Rated leg force `K_w K_m I_rated`, N.
    pub fn rated_force_n(&self) -> f64 {
        self.transmission.rated_force_n(&self.motor)
    }

    /// Back-EMF leg-speed limit `U / (K_m K_w)`, m/s.
    pub fn max_leg_speed_m_s(&self) -> f64 {
        self.transmission.max_leg_speed_m_s(&self.motor)
    }

    /// Reflected rotor inertia `J K_w^2`, kg: the effective axial mass the drive adds to its leg.
    pub fn reflected_inertia_kg(&self) -> f64 {
        self.transmission.reflected_inertia_kg(&self.motor)
    }

    /// Ratio of the quasi-static break-away friction force to the rated force (dimensionless).
    pub fn breakaway_to_rated_ratio(&self) -> f64 {
        self.friction.breakaway_force_n() / self.rated_force_n()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Acceptance: the break-away / rated-force ratio and the back-EMF speed limit with the
    /// seed's parameters (run with `--nocapture` to see them): 30 N / 2.198e5 N = 1.365e-4 and
    /// 30 V / (0.5 N m/A * 1.57e5 rad/m) = 3.82e-4 m/s.
    #[test]
    fn electric_seed_breakaway_ratio_and_max_speed() {
        let p = DriveParams::default();
        p.validate().unwrap();
        let ratio = p.breakaway_to_rated_ratio();
        let v_max = p.max_leg_speed_m_s();
        println!(
            "rated force = {:.4e} N, break-away = {:.2} N, ratio = {:.4e} ({:.4} %)",
            p.rated_force_n(),
            p.friction.breakaway_force_n(),
            ratio,
            100.0 * ratio
        );
        println!(
            "max leg speed (back-EMF) = {:.4e} m/s = {:.3} mm/s; reflected inertia = {:.4e} kg",
            v_max,
            v_max * 1e3,
            p.reflected_inertia_kg()
        );
        assert!((ratio - 30.0 / 2.198e5).abs() < 1e-9);
        assert!((v_max - 3.8217e-4).abs() < 1e-7);
        assert!(v_max < 1e-3, "a fraction of a mm per second");
    }

    /// Serde: defaults round-trip, missing fields default, unknown fields are rejected.
    #[test]
    fn electric_params_serde() {
        let p = DriveParams::default();
        let s = serde_json::to_string(&p).unwrap();
        let back: DriveParams = serde_json::from_str(&s).unwrap();
        assert_eq!((back.motor, back.transmission, back.friction), (p.motor, p.transmission, p.friction));
        // serde_json's default float parser may differ in the last ulp for computed gains.
        assert!((back.control.current_ki_v_per_a_s / p.control.current_ki_v_per_a_s - 1.0).abs() < 1e-15);
        assert_eq!(back.control.voltage_limit, p.control.voltage_limit);
        let partial: DriveParams = serde_json::from_str(r#"{"motor": {"resistance_ohm": 2.0}}"#).unwrap();
        assert_eq!(partial.motor.resistance_ohm, 2.0);
        assert_eq!(partial.motor.pole_pairs, 50);
        assert!(serde_json::from_str::<DriveParams>(r#"{"motor": {"bogus": 1}}"#).is_err());
        let bad = DriveParams { friction: FrictionParams { z_ss_factor: 0.5, ..FrictionParams::default() }, ..DriveParams::default() };
        assert!(bad.validate().is_err());
    }
}
