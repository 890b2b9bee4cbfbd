//! One offline test: simulate a job, get its baseline, analyse. Shared by `hexbench run` and
//! the regression-case runner.

use anyhow::Context;
use hexbench_analysis::{Analysis, Recording};
use hexbench_sim::{RunOutput, ValidJob};

/// The rigid twin's noise seed: the job's seed mixed with a fixed odd constant, so that the
/// twin sees other noise, as a real repeated run would, and the same job always gets the same
/// twin.
pub fn twin_seed(seed: u64) -> u64 {
    seed ^ 0x9E37_79B9_7F4A_7C15
}

/// Where the baseline of a run comes from.
pub use crate::pipeline::Baseline as BaselineSource;

/// Everything one offline test produced.
#[derive(Debug)]
pub struct OfflineResult {
    /// The simulated run.
    pub output: RunOutput,
    /// Its recording (what analysis saw).
    pub recording: Recording,
    /// The baselines it was compared with.
    pub baselines: Vec<Recording>,
    /// The twin's seed when the baseline was the rigid twin.
    pub twin_seed: Option<u64>,
    /// The analysis, verdict included.
    pub analysis: Analysis,
    /// Wall times of simulation, baseline and analysis, in s.
    pub timing_s: [f64; 3],
}

/// Simulates, gets the baseline, analyses: [`crate::pipeline::execute`] run to the end, for
/// the CLI and the regression runner. `progress(label, fraction)` returns `false` to cancel.
///
/// # Errors
/// A simulation failure, an analysis refusal (for example a baseline of another
/// excitation), or a cancellation.
pub fn run_offline(job: &ValidJob, baseline: BaselineSource, progress: &mut dyn FnMut(&str, f64) -> bool) -> anyhow::Result<OfflineResult> {
    run_offline_with(job, baseline, &hexbench_analysis::DetectConfig::default(), progress)
}

/// [`run_offline`] with a detector configuration other than the default.
///
/// # Errors
/// As [`run_offline`].
pub fn run_offline_with(
    job: &ValidJob,
    baseline: BaselineSource,
    config: &hexbench_analysis::DetectConfig,
    progress: &mut dyn FnMut(&str, f64) -> bool,
) -> anyhow::Result<OfflineResult> {
    let o = crate::pipeline::execute_with(job, baseline, config, &mut |f| progress("run", f))?;
    let analysis = o.analysis.context("cancelled")?;
    Ok(OfflineResult {
        output: o.output,
        recording: o.recording,
        baselines: o.baselines,
        twin_seed: o.twin_seed,
        analysis,
        timing_s: [o.timing.simulate_s, o.timing.baseline_s, o.timing.analyze_s],
    })
}

/// The outcome of a positioning job (a `move` excitation, seed 000's test): the report
/// against the set pose, from the bench's own sensors.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PositioningSummary {
    /// Settling time into the tolerance, in s (`None`: not settled).
    pub settling_time_s: Option<f64>,
    /// Largest steady-state leg error, in m.
    pub steady_leg_error_m: f64,
    /// Largest steady-state x/y/z error, in m.
    pub steady_linear_error_m: f64,
    /// Largest steady-state roll/pitch/yaw error, in arcsec.
    pub steady_angular_error_arcsec: f64,
    /// Errors at the last sample: legs, in m.
    pub final_leg_errors_m: [f64; 6],
    /// Errors at the last sample: x, y, z (m), roll, pitch, yaw (rad).
    pub final_pose_errors: [f64; 6],
    /// Linear tolerance, in m.
    pub tolerance_linear_m: f64,
    /// Angular tolerance, in arcsec.
    pub tolerance_angular_arcsec: f64,
    /// Whether the steady-state errors are within the tolerance.
    pub within_tolerance: bool,
}

/// Whether a job is a positioning job (a move to a set pose) rather than a sweep.
pub fn is_positioning(job: &ValidJob) -> bool {
    matches!(job.spec().excitation, hexbench_sim::excitation::Excitation::Move(_))
}

/// Runs a positioning job and reports its errors against the default tolerance
/// (+-0.01 mm, +-30 arcsec).
///
/// # Errors
/// A simulation failure, or a run without the channels the report needs.
pub fn run_positioning(job: &ValidJob) -> anyhow::Result<(RunOutput, PositioningSummary)> {
    let output = job.run(&mut |_| true).context("simulating the job")?;
    let summary = positioning_summary(job, &output)?;
    Ok((output, summary))
}

/// The positioning report of a positioning job's output (from the measured channels).
///
/// # Errors
/// A run without the channels the report needs.
pub fn positioning_summary(job: &ValidJob, output: &RunOutput) -> anyhow::Result<PositioningSummary> {
    use hexbench_analysis::{ARCSEC_RAD, PositioningTolerance, final_command_pose, positioning_report};
    // Judged by analysis from the recording (measured legs, pose, commands), as a real rig's is.
    let recording = crate::bridge::recording_of(output);
    let hex = job.bench().hexapod();
    let target = final_command_pose(&recording, &hex.neutral_pose()).context("the run has no command channels")?;
    let tol = PositioningTolerance::default();
    let r = positioning_report(&recording, hex, &target, &tol).context("the run lacks leg or pose channels")?;
    let summary = PositioningSummary {
        settling_time_s: r.settling_time_s,
        steady_leg_error_m: r.steady_leg_error_m,
        steady_linear_error_m: r.steady_linear_error_m,
        steady_angular_error_arcsec: r.steady_angular_error_rad / ARCSEC_RAD,
        final_leg_errors_m: r.final_leg_errors_m,
        final_pose_errors: r.final_pose_errors,
        tolerance_linear_m: tol.linear_m,
        tolerance_angular_arcsec: tol.angular_rad / ARCSEC_RAD,
        within_tolerance: r.within_tolerance,
    };
    Ok(summary)
}
