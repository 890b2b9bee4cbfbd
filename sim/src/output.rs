//! What a simulated run gives back: named, unit-carrying sampled channels.

/// One sampled channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// Channel name, e.g. `leg_1`, `pressure_3`, `z`, `cmd_z`.
    pub name: String,
    /// Unit, e.g. `m`, `Pa`, `rad`.
    pub unit: String,
    /// Samples at the run's sample rate.
    pub samples: Vec<f64>,
}

impl Signal {
    /// An empty channel with room for `n` samples.
    pub fn with_capacity(name: &str, unit: &str, n: usize) -> Self {
        Self { name: name.to_owned(), unit: unit.to_owned(), samples: Vec::with_capacity(n) }
    }
}

/// Figures a run reports about itself.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RunStats {
    /// Most Newton iterations forward kinematics needed for one sample.
    pub max_fk_iterations: usize,
    /// Largest leg tracking error (commanded minus measured), in m.
    pub max_leg_error_m: f64,
    /// Lowest and highest measured actuator reading (gauge pressure in Pa, or current in A).
    pub actuator_range: (f64, f64),
    /// Control cycles run.
    pub cycles: usize,
}

/// A recording produced by a simulated bench: the bench's own sensors only, plus the
/// commanded excitation. `truth` holds simulator-internal states for tests and diagnostics;
/// it must never be passed to detection.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutput {
    /// Sample rate, in Hz.
    pub sample_rate_hz: f64,
    /// Measured channels: `leg_1..6` (m), actuator channels, measured pose `x, y, z` (m),
    /// `roll, pitch, yaw` (rad).
    pub channels: Vec<Signal>,
    /// Commanded motion per DOF relative to the neutral pose: `cmd_x .. cmd_yaw`.
    pub commands: Vec<Signal>,
    /// Simulator truth, only when asked for (`RunOptions::record_truth`).
    pub truth: Vec<Signal>,
    /// False when the run was cancelled before its end (the samples so far are kept).
    pub completed: bool,
    /// Run statistics.
    pub stats: RunStats,
}

impl RunOutput {
    /// A channel by name, measured, command or truth.
    pub fn channel(&self, name: &str) -> Option<&Signal> {
        self.channels.iter().chain(&self.commands).chain(&self.truth).find(|s| s.name == name)
    }

    /// Samples recorded.
    pub fn len(&self) -> usize {
        self.channels.first().map_or(0, |s| s.samples.len())
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Watches a run cycle by cycle. A real-time controller paces its loop against the clock
/// and streams the samples out with it; the simulator itself stays free of I/O.
pub trait CycleObserver {
    /// Called once per control cycle, when the cycle's samples are complete (after the plant
    /// has been advanced over the cycle: the electric bench's `I_q` telemetry averages over
    /// it), with the cycle index and this cycle's measured values in channel order (`leg_1..6`,
    /// then the actuator channels, then the measured pose, then the electric bench's telemetry;
    /// each bench's `channels` module lists them). Returns `false` to end the run there (the
    /// samples so far, this cycle's included, are kept and the output is marked
    /// `completed = false`).
    fn cycle(&mut self, step: usize, measured: &[f64]) -> bool;
}
