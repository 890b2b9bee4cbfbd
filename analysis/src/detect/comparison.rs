//! The prepared comparison ([`Comparison`]): the run's decimated series, band and spectra, and
//! the baselines' (stored, or prepared for this run).

use super::band::{SweptBand, swept_band};
use super::baseline::{Baselines, ReadyBaseline};
use super::config::DetectConfig;
use super::inputs::Inputs;
use super::prepare::{Prepared, Spectra, prepare, spectra};
use super::stages::Stages;
use crate::error::{AnalysisError, Result};
use crate::spectrum::SpectrumAnalyzer;
use crate::welch::{WelchConfig, welch_cross};
use crate::wrench::BenchModel;

/// A value either stored elsewhere or made for this analysis.
pub(super) enum Held<'a, T> {
    Stored(&'a T),
    Fresh(T),
}

impl<T> std::ops::Deref for Held<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        match self {
            Held::Stored(t) => t,
            Held::Fresh(t) => t,
        }
    }
}

/// Run and baselines prepared the same way, ready to compare.
pub(super) struct Comparison<'a> {
    /// The decimation stages of every recording.
    pub stages: Stages,
    /// The run's decimated series (their channel series used up by its spectra).
    pub run: Prepared,
    /// The swept band and its grid, from the run's reference.
    pub band: SweptBand,
    /// The run's spectra.
    pub run_spectra: Spectra,
    /// The baselines' series and spectra.
    pub baselines: Vec<Held<'a, ReadyBaseline>>,
}

impl<'a> Comparison<'a> {
    /// Decimates the run, finds its band and computes its spectra; takes the baselines'
    /// stored preparation when it is the one this run needs (no cut, same stages, reference,
    /// bins and model), else prepares them the same way.
    pub(super) fn new(
        an: &mut SpectrumAnalyzer,
        inputs: &Inputs<'_>,
        baselines: Baselines<'a>,
        model: Option<&dyn BenchModel>,
        cfg: &DetectConfig,
    ) -> Result<Self> {
        let stages = Stages::new(inputs.run.sample_rate_hz, inputs.top_hz, cfg)?;
        let run = prepare(&inputs.run, &stages, &inputs.reference, model, None)?;
        let n = run.driven_time.len();
        if n < 64 {
            return Err(AnalysisError::TooShort { len: n, min: 64 });
        }
        let band = swept_band(an, &run.ref_dec, run.sample_rate_hz, n, inputs.design_top_hz, cfg)?;
        // Spectra only up to the band's last bin: the FRFs use nothing above it.
        let bins = band.bins();
        let run_spectra = spectra(an, &run, None, bins)?;
        let stored = if inputs.is_cut() { None } else { baselines.stored(&stages, &inputs.reference, bins, model.is_some()) };
        let baselines = match stored {
            Some(ready) => ready.into_iter().map(Held::Stored).collect(),
            None => {
                let cmd = inputs.reference.samples(&inputs.run)?;
                inputs
                    .baselines
                    .iter()
                    .map(|b| {
                        let prepared = prepare(b, &stages, &inputs.reference, model, Some(cmd))?;
                        let spectra = spectra(an, &prepared, Some(&run_spectra), bins)?;
                        Ok(Held::Fresh(ReadyBaseline { prepared, spectra, bins }))
                    })
                    .collect::<Result<_>>()?
            }
        };
        Ok(Self { stages, run, band, run_spectra, baselines })
    }

    /// The decimated sample rate in Hz.
    pub(super) fn sample_rate_hz(&self) -> f64 {
        self.run.sample_rate_hz
    }

    /// Number of baselines, as a divisor of their means.
    pub(super) fn baseline_count(&self) -> f64 {
        self.baselines.len() as f64
    }

    /// Welch coherence of the driven pose DOF against the reference and its bin spacing in Hz
    /// (empty and 0 when `cfg.coherence` is off). Segments of 4096 samples at the first
    /// stage's rate (about 0.08 Hz resolution).
    pub(super) fn coherence(&self, an: &mut SpectrumAnalyzer, cfg: &DetectConfig) -> Result<(Vec<f64>, f64)> {
        if !cfg.coherence {
            return Ok((Vec::new(), 0.0));
        }
        let wc = WelchConfig { segment_len: (4096 / self.stages.fir).min(self.run.driven_time.len()), ..WelchConfig::default() };
        let c = welch_cross(an, &self.run.ref_dec, &self.run.driven_time, self.sample_rate_hz(), &wc)?;
        Ok((c.coherence(), c.df_hz))
    }
}
