//! Electric linear drives of the second bench: a vector-controlled hybrid stepper driving a
//! screw-nut leg with elasto-plastic friction (seed 000: Zhukov & Slobodzyan, "Simulation of
//! hexapod with a vector-controlled hybrid stepper motor"; PHYSICS.md §3).
//!
//! | file | concept | seed 000 |
//! |---|---|---|
//! | [`stepper`] | two-phase hybrid stepper: currents, torque, detent, power | eq. 3 |
//! | [`park`](mod@park) | Park transform (q = torque axis) and inverse | eq. 4 |
//! | [`control`] | PD position loop, PI current loops with anti-windup, PWM limit | §2 |
//! | [`transmission`] | screw-nut `F = K_w T`, `theta = K_w L` | eq. 8 |
//! | [`friction`] | elasto-plastic (Dupont et al. 2000) friction, implicit bristle update | eqs. 5-7 |
//! | [`drive`] | [`LinearDrive`]: one leg = motor + controller + screw + friction + load | |
//! | [`bench`] | [`ElectricBench`]: six drives on the hexapod mechanics (`"model": "electric"`) | |
//!
//! # Parameters (defaults = the seed's)
//!
//! | symbol | field | default |
//! |---|---|---|
//! | p | `motor.pole_pairs` | 50 |
//! | R | `motor.resistance_ohm` | 1.8 Ohm |
//! | L | `motor.inductance_h` | 0.0025 H |
//! | K_m | `motor.torque_constant_n_m_per_a` | 0.5 N m/A |
//! | U | `motor.supply_voltage_v` | 30 V |
//! | T_dm | `motor.detent_torque_n_m` | 0.05 N m |
//! | n_detent | `motor.detent_harmonic` | 2 (as printed; textbooks: 4) |
//! | J | `motor.rotor_inertia_kg_m2` | 2.8e-5 kg m^2 (Fulling FL57STH series datasheet) |
//! | I_rated | `motor.rated_current_a` | 2.8 A (datasheet) |
//! | K_w | `transmission.transmission_coefficient_rad_per_m` | 1.57e5 rad/m |
//! | sigma_0, sigma_1, sigma_2 | `friction.sigma{0,1,2}_*` | 5e7 N/m, 3e3 N s/m, 10 N s/m |
//! | f_c, f_ba, v_s | `friction.*` | 20 N, 30 N, 0.05 m/s |
//! | z_ba, z_ss | `friction.z_{ba,ss}_factor` x f_c/sigma_0 | 0.7, 1.2 |
//! | T | `control.sample_time_s` | 1e-4 s (10 kHz) |
//! | K_p,i, K_i,i | `control.current_k{p,i}_*` | L w_c, R w_c; w_c = 2 pi 1 kHz |
//! | K_p, K_d | `control.position_k{p,d}_*` | J w_n^2/K_m, 2 w_n J/K_m; w_n = 2 pi 100 Hz |
//! | I_max | `control.current_limit_a` | 2.8 A |
//!
//! # Derived numbers with the seed's parameters
//!
//! * Rated leg force `K_w K_m I_rated` = 2.198e5 N; break-away friction 30 N, i.e. a ratio of
//!   **1.36e-4** (0.014 %) - nowhere near the "20-30 % of the rated force" the seed reports from
//!   breadboard drives: the printed friction parameters and `K_w` are not mutually consistent
//!   with that remark (a 20 % ratio would need f_ba ~ 44 kN, or `K_w` ~ 100 rad/m).
//! * Back-EMF speed limit `U / (K_m K_w)` = **3.82e-4 m/s (0.38 mm/s)**; the shaft then turns at
//!   60 rad/s and one revolution is 40 um of leg travel.
//! * Reflected rotor inertia `J K_w^2` = **6.90e5 kg** per leg: it dwarfs the 100 kg platform,
//!   so the legs are effectively position sources; the hexapod mechanics must include it.
//! * A 0.1 mm step with 20 kg load settles to +-0.01 mm in about 0.255 s (see [`drive`] tests);
//!   the peak speed, 0.397 mm/s, is ~4 % above `U / (K_m K_w)` because under voltage saturation
//!   the d-axis current goes negative (down to -0.29 A) and weakens the field.

pub mod bench;
pub mod control;
pub mod drive;
pub mod friction;
pub mod park;
pub mod stepper;
pub mod transmission;

use serde::{Deserialize, Serialize};

pub use bench::{Cylinder, ElectricBench, ElectricParams, ElectricSensors};
pub use control::{ControlOutput, ControllerParams, VectorController, VoltageLimit, position_current_reference_a, pwm_saturate};
pub use drive::{DriveOutput, DriveState, EnergyLedger, LinearDrive};
pub use friction::{FrictionParams, FrictionState};
pub use park::{AbFrame, DqFrame, inverse_park, park};
pub use stepper::{
    StepperParams, back_emf_v, copper_loss_w, current_derivatives, detent_energy_j, detent_torque_n_m, electrical_power_w,
    electromagnetic_torque, magnetic_energy_j,
};
pub use transmission::TransmissionParams;

/// Errors of the electric-drive models.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ElectricError {
    /// A parameter is out of its physical range (non-finite, negative, zero, or misordered).
    #[error("invalid electric-drive parameter `{name}` = {value}")]
    InvalidParameter {
        /// Field name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
}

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
