//! The two decimation stages of an analysis ([`Stages`]) and the checked first stage of a
//! channel ([`decimate_checked`]).

use super::config::DetectConfig;
use crate::decimate::{ANTIALIAS_STOPBAND_DB, antialias_taps, choose_decimation_factor, decimate_boxcar, decimate_fir};
use crate::error::{AnalysisError, Result};
use crate::finite::all_finite;
use crate::recording::Channel;

/// The two decimation stages of an analysis: block averages by `boxcar` (keeping harmonics 2
/// and 3, see `decimation_headroom`), then the FIR `taps` by `fir` (see `frf_headroom`).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Stages {
    pub boxcar: usize,
    pub fir: usize,
    pub taps: Vec<f64>,
}

impl Stages {
    /// The stages for a recording at `sample_rate_hz` swept up to `fmax_hz`.
    pub(super) fn new(sample_rate_hz: f64, fmax_hz: f64, cfg: &DetectConfig) -> Result<Self> {
        let boxcar = choose_decimation_factor(sample_rate_hz, fmax_hz, cfg.decimation_headroom)?;
        let fs1 = sample_rate_hz / boxcar as f64;
        let fir = if cfg.frf_headroom < cfg.decimation_headroom {
            // At 1 the pass band would reach the output Nyquist: no transition band is left.
            if cfg.frf_headroom.is_nan() || cfg.frf_headroom < 1.05 {
                return Err(AnalysisError::InvalidParameter {
                    name: "frf_headroom",
                    reason: format!("must be at least 1.05 (the FIR needs a transition band), got {}", cfg.frf_headroom),
                });
            }
            choose_decimation_factor(fs1, fmax_hz, cfg.frf_headroom)?
        } else {
            1
        };
        let taps = antialias_taps(fs1, fir, fmax_hz, ANTIALIAS_STOPBAND_DB)?;
        Ok(Self { boxcar, fir, taps })
    }

    /// Both stages on one channel (the first checked, see [`decimate_checked`]).
    pub(super) fn apply(&self, c: &Channel) -> Result<Vec<f64>> {
        self.second(decimate_checked(c, self.boxcar)?)
    }

    /// The first stage on a series that is checked elsewhere.
    pub(super) fn first(&self, x: &[f64]) -> Result<Vec<f64>> {
        decimate_boxcar(x, self.boxcar)
    }

    /// The second stage on the output of the first.
    pub(super) fn second(&self, first: Vec<f64>) -> Result<Vec<f64>> {
        if self.fir == 1 { Ok(first) } else { decimate_fir(&first, self.fir, &self.taps) }
    }

    /// Overall decimation factor.
    pub(super) fn factor(&self) -> usize {
        self.boxcar * self.fir
    }
}

/// A channel block-averaged by `factor`, with [`Channel::check_finite`]'s verdict at the cost
/// of checking the decimated values: a non-finite sample always makes its block's mean
/// non-finite (NaN, or an infinity that `1 / factor` keeps), so the full-rate check (which
/// names the first bad sample) runs only when a decimated value or a sample of the dropped
/// partial block is not finite.
pub(super) fn decimate_checked(c: &Channel, factor: usize) -> Result<Vec<f64>> {
    let d = decimate_boxcar(&c.samples, factor)?;
    let tail = &c.samples[c.samples.len() - c.samples.len() % factor.max(1)..];
    if !(all_finite(&d) && all_finite(tail)) {
        c.check_finite()?;
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stages_of_a_2_to_40_hz_sweep_at_1_khz() {
        let cfg = DetectConfig::default();
        let st = Stages::new(1000.0, 40.0, &cfg).unwrap();
        // Boxcar by 3 (Nyquist 167 Hz = 4.2 x 40 Hz >= 3.5), then the FIR by 3 (55.6 Hz = 1.39 x 40 Hz >= 1.25).
        assert_eq!((st.boxcar, st.fir, st.factor(), st.taps.len()), (3, 3, 9, 41));
        // A headroom at or above the first stage's skips the second.
        let one = Stages::new(1000.0, 40.0, &DetectConfig { frf_headroom: 3.5, ..cfg }).unwrap();
        assert_eq!((one.boxcar, one.fir, one.taps), (3, 1, vec![1.0]));
        let err = Stages::new(1000.0, 40.0, &DetectConfig { frf_headroom: 1.0, ..cfg }).unwrap_err();
        assert!(err.to_string().contains("frf_headroom"), "{err}");
    }

    fn bad_index(samples: Vec<f64>, factor: usize) -> Option<usize> {
        match decimate_checked(&Channel::new("z", "m", samples), factor) {
            Err(AnalysisError::NonFinite { channel, index }) => {
                assert_eq!(channel, "z");
                Some(index)
            }
            Err(e) => panic!("unexpected error {e}"),
            Ok(_) => None,
        }
    }

    #[test]
    fn decimated_check_names_the_first_non_finite_sample() {
        let mut x = vec![1.0; 20];
        assert_eq!(bad_index(x.clone(), 3), None);
        x[7] = f64::NAN;
        x[11] = f64::INFINITY;
        assert_eq!(bad_index(x.clone(), 3), Some(7));
        // +inf and -inf in one block average to NaN: still caught.
        let mut y = vec![1.0; 20];
        y[3] = f64::INFINITY;
        y[4] = f64::NEG_INFINITY;
        assert_eq!(bad_index(y, 3), Some(3));
        // In the partial block that decimation drops.
        let mut z = vec![1.0; 20];
        z[19] = f64::NEG_INFINITY;
        assert_eq!(bad_index(z, 3), Some(19));
        // Finite samples whose block sum overflows are finite: no error here.
        assert_eq!(bad_index(vec![f64::MAX; 9], 3), None);
    }
}
