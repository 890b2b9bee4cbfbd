//! A validated excitation: what [`super::Profile`] evaluates.

use nalgebra::{Vector3, Vector6};

use super::sweep::{AmplitudeLaw, Envelope, FrequencyLaw};

/// A validated excitation: every number finite and in range. Build a [`Profile`](super::Profile) from it.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidExcitation {
    pub(crate) motion: Motion,
    pub(crate) pivot_m: Vector3<f64>,
    pub(crate) duration_s: f64,
    pub(crate) sample_rate_hz: f64,
}

/// The validated motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Motion {
    /// `m(t) = direction * s(t)`, `s = a(f) e(t) sin(phi(t))`.
    Oscillation { direction: Vector6<f64>, freq: FrequencyLaw, amplitude: AmplitudeLaw, envelope: Envelope },
    /// `m(t) = target * s(t / move_s)`, quintic `s`.
    Move { target: Vector6<f64>, move_s: f64 },
}

impl ValidExcitation {
    /// Total duration of the excitation, in s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The sample rate it was validated for (its frequencies are below half of it), in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }
}
