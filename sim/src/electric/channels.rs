//! The channels an electric run records, and where each value sits in a cycle's row: the one
//! place that says what an electric recording holds.
//!
//! | row index | channel | unit | what |
//! |---|---|---|---|
//! | 0..6 | `leg_1..6` | m | motor encoders, as leg lengths |
//! | 6..12 | `current_a_1..6` | A | phase-A currents at the sample instant |
//! | 12..18 | `current_b_1..6` | A | phase-B currents at the sample instant |
//! | 18..24 | `x, y, z, roll, pitch, yaw` | m, rad | forward kinematics of the measured legs |
//! | 24..30 | `current_q_1..6` | A | the drive's q-axis current telemetry, averaged over the sample period centred on the sample instant |
//!
//! Commands: `cmd_x .. cmd_yaw` (the set point relative to the neutral pose). Truth (on
//! request): `true_x .. true_yaw`, `true_leg_1..6` (m), `friction_1..6` (N), then `part{k}_w`
//! (m, each loose part's z on its mount).

use nalgebra::Vector6;

use crate::mechanics::MechState;
use crate::output::{DOF_NAMES, DOF_UNITS, Signal};
use crate::run::{Channels, Measured};

/// Measured channels per sample.
pub const MEASURED: usize = 30;
/// Row index of `leg_1`.
const LEGS: usize = 0;
/// Row index of `current_a_1`.
const CURRENT_A: usize = 6;
/// Row index of `current_b_1`.
const CURRENT_B: usize = 12;
/// Row index of the measured pose's `x`.
const POSE: usize = 18;
/// Row index of `current_q_1`.
const CURRENT_Q: usize = 24;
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
    let mut measured: Vec<Signal> = Vec::with_capacity(MEASURED);
    for i in 1..=6 {
        measured.push(Signal::with_capacity(&format!("leg_{i}"), "m", n));
    }
    for i in 1..=6 {
        measured.push(Signal::with_capacity(&format!("current_a_{i}"), "A", n));
    }
    for i in 1..=6 {
        measured.push(Signal::with_capacity(&format!("current_b_{i}"), "A", n));
    }
    for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
        measured.push(Signal::with_capacity(name, unit, n));
    }
    for i in 1..=6 {
        measured.push(Signal::with_capacity(&format!("current_q_{i}"), "A", n));
    }
    let commands = DOF_NAMES.iter().zip(DOF_UNITS).map(|(d, u)| Signal::with_capacity(&format!("cmd_{d}"), u, n)).collect();
    let mut truth: Vec<Signal> = Vec::new();
    if record_truth {
        for (name, unit) in DOF_NAMES.iter().zip(DOF_UNITS) {
            truth.push(Signal::with_capacity(&format!("true_{name}"), unit, n));
        }
        for i in 1..=6 {
            truth.push(Signal::with_capacity(&format!("true_leg_{i}"), "m", n));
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
    for i in 0..6 {
        row[LEGS + i] = m.legs_m[i];
        row[CURRENT_A + i] = m.actuators.a[i];
        row[CURRENT_B + i] = m.actuators.b[i];
        row[POSE + i] = m.pose[i];
        row[CURRENT_Q + i] = current_q_a[i];
    }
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
