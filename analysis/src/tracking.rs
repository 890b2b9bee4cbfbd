//! Tracking filter: the way sine vibration controllers reduce swept-sine data.
//!
//! A channel is demodulated with the reference phasor `exp(-i k phi(t))` (`phi` the unwrapped
//! reference phase from [`crate::instantaneous`], `k` = 1 fundamental, 2 and 3 harmonics) and
//! low-passed by a centred moving average applied twice (triangular kernel, length
//! `2 window_len - 1`). For `x = A cos(k phi + theta)` the output is `A exp(i theta)`; other
//! harmonics are rejected by the averaging.

use crate::error::{AnalysisError, Result};
use rustfft::num_complex::Complex64;

/// Complex amplitude of harmonic `harmonic` (>= 1) of `x` against the reference phase, one
/// value per sample. The mean of `x` is removed first. `window_len` >= 1 samples.
pub fn track_harmonic(x: &[f64], phase_rad: &[f64], harmonic: u32, window_len: usize) -> Result<Vec<Complex64>> {
    if harmonic == 0 {
        return Err(AnalysisError::InvalidParameter { name: "tracking", reason: "harmonic and window_len must be >= 1".into() });
    }
    if x.len() != phase_rad.len() {
        return Err(AnalysisError::SliceLengthMismatch { left: x.len(), right: phase_rad.len() });
    }
    track_with_phasor(x, &reference_phasor(phase_rad, harmonic), window_len)
}

/// The demodulating phasor `exp(-i k phi)` of harmonic `k` per sample: computed once, it serves
/// every channel tracked against the same reference ([`track_with_phasor`]).
pub fn reference_phasor(phase_rad: &[f64], harmonic: u32) -> Vec<Complex64> {
    let k = harmonic as f64;
    phase_rad.iter().map(|p| Complex64::from_polar(1.0, -k * p)).collect()
}

/// [`track_harmonic`] with the phasor of [`reference_phasor`] (the same numbers).
pub fn track_with_phasor(x: &[f64], phasor: &[Complex64], window_len: usize) -> Result<Vec<Complex64>> {
    track_at(x, phasor, window_len, 0..x.len())
}

/// [`track_with_phasor`] at the samples `at` only (each `< x.len()`, else an error): the
/// second averaging pass, and the output, are evaluated there alone, with the same numbers.
pub fn track_at(x: &[f64], phasor: &[Complex64], window_len: usize, at: impl IntoIterator<Item = usize>) -> Result<Vec<Complex64>> {
    if x.len() != phasor.len() {
        return Err(AnalysisError::SliceLengthMismatch { left: x.len(), right: phasor.len() });
    }
    if x.is_empty() {
        return Err(AnalysisError::TooShort { len: 0, min: 1 });
    }
    if window_len == 0 {
        return Err(AnalysisError::InvalidParameter { name: "tracking", reason: "harmonic and window_len must be >= 1".into() });
    }
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n as f64;
    // `from_polar(r, t)` is `(r cos t, r sin t)`: scaling the unit phasor gives the same bits.
    let mut once: Vec<Complex64> =
        x.iter().zip(phasor).map(|(v, e)| Complex64::new(2.0 * (v - mean) * e.re, 2.0 * (v - mean) * e.im)).collect();
    let mut prefix = Vec::with_capacity(n + 1);
    prefix_sums(&once, &mut prefix);
    for (i, v) in once.iter_mut().enumerate() {
        *v = window_mean(&prefix, i, window_len);
    }
    prefix_sums(&once, &mut prefix);
    at.into_iter()
        .map(|i| {
            if i < n {
                Ok(window_mean(&prefix, i, window_len))
            } else {
                Err(AnalysisError::InvalidParameter { name: "at", reason: format!("sample {i} is past the end ({n} samples)") })
            }
        })
        .collect()
}

/// `prefix[k] = x[0] + ... + x[k - 1]` (`n + 1` values, reusing the buffer).
fn prefix_sums(x: &[Complex64], prefix: &mut Vec<Complex64>) {
    prefix.clear();
    let mut last = Complex64::new(0.0, 0.0);
    prefix.push(last);
    for v in x {
        last += v;
        prefix.push(last);
    }
}

/// Centred moving average of length `len` at sample `i` (shrinking at the edges) from the
/// prefix sums of the series.
fn window_mean(prefix: &[Complex64], i: usize, len: usize) -> Complex64 {
    let n = prefix.len() - 1;
    let half = len / 2;
    let a = i.saturating_sub(half);
    let b = (i + len - half).min(n);
    (prefix[b] - prefix[a]) / (b - a) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn extracts_fundamental_and_harmonic() {
        let fs = 400.0;
        let n = 40000;
        let phase: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                2.0 * PI * (5.0 * t + 0.1 * t * t)
            })
            .collect();
        let x: Vec<f64> = phase.iter().map(|p| 2.0 * (p + 0.3).cos() + 0.5 * (2.0 * p - 1.0).cos() + 7.0).collect();
        let a1 = track_harmonic(&x, &phase, 1, 400).unwrap();
        let a2 = track_harmonic(&x, &phase, 2, 400).unwrap();
        let a3 = track_harmonic(&x, &phase, 3, 400).unwrap();
        for i in (5000..35000).step_by(5000) {
            assert!((a1[i] - Complex64::from_polar(2.0, 0.3)).norm() < 0.02, "{}", a1[i]);
            assert!((a2[i] - Complex64::from_polar(0.5, -1.0)).norm() < 0.02);
            assert!(a3[i].norm() < 0.02);
        }
        assert!(track_harmonic(&x, &phase[..10], 1, 10).is_err());
        // The shared-phasor path gives the same numbers, bit for bit.
        assert_eq!(track_with_phasor(&x, &reference_phasor(&phase, 2), 400).unwrap(), a2);
        assert!(track_with_phasor(&x[..10], &reference_phasor(&phase, 1), 10).is_err());
        let at = track_at(&x, &reference_phasor(&phase, 2), 400, [0, 5000, 39999]).unwrap();
        assert_eq!(at, vec![a2[0], a2[5000], a2[39999]]);
        assert!(track_at(&x, &reference_phasor(&phase, 2), 400, [40000]).is_err());
    }
}
