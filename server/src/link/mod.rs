//! The bench link: the wire protocol to a networked real-time controller (docs/PROTOCOL.md),
//! the host-side driver that runs jobs over it, and the pieces the virtual controller
//! (`hexbench controller`) shares with it.
//!
//! TCP, not UDP: the trajectory must arrive complete and in order (a lost set point is a step
//! in the command), TCP gives that plus back-pressure for free, and the credit window on top
//! keeps the controller's buffer bounded while staying seconds ahead of its 1 kHz loop.

pub mod conn;
pub mod frame;
pub mod host;
pub mod ramp;

use hexbench_sim::{Bench, BenchSpec, Payload};
use serde::{Deserialize, Serialize};

pub use frame::{AbortLimits, Code, Frame, PROTOCOL_VERSION};

/// Setup of a virtual bench, sent in the LOAD frame: what is mounted on it and how its
/// sensors are seeded. A hardware controller ignores it (the specimen is physically there).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualSetup {
    /// Bench model and parameters (the job's).
    pub bench: BenchSpec,
    /// The specimen.
    pub payload: Payload,
    /// Factor on the sensor noise.
    pub noise_scale: f64,
    /// Seed of the sensor noise (the job's, so a virtual run equals the in-process one).
    pub seed: u64,
}

/// Abort limits of a bench (per bench in the config or `POST /api/benches`; every field has
/// a default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AbortConfig {
    /// Largest measured translation of the platform from neutral (response amplitude), in m
    /// (default: `0.02`).
    pub amplitude_m: f64,
    /// Largest leg tracking error (commanded minus measured leg length), in m (default: `0.005`).
    pub tracking_error_m: f64,
    /// Lowest allowed actuator reading, gauge Pa or A (default: the bench's own band from its handshake).
    pub actuator_min: Option<f64>,
    /// Highest allowed actuator reading (default: the bench's own band).
    pub actuator_max: Option<f64>,
    /// Duration of the abort ramp to neutral, in s (default: `1.0`).
    pub ramp_s: f64,
    /// Without a frame from the bench for this long the host counts the link as lost and
    /// fails the job, in ms (default: `1000`).
    pub link_timeout_ms: u64,
}

impl Default for AbortConfig {
    fn default() -> Self {
        Self { amplitude_m: 0.02, tracking_error_m: 0.005, actuator_min: None, actuator_max: None, ramp_s: 1.0, link_timeout_ms: 1000 }
    }
}

impl AbortConfig {
    /// Checks the values, naming the field.
    ///
    /// # Errors
    /// `(field, message)` of the first bad value.
    pub fn validate(&self) -> Result<(), (String, String)> {
        for (f, v) in [("abort.amplitude_m", self.amplitude_m), ("abort.tracking_error_m", self.tracking_error_m)] {
            if !(v.is_finite() && v > 0.0) {
                return Err((f.into(), format!("must be positive, got {v}")));
            }
        }
        if !(self.ramp_s.is_finite() && (0.05..=30.0).contains(&self.ramp_s)) {
            return Err(("abort.ramp_s".into(), format!("must be within 0.05..=30 s, got {}", self.ramp_s)));
        }
        if !(50..=60_000).contains(&self.link_timeout_ms) {
            return Err(("abort.link_timeout_ms".into(), format!("must be within 50..=60000 ms, got {}", self.link_timeout_ms)));
        }
        if let (Some(lo), Some(hi)) = (self.actuator_min, self.actuator_max)
            && !(lo.is_finite() && hi.is_finite() && lo < hi)
        {
            return Err(("abort.actuator_max".into(), "must be finite and above actuator_min".into()));
        }
        Ok(())
    }

    /// The limits sent to a bench whose own actuator band is `band`.
    pub fn limits(&self, band: (f64, f64)) -> AbortLimits {
        AbortLimits {
            amplitude_m: self.amplitude_m,
            tracking_error_m: self.tracking_error_m,
            actuator_min: self.actuator_min.unwrap_or(band.0),
            actuator_max: self.actuator_max.unwrap_or(band.1),
            ramp_s: self.ramp_s,
        }
    }
}

/// The actuator band a bench allows: gauge pressure from slightly below ambient up to the
/// supply (pneumatic), or twice the rated phase current either way (electric).
pub fn actuator_band(bench: &Bench) -> (f64, f64) {
    match bench {
        Bench::Pneumatic(b) => {
            let v = &b.params().valve;
            (-0.1e5, v.supply_pressure_pa - v.ambient_pressure_pa + 0.1e5)
        }
        Bench::Electric(b) => {
            let i = 2.0 * b.params().drive.motor.rated_current_a;
            (-i, i)
        }
    }
}

/// The response amplitude an abort limit watches: the distance of the measured position
/// (`x, y, z` of the row's pose, as `layout` places it) from the neutral pose's, m.
pub fn response_amplitude_m(layout: &hexbench_core::BenchLayout, row: &[f64], neutral: &hexbench_sim::Pose) -> f64 {
    let pose = layout.pose();
    ((row[pose.at(0)] - neutral[0]).powi(2) + (row[pose.at(1)] - neutral[1]).powi(2) + (row[pose.at(2)] - neutral[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod amplitude_tests {
    use hexbench_core::layout::{ELECTRIC, PNEUMATIC};

    #[test]
    fn the_amplitude_is_the_distance_of_the_measured_position_from_neutral() {
        let neutral = hexbench_sim::Pose::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let mut row = vec![9.0; PNEUMATIC.len()];
        row[12..18].copy_from_slice(&[0.003, 0.0, 0.404, 0.5, 0.5, 0.5]);
        assert!((super::response_amplitude_m(&PNEUMATIC, &row, &neutral) - 0.005).abs() < 1e-12);
        let mut row = vec![9.0; ELECTRIC.len()];
        row[18..21].copy_from_slice(&[0.0, -0.003, 0.396]);
        assert!((super::response_amplitude_m(&ELECTRIC, &row, &neutral) - 0.005).abs() < 1e-12);
    }
}

/// A measured value and the limit it crossed, each with the fewest significant digits (at
/// least 4) that tell the two apart: `5.0001e-4` against `5.0000e-4`, never `0.0005` twice.
pub fn value_vs_limit(value: f64, limit: f64) -> (String, String) {
    for digits in 3..=16 {
        let (v, l) = (format!("{value:.digits$e}"), format!("{limit:.digits$e}"));
        if v != l {
            return (v, l);
        }
    }
    (format!("{value:e}"), format!("{limit:e}"))
}

#[cfg(test)]
mod value_tests {
    use super::value_vs_limit;

    #[test]
    fn a_value_just_over_its_limit_reads_over_it() {
        assert_eq!(value_vs_limit(0.00050012, 0.0005), ("5.001e-4".to_owned(), "5.000e-4".to_owned()));
        assert_eq!(value_vs_limit(0.000500012, 0.0005), ("5.0001e-4".to_owned(), "5.0000e-4".to_owned()));
        assert_eq!(value_vs_limit(0.03, 0.02), ("3.000e-2".to_owned(), "2.000e-2".to_owned()));
        let (v, l) = value_vs_limit(0.0005 + 1e-16, 0.0005);
        assert_ne!(v, l);
    }
}
