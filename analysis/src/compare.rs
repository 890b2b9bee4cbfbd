//! Run-versus-baseline comparison helpers: log-spaced frequency grid, FRF averaging on it,
//! robust noise levels and the multi-baseline band.

use crate::sliding::SlidingMedian;
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// Groups of consecutive FFT bins forming a roughly log-spaced grid.
#[derive(Debug, Clone, PartialEq)]
pub struct FrequencyGrid {
    /// Centre frequency of each group in Hz (mean of its bin frequencies).
    pub freq_hz: Vec<f64>,
    /// FFT bin range `[start, end)` of each group.
    pub groups: Vec<(usize, usize)>,
}

impl FrequencyGrid {
    /// Groups bins `k_lo..=k_hi` (spacing `df_hz`) so that each group spans at least one bin and
    /// at least `rel_step` (e.g. 0.005) of its frequency.
    pub fn log_spaced(df_hz: f64, k_lo: usize, k_hi: usize, rel_step: f64) -> Self {
        let mut freq_hz = Vec::new();
        let mut groups = Vec::new();
        let mut k = k_lo.max(1);
        while k <= k_hi {
            let f = k as f64 * df_hz;
            let width = ((rel_step * f / df_hz).floor() as usize).max(1);
            let end = (k + width).min(k_hi + 1);
            groups.push((k, end));
            freq_hz.push(0.5 * (k + end - 1) as f64 * df_hz);
            k = end;
        }
        Self { freq_hz, groups }
    }

    /// Number of grid points.
    pub fn len(&self) -> usize {
        self.freq_hz.len()
    }

    /// True when the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.freq_hz.is_empty()
    }

    /// FRF `sum(Y conj X) / sum(|X|^2)` per group (an H1 estimate within each group).
    pub fn frf(&self, y: &[Complex64], x: &[Complex64]) -> Vec<Complex64> {
        self.groups
            .iter()
            .map(|&(a, b)| {
                let mut num = Complex64::new(0.0, 0.0);
                let mut den = 0.0;
                for k in a..b {
                    num += y[k] * x[k].conj();
                    den += x[k].norm_sqr();
                }
                if den > 0.0 { num / den } else { num }
            })
            .collect()
    }
}

/// Local noise variance `E|n|^2` of a complex curve per grid point, robustly from the first
/// difference: running median (over `2 half_window + 1` points) of `|y[j+1] - y[j]|^2`, divided
/// by `2 ln 2` (the median of `|dn|^2` for complex Gaussian noise of variance `sigma^2` is
/// `2 sigma^2 ln 2`). Smooth signal and isolated resonances barely affect the median.
pub fn robust_noise_variance(y: &[Complex64], half_window: usize) -> Vec<f64> {
    let n = y.len();
    if n < 2 {
        return vec![f64::INFINITY; n];
    }
    let d: Vec<f64> = (0..n - 1).map(|j| (y[j + 1] - y[j]).norm_sqr()).collect();
    // The window `[a, b)` only moves right: a sorted window updated incrementally.
    let mut median = SlidingMedian::new(&d);
    (0..n)
        .map(|j| {
            let b = (j + half_window + 1).min(d.len());
            let a = j.saturating_sub(half_window).min(b.saturating_sub(1));
            median.median(a, b) / (2.0 * std::f64::consts::LN_2)
        })
        .collect()
}

/// Robust local noise level of a deviation curve at a coarse scale: `median(|y_{j+L} -
/// y_{j-L}|^2) / (2 ln 2)` over a sliding window of `2 half_window + 1` points. Sweep data has
/// errors correlated along frequency (a sweep visits each frequency at one time, so a slow
/// disturbance becomes a smooth deviation over a band), which the first difference of
/// [`robust_noise_variance`] misses; the lag-`2L` difference sees them, while constant
/// plateaus (a part's `-m` above its resonance) cancel and a narrow resonance barely moves
/// the median.
pub fn robust_level_variance(y: &[Complex64], lag: usize, half_window: usize) -> Vec<f64> {
    let n = y.len();
    if n <= 2 * lag + 1 {
        return vec![0.0; n];
    }
    let d: Vec<f64> = (lag..n - lag).map(|j| (y[j + lag] - y[j - lag]).norm_sqr()).collect();
    // Windows only move right: the same median as a selection per point, kept incrementally.
    let mut median = SlidingMedian::new(&d);
    (0..n)
        .map(|j| {
            let c = j.saturating_sub(lag).min(d.len() - 1);
            let a = c.saturating_sub(half_window);
            let b = (c + half_window + 1).min(d.len());
            median.median(a, b) / (2.0 * std::f64::consts::LN_2)
        })
        .collect()
}

/// Corrects, in place, the bottom end of a running noise estimate `var` (per grid point at
/// `freq`, in Hz) whose window of `2 half_window + 1` points is clipped at the ends of the grid
/// (as in [`robust_noise_variance`] and [`robust_level_variance`]).
///
/// A clipped window at point `j` near the bottom spans `[0, j + half_window]`: its median is
/// the noise near the window's centre, not at `j`. Where the noise has a trend along frequency
/// that is biased: the apparent mass `Delta S / w^2` of a displacement sweep has a noise
/// variance falling about as `f^-4`, so at the bottom of the band the estimate was half the
/// noise, and a one-bin excursion there reached the detection threshold (the false alarms at
/// 1.75 Hz of a 1.7-17 Hz band). The trend is measured as a power law `var ~ f^s` by least
/// squares of `ln var` against `ln f` over the first `half_window + 1` points whose window is
/// whole, and each clipped point is moved from its window's centre to itself along it:
/// `var[j] *= (f[j] / f_centre)^s`. Points with a whole window are not touched; nothing is done
/// without `2 half_window + 1` whole-window points to measure the trend on, or where the trend
/// is not finite.
///
/// The top end is left as it is: there the clipped estimate errs high (conservative), and the
/// power law of the last whole window does not hold into the band's top (where the sweep
/// fades out): extrapolated, it put the noise below the data (`|y|^2 / var` up to 1.45 on a
/// rigid run) and made false alarms at 16.6 Hz of a 1.7-16.7 Hz band.
pub fn correct_clipped_bottom(var: &mut [f64], freq: &[f64], half_window: usize) {
    let n = var.len();
    let hw = half_window;
    if hw == 0 || freq.len() != n || n < 4 * hw + 1 {
        return;
    }
    let pts: Vec<(f64, f64)> =
        (hw..=2 * hw).filter(|&j| var[j] > 0.0 && var[j].is_finite() && freq[j] > 0.0).map(|j| (freq[j].ln(), var[j].ln())).collect();
    if pts.len() < 3 {
        return;
    }
    let m = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / m, pts.iter().map(|p| p.1).sum::<f64>() / m);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let s = sxy / sxx;
    if !s.is_finite() {
        return;
    }
    for j in 0..hw {
        // The window's centre, a fractional grid position (linear between points).
        let pos = (j + hw) as f64 / 2.0;
        let i = (pos.floor() as usize).min(n - 2);
        let centre = freq[i] + (pos - i as f64) * (freq[i + 1] - freq[i]);
        if centre > 0.0 && freq[j] > 0.0 {
            var[j] *= (freq[j] / centre).powf(s);
        }
    }
}

/// Band of baseline magnitudes per grid point: `mean +- k sigma` over several baselines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// Mean magnitude per point.
    pub mean: Vec<f64>,
    /// Standard deviation per point (0 for a single baseline).
    pub sigma: Vec<f64>,
    /// `mean - k sigma`.
    pub lower: Vec<f64>,
    /// `mean + k sigma`.
    pub upper: Vec<f64>,
}

/// Magnitude band of several complex curves of equal length (`k` sigma, default 3).
pub fn magnitude_band(curves: &[Vec<Complex64>], k: f64) -> Band {
    let n = curves.first().map_or(0, Vec::len);
    let b = curves.len().max(1) as f64;
    let mut band = Band { mean: vec![0.0; n], sigma: vec![0.0; n], lower: vec![0.0; n], upper: vec![0.0; n] };
    for j in 0..n {
        let mean = curves.iter().map(|c| c[j].norm()).sum::<f64>() / b;
        let var = if curves.len() > 1 { curves.iter().map(|c| (c[j].norm() - mean).powi(2)).sum::<f64>() / (b - 1.0) } else { 0.0 };
        band.mean[j] = mean;
        band.sigma[j] = var.sqrt();
        band.lower[j] = mean - k * var.sqrt();
        band.upper[j] = mean + k * var.sqrt();
    }
    band
}

/// Complex mean of several curves and the per-point variance `E|c - mean|^2` (unbiased; 0 for
/// a single curve).
pub fn complex_mean_variance(curves: &[Vec<Complex64>]) -> (Vec<Complex64>, Vec<f64>) {
    let n = curves.first().map_or(0, Vec::len);
    let b = curves.len().max(1) as f64;
    let mut mean = vec![Complex64::new(0.0, 0.0); n];
    let mut var = vec![0.0; n];
    for j in 0..n {
        mean[j] = curves.iter().map(|c| c[j]).sum::<Complex64>() / b;
        if curves.len() > 1 {
            var[j] = curves.iter().map(|c| (c[j] - mean[j]).norm_sqr()).sum::<f64>() / (b - 1.0);
        }
    }
    (mean, var)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn the_clipped_bottom_follows_the_noise_trend() {
        // Complex Gaussian noise whose variance falls as f^-4 over 1.7-17 Hz on a log grid:
        // the plain running estimate is low at the bottom (its clipped windows measure their
        // centres); corrected, the bottom is within 25 % of the truth.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let freq: Vec<f64> = (0..600).map(|k| 1.7 * 1.004f64.powi(k)).collect();
        let truth: Vec<f64> = freq.iter().map(|f| f.powi(-4)).collect();
        let y: Vec<Complex64> =
            truth.iter().map(|v| Complex64::new(normal.sample(&mut rng), normal.sample(&mut rng)) * (v / 2.0).sqrt()).collect();
        let hw = 60;
        let plain = robust_noise_variance(&y, hw);
        let mut fixed = plain.clone();
        correct_clipped_bottom(&mut fixed, &freq, hw);
        let mean_ratio = |v: &[f64], r: std::ops::Range<usize>| r.clone().map(|j| v[j] / truth[j]).sum::<f64>() / r.len() as f64;
        assert!(mean_ratio(&plain, 0..10) < 0.75, "{}", mean_ratio(&plain, 0..10));
        for r in [0..10, 0..60] {
            let m = mean_ratio(&fixed, r.clone());
            assert!((m - 1.0).abs() < 0.25, "{r:?}: {m}");
        }
        // The whole-window points and the top are untouched; a flat noise gets no correction
        // to speak of.
        assert_eq!(&fixed[hw..], &plain[hw..]);
        let mut flat = vec![2.0; 600];
        correct_clipped_bottom(&mut flat, &freq, hw);
        assert!(flat.iter().all(|v| (v - 2.0).abs() < 1e-12), "{:?}", &flat[..3]);
        // Too short to measure a trend on: nothing done.
        let mut short = vec![1.0, 2.0, 3.0];
        correct_clipped_bottom(&mut short, &freq[..3], 1);
        assert_eq!(short, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn grid_and_noise() {
        let g = FrequencyGrid::log_spaced(0.01, 200, 4000, 0.005);
        assert!(g.groups.iter().all(|(a, b)| b > a));
        assert_eq!(g.groups.last().unwrap().1, 4001);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let nd = Normal::new(0.0, 0.3).unwrap();
        let y: Vec<Complex64> =
            (0..2000).map(|j| Complex64::new(1.0 + j as f64 * 1e-3 + nd.sample(&mut rng), nd.sample(&mut rng))).collect();
        let v = robust_noise_variance(&y, 50);
        // Same as a direct running median.
        let d: Vec<f64> = (0..y.len() - 1).map(|j| (y[j + 1] - y[j]).norm_sqr()).collect();
        for (j, vj) in v.iter().enumerate() {
            let b = (j + 51).min(d.len());
            let a = j.saturating_sub(50).min(b - 1);
            let mut w = d[a..b].to_vec();
            w.sort_by(f64::total_cmp);
            assert_eq!(*vj, w[w.len() / 2] / (2.0 * std::f64::consts::LN_2));
        }
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        assert!((mean - 0.18).abs() < 0.03, "{mean}");
        // The coarse-scale level: same as a selection over each window.
        let (lag, hw) = (8, 80);
        let lv = robust_level_variance(&y, lag, hw);
        let dl: Vec<f64> = (lag..y.len() - lag).map(|j| (y[j + lag] - y[j - lag]).norm_sqr()).collect();
        for (j, vj) in lv.iter().enumerate() {
            let c = j.saturating_sub(lag).min(dl.len() - 1);
            let mut w = dl[c.saturating_sub(hw)..(c + hw + 1).min(dl.len())].to_vec();
            let m = w.len() / 2;
            let (_, med, _) = w.select_nth_unstable_by(m, f64::total_cmp);
            assert_eq!(*vj, *med / (2.0 * std::f64::consts::LN_2));
        }
        let band = magnitude_band(&[y.clone(), y.clone()], 3.0);
        assert_eq!(band.sigma[10], 0.0);
        let (m, var) = complex_mean_variance(&[y.clone(), y]);
        assert_eq!(var[3], 0.0);
        assert_eq!(m.len(), 2000);
    }
}
