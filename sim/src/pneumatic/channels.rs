//! The channels a pneumatic run records, and where each value sits in a cycle's row: the one
//! place that says what a pneumatic recording holds.
//!
//! | row index | channel | unit | what |
//! |---|---|---|---|
//! | 0..6 | `leg_1..6` | m | leg-length sensors |
//! | 6..12 | `pressure_1..6` | Pa | muscle gauge-pressure sensors |
//! | 12..18 | `x, y, z, roll, pitch, yaw` | m, rad | forward kinematics of the measured legs |
//!
//! Commands: `cmd_x .. cmd_yaw` (the set point relative to the neutral pose). Truth (on
//! request): `true_x .. true_yaw`, then `part{k}_w` (m, each loose part's z on its mount).

use nalgebra::Vector6;

use crate::mechanics::MechState;
use crate::output::{DOF_NAMES, DOF_UNITS, Signal};
use crate::run::{Channels, Measured};

/// Measured channels per sample.
pub const MEASURED: usize = 18;
/// Row index of `leg_1`.
const LEGS: usize = 0;
/// Row index of `pressure_1`.
const PRESSURES: usize = 6;
/// Row index of the measured pose's `x`.
const POSE: usize = 12;
/// Truth index of `part0_w` (after the true pose).
const TRUTH_PARTS: usize = 6;

/// One cycle's measured values, in channel order.
pub type Row = [f64; MEASURED];

/// The channels of a run of `n` samples (truth for `parts` loose parts when `record_truth`).
pub(crate) fn channels(n: usize, record_truth: bool, parts: usize) -> Channels {
    let mut measured: Vec<Signal> = Vec::with_capacity(MEASURED);
    for i in 1..=6 {
        measured.push(Signal::with_capacity(&format!("leg_{i}"), "m", n));
    }
    for i in 1..=6 {
        measured.push(Signal::with_capacity(&format!("pressure_{i}"), "Pa", n));
    }
    for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
        measured.push(Signal::with_capacity(name, unit, n));
    }
    let commands = DOF_NAMES.iter().zip(DOF_UNITS).map(|(d, u)| Signal::with_capacity(&format!("cmd_{d}"), u, n)).collect();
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
    for i in 0..6 {
        row[LEGS + i] = m.legs_m[i];
        row[PRESSURES + i] = m.actuators[i];
        row[POSE + i] = m.pose[i];
    }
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
