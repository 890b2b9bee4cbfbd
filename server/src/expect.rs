//! The `expect` part of a regression case file, and checking a verdict against it.
//!
//! ```json
//! "expect": {
//!   "verdict": "loose_part",
//!   "warnings": ["single_baseline"],
//!   "findings": [{"frequency_hz": 11.0, "tolerance_rel": 0.005,
//!                 "damping_ratio": 0.02, "damping_tolerance_rel": 0.15,
//!                 "region": "offset", "offset_m": 0.15, "offset_tolerance_m": 0.02,
//!                 "azimuth_deg": 0.0, "azimuth_tolerance_deg": 5.0,
//!                 "kind": "new", "dofs": ["z", "pitch"], "legs": [1, 2], "legs_exact": false,
//!                 "onset_s": 45.0, "onset_tolerance_s": 2.0, "nonlinear": false,
//!                 "mass_kg": 0.5, "mass_tolerance_rel": 0.05, "warnings": [],
//!                 "unchecked": {"legs": "why this output is not checked"},
//!                 "known_failing": {"offset_m": "why today's detector gets it wrong"}}]
//! }
//! ```
//! Every expected finding must be matched by a distinct reported finding within its
//! tolerances; a `pass` expects no findings. Reported findings beyond the expected ones are
//! tolerated only with `"exact": false` (default `true`).
//!
//! Each field is checked only when given. `onset_s: null` expects no onset. `dofs` and `legs`
//! must all be among the reported ones (and be all of them with `dofs_exact` / `legs_exact`).
//! `warnings` is the exact set of *named* warnings ([`WarningName`]) the finding (or, under
//! `expect`, the verdict) carries; warnings no name covers are not compared.
//!
//! Every tolerance has an upper bound ([`BOUNDS`]). A case asking for more must say why in
//! its `description`, naming the field (e.g. `tolerance_rel`); otherwise the case is refused.
//!
//! `unchecked` names outputs a case deliberately does not check, each with the reason (for a
//! named warning: `warnings.NAME`). `known_failing` names fields that *are* given with their
//! physically right value but that today's detector gets wrong: they do not take part in
//! matching and do not fail the case; the regression table lists each as `known:` (or as
//! `now passes:` once the detector gets it right, so the entry can go). The catalog's own test
//! (`catalog_checks_every_output`) requires each of its findings to check, or give a reason
//! for not checking, every output in [`OUTPUTS`]. `known_failing_seeds` (`{"<seed>": "why"}`)
//! does the same for a whole seed: a false finding the detector makes on that noise draw.

use std::collections::BTreeMap;

use hexbench_analysis::{Finding, FindingKind, Verdict, VerdictKind};
use serde::{Deserialize, Deserializer, Serialize};

/// Default relative tolerance on frequency: a few times the catalog's worst linear
/// centre-part error on three seeds (README, Catalog).
pub const DEFAULT_TOLERANCE_REL: f64 = 0.005;
/// Default relative tolerance on the damping ratio.
pub const DEFAULT_DAMPING_TOLERANCE_REL: f64 = 0.15;
/// Default tolerance on the offset from the platform centre, in m.
pub const DEFAULT_OFFSET_TOLERANCE_M: f64 = 0.02;
/// Default tolerance on the azimuth, in degrees.
pub const DEFAULT_AZIMUTH_TOLERANCE_DEG: f64 = 5.0;
/// Default tolerance on the onset, in s.
pub const DEFAULT_ONSET_TOLERANCE_S: f64 = 2.0;
/// Default relative tolerance on the mass.
pub const DEFAULT_MASS_TOLERANCE_REL: f64 = 0.05;

/// The upper bound of each tolerance: `(field, bound)`. Above it the case's description must
/// name the field (say why).
pub const BOUNDS: [(&str, f64); 6] = [
    ("tolerance_rel", 0.10),
    ("damping_tolerance_rel", 0.5),
    ("offset_tolerance_m", 0.05),
    ("azimuth_tolerance_deg", 30.0),
    ("onset_tolerance_s", 10.0),
    ("mass_tolerance_rel", 0.25),
];

/// The outputs of a finding a catalog case must check or say why not (`unchecked` /
/// `known_failing` keys). `location` stands for `region`, `offset_m` and `azimuth_deg`
/// together when the location as a whole is not checked.
pub const OUTPUTS: [&str; 12] = [
    "frequency_hz",
    "damping_ratio",
    "region",
    "offset_m",
    "azimuth_deg",
    "kind",
    "dofs",
    "legs",
    "onset_s",
    "nonlinear",
    "mass_kg",
    "warnings",
];

fn default_tol() -> f64 {
    DEFAULT_TOLERANCE_REL
}
fn default_damping_tol() -> f64 {
    DEFAULT_DAMPING_TOLERANCE_REL
}
fn default_offset_tol() -> f64 {
    DEFAULT_OFFSET_TOLERANCE_M
}
fn default_az_tol() -> f64 {
    DEFAULT_AZIMUTH_TOLERANCE_DEG
}
fn default_onset_tol() -> f64 {
    DEFAULT_ONSET_TOLERANCE_S
}
fn default_mass_tol() -> f64 {
    DEFAULT_MASS_TOLERANCE_REL
}
fn default_true() -> bool {
    true
}
/// A field that is absent (`None`), `null` (`Some(None)`) or a value.
fn present<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<Option<T>>, D::Error> {
    Option::<T>::deserialize(d).map(Some)
}

/// The region a case expects. `unknown`: the detector says it cannot place the part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpectedRegion {
    /// Near the centre.
    Centre,
    /// Off centre.
    Offset,
    /// Not placed.
    Unknown,
}

/// The kind of finding a case expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpectedKind {
    /// A resonance the baseline lacks.
    New,
    /// A baseline resonance that moved.
    Shifted,
    /// A baseline resonance the run lacks.
    Vanished,
}

/// A named warning: the start of the detector's text it stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarningName {
    /// "sweep too fast at ...": the sweep crosses the half-power band faster than the build-up.
    SweepTooFast,
    /// "near the top of the analysed band".
    BandTop,
    /// "near the bottom of the analysed band".
    BandBottom,
    /// "half-power damping ... differs from fitted ...".
    DampingMismatch,
    /// "the linear resonance model does not fit".
    NonlinearMisfit,
    /// (verdict) "single baseline: noise estimated from the ratio itself".
    SingleBaseline,
    /// (verdict) "the bench lost control ...".
    ControlLoss,
}

impl WarningName {
    /// Every name.
    pub const ALL: [WarningName; 7] = [
        WarningName::SweepTooFast,
        WarningName::BandTop,
        WarningName::BandBottom,
        WarningName::DampingMismatch,
        WarningName::NonlinearMisfit,
        WarningName::SingleBaseline,
        WarningName::ControlLoss,
    ];
    /// The text a warning of this name starts with.
    pub fn prefix(self) -> &'static str {
        match self {
            WarningName::SweepTooFast => "sweep too fast",
            WarningName::BandTop => "near the top of the analysed band",
            WarningName::BandBottom => "near the bottom of the analysed band",
            WarningName::DampingMismatch => "half-power damping",
            WarningName::NonlinearMisfit => "the linear resonance model does not fit",
            WarningName::SingleBaseline => "single baseline",
            WarningName::ControlLoss => "the bench lost control",
        }
    }
    /// The name as written in a case (`sweep_too_fast`).
    pub fn name(self) -> String {
        serde_json::to_value(self).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
    }
    /// The named warnings among `texts`, sorted.
    pub fn of(texts: &[String]) -> Vec<WarningName> {
        Self::ALL.into_iter().filter(|n| texts.iter().any(|t| t.starts_with(n.prefix()))).collect()
    }
}

/// Compares the named warnings of `texts` with `want` (ignoring the names in `skip`).
fn warnings_mismatch(texts: &[String], want: &[WarningName], skip: &dyn Fn(WarningName) -> bool) -> Option<String> {
    let got: Vec<WarningName> = WarningName::of(texts).into_iter().filter(|n| !skip(*n)).collect();
    let mut want: Vec<WarningName> = want.iter().copied().filter(|n| !skip(*n)).collect();
    want.sort();
    want.dedup();
    if got == want {
        return None;
    }
    let names =
        |v: &[WarningName]| if v.is_empty() { "none".to_string() } else { v.iter().map(|n| n.name()).collect::<Vec<_>>().join(", ") };
    Some(format!("warnings [{}], expected [{}]", names(&got), names(&want)))
}

/// One expected finding.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectedFinding {
    /// The part's natural frequency, in Hz.
    pub frequency_hz: f64,
    /// Relative tolerance on the frequency (default: [`DEFAULT_TOLERANCE_REL`]).
    #[serde(default = "default_tol")]
    pub tolerance_rel: f64,
    /// The part's damping ratio (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping_ratio: Option<f64>,
    /// Relative tolerance on the damping ratio (default: [`DEFAULT_DAMPING_TOLERANCE_REL`]).
    #[serde(default = "default_damping_tol")]
    pub damping_tolerance_rel: f64,
    /// `centre`, `offset` or `unknown` (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<ExpectedRegion>,
    /// Distance of the part from the platform centre, in m (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_m: Option<f64>,
    /// Tolerance on the offset, in m (default: [`DEFAULT_OFFSET_TOLERANCE_M`]).
    #[serde(default = "default_offset_tol")]
    pub offset_tolerance_m: f64,
    /// Direction of the offset, in degrees (0 = +x, 90 = +y) (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub azimuth_deg: Option<f64>,
    /// Tolerance on the direction, in degrees (default: [`DEFAULT_AZIMUTH_TOLERANCE_DEG`]).
    #[serde(default = "default_az_tol")]
    pub azimuth_tolerance_deg: f64,
    /// `new`, `shifted` or `vanished` (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<ExpectedKind>,
    /// DOFs that must be among the reported ones (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dofs: Option<Vec<String>>,
    /// Whether `dofs` must be all the reported DOFs (default: `false`).
    #[serde(default)]
    pub dofs_exact: bool,
    /// Legs (1-6) that must be among the reported ones (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub legs: Option<Vec<u8>>,
    /// Whether `legs` must be all the reported legs (default: `false`).
    #[serde(default)]
    pub legs_exact: bool,
    /// Time the part works loose, in s; `null`: no onset may be reported (default: not checked).
    #[serde(default, deserialize_with = "present", skip_serializing_if = "Option::is_none")]
    pub onset_s: Option<Option<f64>>,
    /// Tolerance on the onset, in s (default: [`DEFAULT_ONSET_TOLERANCE_S`]).
    #[serde(default = "default_onset_tol")]
    pub onset_tolerance_s: f64,
    /// Whether the finding must (or must not) be flagged non-linear (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nonlinear: Option<bool>,
    /// The part's mass, in kg (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_kg: Option<f64>,
    /// Relative tolerance on the mass (default: [`DEFAULT_MASS_TOLERANCE_REL`]).
    #[serde(default = "default_mass_tol")]
    pub mass_tolerance_rel: f64,
    /// The exact set of named warnings the finding carries (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warnings: Option<Vec<WarningName>>,
    /// Its confirmation measurement (default: not checked; not one of [`OUTPUTS`]: whether a
    /// finding is measured again is the job's `confirm`, not the physics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confirmation: Option<ExpectedConfirmation>,
    /// Outputs deliberately not checked, each with the reason.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub unchecked: BTreeMap<String, String>,
    /// Fields given with their physically right value that today's detector gets wrong, each
    /// with the reason: reported, not failing.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub known_failing: BTreeMap<String, String>,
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
    /// The exact set of named warnings of the verdict (default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub warnings: Option<Vec<WarningName>>,
    /// For a positioning job (a `move`): whether the steady-state errors must be within the
    /// tolerance (+-0.01 mm, +-30 arcsec).
    #[serde(default)]
    pub positioning: Option<PositioningExpectation>,
    /// Seeds (as decimal strings) on which today's detector is known to fail this case, each
    /// with the reason: their failures are reported as `known:` notes, not failures.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub known_failing_seeds: BTreeMap<String, String>,
    /// How many findings a confirmation measurement did not find again (the verdict's
    /// `unconfirmed`; default: not checked).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unconfirmed: Option<usize>,
}

/// What a case expects of a finding's confirmation measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpectedConfirmation {
    /// Measured, and found again.
    Confirmed,
    /// Not measured (`confirm: off`, or a certain finding under `auto`).
    None,
    /// Asked for, but the bench could not run it: the finding stands with a warning.
    NotMeasured,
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

fn kind_name(k: &FindingKind) -> &'static str {
    match k {
        FindingKind::New => "new",
        FindingKind::Shifted { .. } => "shifted",
        FindingKind::Vanished => "vanished",
    }
}

/// `want` among `got` (all of `got` with `exact`); the text of the difference otherwise.
fn set_mismatch<T: PartialEq + std::fmt::Debug>(what: &str, got: &[T], want: &[T], exact: bool) -> Option<String> {
    let missing = want.iter().any(|w| !got.contains(w));
    let extra = exact && got.iter().any(|g| !want.contains(g));
    (missing || extra).then(|| format!("{what} {got:?}, expected {}{want:?}", if exact { "" } else { "at least " }))
}

impl ExpectedFinding {
    /// Whether the field `key` is given.
    fn given(&self, key: &str) -> bool {
        match key {
            "frequency_hz" => true,
            "damping_ratio" => self.damping_ratio.is_some(),
            "region" => self.region.is_some(),
            "offset_m" => self.offset_m.is_some(),
            "azimuth_deg" => self.azimuth_deg.is_some(),
            "kind" => self.kind.is_some(),
            "dofs" => self.dofs.is_some(),
            "legs" => self.legs.is_some(),
            "onset_s" => self.onset_s.is_some(),
            "nonlinear" => self.nonlinear.is_some(),
            "mass_kg" => self.mass_kg.is_some(),
            "warnings" => self.warnings.is_some(),
            _ => false,
        }
    }

    /// Why `f` does not match this expectation's field `key`, or `None` when it does (or the
    /// field is not given).
    fn field_mismatch(&self, key: &str, f: &Finding) -> Option<String> {
        match key {
            "frequency_hz" => {
                let rel = (f.frequency_hz - self.frequency_hz).abs() / self.frequency_hz;
                (rel > self.tolerance_rel)
                    .then(|| format!("{:.3} Hz is {:.2} % off {:.3} Hz", f.frequency_hz, rel * 100.0, self.frequency_hz))
            }
            "damping_ratio" => self.damping_ratio.and_then(|z| {
                let rel = (f.damping_ratio - z).abs() / z;
                (rel > self.damping_tolerance_rel).then(|| format!("damping {:.4} is {:.0} % off {z}", f.damping_ratio, rel * 100.0))
            }),
            "region" => self.region.and_then(|r| {
                let got = serde_json::to_value(f.location.region).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
                let want = serde_json::to_value(r).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
                (got != want).then(|| format!("region {got}, expected {want}"))
            }),
            "offset_m" => self.offset_m.and_then(|o| match f.location.offset_m {
                Some(got) if (got - o).abs() <= self.offset_tolerance_m => None,
                Some(got) => Some(format!("offset {got:.3} m, expected {o} +- {} m", self.offset_tolerance_m)),
                None => Some(format!("no offset reported, expected {o} m")),
            }),
            "azimuth_deg" => self.azimuth_deg.and_then(|az| {
                (angle_diff_deg(f.location.azimuth_deg, az) > self.azimuth_tolerance_deg)
                    .then(|| format!("azimuth {:.1} deg, expected {az} +- {} deg", f.location.azimuth_deg, self.azimuth_tolerance_deg))
            }),
            "kind" => self.kind.and_then(|k| {
                let want = serde_json::to_value(k).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
                (kind_name(&f.kind) != want).then(|| format!("kind {}, expected {want}", kind_name(&f.kind)))
            }),
            "dofs" => self.dofs.as_ref().and_then(|d| set_mismatch("dofs", &f.dofs, d, self.dofs_exact)),
            "legs" => self.legs.as_ref().and_then(|l| set_mismatch("legs", &f.legs, l, self.legs_exact)),
            "onset_s" => match (self.onset_s, f.onset_s) {
                (None, _) | (Some(None), None) => None,
                (Some(Some(t)), Some(o)) if (o - t).abs() <= self.onset_tolerance_s => None,
                (Some(None), Some(o)) => Some(format!("onset {o:.2} s, expected none")),
                (Some(Some(t)), other) => Some(format!("onset {other:?} s, expected {t} +- {} s", self.onset_tolerance_s)),
            },
            "nonlinear" => self.nonlinear.and_then(|n| (n != f.nonlinear).then(|| format!("nonlinear = {}, expected {n}", f.nonlinear))),
            "mass_kg" => self.mass_kg.and_then(|m| match f.mass_kg {
                Some(got) if (got - m).abs() <= self.mass_tolerance_rel * m => None,
                Some(got) => Some(format!("mass {got:.3} kg is {:.1} % off {m} kg", (got - m).abs() / m * 100.0)),
                None => Some(format!("no mass estimate, expected {m} kg")),
            }),
            "warnings" => self.warnings.as_ref().and_then(|w| {
                let skip = |n: WarningName| self.unchecked.contains_key(&format!("warnings.{}", n.name()));
                warnings_mismatch(&f.warnings, w, &skip)
            }),
            "confirmation" => self.confirmation.and_then(|want| {
                let got = match &f.confirmation {
                    None => "none",
                    Some(c) if !c.measured => "not_measured",
                    Some(c) if c.confirmed => "confirmed",
                    Some(_) => "unconfirmed",
                };
                let want_name = serde_json::to_value(want).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default();
                (got != want_name).then(|| format!("confirmation {got}, expected {want_name}"))
            }),
            _ => None,
        }
    }

    /// Why a reported finding does not match, or `None` when it does. Fields in
    /// `known_failing` take no part.
    pub fn mismatch(&self, f: &Finding) -> Option<String> {
        let why: Vec<String> = OUTPUTS
            .iter()
            .chain(&["confirmation"])
            .filter(|k| !self.known_failing.contains_key(**k))
            .filter_map(|k| self.field_mismatch(k, f))
            .collect();
        if why.is_empty() { None } else { Some(why.join(", ")) }
    }

    /// For a matched finding: each `known_failing` field as `known: ...` (still wrong) or
    /// `now passes: ...` (the entry can go).
    pub fn known_notes(&self, f: &Finding) -> Vec<String> {
        self.known_failing
            .iter()
            .map(|(k, why)| match self.field_mismatch(k, f) {
                Some(m) => format!("known: {} Hz {k}: {m} ({why})", self.frequency_hz),
                None => format!("now passes: {} Hz {k} (drop it from known_failing)", self.frequency_hz),
            })
            .collect()
    }
}

const DOF_NAMES: [&str; 6] = ["x", "y", "z", "roll", "pitch", "yaw"];

impl Expectation {
    /// The first value out of its range, as `(field path under expect, reason)`: frequencies,
    /// masses and damping ratios must be positive, tolerances not negative (all finite) and
    /// within [`BOUNDS`] unless `description` names the field; `unchecked` and
    /// `known_failing` name outputs (with a reason), legs are 1-6 and DOFs are DOF names.
    pub fn invalid_field(&self, description: &str) -> Option<(String, String)> {
        for (seed, why) in &self.known_failing_seeds {
            let at = format!("known_failing_seeds.{seed}");
            if seed.parse::<u64>().is_err() {
                return Some((at, "not a seed (a decimal integer >= 0)".into()));
            }
            if why.trim().is_empty() {
                return Some((at, "needs the reason the detector fails on it".into()));
            }
        }
        for (i, f) in self.findings.iter().enumerate() {
            let field = |name: &str| format!("findings[{i}].{name}");
            let positive = [("frequency_hz", Some(f.frequency_hz)), ("mass_kg", f.mass_kg), ("damping_ratio", f.damping_ratio)];
            for (name, v) in positive {
                if let Some(v) = v
                    && !(v.is_finite() && v > 0.0)
                {
                    return Some((field(name), format!("must be positive, got {v}")));
                }
            }
            let non_negative = [("offset_m", f.offset_m), ("onset_s", f.onset_s.flatten())];
            for (name, v) in non_negative {
                if let Some(v) = v
                    && !(v.is_finite() && v >= 0.0)
                {
                    return Some((field(name), format!("must be >= 0, got {v}")));
                }
            }
            if let Some(az) = f.azimuth_deg
                && !az.is_finite()
            {
                return Some((field("azimuth_deg"), format!("must be finite, got {az}")));
            }
            let tolerances = [
                ("tolerance_rel", f.tolerance_rel),
                ("damping_tolerance_rel", f.damping_tolerance_rel),
                ("offset_tolerance_m", f.offset_tolerance_m),
                ("azimuth_tolerance_deg", f.azimuth_tolerance_deg),
                ("onset_tolerance_s", f.onset_tolerance_s),
                ("mass_tolerance_rel", f.mass_tolerance_rel),
            ];
            for (name, v) in tolerances {
                if !(v.is_finite() && v >= 0.0) {
                    return Some((field(name), format!("must be a tolerance >= 0, got {v}")));
                }
                let bound = BOUNDS.iter().find(|(n, _)| *n == name).map_or(f64::INFINITY, |(_, b)| *b);
                if v > bound && !description.contains(name) {
                    return Some((
                        field(name),
                        format!(
                            "{v} is above the bound {bound}; a wider tolerance must be explained in the case's description, naming `{name}`"
                        ),
                    ));
                }
            }
            if let Some(d) = f.dofs.as_ref().and_then(|d| d.iter().find(|d| !DOF_NAMES.contains(&d.as_str()))) {
                return Some((field("dofs"), format!("unknown DOF `{d}` (expected one of {})", DOF_NAMES.join(", "))));
            }
            if let Some(l) = f.legs.as_ref().and_then(|l| l.iter().find(|l| !(1..=6).contains(*l))) {
                return Some((field("legs"), format!("legs are 1-6, got {l}")));
            }
            for (key, why) in &f.unchecked {
                let at = field(&format!("unchecked.{key}"));
                let named_warning = key.strip_prefix("warnings.").is_some_and(|n| WarningName::ALL.iter().any(|w| w.name() == n));
                if !(OUTPUTS.contains(&key.as_str()) || key == "location" || named_warning) {
                    return Some((at, format!("not an output (expected one of {}, location, warnings.NAME)", OUTPUTS.join(", "))));
                }
                if key == "frequency_hz"
                    || f.given(key)
                    || (key == "location" && ["region", "offset_m", "azimuth_deg"].iter().any(|k| f.given(k)))
                {
                    return Some((at, "the field is also given: check it or leave it unchecked, not both".into()));
                }
                if why.trim().is_empty() {
                    return Some((at, "needs the reason it is not checked".into()));
                }
            }
            for (key, why) in &f.known_failing {
                let at = field(&format!("known_failing.{key}"));
                if key == "frequency_hz" || !OUTPUTS.contains(&key.as_str()) {
                    return Some((
                        at,
                        format!("not a checkable output other than frequency_hz (expected one of {})", OUTPUTS[1..].join(", ")),
                    ));
                }
                if !f.given(key) {
                    return Some((at, format!("give `{key}` its physically right value too")));
                }
                if why.trim().is_empty() {
                    return Some((at, "needs the reason the detector gets it wrong".into()));
                }
            }
        }
        None
    }

    /// For each expected finding, the index of the reported finding it matches (each reported
    /// one matched at most once, in the expected findings' order).
    fn matches(&self, v: &Verdict) -> Vec<Option<usize>> {
        let mut used = vec![false; v.findings.len()];
        self.findings
            .iter()
            .map(|e| {
                let hit = v.findings.iter().enumerate().position(|(i, f)| !used[i] && e.mismatch(f).is_none());
                if let Some(i) = hit {
                    used[i] = true;
                }
                hit
            })
            .collect()
    }

    /// Checks a verdict; `Err` lists every reason it fails.
    pub fn check(&self, v: &Verdict) -> Result<(), Vec<String>> {
        let mut why = Vec::new();
        if v.verdict != self.verdict {
            why.push(format!("verdict {:?}, expected {:?}", v.verdict, self.verdict));
        }
        if let Some(w) = &self.warnings
            && let Some(m) = warnings_mismatch(&v.warnings, w, &|_| false)
        {
            why.push(format!("verdict {m}"));
        }
        let hits = self.matches(v);
        for (e, hit) in self.findings.iter().zip(&hits) {
            if hit.is_none() {
                let near = v.findings.iter().map(|f| e.mismatch(f).unwrap_or_default()).collect::<Vec<_>>().join("; ");
                why.push(format!(
                    "no finding matches {} Hz ({})",
                    e.frequency_hz,
                    if near.is_empty() { "no findings".into() } else { near }
                ));
            }
        }
        if self.exact {
            for (i, f) in v.findings.iter().enumerate() {
                if !hits.contains(&Some(i)) {
                    why.push(format!("unexpected finding at {:.3} Hz", f.frequency_hz));
                }
            }
        }
        if let Some(n) = self.unconfirmed
            && v.unconfirmed.len() != n
        {
            let hz: Vec<String> = v.unconfirmed.iter().map(|f| format!("{:.3} Hz", f.frequency_hz)).collect();
            why.push(format!("{} unconfirmed finding(s) [{}], expected {n}", v.unconfirmed.len(), hz.join(", ")));
        }
        if why.is_empty() { Ok(()) } else { Err(why) }
    }

    /// The `known_failing` notes of the matched findings ([`ExpectedFinding::known_notes`]).
    pub fn notes(&self, v: &Verdict) -> Vec<String> {
        self.findings.iter().zip(self.matches(v)).filter_map(|(e, hit)| hit.map(|i| e.known_notes(&v.findings[i]))).flatten().collect()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use hexbench_analysis::{Location, Region};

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
            confirmation: None,
        }
    }

    fn verdict(f: Finding) -> Verdict {
        Verdict { verdict: VerdictKind::LoosePart, confidence: 1.0, findings: vec![f], unconfirmed: vec![], warnings: vec![] }
    }

    fn expect(finding: &str) -> Expectation {
        serde_json::from_str(&format!(r#"{{"verdict": "loose_part", "findings": [{{"frequency_hz": 11.0, {finding}}}]}}"#)).unwrap()
    }

    fn why(e: &Expectation, f: Finding) -> String {
        e.check(&verdict(f)).err().map(|w| w.join("; ")).unwrap_or_default()
    }

    /// A finding's confirmation and the verdict's unconfirmed count are checked when given.
    #[test]
    fn confirmation_expectations() {
        use hexbench_analysis::detect::confirm::{ConfirmMethod, Confirmation};
        let c = |measured, confirmed| Confirmation {
            method: ConfirmMethod::Sweep,
            confirmed,
            measured,
            reasons: vec![],
            sweep_hz: [9.0, 13.0],
            duration_s: 30.0,
            frequency_hz: None,
            damping_ratio: None,
            mass_kg: None,
            snr: None,
            note: None,
        };
        let with = |conf| Finding { frequency_hz: 11.0, confirmation: conf, ..finding() };
        let e = expect(r#""confirmation": "confirmed""#);
        assert_eq!(why(&e, with(Some(c(true, true)))), "");
        assert!(why(&e, with(None)).contains("confirmation none, expected confirmed"), "{}", why(&e, with(None)));
        assert!(why(&e, with(Some(c(false, false)))).contains("confirmation not_measured"));
        assert_eq!(why(&expect(r#""confirmation": "none""#), with(None)), "");
        assert_eq!(why(&expect(r#""confirmation": "not_measured""#), with(Some(c(false, false)))), "");
        // Not given: not checked.
        assert_eq!(why(&expect(r#""tolerance_rel": 0.01"#), with(Some(c(true, true)))), "");
        let pass: Expectation = serde_json::from_str(r#"{"verdict": "pass", "unconfirmed": 1}"#).unwrap();
        let mut v = Verdict { verdict: VerdictKind::Pass, confidence: 0.7, findings: vec![], unconfirmed: vec![], warnings: vec![] };
        assert_eq!(pass.check(&v).unwrap_err(), vec!["0 unconfirmed finding(s) [], expected 1"]);
        v.unconfirmed.push(with(Some(c(true, false))));
        assert!(pass.check(&v).is_ok());
        assert!(
            serde_json::from_str::<Expectation>(r#"{"verdict": "pass", "findings": [{"frequency_hz": 1.0, "confirmation": "maybe"}]}"#)
                .is_err()
        );
    }

    /// The mass is checked only when the case gives one, within its relative tolerance.
    #[test]
    fn mass_expectation() {
        let e = expect(r#""mass_kg": 0.5"#);
        assert_eq!(e.findings[0].mass_tolerance_rel, DEFAULT_MASS_TOLERANCE_REL);
        let with = |mass_kg| Finding { mass_kg, ..finding() };
        assert!(e.check(&verdict(with(Some(0.52)))).is_ok());
        assert!(e.check(&verdict(with(Some(0.48)))).is_ok());
        assert!(why(&e, with(Some(0.6))).contains("mass 0.600 kg is 20.0 % off 0.5 kg"));
        assert!(why(&e, with(None)).contains("no mass estimate, expected 0.5 kg"));
        let unchecked: Expectation = serde_json::from_str(r#"{"verdict": "loose_part", "findings": [{"frequency_hz": 11.0}]}"#).unwrap();
        assert!(unchecked.check(&verdict(with(None))).is_ok());
        assert!(expect(r#""mass_kg": 0.5, "mass_tolerance_rel": 0.02"#).check(&verdict(with(Some(0.52)))).is_err());
    }

    /// Frequency: the default tolerance is 0.5 %.
    #[test]
    fn frequency_default_tolerance() {
        let e = expect(r#""damping_ratio": 0.02"#);
        assert!(e.check(&verdict(Finding { frequency_hz: 11.05, ..finding() })).is_ok());
        assert!(why(&e, Finding { frequency_hz: 11.06, ..finding() }).contains("11.060 Hz is 0.55 % off 11.000 Hz"));
    }

    /// Damping, offset, azimuth, region (with `unknown`), kind, DOFs, legs and the
    /// non-linear flag each fail a finding that differs, naming what differs.
    #[test]
    fn every_output_is_checked() {
        let loc = |region, azimuth_deg, offset_m| Location {
            region,
            azimuth_deg,
            azimuth_std_err_deg: None,
            offset_m,
            offset_std_err_m: None,
            reason: None,
        };
        let cases: Vec<(&str, Finding, &str)> = vec![
            (r#""damping_ratio": 0.02"#, Finding { damping_ratio: 0.039, ..finding() }, "damping 0.0390 is 95 % off 0.02"),
            (r#""damping_ratio": 0.02, "damping_tolerance_rel": 0.5"#, Finding { damping_ratio: 0.029, ..finding() }, ""),
            (
                r#""offset_m": 0.15"#,
                Finding { location: loc(Region::Offset, 0.0, Some(0.119)), ..finding() },
                "offset 0.119 m, expected 0.15 +- 0.02 m",
            ),
            (r#""offset_m": 0.15"#, Finding { location: loc(Region::Offset, 0.0, Some(0.14)), ..finding() }, ""),
            (r#""offset_m": 0.0"#, Finding { location: loc(Region::Centre, 0.0, None), ..finding() }, "no offset reported"),
            (
                r#""azimuth_deg": 120.0"#,
                Finding { location: loc(Region::Offset, 112.0, Some(0.15)), ..finding() },
                "azimuth 112.0 deg, expected 120 +- 5 deg",
            ),
            (r#""azimuth_deg": 180.0"#, Finding { location: loc(Region::Offset, -178.0, Some(0.15)), ..finding() }, ""),
            (r#""region": "offset""#, finding(), "region centre, expected offset"),
            (r#""region": "unknown""#, finding(), "region centre, expected unknown"),
            (r#""kind": "shifted""#, finding(), "kind new, expected shifted"),
            (r#""kind": "new""#, Finding { kind: FindingKind::Shifted { from_hz: 12.0 }, ..finding() }, "kind shifted, expected new"),
            (r#""dofs": ["z", "pitch"]"#, finding(), r#"dofs ["z"], expected at least ["z", "pitch"]"#),
            (r#""dofs": ["z"], "dofs_exact": true"#, Finding { dofs: vec!["z".into(), "x".into()], ..finding() }, "dofs"),
            (r#""dofs": ["z"]"#, Finding { dofs: vec!["z".into(), "x".into()], ..finding() }, ""),
            (r#""legs": [1, 2, 3, 4, 5, 6]"#, Finding { legs: vec![1, 2, 3], ..finding() }, "legs [1, 2, 3], expected at least"),
            (r#""nonlinear": true"#, finding(), "nonlinear = false, expected true"),
        ];
        for (fields, f, want) in cases {
            let got = why(&expect(fields), f);
            if want.is_empty() {
                assert!(got.is_empty(), "{fields}: {got}");
            } else {
                assert!(got.contains(want), "{fields}: {got}");
            }
        }
    }

    /// `onset_s: 45` expects an onset near 45 s; `onset_s: null` expects none; absent, any.
    #[test]
    fn onset_expectation() {
        let with = |onset_s| Finding { onset_s, ..finding() };
        let at = expect(r#""onset_s": 45.0"#);
        assert!(at.check(&verdict(with(Some(45.4)))).is_ok());
        assert!(why(&at, with(Some(48.0))).contains("expected 45 +- 2 s"));
        assert!(why(&at, with(None)).contains("onset None s"));
        let none = expect(r#""onset_s": null"#);
        assert_eq!(none.findings[0].onset_s, Some(None));
        assert!(none.check(&verdict(with(None))).is_ok());
        assert!(why(&none, with(Some(30.0))).contains("onset 30.00 s, expected none"));
        let any = expect(r#""mass_kg": 0.5"#);
        assert_eq!(any.findings[0].onset_s, None);
        assert!(any.check(&verdict(with(Some(30.0)))).is_ok());
    }

    /// Named warnings: the exact set, on a finding and on the verdict; unnamed texts are not
    /// compared; `unchecked: {"warnings.NAME": ..}` leaves one name out.
    #[test]
    fn warnings_expectation() {
        let fast = "sweep too fast at 3.00 Hz: crosses the half-power band in 0.64 s".to_string();
        let hp = "half-power damping 0.0128 differs from fitted 0.0184 (noisy or distorted peak)".to_string();
        let with = |w: Vec<String>| Finding { warnings: w, ..finding() };
        let e = expect(r#""warnings": ["sweep_too_fast"]"#);
        assert!(e.check(&verdict(with(vec![fast.clone(), "some new warning".into()]))).is_ok());
        assert!(why(&e, with(vec![])).contains("warnings [none], expected [sweep_too_fast]"));
        assert!(
            why(&e, with(vec![fast.clone(), hp.clone()]))
                .contains("warnings [sweep_too_fast, damping_mismatch], expected [sweep_too_fast]")
        );
        let skip = expect(r#""warnings": ["sweep_too_fast"], "unchecked": {"warnings.damping_mismatch": "noise-dependent"}"#);
        assert!(skip.check(&verdict(with(vec![fast.clone(), hp]))).is_ok());
        assert!(skip.check(&verdict(with(vec![fast]))).is_ok());
        let v: Expectation = serde_json::from_str(r#"{"verdict": "pass", "warnings": ["single_baseline"]}"#).unwrap();
        let pass = |warnings: Vec<String>| Verdict {
            verdict: VerdictKind::Pass,
            confidence: 1.0,
            findings: vec![],
            unconfirmed: vec![],
            warnings,
        };
        assert!(v.check(&pass(vec!["single baseline: noise estimated from the ratio itself".into()])).is_ok());
        let w = v.check(&pass(vec![])).unwrap_err().join("; ");
        assert_eq!(w, "verdict warnings [none], expected [single_baseline]");
        assert!(serde_json::from_str::<Expectation>(r#"{"verdict": "pass", "warnings": ["no_such_warning"]}"#).is_err());
    }

    /// A known-failing field takes no part in matching and fails nothing; the notes say
    /// whether it is still wrong.
    #[test]
    fn known_failing_fields_are_reported_not_failed() {
        let e = expect(r#""offset_m": 0.15, "known_failing": {"offset_m": "offsets 20 % short (issue 22)"}"#);
        assert_eq!(e.invalid_field(""), None);
        let at = |o| Finding {
            location: Location {
                region: Region::Offset,
                azimuth_deg: 0.0,
                azimuth_std_err_deg: None,
                offset_m: Some(o),
                offset_std_err_m: None,
                reason: None,
            },
            ..finding()
        };
        let short = verdict(at(0.119));
        assert!(e.check(&short).is_ok());
        assert_eq!(
            e.notes(&short),
            vec!["known: 11 Hz offset_m: offset 0.119 m, expected 0.15 +- 0.02 m (offsets 20 % short (issue 22))".to_string()]
        );
        assert_eq!(e.notes(&verdict(at(0.149))), vec!["now passes: 11 Hz offset_m (drop it from known_failing)".to_string()]);
    }

    /// Out-of-range values name their field.
    #[test]
    fn invalid_fields_are_named() {
        let parse =
            |f: &str| serde_json::from_str::<Expectation>(&format!(r#"{{"verdict": "loose_part", "findings": [{{{f}}}]}}"#)).unwrap();
        let invalid = |f: &str| parse(f).invalid_field("").unwrap();
        assert_eq!(parse(r#""frequency_hz": 11.0, "mass_kg": 0.5"#).invalid_field(""), None);
        let (field, why) = invalid(r#""frequency_hz": 11.0, "mass_kg": -0.5"#);
        assert_eq!((field.as_str(), why.as_str()), ("findings[0].mass_kg", "must be positive, got -0.5"));
        assert_eq!(invalid(r#""frequency_hz": 0.0"#).0, "findings[0].frequency_hz");
        assert_eq!(invalid(r#""frequency_hz": 11.0, "damping_ratio": 0.0"#).0, "findings[0].damping_ratio");
        let (field, why) = invalid(r#""frequency_hz": 11.0, "mass_kg": 0.5, "mass_tolerance_rel": -0.1"#);
        assert_eq!((field.as_str(), why.as_str()), ("findings[0].mass_tolerance_rel", "must be a tolerance >= 0, got -0.1"));
        assert_eq!(invalid(r#""frequency_hz": 11.0, "legs": [0]"#), ("findings[0].legs".into(), "legs are 1-6, got 0".into()));
        assert_eq!(invalid(r#""frequency_hz": 11.0, "dofs": ["q"]"#).0, "findings[0].dofs");
        let (field, why) = invalid(r#""frequency_hz": 11.0, "unchecked": {"colour": "why"}"#);
        assert_eq!(field, "findings[0].unchecked.colour");
        assert!(why.starts_with("not an output"), "{why}");
        assert_eq!(invalid(r#""frequency_hz": 11.0, "unchecked": {"legs": " "}"#).1, "needs the reason it is not checked");
        let (field, _) = invalid(r#""frequency_hz": 11.0, "legs": [1], "unchecked": {"legs": "why"}"#);
        assert_eq!(field, "findings[0].unchecked.legs");
        let (field, why) = invalid(r#""frequency_hz": 11.0, "known_failing": {"offset_m": "why"}"#);
        assert_eq!(
            (field.as_str(), why.as_str()),
            ("findings[0].known_failing.offset_m", "give `offset_m` its physically right value too")
        );
        assert_eq!(
            invalid(r#""frequency_hz": 11.0, "known_failing": {"frequency_hz": "why"}"#).0,
            "findings[0].known_failing.frequency_hz"
        );
        assert_eq!(parse(r#""frequency_hz": 11.0, "unchecked": {"warnings.band_top": "why", "location": "why"}"#).invalid_field(""), None);
        let seeds =
            |k: &str| serde_json::from_str::<Expectation>(&format!(r#"{{"verdict": "pass", "known_failing_seeds": {k}}}"#)).unwrap();
        assert_eq!(seeds(r#"{"12": "why"}"#).invalid_field(""), None);
        assert_eq!(seeds(r#"{"x": "why"}"#).invalid_field("").unwrap().0, "known_failing_seeds.x");
        assert_eq!(seeds(r#"{"12": ""}"#).invalid_field("").unwrap().0, "known_failing_seeds.12");
    }

    /// Every tolerance has an upper bound; above it the description must name the field.
    #[test]
    fn tolerances_above_their_bound_need_a_reason() {
        let e: Expectation =
            serde_json::from_str(r#"{"verdict": "loose_part", "findings": [{"frequency_hz": 11.0, "tolerance_rel": 5.0}]}"#).unwrap();
        let (field, why) = e.invalid_field("An 11 Hz part.").unwrap();
        assert_eq!(field, "findings[0].tolerance_rel");
        assert_eq!(why, "5 is above the bound 0.1; a wider tolerance must be explained in the case's description, naming `tolerance_rel`");
        assert_eq!(e.invalid_field("A rattling part: tolerance_rel 5 because the linear fit is off."), None);
        for (name, bound) in BOUNDS {
            let over = format!(r#"{{"verdict": "loose_part", "findings": [{{"frequency_hz": 11.0, "{name}": {}}}]}}"#, bound * 1.01);
            let at = format!(r#"{{"verdict": "loose_part", "findings": [{{"frequency_hz": 11.0, "{name}": {bound}}}]}}"#);
            let over: Expectation = serde_json::from_str(&over).unwrap();
            let at: Expectation = serde_json::from_str(&at).unwrap();
            assert_eq!(over.invalid_field("").map(|(f, _)| f), Some(format!("findings[0].{name}")));
            assert_eq!(at.invalid_field(""), None, "{name}");
        }
    }
}
