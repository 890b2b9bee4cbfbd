//! The signature library's matching: how well a finding fits a known fault's signature.
//!
//! A signature is a confirmed finding generalised to bands: a frequency band, a damping range,
//! the DOFs and the place on the platform (and optionally the specimen). A finding matches a
//! signature only when its frequency is inside the band; then
//!
//! ```text
//! confidence = s * (0.4 c_f + 0.2 c_d + 0.2 c_dof + 0.2 c_loc)
//! c_f   = 1 - |f - f_c| / (half width)       f_c: the band's centre; 1 at the centre, 0 at an edge
//! c_d   = 1 inside the damping range, else max(0, 1 - |log2(zeta / nearest bound)|)
//!         (0 once the damping is off the range by a factor 2)
//! c_dof = |A ∩ B| / |A ∪ B| of the DOF sets (1 when both are empty)
//! c_loc = 0 for another region; 1 for both centre; for both offset 1 - (azimuth difference) / 90 deg,
//!         at least 0
//! s     = 1 when the signature has no specimen or the run is of that specimen, else 0.85
//! ```
//!
//! and the finding is reported as that fault when `confidence >= MIN_CONFIDENCE` (the best
//! signature wins; ties go to the lower id). A finding that matches nothing is *novel*. The
//! specimen raises confidence rather than being required: the same loose bracket on another
//! specimen of the same design is worth naming.

use serde::{Deserialize, Serialize};

/// Lowest confidence reported as a match (a finding at the band's edge with everything else
/// agreeing scores 0.6; with another region too it scores 0.4 and is novel).
pub const MIN_CONFIDENCE: f64 = 0.5;

/// Relative half width of the default frequency band around a confirmed finding (3 %).
pub const DEFAULT_BAND_REL: f64 = 0.03;

/// Factor of the default damping range around a confirmed finding's damping (divided and
/// multiplied by 2).
pub const DEFAULT_DAMPING_FACTOR: f64 = 2.0;

/// Confidence factor when the signature belongs to another specimen (or the run has none).
pub const OTHER_SPECIMEN_FACTOR: f64 = 0.85;

/// What matching needs of a signature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SignatureKey {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
    /// The specimen it was confirmed on, if any.
    pub specimen_id: Option<i64>,
    /// Frequency band `[lo, hi]`, in Hz.
    pub freq_band_hz: [f64; 2],
    /// Damping range `[lo, hi]`.
    pub damping_range: [f64; 2],
    /// Pose DOFs.
    pub dofs: Vec<String>,
    /// `centre` or `offset`.
    pub region: String,
    /// Direction in degrees.
    pub azimuth_deg: f64,
}

/// What matching needs of a finding.
#[derive(Debug, Clone, PartialEq)]
pub struct FindingKey<'a> {
    /// Frequency in Hz.
    pub frequency_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// Pose DOFs.
    pub dofs: &'a [String],
    /// `centre` or `offset`.
    pub region: &'a str,
    /// Direction in degrees.
    pub azimuth_deg: f64,
    /// The run's specimen.
    pub specimen_id: Option<i64>,
}

/// A match: the signature and the confidence.
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct SignatureMatch {
    /// Signature id (`null` once the signature was deleted; the name stays).
    pub id: Option<i64>,
    /// Signature name when matched.
    pub name: String,
    /// Confidence in [0, 1] (see the module doc).
    pub confidence: f64,
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The confidence that `f` is the fault `s`, or `None` when the frequency is outside the band.
pub fn confidence(s: &SignatureKey, f: &FindingKey<'_>) -> Option<f64> {
    let [lo, hi] = s.freq_band_hz;
    if !(f.frequency_hz >= lo && f.frequency_hz <= hi) {
        return None;
    }
    let half = 0.5 * (hi - lo);
    let c_f = (1.0 - (f.frequency_hz - 0.5 * (lo + hi)).abs() / half).clamp(0.0, 1.0);
    let [dlo, dhi] = s.damping_range;
    let z = f.damping_ratio;
    let c_d = if z >= dlo && z <= dhi {
        1.0
    } else if z > 0.0 {
        let bound = if z < dlo { dlo } else { dhi };
        (1.0 - (z / bound).log2().abs()).max(0.0)
    } else {
        0.0
    };
    let union = s.dofs.iter().chain(f.dofs.iter().filter(|d| !s.dofs.contains(d))).count();
    let inter = s.dofs.iter().filter(|d| f.dofs.contains(d)).count();
    let c_dof = if union == 0 { 1.0 } else { inter as f64 / union as f64 };
    let c_loc = match (s.region.as_str(), f.region) {
        (a, b) if a != b => 0.0,
        ("offset", _) => (1.0 - angle_diff_deg(s.azimuth_deg, f.azimuth_deg) / 90.0).max(0.0),
        _ => 1.0,
    };
    let spec = match s.specimen_id {
        Some(id) if f.specimen_id != Some(id) => OTHER_SPECIMEN_FACTOR,
        _ => 1.0,
    };
    Some(spec * (0.4 * c_f + 0.2 * c_d + 0.2 * c_dof + 0.2 * c_loc))
}

/// The best-matching signature of a finding (confidence at least [`MIN_CONFIDENCE`]).
pub fn best_match(library: &[SignatureKey], f: &FindingKey<'_>) -> Option<SignatureMatch> {
    let mut best: Option<(f64, &SignatureKey)> = None;
    for s in library {
        if let Some(c) = confidence(s, f)
            && c >= MIN_CONFIDENCE
            && best.is_none_or(|(bc, bs)| c > bc || (c == bc && s.id < bs.id))
        {
            best = Some((c, s));
        }
    }
    best.map(|(c, s)| SignatureMatch { id: Some(s.id), name: s.name.clone(), confidence: c })
}

/// Each finding of a verdict matched against the library (`None`: novel), in the verdict's
/// order: done before the run is stored, so the store's transaction only writes.
pub fn match_findings(
    library: &[SignatureKey],
    findings: &[hexbench_analysis::Finding],
    specimen_id: Option<i64>,
) -> Vec<Option<SignatureMatch>> {
    findings
        .iter()
        .map(|f| {
            let region = serde_json::to_value(f.location.region).ok();
            let key = FindingKey {
                frequency_hz: f.frequency_hz,
                damping_ratio: f.damping_ratio,
                dofs: &f.dofs,
                region: region.as_ref().and_then(serde_json::Value::as_str).unwrap_or_default(),
                azimuth_deg: f.location.azimuth_deg,
                specimen_id,
            };
            best_match(library, &key)
        })
        .collect()
}

/// The default frequency band of a confirmed finding: +-3 %.
pub fn default_band(frequency_hz: f64) -> [f64; 2] {
    [frequency_hz * (1.0 - DEFAULT_BAND_REL), frequency_hz * (1.0 + DEFAULT_BAND_REL)]
}

/// The default damping range of a confirmed finding: divided and multiplied by 2, kept
/// inside (0, 1).
pub fn default_damping_range(damping_ratio: f64) -> [f64; 2] {
    let z = damping_ratio.clamp(1e-6, 0.999);
    [z / DEFAULT_DAMPING_FACTOR, (z * DEFAULT_DAMPING_FACTOR).min(0.999)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sig(id: i64, f: f64) -> SignatureKey {
        SignatureKey {
            id,
            name: format!("fault {id}"),
            specimen_id: None,
            freq_band_hz: default_band(f),
            damping_range: default_damping_range(0.02),
            dofs: vec!["z".into()],
            region: "centre".into(),
            azimuth_deg: 0.0,
        }
    }

    fn finding<'a>(f: f64, dofs: &'a [String], region: &'a str) -> FindingKey<'a> {
        FindingKey { frequency_hz: f, damping_ratio: 0.02, dofs, region, azimuth_deg: 0.0, specimen_id: None }
    }

    #[test]
    fn a_finding_at_the_centre_of_the_band_matches_fully() {
        let z = ["z".to_owned()];
        assert_relative_eq!(confidence(&sig(1, 11.0), &finding(11.0, &z, "centre")).unwrap(), 1.0, epsilon = 1e-12);
        // Half-way to the edge: c_f = 0.5.
        assert_relative_eq!(confidence(&sig(1, 11.0), &finding(11.0 * 1.015, &z, "centre")).unwrap(), 0.8, epsilon = 1e-9);
        // Outside the band: no match at all.
        assert_eq!(confidence(&sig(1, 11.0), &finding(11.0 * 1.031, &z, "centre")), None);
    }

    #[test]
    fn damping_dofs_location_and_specimen_lower_the_confidence() {
        let z = ["z".to_owned()];
        let zp = ["z".to_owned(), "pitch".to_owned()];
        let s = sig(1, 11.0);
        let mut f = finding(11.0, &z, "centre");
        f.damping_ratio = 0.08; // range [0.01, 0.04]: a factor 2 off, c_d = 0
        assert_relative_eq!(confidence(&s, &f).unwrap(), 0.8, epsilon = 1e-9);
        f.damping_ratio = 0.02 * 2.0 * 2f64.sqrt(); // off by sqrt 2: c_d = 0.5
        assert_relative_eq!(confidence(&s, &f).unwrap(), 0.9, epsilon = 1e-9);
        assert_relative_eq!(confidence(&s, &finding(11.0, &zp, "centre")).unwrap(), 0.9, epsilon = 1e-9);
        assert_relative_eq!(confidence(&s, &finding(11.0, &z, "offset")).unwrap(), 0.8, epsilon = 1e-9);
        let mut off = s.clone();
        off.region = "offset".into();
        off.azimuth_deg = 170.0;
        let mut g = finding(11.0, &z, "offset");
        g.azimuth_deg = -170.0; // 20 degrees apart across +-180
        assert_relative_eq!(confidence(&off, &g).unwrap(), 0.8 + 0.2 * (1.0 - 20.0 / 90.0), epsilon = 1e-9);
        let mut mine = s.clone();
        mine.specimen_id = Some(3);
        assert_relative_eq!(confidence(&mine, &finding(11.0, &z, "centre")).unwrap(), OTHER_SPECIMEN_FACTOR, epsilon = 1e-12);
        let mut same = finding(11.0, &z, "centre");
        same.specimen_id = Some(3);
        assert_relative_eq!(confidence(&mine, &same).unwrap(), 1.0, epsilon = 1e-12);
    }

    #[test]
    fn the_best_signature_wins_and_weak_ones_are_novel() {
        let z = ["z".to_owned()];
        let lib = [sig(1, 6.0), sig(2, 11.2), sig(3, 11.0)];
        let m = best_match(&lib, &finding(11.05, &z, "centre")).unwrap();
        assert_eq!(m.id, Some(3));
        assert!(m.confidence > 0.9, "{m:?}");
        assert_eq!(best_match(&lib, &finding(8.0, &z, "centre")), None);
        // In the band but at its edge, in another region, other DOFs: below MIN_CONFIDENCE.
        let x = ["x".to_owned()];
        assert_eq!(best_match(&lib[..1], &finding(6.0 * 1.029, &x, "offset")), None);
        assert_eq!(best_match(&[], &finding(6.0, &z, "centre")), None);
    }

    #[test]
    fn default_ranges() {
        let [lo, hi] = default_band(10.0);
        assert_relative_eq!(lo, 9.7);
        assert_relative_eq!(hi, 10.3);
        assert_eq!(default_damping_range(0.02), [0.01, 0.04]);
        let [a, b] = default_damping_range(0.7);
        assert!(a > 0.0 && a < b && b < 1.0);
    }
}
