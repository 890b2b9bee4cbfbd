//! Baselines: recordings, or prepared once ([`PreparedBaseline`]) for any number of runs.

use super::band::{max_sweep_freq, swept_band};
use super::checks::{Reference, check_unprepared, command_rms};
use super::config::DetectConfig;
use super::prepare::{Prepared, Spectra, prepare, spectra};
use super::stages::Stages;
use crate::error::{AnalysisError, Result};
use crate::recording::Recording;
use crate::spectrum::SpectrumAnalyzer;
use crate::wrench::BenchModel;

/// The baselines of one analysis: recordings, or prepared once for many runs.
#[derive(Clone, Copy)]
pub(super) enum Baselines<'a> {
    Raw(&'a [&'a Recording]),
    Prepared(&'a [PreparedBaseline]),
}

impl<'a> Baselines<'a> {
    /// The baseline recordings.
    pub(super) fn recordings(&self) -> Vec<&'a Recording> {
        match *self {
            Baselines::Raw(b) => b.to_vec(),
            Baselines::Prepared(b) => b.iter().map(|p| &p.raw).collect(),
        }
    }

    /// Whether the recordings still need the checks a preparation did.
    pub(super) fn unchecked(&self) -> bool {
        matches!(self, Baselines::Raw(_))
    }

    /// Baseline `k`'s loss of control with `reference`: the stored one when it was prepared
    /// with that reference, else measured on its recording.
    pub(super) fn control_loss(&self, k: usize, reference: &Reference, cfg: &DetectConfig) -> Option<f64> {
        match *self {
            Baselines::Prepared(b) if b[k].reference.same_drive(reference) => b[k].control_loss_s,
            Baselines::Prepared(b) => reference.control_loss_in(&b[k].raw, &cfg.control_loss),
            Baselines::Raw(b) => reference.control_loss_in(b[k], &cfg.control_loss),
        }
    }

    /// The stored preparations when every one of them fits an analysis with `stages`,
    /// `reference`, `bins` spectrum bins and a model or not.
    pub(super) fn stored(&self, stages: &Stages, reference: &Reference, bins: usize, with_model: bool) -> Option<Vec<&'a ReadyBaseline>> {
        match *self {
            Baselines::Prepared(b) => b
                .iter()
                .map(|p| {
                    p.ready.as_ref().filter(|r| {
                        p.with_model == with_model && p.stages == *stages && p.reference.same_drive(reference) && r.bins == bins
                    })
                })
                .collect(),
            Baselines::Raw(_) => None,
        }
    }
}

/// A baseline prepared once ([`crate::Detector::prepare_baseline`]) for any number of runs of
/// the same excitation: a stored known-good run, or the initial run of a specimen, against
/// which every later run is analysed ([`crate::Detector::analyze_prepared`]).
pub struct PreparedBaseline {
    /// The recording itself: for the excitation check, and for a preparation that does not
    /// fit a run.
    raw: Recording,
    with_model: bool,
    /// The reference and driven DOFs (only the command and the driven pose are compared).
    reference: Reference,
    stages: Stages,
    /// The baseline's own loss of control, in s.
    control_loss_s: Option<f64>,
    /// Decimated series and spectra (none when the bench lost control in the baseline).
    ready: Option<ReadyBaseline>,
}

impl std::fmt::Debug for PreparedBaseline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PreparedBaseline")
            .field("samples", &self.raw.len())
            .field("reference", &self.reference.command)
            .field("factor", &self.stages.factor())
            .field("with_model", &self.with_model)
            .field("control_loss_s", &self.control_loss_s)
            .field("bins", &self.ready.as_ref().map(|r| r.bins))
            .finish()
    }
}

impl PreparedBaseline {
    /// The baseline recording.
    pub fn recording(&self) -> &Recording {
        &self.raw
    }

    /// Prepares `baseline` (see [`crate::Detector::prepare_baseline`]); `model` is already
    /// filtered by `use_pressure`.
    pub(super) fn new(an: &mut SpectrumAnalyzer, baseline: Recording, model: Option<&dyn BenchModel>, cfg: &DetectConfig) -> Result<Self> {
        baseline.validate_layout()?;
        check_unprepared(&baseline, model)?;
        let reference = Reference::of(&baseline, &command_rms(&baseline)?)?;
        let control_loss_s = reference.control_loss_in(&baseline, &cfg.control_loss);
        let fmax = max_sweep_freq(reference.samples(&baseline)?, baseline.sample_rate_hz).ok_or(AnalysisError::NoExcitation)?;
        let stages = Stages::new(baseline.sample_rate_hz, fmax, cfg)?;
        let ready = match control_loss_s {
            Some(_) => None,
            None => Some(ReadyBaseline::new(an, &baseline, &stages, &reference, model, cfg)?),
        };
        Ok(Self { raw: baseline, with_model: model.is_some(), reference, stages, control_loss_s, ready })
    }
}

/// The stored preparation of a [`PreparedBaseline`], or of a baseline prepared for one run.
pub(super) struct ReadyBaseline {
    pub prepared: Prepared,
    pub spectra: Spectra,
    /// Number of spectrum bins kept (the band of the baseline's own reference).
    pub bins: usize,
}

impl ReadyBaseline {
    /// The preparation of `baseline` by itself, its bins from its own reference's band.
    fn new(
        an: &mut SpectrumAnalyzer,
        baseline: &Recording,
        stages: &Stages,
        reference: &Reference,
        model: Option<&dyn BenchModel>,
        cfg: &DetectConfig,
    ) -> Result<Self> {
        let prepared = prepare(baseline, stages, reference, model, None)?;
        let band = swept_band(an, &prepared.ref_dec, prepared.sample_rate_hz, prepared.driven_time.len(), None, cfg)?;
        let bins = band.bins();
        let spectra = spectra(an, &prepared, None, bins)?;
        Ok(Self { prepared, spectra, bins })
    }
}
