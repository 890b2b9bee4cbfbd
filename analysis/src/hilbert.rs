//! Analytic signal (Hilbert transform via FFT), instantaneous envelope, phase and frequency.

use crate::error::{AnalysisError, Result, check_rate};
use crate::spectrum::{SpectrumAnalyzer, fast_len};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Analytic signal `x + i H{x}` of a real signal, via a real FFT, zeroed negative frequencies
/// and an inverse complex FFT. The mean is removed first, and the transforms are zero-padded to
/// [`fast_len`] (a fast FFT length; the padding also keeps the end of the record from wrapping
/// onto its start).
pub fn analytic_signal(an: &mut SpectrumAnalyzer, x: &[f64]) -> Result<Vec<Complex64>> {
    let n = x.len();
    if n < 2 {
        return Err(AnalysisError::TooShort { len: n, min: 2 });
    }
    let m = fast_len(n);
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut centred: Vec<f64> = x.iter().map(|v| v - mean).collect();
    centred.resize(m, 0.0);
    let half = an.rfft(&centred)?;
    let mut full = vec![Complex64::new(0.0, 0.0); m];
    for (k, h) in half.iter().enumerate() {
        let edge = k == 0 || (m.is_multiple_of(2) && k == m / 2);
        full[k] = if edge { *h } else { 2.0 * h };
    }
    an.complex_inverse(&mut full);
    full.truncate(n);
    let s = 1.0 / m as f64;
    full.iter_mut().for_each(|z| *z *= s);
    Ok(full)
}

/// Instantaneous quantities of a signal.
#[derive(Debug, Clone, PartialEq)]
pub struct Instantaneous {
    /// Envelope `|z|` in the signal's unit.
    pub envelope: Vec<f64>,
    /// Unwrapped phase in rad (`x ~ envelope * cos(phase)`).
    pub phase_rad: Vec<f64>,
    /// Instantaneous frequency in Hz (central difference of the phase).
    pub freq_hz: Vec<f64>,
    /// The demodulating phasor `exp(-i phase)`, as `conj(z) / |z|` (1 where `z = 0`): what a
    /// tracking filter against this signal multiplies by ([`crate::track_at`]), without a sine
    /// and a cosine per sample.
    pub phasor: Vec<Complex64>,
}

/// Envelope, unwrapped phase and instantaneous frequency of `x` sampled at `sample_rate_hz`.
pub fn instantaneous(an: &mut SpectrumAnalyzer, x: &[f64], sample_rate_hz: f64) -> Result<Instantaneous> {
    check_rate(sample_rate_hz)?;
    let z = analytic_signal(an, x)?;
    // |z| as sqrt(re^2 + im^2): no overflow to guard against here, and `hypot` costs several
    // times as much.
    let envelope: Vec<f64> = z.iter().map(|c| c.norm_sqr().sqrt()).collect();
    let mut phase_rad = Vec::with_capacity(z.len());
    let mut prev = z[0].arg();
    let mut acc = prev;
    phase_rad.push(acc);
    for c in &z[1..] {
        let a = c.arg();
        let mut d = a - prev;
        d -= 2.0 * PI * (d / (2.0 * PI)).round();
        acc += d;
        prev = a;
        phase_rad.push(acc);
    }
    let n = phase_rad.len();
    let k = sample_rate_hz / (2.0 * PI);
    let freq_hz = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (phase_rad[b] - phase_rad[a]) / (b - a) as f64 * k
        })
        .collect();
    let phasor = z.iter().zip(&envelope).map(|(c, e)| if *e > 0.0 { c.conj() / e } else { Complex64::new(1.0, 0.0) }).collect();
    Ok(Instantaneous { envelope, phase_rad, freq_hz, phasor })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chirp_frequency_and_envelope() {
        let fs = 500.0;
        let (f0, rate) = (5.0, 0.5);
        let n = 20000;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / fs;
                3.0 * (2.0 * PI * (f0 * t + 0.5 * rate * t * t)).sin()
            })
            .collect();
        let mut an = SpectrumAnalyzer::new();
        let r = instantaneous(&mut an, &x, fs).unwrap();
        for i in (2000..18000).step_by(1000) {
            let t = i as f64 / fs;
            assert!((r.freq_hz[i] - (f0 + rate * t)).abs() < 0.05, "{}", r.freq_hz[i]);
            assert!((r.envelope[i] - 3.0).abs() < 0.05);
        }
        // The phasor is exp(-i phase).
        for i in (0..n).step_by(997) {
            assert!((r.phasor[i] - Complex64::from_polar(1.0, -r.phase_rad[i])).norm() < 1e-9, "{i}");
        }
        assert!(instantaneous(&mut an, &x, -1.0).is_err());
    }
}
