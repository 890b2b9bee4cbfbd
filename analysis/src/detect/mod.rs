//! Loose-part detection: findings and verdict from a run against one or more baselines.
//!
//! A pipeline of typed stages ([`Detector::analyze`]), each in its own file:
//! 1. **Inputs** (`checks.rs`, `inputs.rs`): refuse incompatible comparisons (sample rate,
//!    length, channel set, excitation); the reference is the command with the largest RMS;
//!    every recording is cut before a loss of control of the driven DOF.
//! 2. **Preparation** (`stages.rs`, `prepare.rs`, `band.rs`, `baseline.rs`, `comparison.rs`):
//!    boxcar-decimate every needed channel so the decimated Nyquist is >=
//!    `decimation_headroom` x the highest swept frequency (the driven pose at this rate serves
//!    the harmonic ratio), then low-pass (FIR) and decimate again to a Nyquist >=
//!    `frf_headroom` x that frequency for everything else; the wrench from the bench model;
//!    the swept band from the reference's Hilbert instantaneous frequency where the envelope
//!    is >= `envelope_threshold` of its maximum, shrunk by `band_margin_rel`; spectra by one
//!    full-record FFT per channel. A baseline can be prepared once ([`PreparedBaseline`]).
//! 3. **Deviations** (`deviation.rs`): per channel, the FRF against the reference on a log
//!    grid (`grid_step_rel`) and its deviation from the baselines': `1 - H_base/H_run` for
//!    channels the baseline moves ("coupled"), `H_run - H_base` otherwise, the apparent-mass
//!    difference `Delta M` (kg) for the wrench DOFs; noise and fit weights per bin.
//! 4. **Scan** (`scan.rs`): joint resonance fit over pose and wrench channels
//!    ([`crate::fit_resonance`]); each candidate is judged by named acceptance rules, each
//!    returning a typed [`Rejection`]; an accepted fit is subtracted and the search repeats,
//!    up to `max_findings`.
//! 5. **Characterisation** (`characterise.rs`, `harmonics.rs`): plausibility, then DOFs, legs,
//!    location, strength, mass, harmonics and warnings of each finding.
//! 6. **Onsets** (`onsets.rs`), **shift pairing** (`pairing.rs`) and the **verdict**
//!    (`verdict.rs`). The [`Analysis`] report (`report.rs`) also lists every rejected
//!    candidate with its reason.

mod band;
mod baseline;
mod characterise;
mod checks;
mod comparison;
mod config;
pub mod confirm;
mod deviation;
mod harmonics;
mod inputs;
mod locate;
mod onsets;
mod pairing;
mod prepare;
mod report;
mod scan;
mod stages;
mod verdict;

pub use baseline::PreparedBaseline;
pub use checks::check_compatible;
pub use config::DetectConfig;
pub use confirm::{ConfirmConfig, ConfirmMethod, Confirmation, SweepPlan};
pub use report::{
    Analysis, ChannelCurves, ChannelPhase, DeltaMassCurve, Finding, FindingKind, Location, Region, RejectedCandidate, Rejection, Verdict,
    VerdictKind,
};

use crate::error::Result;
use crate::recording::Recording;
use crate::spectrum::SpectrumAnalyzer;
use crate::wrench::BenchModel;
use baseline::Baselines;
use characterise::characterise;
use comparison::Comparison;
use deviation::Deviations;
use inputs::Inputs;
use onsets::estimate_onsets;
use pairing::pair_shifts;
use scan::{ScanSet, scan};
use verdict::{decide, global_warnings};

/// Reusable detector holding the FFT plans.
#[derive(Debug, Default)]
pub struct Detector {
    analyzer: SpectrumAnalyzer,
    /// Settings.
    pub config: DetectConfig,
}

/// One-shot convenience: [`Detector::detect`] with a fresh detector.
pub fn detect(run: &Recording, baselines: &[Recording], model: Option<&dyn BenchModel>, config: &DetectConfig) -> Result<Verdict> {
    Detector::new(*config).detect(run, baselines, model)
}

impl Detector {
    /// New detector with `config`.
    pub fn new(config: DetectConfig) -> Self {
        Self { analyzer: SpectrumAnalyzer::new(), config }
    }

    /// Verdict only (see [`Detector::analyze`]).
    pub fn detect(&mut self, run: &Recording, baselines: &[Recording], model: Option<&dyn BenchModel>) -> Result<Verdict> {
        Ok(self.analyze(run, baselines, model)?.verdict)
    }

    /// Prepares `baseline` once for any number of runs of the same excitation
    /// ([`Detector::analyze_prepared`]): its checks, decimation, wrench and spectra are done
    /// here, as an analysis against it would do them. `model` must be the one the runs will
    /// be analysed with. A baseline in which the bench lost control is kept as it is: every
    /// analysis against it cuts and prepares it again.
    pub fn prepare_baseline(&mut self, baseline: Recording, model: Option<&dyn BenchModel>) -> Result<PreparedBaseline> {
        let cfg = self.config;
        PreparedBaseline::new(&mut self.analyzer, baseline, model.filter(|_| cfg.use_pressure), &cfg)
    }

    /// Full analysis: verdict plus curves. `baselines` must hold at least one recording made with
    /// the same excitation; `model` enables the wrench / apparent-mass channels.
    pub fn analyze(&mut self, run: &Recording, baselines: &[Recording], model: Option<&dyn BenchModel>) -> Result<Analysis> {
        let refs: Vec<&Recording> = baselines.iter().collect();
        self.analyze_with(run, Baselines::Raw(&refs), model)
    }

    /// [`Detector::analyze`] against baselines held elsewhere (shared ones, for example a
    /// rigid twin kept for many jobs): the same result, without copying them.
    pub fn analyze_refs(&mut self, run: &Recording, baselines: &[&Recording], model: Option<&dyn BenchModel>) -> Result<Analysis> {
        self.analyze_with(run, Baselines::Raw(baselines), model)
    }

    /// [`Detector::analyze`] against baselines prepared by [`Detector::prepare_baseline`] (with
    /// the same `model`): the same result, without the baselines' preparation. A baseline whose
    /// preparation does not fit the run (another decimation factor, reference or band, a model
    /// given or not, a loss of control to cut at) is prepared again from its recording.
    pub fn analyze_prepared(
        &mut self,
        run: &Recording,
        baselines: &[PreparedBaseline],
        model: Option<&dyn BenchModel>,
    ) -> Result<Analysis> {
        self.analyze_with(run, Baselines::Prepared(baselines), model)
    }

    /// The pipeline: prepare -> deviations -> scan -> characterise -> onsets -> pair -> verdict.
    fn analyze_with(&mut self, run: &Recording, baselines: Baselines<'_>, model: Option<&dyn BenchModel>) -> Result<Analysis> {
        let cfg = self.config;
        let model = model.filter(|_| cfg.use_pressure);
        let an = &mut self.analyzer;
        let inputs = Inputs::new(run, baselines, model, &cfg)?;
        let cmp = Comparison::new(an, &inputs, baselines, model, &cfg)?;
        let devs = Deviations::new(&cmp, &cfg);
        let driven_pose = inputs.reference.driven_pose.as_str();
        let set = ScanSet::new(&devs, model.is_some(), driven_pose);
        let scanned = scan(&devs, &set, &cfg)?;
        let mut judged = characterise(&scanned.accepted, &devs, &set, &cmp, driven_pose, model, &cfg)?;
        estimate_onsets(an, &mut judged.found, &cmp, &cfg)?;
        let findings = pair_shifts(judged.found.into_iter().map(|c| c.finding).collect(), cfg.shift_tolerance_rel);
        let band_hz = [cmp.band.lo, cmp.band.hi];
        let verdict = decide(findings, scanned.best_snr, global_warnings(&inputs, band_hz, &cfg), &cfg);
        let (coherence, coherence_df_hz) = cmp.coherence(an, &cfg)?;
        let phases = devs.phases(&cmp.channel_coherence);
        Ok(Analysis {
            verdict,
            rejected: scanned.rejected.into_iter().chain(judged.rejected).collect(),
            freq_hz: devs.freq.clone(),
            delta_mass: devs.delta_mass(),
            channels: devs.into_curves(),
            phases,
            coherence,
            coherence_df_hz,
            decimation_factor: cmp.stages.factor(),
            sample_rate_hz: cmp.sample_rate_hz(),
            band_hz,
            reference: inputs.reference.command,
            driven_dofs: inputs.reference.driven_dofs,
        })
    }
}
