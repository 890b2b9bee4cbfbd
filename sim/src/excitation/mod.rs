//! Excitation: sine sweeps, dwells and moves to a set pose, as given in the job spec
//! (`"excitation": {...}`), validated into a [`ValidExcitation`], evaluated sample by sample by a
//! [`Profile`] and checked against the bench's leg limits by [`check_profile`].
//!
//! JSON (`type` selects the kind; all numbers SI, angles in rad):
//! ```json
//! {"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 0.0, "end_hz": 18.0,
//!  "duration_s": 90.0, "amplitude": {"displacement": 0.001}}
//! ```
//! The motion of a sweep or dwell is `m(t) = w s(t)`: the DOF weights `w` times the unit-free
//! signal `s(t) = a(f(t)) e(t) sin(phi(t))` (no normalisation of `w`: a weight of 1 on `roll`
//! makes the roll amplitude in rad equal the amplitude number). Translations `m[0..3]` move the
//! pivot, rotations `m[3..6]` are Cardan angles about it.

mod check;
mod profile;
mod sweep;
mod valid;

pub use check::{LegLimits, ProfileReport, check_profile};
pub use profile::{Command, Profile};
pub use valid::ValidExcitation;

use nalgebra::{Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use sweep::{AmplitudeLaw, Envelope, FrequencyLaw};
use valid::Motion;

/// One excitation of a job: `{"type": "sweep" | "dwell" | "move", ...}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Excitation {
    /// A sine sweep between two frequencies.
    Sweep(SweepSpec),
    /// A sine at one constant frequency.
    Dwell(DwellSpec),
    /// A smooth move to a set pose, then a hold.
    Move(MoveSpec),
}

/// Six values, one per DOF (`x`, `y`, `z` in m-related units, `roll`, `pitch`, `yaw` about x, y,
/// z, i.e. the Cardan angles alpha, beta, gamma). Missing keys are 0; unknown keys are an error.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Dofs {
    /// Along x (default: `0`).
    pub x: f64,
    /// Along y (default: `0`).
    pub y: f64,
    /// Along z (default: `0`).
    pub z: f64,
    /// About x, the Cardan angle alpha (default: `0`).
    pub roll: f64,
    /// About y, the Cardan angle beta (default: `0`).
    pub pitch: f64,
    /// About z, the Cardan angle gamma (default: `0`).
    pub yaw: f64,
}

impl Dofs {
    /// As a pose-ordered vector `(x, y, z, roll, pitch, yaw)`.
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(self.x, self.y, self.z, self.roll, self.pitch, self.yaw)
    }

    fn validate(&self, path: &str) -> Result<Vector6<f64>, SimError> {
        let v = self.to_vector();
        for (name, value) in hexbench_core::layout::DOF_NAMES.iter().zip(v.iter()) {
            finite(&format!("{path}.{name}"), *value)?;
        }
        Ok(v)
    }
}

/// The sweep law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepLaw {
    /// `f(t) = f0 + k t`; a rate is given as `rate_hz_per_s`.
    Linear,
    /// `f(t) = f0 2^(t R / 60)`; a rate is given as `rate_oct_per_min`; needs `start_hz > 0`.
    Logarithmic,
}

/// The amplitude of a sweep or dwell: either `{"displacement": d}` or
/// `{"acceleration": A, "max_displacement": d_max}`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Amplitude {
    /// Constant displacement amplitude of `s(t)`, in m (rad along rotational weights)
    /// (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub displacement: Option<f64>,
    /// Constant acceleration amplitude `A_acc`, in m/s^2 (rad/s^2 along rotational weights);
    /// the displacement amplitude is `min(A_acc / (2 pi f)^2, max_displacement)`
    /// (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<f64>,
    /// Cap of the displacement amplitude with `acceleration`, in m (rad); required with it
    /// (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_displacement: Option<f64>,
}

impl Amplitude {
    fn validate(&self, path: &str) -> Result<AmplitudeLaw, SimError> {
        match (self.displacement, self.acceleration, self.max_displacement) {
            (Some(d), None, None) => Ok(AmplitudeLaw::Displacement(positive(&format!("{path}.displacement"), d)?)),
            (None, Some(a), Some(m)) => Ok(AmplitudeLaw::Acceleration {
                acceleration: positive(&format!("{path}.acceleration"), a)?,
                max_displacement: positive(&format!("{path}.max_displacement"), m)?,
            }),
            (None, None, _) => Err(SimError::invalid(path, "give `displacement` or `acceleration` (with `max_displacement`)")),
            (Some(_), Some(_), _) => {
                Err(SimError::invalid(format!("{path}.acceleration"), "give either `displacement` or `acceleration`, not both"))
            }
            (Some(_), None, Some(_)) => Err(SimError::invalid(format!("{path}.max_displacement"), "only used with `acceleration`")),
            (None, Some(_), None) => Err(SimError::invalid(format!("{path}.max_displacement"), "required with `acceleration`")),
        }
    }
}

fn default_fade_s() -> f64 {
    1.0
}

fn is_default_pivot(p: &[f64; 3]) -> bool {
    *p == [0.0; 3]
}

/// A sine sweep (`"type": "sweep"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Direction: weight per DOF of the signal `s(t)`; at least one nonzero (required).
    pub dofs: Dofs,
    /// `linear` or `logarithmic` (required).
    pub law: SweepLaw,
    /// Start frequency, in Hz; `>= 0` (linear) or `> 0` (logarithmic), below Nyquist (required).
    pub start_hz: f64,
    /// End frequency, in Hz; may be below `start_hz` (down-sweep), below Nyquist (required).
    pub end_hz: f64,
    /// Duration, in s; exactly one of `duration_s` or the law's rate (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Linear sweep rate `|f1 - f0| / T` (> 0), in Hz/s (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz_per_s: Option<f64>,
    /// Logarithmic sweep rate `|log2(f1 / f0)| / T` (> 0), in octaves per minute
    /// (default: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_oct_per_min: Option<f64>,
    /// Amplitude of `s(t)` (required).
    pub amplitude: Amplitude,
    /// Raised-cosine fade-in time, in s (default: `1.0`; 0 allowed).
    #[serde(default = "default_fade_s")]
    pub fade_in_s: f64,
    /// Raised-cosine fade-out time, in s (default: `1.0`; 0 allowed).
    #[serde(default = "default_fade_s")]
    pub fade_out_s: f64,
    /// Centre of the rotations, in K relative to the tool centre point P, in m
    /// (default: `[0, 0, 0]`).
    #[serde(default, skip_serializing_if = "is_default_pivot")]
    pub pivot_m: [f64; 3],
}

/// A sine at one frequency (`"type": "dwell"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DwellSpec {
    /// Direction: weight per DOF of the signal `s(t)`; at least one nonzero (required).
    pub dofs: Dofs,
    /// Frequency, in Hz; `> 0` and below Nyquist (required).
    pub freq_hz: f64,
    /// Duration, in s; `> 0` (required).
    pub duration_s: f64,
    /// Amplitude of `s(t)` (required).
    pub amplitude: Amplitude,
    /// Raised-cosine fade-in time, in s (default: `1.0`; 0 allowed).
    #[serde(default = "default_fade_s")]
    pub fade_in_s: f64,
    /// Raised-cosine fade-out time, in s (default: `1.0`; 0 allowed).
    #[serde(default = "default_fade_s")]
    pub fade_out_s: f64,
    /// Centre of the rotations, in K relative to P, in m (default: `[0, 0, 0]`).
    #[serde(default, skip_serializing_if = "is_default_pivot")]
    pub pivot_m: [f64; 3],
}

/// A move to a set pose and a hold (`"type": "move"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoveSpec {
    /// Offsets of the set pose from the neutral pose, in m and rad (x, y, z of the pivot;
    /// roll, pitch, yaw as Cardan angles) (default: all 0).
    #[serde(default)]
    pub target: Dofs,
    /// Duration of the quintic move, in s; `> 0` (required).
    pub move_s: f64,
    /// Duration of the hold at the set pose, in s; `>= 0` (default: `0`).
    #[serde(default)]
    pub hold_s: f64,
    /// Centre of the rotations, in K relative to P, in m (default: `[0, 0, 0]`, i.e. the
    /// target is the pose of P).
    #[serde(default, skip_serializing_if = "is_default_pivot")]
    pub pivot_m: [f64; 3],
}

fn finite(field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() { Ok(v) } else { Err(SimError::invalid(field, format!("must be a finite number, got {}", crate::error::compact(v)))) }
}

fn positive(field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(SimError::invalid(field, format!("must be a positive finite number, got {}", crate::error::compact(v))))
    }
}

fn non_negative(field: &str, v: f64) -> Result<f64, SimError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(SimError::invalid(field, format!("must be a non-negative finite number, got {}", crate::error::compact(v))))
    }
}

/// A frequency in `[0, Nyquist)` (or `(0, Nyquist)` when `strict`).
fn frequency(field: &str, v: f64, strict: bool, sample_rate_hz: f64) -> Result<f64, SimError> {
    let v = if strict { positive(field, v)? } else { non_negative(field, v)? };
    let nyquist = 0.5 * sample_rate_hz;
    if v >= nyquist {
        return Err(SimError::invalid(field, format!("{v} Hz must be below the Nyquist frequency {nyquist} Hz")));
    }
    Ok(v)
}

fn direction(dofs: &Dofs, path: &str) -> Result<Vector6<f64>, SimError> {
    let w = dofs.validate(&format!("{path}.dofs"))?;
    if w.iter().all(|v| *v == 0.0) {
        return Err(SimError::invalid(format!("{path}.dofs"), "at least one DOF weight must be nonzero"));
    }
    Ok(w)
}

fn envelope(fade_in_s: f64, fade_out_s: f64, duration_s: f64, path: &str) -> Result<Envelope, SimError> {
    let fade_in_s = non_negative(&format!("{path}.fade_in_s"), fade_in_s)?;
    let fade_out_s = non_negative(&format!("{path}.fade_out_s"), fade_out_s)?;
    if fade_in_s > duration_s {
        return Err(SimError::invalid(format!("{path}.fade_in_s"), format!("{fade_in_s} s does not fit in the duration {duration_s} s")));
    }
    if fade_in_s + fade_out_s > duration_s {
        return Err(SimError::invalid(
            format!("{path}.fade_out_s"),
            format!("fade-in {fade_in_s} s plus fade-out {fade_out_s} s do not fit in the duration {duration_s} s"),
        ));
    }
    Ok(Envelope { fade_in_s, fade_out_s, duration_s })
}

fn pivot(p: &[f64; 3], path: &str) -> Result<Vector3<f64>, SimError> {
    for (k, v) in p.iter().enumerate() {
        finite(&format!("{path}.pivot_m[{k}]"), *v)?;
    }
    Ok(Vector3::from(*p))
}

impl SweepSpec {
    /// The duration, in s, from `duration_s` or the rate (`None` when neither determines it).
    pub fn duration_s(&self) -> Option<f64> {
        match (self.duration_s, self.law) {
            (Some(d), _) => Some(d),
            (None, SweepLaw::Linear) => self.rate_hz_per_s.map(|r| (self.end_hz - self.start_hz).abs() / r),
            (None, SweepLaw::Logarithmic) => self.rate_oct_per_min.map(|r| 60.0 * (self.end_hz / self.start_hz).log2().abs() / r),
        }
    }

    fn validate(&self, path: &str, fs: f64) -> Result<ValidExcitation, SimError> {
        let dir = direction(&self.dofs, path)?;
        let log = self.law == SweepLaw::Logarithmic;
        let f0 = frequency(&format!("{path}.start_hz"), self.start_hz, log, fs)?;
        let f1 = frequency(&format!("{path}.end_hz"), self.end_hz, log, fs)?;
        let (rate_name, rate, other_name, other) = if log {
            ("rate_oct_per_min", self.rate_oct_per_min, "rate_hz_per_s", self.rate_hz_per_s)
        } else {
            ("rate_hz_per_s", self.rate_hz_per_s, "rate_oct_per_min", self.rate_oct_per_min)
        };
        if other.is_some() {
            return Err(SimError::invalid(
                format!("{path}.{other_name}"),
                format!("not used by a {:?} sweep; give `{rate_name}`", self.law).to_lowercase(),
            ));
        }
        // The sweep span: Hz (linear) or octaves (logarithmic).
        let span = if log { (f1 / f0).log2() } else { f1 - f0 };
        let duration_s = match (self.duration_s, rate) {
            (Some(d), None) => positive(&format!("{path}.duration_s"), d)?,
            (None, Some(r)) => {
                let field = format!("{path}.{rate_name}");
                let r = positive(&field, r)?;
                if span == 0.0 {
                    return Err(SimError::invalid(field, "start_hz equals end_hz: give `duration_s` instead of a rate"));
                }
                let d = if log { 60.0 * span.abs() / r } else { span.abs() / r };
                positive(&field, d).map_err(|_| SimError::invalid(&field, format!("gives an invalid duration {d} s")))?
            }
            (None, None) => {
                return Err(SimError::invalid(format!("{path}.duration_s"), format!("give `duration_s` or `{rate_name}`")));
            }
            (Some(_), Some(_)) => {
                return Err(SimError::invalid(
                    format!("{path}.{rate_name}"),
                    format!("give either `duration_s` or `{rate_name}`, not both"),
                ));
            }
        };
        let freq = if log {
            FrequencyLaw::Logarithmic { f0_hz: f0, r_oct_per_min: 60.0 * span / duration_s }
        } else {
            FrequencyLaw::Linear { f0_hz: f0, k_hz_per_s: span / duration_s }
        };
        Ok(ValidExcitation {
            motion: Motion::Oscillation {
                direction: dir,
                freq,
                amplitude: self.amplitude.validate(&format!("{path}.amplitude"))?,
                envelope: envelope(self.fade_in_s, self.fade_out_s, duration_s, path)?,
            },
            pivot_m: pivot(&self.pivot_m, path)?,
            duration_s,
            sample_rate_hz: fs,
        })
    }
}

impl DwellSpec {
    fn validate(&self, path: &str, fs: f64) -> Result<ValidExcitation, SimError> {
        let dir = direction(&self.dofs, path)?;
        let f = frequency(&format!("{path}.freq_hz"), self.freq_hz, true, fs)?;
        let duration_s = positive(&format!("{path}.duration_s"), self.duration_s)?;
        Ok(ValidExcitation {
            motion: Motion::Oscillation {
                direction: dir,
                freq: FrequencyLaw::Constant { f_hz: f },
                amplitude: self.amplitude.validate(&format!("{path}.amplitude"))?,
                envelope: envelope(self.fade_in_s, self.fade_out_s, duration_s, path)?,
            },
            pivot_m: pivot(&self.pivot_m, path)?,
            duration_s,
            sample_rate_hz: fs,
        })
    }
}

impl MoveSpec {
    fn validate(&self, path: &str, fs: f64) -> Result<ValidExcitation, SimError> {
        let target = self.target.validate(&format!("{path}.target"))?;
        let move_s = positive(&format!("{path}.move_s"), self.move_s)?;
        let hold_s = non_negative(&format!("{path}.hold_s"), self.hold_s)?;
        Ok(ValidExcitation {
            motion: Motion::Move { target, move_s },
            pivot_m: pivot(&self.pivot_m, path)?,
            duration_s: move_s + hold_s,
            sample_rate_hz: fs,
        })
    }
}

impl Excitation {
    /// Validates the excitation for a run sampled at `sample_rate_hz`; `path` is the JSON path
    /// of this object (e.g. `excitation`) and prefixes the field named in an error.
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the first offending field (e.g. `excitation.end_hz` at or
    /// above Nyquist), or `sample_rate_hz` when the sample rate is not positive and finite.
    pub fn validate(&self, path: &str, sample_rate_hz: f64) -> Result<ValidExcitation, SimError> {
        let fs = positive("sample_rate_hz", sample_rate_hz)?;
        match self {
            Excitation::Sweep(s) => s.validate(path, fs),
            Excitation::Dwell(d) => d.validate(path, fs),
            Excitation::Move(m) => m.validate(path, fs),
        }
    }

    /// The duration, in s, as given (sweep: from `duration_s` or the rate; move:
    /// `move_s + hold_s`); `None` when a sweep gives neither. Not validated.
    pub fn duration_s(&self) -> Option<f64> {
        match self {
            Excitation::Sweep(s) => s.duration_s(),
            Excitation::Dwell(d) => Some(d.duration_s),
            Excitation::Move(m) => Some(m.move_s + m.hold_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(json: &str) -> Result<Excitation, serde_json::Error> {
        serde_json::from_str(json)
    }

    fn field_of(json: &str) -> String {
        match parse(json).unwrap().validate("excitation", 1000.0) {
            Err(SimError::Invalid { field, .. }) => field,
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    const SEED_001: &str = r#"{"type": "sweep", "dofs": {"z": 1.0}, "law": "linear",
        "start_hz": 0.0, "end_hz": 18.0, "duration_s": 90.0,
        "amplitude": {"displacement": 0.001}}"#;

    #[test]
    fn seed_001_sweep_parses_and_validates() {
        let e = parse(SEED_001).unwrap();
        let v = e.validate("excitation", 1000.0).unwrap();
        assert_eq!(v.duration_s(), 90.0);
        assert_eq!(e.duration_s(), Some(90.0));
        let Excitation::Sweep(s) = &e else { panic!("not a sweep") };
        assert_eq!((s.fade_in_s, s.fade_out_s, s.pivot_m), (1.0, 1.0, [0.0; 3]));
        // Round trip through JSON.
        let back: Excitation = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
        assert_eq!(back, e);
    }

    #[test]
    fn full_format_parses() {
        let sweep = r#"{"type": "sweep", "dofs": {"z": 1.0, "roll": 0.5}, "law": "logarithmic",
            "start_hz": 2.0, "end_hz": 1.0, "rate_oct_per_min": 1.0,
            "amplitude": {"acceleration": 5.0, "max_displacement": 0.002},
            "fade_in_s": 2.0, "fade_out_s": 0.0, "pivot_m": [0.0, 0.0, 0.1]}"#;
        let v = parse(sweep).unwrap().validate("excitation", 1000.0).unwrap();
        assert!((v.duration_s() - 60.0).abs() < 1e-12);
        let dwell = r#"{"type": "dwell", "dofs": {"x": 1.0}, "freq_hz": 11.0, "duration_s": 5.0,
            "amplitude": {"displacement": 0.0005}}"#;
        assert_eq!(parse(dwell).unwrap().validate("e", 1000.0).unwrap().duration_s(), 5.0);
        let mv = r#"{"type": "move", "target": {"x": 0.0001, "y": 0.0001, "z": 0.0001,
            "roll": 0.00061, "pitch": 0.00061, "yaw": 0.00061}, "move_s": 1.0, "hold_s": 1.0}"#;
        assert_eq!(parse(mv).unwrap().validate("e", 1000.0).unwrap().duration_s(), 2.0);
        let linear_rate = r#"{"type": "sweep", "dofs": {"z": 1.0}, "law": "linear",
            "start_hz": 0.0, "end_hz": 18.0, "rate_hz_per_s": 0.2,
            "amplitude": {"displacement": 0.001}}"#;
        let v = parse(linear_rate).unwrap().validate("e", 1000.0).unwrap();
        assert!((v.duration_s() - 90.0).abs() < 1e-9);
    }

    #[test]
    fn unknown_fields_are_rejected() {
        let e = parse(&SEED_001.replace("\"law\"", "\"lawx\": 1, \"law\"")).unwrap_err();
        assert!(e.to_string().contains("lawx"), "{e}");
        let e = parse(&SEED_001.replace("{\"z\": 1.0}", "{\"q\": 1.0}")).unwrap_err();
        assert!(e.to_string().contains('q'), "{e}");
        let e = parse(&SEED_001.replace("\"displacement\"", "\"disp\"")).unwrap_err();
        assert!(e.to_string().contains("disp"), "{e}");
        // A dwell-only field in a sweep.
        let e = parse(&SEED_001.replace("\"law\"", "\"freq_hz\": 1, \"law\"")).unwrap_err();
        assert!(e.to_string().contains("freq_hz"), "{e}");
    }

    #[test]
    fn missing_or_double_duration_names_the_field() {
        assert_eq!(field_of(&SEED_001.replace("\"duration_s\": 90.0,", "")), "excitation.duration_s");
        assert_eq!(field_of(&SEED_001.replace("\"duration_s\"", "\"rate_hz_per_s\": 0.2, \"duration_s\"")), "excitation.rate_hz_per_s");
        assert_eq!(field_of(&SEED_001.replace("\"duration_s\"", "\"rate_oct_per_min\": 1, \"duration_s\"")), "excitation.rate_oct_per_min");
    }

    #[test]
    fn bad_values_name_the_field() {
        assert_eq!(field_of(&SEED_001.replace("18.0", "500.0")), "excitation.end_hz");
        assert!(parse(&SEED_001.replace("18.0", "499.9")).unwrap().validate("excitation", 1000.0).is_ok());
        assert_eq!(field_of(&SEED_001.replace("0.001}", "-0.001}")), "excitation.amplitude.displacement");
        assert_eq!(field_of(&SEED_001.replace("\"linear\"", "\"logarithmic\"")), "excitation.start_hz");
        assert_eq!(field_of(&SEED_001.replace("{\"z\": 1.0}", "{\"z\": 0.0}")), "excitation.dofs");
        assert_eq!(field_of(&SEED_001.replace("\"duration_s\": 90.0", "\"duration_s\": 1.5")), "excitation.fade_out_s");
        assert_eq!(field_of(&SEED_001.replace("\"duration_s\": 90.0", "\"duration_s\": -1.0")), "excitation.duration_s");
        assert_eq!(
            field_of(&SEED_001.replace("{\"displacement\": 0.001}", "{\"acceleration\": 5.0}")),
            "excitation.amplitude.max_displacement"
        );
        assert_eq!(
            field_of(
                r#"{"type": "dwell", "dofs": {"x": 1.0}, "freq_hz": 0.0, "duration_s": 5.0,
                "amplitude": {"displacement": 0.0005}}"#
            ),
            "excitation.freq_hz"
        );
        assert_eq!(field_of(r#"{"type": "move", "target": {"x": 0.1}, "move_s": 0.0}"#), "excitation.move_s");
        let e = parse(SEED_001).unwrap().validate("excitation", 0.0).unwrap_err();
        assert!(matches!(e, SimError::Invalid { field, .. } if field == "sample_rate_hz"));
    }
}
