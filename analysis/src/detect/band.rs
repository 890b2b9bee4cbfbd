//! The swept band: the top of the sweep from the command ([`max_sweep_freq`]), the analysed
//! band and its frequency grid from the decimated reference ([`swept_band`]), and the warning
//! of a fit cut by the band's edge ([`band_edge_warning`]).

use super::config::DetectConfig;
use crate::compare::FrequencyGrid;
use crate::error::{AnalysisError, Result};
use crate::hilbert::{Instantaneous, instantaneous};
use crate::resonance::ResonanceFitConfig;
use crate::spectrum::{SpectrumAnalyzer, fast_len_at_most};

/// Highest frequency of a sweep from its zero crossings (99th percentile of half-period rates).
pub(super) fn max_sweep_freq(x: &[f64], fs: f64) -> Option<f64> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut last: Option<f64> = None;
    let mut rates = Vec::new();
    for (i, (&p, &q)) in x.iter().zip(x.iter().skip(1)).enumerate() {
        let (a, b) = (p - mean, q - mean);
        if (a < 0.0) != (b < 0.0) && a != b {
            let t = i as f64 + a / (a - b);
            if let Some(l) = last {
                rates.push(fs / (2.0 * (t - l)));
            }
            last = Some(t);
        }
    }
    if rates.len() < 4 {
        return None;
    }
    rates.sort_by(f64::total_cmp);
    Some(rates[(rates.len() * 99) / 100])
}

/// The swept band of a prepared recording's reference and its frequency grid.
pub(super) struct SweptBand {
    /// The reference's instantaneous envelope, phase and frequency (Hilbert).
    pub inst: Instantaneous,
    /// The envelope's maximum.
    pub env_max: f64,
    /// Lower end of the analysed band, in Hz.
    pub lo: f64,
    /// Upper end, in Hz.
    pub hi: f64,
    /// The log-spaced analysis grid over `lo..hi`.
    pub grid: FrequencyGrid,
}

impl SweptBand {
    /// Spectrum bins the analysis needs: up to the grid's last (the FRFs use nothing above).
    pub(super) fn bins(&self) -> usize {
        self.grid.groups.last().map_or(0, |g| g.1)
    }

    /// Whether each sample of the reference is inside the sweep (its envelope at least
    /// `envelope_threshold` of the maximum).
    pub(super) fn in_sweep(&self, envelope_threshold: f64) -> Vec<bool> {
        self.inst.envelope.iter().map(|e| *e >= envelope_threshold * self.env_max).collect()
    }
}

/// Swept band from the decimated reference `reference` (at `fs` Hz; `n` samples in the
/// recording's decimated series) by its Hilbert instantaneous frequency where the envelope is
/// at least `envelope_threshold` of its maximum, shrunk by `band_margin_rel`, and above
/// `min_band_fraction` of the top (of `design_top_hz`, the sweep as designed, for a record
/// cut short by a loss of control).
pub(super) fn swept_band(
    an: &mut SpectrumAnalyzer,
    reference: &[f64],
    fs: f64,
    n: usize,
    design_top_hz: Option<f64>,
    cfg: &DetectConfig,
) -> Result<SweptBand> {
    if n < 64 {
        return Err(AnalysisError::TooShort { len: n, min: 64 });
    }
    let len = fast_len_at_most(n);
    let inst = instantaneous(an, reference, fs)?;
    let env_max = inst.envelope.iter().fold(0.0f64, |a, &b| a.max(b));
    let mut fin: Vec<f64> = inst
        .freq_hz
        .iter()
        .zip(&inst.envelope)
        .filter(|(f, e)| **e >= cfg.envelope_threshold * env_max && **f > 0.0)
        .map(|(f, _)| *f)
        .collect();
    if fin.len() < 16 {
        return Err(AnalysisError::NoExcitation);
    }
    fin.sort_by(f64::total_cmp);
    let hi = fin[fin.len() - 1 - fin.len() / 100] * (1.0 - cfg.band_margin_rel);
    // Below a fraction of the top frequency the dynamic stiffness is all static stiffness
    // and drift, and the apparent mass (S / w^2) only amplifies them: not analysed. The
    // fraction is of the sweep as designed: a record cut short by a loss of control keeps
    // the low limit of the full sweep.
    let lo = (fin[fin.len() / 100] * (1.0 + cfg.band_margin_rel)).max(cfg.min_band_fraction * design_top_hz.unwrap_or(hi).max(hi));
    let df = fs / len as f64;
    let k_lo = (lo / df).ceil() as usize;
    let k_hi = ((hi / df).floor() as usize).min(len / 2);
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || k_hi <= k_lo + 16 {
        return Err(AnalysisError::InvalidParameter { name: "band", reason: format!("swept band {lo:.3}..{hi:.3} Hz too narrow") });
    }
    let grid = FrequencyGrid::log_spaced(df, k_lo, k_hi, cfg.grid_step_rel);
    Ok(SweptBand { inst, env_max, lo, hi, grid })
}

/// The warning of a finding whose fit window (`fn (1 +- hw)`, see
/// [`ResonanceFitConfig::half_width_rel`]) is cut by an end of the analysed band `[lo, hi]`:
/// the part's resonance is only partly inside what the sweep characterises, so its frequency
/// and damping are biased (a 17 Hz part on a 0-18 Hz sweep is fitted at 16.76 Hz).
pub(super) fn band_edge_warning(fn_hz: f64, zeta: f64, band_hz: [f64; 2], fit: &ResonanceFitConfig) -> Option<String> {
    let hw = fit.half_width_rel(zeta);
    if fn_hz * (1.0 + hw) > band_hz[1] {
        Some(format!(
            "near the top of the analysed band ({:.2} Hz): frequency and damping unreliable; sweep past {:.1} Hz",
            band_hz[1],
            fn_hz * (1.0 + hw)
        ))
    } else if fn_hz * (1.0 - hw) < band_hz[0] {
        Some(format!(
            "near the bottom of the analysed band ({:.2} Hz): frequency and damping unreliable; start the sweep below {:.1} Hz",
            band_hz[0],
            fn_hz * (1.0 - hw)
        ))
    } else {
        None
    }
}

/// Whether the fit window of `fn (1 +- hw)` reaches past an end of `band_hz` (the condition
/// of [`band_edge_warning`], without its message).
pub(super) fn cut_by_band_edge(fn_hz: f64, zeta: f64, band_hz: [f64; 2], fit: &ResonanceFitConfig) -> bool {
    let hw = fit.half_width_rel(zeta);
    fn_hz * (1.0 + hw) > band_hz[1] || fn_hz * (1.0 - hw) < band_hz[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_edge_warning_when_the_fit_window_is_cut() {
        let fit = ResonanceFitConfig::default();
        // zeta 0.02: window +-10 %.
        let top = band_edge_warning(16.76, 0.02, [1.7, 17.1], &fit).unwrap();
        assert!(top.starts_with("near the top of the analysed band (17.10 Hz)"), "{top}");
        assert!(band_edge_warning(17.0, 0.02, [2.0, 19.0], &fit).is_none());
        let bottom = band_edge_warning(2.0, 0.02, [1.9, 17.1], &fit).unwrap();
        assert!(bottom.starts_with("near the bottom"), "{bottom}");
        for (f, band) in [(16.76, [1.7, 17.1]), (17.0, [2.0, 19.0]), (2.0, [1.9, 17.1]), (f64::NAN, [1.0, 2.0])] {
            assert_eq!(cut_by_band_edge(f, 0.02, band, &fit), band_edge_warning(f, 0.02, band, &fit).is_some(), "{f}");
        }
    }

    #[test]
    fn top_of_a_sampled_sine_sweep() {
        // 1-10 Hz linear over 20 s at 1 kHz: the 99th percentile of the half-period rates is
        // within 1 % of the top.
        let fs = 1000.0;
        let x: Vec<f64> = (0..20_000).map(|i| i as f64 / fs).map(|t| (2.0 * std::f64::consts::PI * (t + 0.225 * t * t)).sin()).collect();
        let top = max_sweep_freq(&x, fs).unwrap();
        assert!((top - 9.9).abs() < 0.15, "{top}");
        assert_eq!(max_sweep_freq(&[0.0, 1.0, -1.0], fs), None);
    }

    /// The swept band of a 1-10 Hz linear sweep over 40 s at 100 Hz: the top is the 99th
    /// percentile of the instantaneous frequency (9.91 Hz; the Hilbert transform's ends add 2 %)
    /// less the 5 % margin, the bottom the
    /// larger of the 1st percentile plus 5 % and a tenth of the top, and the grid runs on the
    /// FFT's bins (`df = fs / len`) from the bottom to the top.
    #[test]
    fn swept_band_of_a_linear_sweep() {
        let fs = 100.0;
        let n = 4000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 / fs).map(|t| (2.0 * std::f64::consts::PI * (t + 0.1125 * t * t)).sin()).collect();
        let cfg = DetectConfig::default();
        let mut an = SpectrumAnalyzer::new();
        let b = swept_band(&mut an, &x, fs, n, None, &cfg).unwrap();
        assert!((b.hi / (9.91 * 0.95) - 1.0).abs() < 0.03, "{}", b.hi);
        assert!((b.lo / (1.09 * 1.05) - 1.0).abs() < 0.05, "{}", b.lo);
        let df = fs / fast_len_at_most(n) as f64;
        let (first, last) = (b.grid.groups[0].0, b.grid.groups[b.grid.groups.len() - 1].1);
        assert_eq!(first, (b.lo / df).ceil() as usize);
        assert!(last as f64 * df <= b.hi + df && last as f64 * df >= b.hi - 2.0 * df, "{last} {df} {}", b.hi);
        // A design top above the record's (a run cut short): the bottom follows the design.
        let cut = swept_band(&mut an, &x, fs, n, Some(30.0), &cfg).unwrap();
        assert!((cut.lo - 3.0).abs() < 1e-12, "{}", cut.lo);
    }

    /// A band whose ends are in order but which holds 16 bins or fewer is refused, naming it:
    /// 5 to 6 Hz over 4 s at 100 Hz is 0.25 Hz a bin, a handful of bins.
    #[test]
    fn a_band_of_too_few_bins_is_refused() {
        let fs = 100.0;
        let n = 400;
        let x: Vec<f64> = (0..n).map(|i| i as f64 / fs).map(|t| (2.0 * std::f64::consts::PI * (5.0 * t + 0.125 * t * t)).sin()).collect();
        let Err(err) = swept_band(&mut SpectrumAnalyzer::new(), &x, fs, n, None, &DetectConfig::default()) else {
            panic!("a band of a few bins was taken");
        };
        assert!(matches!(&err, AnalysisError::InvalidParameter { name: "band", reason } if reason.contains("too narrow")), "{err:?}");
    }

    /// The edge test is strict: a fit window that ends exactly on the band's end is not cut.
    #[test]
    fn a_window_ending_on_the_band_edge_is_not_cut() {
        let fit = ResonanceFitConfig::default();
        let (fn_hz, zeta) = (10.0, 0.02);
        let hw = fit.half_width_rel(zeta);
        let band = [fn_hz * (1.0 - hw), fn_hz * (1.0 + hw)];
        assert!(!cut_by_band_edge(fn_hz, zeta, band, &fit));
        assert!(band_edge_warning(fn_hz, zeta, band, &fit).is_none());
        assert!(cut_by_band_edge(fn_hz, zeta, [band[0] * 1.001, band[1]], &fit));
        assert!(cut_by_band_edge(fn_hz, zeta, [band[0], band[1] * 0.999], &fit));
    }
}
