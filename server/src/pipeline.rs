//! One whole test: run a job on a bench driver, get its baseline, analyse. [`run`] is the one
//! entry point: `hexbench run`, the regression runner and the service's scheduler all call
//! it, so each gives the same verdict for the same job.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use hexbench_analysis::detect::confirm::{self, ConfirmConfig, Confirmation, SweepPlan};
use hexbench_analysis::{Analysis, DetectConfig, Detector, Recording};
use hexbench_sim::excitation::{Excitation, SweepLaw, SweepSpec};
use hexbench_sim::{Confirm, JobSpec, RunOutput, SimError, ValidJob};
use serde::Serialize;

use crate::bridge::take_recording;
use crate::job::JobState;
use crate::offline::PositioningSummary;
use crate::twin_cache;

/// What the run is compared against.
#[derive(Debug, Clone)]
pub enum Baseline {
    /// The job's rigid twin, simulated with [`twin_seed`].
    RigidTwin,
    /// Stored recordings (a chosen run, or a specimen's marked baselines).
    Recordings(Vec<Recording>),
}

/// The rigid twin's noise seed: the job's seed mixed with a fixed odd constant, so that the
/// twin sees other noise, as a real repeated run would, and the same job always gets the same
/// twin.
pub fn twin_seed(seed: u64) -> u64 {
    seed ^ 0x9E37_79B9_7F4A_7C15
}

/// A run of a job's motion on some bench, as a driver gives it back.
#[derive(Debug)]
pub struct DriverRun {
    /// What was recorded (`completed == false` when cancelled or partial).
    pub output: RunOutput,
    /// Why the run failed part-way (a link lost, an abort limit); the samples so far are in
    /// `output`. `None` when it completed or was cancelled on request.
    pub failure: Option<String>,
}

/// Where a job's motion runs: the in-process simulator, or a networked real-time controller
/// (see `crate::link`). The baseline and the analysis are the same whatever the driver.
pub trait BenchDriver: Sync {
    /// Runs the job; `progress` gets the fraction done and returns `false` to cancel.
    ///
    /// # Errors
    /// When the run fails before recording anything usable.
    fn run(&self, job: &ValidJob, progress: &mut dyn FnMut(f64) -> bool) -> Result<DriverRun, PipelineError>;
}

/// The in-process simulator, faster than real time.
#[derive(Debug, Clone, Copy, Default)]
pub struct InProcess;

impl BenchDriver for InProcess {
    fn run(&self, job: &ValidJob, progress: &mut dyn FnMut(f64) -> bool) -> Result<DriverRun, PipelineError> {
        Ok(DriverRun { output: job.run(progress)?, failure: None })
    }
}

/// Wall-clock time of each stage, in s.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timing {
    /// Running the job on its bench.
    pub simulate_s: f64,
    /// Getting the rigid twin, in parallel with the job: simulating it, or waiting for
    /// another job's simulation of it (0 for stored baselines; about 0 for a reused twin).
    pub baseline_s: f64,
    /// Whether the rigid twin was one already simulated for an earlier job with the same twin
    /// (`crate::twin_cache`), rather than simulated for this one.
    pub twin_reused: bool,
    /// The analysis.
    pub analyze_s: f64,
    /// The confirmation measurements (bench time: their runs, twins and analyses; 0 without).
    pub confirm_s: f64,
}

/// What a job is doing, for its progress reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Running the job's motion (and its rigid twin).
    Measure,
    /// Analysing the run against its baselines.
    Analyse,
    /// The confirmation measurement `index` (1-based) of `of`.
    Confirm {
        /// Which, from 1.
        index: usize,
        /// How many.
        of: usize,
    },
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Phase::Measure => f.write_str("measure"),
            Phase::Analyse => f.write_str("analyse"),
            Phase::Confirm { index, of } => write!(f, "confirm {index}/{of}"),
        }
    }
}

/// A confirmation measurement of one finding: its narrow sweep, as run on the job's bench, and
/// its judgement (also attached to the finding).
#[derive(Debug)]
pub struct ConfirmationRun {
    /// The candidate's frequency in the first sweep, in Hz.
    pub candidate_hz: f64,
    /// The confirmation's job: the first one's bench and specimen (every part loose from the
    /// start), the narrow sweep, its own seed ([`confirm_seed`]).
    pub spec: JobSpec,
    /// What it recorded (empty when it was not measured).
    pub recording: Recording,
    /// Seed of its rigid twin, its baseline.
    pub twin_seed: u64,
    /// The judgement.
    pub confirmation: Confirmation,
}

/// The noise seed of a job's `index`-th (from 0) confirmation measurement: the job's seed
/// mixed with another odd constant and the index, so that each sees its own noise.
pub fn confirm_seed(seed: u64, index: usize) -> u64 {
    (seed ^ 0xD1B5_4A32_D192_ED03).wrapping_add((index as u64 + 1).wrapping_mul(0x94D0_49BB_1331_11EB))
}

/// The result of a test.
#[derive(Debug)]
pub struct Outcome {
    /// Whether the run completed (`false` when cancelled or failed part-way) and its stats.
    /// Its samples have moved into `recording` (its signals keep their names and units), so
    /// that a job holds its samples once.
    pub output: RunOutput,
    /// The same as a recording.
    pub recording: Recording,
    /// The baselines it was compared with (empty when stopped before the analysis); shared,
    /// since a kept rigid twin serves many jobs at once.
    pub baselines: Vec<Arc<Recording>>,
    /// The analysis; `None` when stopped before it, and for a positioning job.
    pub analysis: Option<Analysis>,
    /// The positioning report of a positioning job (a move to a set pose) that ran to its end.
    pub positioning: Option<PositioningSummary>,
    /// Seed of the rigid twin when that was the baseline.
    pub twin_seed: Option<u64>,
    /// The confirmation measurements (in the order of the findings they confirm).
    pub confirmations: Vec<ConfirmationRun>,
    /// Whether the caller cancelled.
    pub cancelled: bool,
    /// Why the run failed part-way (from the driver); no analysis then.
    pub failure: Option<String>,
    /// Stage times.
    pub timing: Timing,
}

impl Outcome {
    /// The job's final state: `failed` with a failure, `cancelled` when cancelled, else
    /// `succeeded`.
    pub fn final_state(&self) -> JobState {
        if self.failure.is_some() {
            JobState::Failed
        } else if self.cancelled {
            JobState::Cancelled
        } else {
            JobState::Succeeded
        }
    }
}

/// Why a test failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The simulator failed (diverged, FK did not converge, ...).
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    /// The analysis refused the recordings.
    #[error("analysis: {0}")]
    Analysis(#[from] hexbench_analysis::AnalysisError),
    /// The bench could not run the job (no link, handshake refused, limits).
    #[error("{0}")]
    Bench(String),
    /// A positioning job's run lacks what its report needs.
    #[error("{0:#}")]
    Positioning(anyhow::Error),
}

/// Whether a job is a positioning job (a move to a set pose) rather than a sweep.
pub fn is_positioning(job: &ValidJob) -> bool {
    matches!(job.spec().excitation, hexbench_sim::excitation::Excitation::Move(_))
}

/// Analyses `run` against `baselines` with the job's bench model and the detector
/// configuration `detect` (the default one, except in tests of a deliberately broken
/// detector).
///
/// # Errors
/// When the recordings cannot be compared.
pub fn analyze(
    job: &ValidJob,
    run: &Recording,
    baselines: &[Arc<Recording>],
    detect: &DetectConfig,
) -> Result<Analysis, hexbench_analysis::AnalysisError> {
    let model = crate::bridge::model_of(job.bench(), Some(&job.spec().payload));
    let refs: Vec<&Recording> = baselines.iter().map(|b| b.as_ref()).collect();
    Detector::new(*detect).analyze_refs(run, &refs, Some(model.as_ref()))
}

/// Runs a whole test: the job's motion on `driver`, its baseline, the analysis with `detect`,
/// then the confirmation measurements its `confirm` asks for ([`confirm_findings`]).
/// `progress` gets the overall fraction done and returns `false` to cancel: the run then
/// stops within one control cycle and the outcome keeps what was recorded.
///
/// With the rigid twin as baseline, the twin is simulated on a second thread while the job
/// runs (the two are independent), which halves the time to a verdict on an idle machine.
/// A positioning job has no baseline and no analysis: its outcome holds the positioning report.
///
/// # Errors
/// When the run, the twin or the analysis fails.
pub fn run(
    driver: &dyn BenchDriver,
    job: &ValidJob,
    baseline: Baseline,
    detect: &DetectConfig,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<Outcome, PipelineError> {
    run_phased(driver, job, baseline, detect, &ConfirmConfig::default(), progress, &mut |_| ())
}

/// [`run`] with the confirmation settings `confirm` (the default ones, except in tests of a
/// deliberately broken confirmation), telling `phase` what it does at each change.
///
/// # Errors
/// As [`run`].
pub fn run_phased(
    driver: &dyn BenchDriver,
    job: &ValidJob,
    baseline: Baseline,
    detect: &DetectConfig,
    confirm: &ConfirmConfig,
    progress: &mut dyn FnMut(f64) -> bool,
    phase: &mut dyn FnMut(Phase),
) -> Result<Outcome, PipelineError> {
    phase(Phase::Measure);
    if is_positioning(job) {
        return run_positioning(driver, job, progress);
    }
    let mut timing = Timing::default();
    let t0 = Instant::now();
    // The run, and the baselines (`None`: stopped before there were any).
    let (DriverRun { output, failure }, baselines, twin_seed) = match baseline {
        Baseline::RigidTwin => {
            let seed = twin_seed(job.spec().seed);
            // Validated by the cache when it is simulated, not when a kept one serves.
            let twin = job.spec().rigid_twin(seed);
            let (run, twin_rec, twin_s) = run_beside_twin(driver, job, &twin, progress);
            let run = run?;
            timing.simulate_s = t0.elapsed().as_secs_f64();
            timing.baseline_s = twin_s;
            // A failed or cancelled run stops the twin too: it is no baseline then.
            let twin_rec = if run.failure.is_none() && run.output.completed {
                twin_rec?.map(|(rec, source)| {
                    timing.twin_reused = source == twin_cache::Source::Reused;
                    // A kept twin is shared, not copied (17 MB for config 1).
                    vec![rec]
                })
            } else {
                None
            };
            (run, twin_rec, Some(seed))
        }
        Baseline::Recordings(r) => {
            let run = driver.run(job, &mut |f| progress(f * 0.95))?;
            timing.simulate_s = t0.elapsed().as_secs_f64();
            (run, Some(r.into_iter().map(Arc::new).collect()), None)
        }
    };
    let mut output = output;
    let recording = take_recording(&mut output);
    let stopped = |output, recording, timing, failure: Option<String>| Outcome {
        output,
        recording,
        baselines: Vec::new(),
        analysis: None,
        positioning: None,
        twin_seed,
        confirmations: Vec::new(),
        cancelled: failure.is_none(),
        failure,
        timing,
    };
    let Some(baselines) = baselines else {
        return Ok(stopped(output, recording, timing, failure));
    };
    if failure.is_some() || !output.completed || !progress(0.95) {
        return Ok(stopped(output, recording, timing, failure));
    }
    phase(Phase::Analyse);
    let t2 = Instant::now();
    let mut analysis = analyze(job, &recording, &baselines, detect)?;
    timing.analyze_s = t2.elapsed().as_secs_f64();
    let t3 = Instant::now();
    let (confirmations, cancelled) = confirm_findings(driver, job, &mut analysis, detect, confirm, progress, phase)?;
    if !confirmations.is_empty() {
        timing.confirm_s = t3.elapsed().as_secs_f64();
    }
    Ok(Outcome {
        output,
        recording,
        baselines,
        analysis: Some(analysis),
        positioning: None,
        twin_seed,
        confirmations,
        cancelled,
        failure: None,
        timing,
    })
}

/// The findings of `analysis` that the job's `confirm` selects: every finding (`always`), the
/// uncertain ones ([`confirm::needs_confirmation`], `auto`), none (`off`, or an excitation that
/// is not a sweep); the least certain first (lowest snr), at most `cfg.max_confirmations`,
/// each with why. The others beyond that cap get a warning.
pub fn select_for_confirmation(job: &ValidJob, analysis: &mut Analysis, cfg: &ConfirmConfig) -> Vec<(usize, Vec<String>)> {
    let policy = job.spec().confirm;
    if policy == Confirm::Off || !matches!(job.spec().excitation, Excitation::Sweep(_)) {
        return Vec::new();
    }
    let mut picks: Vec<(usize, Vec<String>)> = analysis
        .verdict
        .findings
        .iter()
        .enumerate()
        .filter_map(|(i, f)| {
            let why = confirm::needs_confirmation(f, analysis, cfg);
            match policy {
                Confirm::Always if why.is_empty() => Some((i, vec!["always".to_owned()])),
                _ if why.is_empty() => None,
                _ => Some((i, why)),
            }
        })
        .collect();
    picks.sort_by(|a, b| analysis.verdict.findings[a.0].snr.total_cmp(&analysis.verdict.findings[b.0].snr));
    for (i, _) in picks.iter().skip(cfg.max_confirmations) {
        analysis.verdict.findings[*i]
            .warnings
            .push(format!("needed confirmation, but only {} are measured in a job", cfg.max_confirmations));
    }
    picks.truncate(cfg.max_confirmations);
    picks
}

/// The first sweep's rate at `f_hz`, in Hz/s: `|f1 - f0| / T` (linear), `f ln 2 |log2(f1 /
/// f0)| / T` (logarithmic), with `T` its duration or from its rate.
fn sweep_rate_at(s: &SweepSpec, f_hz: f64) -> f64 {
    let octaves = (s.end_hz / s.start_hz).log2().abs();
    let span = (s.end_hz - s.start_hz).abs();
    let t = match (s.duration_s, s.law) {
        (Some(t), _) => t,
        (None, SweepLaw::Linear) => span / s.rate_hz_per_s.unwrap_or(f64::NAN),
        (None, SweepLaw::Logarithmic) => 60.0 * octaves / s.rate_oct_per_min.unwrap_or(f64::NAN),
    };
    match s.law {
        SweepLaw::Linear => span / t,
        SweepLaw::Logarithmic => f_hz * std::f64::consts::LN_2 * octaves / t,
    }
}

/// The confirmation job of a candidate: the first job with the narrow sweep of `plan` (same
/// direction, amplitude and pivot, 1 s fades at most), every part that worked loose during the
/// first run loose from the start (one that had not yet keeps its onset, shifted by the first
/// run's length), its own seed.
pub fn confirmation_spec(job: &ValidJob, plan: &SweepPlan, index: usize) -> Option<JobSpec> {
    let Excitation::Sweep(first) = &job.spec().excitation else { return None };
    let first_s = job.profile().duration_s();
    let mut spec = job.spec().clone();
    spec.excitation = Excitation::Sweep(SweepSpec {
        law: SweepLaw::Linear,
        start_hz: plan.start_hz,
        end_hz: plan.end_hz,
        duration_s: Some(plan.duration_s),
        rate_hz_per_s: None,
        rate_oct_per_min: None,
        fade_in_s: first.fade_in_s.min(1.0),
        fade_out_s: first.fade_out_s.min(1.0),
        ..first.clone()
    });
    for p in &mut spec.payload.loose_parts {
        p.onset_s = p.onset_s.filter(|t| *t > first_s).map(|t| t - first_s);
    }
    spec.seed = confirm_seed(job.spec().seed, index);
    spec.confirm = Confirm::Off;
    Some(spec)
}

/// The detector settings of a confirmation's analysis: `detect` with the confirmation's
/// threshold (`cfg.min_snr`), no mass plausibility rule and no driven-wrench share (see
/// [`ConfirmConfig::min_snr`]): the candidate passed both in the first sweep, and the
/// confirmation asks only whether a resonance the twin lacks is there again.
pub fn confirmation_detect(detect: &DetectConfig, cfg: &ConfirmConfig) -> DetectConfig {
    DetectConfig { min_snr: cfg.min_snr, min_part_mass_kg: 0.0, min_driven_share: 0.0, ..*detect }
}

/// Confirms the findings the job's `confirm` selects ([`select_for_confirmation`]): for each,
/// the narrow sweep of [`confirm::plan_sweep`] on the job's own `driver` beside its rigid twin,
/// analysed with the confirmation's threshold (`cfg.min_snr`), judged
/// ([`confirm::judge`]) and applied to the verdict ([`confirm::apply_confirmations`]).
/// A sweep the bench refuses or loses, or whose analysis cannot be made, leaves its finding
/// standing, with a warning. Progress
/// goes from 0.95 to 0.99 over the confirmations. Returns them, and whether the caller
/// cancelled during them (the ones left are then not measured).
///
/// # Errors
/// None today: every failure of a confirmation is its `not_measured` judgement (the `Result`
/// keeps the pipeline's shape).
pub fn confirm_findings(
    driver: &dyn BenchDriver,
    job: &ValidJob,
    analysis: &mut Analysis,
    detect: &DetectConfig,
    cfg: &ConfirmConfig,
    progress: &mut dyn FnMut(f64) -> bool,
    phase: &mut dyn FnMut(Phase),
) -> Result<(Vec<ConfirmationRun>, bool), PipelineError> {
    let picks = select_for_confirmation(job, analysis, cfg);
    let Excitation::Sweep(first) = &job.spec().excitation else { return Ok((Vec::new(), false)) };
    let conf_detect = confirmation_detect(detect, cfg);
    let n = picks.len();
    let mut cancelled = false;
    let mut runs = Vec::with_capacity(n);
    let mut judged = Vec::with_capacity(n);
    for (k, (i, reasons)) in picks.into_iter().enumerate() {
        phase(Phase::Confirm { index: k + 1, of: n });
        let f = analysis.verdict.findings[i].clone();
        let plan = confirm::plan_sweep(&f, sweep_rate_at(first, f.frequency_hz), detect.band_margin_rel, cfg);
        let Some(spec) = confirmation_spec(job, &plan, k) else { continue };
        let twin_seed = twin_seed(spec.seed);
        let empty = Recording { sample_rate_hz: job.spec().sample_rate_hz, channels: Vec::new(), commands: Vec::new() };
        let mut run_one = || -> Result<(Recording, Confirmation), PipelineError> {
            if cancelled {
                return Ok((empty.clone(), confirm::not_measured(reasons.clone(), &plan, "the job was cancelled".into())));
            }
            let valid = match spec.validate() {
                Ok(v) => v,
                Err(e) => {
                    return Ok((empty.clone(), confirm::not_measured(reasons.clone(), &plan, format!("the bench cannot run it: {e}"))));
                }
            };
            let twin = spec.rigid_twin(twin_seed);
            let (run, twin_rec, _) =
                run_beside_twin(driver, &valid, &twin, &mut |g| progress(0.95 + 0.04 * (k as f64 + g / 0.95) / n as f64));
            let DriverRun { mut output, failure } = match run {
                Ok(r) => r,
                Err(e) => return Ok((empty.clone(), confirm::not_measured(reasons.clone(), &plan, e.to_string()))),
            };
            let rec = take_recording(&mut output);
            if let Some(why) = failure {
                return Ok((rec, confirm::not_measured(reasons.clone(), &plan, why)));
            }
            if !output.completed {
                cancelled = true;
                return Ok((rec, confirm::not_measured(reasons.clone(), &plan, "the job was cancelled".into())));
            }
            let twin_rec = match twin_rec {
                Ok(Some((t, _))) => t,
                Ok(None) => return Ok((rec, confirm::not_measured(reasons.clone(), &plan, "its rigid twin was stopped".into()))),
                Err(e) => return Ok((rec, confirm::not_measured(reasons.clone(), &plan, format!("its rigid twin: {e}")))),
            };
            // An analysis that cannot be made (a band cut too narrow by a loss of control)
            // leaves the finding standing, like a sweep the bench could not run.
            match analyze(&valid, &rec, &[twin_rec], &conf_detect) {
                Ok(found) => Ok((rec, confirm::judge(&f, reasons.clone(), &plan, &found.verdict, cfg))),
                Err(e) => Ok((rec, confirm::not_measured(reasons.clone(), &plan, format!("its analysis: {e}")))),
            }
        };
        let (recording, confirmation) = run_one()?;
        judged.push((i, confirmation.clone()));
        runs.push(ConfirmationRun { candidate_hz: f.frequency_hz, spec, recording, twin_seed, confirmation });
    }
    confirm::apply_confirmations(&mut analysis.verdict, judged);
    Ok((runs, cancelled))
}

/// A move to a set pose: no baseline, no spectra; the report of its errors against the set
/// pose once it ran to its end.
fn run_positioning(driver: &dyn BenchDriver, job: &ValidJob, progress: &mut dyn FnMut(f64) -> bool) -> Result<Outcome, PipelineError> {
    let t0 = Instant::now();
    let DriverRun { mut output, failure } = driver.run(job, progress)?;
    let timing = Timing { simulate_s: t0.elapsed().as_secs_f64(), ..Timing::default() };
    let cancelled = failure.is_none() && !output.completed;
    let positioning = if failure.is_none() && output.completed {
        // The one call of the positioning report (it moves into analysis, issue 17 item 4).
        Some(crate::offline::positioning_summary(job, &output).map_err(PipelineError::Positioning)?)
    } else {
        None
    };
    let recording = take_recording(&mut output);
    Ok(Outcome {
        output,
        recording,
        baselines: Vec::new(),
        analysis: None,
        positioning,
        twin_seed: None,
        confirmations: Vec::new(),
        cancelled,
        failure,
        timing,
    })
}

/// Runs the job on `driver` and, on a second thread, gets its rigid twin from the process'
/// [`twin_cache::global`] (simulated in-process when it has not been already); progress is the
/// mean of the two, up to 0.95. A run that fails or is cancelled stops the twin. Returns the
/// run, the twin's recording (`None`: cancelled) and how it was had, and the twin's wall time
/// in s.
#[allow(clippy::type_complexity)]
fn run_beside_twin(
    driver: &dyn BenchDriver,
    job: &ValidJob,
    twin: &JobSpec,
    progress: &mut dyn FnMut(f64) -> bool,
) -> (Result<DriverRun, PipelineError>, Result<Option<(Arc<Recording>, twin_cache::Source)>, SimError>, f64) {
    let cancel = AtomicBool::new(false);
    let twin_f = AtomicU64::new(0f64.to_bits());
    std::thread::scope(|sc| {
        let handle = sc.spawn(|| {
            let t = Instant::now();
            let out = twin_cache::global().get_or_run(twin, &mut |f| {
                twin_f.store(f.to_bits(), Ordering::Relaxed);
                !cancel.load(Ordering::Relaxed)
            });
            if out.as_ref().is_ok_and(Option::is_some) {
                twin_f.store(1f64.to_bits(), Ordering::Relaxed);
            }
            (out, t.elapsed().as_secs_f64())
        });
        let mut report = |f: f64| {
            let both = 0.5 * (f + f64::from_bits(twin_f.load(Ordering::Relaxed)));
            let go = progress(0.95 * both);
            if !go {
                cancel.store(true, Ordering::Relaxed);
            }
            go
        };
        let output = driver.run(job, &mut report);
        if !output.as_ref().is_ok_and(|o| o.failure.is_none() && o.output.completed) {
            cancel.store(true, Ordering::Relaxed);
        }
        while !handle.is_finished() {
            std::thread::sleep(std::time::Duration::from_millis(10));
            report(1.0);
        }
        let (twin_out, twin_s) =
            handle.join().unwrap_or((Err(SimError::Diverged { time_s: 0.0, what: "the rigid twin's thread panicked".into() }), 0.0));
        (output, twin_out, twin_s)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexbench_analysis::{Finding, VerdictKind};

    fn case(text: &str) -> JobSpec {
        crate::jobfile::parse_document(text).unwrap().job
    }

    fn weak_part() -> JobSpec {
        case(include_str!("../../tests/faults/threshold-30g.json"))
    }

    fn run_spec(spec: &JobSpec) -> Outcome {
        run(&InProcess, &spec.validate().unwrap(), Baseline::RigidTwin, &DetectConfig::default(), &mut |_| true).unwrap()
    }

    /// A 30 g part (snr about 10-13, under the 16 of a certain finding) is measured again by a
    /// narrow, slower sweep in the same job and confirmed there; the first sweep's analysis is
    /// the same as with `confirm: off`, and the same job gives the same numbers.
    #[test]
    fn a_weak_part_is_confirmed_and_off_keeps_the_first_sweeps_finding() {
        let mut phases = Vec::new();
        let spec = weak_part();
        let o = run_phased(
            &InProcess,
            &spec.validate().unwrap(),
            Baseline::RigidTwin,
            &DetectConfig::default(),
            &ConfirmConfig::default(),
            &mut |_| true,
            &mut |p| phases.push(p),
        )
        .unwrap();
        assert_eq!(phases, vec![Phase::Measure, Phase::Analyse, Phase::Confirm { index: 1, of: 1 }]);
        let v = &o.analysis.as_ref().unwrap().verdict;
        assert_eq!((v.verdict, v.findings.len(), v.unconfirmed.len()), (VerdictKind::LoosePart, 1, 0), "{v:?}");
        let f = &v.findings[0];
        let c = f.confirmation.as_ref().unwrap();
        assert!(c.confirmed && c.measured, "{c:?}");
        let again = c.frequency_hz.unwrap();
        assert!((again - 11.0).abs() < 0.03 * 11.0 && c.snr.unwrap() >= ConfirmConfig::default().min_snr, "{c:?}");
        assert!(c.sweep_hz[0] < f.frequency_hz && f.frequency_hz < c.sweep_hz[1], "{c:?}");
        assert_eq!(o.confirmations.len(), 1);
        let run = &o.confirmations[0];
        assert_eq!(run.spec.confirm, Confirm::Off);
        assert_eq!(run.spec.seed, confirm_seed(spec.seed, 0));
        assert_eq!(run.recording.len(), (c.duration_s * 1000.0).round() as usize + 1);
        assert!(o.timing.confirm_s > 0.0);
        // Deterministic: the same job, the same verdict and confirmation, bit for bit.
        assert_eq!(run_spec(&spec).analysis.unwrap().verdict, *v);
        // Off: the first sweep's finding, unconfirmed and uncounted nowhere.
        let off = run_spec(&JobSpec { confirm: Confirm::Off, ..spec });
        let v_off = off.analysis.unwrap().verdict;
        assert!(off.confirmations.is_empty() && v_off.findings[0].confirmation.is_none());
        assert_eq!(JobSpec { confirm: Confirm::Off, ..weak_part() }.validate().unwrap().spec().confirm, Confirm::Off);
        assert_eq!(Finding { confirmation: None, ..f.clone() }, v_off.findings[0]);
    }

    /// A candidate the specimen does not have (planted at 7 Hz in a rigid specimen's analysis)
    /// is measured, not found again, and stops counting: the verdict is a pass, the candidate
    /// listed as unconfirmed with its confirmation. A certain finding is left alone under
    /// `auto` and confirmed under `always`.
    #[test]
    fn a_candidate_that_is_not_there_is_unconfirmed_and_the_verdict_passes() {
        let rigid = JobSpec { confirm: Confirm::Always, ..case(include_str!("../../tests/faults/seed001-config0.json")) };
        let valid = rigid.validate().unwrap();
        let mut o = run_spec(&JobSpec { confirm: Confirm::Off, ..rigid.clone() });
        let mut a = o.analysis.take().unwrap();
        assert_eq!(a.verdict.verdict, VerdictKind::Pass);
        let planted = Finding { frequency_hz: 7.0, damping_ratio: 0.03, snr: 9.0, confidence: 0.62, ..crate::expect::tests::finding() };
        a.verdict.findings.push(planted.clone());
        a.verdict.verdict = VerdictKind::LoosePart;
        let (runs, cancelled) =
            confirm_findings(&InProcess, &valid, &mut a, &DetectConfig::default(), &ConfirmConfig::default(), &mut |_| true, &mut |_| ())
                .unwrap();
        assert!(!cancelled && runs.len() == 1 && runs[0].recording.len() > 30_000);
        let v = &a.verdict;
        assert_eq!((v.verdict, v.findings.len(), v.unconfirmed.len()), (VerdictKind::Pass, 0, 1), "{v:?}");
        let c = v.unconfirmed[0].confirmation.as_ref().unwrap();
        assert!(c.measured && !c.confirmed && c.frequency_hz.is_none() && c.note.is_some(), "{c:?}");
        assert!((v.confidence - (1.0 - 0.5 * 0.62)).abs() < 1e-12);
        // A certain finding (snr 200, in z, mid-band, mass resolved): `auto` leaves it, `always`
        // names why it is measured.
        let certain = Finding { frequency_hz: 11.0, snr: 200.0, dofs: vec!["z".into()], ..planted };
        a.verdict.findings = vec![certain];
        let auto = JobSpec { confirm: Confirm::Auto, ..rigid.clone() }.validate().unwrap();
        assert!(select_for_confirmation(&auto, &mut a.clone(), &ConfirmConfig::default()).is_empty());
        assert_eq!(select_for_confirmation(&valid, &mut a.clone(), &ConfirmConfig::default()), vec![(0, vec!["always".to_owned()])]);
        let off = JobSpec { confirm: Confirm::Off, ..rigid }.validate().unwrap();
        assert!(select_for_confirmation(&off, &mut a, &ConfirmConfig::default()).is_empty());
    }

    /// More uncertain findings than `max_confirmations`: the least certain are measured, the
    /// others keep a warning; a sweep the bench refuses leaves its finding standing.
    #[test]
    fn past_the_cap_a_warning_and_a_refused_sweep_leaves_the_finding() {
        let spec = JobSpec { confirm: Confirm::Always, ..weak_part() };
        let valid = spec.validate().unwrap();
        let mut a = run_spec(&JobSpec { confirm: Confirm::Off, ..spec.clone() }).analysis.unwrap();
        let f = a.verdict.findings[0].clone();
        let cfg = ConfirmConfig { max_confirmations: 1, ..ConfirmConfig::default() };
        // A second one, far above the bench's band (its sweep would violate the legs' limits).
        a.verdict.findings.push(Finding { frequency_hz: 300.0, snr: 5.0, ..f.clone() });
        let picks = select_for_confirmation(&valid, &mut a.clone(), &cfg);
        assert_eq!(picks.iter().map(|p| p.0).collect::<Vec<_>>(), vec![1], "the lowest snr first");
        let (runs, _) = confirm_findings(&InProcess, &valid, &mut a, &DetectConfig::default(), &cfg, &mut |_| true, &mut |_| ()).unwrap();
        assert_eq!(runs.len(), 1);
        let c = &runs[0].confirmation;
        assert!(!c.measured && c.note.as_deref().unwrap().starts_with("the bench cannot run it"), "{c:?}");
        assert_eq!(runs[0].recording.len(), 0);
        let v = &a.verdict;
        assert_eq!((v.verdict, v.findings.len()), (VerdictKind::LoosePart, 2));
        assert!(v.findings[0].warnings.iter().any(|w| w.starts_with("needed confirmation, but only 1")), "{:?}", v.findings[0].warnings);
        assert!(
            v.findings[1].warnings.iter().any(|w| w.starts_with("not confirmed: the bench cannot run it")),
            "{:?}",
            v.findings[1].warnings
        );
    }

    /// A confirmation whose analysis cannot be made (here: a detector setting its stages
    /// refuse) leaves the finding standing with the reason, and the job goes on.
    #[test]
    fn a_confirmation_that_cannot_be_analysed_leaves_the_finding() {
        let spec = JobSpec { confirm: Confirm::Always, ..weak_part() };
        let valid = spec.validate().unwrap();
        let mut a = run_spec(&JobSpec { confirm: Confirm::Off, ..spec }).analysis.unwrap();
        let refused = DetectConfig { frf_headroom: 1.0, ..DetectConfig::default() };
        let (runs, _) =
            confirm_findings(&InProcess, &valid, &mut a, &refused, &ConfirmConfig::default(), &mut |_| true, &mut |_| ()).unwrap();
        let c = &runs[0].confirmation;
        assert!(!c.measured && c.note.as_deref().unwrap().starts_with("its analysis: "), "{c:?}");
        assert!(runs[0].recording.len() > 30_000, "the sweep itself ran and is kept");
        assert_eq!((a.verdict.verdict, a.verdict.findings.len()), (VerdictKind::LoosePart, 1));
        assert!(
            a.verdict.findings[0].warnings.iter().any(|w| w.starts_with("not confirmed: its analysis")),
            "{:?}",
            a.verdict.findings[0].warnings
        );
    }

    #[test]
    fn the_first_sweeps_rate_at_a_frequency() {
        let s = |law, duration_s, rate_hz_per_s, rate_oct_per_min| SweepSpec {
            dofs: Default::default(),
            law,
            start_hz: 2.0,
            end_hz: 18.0,
            duration_s,
            rate_hz_per_s,
            rate_oct_per_min,
            amplitude: Default::default(),
            fade_in_s: 1.0,
            fade_out_s: 1.0,
            pivot_m: [0.0; 3],
        };
        assert_eq!(sweep_rate_at(&s(SweepLaw::Linear, Some(80.0), None, None), 5.0), 0.2);
        assert_eq!(sweep_rate_at(&s(SweepLaw::Linear, None, Some(0.5), None), 5.0), 0.5);
        // 2 -> 18 Hz is log2(9) octaves; over 60 s at 10 Hz: 10 ln2 log2(9) / 60 = 10 ln 9 / 60.
        let log = sweep_rate_at(&s(SweepLaw::Logarithmic, Some(60.0), None, None), 10.0);
        assert!((log - 10.0 * 9f64.ln() / 60.0).abs() < 1e-12, "{log}");
        let by_rate = sweep_rate_at(&s(SweepLaw::Logarithmic, None, None, Some(9f64.log2())), 10.0);
        assert!((by_rate - 10.0 * 9f64.ln() / 60.0).abs() < 1e-12, "{by_rate}");
    }
}
