//! The prepared comparison ([`Comparison`]): the run's decimated series, band and spectra, and
//! the baselines' (stored, or prepared for this run).

use super::band::{SweptBand, swept_band};
use super::baseline::{Baselines, ReadyBaseline};
use super::config::DetectConfig;
use super::inputs::Inputs;
use super::prepare::{Prepared, Spectra, prepare, spectra};
use super::stages::Stages;
use crate::channels::WRENCH_CHANNELS;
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
    /// Each channel's segment-averaged coherence with its reference on the grid (see
    /// [`channel_coherence`]).
    pub channel_coherence: Vec<(String, Vec<f64>)>,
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
        let channel_coherence = channel_coherence(&run, &band.grid.freq_hz, &stages);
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
        Ok(Self { stages, run, band, run_spectra, baselines, channel_coherence })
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

/// The Welch (segment-averaged) magnitude-squared coherence of each channel of `p` with its
/// reference (pose and legs: the reference command; wrench: the driven pose DOF), with the
/// segments of [`Comparison::coherence`], interpolated linearly onto the grid `freq` (in Hz).
/// A single block's coherence is 1 at every bin whatever the noise; averaged segments make
/// it a measure of how much of the channel the reference explains. The series are put back
/// untouched (the spectra take them next), and the transforms use their own analyzer: the
/// detection's arithmetic is not touched. A channel that cannot be averaged gets an empty
/// curve.
fn channel_coherence(p: &Prepared, freq: &[f64], stages: &Stages) -> Vec<(String, Vec<f64>)> {
    let mut an = SpectrumAnalyzer::new();
    let wc = WelchConfig { segment_len: (4096 / stages.fir).min(p.driven_time.len()), ..WelchConfig::default() };
    let mut on_grid = |x: &[f64], y: &[f64]| match welch_cross(&mut an, x, y, p.sample_rate_hz, &wc) {
        Ok(c) => interpolate(&c.coherence(), c.df_hz, freq),
        Err(_) => Vec::new(),
    };
    let mut out = Vec::with_capacity(p.chans.len() + 6);
    for (name, cell) in &p.chans {
        let y = cell.take();
        out.push((name.clone(), on_grid(&p.ref_dec, &y)));
        cell.set(y);
    }
    if let Some((w, _)) = &p.wrench {
        for (d, cell) in w.iter().enumerate() {
            let y = cell.take();
            out.push((WRENCH_CHANNELS[d].to_owned(), on_grid(&p.driven_time, &y)));
            cell.set(y);
        }
    }
    out
}

/// `values` (bin `k` at `k * df_hz`) at the frequencies `freq`, linearly interpolated (the
/// last bin beyond the end).
fn interpolate(values: &[f64], df_hz: f64, freq: &[f64]) -> Vec<f64> {
    let Some(last) = values.last() else { return Vec::new() };
    freq.iter()
        .map(|f| {
            let pos = (f / df_hz).max(0.0);
            let i = pos.floor() as usize;
            match (values.get(i), values.get(i + 1)) {
                (Some(a), Some(b)) => a + (pos - i as f64) * (b - a),
                _ => *last,
            }
        })
        .collect()
}

#[cfg(test)]
mod coherence_tests {
    use super::interpolate;

    #[test]
    fn interpolation_between_bins_and_past_the_end() {
        assert_eq!(interpolate(&[0.0, 1.0, 0.5], 0.5, &[0.0, 0.25, 0.5, 0.75, 5.0]), vec![0.0, 0.5, 1.0, 0.75, 0.5]);
        assert!(interpolate(&[], 0.5, &[1.0]).is_empty());
    }
}
