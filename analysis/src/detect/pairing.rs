//! Shift pairing: a new and a vanished finding close in frequency are one resonance that
//! moved ([`FindingKind::Shifted`]).

use super::report::{Finding, FindingKind};

/// Pairs each new finding with the nearest unpaired vanished one within `tolerance_rel` of its
/// frequency into a shift (the larger confidence of the two); the rest stay as they are. The
/// result is sorted by frequency.
pub(super) fn pair_shifts(findings: Vec<Finding>, tolerance_rel: f64) -> Vec<Finding> {
    let mut merged: Vec<Finding> = Vec::new();
    let mut used = vec![false; findings.len()];
    for i in 0..findings.len() {
        if used[i] || findings[i].kind != FindingKind::New {
            continue;
        }
        let partner = (0..findings.len())
            .filter(|&j| !used[j] && findings[j].kind == FindingKind::Vanished)
            .filter(|&j| (findings[j].frequency_hz - findings[i].frequency_hz).abs() <= tolerance_rel * findings[i].frequency_hz)
            .min_by(|&a, &b| {
                let d = |k: usize| (findings[k].frequency_hz - findings[i].frequency_hz).abs();
                d(a).total_cmp(&d(b))
            });
        if let Some(j) = partner {
            used[j] = true;
            used[i] = true;
            let mut f = findings[i].clone();
            f.kind = FindingKind::Shifted { from_hz: findings[j].frequency_hz };
            f.confidence = f.confidence.max(findings[j].confidence);
            merged.push(f);
        }
    }
    for (i, f) in findings.into_iter().enumerate() {
        if !used[i] {
            merged.push(f);
        }
    }
    merged.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    merged
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::report::{Location, Region};

    fn finding(frequency_hz: f64, kind: FindingKind, confidence: f64) -> Finding {
        Finding {
            frequency_hz,
            strength_db: 0.0,
            damping_ratio: 0.02,
            half_power_damping_ratio: None,
            mass_kg: None,
            mass_std_err_kg: None,
            dofs: vec![],
            legs: vec![],
            location: Location {
                region: Region::Centre,
                azimuth_deg: 0.0,
                azimuth_std_err_deg: None,
                offset_m: None,
                offset_std_err_m: None,
                reason: None,
            },
            onset_s: None,
            harmonic_ratio: 0.0,
            nonlinear: false,
            kind,
            confidence,
            snr: 10.0,
            strongest_channel: "z".into(),
            warnings: vec![],
            confirmation: None,
        }
    }

    #[test]
    fn a_new_and_a_vanished_resonance_close_by_are_a_shift() {
        let f = vec![
            finding(12.0, FindingKind::New, 0.6),
            finding(5.0, FindingKind::New, 0.9),
            finding(11.0, FindingKind::Vanished, 0.8),
            finding(10.5, FindingKind::Vanished, 0.7),
        ];
        let out = pair_shifts(f, 0.2);
        // 12 Hz pairs with the nearer 11 Hz; 10.5 Hz stays vanished; sorted by frequency.
        let kinds: Vec<(f64, FindingKind)> = out.iter().map(|f| (f.frequency_hz, f.kind)).collect();
        assert_eq!(kinds, [(5.0, FindingKind::New), (10.5, FindingKind::Vanished), (12.0, FindingKind::Shifted { from_hz: 11.0 })]);
        assert_eq!(out[2].confidence, 0.8);
        // Too far apart: no shift.
        let far = pair_shifts(vec![finding(12.0, FindingKind::New, 0.6), finding(9.0, FindingKind::Vanished, 0.8)], 0.2);
        assert_eq!(far.iter().map(|f| f.kind).collect::<Vec<_>>(), [FindingKind::Vanished, FindingKind::New]);
    }
}
