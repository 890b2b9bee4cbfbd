//! `hexbench-analysis`: spectra, FRFs and loose-part detection on hexapod recordings.
//!
//! A pure library (no I/O, no threads) that never depends on the simulator. Input is a
//! [`Recording`]; simulated runs and real rigs go through the same code.
//!
//! # Overview
//! - Building blocks: [`Window`] scaling, [`SpectrumAnalyzer`] (cached realfft/rustfft plans,
//!   amplitude spectra with sub-bin [`interpolate_peak`]), [`welch_cross`] (PSD, CSD, H1,
//!   coherence), [`stft()`], [`instantaneous`] (Hilbert phase/frequency), [`decimate_boxcar`] and
//!   [`decimate_fir`] with [`antialias_taps`],
//!   [`track_harmonic`] (tracking filter), [`find_peaks`] / [`half_power_band`],
//!   [`fit_resonance`] (variable projection), [`wrench_series`] via a [`BenchModel`].
//! - Detection: [`Detector::analyze`] / [`detect()`] compare a run against baselines and return a
//!   [`Verdict`] with [`Finding`]s (frequency, damping, strength, DOFs, legs, location, onset,
//!   harmonics, kind) plus plot-ready curves ([`Analysis`]).
//! - Positioning: [`positioning_report`] judges a move to a set pose (seed 000's accuracy test):
//!   settling time and steady-state errors against a [`PositioningTolerance`].
//! - Text I/O: [`write_csv`] / [`read_csv`] (bit-exact round trip).
#![deny(missing_docs)]

pub mod channels;
pub mod compare;
pub mod control;
pub mod csv;
pub mod decimate;
pub mod drift;
pub mod error;
mod finite;
pub mod hilbert;
pub mod onset;
pub mod peaks;
pub mod positioning;
pub mod recording;
pub mod resonance;
mod simd;
mod sliding;
pub mod spectrum;
pub mod stft;
pub mod tracking;
pub mod welch;
pub mod window;
pub mod wrench;

pub use channels::{COMMAND_PREFIX, LEG_CHANNELS, POSE_CHANNELS, TIME_COLUMN, WRENCH_CHANNELS, WRENCH_PREFIX};
pub use compare::{Band, FrequencyGrid, complex_mean_variance, magnitude_band, robust_noise_variance};
pub use control::{ControlLossConfig, control_lost_at};
pub use csv::{CsvChunks, csv_chunks, read_csv, write_csv, write_csv_from};
pub use decimate::{
    ANTIALIAS_STOPBAND_DB, antialias_taps, boxcar_response, choose_decimation_factor, decimate_boxcar, decimate_fir, decimate_minmax,
};
pub use error::{AnalysisError, CsvError, Result};
pub use hilbert::{Instantaneous, analytic_signal, instantaneous};
pub use onset::{ChangePoint, ChangePointConfig, Nuisance, OnsetSignals, OnsetTracks, PartSignature, ResidualBlocks, residual_blocks};
pub use peaks::{HalfPowerBand, Peak, find_peaks, half_power_band};
pub use positioning::{ARCSEC_RAD, PositioningReport, PositioningTolerance, final_command_pose, positioning_report};
pub use recording::{Channel, Recording};
pub use resonance::{
    ChannelFit, FitChannel, ResonanceFit, ResonanceFitConfig, added_resonance_snr, fit_at, fit_resonance, resonance_shape,
    shape_coefficient, shape_significance, window_range,
};
pub use rustfft::num_complex::Complex64;
pub use spectrum::{AmplitudeSpectrum, SpectrumAnalyzer, fast_len, fast_len_at_most, interpolate_peak};
pub use stft::{Spectrogram, stft};
pub use tracking::{reference_phasor, track_at, track_harmonic, track_with_phasor};
pub use welch::{CrossSpectra, WelchConfig, welch_cross, welch_psd};
pub use window::{HFT95, Window, WindowKind};
pub use wrench::{BenchModel, PlatformReaction, apparent_mass_difference, remove_axial_inertia, wrench_series};
pub mod detect;
pub use detect::{
    Analysis, ChannelCurves, ChannelPhase, ConfirmConfig, Confirmation, DeltaMassCurve, DetectConfig, Detector, Finding, FindingKind,
    Location, PreparedBaseline, Region, RejectedCandidate, Rejection, Verdict, VerdictKind, check_compatible, detect,
};
