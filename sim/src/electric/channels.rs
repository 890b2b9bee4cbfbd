//! The channels an electric run records, and where each value sits in a cycle's row, as the
//! declared layout says ([`hexbench_core::layout::ELECTRIC`]: names, units, indices):
//!
//! | row | channel | unit | what |
//! |---|---|---|---|
//! | legs | `leg_1..6` | m | motor encoders, as leg lengths |
//! | actuators, group 0 | `current_a_1..6` | A | phase-A currents at the sample instant |
//! | actuators, group 1 | `current_b_1..6` | A | phase-B currents at the sample instant |
//! | pose | `x, y, z, roll, pitch, yaw` | m, rad | forward kinematics of the measured legs |
//! | telemetry | `current_q_1..6` | A | the drive's q-axis current telemetry, averaged over the sample period centred on the sample instant |
//!
//! Commands: `cmd_x .. cmd_yaw` (the set point relative to the neutral pose). Truth (on
//! request): `true_x .. true_yaw`, `true_leg_1..6` (m), `friction_1..6` (N), then `part{k}_w`
//! (m, each loose part's z on its mount).

use nalgebra::Vector6;

use hexbench_core::Span;
use hexbench_core::layout::{COMMANDS, DOF_NAMES, DOF_UNITS, ELECTRIC, LEG_NAMES};

use crate::mechanics::MechState;
use crate::output::Signal;
use crate::run::{Channels, Measured};

/// Measured channels per sample.
pub const MEASURED: usize = ELECTRIC.len();
/// Where `leg_1..6` sit in the row.
const LEGS: Span = ELECTRIC.legs();
/// Where `current_a_1..6` sit (the actuators' first group of six).
const CURRENT_A: Span = ELECTRIC.actuators().group(0);
/// Where `current_b_1..6` sit (the second).
const CURRENT_B: Span = ELECTRIC.actuators().group(1);
/// Where the measured pose `x .. yaw` sits.
const POSE: Span = ELECTRIC.pose();
/// Where `current_q_1..6` sit.
const CURRENT_Q: Span = ELECTRIC.telemetry();
/// Truth index of `true_leg_1`.
const TRUTH_LEGS: usize = 6;
/// Truth index of `friction_1`.
const TRUTH_FRICTION: usize = 12;
/// Truth index of `part0_w`.
const TRUTH_PARTS: usize = 18;

/// One cycle's measured values, in channel order.
pub type Row = [f64; MEASURED];

/// The phase currents of one sample instant, A.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhaseCurrents {
    /// Phase A of each drive.
    pub a: [f64; 6],
    /// Phase B of each drive.
    pub b: [f64; 6],
}

/// The channels of a run of `n` samples (truth for `parts` loose parts when `record_truth`).
pub(crate) fn channels(n: usize, record_truth: bool, parts: usize) -> Channels {
    let measured = ELECTRIC.channels.iter().map(|c| Signal::with_capacity(c.name, c.unit, n)).collect();
    let commands = COMMANDS.iter().map(|c| Signal::with_capacity(c.name, c.unit, n)).collect();
    let mut truth: Vec<Signal> = Vec::new();
    if record_truth {
        for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
            truth.push(Signal::with_capacity(&format!("true_{name}"), unit, n));
        }
        for leg in LEG_NAMES {
            truth.push(Signal::with_capacity(&format!("true_{leg}"), "m", n));
        }
        for i in 1..=6 {
            truth.push(Signal::with_capacity(&format!("friction_{i}"), "N", n));
        }
        for k in 0..parts {
            truth.push(Signal::with_capacity(&format!("part{k}_w"), "m", n));
        }
    }
    Channels { measured, commands, truth }
}

/// The row of one cycle: encoder legs, phase currents, pose, and the cycle's `I_q` telemetry.
pub(crate) fn row(m: &Measured<PhaseCurrents>, current_q_a: &[f64; 6]) -> Row {
    let mut row = [0.0; MEASURED];
    row[LEGS.range()].copy_from_slice(m.legs_m.as_slice());
    row[CURRENT_A.range()].copy_from_slice(&m.actuators.a);
    row[CURRENT_B.range()].copy_from_slice(&m.actuators.b);
    row[POSE.range()].copy_from_slice(m.pose.as_slice());
    row[CURRENT_Q.range()].copy_from_slice(current_q_a);
    row
}

/// Appends one sample of every truth channel: the true pose, true legs, drive friction
/// forces and each part's z on its mount.
pub(crate) fn record_truth(truth: &mut [Signal], s: &MechState, legs_m: &Vector6<f64>, friction_n: &[f64; 6], parts: usize) {
    for i in 0..6 {
        truth[i].samples.push(s.q[i]);
        truth[TRUTH_LEGS + i].samples.push(legs_m[i]);
        truth[TRUTH_FRICTION + i].samples.push(friction_n[i]);
    }
    for k in 0..parts {
        truth[TRUTH_PARTS + k].samples.push(s.parts[k].q[2]);
    }
}
