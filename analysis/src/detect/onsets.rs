//! Onsets: when each part came loose. The change point of the driven-wrench residual
//! ([`crate::onset`]) when it is significant, else a free-decay burst in the residual's
//! spectrogram that the change-point model does not contradict ([`combine_onsets`]). No onset
//! is estimated for a finding the linear model does not fit: both models assume a linear part.

use super::characterise::Characterised;
use super::comparison::Comparison;
use super::config::DetectConfig;
use crate::error::Result;
use crate::hilbert::Instantaneous;
use crate::onset::{OnsetSignals, OnsetTracks, PartSignature, ResidualBlocks};
use crate::spectrum::{SpectrumAnalyzer, fast_len};
use crate::stft::stft;
use crate::window::WindowKind;
use std::f64::consts::PI;

/// Sets the onset of each finding of `found`.
pub(super) fn estimate_onsets(
    an: &mut SpectrumAnalyzer,
    found: &mut [Characterised],
    cmp: &Comparison<'_>,
    cfg: &DetectConfig,
) -> Result<()> {
    if found.iter().all(|c| c.misfit) {
        return Ok(());
    }
    let residual = pose_residual(cmp);
    let fs = cmp.sample_rate_hz();
    for c in found.iter_mut().filter(|c| !c.misfit) {
        let (fn_hz, zeta) = (c.finding.frequency_hz, c.finding.damping_ratio);
        c.finding.onset_s = free_decay_onset(an, &residual, fs, &cmp.band.inst, fn_hz, zeta, cfg.onset_power_ratio)?;
    }
    change_point_onsets(found, cmp, cfg)
}

/// The driven pose DOF of the run minus the baselines' mean.
fn pose_residual(cmp: &Comparison<'_>) -> Vec<f64> {
    let nb = cmp.baseline_count();
    let mut e = cmp.run.driven_time.clone();
    for b in &cmp.baselines {
        for (v, w) in e.iter_mut().zip(&b.prepared.driven_time) {
            *v -= w / nb;
        }
    }
    e
}

/// The change-point onset of each part with a signature (the other parts held loose from the
/// start), combined with its free-decay onset ([`combine_onsets`]). Needs the driven wrench as
/// a time series (a bench model).
fn change_point_onsets(found: &mut [Characterised], cmp: &Comparison<'_>, cfg: &DetectConfig) -> Result<()> {
    let Some(wrench_run) = cmp.run_spectra.driven_wrench_time.as_deref() else {
        return Ok(());
    };
    if !found.iter().any(|c| c.signature.is_some() && !c.misfit) {
        return Ok(());
    }
    // The baselines' mean driven wrench and pose, and which samples are inside the sweep.
    let (n, nb) = (cmp.run.driven_time.len(), cmp.baseline_count());
    let mean = |series: Vec<Option<&[f64]>>| -> Vec<f64> {
        let mut m = vec![0.0; n];
        for x in series.into_iter().flatten() {
            m.iter_mut().zip(x).for_each(|(a, v)| *a += v / nb);
        }
        m
    };
    let in_sweep = cmp.band.in_sweep(cfg.envelope_threshold);
    let wrench_base = mean(cmp.baselines.iter().map(|b| b.spectra.driven_wrench_time.as_deref()).collect());
    let pose_base = mean(cmp.baselines.iter().map(|b| Some(b.prepared.driven_time.as_slice())).collect());
    let inst = &cmp.band.inst;
    let s = OnsetSignals {
        sample_rate_hz: cmp.sample_rate_hz(),
        wrench_run,
        wrench_base: &wrench_base,
        pose_run: &cmp.run.driven_time,
        pose_base: &pose_base,
        phase_rad: &inst.phase_rad,
        phasor: Some(&inst.phasor),
        freq_hz: &inst.freq_hz,
        in_sweep: &in_sweep,
    };
    let tracks = OnsetTracks::new(&s, &cfg.onset_change)?;
    let signatures: Vec<Option<PartSignature>> = found.iter().map(|c| c.signature).collect();
    for (k, c) in found.iter_mut().enumerate() {
        let Some(part) = c.signature.filter(|_| !c.misfit) else { continue };
        let others: Vec<PartSignature> = (0..signatures.len()).filter(|&j| j != k).filter_map(|j| signatures[j]).collect();
        let blocks = tracks.residual_blocks(&part, &others, [cmp.band.lo, cmp.band.hi], &cfg.onset_change);
        c.finding.onset_s = combine_onsets(&blocks, c.finding.onset_s, cfg.onset_change.min_llr);
    }
    Ok(())
}

/// The reported onset: the change point of the driven-wrench residual ([`crate::onset`]) when
/// both its log-likelihood ratios reach `min_llr` (rigid before it against loose from the start,
/// and loose after it against never loose); otherwise the free-decay onset ([`free_decay_onset`]), unless
/// the residual before it already shows the part loose (`LLR(t) < -min_llr`).
pub(super) fn combine_onsets(blocks: &ResidualBlocks, free_decay: Option<f64>, min_llr: f64) -> Option<f64> {
    if let Some(cp) = blocks.change_point()
        && cp.llr >= min_llr
        && cp.presence_llr >= min_llr
    {
        return Some(cp.onset_s);
    }
    free_decay.filter(|&t| blocks.llr_at(t) >= -min_llr)
}

/// Onset of a part that came loose mid-test. The loose-from-start (time-invariant) hypothesis
/// predicts residual energy at `fn` only while the sweep (or its 1/2, 1/3 sub-harmonics) is near
/// `fn` and during the ringing after; a part coming loose drops onto its spring and rings at
/// `fn` (free decay) wherever the sweep is. The statistic is the strongest off-sweep-line STFT
/// energy of the run-minus-baseline residual in the `fn` band over its median; above
/// `power_ratio` the onset model is accepted and the onset time is that burst's start.
fn free_decay_onset(
    an: &mut SpectrumAnalyzer,
    residual: &[f64],
    fs: f64,
    inst: &Instantaneous,
    fn_hz: f64,
    zeta: f64,
    power_ratio: f64,
) -> Result<Option<f64>> {
    let dur = residual.len() as f64 / fs;
    let frame_s = (6.0 / fn_hz).max(1.0).min(dur / 8.0);
    // A fast FFT length (a frame of 333 samples, 9 x 37, needs Rader's algorithm).
    let frame = fast_len((frame_s * fs).round() as usize);
    if frame < 8 || frame > residual.len() {
        return Ok(None);
    }
    let frame_s = frame as f64 / fs;
    let hop = (frame / 4).max(1);
    let sg = stft(an, residual, fs, frame, hop, WindowKind::Hann)?;
    let dfs = sg.df_hz;
    let bw = (2.0 * zeta * fn_hz).max(dfs);
    let k0 = ((fn_hz - bw) / dfs).floor().max(0.0) as usize;
    let k1 = ((fn_hz + bw) / dfs).ceil() as usize;
    let guard = 2.0 * dfs + 2.0 * zeta * fn_hz;
    let ring = ((5.0 / (2.0 * PI * fn_hz * zeta) + frame_s) * fs) as usize;
    let mut energy = Vec::new();
    let mut extrema = crate::sliding::SlidingMinMax::new(&inst.freq_hz);
    for (fi, mags) in sg.magnitude.iter().enumerate() {
        let start = fi * hop;
        let a = start.saturating_sub(frame + ring);
        let b = (start + 2 * frame).min(inst.freq_hz.len());
        let (fmin, fmax) = extrema.range(a, b);
        let on_line = (1..=3).any(|k| {
            let (l, h) = (k as f64 * fmin - guard, k as f64 * fmax + guard);
            fn_hz >= l && fn_hz <= h
        });
        if !on_line {
            let e: f64 = mags[k0.min(mags.len())..(k1 + 1).min(mags.len())].iter().map(|m| m * m).sum();
            energy.push((sg.times_s[fi], e));
        }
    }
    if energy.len() < 8 {
        return Ok(None);
    }
    let mut es: Vec<f64> = energy.iter().map(|e| e.1).collect();
    es.sort_by(f64::total_cmp);
    let median = es[es.len() / 2].max(1e-300);
    let (t, emax) = energy.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((0.0, 0.0));
    if emax / median < power_ratio {
        return Ok(None);
    }
    let tau = 1.0 / (2.0 * PI * fn_hz * zeta);
    Ok(Some((t - 0.5 * tau.min(0.5 * frame_s)).max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustfft::num_complex::Complex64;

    /// Blocks 0.5 s, 1.5 s, ...: prediction 1, variance 0.25, measured 0 before `t0` and 1 after
    /// (each rigid block is worth +4 for "loose from t0", each loose one -4).
    fn blocks(t0: f64) -> ResidualBlocks {
        crate::onset::tests::blocks(t0, 1.0)
    }

    #[test]
    fn issue3_onset_from_the_change_point_or_an_uncontradicted_free_decay() {
        // Change point at 7 s: LLR 28 >= 20, presence 13 x 4 = 52: reported, the free decay ignored.
        assert_eq!(combine_onsets(&blocks(7.0), Some(30.0), 20.0), Some(7.0));
        // At 3 s the change point is too weak (LLR 12): the free decay at 3.2 s stands (LLR 12 there).
        assert_eq!(combine_onsets(&blocks(3.0), Some(3.2), 20.0), Some(3.2));
        // Loose from the start: a free-decay "onset" at 10 s is contradicted (LLR -40): none.
        assert_eq!(combine_onsets(&blocks(0.0), Some(10.0), 20.0), None);
        assert_eq!(combine_onsets(&blocks(0.0), None, 20.0), None);
    }

    /// A free decay off the sweep line: a 0-18 Hz sweep over 90 s (0.2 Hz/s) at 100 Hz, and a
    /// part at 13 Hz (2 %, decay time 0.61 s) that drops onto its spring at 10 s, when the
    /// sweep is near 2 Hz (its harmonics up to the third stay below 9.3 Hz). The burst's
    /// start is the onset; noise alone, or the same burst while the sweep passes 13 Hz (65 s,
    /// what the loose-from-start model predicts), gives none.
    #[test]
    fn a_free_decay_off_the_sweep_line_is_an_onset() {
        let fs = 100.0;
        let n = 9000;
        let freq_hz: Vec<f64> = (0..n).map(|i| 0.2 * i as f64 / fs).collect();
        let inst = Instantaneous { envelope: vec![1.0; n], phase_rad: vec![0.0; n], freq_hz, phasor: vec![Complex64::new(1.0, 0.0); n] };
        let (fn_hz, zeta) = (13.0, 0.02);
        let tau = 1.0 / (2.0 * PI * fn_hz * zeta);
        let mut rng = 7u64;
        let mut noise = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            1e-3 * ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
        };
        let series = |t0: Option<f64>, noise: &mut dyn FnMut() -> f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    let t = i as f64 / fs;
                    let burst = t0.filter(|&t0| t >= t0).map_or(0.0, |t0| (-(t - t0) / tau).exp() * (2.0 * PI * fn_hz * (t - t0)).sin());
                    burst + noise()
                })
                .collect()
        };
        let mut an = SpectrumAnalyzer::new();
        let with = series(Some(10.0), &mut noise);
        let onset = free_decay_onset(&mut an, &with, fs, &inst, fn_hz, zeta, 30.0).unwrap().unwrap();
        assert!((onset - 10.0).abs() < 0.7, "{onset}");
        let quiet = series(None, &mut noise);
        assert_eq!(free_decay_onset(&mut an, &quiet, fs, &inst, fn_hz, zeta, 30.0).unwrap(), None);
        let on_line = series(Some(65.0), &mut noise);
        assert_eq!(free_decay_onset(&mut an, &on_line, fs, &inst, fn_hz, zeta, 30.0).unwrap(), None);
        // The onset is the burst's frame time less half the decay time (0.61 s here, capped
        // at a quarter frame: 0.25 s); with 5 % damping (decay 0.245 s) the frame time less
        // 0.122 s. The frames are 1 s (100 samples, 1 Hz bins) every 0.25 s.
        let frames = stft(&mut an, &with, fs, 100, 25, WindowKind::Hann).unwrap().times_s;
        let on_grid = |t: f64| frames.iter().any(|&g| (g - t).abs() < 1e-9);
        assert!(on_grid(onset + 0.25), "{onset}");
        let damped = 0.05;
        let tau5 = 1.0 / (2.0 * PI * fn_hz * damped);
        let onset5 = free_decay_onset(&mut an, &with, fs, &inst, fn_hz, damped, 30.0).unwrap().unwrap();
        assert!(on_grid(onset5 + 0.5 * tau5) && (onset5 - 10.0).abs() < 0.7, "{onset5}");
    }
}
