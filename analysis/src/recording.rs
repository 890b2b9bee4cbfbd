//! The analysis input: a [`Recording`] of measured channels and commanded excitation.

use crate::decimate::decimate_boxcar;
use crate::error::{AnalysisError, Result, check_rate};
use crate::finite::all_finite;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// One sampled signal: name, unit and samples (sample `i` at time `i / sample_rate_hz`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Channel {
    /// Channel name, e.g. `"leg_1"`, `"z"`, `"cmd_z"`.
    pub name: String,
    /// Unit string, e.g. `"m"`, `"Pa"`, `"rad"`.
    pub unit: String,
    /// Samples in `unit`.
    pub samples: Vec<f64>,
}

impl Channel {
    /// Creates a channel.
    pub fn new(name: impl Into<String>, unit: impl Into<String>, samples: Vec<f64>) -> Self {
        Self { name: name.into(), unit: unit.into(), samples }
    }

    /// Root mean square of the samples (0 for an empty channel).
    pub fn rms(&self) -> f64 {
        rms(&self.samples)
    }
}

/// RMS of a slice (0 when empty).
pub(crate) fn rms(x: &[f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

/// `(rms(x), rms(x - y))` in one pass over equally long slices (same sums as [`rms`] of `x` and
/// of the difference series).
pub(crate) fn rms_and_difference_rms(x: &[f64], y: &[f64]) -> (f64, f64) {
    if x.is_empty() {
        return (0.0, 0.0);
    }
    let n = x.len().min(y.len());
    let (mut sx, mut sd) = (-0.0f64, -0.0f64);
    for (a, b) in x[..n].iter().zip(&y[..n]) {
        sx += a * a;
        let d = a - b;
        sd += d * d;
    }
    for a in &x[n..] {
        sx += a * a;
    }
    let rd = if n == 0 { 0.0 } else { (sd / n as f64).sqrt() };
    ((sx / x.len() as f64).sqrt(), rd)
}

/// Bitwise equality of two series.
pub(crate) fn bit_identical(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A recording from a bench (simulated or real): same layout for both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recording {
    /// Sample rate in Hz (> 0).
    pub sample_rate_hz: f64,
    /// Measured channels, as each bench's layout declares them ([`hexbench_core::layout`]):
    /// "leg_1".."leg_6" ("m"), the actuator readings ("pressure_1".."pressure_6" in "Pa" on the
    /// pneumatic bench, "current_a_1".."current_b_6" in "A" and the drive's "current_q_1".. on
    /// the electric one), the measured pose "x","y","z" ("m"), "roll","pitch","yaw" ("rad").
    pub channels: Vec<Channel>,
    /// Commanded excitation per DOF, deviation from the neutral pose
    /// ([`hexbench_core::layout::COMMANDS`]): "cmd_x","cmd_y","cmd_z" ("m"), "cmd_roll","cmd_pitch","cmd_yaw" ("rad").
    pub commands: Vec<Channel>,
}

impl Recording {
    /// Measured channel by name.
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// Command channel by name.
    pub fn command(&self, name: &str) -> Option<&Channel> {
        self.commands.iter().find(|c| c.name == name)
    }

    /// Measured channel samples by name, or [`AnalysisError::MissingChannel`].
    pub fn require(&self, name: &str) -> Result<&[f64]> {
        self.channel(name).map(|c| c.samples.as_slice()).ok_or_else(|| AnalysisError::MissingChannel { channel: name.to_string() })
    }

    /// Number of samples per channel (length of the first channel, 0 if none).
    pub fn len(&self) -> usize {
        self.channels.first().or(self.commands.first()).map_or(0, |c| c.samples.len())
    }

    /// True when the recording holds no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Duration in seconds: `len / sample_rate_hz` (0 for an invalid rate).
    pub fn duration_s(&self) -> f64 {
        if self.sample_rate_hz > 0.0 { self.len() as f64 / self.sample_rate_hz } else { 0.0 }
    }

    /// Checks the recording: valid sample rate, at least one channel, all channels (and commands)
    /// non-empty, equally long, finite, and uniquely named.
    pub fn validate(&self) -> Result<()> {
        self.validate_layout()?;
        self.check_finite_where(|_| true)
    }

    /// [`Recording::validate`] without the per-sample finiteness check (rate, names, lengths).
    pub(crate) fn validate_layout(&self) -> Result<()> {
        check_rate(self.sample_rate_hz)?;
        if self.channels.is_empty() {
            return Err(AnalysisError::NoChannels);
        }
        let expected = self.channels[0].samples.len();
        let mut names = HashSet::new();
        for c in self.channels.iter().chain(&self.commands) {
            if !names.insert(c.name.as_str()) {
                return Err(AnalysisError::DuplicateChannel { channel: c.name.clone() });
            }
            if c.samples.is_empty() {
                return Err(AnalysisError::EmptyChannel { channel: c.name.clone() });
            }
            if c.samples.len() != expected {
                return Err(AnalysisError::LengthMismatch { channel: c.name.clone(), len: c.samples.len(), expected });
            }
        }
        Ok(())
    }

    /// Finiteness of the samples of the channels and commands selected by `select`.
    pub(crate) fn check_finite_where(&self, select: impl Fn(&Channel) -> bool) -> Result<()> {
        self.channels.iter().chain(&self.commands).filter(|c| select(c)).try_for_each(Channel::check_finite)
    }
}

impl Channel {
    /// [`AnalysisError::NonFinite`] at the first NaN or infinite sample.
    pub(crate) fn check_finite(&self) -> Result<()> {
        if !all_finite(&self.samples)
            && let Some(index) = self.samples.iter().position(|v| !v.is_finite())
        {
            return Err(AnalysisError::NonFinite { channel: self.name.clone(), index });
        }
        Ok(())
    }
}

impl Recording {
    /// A copy decimated by `factor` with boxcar (block-average) decimation applied identically to
    /// every channel and command; the new rate is `sample_rate_hz / factor`. See [`decimate_boxcar`].
    pub fn decimated(&self, factor: usize) -> Result<Recording> {
        self.validate()?;
        let dec =
            |c: &Channel| -> Result<Channel> { Ok(Channel::new(c.name.clone(), c.unit.clone(), decimate_boxcar(&c.samples, factor)?)) };
        Ok(Recording {
            sample_rate_hz: self.sample_rate_hz / factor as f64,
            channels: self.channels.iter().map(dec).collect::<Result<_>>()?,
            commands: self.commands.iter().map(dec).collect::<Result<_>>()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec() -> Recording {
        Recording {
            sample_rate_hz: 100.0,
            channels: vec![Channel::new("z", "m", vec![0.4; 10])],
            commands: vec![Channel::new("cmd_z", "m", vec![0.0; 10])],
        }
    }

    #[test]
    fn validates_and_reports_problems() {
        let r = rec();
        assert!(r.validate().is_ok());
        assert_eq!(r.len(), 10);
        assert!((r.duration_s() - 0.1).abs() < 1e-12);
        let mut bad = r.clone();
        bad.sample_rate_hz = 0.0;
        assert!(matches!(bad.validate(), Err(AnalysisError::InvalidSampleRate { .. })));
        let mut bad = r.clone();
        bad.channels[0].samples[3] = f64::NAN;
        assert!(matches!(bad.validate(), Err(AnalysisError::NonFinite { index: 3, .. })));
        let mut bad = r.clone();
        bad.commands[0].samples.pop();
        assert!(matches!(bad.validate(), Err(AnalysisError::LengthMismatch { .. })));
        let mut bad = r.clone();
        bad.channels[0].samples.clear();
        bad.commands[0].samples.clear();
        assert!(matches!(bad.validate(), Err(AnalysisError::EmptyChannel { .. })));
        let mut bad = r;
        bad.channels.clear();
        assert!(matches!(bad.validate(), Err(AnalysisError::NoChannels)));
    }

    #[test]
    fn decimation_keeps_layout() {
        let d = rec().decimated(3).unwrap();
        assert_eq!(d.len(), 3);
        assert!((d.sample_rate_hz - 100.0 / 3.0).abs() < 1e-12);
        assert_eq!(d.commands.len(), 1);
    }
}
