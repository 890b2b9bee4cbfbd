//! The channels a pneumatic run records, and where each value sits in a cycle's row, as the
//! declared layout says ([`hexbench_core::layout::PNEUMATIC`]: names, units, indices):
//!
//! | row | channel | unit | what |
//! |---|---|---|---|
//! | legs | `leg_1..6` | m | leg-length sensors |
//! | actuators | `pressure_1..6` | Pa | muscle gauge-pressure sensors |
//! | pose | `x, y, z, roll, pitch, yaw` | m, rad | forward kinematics of the measured legs |
//!
//! Commands: `cmd_x .. cmd_yaw` (the set point relative to the neutral pose). Truth (on
//! request): `true_x .. true_yaw`, then `part{k}_w` (m, each loose part's z on its mount).

use nalgebra::Vector6;

use hexbench_core::Span;
use hexbench_core::layout::{COMMANDS, DOF_NAMES, DOF_UNITS, PNEUMATIC};

use crate::mechanics::MechState;
use crate::output::Signal;
use crate::run::{Channels, Measured};

/// Measured channels per sample.
pub const MEASURED: usize = PNEUMATIC.len();
/// Where `leg_1..6` sit in the row.
const LEGS: Span = PNEUMATIC.legs();
/// Where `pressure_1..6` sit.
const PRESSURES: Span = PNEUMATIC.actuators();
/// Where the measured pose `x .. yaw` sits.
const POSE: Span = PNEUMATIC.pose();
/// Truth index of `part0_w` (after the true pose).
const TRUTH_PARTS: usize = 6;

/// One cycle's measured values, in channel order.
pub type Row = [f64; MEASURED];

/// The channels of a run of `n` samples (truth for `parts` loose parts when `record_truth`).
pub(crate) fn channels(n: usize, record_truth: bool, parts: usize) -> Channels {
    let measured = PNEUMATIC.channels.iter().map(|c| Signal::with_capacity(c.name, c.unit, n)).collect();
    let commands = COMMANDS.iter().map(|c| Signal::with_capacity(c.name, c.unit, n)).collect();
    let mut truth: Vec<Signal> = Vec::new();
    if record_truth {
        for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
            truth.push(Signal::with_capacity(&format!("true_{name}"), unit, n));
        }
        for k in 0..parts {
            truth.push(Signal::with_capacity(&format!("part{k}_w"), "m", n));
        }
    }
    Channels { measured, commands, truth }
}

/// The row of one cycle: measured legs, gauge pressures and pose.
pub(crate) fn row(m: &Measured<Vector6<f64>>) -> Row {
    let mut row = [0.0; MEASURED];
    row[LEGS.range()].copy_from_slice(m.legs_m.as_slice());
    row[PRESSURES.range()].copy_from_slice(m.actuators.as_slice());
    row[POSE.range()].copy_from_slice(m.pose.as_slice());
    row
}

/// Appends one sample of every truth channel: the true pose and each part's z on its mount.
pub(crate) fn record_truth(truth: &mut [Signal], s: &MechState, parts: usize) {
    for i in 0..6 {
        truth[i].samples.push(s.q[i]);
    }
    for k in 0..parts {
        truth[TRUTH_PARTS + k].samples.push(s.parts[k].q[2]);
    }
}
