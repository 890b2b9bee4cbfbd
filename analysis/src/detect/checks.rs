//! Checks on the recordings before anything is computed: can run and baseline be compared,
//! which command is the reference, did the bench lose control, and the record's cut.

use crate::channels::{LEG_CHANNELS, POSE_CHANNELS, commanded_dof};
use crate::control::{ControlLossConfig, control_lost_at};
use crate::error::{AnalysisError, Result};
use crate::recording::{Channel, Recording, rms_and_difference_rms};
use crate::wrench::BenchModel;

/// Checks that `run` and `base` can be compared.
pub fn check_compatible(run: &Recording, base: &Recording, tolerance: f64) -> Result<()> {
    check_same_layout(run, base)?;
    for c in &run.commands {
        let Some(o) = base.command(&c.name) else {
            continue;
        };
        let (r, diff) = rms_and_difference_rms(&c.samples, &o.samples);
        check_excitation(c, r, diff, tolerance)?;
    }
    Ok(())
}

/// [`check_compatible`] plus, in the same pass over the commands, the finiteness of both
/// recordings' commands and the RMS of each run command (in `run.commands` order). A
/// non-finite sample makes a sum of squares non-finite, so the commands are scanned for the
/// first bad sample only then.
pub(super) fn check_compatible_commands(run: &Recording, base: &Recording, tolerance: f64) -> Result<Vec<f64>> {
    check_same_layout(run, base)?;
    run.commands
        .iter()
        .map(|c| {
            let Some(o) = base.command(&c.name) else {
                c.check_finite()?;
                return Ok(c.rms());
            };
            let (r, diff) = rms_and_difference_rms(&c.samples, &o.samples);
            if !(r.is_finite() && diff.is_finite()) {
                c.check_finite()?;
                o.check_finite()?;
            }
            check_excitation(c, r, diff, tolerance)?;
            Ok(r)
        })
        .collect()
}

/// The RMS of each command of `rec` (in `rec.commands` order), each checked finite.
pub(super) fn command_rms(rec: &Recording) -> Result<Vec<f64>> {
    rec.commands
        .iter()
        .map(|c| {
            c.check_finite()?;
            Ok(c.rms())
        })
        .collect()
}

/// Sample rate, channel set and length of `run` and `base` agree.
fn check_same_layout(run: &Recording, base: &Recording) -> Result<()> {
    if (run.sample_rate_hz - base.sample_rate_hz).abs() > 1e-9 * run.sample_rate_hz {
        return Err(AnalysisError::SampleRateMismatch { run_hz: run.sample_rate_hz, baseline_hz: base.sample_rate_hz });
    }
    let names = |r: &Recording| -> Vec<String> {
        let mut v: Vec<String> = r.channels.iter().chain(&r.commands).map(|c| c.name.clone()).collect();
        v.sort();
        v
    };
    let (a, b) = (names(run), names(base));
    if a != b {
        return Err(AnalysisError::ChannelSetMismatch {
            missing_in_baseline: a.iter().filter(|n| !b.contains(n)).cloned().collect(),
            missing_in_run: b.iter().filter(|n| !a.contains(n)).cloned().collect(),
        });
    }
    if run.len() != base.len() {
        return Err(AnalysisError::RecordingLengthMismatch { run: run.len(), baseline: base.len() });
    }
    Ok(())
}

/// The relative RMS difference `diff / r` of command `c` is within `tolerance`.
fn check_excitation(c: &Channel, r: f64, diff: f64, tolerance: f64) -> Result<()> {
    let rel = if r > 0.0 {
        diff / r
    } else if diff > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    if rel > tolerance {
        return Err(AnalysisError::ExcitationMismatch { channel: c.name.clone(), rms_difference: rel });
    }
    Ok(())
}

/// Validation as `Recording::validate` of the channels analysis does not decimate (the
/// decimated ones are checked in [`super::stages::decimate_checked`], one pass over memory
/// instead of two; the commands in the compatibility pass).
pub(super) fn check_unprepared(rec: &Recording, model: Option<&dyn BenchModel>) -> Result<()> {
    let actuators = model.map(|m| m.actuator_channels()).unwrap_or_default();
    let prepared_channel =
        |c: &Channel| POSE_CHANNELS.contains(&c.name.as_str()) || LEG_CHANNELS.contains(&c.name.as_str()) || actuators.contains(&c.name);
    rec.channels.iter().filter(|c| !prepared_channel(c)).try_for_each(Channel::check_finite)
}

/// What the analysis is referred to: the reference command, the pose DOF it drives and every
/// driven DOF.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Reference {
    /// The reference command channel (the command with the largest RMS).
    pub command: String,
    /// The pose channel the reference commands.
    pub driven_pose: String,
    /// Every commanded DOF with an RMS above `1e-12` of the largest (without the prefix).
    pub driven_dofs: Vec<String>,
}

impl Reference {
    /// The reference of `rec` from its commands' RMS (in `rec.commands` order).
    pub(super) fn of(rec: &Recording, cmd_rms: &[f64]) -> Result<Self> {
        let rms_max = cmd_rms.iter().copied().fold(0.0, f64::max);
        if rms_max <= 0.0 {
            return Err(AnalysisError::NoExcitation);
        }
        let driven_dofs: Vec<String> = rec
            .commands
            .iter()
            .zip(cmd_rms)
            .filter(|(_, r)| **r > 1e-12 * rms_max)
            .map(|(c, _)| commanded_dof(&c.name).to_string())
            .collect();
        let command = rec
            .commands
            .iter()
            .zip(cmd_rms)
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(c, _)| c.name.clone())
            .ok_or(AnalysisError::NoExcitation)?;
        let driven_pose = commanded_dof(&command).to_string();
        Ok(Self { command, driven_pose, driven_dofs })
    }

    /// The same reference command driving the same pose DOF as `other` (the driven DOFs
    /// aside).
    pub(super) fn same_drive(&self, other: &Reference) -> bool {
        self.command == other.command && self.driven_pose == other.driven_pose
    }

    /// Loss of control ([`control_lost_at`]) of the driven DOF in `rec`, in s.
    pub(super) fn control_loss_in(&self, rec: &Recording, cfg: &ControlLossConfig) -> Option<f64> {
        let (c, r) = (rec.command(&self.command)?, rec.channel(&self.driven_pose)?);
        control_lost_at(&c.samples, &r.samples, rec.sample_rate_hz, cfg)
    }

    /// The reference command's samples in `rec`.
    pub(super) fn samples<'r>(&self, rec: &'r Recording) -> Result<&'r [f64]> {
        Ok(&rec.command(&self.command).ok_or(AnalysisError::NoExcitation)?.samples)
    }
}

/// The first `n` samples of every channel and command of a recording.
pub(super) fn truncated(rec: &Recording, n: usize) -> Recording {
    let cut = |c: &Channel| Channel::new(c.name.clone(), c.unit.clone(), c.samples[..n.min(c.samples.len())].to_vec());
    Recording {
        sample_rate_hz: rec.sample_rate_hz,
        channels: rec.channels.iter().map(cut).collect(),
        commands: rec.commands.iter().map(cut).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truncation_keeps_the_first_samples_of_every_signal() {
        let rec = Recording {
            sample_rate_hz: 10.0,
            channels: vec![Channel::new("z", "m", vec![1.0, 2.0, 3.0, 4.0])],
            commands: vec![Channel::new("cmd_z", "m", vec![5.0, 6.0, 7.0, 8.0])],
        };
        let t = truncated(&rec, 3);
        assert_eq!(t.channels[0].samples, [1.0, 2.0, 3.0]);
        assert_eq!(t.commands[0].samples, [5.0, 6.0, 7.0]);
        assert_eq!((t.sample_rate_hz, t.channels[0].name.as_str(), t.commands[0].unit.as_str()), (10.0, "z", "m"));
    }

    #[test]
    fn command_pass_checks_finiteness_and_measures_rms() {
        let rec = |cmd: Vec<f64>| Recording {
            sample_rate_hz: 100.0,
            channels: vec![Channel::new("z", "m", vec![0.0; 8])],
            commands: vec![Channel::new("cmd_z", "m", cmd), Channel::new("cmd_x", "m", vec![0.0; 8])],
        };
        let x: Vec<f64> = (0..8).map(|i| (i as f64 * 0.9).sin()).collect();
        let run = rec(x.clone());
        let rms = check_compatible_commands(&run, &rec(x.clone()), 1e-6).unwrap();
        assert_eq!(rms, vec![run.commands[0].rms(), 0.0]);
        for (in_run, bad) in [(true, f64::NAN), (false, f64::NAN), (false, f64::INFINITY), (true, f64::NEG_INFINITY)] {
            let mut y = x.clone();
            y[5] = bad;
            let (r, b) = if in_run { (rec(y), rec(x.clone())) } else { (rec(x.clone()), rec(y)) };
            match check_compatible_commands(&r, &b, 1e-6) {
                Err(AnalysisError::NonFinite { channel, index }) => assert_eq!((channel.as_str(), index), ("cmd_z", 5)),
                other => panic!("{in_run} {bad}: {other:?}"),
            }
        }
        let mut y = x.clone();
        y[2] += 0.1;
        assert!(matches!(check_compatible_commands(&run, &rec(y), 1e-6), Err(AnalysisError::ExcitationMismatch { .. })));
    }

    #[test]
    fn the_reference_is_the_strongest_command() {
        let rec = Recording {
            sample_rate_hz: 100.0,
            channels: vec![Channel::new("z", "m", vec![0.0; 4])],
            commands: vec![
                Channel::new("cmd_x", "m", vec![0.0; 4]),
                Channel::new("cmd_z", "m", vec![1.0; 4]),
                Channel::new("cmd_roll", "rad", vec![0.5; 4]),
            ],
        };
        let r = Reference::of(&rec, &command_rms(&rec).unwrap()).unwrap();
        assert_eq!((r.command.as_str(), r.driven_pose.as_str()), ("cmd_z", "z"));
        assert_eq!(r.driven_dofs, ["z", "roll"]);
        assert!(matches!(Reference::of(&rec, &[0.0, 0.0, 0.0]), Err(AnalysisError::NoExcitation)));
    }
}
