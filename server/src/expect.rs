//! The `expect` part of a regression case file, and checking a verdict against it.
//!
//! ```json
//! "expect": {
//!   "verdict": "loose_part",
//!   "findings": [{"frequency_hz": 11.0, "tolerance_rel": 0.02, "region": "offset",
//!                 "azimuth_deg": 0.0, "azimuth_tolerance_deg": 45.0,
//!                 "onset_s": 45.0, "onset_tolerance_s": 5.0, "nonlinear": true,
//!                 "mass_kg": 0.5, "mass_tolerance_rel": 0.1}]
//! }
//! ```
//! Every expected finding must be matched by a distinct reported finding within its
//! tolerance; a `pass` expects no findings. Reported findings beyond the expected ones are
//! tolerated only with `"exact": false` (default `true`).

use hexbench_analysis::{Finding, Region, Verdict, VerdictKind};
use serde::{Deserialize, Serialize};

fn default_tol() -> f64 {
    0.02
}
fn default_az_tol() -> f64 {
    45.0
}
fn default_onset_tol() -> f64 {
    5.0
}
fn default_mass_tol() -> f64 {
    0.1
}
fn default_true() -> bool {
    true
}

/// One expected finding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectedFinding {
    /// The part's natural frequency, in Hz.
    pub frequency_hz: f64,
    /// Relative tolerance on the frequency (default: `0.02`).
    #[serde(default = "default_tol")]
    pub tolerance_rel: f64,
    /// `centre` or `offset` (default: not checked).
    #[serde(default)]
    pub region: Option<Region>,
    /// Direction of the offset, in degrees (0 = +x, 90 = +y) (default: not checked).
    #[serde(default)]
    pub azimuth_deg: Option<f64>,
    /// Tolerance on the direction, in degrees (default: `45`).
    #[serde(default = "default_az_tol")]
    pub azimuth_tolerance_deg: f64,
    /// Time the part works loose, in s (default: not checked).
    #[serde(default)]
    pub onset_s: Option<f64>,
    /// Tolerance on the onset, in s (default: `5`).
    #[serde(default = "default_onset_tol")]
    pub onset_tolerance_s: f64,
    /// Whether the finding must (or must not) be flagged non-linear (default: not checked).
    #[serde(default)]
    pub nonlinear: Option<bool>,
    /// The part's mass, in kg (default: not checked).
    #[serde(default)]
    pub mass_kg: Option<f64>,
    /// Relative tolerance on the mass (default: `0.1`).
    #[serde(default = "default_mass_tol")]
    pub mass_tolerance_rel: f64,
}

/// What a case expects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Expectation {
    /// The verdict.
    pub verdict: VerdictKind,
    /// The findings (empty for a pass).
    #[serde(default)]
    pub findings: Vec<ExpectedFinding>,
    /// Whether extra reported findings fail the case (default: `true`).
    #[serde(default = "default_true")]
    pub exact: bool,
    /// For a positioning job (a `move`): whether the steady-state errors must be within the
    /// tolerance (+-0.01 mm, +-30 arcsec).
    #[serde(default)]
    pub positioning: Option<PositioningExpectation>,
}

/// What a positioning case expects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositioningExpectation {
    /// The steady-state errors are within the tolerance.
    pub within_tolerance: bool,
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

impl ExpectedFinding {
    /// Why a reported finding does not match, or `None` when it does.
    pub fn mismatch(&self, f: &Finding) -> Option<String> {
        let rel = (f.frequency_hz - self.frequency_hz).abs() / self.frequency_hz;
        if rel > self.tolerance_rel {
            return Some(format!("{:.3} Hz is {:.1} % off {:.3} Hz", f.frequency_hz, rel * 100.0, self.frequency_hz));
        }
        if let Some(r) = self.region
            && r != f.location.region
        {
            return Some(format!("region {:?}, expected {r:?}", f.location.region));
        }
        if let Some(az) = self.azimuth_deg
            && angle_diff_deg(f.location.azimuth_deg, az) > self.azimuth_tolerance_deg
        {
            return Some(format!("azimuth {:.0} deg, expected {az:.0}", f.location.azimuth_deg));
        }
        if let Some(t) = self.onset_s {
            match f.onset_s {
                Some(o) if (o - t).abs() <= self.onset_tolerance_s => {}
                other => return Some(format!("onset {other:?} s, expected {t} s")),
            }
        }
        if let Some(n) = self.nonlinear
            && n != f.nonlinear
        {
            return Some(format!("nonlinear = {}, expected {n}", f.nonlinear));
        }
        if let Some(m) = self.mass_kg {
            match f.mass_kg {
                Some(got) if (got - m).abs() <= self.mass_tolerance_rel * m => {}
                Some(got) => return Some(format!("mass {got:.3} kg is {:.1} % off {m} kg", (got - m).abs() / m * 100.0)),
                None => return Some(format!("no mass estimate, expected {m} kg")),
            }
        }
        None
    }
}

impl Expectation {
    /// The first value out of its range, as `(field path under expect, reason)`: frequencies
    /// and masses must be positive, tolerances not negative (all finite).
    pub fn invalid_field(&self) -> Option<(String, String)> {
        for (i, f) in self.findings.iter().enumerate() {
            let field = |name: &str| format!("findings[{i}].{name}");
            let positive = [("frequency_hz", Some(f.frequency_hz)), ("mass_kg", f.mass_kg)];
            for (name, v) in positive {
                if let Some(v) = v
                    && !(v.is_finite() && v > 0.0)
                {
                    return Some((field(name), format!("must be positive, got {v}")));
                }
            }
            let tolerances = [
                ("tolerance_rel", f.tolerance_rel),
                ("azimuth_tolerance_deg", f.azimuth_tolerance_deg),
                ("onset_tolerance_s", f.onset_tolerance_s),
                ("mass_tolerance_rel", f.mass_tolerance_rel),
            ];
            for (name, v) in tolerances {
                if !(v.is_finite() && v >= 0.0) {
                    return Some((field(name), format!("must be a tolerance >= 0, got {v}")));
                }
            }
        }
        None
    }

    /// Checks a verdict; `Err` lists every reason it fails.
    pub fn check(&self, v: &Verdict) -> Result<(), Vec<String>> {
        let mut why = Vec::new();
        if v.verdict != self.verdict {
            why.push(format!("verdict {:?}, expected {:?}", v.verdict, self.verdict));
        }
        let mut used = vec![false; v.findings.len()];
        for e in &self.findings {
            let hit = v.findings.iter().enumerate().find(|(i, f)| !used[*i] && e.mismatch(f).is_none());
            match hit {
                Some((i, _)) => used[i] = true,
                None => {
                    let near = v.findings.iter().map(|f| e.mismatch(f).unwrap_or_default()).collect::<Vec<_>>().join("; ");
                    why.push(format!(
                        "no finding matches {} Hz ({})",
                        e.frequency_hz,
                        if near.is_empty() { "no findings".into() } else { near }
                    ));
                }
            }
        }
        if self.exact {
            for (f, u) in v.findings.iter().zip(&used) {
                if !u {
                    why.push(format!("unexpected finding at {:.3} Hz", f.frequency_hz));
                }
            }
        }
        if why.is_empty() { Ok(()) } else { Err(why) }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use hexbench_analysis::{FindingKind, Location};

    /// A plain reported finding: 0.5 kg at 11 Hz at the centre, loose from the start.
    pub(crate) fn finding() -> Finding {
        Finding {
            frequency_hz: 11.0,
            strength_db: 3.0,
            damping_ratio: 0.02,
            half_power_damping_ratio: None,
            mass_kg: Some(0.5),
            mass_std_err_kg: Some(0.005),
            dofs: vec!["z".into()],
            legs: vec![],
            location: Location {
                region: Region::Centre,
                azimuth_deg: 0.0,
                azimuth_std_err_deg: None,
                offset_m: Some(0.0),
                offset_std_err_m: None,
                reason: None,
            },
            onset_s: None,
            harmonic_ratio: 0.0,
            nonlinear: false,
            kind: FindingKind::New,
            confidence: 1.0,
            snr: 100.0,
            strongest_channel: "wrench_z".into(),
            warnings: vec![],
        }
    }

    /// The mass is checked only when the case gives one, within its relative tolerance.
    #[test]
    fn mass_expectation() {
        let e: Expectation =
            serde_json::from_str(r#"{"verdict": "loose_part", "findings": [{"frequency_hz": 11.0, "mass_kg": 0.5}]}"#).unwrap();
        assert_eq!(e.findings[0].mass_tolerance_rel, 0.1);
        let verdict = |mass_kg| Verdict {
            verdict: VerdictKind::LoosePart,
            confidence: 1.0,
            findings: vec![Finding { mass_kg, ..finding() }],
            warnings: vec![],
        };
        assert!(e.check(&verdict(Some(0.54))).is_ok());
        assert!(e.check(&verdict(Some(0.46))).is_ok());
        let why = e.check(&verdict(Some(0.6))).unwrap_err().join("; ");
        assert!(why.contains("mass 0.600 kg is 20.0 % off 0.5 kg"), "{why}");
        let why = e.check(&verdict(None)).unwrap_err().join("; ");
        assert!(why.contains("no mass estimate, expected 0.5 kg"), "{why}");
        let unchecked: Expectation = serde_json::from_str(r#"{"verdict": "loose_part", "findings": [{"frequency_hz": 11.0}]}"#).unwrap();
        assert!(unchecked.check(&verdict(None)).is_ok());
        let tight: Expectation = serde_json::from_str(
            r#"{"verdict": "loose_part", "findings": [{"frequency_hz": 11.0, "mass_kg": 0.5, "mass_tolerance_rel": 0.05}]}"#,
        )
        .unwrap();
        assert!(tight.check(&verdict(Some(0.54))).is_err());
    }

    /// Out-of-range values name their field.
    #[test]
    fn invalid_fields_are_named() {
        let parse =
            |f: &str| serde_json::from_str::<Expectation>(&format!(r#"{{"verdict": "loose_part", "findings": [{{{f}}}]}}"#)).unwrap();
        assert_eq!(parse(r#""frequency_hz": 11.0, "mass_kg": 0.5"#).invalid_field(), None);
        let (field, why) = parse(r#""frequency_hz": 11.0, "mass_kg": -0.5"#).invalid_field().unwrap();
        assert_eq!((field.as_str(), why.as_str()), ("findings[0].mass_kg", "must be positive, got -0.5"));
        let (field, _) = parse(r#""frequency_hz": 0.0"#).invalid_field().unwrap();
        assert_eq!(field, "findings[0].frequency_hz");
        let (field, why) = parse(r#""frequency_hz": 11.0, "mass_kg": 0.5, "mass_tolerance_rel": -0.1"#).invalid_field().unwrap();
        assert_eq!((field.as_str(), why.as_str()), ("findings[0].mass_tolerance_rel", "must be a tolerance >= 0, got -0.1"));
    }
}
