//! Confirmation of uncertain findings, as a sine controller's resonance search, track and dwell
//! does it: which findings are not certain ([`needs_confirmation`]), the slow, narrow sweep that
//! measures each again ([`plan_sweep`]), the judgement of that measurement ([`judge`]) and the
//! verdict that counts a finding needing confirmation only once it is confirmed
//! ([`apply_confirmations`]).
//!
//! The measurement itself (running the sweep and its rigid twin on a bench) is the caller's:
//! this module stays pure.

use serde::{Deserialize, Serialize};

use super::report::{Analysis, Finding, Verdict, VerdictKind};

/// Settings of confirmation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfirmConfig {
    /// A finding with a fit z-score below this needs confirmation (default 16, twice
    /// `DetectConfig::min_snr`: a confidence of 0.98).
    pub certain_snr: f64,
    /// A finding within this fraction of the analysed band's ends (relative to the frequency)
    /// needs confirmation (default 0.05).
    pub edge_rel: f64,
    /// A finding with a damping ratio above this is broad, low-Q: bench or model mismatch more
    /// often than a part, so it needs confirmation (default 0.08).
    pub broad_zeta: f64,
    /// A finding whose mass (with a bench model) is below this many standard errors is not
    /// resolved by the driven wrench, where a part always shows: it needs confirmation
    /// (default 5).
    pub certain_mass_sigma: f64,
    /// Half-width of the confirmation sweep's analysed band, in damping ratios of the
    /// candidate (default 4: the resonance's shape to about 1/16 of its peak).
    pub half_width_zetas: f64,
    /// Bounds of that half-width, relative to the frequency (default 0.1 and 0.25).
    pub half_width_rel: [f64; 2],
    /// The confirmation sweep is at most `1 / slow_down` of the first sweep's rate at the
    /// candidate (default 2).
    pub slow_down: f64,
    /// Bounds of the confirmation sweep's duration, in s (default 30 and 180).
    pub duration_s: [f64; 2],
    /// The acceptance threshold on the fit z-score inside the confirmation's narrow band
    /// (default 5). Lower than `DetectConfig::min_snr`: the search there spans tens of
    /// `(fn, zeta)` cells, not hundreds, at a frequency known beforehand (the same argument as
    /// `tail_min_snr`). The confirmation's analysis also drops the mass plausibility rule
    /// (`min_part_mass_kg`) and the driven wrench's share of the fit (`min_driven_share`; the
    /// coefficient must still be significant there): the candidate passed both in the first
    /// sweep, and over a narrow band the full model's coefficient the mass rule reads trades
    /// against the slope term (a 37 g part read 17 g, a 23 g one 3 g, in the default study),
    /// while a broad part's share there fell to 0.09.
    pub min_snr: f64,
    /// The confirmation's finding must lie within `max(tolerance_zetas x zeta, min
    /// tolerance_rel)` of the candidate's frequency, relative (default 1 and 0.02).
    pub tolerance_zetas: f64,
    /// See `tolerance_zetas`.
    pub min_tolerance_rel: f64,
    /// At most this many findings are confirmed in one job, the least certain first
    /// (default 3); the others stand as found, with a warning.
    pub max_confirmations: usize,
}

impl Default for ConfirmConfig {
    fn default() -> Self {
        Self {
            certain_snr: 16.0,
            edge_rel: 0.05,
            broad_zeta: 0.08,
            certain_mass_sigma: 5.0,
            half_width_zetas: 4.0,
            half_width_rel: [0.1, 0.25],
            slow_down: 2.0,
            duration_s: [30.0, 180.0],
            min_snr: 5.0,
            tolerance_zetas: 1.0,
            min_tolerance_rel: 0.02,
            max_confirmations: 3,
        }
    }
}

/// How a finding was measured again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConfirmMethod {
    /// A slow linear sweep over a narrow band around the candidate.
    Sweep,
}

/// The result of a finding's confirmation measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confirmation {
    /// How it was measured.
    pub method: ConfirmMethod,
    /// Whether the measurement found the resonance again (within the tolerance, with the
    /// confirmation's snr threshold).
    pub confirmed: bool,
    /// Whether the measurement ran at all: `false` when the bench refused or lost it (the
    /// finding then stands as found, with a warning: a miss ships a loose part).
    pub measured: bool,
    /// Why the finding needed confirmation (`"always"` when every finding is confirmed).
    pub reasons: Vec<String>,
    /// The swept band `[start, end]`, in Hz.
    pub sweep_hz: [f64; 2],
    /// The sweep's duration, in s.
    pub duration_s: f64,
    /// The confirmation's fitted frequency, in Hz (None when not found again).
    pub frequency_hz: Option<f64>,
    /// Its fitted damping ratio.
    pub damping_ratio: Option<f64>,
    /// Its part mass, in kg (with a bench model).
    pub mass_kg: Option<f64>,
    /// Its fit z-score.
    pub snr: Option<f64>,
    /// Why it was not measured, or not confirmed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// The slow, narrow sweep that measures a candidate again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPlan {
    /// Start frequency, in Hz.
    pub start_hz: f64,
    /// End frequency, in Hz.
    pub end_hz: f64,
    /// Duration, in s.
    pub duration_s: f64,
}

/// Why `f` is not certain, from the `analysis` it came from (empty: certain). The reasons,
/// each checked against `cfg`: a low snr, a frequency near the analysed band's ends, a
/// non-linear or broad resonance, and not seen in the channel the part must show in: with a
/// mass estimate (a bench model, a translational sweep) a mass the driven wrench does not
/// resolve, else no significant coefficient in the driven pose DOF.
pub fn needs_confirmation(f: &Finding, analysis: &Analysis, cfg: &ConfirmConfig) -> Vec<String> {
    let mut why = Vec::new();
    if f.snr.is_nan() || f.snr < cfg.certain_snr {
        why.push(format!("snr {:.1} below {}", f.snr, cfg.certain_snr));
    }
    let [lo, hi] = analysis.band_hz;
    if f.frequency_hz < lo * (1.0 + cfg.edge_rel) || f.frequency_hz > hi / (1.0 + cfg.edge_rel) {
        why.push(format!("near the band's edge ({lo:.2}..{hi:.2} Hz)"));
    }
    if f.nonlinear {
        why.push("non-linear".to_string());
    }
    if f.damping_ratio > cfg.broad_zeta {
        why.push(format!("broad (damping {:.3} above {})", f.damping_ratio, cfg.broad_zeta));
    }
    // The channel a part must show in: the driven wrench where there is one (a part always
    // pushes on the actuators; a stiff position loop can hide it from the pose), else the
    // driven pose DOF.
    match (f.mass_kg, f.mass_std_err_kg) {
        (Some(m), Some(se)) => {
            if m.is_nan() || m.abs() < cfg.certain_mass_sigma * se {
                why.push(format!("mass {m:.3} kg within {} standard errors ({se:.3} kg)", cfg.certain_mass_sigma));
            }
        }
        _ => {
            let driven_pose = analysis.reference.strip_prefix("cmd_").unwrap_or(&analysis.reference);
            if !f.dofs.iter().any(|d| d == driven_pose) {
                why.push(format!("not significant in the driven DOF {driven_pose}"));
            }
        }
    }
    why
}

/// The confirmation sweep of `f`: a band of half-width `half_width_zetas x zeta` (bounded by
/// `half_width_rel`) plus the analysis' own band margin `band_margin_rel` on each side, swept
/// linearly at most at `1 / slow_down` of `first_rate_hz_per_s` (the first sweep's rate at the
/// candidate) and no faster than Ewins' rate for a linear sweep through a resonance,
/// `216 f^2 zeta^2` Hz/min (D. J. Ewins, Modal Testing, 2000, sec. 3.9.3: the peak then is
/// within a few per cent), its duration within `duration_s`. The band starts above 0 Hz.
pub fn plan_sweep(f: &Finding, first_rate_hz_per_s: f64, band_margin_rel: f64, cfg: &ConfirmConfig) -> SweepPlan {
    let f0 = f.frequency_hz;
    let zeta = f.damping_ratio.clamp(1e-3, 0.5);
    let half = (cfg.half_width_zetas * zeta).clamp(cfg.half_width_rel[0], cfg.half_width_rel[1]) + band_margin_rel;
    let start_hz = (f0 * (1.0 - half)).max(0.05 * f0);
    let end_hz = f0 * (1.0 + half);
    let span = end_hz - start_hz;
    let ewins_hz_per_s = 216.0 * f0 * f0 * zeta * zeta / 60.0;
    let rate = (first_rate_hz_per_s.abs() / cfg.slow_down).min(ewins_hz_per_s);
    let duration_s = if rate > 0.0 { span / rate } else { cfg.duration_s[1] };
    SweepPlan { start_hz, end_hz, duration_s: duration_s.clamp(cfg.duration_s[0], cfg.duration_s[1]) }
}

/// Judges the confirmation measurement of `f` (swept as `plan`): confirmed when `found` (the
/// confirmation's analysis, made with `cfg.min_snr` as its threshold) holds a finding within
/// the tolerance of `f`'s frequency; the nearest such finding gives the figures.
pub fn judge(f: &Finding, reasons: Vec<String>, plan: &SweepPlan, found: &Verdict, cfg: &ConfirmConfig) -> Confirmation {
    let tol = (cfg.tolerance_zetas * f.damping_ratio).max(cfg.min_tolerance_rel) * f.frequency_hz;
    let nearest = found
        .findings
        .iter()
        .filter(|c| (c.frequency_hz - f.frequency_hz).abs() <= tol)
        .min_by(|a, b| (a.frequency_hz - f.frequency_hz).abs().total_cmp(&(b.frequency_hz - f.frequency_hz).abs()));
    let mut c = Confirmation {
        method: ConfirmMethod::Sweep,
        confirmed: nearest.is_some(),
        measured: true,
        reasons,
        sweep_hz: [plan.start_hz, plan.end_hz],
        duration_s: plan.duration_s,
        frequency_hz: nearest.map(|n| n.frequency_hz),
        damping_ratio: nearest.map(|n| n.damping_ratio),
        mass_kg: nearest.and_then(|n| n.mass_kg),
        snr: nearest.map(|n| n.snr),
        note: None,
    };
    if nearest.is_none() {
        c.note = Some(format!(
            "no resonance within {tol:.3} Hz of {:.3} Hz at snr >= {} ({} elsewhere)",
            f.frequency_hz,
            cfg.min_snr,
            found.findings.len()
        ));
    }
    c
}

/// A confirmation that could not be measured (the bench refused the sweep, or lost it), and
/// why: the finding stands as found.
pub fn not_measured(reasons: Vec<String>, plan: &SweepPlan, why: String) -> Confirmation {
    Confirmation {
        method: ConfirmMethod::Sweep,
        confirmed: false,
        measured: false,
        reasons,
        sweep_hz: [plan.start_hz, plan.end_hz],
        duration_s: plan.duration_s,
        frequency_hz: None,
        damping_ratio: None,
        mass_kg: None,
        snr: None,
        note: Some(why),
    }
}

/// Attaches each confirmation (by finding index) to its finding; a finding whose confirmation
/// was measured and did not find it again moves to [`Verdict::unconfirmed`]; a finding whose
/// confirmation could not be measured stays, with a warning. The verdict is then decided
/// again from the findings that count: a loose part with the largest confidence among them,
/// else a pass with a warning and the confidence `1 - c / 2`, `c` the largest first-sweep
/// confidence among the unconfirmed (one measurement of two saw it).
pub fn apply_confirmations(verdict: &mut Verdict, mut confirmations: Vec<(usize, Confirmation)>) {
    confirmations.sort_by_key(|(i, _)| std::cmp::Reverse(*i));
    let mut moved = Vec::new();
    for (i, c) in confirmations {
        let Some(f) = verdict.findings.get_mut(i) else { continue };
        if !c.measured {
            f.warnings.push(format!("not confirmed: {}", c.note.as_deref().unwrap_or("the confirmation was not measured")));
        }
        let drop = c.measured && !c.confirmed;
        f.confirmation = Some(c);
        if drop {
            moved.push(verdict.findings.remove(i));
        }
    }
    moved.reverse();
    if moved.is_empty() {
        return;
    }
    verdict.unconfirmed.extend(moved);
    verdict.unconfirmed.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    if verdict.findings.is_empty() {
        verdict.verdict = VerdictKind::Pass;
        verdict.confidence = 1.0 - 0.5 * verdict.unconfirmed.iter().map(|f| f.confidence).fold(0.0, f64::max);
        verdict.warnings.push(format!("{} finding(s) not confirmed by a second measurement: a pass", verdict.unconfirmed.len()));
    } else {
        verdict.confidence = verdict.findings.iter().map(|f| f.confidence).fold(0.0, f64::max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::report::{FindingKind, Location};

    fn finding(frequency_hz: f64, damping_ratio: f64, snr: f64) -> Finding {
        Finding {
            frequency_hz,
            strength_db: 3.0,
            damping_ratio,
            half_power_damping_ratio: None,
            mass_kg: Some(0.5),
            mass_std_err_kg: Some(0.01),
            dofs: vec!["z".into()],
            legs: vec![1],
            location: Location::unknown("test".into()),
            onset_s: None,
            harmonic_ratio: 0.0,
            nonlinear: false,
            kind: FindingKind::New,
            confidence: 0.99,
            snr,
            strongest_channel: "z".into(),
            warnings: vec![],
            confirmation: None,
        }
    }

    fn analysis(band_hz: [f64; 2]) -> Analysis {
        Analysis {
            verdict: Verdict { verdict: VerdictKind::Pass, confidence: 1.0, findings: vec![], unconfirmed: vec![], warnings: vec![] },
            rejected: vec![],
            freq_hz: vec![],
            channels: vec![],
            phases: vec![],
            delta_mass: vec![],
            coherence: vec![],
            coherence_df_hz: 0.0,
            decimation_factor: 1,
            sample_rate_hz: 1000.0,
            band_hz,
            reference: "cmd_z".into(),
            driven_dofs: vec!["z".into()],
        }
    }

    #[test]
    fn a_strong_narrow_linear_finding_mid_band_is_certain_and_each_doubt_is_named() {
        let cfg = ConfirmConfig::default();
        let a = analysis([2.0, 17.0]);
        assert!(needs_confirmation(&finding(11.0, 0.03, 200.0), &a, &cfg).is_empty());
        let why = |f: &Finding| needs_confirmation(f, &a, &cfg);
        assert!(why(&finding(11.0, 0.03, 15.9))[0].starts_with("snr 15.9"));
        // 2 x 1.05 = 2.1 Hz and 17 / 1.05 = 16.19 Hz are the edges.
        assert!(why(&finding(2.09, 0.03, 200.0))[0].starts_with("near the band's edge"));
        assert!(why(&finding(2.11, 0.03, 200.0)).is_empty());
        assert!(why(&finding(16.2, 0.03, 200.0))[0].starts_with("near the band's edge"));
        assert_eq!(why(&Finding { nonlinear: true, ..finding(11.0, 0.03, 200.0) }), vec!["non-linear"]);
        assert!(why(&finding(11.0, 0.081, 200.0))[0].starts_with("broad"));
        assert!(why(&finding(11.0, 0.08, 200.0)).is_empty());
        // The driven pose DOF is asked for only without a mass estimate.
        let pose_only = |dofs: Vec<String>| Finding { dofs, mass_kg: None, mass_std_err_kg: None, ..finding(11.0, 0.03, 200.0) };
        assert_eq!(why(&pose_only(vec!["x".into()])), vec!["not significant in the driven DOF z"]);
        assert!(why(&pose_only(vec!["z".into()])).is_empty());
        assert!(why(&Finding { dofs: vec!["x".into()], ..finding(11.0, 0.03, 200.0) }).is_empty());
        // 0.5 kg at 0.1 kg standard error is exactly 5 sigma: resolved; at 0.11 kg it is not.
        assert!(why(&Finding { mass_std_err_kg: Some(0.1), ..finding(11.0, 0.03, 200.0) }).is_empty());
        assert!(why(&Finding { mass_std_err_kg: Some(0.11), ..finding(11.0, 0.03, 200.0) })[0].starts_with("mass 0.500 kg"));
        // A NaN snr is not certain.
        assert_eq!(why(&finding(11.0, 0.03, f64::NAN)).len(), 1);
    }

    #[test]
    fn the_sweep_plan_by_hand() {
        let cfg = ConfirmConfig::default();
        // zeta 0.03: half-width 4 x 0.03 = 0.12 (inside 0.1..0.25) + the 0.05 margin = 0.17.
        let p = plan_sweep(&finding(10.0, 0.03, 10.0), 0.2, 0.05, &cfg);
        assert!((p.start_hz - 8.3).abs() < 1e-12 && (p.end_hz - 11.7).abs() < 1e-12, "{p:?}");
        // Ewins: 216 x 100 x 9e-4 / 60 = 0.324 Hz/s; half the first rate: 0.1 Hz/s; 3.4 Hz / 0.1 = 34 s.
        assert!((p.duration_s - 34.0).abs() < 1e-9, "{p:?}");
        // A lightly damped one: zeta 0.005 -> half-width 0.1 + 0.05; Ewins 216 x 100 x 2.5e-5 / 60 = 0.009 Hz/s
        // -> 3 Hz / 0.009 = 333 s, capped at 180 s.
        let q = plan_sweep(&finding(10.0, 0.005, 10.0), 0.2, 0.05, &cfg);
        assert!((q.start_hz - 8.5).abs() < 1e-12 && (q.end_hz - 11.5).abs() < 1e-12 && q.duration_s == 180.0, "{q:?}");
        // A broad one: half-width capped at 0.25 + 0.05; a fast first sweep: 30 s at least.
        let r = plan_sweep(&finding(10.0, 0.2, 10.0), 50.0, 0.05, &cfg);
        assert!((r.start_hz - 7.0).abs() < 1e-12 && (r.end_hz - 13.0).abs() < 1e-12 && r.duration_s == 30.0, "{r:?}");
    }

    #[test]
    fn judged_against_the_nearest_finding_within_the_tolerance() {
        let cfg = ConfirmConfig::default();
        let f = finding(10.0, 0.03, 10.0);
        let plan = plan_sweep(&f, 0.2, 0.05, &cfg);
        let verdict = |fs: Vec<Finding>| Verdict {
            verdict: VerdictKind::LoosePart,
            confidence: 1.0,
            findings: fs,
            unconfirmed: vec![],
            warnings: vec![],
        };
        // Tolerance max(1 x 0.03, 0.02) x 10 Hz = 0.3 Hz.
        let c = judge(
            &f,
            vec!["x".into()],
            &plan,
            &verdict(vec![finding(9.0, 0.03, 50.0), finding(10.25, 0.031, 7.0), finding(10.29, 0.03, 9.0)]),
            &cfg,
        );
        assert!(c.confirmed && c.measured && c.note.is_none());
        assert_eq!((c.frequency_hz, c.damping_ratio, c.snr), (Some(10.25), Some(0.031), Some(7.0)));
        let miss = judge(&f, vec![], &plan, &verdict(vec![finding(10.31, 0.03, 50.0)]), &cfg);
        assert!(!miss.confirmed && miss.measured && miss.frequency_hz.is_none());
        assert!(miss.note.as_deref().unwrap().contains("1 elsewhere"), "{miss:?}");
    }

    #[test]
    fn unconfirmed_findings_stop_counting_and_unmeasured_ones_stand() {
        let cfg = ConfirmConfig::default();
        let plan = SweepPlan { start_hz: 1.0, end_hz: 2.0, duration_s: 30.0 };
        let mut v = Verdict {
            verdict: VerdictKind::LoosePart,
            confidence: 0.99,
            findings: vec![finding(5.0, 0.03, 9.0), Finding { confidence: 0.7, ..finding(8.0, 0.03, 9.0) }, finding(12.0, 0.03, 9.0)],
            unconfirmed: vec![],
            warnings: vec![],
        };
        let none = Verdict { verdict: VerdictKind::Pass, confidence: 1.0, findings: vec![], unconfirmed: vec![], warnings: vec![] };
        let hit = Verdict { findings: vec![finding(8.0, 0.03, 6.0)], ..none.clone() };
        v.findings[0].confidence = 0.99;
        apply_confirmations(
            &mut v,
            vec![
                (0, judge(&finding(5.0, 0.03, 9.0), vec![], &plan, &none, &cfg)),
                (1, judge(&finding(8.0, 0.03, 9.0), vec![], &plan, &hit, &cfg)),
                (2, not_measured(vec![], &plan, "refused".into())),
            ],
        );
        assert_eq!(v.findings.iter().map(|f| f.frequency_hz).collect::<Vec<_>>(), vec![8.0, 12.0]);
        assert_eq!(v.unconfirmed.iter().map(|f| f.frequency_hz).collect::<Vec<_>>(), vec![5.0]);
        assert!(v.findings[0].confirmation.as_ref().unwrap().confirmed);
        assert_eq!(v.findings[1].warnings, vec!["not confirmed: refused"]);
        // The confidence is the largest among those that count (the 5 Hz one's 0.99 left).
        assert_eq!((v.verdict, v.confidence), (VerdictKind::LoosePart, 0.99));
        // With every finding unconfirmed: a pass.
        let mut w = Verdict { findings: vec![finding(5.0, 0.03, 9.0)], verdict: VerdictKind::LoosePart, ..none.clone() };
        apply_confirmations(&mut w, vec![(0, judge(&finding(5.0, 0.03, 9.0), vec![], &plan, &none, &cfg))]);
        assert_eq!((w.verdict, w.findings.len(), w.unconfirmed.len()), (VerdictKind::Pass, 0, 1));
        assert!((w.confidence - (1.0 - 0.5 * 0.99)).abs() < 1e-15, "{}", w.confidence);
        assert!(w.warnings[0].contains("not confirmed"), "{:?}", w.warnings);
    }
}
