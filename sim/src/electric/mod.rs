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
//! | [`bench`](mod@bench) | [`ElectricBench`]: six drives on the hexapod mechanics (`"model": "electric"`), the `Plant` the shared loop (`sim/src/run.rs`) drives | |
//! | [`channels`](mod@channels) | the recorded channels and the row layout | |
//! | `params`, `error` | [`DriveParams`] (one drive's parameters), [`ElectricError`] | |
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
pub mod channels;
pub mod control;
pub mod drive;
mod error;
pub mod friction;
mod params;
pub mod park;
pub mod stepper;
pub mod transmission;

pub use bench::{Cylinder, ElectricBench, ElectricParams, ElectricSensors};
pub use control::{ControlOutput, ControllerParams, VectorController, VoltageLimit, position_current_reference_a, pwm_saturate};
pub use drive::{DriveOutput, DriveState, EnergyLedger, LinearDrive};
pub use error::ElectricError;
pub use friction::{FrictionParams, FrictionState};
pub use params::DriveParams;
pub use park::{AbFrame, DqFrame, inverse_park, park};
pub use stepper::{
    StepperParams, back_emf_v, copper_loss_w, current_derivatives, detent_energy_j, detent_torque_n_m, electrical_power_w,
    electromagnetic_torque, magnetic_energy_j,
};
pub use transmission::TransmissionParams;
