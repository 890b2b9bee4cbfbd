//! Error types of the crate. Every fallible public function returns [`AnalysisError`].

use thiserror::Error;

/// A CSV parse error with the 1-based line number of the offending line.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("CSV line {line}: {reason}")]
pub struct CsvError {
    /// 1-based line number (line 1 is the header).
    pub line: usize,
    /// Human readable reason.
    pub reason: String,
}

/// Everything that can go wrong in analysis. Bad input is always reported, never panics.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AnalysisError {
    /// The recording has no measured channels.
    #[error("recording has no channels")]
    NoChannels,
    /// A channel has no samples.
    #[error("channel `{channel}` is empty")]
    EmptyChannel {
        /// Channel name.
        channel: String,
    },
    /// A channel's length differs from the first channel's.
    #[error("channel `{channel}` has {len} samples, expected {expected}")]
    LengthMismatch {
        /// Channel name.
        channel: String,
        /// Its length.
        len: usize,
        /// Expected length.
        expected: usize,
    },
    /// Two channels share a name.
    #[error("duplicate channel `{channel}`")]
    DuplicateChannel {
        /// Channel name.
        channel: String,
    },
    /// Sample rate is zero, negative or not finite.
    #[error("invalid sample rate {sample_rate_hz} Hz")]
    InvalidSampleRate {
        /// The offending rate in Hz.
        sample_rate_hz: f64,
    },
    /// A sample is NaN or infinite.
    #[error("channel `{channel}` has a non-finite sample at index {index}")]
    NonFinite {
        /// Channel name (or "input" for raw slices).
        channel: String,
        /// 0-based sample index.
        index: usize,
    },
    /// A required channel is absent.
    #[error("missing channel `{channel}`")]
    MissingChannel {
        /// Channel name.
        channel: String,
    },
    /// Run and baseline sample rates differ.
    #[error("sample rates differ: run {run_hz} Hz, baseline {baseline_hz} Hz")]
    SampleRateMismatch {
        /// Run sample rate in Hz.
        run_hz: f64,
        /// Baseline sample rate in Hz.
        baseline_hz: f64,
    },
    /// Run and baseline lengths differ.
    #[error("recording lengths differ: run {run} samples, baseline {baseline} samples")]
    RecordingLengthMismatch {
        /// Run length in samples.
        run: usize,
        /// Baseline length in samples.
        baseline: usize,
    },
    /// Run and baseline have different channel sets.
    #[error("channel sets differ: missing in baseline {missing_in_baseline:?}, missing in run {missing_in_run:?}")]
    ChannelSetMismatch {
        /// Channels the run has and the baseline lacks.
        missing_in_baseline: Vec<String>,
        /// Channels the baseline has and the run lacks.
        missing_in_run: Vec<String>,
    },
    /// The commanded excitation differs between run and baseline.
    #[error("excitation differs on `{channel}`: relative RMS difference {rms_difference}")]
    ExcitationMismatch {
        /// Command channel name.
        channel: String,
        /// RMS of the difference over RMS of the run's command.
        rms_difference: f64,
    },
    /// All commands are zero: nothing was excited.
    #[error("no excitation: all command channels are zero")]
    NoExcitation,
    /// Not enough samples for the requested operation.
    #[error("signal too short: {len} samples, need at least {min}")]
    TooShort {
        /// Available samples.
        len: usize,
        /// Required samples.
        min: usize,
    },
    /// Two slices that must match in length do not.
    #[error("slice lengths differ: {left} vs {right}")]
    SliceLengthMismatch {
        /// First length.
        left: usize,
        /// Second length.
        right: usize,
    },
    /// A parameter is out of range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// No baseline recording was given.
    #[error("at least one baseline recording is required")]
    NoBaseline,
    /// CSV parsing failed.
    #[error(transparent)]
    Csv(#[from] CsvError),
}

/// Crate result alias.
pub type Result<T> = std::result::Result<T, AnalysisError>;

/// Checks a sample rate.
pub(crate) fn check_rate(sample_rate_hz: f64) -> Result<()> {
    if sample_rate_hz.is_finite() && sample_rate_hz > 0.0 { Ok(()) } else { Err(AnalysisError::InvalidSampleRate { sample_rate_hz }) }
}
