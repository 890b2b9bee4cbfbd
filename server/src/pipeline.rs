//! One whole test: run a job on a bench driver, get its baseline, analyse. [`run`] is the one
//! entry point: `hexbench run`, the regression runner and the service's scheduler all call
//! it, so each gives the same verdict for the same job.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use hexbench_analysis::{Analysis, DetectConfig, Detector, Recording};
use hexbench_sim::{JobSpec, RunOutput, SimError, ValidJob};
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

/// Runs a whole test: the job's motion on `driver`, its baseline, the analysis with `detect`.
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
    let t2 = Instant::now();
    let analysis = analyze(job, &recording, &baselines, detect)?;
    timing.analyze_s = t2.elapsed().as_secs_f64();
    Ok(Outcome {
        output,
        recording,
        baselines,
        analysis: Some(analysis),
        positioning: None,
        twin_seed,
        cancelled: false,
        failure: None,
        timing,
    })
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
    Ok(Outcome { output, recording, baselines: Vec::new(), analysis: None, positioning, twin_seed: None, cancelled, failure, timing })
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
