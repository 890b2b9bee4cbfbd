//! Loss of control: where a recording stops being a measurement of the commanded motion.
//!
//! A sweep is a measurement only while the bench follows its command. When the actuators
//! cannot deliver what the command asks (on the pneumatic bench: the valves' flow capacity
//! during a lateral sweep at high frequency), the position loop can lose control and the
//! platform falls into a large self-sustained oscillation that no longer depends on the
//! command: tens of millimetres and tenths of a radian where a millimetre was asked. An FRF of
//! such a record is meaningless over the whole band (the oscillation's broadband energy
//! divided by a small command spectrum), and a run compared with its baseline shows
//! "resonances" everywhere.
//!
//! [`control_lost_at`] finds the first block in which the driven DOF's tracking error
//! (measured minus commanded, each block's mean removed so the absolute pose offset and
//! slow drift do not count) has an RMS above `ratio` times the commanded RMS of that block
//! (floored at `floor_rel` of the whole command's RMS, so the faded start of a sweep does
//! not count). A bench in control stays well below: its tracking error is `|H - 1|` of the
//! servo FRF, about 0.2..0.6 of the command on the default pneumatic bench; a bench that
//! lost control is at 10..300.

use serde::{Deserialize, Serialize};

/// Settings of the loss-of-control guard (all with documented defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ControlLossConfig {
    /// Tracking-error RMS over commanded RMS in one block above which control is lost
    /// (default 3; 0 disables the guard). A servo resonance of the driven DOF with
    /// `|H| < 4` stays below it; a collapse is one to two orders of magnitude above.
    pub ratio: f64,
    /// Block length in s (default 0.5: several periods above 10 Hz, short enough to locate a
    /// collapse that takes about a second to build).
    pub block_s: f64,
    /// Floor of the commanded RMS per block, as a fraction of the whole command's RMS
    /// (default 0.1).
    pub floor_rel: f64,
    /// Time in s cut before the first out-of-control block (default 2): the oscillation grows
    /// for a few seconds before the tracking error shows it, and the bench's response is
    /// already non-linear there.
    pub guard_s: f64,
}

impl Default for ControlLossConfig {
    fn default() -> Self {
        Self { ratio: 3.0, block_s: 0.5, floor_rel: 0.1, guard_s: 2.0 }
    }
}

/// RMS of `x` about its mean (0 for an empty slice). Two passes (mean, then squared
/// deviations), each summed in 4 independent lanes so that they vectorise.
fn demeaned_rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let n = x.len() as f64;
    let mean = lane_sum(x, |v| v) / n;
    (lane_sum(x, |v| (v - mean) * (v - mean)) / n).sqrt()
}

/// `sum f(x_i)` accumulated in 4 lanes (`i mod 4`), then the lanes and the tail.
#[inline(always)]
fn lane_sum(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let (chunks, tail) = x.as_chunks::<4>();
    let mut acc = [0.0f64; 4];
    for c in chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += f(v);
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail.iter().map(|&v| f(v)).sum::<f64>()
}

/// Start time in s of the first block in which the driven DOF no longer follows its command
/// (see the module docs), or `None` while it does throughout (or the guard is disabled).
/// `command` and `response` are the commanded and measured motion of the driven DOF at
/// `sample_rate_hz` (same unit; the response may carry a constant offset).
pub fn control_lost_at(command: &[f64], response: &[f64], sample_rate_hz: f64, cfg: &ControlLossConfig) -> Option<f64> {
    let n = command.len().min(response.len());
    let block = (cfg.block_s * sample_rate_hz).round() as usize;
    if cfg.ratio <= 0.0 || block < 2 || n < block {
        return None;
    }
    let floor = cfg.floor_rel * demeaned_rms(&command[..n]);
    let mut err = vec![0.0; block];
    (0..n / block).find_map(|b| {
        let (a, e) = (b * block, (b + 1) * block);
        for (k, v) in err.iter_mut().enumerate() {
            *v = response[a + k] - command[a + k];
        }
        let c = demeaned_rms(&command[a..e]).max(floor);
        (c > 0.0 && demeaned_rms(&err) > cfg.ratio * c).then_some(a as f64 / sample_rate_hz)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A 1 mm, 10 Hz command; the response follows with gain `g` and a 0.4 m offset until
    /// `t_loss`, then oscillates at 4 Hz with 40 mm.
    fn signals(g: f64, t_loss: f64) -> (Vec<f64>, Vec<f64>) {
        let fs = 1000.0;
        let cmd: Vec<f64> = (0..10_000).map(|i| 1e-3 * (TAU * 10.0 * i as f64 / fs).sin()).collect();
        let resp = cmd
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let t = i as f64 / fs;
                0.4 + if t < t_loss { g * c } else { 0.04 * (TAU * 4.0 * t).sin() }
            })
            .collect();
        (cmd, resp)
    }

    #[test]
    fn a_collapse_is_located_to_its_block_and_good_tracking_is_not_flagged() {
        let cfg = ControlLossConfig::default();
        // Gain 1.5 (error 0.5 of the command, a servo resonance): in control throughout,
        // whatever the offset.
        let (c, r) = signals(1.5, f64::INFINITY);
        assert_eq!(control_lost_at(&c, &r, 1000.0, &cfg), None);
        // Gain 3.9 (|H - 1| = 2.9 < 3): still in control.
        let (c, r) = signals(3.9, f64::INFINITY);
        assert_eq!(control_lost_at(&c, &r, 1000.0, &cfg), None);
        // Collapse at 6.2 s: the block [6.0, 6.5) s holds 0.3 s of a 40 mm oscillation,
        // error RMS ~ 40 mm / sqrt 2 * sqrt(0.6) ~ 22 mm >> 3 x 0.71 mm: flagged at 6.0 s.
        let (c, r) = signals(1.0, 6.2);
        assert_eq!(control_lost_at(&c, &r, 1000.0, &cfg), Some(6.0));
        // Disabled.
        assert_eq!(control_lost_at(&c, &r, 1000.0, &ControlLossConfig { ratio: 0.0, ..cfg }), None);
    }

    #[test]
    fn demeaned_rms_by_hand() {
        assert_eq!(demeaned_rms(&[]), 0.0);
        // mean 3, deviations -2 0 2 -> RMS sqrt(8/3); 7 samples: 4 in lanes, 3 in the tail.
        assert!((demeaned_rms(&[1.0, 3.0, 5.0]) - (8.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let x = [2.0, 4.0, 2.0, 4.0, 2.0, 4.0, 3.0];
        let expect = (6.0f64 / 7.0).sqrt();
        assert!((demeaned_rms(&x) - expect).abs() < 1e-15, "{}", demeaned_rms(&x));
        assert!((demeaned_rms(&x.map(|v| v + 1e3)) - expect).abs() < 1e-12);
    }

    #[test]
    fn the_faded_start_of_a_command_does_not_count() {
        // The first second of the command is zero (a fade-in), with 5 um of sensor noise on
        // the response: the floor (0.1 of the whole command's RMS) keeps the ratio small.
        let (mut c, mut r) = signals(1.0, f64::INFINITY);
        for i in 0..1000 {
            c[i] = 0.0;
            r[i] = 0.4 + 5e-6 * if i % 2 == 0 { 1.0 } else { -1.0 };
        }
        assert_eq!(control_lost_at(&c, &r, 1000.0, &ControlLossConfig::default()), None);
    }
}
