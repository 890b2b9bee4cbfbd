//! Finiteness checks of sample series (NaN and infinities are bad input, never a panic).

use crate::error::{AnalysisError, Result};

/// True when no sample is NaN or infinite. `v * 0` is exactly +-0 for a finite `v` and NaN
/// otherwise; summed in independent lanes it vectorises and runs at memory speed.
pub(crate) fn all_finite(x: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let tail = chunks.remainder();
    for c in chunks {
        for (a, v) in acc.iter_mut().zip(c) {
            *a += v * 0.0;
        }
    }
    let t: f64 = tail.iter().map(|v| v * 0.0).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + t == 0.0
}

/// Checks that every value of `x` is finite ([`AnalysisError::NonFinite`] of channel "input"
/// at the first bad sample).
pub(crate) fn check_finite(x: &[f64]) -> Result<()> {
    if all_finite(x) {
        return Ok(());
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AnalysisError::NonFinite { channel: "input".into(), index }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_nan_or_infinity_is_found() {
        for (i, v) in [(0, f64::INFINITY), (7, f64::NEG_INFINITY), (9, f64::NAN)] {
            let mut x = vec![1.0; 10];
            x[i] = v;
            assert!(!all_finite(&x));
            assert_eq!(check_finite(&x), Err(AnalysisError::NonFinite { channel: "input".into(), index: i }));
        }
        assert!(all_finite(&[f64::MAX, -f64::MAX, 0.0, -0.0, 1e-310]));
        assert_eq!(check_finite(&[1.0, 2.0]), Ok(()));
    }
}
