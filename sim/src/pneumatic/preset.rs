//! Named parameter sets of the pneumatic bench (`"bench": {"model": "pneumatic", "preset": ...}`).
//!
//! A preset is a full [`PneumaticParams`]; a job's explicit `params` are laid over it field by
//! field (see [`crate::BenchSpec`]). The presets are named by what the bench physically is
//! against seed 001's loose parts (6 and 11 Hz), not by a claim about the seed's own bench:
//!
//! | preset | position loop | centre spring z | muscle damping | pressure loop | closed-loop z mode | at f_B |
//! |---|---|---|---|---|---|---|
//! | `seed001-fig5` (the default) | 2 Hz, damping 0.5 | 10 kN/m (roll/pitch 3000 N m/rad) | 0 | kp 300/s, ki 2000/s^2 | about 3.8 Hz, lightly damped | the platform is mass-line: the part shows as the paper's peak |
//! | `damped-servo` | 8 Hz, damping 0.7 | 30 kN/m (roll/pitch 300 N m/rad) | 100 N s/m | kp 500/s, ki 5000/s^2 | about 11.5 Hz, heavily damped | the loop's damping dominates: the part shows as a dip |
//!
//! `seed001-fig5` is the compliant platform the seed's Fig. 5 needs (README, "Seed 001's
//! Fig. 5"): its tracking comes from the inverse-dynamics feed-forward, and the loose part
//! acts on it as a tuned absorber, with the upper coupled mode a few per cent above f_B.
//! `damped-servo` was the default bench before the calibration to Fig. 5 (issue 23).

use serde::{Deserialize, Serialize};

use super::PneumaticParams;
use crate::spring::CentreSpring;

/// A named parameter set of the pneumatic bench.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PneumaticPreset {
    /// The default bench, the compliant platform of seed 001's Fig. 5: a 2 Hz position loop
    /// with damping 0.5, a soft centre spring (z 10 kN/m, roll and pitch 3000 N m/rad), no
    /// muscle friction and a gentle pressure loop (kp 300/s, ki 2000/s^2). The closed-loop z
    /// mode sits near 3.8 Hz, well below the parts, so each part shows as an additional peak
    /// just above its frequency.
    #[serde(rename = "seed001-fig5")]
    Seed001Fig5,
    /// A stiff, damped servo: an 8 Hz position loop with damping 0.7 on a 30 kN/m centre
    /// spring (roll and pitch 300 N m/rad), muscle friction 100 N s/m, pressure loop kp
    /// 500/s, ki 5000/s^2. Its closed-loop z mode (about 11.5 Hz) is heavily damped, so at a
    /// loose part's frequency the loop acts as a dashpot and the part shows as a dip.
    #[serde(rename = "damped-servo")]
    DampedServo,
}

impl PneumaticPreset {
    /// Every preset, in documentation order (the default first).
    pub const ALL: [PneumaticPreset; 2] = [PneumaticPreset::Seed001Fig5, PneumaticPreset::DampedServo];

    /// The name a job spec uses.
    pub fn name(self) -> &'static str {
        match self {
            PneumaticPreset::Seed001Fig5 => "seed001-fig5",
            PneumaticPreset::DampedServo => "damped-servo",
        }
    }

    /// The preset of a name, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The full parameter set.
    pub fn params(self) -> PneumaticParams {
        let base = PneumaticParams::default();
        match self {
            PneumaticPreset::Seed001Fig5 => base,
            PneumaticPreset::DampedServo => {
                let mut p = base;
                p.control.position_bandwidth_hz = 8.0;
                p.control.position_damping = 0.7;
                p.control.pressure_kp_per_s = 500.0;
                p.control.pressure_ki_per_s2 = 5000.0;
                p.spring = CentreSpring { stiffness: [5000.0, 5000.0, 30000.0, 300.0, 300.0, 100.0], ..base.spring };
                p.muscle_damping_n_s_per_m = 100.0;
                p
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for p in PneumaticPreset::ALL {
            assert_eq!(PneumaticPreset::from_name(p.name()), Some(p));
            assert_eq!(serde_json::to_value(p).unwrap(), serde_json::Value::String(p.name().into()));
        }
        assert_eq!(PneumaticPreset::from_name("compliant"), None);
    }

    #[test]
    fn the_default_bench_is_the_fig5_preset() {
        assert_eq!(PneumaticPreset::Seed001Fig5.params(), PneumaticParams::default());
        let p = PneumaticParams::default();
        assert_eq!(p.control.position_bandwidth_hz, 2.0);
        assert_eq!(p.control.position_damping, 0.5);
        assert_eq!(p.spring.stiffness, [5000.0, 5000.0, 10000.0, 3000.0, 3000.0, 100.0]);
        assert_eq!(p.muscle_damping_n_s_per_m, 0.0);
    }

    #[test]
    fn the_damped_servo_preset_is_the_bench_before_the_calibration() {
        let p = PneumaticPreset::DampedServo.params();
        assert_eq!(p.control.position_bandwidth_hz, 8.0);
        assert_eq!(p.control.position_damping, 0.7);
        assert_eq!((p.control.pressure_kp_per_s, p.control.pressure_ki_per_s2), (500.0, 5000.0));
        assert_eq!(p.spring.stiffness, [5000.0, 5000.0, 30000.0, 300.0, 300.0, 100.0]);
        assert_eq!(p.spring.preload_n, PneumaticParams::default().spring.preload_n);
        assert_eq!(p.muscle_damping_n_s_per_m, 100.0);
        // Everything not calibrated stays at the default.
        assert_eq!(p.valve, PneumaticParams::default().valve);
        assert_eq!(p.control.velocity_filter_hz, 60.0);
        crate::pneumatic::PneumaticBench::new(p).unwrap();
    }
}
