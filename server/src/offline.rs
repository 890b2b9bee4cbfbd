//! The positioning report of a positioning job (a `move` excitation, seed 000's accuracy
//! test): the errors against the set pose, from the bench's own sensors. The pipeline calls
//! [`positioning_summary`] once, for every caller; the report moves into analysis (issue 17,
//! item 4), so that a real rig's recording is judged by the same code.

use anyhow::Context;
use hexbench_sim::{RunOutput, ValidJob};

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
