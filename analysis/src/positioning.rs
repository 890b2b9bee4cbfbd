//! The positioning test's judgement (seed 000's accuracy test): leg-length and pose errors
//! over time against a set pose, the settling time and the steady-state errors against a
//! tolerance.
//!
//! It reads a [`Recording`]: the measured legs (`leg_1..6`), the measured pose (`x .. yaw`)
//! and the commands (`cmd_x .. cmd_yaw`), as every bench's layout declares them
//! ([`hexbench_core::layout`]). So a real rig's positioning recording is judged by the same
//! code as a simulated one; the set pose's leg lengths come from the bench's kinematics
//! ([`hexbench_core::Hexapod`]).

use hexbench_core::layout::{COMMAND_NAMES, DOF_NAMES, LEG_NAMES};
use hexbench_core::{Hexapod, Pose};
use nalgebra::Vector6;

use crate::error::{AnalysisError, Result};
use crate::recording::Recording;

/// One arc second, in rad.
pub const ARCSEC_RAD: f64 = std::f64::consts::PI / (180.0 * 3600.0);

/// Positioning tolerance (default: seed 000's specification, +-0.01 mm and +-30 arcsec).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositioningTolerance {
    /// Leg lengths and x, y, z, in m (default: `1e-5`).
    pub linear_m: f64,
    /// Roll, pitch, yaw, in rad (default: 30 arcsec).
    pub angular_rad: f64,
    /// Length of the final window over which the steady-state errors are taken, in s
    /// (default: `0.2`).
    pub steady_window_s: f64,
}

impl Default for PositioningTolerance {
    fn default() -> Self {
        Self { linear_m: 1e-5, angular_rad: 30.0 * ARCSEC_RAD, steady_window_s: 0.2 }
    }
}

/// The report of a positioning run.
#[derive(Debug, Clone, PartialEq)]
pub struct PositioningReport {
    /// The set pose (absolute, m and rad).
    pub target: Pose,
    /// Sample times, s.
    pub time_s: Vec<f64>,
    /// Leg-length errors (measured minus IK of the set pose) per leg over time, m.
    pub leg_errors_m: [Vec<f64>; 6],
    /// Pose errors (measured minus set pose) per DOF over time, m and rad.
    pub pose_errors: [Vec<f64>; 6],
    /// First time from which every error stays within the tolerance to the end of the run
    /// (`None` if the last sample is outside).
    pub settling_time_s: Option<f64>,
    /// Errors at the last sample: legs, m.
    pub final_leg_errors_m: [f64; 6],
    /// Errors at the last sample: pose, m and rad.
    pub final_pose_errors: [f64; 6],
    /// Largest |leg error| over the steady-state window, m.
    pub steady_leg_error_m: f64,
    /// Largest |x|, |y|, |z| error over the steady-state window, m.
    pub steady_linear_error_m: f64,
    /// Largest |roll|, |pitch|, |yaw| error over the steady-state window, rad.
    pub steady_angular_error_rad: f64,
    /// Whether the steady-state errors are within the tolerance.
    pub within_tolerance: bool,
    /// The tolerance used.
    pub tolerance: PositioningTolerance,
}

/// The set pose of a recording: the neutral pose plus the last command (`cmd_x .. cmd_yaw`).
///
/// # Errors
/// [`AnalysisError::MissingChannel`] without a command channel, [`AnalysisError::EmptyChannel`]
/// when one is empty.
pub fn final_command_pose(rec: &Recording, neutral: &Pose) -> Result<Pose> {
    let mut q = *neutral;
    for (k, name) in COMMAND_NAMES.iter().enumerate() {
        let c = rec.command(name).ok_or_else(|| AnalysisError::MissingChannel { channel: (*name).to_owned() })?;
        q[k] += *c.samples.last().ok_or_else(|| AnalysisError::EmptyChannel { channel: (*name).to_owned() })?;
    }
    Ok(q)
}

/// The positioning report of `rec` against the set pose `target`, from the measured legs and
/// pose; `hex` is the bench's kinematics (the set pose's leg lengths).
///
/// # Errors
/// [`AnalysisError::MissingChannel`] without a leg or pose channel, [`AnalysisError::EmptyChannel`]
/// for an empty recording, [`AnalysisError::LengthMismatch`] when they differ in length.
pub fn positioning_report(rec: &Recording, hex: &Hexapod, target: &Pose, tol: &PositioningTolerance) -> Result<PositioningReport> {
    let legs: Vec<&[f64]> = LEG_NAMES.iter().map(|n| rec.require(n)).collect::<Result<_>>()?;
    let pose: Vec<&[f64]> = DOF_NAMES.iter().map(|n| rec.require(n)).collect::<Result<_>>()?;
    let n = legs[0].len();
    if n == 0 {
        return Err(AnalysisError::EmptyChannel { channel: LEG_NAMES[0].to_owned() });
    }
    if let Some((name, c)) = LEG_NAMES.iter().chain(&DOF_NAMES).zip(legs.iter().chain(&pose)).find(|(_, c)| c.len() != n) {
        return Err(AnalysisError::LengthMismatch { channel: (*name).to_owned(), len: c.len(), expected: n });
    }
    let l_target: Vector6<f64> = hex.leg_lengths(target);
    let leg_errors_m: [Vec<f64>; 6] = std::array::from_fn(|i| legs[i].iter().map(|l| l - l_target[i]).collect());
    let pose_errors: [Vec<f64>; 6] = std::array::from_fn(|k| pose[k].iter().map(|v| v - target[k]).collect());
    let time_s: Vec<f64> = (0..n).map(|k| k as f64 / rec.sample_rate_hz).collect();
    let outside = |k: usize| {
        (0..6).any(|i| leg_errors_m[i][k].abs() > tol.linear_m)
            || (0..3).any(|i| pose_errors[i][k].abs() > tol.linear_m)
            || (3..6).any(|i| pose_errors[i][k].abs() > tol.angular_rad)
    };
    let settling_time_s = match (0..n).rev().find(|&k| outside(k)) {
        None => Some(0.0),
        Some(k) if k + 1 < n => Some(time_s[k + 1]),
        Some(_) => None,
    };
    let window = ((tol.steady_window_s * rec.sample_rate_hz).round() as usize).clamp(1, n);
    let w = n - window..n;
    let max_abs = |v: &[f64]| v[w.clone()].iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let steady_leg_error_m = leg_errors_m.iter().map(|v| max_abs(v)).fold(0.0, f64::max);
    let steady_linear_error_m = pose_errors[..3].iter().map(|v| max_abs(v)).fold(0.0, f64::max);
    let steady_angular_error_rad = pose_errors[3..].iter().map(|v| max_abs(v)).fold(0.0, f64::max);
    let within_tolerance =
        steady_leg_error_m <= tol.linear_m && steady_linear_error_m <= tol.linear_m && steady_angular_error_rad <= tol.angular_rad;
    Ok(PositioningReport {
        target: *target,
        final_leg_errors_m: std::array::from_fn(|i| leg_errors_m[i][n - 1]),
        final_pose_errors: std::array::from_fn(|k| pose_errors[k][n - 1]),
        time_s,
        leg_errors_m,
        pose_errors,
        settling_time_s,
        steady_leg_error_m,
        steady_linear_error_m,
        steady_angular_error_rad,
        within_tolerance,
        tolerance: *tol,
    })
}

impl PositioningReport {
    /// A short human-readable summary (for the CLI and test logs).
    pub fn summary(&self) -> String {
        let settle = self.settling_time_s.map_or("not settled".to_owned(), |t| format!("{t:.3} s"));
        format!(
            "settling (+-{:.3} mm, +-{:.0} arcsec): {settle}; steady-state max |error|: legs {:.3e} m, \
             linear {:.3e} m, angular {:.3e} rad ({:.2} arcsec); final leg errors {:?} m; final pose \
             errors {:?}; within tolerance: {}",
            self.tolerance.linear_m * 1e3,
            self.tolerance.angular_rad / ARCSEC_RAD,
            self.steady_leg_error_m,
            self.steady_linear_error_m,
            self.steady_angular_error_rad,
            self.steady_angular_error_rad / ARCSEC_RAD,
            self.final_leg_errors_m.map(|v| (v * 1e9).round() / 1e9),
            self.final_pose_errors.map(|v| (v * 1e9).round() / 1e9),
            self.within_tolerance
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::Channel;
    use approx::assert_relative_eq;
    use hexbench_core::Geometry;
    use hexbench_core::layout::{DOF_UNITS, ELECTRIC};

    /// A recording of a move to `target` on the default geometry: the measured legs and pose
    /// follow `error(k)` (added to the set pose, and to its legs), the commands step to the
    /// target at sample 0.
    fn recording(hex: &Hexapod, target: &Pose, n: usize, fs: f64, error: impl Fn(usize) -> [f64; 6]) -> Recording {
        let l = hex.leg_lengths(target);
        let neutral = hex.neutral_pose();
        let mut channels: Vec<Channel> = ELECTRIC.channels.iter().map(|c| Channel::new(c.name, c.unit, vec![0.0; n])).collect();
        for k in 0..n {
            let e = error(k);
            for i in 0..6 {
                channels[ELECTRIC.legs().at(i)].samples[k] = l[i] + e[i];
                channels[ELECTRIC.pose().at(i)].samples[k] = target[i] + e[i];
            }
        }
        let commands = (0..6).map(|d| Channel::new(COMMAND_NAMES[d], DOF_UNITS[d], vec![target[d] - neutral[d]; n])).collect();
        Recording { sample_rate_hz: fs, channels, commands }
    }

    fn setup() -> (Hexapod, Pose) {
        let hex = Hexapod::new(Geometry::default());
        let target = hex.neutral_pose() + Pose::new(1e-4, 1e-4, 1e-4, 6e-4, 6e-4, 6e-4);
        (hex, target)
    }

    #[test]
    fn the_set_pose_is_neutral_plus_the_last_command() {
        let (hex, target) = setup();
        let rec = recording(&hex, &target, 10, 100.0, |_| [0.0; 6]);
        assert_relative_eq!(final_command_pose(&rec, &hex.neutral_pose()).unwrap(), target, epsilon = 1e-15);
        let mut bare = rec.clone();
        bare.commands.remove(2);
        assert_eq!(final_command_pose(&bare, &hex.neutral_pose()), Err(AnalysisError::MissingChannel { channel: "cmd_z".into() }));
    }

    /// Hand-checkable: an error of 1 um plus 25 um halving every sample (26, 13.5, 7.25, ...
    /// um) is last outside +-10 um at sample 1, so it settles at sample 2 (0.02 s at 100 Hz);
    /// over the steady window (the last 0.2 s) and at the end it is 1 um.
    #[test]
    fn settling_is_the_first_time_after_the_last_excursion() {
        let (hex, target) = setup();
        let n = 100;
        let err = |k: usize| {
            let e = 1e-6 + 2.5e-5 / 2f64.powi(k as i32);
            [e, 0.0, 0.0, 0.0, 0.0, 0.0]
        };
        let tol = PositioningTolerance::default();
        let r = positioning_report(&recording(&hex, &target, n, 100.0, err), &hex, &target, &tol).unwrap();
        assert_eq!(r.settling_time_s, Some(0.02));
        assert!(r.within_tolerance);
        assert_relative_eq!(r.steady_leg_error_m, 1e-6, max_relative = 1e-8);
        assert_relative_eq!(r.steady_linear_error_m, 1e-6, max_relative = 1e-8);
        assert_relative_eq!(r.final_leg_errors_m[0], 1e-6, max_relative = 1e-8);
        assert_eq!(r.steady_angular_error_rad, 0.0);
        assert_eq!(r.time_s.len(), n);
    }

    #[test]
    fn an_error_at_the_last_sample_never_settles() {
        let (hex, target) = setup();
        let n = 50;
        let arcsec_40 = 40.0 * ARCSEC_RAD;
        let r = positioning_report(
            &recording(&hex, &target, n, 100.0, |k| if k == n - 1 { [0.0, 0.0, 0.0, 0.0, 0.0, arcsec_40] } else { [0.0; 6] }),
            &hex,
            &target,
            &PositioningTolerance::default(),
        )
        .unwrap();
        assert_eq!(r.settling_time_s, None);
        assert!(!r.within_tolerance);
        assert_relative_eq!(r.steady_angular_error_rad, arcsec_40, max_relative = 1e-9);
        assert!(r.summary().contains("not settled"), "{}", r.summary());
    }

    #[test]
    fn missing_or_uneven_channels_are_named() {
        let (hex, target) = setup();
        let tol = PositioningTolerance::default();
        let mut rec = recording(&hex, &target, 10, 100.0, |_| [0.0; 6]);
        rec.channels.retain(|c| c.name != "yaw");
        assert_eq!(positioning_report(&rec, &hex, &target, &tol), Err(AnalysisError::MissingChannel { channel: "yaw".into() }));
        let mut rec = recording(&hex, &target, 10, 100.0, |_| [0.0; 6]);
        rec.channels[ELECTRIC.pose().at(1)].samples.pop();
        assert_eq!(
            positioning_report(&rec, &hex, &target, &tol),
            Err(AnalysisError::LengthMismatch { channel: "y".into(), len: 9, expected: 10 })
        );
    }
}
