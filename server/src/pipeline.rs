//! One whole test: simulate the job, get its baseline, analyse. Shared by the service's
//! scheduler (and meant for `hexbench run` too), so both give the same verdict for a job.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use hexbench_analysis::{Analysis, DetectConfig, Detector, Recording};
use hexbench_sim::{RunOutput, ValidJob};
use serde::Serialize;

use crate::bridge::recording_of;
pub use crate::offline::twin_seed;

/// What the run is compared against.
#[derive(Debug, Clone)]
pub enum Baseline {
    /// The job's rigid twin, simulated with [`twin_seed`].
    RigidTwin,
    /// Stored recordings (a chosen run, or a specimen's marked baselines).
    Recordings(Vec<Recording>),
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
    /// Simulating the job.
    pub simulate_s: f64,
    /// Simulating the rigid twin, in parallel with the job (0 for stored baselines).
    pub baseline_s: f64,
    /// The analysis.
    pub analyze_s: f64,
}

/// The result of a test.
#[derive(Debug)]
pub struct Outcome {
    /// The simulator's output (`completed == false` when cancelled during the run).
    pub output: RunOutput,
    /// The same as a recording.
    pub recording: Recording,
    /// The baselines it was compared with (empty when cancelled before the analysis).
    pub baselines: Vec<Recording>,
    /// The analysis; `None` when cancelled before it.
    pub analysis: Option<Analysis>,
    /// Seed of the rigid twin when that was the baseline.
    pub twin_seed: Option<u64>,
    /// Whether the caller cancelled.
    pub cancelled: bool,
    /// Why the run failed part-way (from the driver); no analysis then.
    pub failure: Option<String>,
    /// Stage times.
    pub timing: Timing,
}

/// Why a test failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The simulator failed (diverged, FK did not converge, ...).
    #[error("simulation: {0}")]
    Sim(#[from] hexbench_sim::SimError),
    /// The analysis refused the recordings.
    #[error("analysis: {0}")]
    Analysis(#[from] hexbench_analysis::AnalysisError),
    /// The bench could not run the job (no link, handshake refused, limits).
    #[error("{0}")]
    Bench(String),
}

/// Analyses `run` against `baselines` with the job's bench model.
///
/// # Errors
/// When the recordings cannot be compared.
pub fn analyze(job: &ValidJob, run: &Recording, baselines: &[Recording]) -> Result<Analysis, hexbench_analysis::AnalysisError> {
    analyze_with(job, run, baselines, &DetectConfig::default())
}

/// [`analyze`] with a detector configuration other than the default (the regression tests
/// use a deliberately broken one to show the catalog catches it).
///
/// # Errors
/// When the recordings cannot be compared.
pub fn analyze_with(
    job: &ValidJob,
    run: &Recording,
    baselines: &[Recording],
    config: &DetectConfig,
) -> Result<Analysis, hexbench_analysis::AnalysisError> {
    let model = crate::bridge::model_of(job.bench());
    Detector::new(*config).analyze(run, baselines, Some(model.as_ref()))
}

/// Runs a whole test. `progress` gets the overall fraction done and returns `false` to cancel:
/// the simulation then stops within one control cycle and the outcome keeps what was recorded.
///
/// With the rigid twin as baseline, the twin is simulated on a second thread while the job
/// runs (the two are independent), which halves the time to a verdict on an idle machine.
///
/// # Errors
/// When the simulation or the analysis fails.
pub fn execute(job: &ValidJob, baseline: Baseline, progress: &mut dyn FnMut(f64) -> bool) -> Result<Outcome, PipelineError> {
    execute_on_with(&InProcess, job, baseline, &DetectConfig::default(), progress)
}

/// [`execute`] with a detector configuration other than the default.
///
/// # Errors
/// When the simulation or the analysis fails.
pub fn execute_with(
    job: &ValidJob,
    baseline: Baseline,
    config: &DetectConfig,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<Outcome, PipelineError> {
    execute_on_with(&InProcess, job, baseline, config, progress)
}

/// [`execute`] with the job's motion run by `driver`.
///
/// # Errors
/// When the run or the analysis fails.
pub fn execute_on(
    driver: &dyn BenchDriver,
    job: &ValidJob,
    baseline: Baseline,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<Outcome, PipelineError> {
    execute_on_with(driver, job, baseline, &DetectConfig::default(), progress)
}

/// [`execute_on`] with a detector configuration other than the default.
///
/// # Errors
/// When the run or the analysis fails.
pub fn execute_on_with(
    driver: &dyn BenchDriver,
    job: &ValidJob,
    baseline: Baseline,
    config: &DetectConfig,
    progress: &mut dyn FnMut(f64) -> bool,
) -> Result<Outcome, PipelineError> {
    if crate::offline::is_positioning(job) {
        // A move to a set pose: no baseline, no spectra; the caller reports the positioning errors.
        let t0 = Instant::now();
        let DriverRun { output, failure } = driver.run(job, progress)?;
        let timing = Timing { simulate_s: t0.elapsed().as_secs_f64(), ..Timing::default() };
        let recording = recording_of(&output);
        let cancelled = failure.is_none() && !output.completed;
        return Ok(Outcome { output, recording, baselines: Vec::new(), analysis: None, twin_seed: None, cancelled, failure, timing });
    }
    let failure;
    let mut timing = Timing::default();
    let t0 = Instant::now();
    let done = |output: RunOutput, recording, twin_seed, timing, failure: Option<String>| Outcome {
        output,
        recording,
        baselines: Vec::new(),
        analysis: None,
        twin_seed,
        cancelled: failure.is_none(),
        failure,
        timing,
    };
    let (output, baselines, seed) = match baseline {
        Baseline::RigidTwin => {
            let seed = twin_seed(job.spec().seed);
            let twin = job.spec().rigid_twin(seed).validate()?;
            let cancel = AtomicBool::new(false);
            let twin_f = AtomicU64::new(0f64.to_bits());
            let (output, twin_out, twin_s) = std::thread::scope(|sc| {
                let handle = sc.spawn(|| {
                    let t = Instant::now();
                    let out = twin.run(&mut |f| {
                        twin_f.store(f.to_bits(), Ordering::Relaxed);
                        !cancel.load(Ordering::Relaxed)
                    });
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
                let (twin_out, twin_s) = handle.join().unwrap_or((
                    Err(hexbench_sim::SimError::Diverged { time_s: 0.0, what: "the rigid twin's thread panicked".into() }),
                    0.0,
                ));
                (output, twin_out, twin_s)
            });
            let DriverRun { output, failure: f } = output?;
            failure = f;
            timing.simulate_s = t0.elapsed().as_secs_f64();
            timing.baseline_s = twin_s;
            let recording = recording_of(&output);
            if !output.completed || failure.is_some() {
                return Ok(done(output, recording, Some(seed), timing, failure));
            }
            let twin_out = twin_out?;
            if !twin_out.completed {
                return Ok(done(output, recording, Some(seed), timing, None));
            }
            (output, vec![recording_of(&twin_out)], Some(seed))
        }
        Baseline::Recordings(r) => {
            let DriverRun { output, failure: f } = driver.run(job, &mut |f| progress(f * 0.95))?;
            failure = f;
            timing.simulate_s = t0.elapsed().as_secs_f64();
            (output, r, None)
        }
    };
    let recording = recording_of(&output);
    if failure.is_some() || !output.completed || !progress(0.95) {
        return Ok(done(output, recording, seed, timing, failure));
    }
    let t2 = Instant::now();
    let analysis = analyze_with(job, &recording, &baselines, config)?;
    timing.analyze_s = t2.elapsed().as_secs_f64();
    Ok(Outcome { output, recording, baselines, analysis: Some(analysis), twin_seed: seed, cancelled: false, failure: None, timing })
}
