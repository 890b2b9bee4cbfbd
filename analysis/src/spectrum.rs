//! FFT planning and single-sided amplitude spectra with sub-bin peak interpolation.

use crate::error::{AnalysisError, Result, check_rate};
use crate::finite::check_finite;
use crate::window::{Window, WindowKind};
use realfft::RealFftPlanner;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;
use std::fmt;

/// Holds FFT planners (plans are built once per length and reused) and scratch buffers.
/// Create one per thread and reuse it for all transforms.
pub struct SpectrumAnalyzer {
    real: RealFftPlanner<f64>,
    complex: FftPlanner<f64>,
    input: Vec<f64>,
    output: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl fmt::Debug for SpectrumAnalyzer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SpectrumAnalyzer").finish_non_exhaustive()
    }
}

impl Default for SpectrumAnalyzer {
    fn default() -> Self {
        Self::new()
    }
}

/// Whether `m` has no prime factor above 13: the lengths rustfft transforms with its
/// butterflies and mixed radix. Others need Rader's or Bluestein's algorithm, several times
/// slower (a real FFT of 14285 = 5 x 2857 samples, 100 s at 1 kHz decimated by 7, takes 7 times
/// as long as one of 14256 = 2^4 3^4 11).
fn smooth(mut m: usize) -> bool {
    for p in [2, 3, 5, 7, 11, 13] {
        while m.is_multiple_of(p) {
            m /= p;
        }
    }
    m == 1
}

/// The smallest even 13-smooth length `>= n` (at least 2): for a transform of a record
/// zero-padded to a fast length.
pub fn fast_len(n: usize) -> usize {
    let mut m = n.max(2);
    m += m % 2;
    while !smooth(m) {
        m += 2;
    }
    m
}

/// The largest even 13-smooth length `<= n` (`n` itself for `n < 2`): for the spectra of a
/// record cut to a fast length. Such lengths are dense: the cut is at most a few tenths of a
/// per cent of a record of 10^4 samples or more (12857 -> 12800).
pub fn fast_len_at_most(n: usize) -> usize {
    if n < 2 {
        return n;
    }
    let mut m = n - n % 2;
    while !smooth(m) {
        m -= 2;
    }
    m
}

impl SpectrumAnalyzer {
    /// New analyzer with empty plan caches.
    pub fn new() -> Self {
        Self { real: RealFftPlanner::new(), complex: FftPlanner::new(), input: Vec::new(), output: Vec::new(), scratch: Vec::new() }
    }

    /// Unnormalised forward real FFT of `x` (optionally multiplied by `window`, same length)
    /// into `out` (resized to `len / 2 + 1`).
    pub fn rfft_into(&mut self, x: &[f64], window: Option<&[f64]>, out: &mut Vec<Complex64>) -> Result<()> {
        if x.is_empty() {
            return Err(AnalysisError::TooShort { len: 0, min: 1 });
        }
        if let Some(w) = window
            && w.len() != x.len()
        {
            return Err(AnalysisError::SliceLengthMismatch { left: x.len(), right: w.len() });
        }
        check_finite(x)?;
        let plan = self.real.plan_fft_forward(x.len());
        self.input.clear();
        match window {
            Some(w) => self.input.extend(x.iter().zip(w).map(|(a, b)| a * b)),
            None => self.input.extend_from_slice(x),
        }
        out.resize(x.len() / 2 + 1, Complex64::new(0.0, 0.0));
        self.scratch.resize(plan.get_scratch_len(), Complex64::new(0.0, 0.0));
        plan.process_with_scratch(&mut self.input, out, &mut self.scratch)
            .map_err(|e| AnalysisError::InvalidParameter { name: "fft", reason: e.to_string() })
    }

    /// The first `bins` bins (at most `len / 2 + 1`) of the unnormalised forward real FFT of
    /// the first `len` samples of `x` (`1..=x.len()`), which the caller has checked to be
    /// finite. The full transform goes through buffers the analyzer keeps, so only the returned
    /// bins are allocated.
    pub(crate) fn rfft_prefix(&mut self, x: &[f64], len: usize, bins: usize) -> Result<Vec<Complex64>> {
        if len == 0 || len > x.len() {
            return Err(AnalysisError::TooShort { len: x.len(), min: len.max(1) });
        }
        let plan = self.real.plan_fft_forward(len);
        self.input.clear();
        self.input.extend_from_slice(&x[..len]);
        self.output.resize(len / 2 + 1, Complex64::new(0.0, 0.0));
        self.scratch.resize(plan.get_scratch_len(), Complex64::new(0.0, 0.0));
        plan.process_with_scratch(&mut self.input, &mut self.output, &mut self.scratch)
            .map_err(|e| AnalysisError::InvalidParameter { name: "fft", reason: e.to_string() })?;
        Ok(self.output[..bins.min(self.output.len())].to_vec())
    }

    /// [`SpectrumAnalyzer::rfft_prefix`] using `x` itself (cut to `len`) as the transform's
    /// input buffer (saves a copy; `x` is left holding unspecified values).
    pub(crate) fn rfft_prefix_consuming(&mut self, x: &mut Vec<f64>, len: usize, bins: usize) -> Result<Vec<Complex64>> {
        if len == 0 || len > x.len() {
            return Err(AnalysisError::TooShort { len: x.len(), min: len.max(1) });
        }
        x.truncate(len);
        let plan = self.real.plan_fft_forward(len);
        self.output.resize(len / 2 + 1, Complex64::new(0.0, 0.0));
        self.scratch.resize(plan.get_scratch_len(), Complex64::new(0.0, 0.0));
        plan.process_with_scratch(x, &mut self.output, &mut self.scratch)
            .map_err(|e| AnalysisError::InvalidParameter { name: "fft", reason: e.to_string() })?;
        Ok(self.output[..bins.min(self.output.len())].to_vec())
    }

    /// Unnormalised forward real FFT of `x` (length `len / 2 + 1`).
    pub fn rfft(&mut self, x: &[f64]) -> Result<Vec<Complex64>> {
        let mut out = Vec::new();
        self.rfft_into(x, None, &mut out)?;
        Ok(out)
    }

    /// Inverse real FFT of a half spectrum to `len` samples, normalised by `1 / len` (so
    /// `irfft(rfft(x)) == x`). Imaginary parts of DC and Nyquist are ignored.
    pub fn irfft(&mut self, spectrum: &[Complex64], len: usize) -> Result<Vec<f64>> {
        if len == 0 || spectrum.len() != len / 2 + 1 {
            return Err(AnalysisError::SliceLengthMismatch { left: spectrum.len(), right: len / 2 + 1 });
        }
        let plan = self.real.plan_fft_inverse(len);
        let mut spec = spectrum.to_vec();
        spec[0].im = 0.0;
        if len.is_multiple_of(2) {
            spec[len / 2].im = 0.0;
        }
        let mut out = vec![0.0; len];
        self.scratch.resize(plan.get_scratch_len(), Complex64::new(0.0, 0.0));
        plan.process_with_scratch(&mut spec, &mut out, &mut self.scratch)
            .map_err(|e| AnalysisError::InvalidParameter { name: "ifft", reason: e.to_string() })?;
        let s = 1.0 / len as f64;
        out.iter_mut().for_each(|v| *v *= s);
        Ok(out)
    }

    /// In-place unnormalised inverse complex FFT.
    pub fn complex_inverse(&mut self, buf: &mut [Complex64]) {
        if buf.is_empty() {
            return;
        }
        let plan = self.complex.plan_fft_inverse(buf.len());
        self.scratch.resize(plan.get_inplace_scratch_len(), Complex64::new(0.0, 0.0));
        plan.process_with_scratch(buf, &mut self.scratch);
    }

    /// Single-sided amplitude spectrum of `x` sampled at `sample_rate_hz`, windowed with `kind`.
    /// Scaled by `2 / (N CG)` (DC and Nyquist by `1 / (N CG)`), so a sine of amplitude `A` at a
    /// bin centre reads `A`.
    pub fn amplitude_spectrum(&mut self, x: &[f64], sample_rate_hz: f64, kind: WindowKind) -> Result<AmplitudeSpectrum> {
        check_rate(sample_rate_hz)?;
        let w = Window::new(kind, x.len().max(1))?;
        let mut spec = Vec::new();
        self.rfft_into(x, Some(w.coeffs()), &mut spec)?;
        let n = x.len();
        let norm = 1.0 / (n as f64 * w.coherent_gain());
        let amplitude = spec
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let edge = k == 0 || (n.is_multiple_of(2) && k == n / 2);
                c.norm() * norm * if edge { 1.0 } else { 2.0 }
            })
            .collect();
        Ok(AmplitudeSpectrum { df_hz: sample_rate_hz / n as f64, amplitude })
    }
}

/// A single-sided amplitude spectrum: bin `k` is at `k * df_hz`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AmplitudeSpectrum {
    /// Bin spacing in Hz (`fs / N`).
    pub df_hz: f64,
    /// Amplitude per bin, in the signal's unit (peak, not RMS).
    pub amplitude: Vec<f64>,
}

impl AmplitudeSpectrum {
    /// Frequency of bin `k` in Hz.
    pub fn freq_hz(&self, k: usize) -> f64 {
        k as f64 * self.df_hz
    }

    /// Index of the largest bin above DC (None if fewer than 3 bins).
    pub fn peak_bin(&self) -> Option<usize> {
        if self.amplitude.len() < 3 {
            return None;
        }
        (1..self.amplitude.len()).max_by(|&a, &b| self.amplitude[a].total_cmp(&self.amplitude[b]))
    }

    /// Interpolated frequency in Hz of the peak at bin `k` (see [`interpolate_peak`]).
    pub fn peak_frequency_hz(&self, k: usize) -> f64 {
        (k as f64 + interpolate_peak(&self.amplitude, k)) * self.df_hz
    }
}

/// Sub-bin offset (in bins, within [-0.5, 0.5]) of a magnitude peak at index `k` by parabolic
/// interpolation on the log magnitude (Gaussian interpolation). With a Hann window the bias is
/// below ~0.02 bin. Returns 0 at the edges or for non-positive magnitudes.
pub fn interpolate_peak(mag: &[f64], k: usize) -> f64 {
    if k == 0 || k + 1 >= mag.len() {
        return 0.0;
    }
    let (a, b, c) = (mag[k - 1], mag[k], mag[k + 1]);
    if a <= 0.0 || b <= 0.0 || c <= 0.0 {
        return 0.0;
    }
    let (la, lb, lc) = (a.ln(), b.ln(), c.ln());
    let den = la - 2.0 * lb + lc;
    if den >= 0.0 {
        return 0.0;
    }
    (0.5 * (la - lc) / den).clamp(-0.5, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    fn sine(n: usize, fs: f64, f: f64, a: f64, ph: f64) -> Vec<f64> {
        (0..n).map(|i| a * (2.0 * PI * f * i as f64 / fs + ph).sin()).collect()
    }

    proptest! {
        #[test]
        fn bin_centre_sine_reads_amplitude(a in 0.01f64..100.0, bin in 3usize..200, ph in 0.0f64..std::f64::consts::TAU) {
            let n = 1024;
            let fs = 1000.0;
            let x = sine(n, fs, bin as f64 * fs / n as f64, a, ph);
            let mut an = SpectrumAnalyzer::new();
            for kind in [WindowKind::Rectangular, WindowKind::Hann, WindowKind::FlatTop] {
                let s = an.amplitude_spectrum(&x, fs, kind).unwrap();
                prop_assert!((s.amplitude[bin] - a).abs() < 1e-9 * a.max(1.0), "{kind:?}");
            }
        }

        #[test]
        fn parseval_rectangular(x in proptest::collection::vec(-10.0f64..10.0, 2..300)) {
            let mut an = SpectrumAnalyzer::new();
            let s = an.rfft(&x).unwrap();
            let n = x.len();
            let e_time: f64 = x.iter().map(|v| v * v).sum();
            let mut e_freq = 0.0;
            for (k, c) in s.iter().enumerate() {
                let edge = k == 0 || (n.is_multiple_of(2) && k == n / 2);
                e_freq += c.norm_sqr() * if edge { 1.0 } else { 2.0 };
            }
            prop_assert!((e_freq / n as f64 - e_time).abs() < 1e-9 * e_time.max(1.0));
        }

        #[test]
        fn flat_top_reads_off_bin_amplitude(a in 0.1f64..10.0, off in 0.0f64..1.0) {
            let n = 2048;
            let fs = 1000.0;
            let f = (100.0 + off) * fs / n as f64;
            let x = sine(n, fs, f, a, 0.3);
            let mut an = SpectrumAnalyzer::new();
            let s = an.amplitude_spectrum(&x, fs, WindowKind::FlatTop).unwrap();
            let k = s.peak_bin().unwrap();
            prop_assert!((s.amplitude[k] - a).abs() < 2e-3 * a);
        }
    }

    #[test]
    fn off_bin_tone_located_within_005_bin() {
        let n = 4096;
        let fs = 1000.0;
        let mut an = SpectrumAnalyzer::new();
        for off in [0.0, 0.1, 0.23, 0.37, 0.5, 0.61, 0.88] {
            let bin = 321.0 + off;
            let x = sine(n, fs, bin * fs / n as f64, 1.0, 0.7);
            let s = an.amplitude_spectrum(&x, fs, WindowKind::Hann).unwrap();
            let k = s.peak_bin().unwrap();
            let est = s.peak_frequency_hz(k) / s.df_hz;
            assert!((est - bin).abs() < 0.05, "off {off}: {est} vs {bin}");
        }
    }

    #[test]
    fn inverse_round_trip_and_errors() {
        let mut an = SpectrumAnalyzer::new();
        let x: Vec<f64> = (0..101).map(|i| (i as f64 * 0.3).sin() + 0.1).collect();
        let spec = an.rfft(&x).unwrap();
        let back = an.irfft(&spec, x.len()).unwrap();
        for (a, b) in x.iter().zip(&back) {
            assert_relative_eq!(a, b, epsilon = 1e-12);
        }
        assert!(an.rfft(&[]).is_err());
        assert!(an.rfft(&[1.0, f64::NAN]).is_err());
        assert!(an.amplitude_spectrum(&x, 0.0, WindowKind::Hann).is_err());
    }

    #[test]
    fn fast_lengths_are_even_and_13_smooth() {
        assert_eq!(fast_len(14285), 14300); // 2^2 x 5^2 x 11 x 13, for 5 x 2857
        assert_eq!(fast_len(30000), 30000);
        assert_eq!(fast_len(9), 10);
        assert_eq!(fast_len(1), 2);
        assert_eq!(fast_len(0), 2);
        assert_eq!(fast_len_at_most(14285), 14256); // 2^4 x 3^4 x 11
        assert_eq!(fast_len_at_most(12857), 12800); // 2^9 x 5^2
        assert_eq!(fast_len_at_most(30000), 30000);
        assert_eq!(fast_len_at_most(1), 1);
        for n in [64, 1001, 12857, 14285, 90001, 100001] {
            let m = fast_len_at_most(n);
            assert!(m <= n && m.is_multiple_of(2) && smooth(m) && (n - m) as f64 <= 0.003 * n as f64 + 30.0, "{n} -> {m}");
        }
    }
}
