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
    execute_with(job, baseline, &DetectConfig::default(), progress)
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
    let mut timing = Timing::default();
    let t0 = Instant::now();
    let done = |output, recording, twin_seed, timing| Outcome {
        output,
        recording,
        baselines: Vec::new(),
        analysis: None,
        twin_seed,
        cancelled: true,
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
                let output = job.run(&mut report);
                if output.is_err() {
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
            let output = output?;
            timing.simulate_s = t0.elapsed().as_secs_f64();
            timing.baseline_s = twin_s;
            let recording = recording_of(&output);
            if !output.completed {
                return Ok(done(output, recording, Some(seed), timing));
            }
            let twin_out = twin_out?;
            if !twin_out.completed {
                return Ok(done(output, recording, Some(seed), timing));
            }
            (output, vec![recording_of(&twin_out)], Some(seed))
        }
        Baseline::Recordings(r) => {
            let output = job.run(&mut |f| progress(f * 0.95))?;
            timing.simulate_s = t0.elapsed().as_secs_f64();
            (output, r, None)
        }
    };
    let recording = recording_of(&output);
    if !output.completed || !progress(0.95) {
        return Ok(done(output, recording, seed, timing));
    }
    let t2 = Instant::now();
    let analysis = analyze_with(job, &recording, &baselines, config)?;
    timing.analyze_s = t2.elapsed().as_secs_f64();
    Ok(Outcome { output, recording, baselines, analysis: Some(analysis), twin_seed: seed, cancelled: false, timing })
}
