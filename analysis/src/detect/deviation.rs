//! Deviation curves ([`Deviations`]): per channel, how the run's FRF departs from the
//! baselines' on the analysis grid, with its noise and the weights of the fit.
//!
//! Channels the baseline moves ("coupled") deviate by `1/H_base - 1/H_run`, the others by
//! `H_run - H_base`, and the wrench DOFs by the apparent-mass difference
//! `Delta M = -(S_run - S_base) / w^2` (kg). Noise per bin from the first difference (one
//! baseline) or also from the baselines' spread (several), bounded below by the local level
//! and a repeatability floor.

use super::comparison::Comparison;
use super::config::DetectConfig;
use super::report::{ChannelCurves, ChannelPhase, DeltaMassCurve};
use crate::channels::WRENCH_CHANNELS;
use crate::compare::{complex_mean_variance, correct_clipped_bottom, magnitude_band, robust_level_variance, robust_noise_variance};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Smallest magnitude divided by (keeps ratios finite).
pub(super) const TINY: f64 = 1e-300;

/// The deviation of one channel.
pub(super) struct Deviation {
    /// Channel name (pose, leg or wrench DOF).
    pub name: String,
    /// The baseline moves this channel: its deviation is the difference of inverse FRFs.
    pub coupled: bool,
    /// A wrench DOF: its deviation is the apparent-mass difference.
    pub wrench: bool,
    /// The deviation as a new resonance shows it.
    pub y_new: Vec<Complex64>,
    /// The deviation as a vanished resonance shows it (`-y_new`).
    pub y_van: Vec<Complex64>,
    /// The plain difference `H_run - H_base` (`Delta M` for a wrench DOF).
    pub raw: Vec<Complex64>,
    /// Fit weight per bin (inverse noise variance).
    pub weight: Vec<f64>,
    /// The run's FRF.
    pub h_run: Vec<Complex64>,
    /// The baselines' mean FRF.
    pub h_base: Vec<Complex64>,
    /// The plot-ready curves of the channel.
    pub curves: ChannelCurves,
}

impl Deviation {
    /// The deviation in the direction of a new (`vanished` false) or a vanished resonance.
    pub(super) fn y(&self, vanished: bool) -> &[Complex64] {
        if vanished { &self.y_van } else { &self.y_new }
    }
}

/// The deviations of every pose, leg and wrench channel, on the grid `freq`.
pub(super) struct Deviations {
    /// Grid frequencies in Hz.
    pub freq: Vec<f64>,
    /// Pose and leg channels in the run's order, then the wrench DOFs (with a bench model).
    pub list: Vec<Deviation>,
}

impl Deviations {
    /// The deviation curves of a comparison.
    pub(super) fn new(cmp: &Comparison<'_>, cfg: &DetectConfig) -> Self {
        let grid = &cmp.band.grid;
        let freq = grid.freq_hz.clone();
        let nb = cmp.baseline_count();
        let (runs, bases) = (&cmp.run_spectra, &cmp.baselines);
        let mut list = Vec::new();
        for (ci, (name, spec)) in runs.chans.iter().enumerate() {
            let h_run = grid.frf(spec, &runs.ref_spec);
            let hb = bases.iter().map(|b| grid.frf(&b.spectra.chans[ci].1, &b.spectra.ref_spec)).collect();
            list.push(Deviation::new(name.clone(), h_run, hb, false, &freq, nb, cfg));
        }
        if let Some(wr) = &runs.wrench {
            for (d, spec) in wr.iter().enumerate() {
                let s_run = grid.frf(spec, &runs.driven_spec);
                let hb = bases.iter().filter_map(|b| b.spectra.wrench.as_ref().map(|w| grid.frf(&w[d], &b.spectra.driven_spec))).collect();
                list.push(Deviation::new(WRENCH_CHANNELS[d].to_string(), s_run, hb, true, &freq, nb, cfg));
            }
        }
        Self { freq, list }
    }

    /// Index of the channel `name`.
    pub(super) fn index(&self, name: &str) -> Option<usize> {
        self.list.iter().position(|d| d.name == name)
    }

    /// The apparent-mass difference of each wrench DOF.
    pub(super) fn delta_mass(&self) -> Vec<DeltaMassCurve> {
        self.list
            .iter()
            .filter(|d| d.wrench)
            .map(|d| DeltaMassCurve {
                dof: d.name.clone(),
                re: d.raw.iter().map(|v| v.re).collect(),
                im: d.raw.iter().map(|v| v.im).collect(),
            })
            .collect()
    }

    /// The phase of every channel's run and baseline FRF, with its run's coherence from
    /// `coherence` (name, values on the grid; empty for a channel not there).
    pub(super) fn phases(&self, coherence: &[(String, Vec<f64>)]) -> Vec<ChannelPhase> {
        self.list
            .iter()
            .map(|d| ChannelPhase {
                name: d.name.clone(),
                run_phase_rad: d.h_run.iter().map(|h| h.arg()).collect(),
                baseline_phase_rad: d.h_base.iter().map(|h| h.arg()).collect(),
                coherence: coherence.iter().find(|(n, _)| *n == d.name).map(|(_, c)| c.clone()).unwrap_or_default(),
            })
            .collect()
    }

    /// The plot-ready curves of every channel.
    pub(super) fn into_curves(self) -> Vec<ChannelCurves> {
        self.list.into_iter().map(|d| d.curves).collect()
    }
}

impl Deviation {
    /// The deviation of channel `name` from its run FRF `h_run` and the baselines' `hb` on the
    /// grid `freq`; `nb` baselines in all.
    fn new(name: String, h_run: Vec<Complex64>, hb: Vec<Vec<Complex64>>, wrench: bool, freq: &[f64], nb: f64, cfg: &DetectConfig) -> Self {
        let (h_base, spread) = complex_mean_variance(&hb);
        let raw = difference(&h_run, &h_base, freq, wrench);
        // Only the pose and leg channels can be coupled (the wrench needs no raw noise).
        let raw_noise = (!wrench).then(|| noise_variance(&raw, freq, cfg));
        // |H_base| and |H_run| once: the tests below and the curves all read them.
        let base_mag: Vec<f64> = h_base.iter().map(|h| h.norm()).collect();
        let run_mag: Vec<f64> = h_run.iter().map(|h| h.norm()).collect();
        let coupled =
            raw_noise.as_ref().is_some_and(|nz| upper_median(base_mag.clone()) > cfg.coupled_snr * upper_median(nz.clone()).sqrt());
        // Coupled channels: difference of inverse FRFs, 1/H_base - 1/H_run. For a driven DOF
        // this equals w^2 Delta M / Z_servo (Z_servo smooth), i.e. c D(f) with a slowly varying
        // c, free of the servo-mode shift that the plain ratio shows above the part's frequency.
        let y_new: Vec<Complex64> = if coupled { h_run.iter().zip(&h_base).map(|(r, b)| 1.0 / b - 1.0 / r).collect() } else { raw.clone() };
        let y_van: Vec<Complex64> = y_new.iter().map(|v| -v).collect();
        // An uncoupled channel's deviation is `raw` itself: its noise is already known.
        let mut var = match raw_noise {
            Some(v) if !coupled => v,
            _ => noise_variance(&y_new, freq, cfg),
        };
        let kind = Kind { wrench, coupled };
        raise_to_local_level(&mut var, &y_new, freq, cfg);
        if hb.len() > 1 {
            raise_to_spread(&mut var, &spread, &h_base, freq, nb, kind);
        }
        raise_to_repeatability(&mut var, &base_mag, freq, kind, cfg);
        let weight = weights(&var);
        let band = (hb.len() > 1).then(|| magnitude_band(&hb, cfg.band_k_sigma));
        let curves = ChannelCurves {
            name: name.clone(),
            coupled,
            ratio_magnitude: run_mag.iter().zip(&base_mag).map(|(r, b)| r / b.max(TINY)).collect(),
            run_magnitude: run_mag,
            baseline_magnitude: base_mag,
            band_lower: band.as_ref().map(|b| b.lower.clone()),
            band_upper: band.map(|b| b.upper),
            noise_sigma: var.iter().map(|v| v.sqrt()).collect(),
        };
        Self { name, coupled, wrench, y_new, y_van, raw, weight, h_run, h_base, curves }
    }
}

/// What a channel's deviation is made of (it sets the scale of its noise terms).
#[derive(Clone, Copy)]
struct Kind {
    wrench: bool,
    coupled: bool,
}

/// `H_run - H_base`, or for a wrench DOF `Delta M = -(S_run - S_base) / w^2`.
fn difference(h_run: &[Complex64], h_base: &[Complex64], freq: &[f64], wrench: bool) -> Vec<Complex64> {
    if wrench {
        h_run.iter().zip(h_base).zip(freq).map(|((r, b), f)| -(r - b) / (2.0 * PI * f).powi(2)).collect()
    } else {
        h_run.iter().zip(h_base).map(|(r, b)| r - b).collect()
    }
}

/// The running noise estimate of a deviation curve `y` on the grid `freq`, its bottom end corrected
/// for the noise's trend along frequency ([`correct_clipped_bottom`]).
fn noise_variance(y: &[Complex64], freq: &[f64], cfg: &DetectConfig) -> Vec<f64> {
    let mut var = robust_noise_variance(y, cfg.noise_half_window);
    correct_clipped_bottom(&mut var, freq, cfg.noise_half_window);
    var
}

/// Sweep errors are correlated along frequency: the local level of the deviation (robust to a
/// narrow resonance, its bottom end corrected like the noise's) bounds the noise from below
/// (`level_half_window` 0: off).
fn raise_to_local_level(var: &mut [f64], y: &[Complex64], freq: &[f64], cfg: &DetectConfig) {
    if cfg.level_half_window > 0 {
        let mut level = robust_level_variance(y, cfg.level_lag, cfg.level_half_window);
        correct_clipped_bottom(&mut level, freq, cfg.level_half_window);
        for (v, l) in var.iter_mut().zip(level) {
            *v = v.max(l);
        }
    }
}

/// Several baselines: their spread (scaled to the deviation's unit) bounds the noise from below.
fn raise_to_spread(var: &mut [f64], spread: &[f64], h_base: &[Complex64], freq: &[f64], nb: f64, kind: Kind) {
    for j in 0..var.len() {
        let mut s = spread[j] * (1.0 + 1.0 / nb);
        if kind.wrench {
            s /= (2.0 * PI * freq[j]).powi(4);
        } else if kind.coupled {
            s /= h_base[j].norm_sqr().powi(2).max(TINY);
        }
        var[j] = var[j].max(s);
    }
}

/// Repeatability floor: run-to-run variability one baseline cannot reveal (a fraction of
/// `|1/H_base|`, or of the baseline apparent mass for a wrench DOF).
fn raise_to_repeatability(var: &mut [f64], base_mag: &[f64], freq: &[f64], kind: Kind, cfg: &DetectConfig) {
    for j in 0..var.len() {
        let scale = if kind.wrench {
            base_mag[j] / (2.0 * PI * freq[j]).powi(2)
        } else if kind.coupled {
            1.0 / base_mag[j].max(TINY)
        } else {
            0.0
        };
        var[j] = var[j].max((cfg.repeatability_floor_rel * scale).powi(2));
    }
}

/// Fit weights `1 / var`, the variance floored at 1e-3 of its median.
fn weights(var: &[f64]) -> Vec<f64> {
    let floor = (upper_median(var.to_vec()) * 1e-3).max(TINY);
    var.iter().map(|v| 1.0 / v.max(floor)).collect()
}

/// The element at index `len / 2` of `v` sorted in `total_cmp` order (by selection, O(len)).
///
/// # Panics
/// If `v` is empty.
fn upper_median(mut v: Vec<f64>) -> f64 {
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The baselines' spread as a noise floor, by hand, with 3 baselines (factor 4/3): a pose
    /// DOF keeps the spread, a wrench DOF takes it into kg^2 by `w^4` (at 10 Hz,
    /// `(2 pi 10)^4 = 1.5585e7`), a coupled channel by `|H_base|^4`; a larger variance stays.
    #[test]
    fn the_baselines_spread_raises_the_variance_in_its_unit() {
        let freq = [10.0];
        let h = [Complex64::new(2.0, 0.0)];
        let run = |spread: f64, var: f64, wrench: bool, coupled: bool| {
            let mut v = [var];
            raise_to_spread(&mut v, &[spread], &h, &freq, 3.0, Kind { wrench, coupled });
            v[0]
        };
        assert_eq!(run(3.0, 0.0, false, false), 4.0);
        let w4 = (2.0 * PI * 10.0f64).powi(4);
        assert_eq!(run(3e6, 0.0, true, false), 4e6 / w4);
        assert_eq!(run(3.0, 0.0, false, true), 4.0 / 16.0);
        assert_eq!(run(3.0, 5.0, false, false), 5.0);
    }

    /// The local level raises the noise where the deviation's level is above it, and
    /// `level_half_window` 0 turns it off: the variance is left as it was.
    #[test]
    fn the_local_level_raises_the_noise_unless_turned_off() {
        let freq: Vec<f64> = (0..400).map(|k| 2.0 * 1.005f64.powi(k)).collect();
        let y: Vec<Complex64> = (0..400).map(|k| Complex64::new((1.7 * k as f64).sin(), (2.3 * k as f64).cos())).collect();
        let var0 = vec![1e-6; freq.len()];
        let mut on = var0.clone();
        raise_to_local_level(&mut on, &y, &freq, &DetectConfig::default());
        assert!(on.iter().all(|v| *v > 1e-3), "{:?}", &on[..4]);
        let mut off = var0.clone();
        raise_to_local_level(&mut off, &y, &freq, &DetectConfig { level_half_window: 0, ..DetectConfig::default() });
        assert_eq!(off, var0);
    }

    #[test]
    fn weights_are_inverse_variances_above_a_floor() {
        assert_eq!(upper_median(vec![3.0, 1.0, 2.0, 5.0]), 3.0);
        // Median 2: the floor is 2e-3.
        let w = weights(&[1e-6, 2.0, 4.0]);
        assert_eq!(w, [1.0 / 2e-3, 0.5, 0.25]);
    }

    #[test]
    fn the_noise_is_raised_to_the_repeatability_floor() {
        let cfg = DetectConfig::default();
        let freq = [1.0 / (2.0 * PI), 2.0 / (2.0 * PI)];
        // Wrench: 1 % of |S_base| / w^2 (w = 1, 2 rad/s).
        let mut var = vec![0.0; 2];
        raise_to_repeatability(&mut var, &[4.0, 8.0], &freq, Kind { wrench: true, coupled: false }, &cfg);
        assert!((var[0] - 0.04f64.powi(2)).abs() < 1e-15 && (var[1] - 0.02f64.powi(2)).abs() < 1e-15, "{var:?}");
        // Coupled: 1 % of 1 / |H_base|; uncoupled: no floor.
        let mut var = vec![0.0; 2];
        raise_to_repeatability(&mut var, &[0.5, 0.25], &freq, Kind { wrench: false, coupled: true }, &cfg);
        assert!((var[0] - 0.02f64.powi(2)).abs() < 1e-15 && (var[1] - 0.04f64.powi(2)).abs() < 1e-15, "{var:?}");
        let mut var = vec![1e-9; 2];
        raise_to_repeatability(&mut var, &[0.5, 0.25], &freq, Kind { wrench: false, coupled: false }, &cfg);
        assert_eq!(var, [1e-9; 2]);
    }
}
