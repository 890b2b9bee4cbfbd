//! The scan: repeated joint resonance fits over the scanned channels, each candidate judged by
//! the acceptance rules below; an accepted fit is subtracted and the search repeats.
//!
//! Each rule is a named predicate that returns the [`Rejection`] it makes, or `None` when the
//! candidate passes it. A candidate is rejected for the first rule that rejects it, in the
//! order: [`below_min_snr`] (which ends the scan), [`absent_from_driven_dof`], [`shadowed`],
//! [`tail_of_accepted`], [`linear_model_misfit`].

use super::band::cut_by_band_edge;
use super::config::DetectConfig;
use super::deviation::Deviations;
use super::report::{RejectedCandidate, Rejection};
use crate::channels::{POSE_CHANNELS, wrench_channel};
use crate::error::Result;
use crate::resonance::{FitChannel, ResonanceFit, added_resonance_snr, fit_resonance, shape_significance};
use rustfft::num_complex::Complex64;

/// The channels the scan fits jointly: with a bench model the wrench DOFs plus the driven pose
/// DOF, without one every pose DOF.
pub(super) struct ScanSet {
    /// Indices into [`Deviations::list`].
    pub members: Vec<usize>,
    /// Position in `members` of the driven DOF's channel (its wrench, else its pose channel).
    pub driven: Option<usize>,
    /// The driven channel is a wrench DOF.
    pub driven_is_wrench: bool,
}

impl ScanSet {
    /// The scanned channels of `devs` for a recording driven in `driven_pose`.
    pub(super) fn new(devs: &Deviations, with_model: bool, driven_pose: &str) -> Self {
        let list = &devs.list;
        let members: Vec<usize> = (0..list.len())
            .filter(|&i| list[i].wrench || (POSE_CHANNELS.contains(&list[i].name.as_str()) && (!with_model || list[i].name == driven_pose)))
            .collect();
        let driven_wrench = wrench_channel(driven_pose);
        let driven = members
            .iter()
            .position(|&i| list[i].name == driven_wrench)
            .or_else(|| members.iter().position(|&i| list[i].name == driven_pose));
        let driven_is_wrench = driven.is_some_and(|d| list[members[d]].wrench);
        Self { members, driven, driven_is_wrench }
    }
}

/// What the scan found.
pub(super) struct ScanOutcome {
    /// The accepted fits, in the order found.
    pub accepted: Vec<ResonanceFit>,
    /// The rejected candidates with their reasons, in the order found.
    pub rejected: Vec<RejectedCandidate>,
    /// The largest snr of an accepted fit or of the fit that ended the scan
    /// (`NEG_INFINITY` if none).
    pub best_snr: f64,
}

/// Scans the channels `set` of `devs` for up to `max_findings` candidates. A candidate that
/// passes every rule is subtracted from the scanned deviations; a rejected one has its window
/// masked out of the further scan (`mask_rejected_fits`) or is subtracted too.
pub(super) fn scan(devs: &Deviations, set: &ScanSet, cfg: &DetectConfig) -> Result<ScanOutcome> {
    let freq = &devs.freq;
    let (fmin, fmax_fit) = (freq[0] * 1.03, freq[freq.len() - 1] / 1.03);
    let mut work: Vec<Vec<Complex64>> = set.members.iter().map(|&i| devs.list[i].y_new.clone()).collect();
    // Weights of the scan; a rejected fit's window is masked here.
    let mut weight: Vec<Vec<f64>> = set.members.iter().map(|&i| devs.list[i].weight.clone()).collect();
    let mut out = ScanOutcome { accepted: Vec::new(), rejected: Vec::new(), best_snr: f64::NEG_INFINITY };
    for _ in 0..cfg.max_findings {
        let chans: Vec<FitChannel> = work.iter().zip(&weight).map(|(y, weight)| FitChannel { y, weight }).collect();
        let Some(fit) = fit_resonance(freq, &chans, fmin, fmax_fit, &cfg.fit)? else {
            break;
        };
        if let Some(reason) = below_min_snr(&fit, cfg) {
            out.best_snr = out.best_snr.max(fit.snr);
            out.rejected.push(RejectedCandidate::new(&fit, reason));
            break;
        }
        match judge(freq, &chans, &fit, &out.accepted, set, cfg)? {
            Some(reason) => {
                out.rejected.push(RejectedCandidate::new(&fit, reason));
                if cfg.mask_rejected_fits {
                    mask_window(&mut weight, fit.window.clone());
                } else {
                    subtract(&mut work, &fit, freq);
                }
            }
            None => {
                subtract(&mut work, &fit, freq);
                out.best_snr = out.best_snr.max(fit.snr);
                out.accepted.push(fit);
            }
        }
    }
    Ok(out)
}

/// The first rule after the threshold that rejects `fit` (see the module docs for the order).
fn judge(
    freq: &[f64],
    chans: &[FitChannel],
    fit: &ResonanceFit,
    accepted: &[ResonanceFit],
    set: &ScanSet,
    cfg: &DetectConfig,
) -> Result<Option<Rejection>> {
    if let Some(d) = set.driven
        && let Some(r) = absent_from_driven_dof(freq, &chans[d], d, set.driven_is_wrench, fit, cfg)?
    {
        return Ok(Some(r));
    }
    if let Some(r) = shadowed(fit, accepted, cfg) {
        return Ok(Some(r));
    }
    if let Some(r) = tail_of_accepted(freq, chans, fit, accepted, cfg)? {
        return Ok(Some(r));
    }
    Ok(linear_model_misfit(fit, [freq[0], freq[freq.len() - 1]], cfg))
}

/// Rule: the fit's z-score reaches the detection threshold `min_snr`.
pub(super) fn below_min_snr(fit: &ResonanceFit, cfg: &DetectConfig) -> Option<Rejection> {
    (fit.snr < cfg.min_snr).then_some(Rejection::BelowMinSnr { min_snr: cfg.min_snr })
}

/// Rule: a loose part always moves the driven DOF; a signature absent there (e.g. a cross-axis
/// servo mode seen only in roll or pitch) is not a part. `driven` is the driven channel (at
/// position `d` of the fit), a wrench DOF or not (see [`driven_dof_rule`]).
fn absent_from_driven_dof(
    freq: &[f64],
    driven: &FitChannel,
    d: usize,
    is_wrench: bool,
    fit: &ResonanceFit,
    cfg: &DetectConfig,
) -> Result<Option<Rejection>> {
    let shape = shape_significance(freq, driven, fit.frequency_hz, fit.damping_ratio, fit.window.clone())?.unwrap_or(0.0);
    let min_share = if is_wrench { cfg.min_driven_share } else { 0.0 };
    Ok(driven_dof_rule(fit.channels[d].significance(), shape, fit.glrt, min_share, cfg.coefficient_sigma))
}

/// Whether a fit moves the driven DOF (see [`DetectConfig::min_driven_share`]): its
/// coefficient there is significant in the full (`full_sigma`) or the reduced model
/// (`shape_sigma`), and the reduced model holds at least `min_share` of the fit's GLRT.
/// The share applies to the driven wrench only (`min_share` is then `min_driven_share`,
/// else 0): the apparent mass of the driven DOF carries the whole part, whereas pose-only
/// analysis of an offset part sees most of it in roll or pitch.
pub(super) fn driven_dof_rule(full_sigma: f64, shape_sigma: f64, glrt: f64, min_share: f64, coefficient_sigma: f64) -> Option<Rejection> {
    let moves = full_sigma.max(shape_sigma) > coefficient_sigma && 2.0 * shape_sigma * shape_sigma >= min_share * glrt;
    let share = if glrt > 0.0 { 2.0 * shape_sigma * shape_sigma / glrt } else { 0.0 };
    (!moves).then_some(Rejection::NotInDrivenDof { significance: full_sigma.max(shape_sigma), share, min_share })
}

/// Rule: what is left of a much stronger resonance close by after subtracting its fit is model
/// mismatch, not a second part (within `shadow_distance_rel` of an accepted fit and below
/// `shadow_snr_ratio` of its snr).
pub(super) fn shadowed(fit: &ResonanceFit, accepted: &[ResonanceFit], cfg: &DetectConfig) -> Option<Rejection> {
    accepted
        .iter()
        .find(|f| {
            (fit.frequency_hz - f.frequency_hz).abs() < cfg.shadow_distance_rel * f.frequency_hz && fit.snr < cfg.shadow_snr_ratio * f.snr
        })
        .map(|f| Rejection::Shadow { of_hz: f.frequency_hz, of_snr: f.snr })
}

/// Rule: a broad fit over a narrow accepted one (at least `tail_zeta_ratio` times as damped,
/// the narrow one's frequency inside the broad window) is its tails, unless it adds a GLRT
/// z-score of `tail_min_snr` to the narrow resonance refitted over the broad window. The scan's
/// data `chans` serve as they are: the narrow fit's subtracted term lies in the span of the
/// test's first resonance, so putting it back would not change the added GLRT.
pub(super) fn tail_of_accepted(
    freq: &[f64],
    chans: &[FitChannel],
    fit: &ResonanceFit,
    accepted: &[ResonanceFit],
    cfg: &DetectConfig,
) -> Result<Option<Rejection>> {
    if cfg.tail_zeta_ratio <= 0.0 || cfg.tail_zeta_ratio.is_nan() {
        return Ok(None);
    }
    let (lo_hz, hi_hz) = (freq[fit.window.start], freq[fit.window.end - 1]);
    let narrow =
        accepted.iter().filter(|f| fit.damping_ratio >= cfg.tail_zeta_ratio * f.damping_ratio && (lo_hz..=hi_hz).contains(&f.frequency_hz));
    for f in narrow {
        let added = added_resonance_snr(freq, chans, f, (fit.frequency_hz, fit.damping_ratio), fit.window.clone())?;
        if let Some(added_snr) = added.filter(|s| *s < cfg.tail_min_snr) {
            return Ok(Some(Rejection::Tail { of_hz: f.frequency_hz, added_snr }));
        }
    }
    Ok(None)
}

/// Rule: run and baseline differing in the fit's window by far more than a resonance plus
/// noise (`residual_ratio` above `max_residual_ratio`) is model mismatch, unless the window
/// lies wholly inside the band `band_hz` and `report_nonlinear_misfits` is on: a strong
/// deviation there that is not the shape of a linear resonance is a non-linear part (a
/// clearance: the part lifts off its mount near resonance, which softens and spreads the
/// peak), reported and flagged as such.
pub(super) fn linear_model_misfit(fit: &ResonanceFit, band_hz: [f64; 2], cfg: &DetectConfig) -> Option<Rejection> {
    if fit.residual_ratio <= cfg.max_residual_ratio {
        return None;
    }
    let cut = cut_by_band_edge(fit.frequency_hz, fit.damping_ratio, band_hz, &cfg.fit);
    let nonlinear_part = cfg.report_nonlinear_misfits && !cut;
    (!nonlinear_part).then_some(Rejection::Misfit { residual_ratio: fit.residual_ratio, cut_by_band_edge: cut })
}

/// Subtracts the fitted resonance of `fit` from every scanned channel.
fn subtract(work: &mut [Vec<Complex64>], fit: &ResonanceFit, freq: &[f64]) {
    for (c, y) in work.iter_mut().enumerate() {
        for (j, v) in y.iter_mut().enumerate() {
            *v -= fit.resonance_part(c, freq[j], freq);
        }
    }
}

/// Zeroes the weights of every channel over `window`: those bins take no part in a further
/// scan.
fn mask_window(weights: &mut [Vec<f64>], window: std::ops::Range<usize>) {
    for w in weights {
        let end = window.end.min(w.len());
        for v in &mut w[window.start.min(end)..end] {
            *v = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resonance::{fit_at, resonance_shape, window_range};

    /// A fit with the given frequency, damping, snr and residual ratio (no channels).
    fn fit(fn_hz: f64, zeta: f64, snr: f64, residual_ratio: f64) -> ResonanceFit {
        ResonanceFit {
            frequency_hz: fn_hz,
            damping_ratio: zeta,
            window: 0..10,
            channels: vec![],
            glrt: 0.0,
            dof: 4.0,
            snr,
            residual: 0.0,
            residual_ratio,
        }
    }

    /// A log grid from 5 to 20 Hz (0.5 % steps).
    fn grid() -> Vec<f64> {
        (0..).map(|k| 5.0 * 1.005f64.powi(k)).take_while(|f| *f <= 20.0).collect()
    }

    /// `sum m D(f; fn, zeta)` on `freq` for the resonances `(m, fn, zeta)`.
    fn resonances(freq: &[f64], parts: &[(f64, f64, f64)]) -> Vec<Complex64> {
        freq.iter().map(|&f| parts.iter().map(|&(m, fn_hz, zeta)| m * resonance_shape(f, fn_hz, zeta)).sum()).collect()
    }

    #[test]
    fn below_min_snr_rejects_a_weak_fit_and_passes_one_at_the_threshold() {
        let cfg = DetectConfig::default();
        assert_eq!(below_min_snr(&fit(11.0, 0.02, 7.9, 1.0), &cfg), Some(Rejection::BelowMinSnr { min_snr: 8.0 }));
        assert_eq!(below_min_snr(&fit(11.0, 0.02, 8.0, 1.0), &cfg), None);
    }

    #[test]
    fn driven_dof_rule_needs_a_significant_coefficient_and_a_share() {
        let cfg = DetectConfig::default();
        let rule = |full, shape, glrt, share| driven_dof_rule(full, shape, glrt, share, cfg.coefficient_sigma);
        // A strong part: both significant, share 0.53.
        assert_eq!(rule(11.5, 75.4, 21576.0, cfg.min_driven_share), None);
        // Full-model coefficient significant but a tiny share (a broad mismatch at 5x noise).
        match rule(4.17, 4.25, 1236.0, cfg.min_driven_share) {
            Some(Rejection::NotInDrivenDof { significance, share, min_share }) => {
                assert_eq!((significance, min_share), (4.25, 0.15));
                assert!((share - 2.0 * 4.25 * 4.25 / 1236.0).abs() < 1e-15, "{share}");
            }
            other => panic!("{other:?}"),
        }
        // A 6 Hz part at 10x noise: full 1.86 sigma, reduced 13.84, GLRT 452 (share 0.85).
        assert_eq!(rule(1.86, 13.84, 452.5, cfg.min_driven_share), None);
        // Servo-mode mismatch seen mostly in the lateral DOFs: reduced 3.82, GLRT 421 (share 0.07).
        assert!(matches!(rule(1.16, 3.82, 421.4, cfg.min_driven_share), Some(Rejection::NotInDrivenDof { .. })));
        // A large share but an insignificant coefficient.
        assert!(matches!(rule(1.0, 2.5, 10.0, cfg.min_driven_share), Some(Rejection::NotInDrivenDof { .. })));
        // Pose only (no share required): a significant coefficient with a small share passes.
        assert_eq!(rule(1.16, 3.82, 421.4, 0.0), None);
        // A coefficient exactly at the threshold is not significant.
        assert!(matches!(rule(cfg.coefficient_sigma, 0.0, 10.0, 0.0), Some(Rejection::NotInDrivenDof { .. })));
        assert_eq!(rule(cfg.coefficient_sigma + 1e-9, 0.0, 10.0, 0.0), None);
        // A share exactly at the minimum passes: 2 x 5^2 = 50 = 0.5 x 100.
        assert_eq!(rule(9.0, 5.0, 100.0, 0.5), None);
        assert!(matches!(rule(9.0, 5.0, 100.0 + 1e-9, 0.5), Some(Rejection::NotInDrivenDof { .. })));
    }

    #[test]
    fn a_resonance_absent_from_the_driven_channel_is_rejected() {
        // Channel 0 (say roll) holds a 0.5 x D(11 Hz, 0.02) resonance, channel 1 (the driven
        // wrench) nothing.
        let cfg = DetectConfig::default();
        let freq = grid();
        let (y0, y1) = (resonances(&freq, &[(0.5, 11.0, 0.02)]), vec![Complex64::new(0.0, 0.0); freq.len()]);
        let w = vec![1e4; freq.len()];
        let chans = [FitChannel { y: &y0, weight: &w }, FitChannel { y: &y1, weight: &w }];
        let f = fit_at(&freq, &chans, 11.0, 0.02, window_range(&freq, 11.0, cfg.fit.half_width_rel(0.02))).unwrap().unwrap();
        match absent_from_driven_dof(&freq, &chans[1], 1, true, &f, &cfg).unwrap() {
            Some(Rejection::NotInDrivenDof { significance, share, .. }) => {
                assert!(significance < 1e-6 && share < 1e-6, "{significance} {share}")
            }
            other => panic!("{other:?}"),
        }
        // The channel that holds it, as the driven one: accepted.
        assert_eq!(absent_from_driven_dof(&freq, &chans[0], 0, true, &f, &cfg).unwrap(), None);
    }

    #[test]
    fn a_weak_fit_next_to_a_strong_one_is_its_shadow() {
        let cfg = DetectConfig::default();
        let accepted = [fit(11.0, 0.02, 100.0, 1.0)];
        // 0.5 Hz away (under 15 % of 11 Hz) at 15 % of its snr (under 20 %).
        assert_eq!(shadowed(&fit(11.5, 0.03, 15.0, 1.0), &accepted, &cfg), Some(Rejection::Shadow { of_hz: 11.0, of_snr: 100.0 }));
        // Strong enough by itself, or far enough away: not a shadow.
        assert_eq!(shadowed(&fit(11.5, 0.03, 25.0, 1.0), &accepted, &cfg), None);
        assert_eq!(shadowed(&fit(14.0, 0.03, 15.0, 1.0), &accepted, &cfg), None);
        assert_eq!(shadowed(&fit(11.5, 0.03, 15.0, 1.0), &[], &cfg), None);
    }

    #[test]
    fn a_broad_fit_that_adds_nothing_to_a_narrow_one_is_its_tail() {
        let cfg = DetectConfig::default();
        let freq = grid();
        let w = vec![1e4; freq.len()];
        let narrow_window = window_range(&freq, 11.0, cfg.fit.half_width_rel(0.02));
        let broad_window = window_range(&freq, 11.5, cfg.fit.half_width_rel(0.1));
        let judge = |parts: &[(f64, f64, f64)]| {
            let y = resonances(&freq, parts);
            let chans = [FitChannel { y: &y, weight: &w }];
            let narrow = fit_at(&freq, &chans, 11.0, 0.02, narrow_window.clone()).unwrap().unwrap();
            let broad = fit_at(&freq, &chans, 11.5, 0.1, broad_window.clone()).unwrap().unwrap();
            let off = DetectConfig { tail_zeta_ratio: 0.0, ..cfg };
            assert_eq!(tail_of_accepted(&freq, &chans, &broad, std::slice::from_ref(&narrow), &off).unwrap(), None);
            tail_of_accepted(&freq, &chans, &broad, &[narrow], &cfg).unwrap()
        };
        // Only the narrow resonance: the broad fit explains nothing more (added z = -4 / sqrt(8)).
        match judge(&[(0.5, 11.0, 0.02)]) {
            Some(Rejection::Tail { of_hz, added_snr }) => {
                assert_eq!(of_hz, 11.0);
                assert!((added_snr + 4.0 / 8f64.sqrt()).abs() < 1e-3, "{added_snr}");
            }
            other => panic!("{other:?}"),
        }
        // A second, broad resonance at 12.5 Hz beside it: it adds, and is not a tail.
        assert_eq!(judge(&[(0.5, 11.0, 0.02), (0.5, 12.5, 0.1)]), None);
    }

    #[test]
    fn a_misfit_is_rejected_unless_it_is_a_non_linear_part_inside_the_band() {
        let cfg = DetectConfig::default();
        let band = [5.0, 20.0];
        // Within 1.5 x the noise: fits.
        assert_eq!(linear_model_misfit(&fit(11.0, 0.02, 20.0, 1.2), band, &cfg), None);
        // 3 x the noise inside the band: a non-linear part, reported (flagged later).
        assert_eq!(linear_model_misfit(&fit(11.0, 0.02, 20.0, 3.0), band, &cfg), None);
        // ... unless non-linear misfits are not reported.
        let strict = DetectConfig { report_nonlinear_misfits: false, ..cfg };
        assert_eq!(
            linear_model_misfit(&fit(11.0, 0.02, 20.0, 3.0), band, &strict),
            Some(Rejection::Misfit { residual_ratio: 3.0, cut_by_band_edge: false })
        );
        // Its window (19 Hz +- 10 %) cut by the band's top: model mismatch.
        assert_eq!(
            linear_model_misfit(&fit(19.0, 0.02, 20.0, 3.0), band, &cfg),
            Some(Rejection::Misfit { residual_ratio: 3.0, cut_by_band_edge: true })
        );
    }

    #[test]
    fn a_masked_window_takes_no_part_in_the_scan() {
        let mut w = vec![vec![1.0; 6], vec![2.0; 6]];
        mask_window(&mut w, 2..4);
        assert_eq!(w[0], [1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
        assert_eq!(w[1], [2.0, 2.0, 0.0, 0.0, 2.0, 2.0]);
        // A window reaching past the grid is clipped to it.
        mask_window(&mut w, 5..9);
        assert_eq!(w[0], [1.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn subtracting_a_fit_removes_its_resonance() {
        let freq = grid();
        let y = resonances(&freq, &[(0.5, 11.0, 0.02)]);
        let w = vec![1.0; freq.len()];
        let f = fit_at(&freq, &[FitChannel { y: &y, weight: &w }], 11.0, 0.02, window_range(&freq, 11.0, 0.1)).unwrap().unwrap();
        let mut work = vec![y.clone()];
        subtract(&mut work, &f, &freq);
        let peak = freq.iter().position(|&f| f >= 11.0).unwrap();
        assert!(work[0][peak].norm() < 1e-6 * y[peak].norm(), "{} of {}", work[0][peak].norm(), y[peak].norm());
    }
}
