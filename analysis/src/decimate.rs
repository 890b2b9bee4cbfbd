//! Boxcar (block-average) decimation.
//!
//! Averaging blocks of `M` samples and keeping one output per block has the frequency response
//! `H(f) = sin(pi f M / fs) / (M sin(pi f / fs))` (a periodic sinc, with a delay of `(M-1)/2`
//! input samples), i.e. a gentle low-pass (-0.9 dB at the output Nyquist for large M) with poor
//! alias rejection. It is applied identically to every channel, so it cancels in FRFs and
//! run/baseline ratios; the factor is chosen so that the decimated Nyquist is at least
//! `headroom` (default 3.5) times the highest swept frequency, keeping harmonics 2 and 3.

use crate::error::{AnalysisError, Result, check_rate};
use std::f64::consts::PI;

/// Block-averages `x` by `factor` (>= 1); a trailing partial block is dropped.
pub fn decimate_boxcar(x: &[f64], factor: usize) -> Result<Vec<f64>> {
    if factor == 0 {
        return Err(AnalysisError::InvalidParameter { name: "factor", reason: "decimation factor must be >= 1".into() });
    }
    if factor == 1 {
        return Ok(x.to_vec());
    }
    let s = 1.0 / factor as f64;
    // Fixed-size blocks for the common factors (same left-to-right sums as the generic path:
    // `sum` starts from -0.0, and `-0.0 + a == a` bit for bit).
    Ok(match factor {
        2 => boxcar_fixed::<2>(x, s),
        3 => boxcar_fixed::<3>(x, s),
        4 => boxcar_fixed::<4>(x, s),
        5 => boxcar_fixed::<5>(x, s),
        6 => boxcar_fixed::<6>(x, s),
        7 => boxcar_fixed::<7>(x, s),
        8 => boxcar_fixed::<8>(x, s),
        9 => boxcar_fixed::<9>(x, s),
        10 => boxcar_fixed::<10>(x, s),
        11 => boxcar_fixed::<11>(x, s),
        12 => boxcar_fixed::<12>(x, s),
        _ => x.chunks_exact(factor).map(|c| c.iter().sum::<f64>() * s).collect(),
    })
}

/// Block means of `M` samples, summed left to right, times `s` (= `1 / M`).
fn boxcar_fixed<const M: usize>(x: &[f64], s: f64) -> Vec<f64> {
    x.as_chunks::<M>()
        .0
        .iter()
        .map(|c| {
            let mut acc = c[0];
            for v in &c[1..] {
                acc += v;
            }
            acc * s
        })
        .collect()
}

/// Largest factor `M >= 1` with `fs / (2 M) >= headroom * max_freq_hz`.
pub fn choose_decimation_factor(sample_rate_hz: f64, max_freq_hz: f64, headroom: f64) -> Result<usize> {
    check_rate(sample_rate_hz)?;
    if !(max_freq_hz.is_finite() && max_freq_hz > 0.0 && headroom.is_finite() && headroom > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "max_freq_hz",
            reason: format!("need a positive frequency and headroom, got {max_freq_hz}, {headroom}"),
        });
    }
    Ok(((sample_rate_hz / (2.0 * headroom * max_freq_hz)).floor() as usize).max(1))
}

/// Magnitude response of boxcar decimation by `factor` at `freq_hz` for input rate `sample_rate_hz`.
pub fn boxcar_response(freq_hz: f64, sample_rate_hz: f64, factor: usize) -> f64 {
    let x = PI * freq_hz / sample_rate_hz;
    if x.sin().abs() < 1e-15 {
        return 1.0;
    }
    ((factor as f64 * x).sin() / (factor as f64 * x.sin())).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averages_and_response() {
        assert_eq!(decimate_boxcar(&[1.0, 3.0, 5.0, 7.0, 9.0], 2).unwrap(), vec![2.0, 6.0]);
        assert!(decimate_boxcar(&[1.0], 0).is_err());
        let x: Vec<f64> = (0..101).map(|i| (i as f64 * 0.37).sin()).collect();
        for m in 1..16 {
            let generic: Vec<f64> = x.chunks_exact(m).map(|c| c.iter().sum::<f64>() / m as f64).collect();
            let fast = decimate_boxcar(&x, m).unwrap();
            assert_eq!(fast.len(), generic.len());
            for (a, b) in fast.iter().zip(&generic) {
                assert!((a - b).abs() <= 1e-15, "{m}");
            }
            // The fixed-size paths sum as the generic one does, bit for bit.
            let s = 1.0 / m as f64;
            let same: Vec<f64> = x.chunks_exact(m).map(|c| c.iter().sum::<f64>() * s).collect();
            assert_eq!(fast, same, "{m}");
        }
        assert_eq!(choose_decimation_factor(1000.0, 40.0, 3.5).unwrap(), 3);
        assert_eq!(choose_decimation_factor(100.0, 40.0, 3.5).unwrap(), 1);
        assert!(choose_decimation_factor(0.0, 40.0, 3.5).is_err());
        // Measured response of a sine matches the sinc formula.
        let (fs, f, m) = (1000.0, 40.0, 3);
        let x: Vec<f64> = (0..30000).map(|i| (2.0 * PI * f * i as f64 / fs).sin()).collect();
        let y = decimate_boxcar(&x, m).unwrap();
        let peak = (2.0 * y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).sqrt();
        assert!((peak - boxcar_response(f, fs, m)).abs() < 1e-3);
    }
}
