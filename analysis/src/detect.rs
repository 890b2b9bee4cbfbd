//! Loose-part detection: findings and verdict from a run against one or more baselines.
//!
//! Algorithm (see the crate docs for the overview):
//! 1. Refuse incompatible comparisons (sample rate, length, channel set, excitation).
//! 2. Reference = command with the largest RMS; boxcar-decimate every needed channel so the
//!    decimated Nyquist is >= `decimation_headroom` x the highest swept frequency (the driven
//!    pose at this rate serves the harmonic ratio), then low-pass (FIR) and decimate again to
//!    a Nyquist >= `frf_headroom` x that frequency for everything else.
//! 3. Swept band from the reference's Hilbert instantaneous frequency where the envelope is
//!    >= `envelope_threshold` of its maximum, shrunk by `band_margin_rel`.
//! 4. Per channel, FRF vs the reference by one full-record FFT, averaged on a log grid
//!    (`grid_step_rel`). Deviation curves: `1 - H_base/H_run` for channels the baseline moves
//!    ("coupled"), `H_run - H_base` otherwise, and the apparent-mass difference `Delta M` (kg)
//!    for the wrench DOFs. Noise per bin from the first difference (one baseline) or also
//!    from the baselines' spread (several).
//! 5. Joint resonance fit over pose and wrench channels ([`crate::fit_resonance`]); accept while
//!    `snr >= min_snr`, subtract, repeat up to `max_findings`.
//! 6. Characterise each finding (kind, DOFs, legs, location, strength, onset, harmonics).

use crate::compare::{FrequencyGrid, complex_mean_variance, magnitude_band, robust_level_variance, robust_noise_variance};
use crate::control::{ControlLossConfig, control_lost_at};
use crate::decimate::{ANTIALIAS_STOPBAND_DB, antialias_taps, choose_decimation_factor, decimate_boxcar, decimate_fir};
use crate::error::{AnalysisError, Result};
use crate::hilbert::{Instantaneous, instantaneous};
use crate::onset::{ChangePointConfig, OnsetSignals, OnsetTracks, PartSignature, ResidualBlocks};
use crate::peaks::half_power_band;
use crate::finite::all_finite;
use crate::recording::{Channel, Recording, rms_and_difference_rms};
use crate::resonance::{
    FitChannel, ResonanceFit, ResonanceFitConfig, added_resonance_snr, fit_at, fit_resonance, shape_coefficient, shape_significance,
};
use crate::spectrum::{SpectrumAnalyzer, fast_len, fast_len_at_most};
use crate::stft::stft;
use crate::tracking::track_with_phasor;
use crate::welch::{WelchConfig, welch_cross};
use crate::window::WindowKind;
use crate::wrench::{BenchModel, LEG_CHANNELS, POSE_CHANNELS, WRENCH_CHANNELS, remove_axial_inertia, wrench_series};
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::f64::consts::PI;

fn default_tail_zeta_ratio() -> f64 {
    2.5
}

fn default_tail_min_snr() -> f64 {
    2.5
}

fn default_frf_headroom() -> f64 {
    1.25
}

/// Detection thresholds and settings (all with documented defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DetectConfig {
    /// Maximum number of findings (default 4).
    pub max_findings: usize,
    /// Acceptance threshold on the fit's chi-square z-score `snr` (default 8). Rationale: under
    /// noise only `snr` is ~N(0,1) per `(fn, zeta)` cell; the search spans a few hundred
    /// effectively independent cells, so the family-wise false-alarm rate at 8 is far below 1e-6
    /// for Gaussian noise, leaving margin for heavier tails and noise-estimate errors.
    pub min_snr: f64,
    /// Decimated Nyquist over the highest swept frequency (default 3.5, keeps harmonics 2, 3
    /// for the harmonic ratio).
    pub decimation_headroom: f64,
    /// Nyquist over the highest swept frequency after the second decimation stage, the rate of
    /// everything but the harmonic ratio: FRFs, wrench, band, onsets, coherence (default 1.25;
    /// a value at or above `decimation_headroom` skips the stage). The stage is a 60 dB
    /// Kaiser-window FIR ([`crate::antialias_taps`]) whose stop band starts where content
    /// would alias into the swept band. On a 2-40 Hz sweep at 1 kHz it takes the series from
    /// 333 Hz to 111 Hz, and the analysis' time with them.
    #[serde(default = "default_frf_headroom")]
    pub frf_headroom: f64,
    /// Relative margin removed at both ends of the swept band (default 0.05).
    pub band_margin_rel: f64,
    /// Lag (grid points) of the coarse-scale noise estimate (default 8, 4 % in frequency).
    pub level_lag: usize,
    /// Half window (grid points) of the local-level noise estimate (default 80, about +-40 %
    /// in frequency on the default grid; 0 disables it).
    pub level_half_window: usize,
    /// Findings whose apparent-mass estimate is below this are not reported, in kg (default
    /// 0.02: a part of 20 g at Q = 25 adds 0.5 kg of apparent mass at its frequency, the
    /// resolution of the pressure-derived wrench on the default bench).
    pub min_part_mass_kg: f64,
    /// A weaker fit within this relative distance of an accepted one (default 0.15) ...
    pub shadow_distance_rel: f64,
    /// ... and with less than this fraction of its snr (default 0.2) is taken for the
    /// residual of the stronger fit (model mismatch), not reported as a second part.
    pub shadow_snr_ratio: f64,
    /// A later fit at least this many times as damped as an accepted one whose frequency lies
    /// in its window (default 2.5; 0 disables) must add to it: with the accepted resonance
    /// put back and refitted over the later fit's window, the later one's added GLRT z-score
    /// ([`crate::added_resonance_snr`]) must reach `tail_min_snr`. Otherwise it is the
    /// accepted fit's own tails, left by a subtraction whose coefficients were fitted on the
    /// narrow window only (a 6 Hz part at 10x sensor noise: 5.3 Hz zeta 0.07 and 7.5 Hz
    /// zeta 0.14 fits beside it), and is not reported.
    #[serde(default = "default_tail_zeta_ratio")]
    pub tail_zeta_ratio: f64,
    /// The added z-score a broad fit over a narrow one needs (default 2.5; see
    /// `tail_zeta_ratio`). Lower than `min_snr`: the test is at one `(fn, zeta)`, not a
    /// search over the grid. The tails of parts at 10x sensor noise (seed 001 configs 1-3)
    /// add -2.4..1.3 (48 tests). A true 7 Hz part (zeta 0.08, 0.5 kg) 1 Hz from a 6 Hz one is
    /// the hard case: it adds -0.2..5.6 on 16 seeds (6.2 on the catalog's
    /// two-parts-6-7-damped) and is reported on 8 of them (10 without this rule; measured
    /// before the second decimation stage, which reports it on 22 of 48 seeds).
    #[serde(default = "default_tail_min_snr")]
    pub tail_min_snr: f64,
    /// Lowest analysed frequency as a fraction of the highest (default 0.1): below it the
    /// apparent-mass difference is dominated by static stiffness and drift.
    pub min_band_fraction: f64,
    /// Envelope fraction of the reference that counts as "in the sweep" (default 0.5).
    pub envelope_threshold: f64,
    /// Relative spacing of the log frequency grid (default 0.005).
    pub grid_step_rel: f64,
    /// Half window (grid points) of the running-median noise estimate (default 60, +-30 %).
    pub noise_half_window: usize,
    /// Relative repeatability floor of the deviation noise (default 0.01): sigma is at least
    /// this fraction of `|1/H_base|` (coupled channels) or of the baseline apparent mass
    /// `|S_base|/w^2` (wrench), so tiny model mismatches of a noise-free simulation or of a
    /// slightly different rig state are not reported as resonances.
    pub repeatability_floor_rel: f64,
    /// Band width in sigmas for several baselines (default 3).
    pub band_k_sigma: f64,
    /// Significance `|c|/std_err` for a DOF, leg or location coefficient (default 3).
    pub coefficient_sigma: f64,
    /// Location offsets below this radius are reported as centre, in m (default 0.03).
    pub centre_radius_m: f64,
    /// Relative RMS command difference above which excitations differ (default 1e-6).
    pub excitation_tolerance: f64,
    /// Harmonic ratio (harmonics 2+3 over fundamental, run minus baseline) above which a
    /// finding is flagged nonlinear (default 0.05).
    pub nonlinear_threshold: f64,
    /// Power ratio of the strongest off-sweep-line residual burst at `fn` over the median that
    /// marks an onset (default 30, ~15 dB).
    pub onset_power_ratio: f64,
    /// Relative frequency distance within which a new and a vanished finding form a shift
    /// (default 0.2).
    pub shift_tolerance_rel: f64,
    /// A channel is "coupled" when its median baseline FRF magnitude exceeds this many noise
    /// sigmas (default 10).
    pub coupled_snr: f64,
    /// Share of a fit's GLRT that the driven DOF must hold, in the reduced model `b0 + c0 D`
    /// ([`crate::shape_significance`]: GLRT `2 s^2` for significance `s`), for the fit to
    /// count as moving the driven DOF (default 0.15); its coefficient must also exceed
    /// `coefficient_sigma` in the full or the reduced model. Why both: the full model's slope
    /// term makes `c0` ill-determined for a light damping (a 6 Hz part at 10x noise:
    /// full-model 1.9 sigma, reduced model 13.8), and a broad servo-mode mismatch seen mostly
    /// in the other DOFs can still reach 3-4.5 sigma in the driven one at raised noise. The
    /// share separates them: the driven DOF holds 0.24-0.98 of a part's statistic on the
    /// catalog and at most 0.08 of a mismatch fit's. The share applies when the driven channel
    /// is the pressure-derived wrench; pose-only analysis (no bench model, or `use_pressure`
    /// false) needs the coefficient only, because there an offset part shows mostly in roll
    /// or pitch (0.12 m off-centre on +y: the driven z holds under 0.15 of the 11 Hz fit).
    pub min_driven_share: f64,
    /// A fit whose weighted residual in its window exceeds this multiple of its noise-only
    /// expectation ([`crate::ResonanceFit::residual_ratio`]) is model mismatch (the run and
    /// baseline differ there by more than a resonance plus noise): not reported when its
    /// window is cut by the band's edge (default 1.5; true linear parts of the catalog have at
    /// most 0.95, mismatch fits 1.6-4.5). Inside the band such a fit, if it passes every other
    /// check, is a finding flagged `nonlinear` with a warning: a part in a clearance (it
    /// lifts off its mount near resonance) leaves residuals of 4-86 x the noise.
    pub max_residual_ratio: f64,
    /// Use the pressure channels when a bench model is given (default true): the
    /// pressure-derived wrench and its apparent-mass difference join the scan, and findings
    /// get a mass and a location in m. `false` analyses the pose and leg channels only, as
    /// without a bench model (for a bench whose pressure sensors are suspect; also the
    /// "pressure channels dropped" broken detector of the catalog test).
    pub use_pressure: bool,
    /// Change-point onset detector on the driven-wrench residual ([`crate::onset`]; default
    /// [`ChangePointConfig::default`], also when absent from a stored configuration).
    #[serde(default)]
    pub onset_change: ChangePointConfig,
    /// Resonance search settings.
    pub fit: ResonanceFitConfig,
    /// Loss-of-control guard ([`crate::control`]): a recording in which the driven DOF stops
    /// following its command is analysed only up to `guard_s` before that (defaults in
    /// [`ControlLossConfig`]).
    pub control_loss: ControlLossConfig,
    /// A fit that is not reported (absent from the driven DOF, or the shadow of a stronger
    /// one) has its window masked out of the further scan instead of being subtracted
    /// (default true). Its model is local: subtracting it over the whole grid extrapolates
    /// the slope `c1` and the plateau `-c0` of what may be a noise peak, and a poorly
    /// conditioned fit (a one-bin spike, `zeta` near `zeta_min`) leaves a step of several
    /// sigmas across the band that the next scans take for resonances.
    pub mask_rejected_fits: bool,
    /// Report an in-band fit that the linear model does not fit as a non-linear finding
    /// (default true; see [`DetectConfig::max_residual_ratio`]); `false` drops it as mismatch.
    pub report_nonlinear_misfits: bool,
    /// Compute the Welch coherence of the driven DOF for the report (default true).
    pub coherence: bool,
}

impl Default for DetectConfig {
    fn default() -> Self {
        Self {
            max_findings: 4,
            min_snr: 8.0,
            decimation_headroom: 3.5,
            frf_headroom: default_frf_headroom(),
            band_margin_rel: 0.05,
            min_band_fraction: 0.1,
            level_lag: 8,
            level_half_window: 80,
            min_part_mass_kg: 0.02,
            shadow_distance_rel: 0.15,
            shadow_snr_ratio: 0.2,
            tail_zeta_ratio: default_tail_zeta_ratio(),
            tail_min_snr: default_tail_min_snr(),
            envelope_threshold: 0.5,
            grid_step_rel: 0.005,
            noise_half_window: 60,
            band_k_sigma: 3.0,
            repeatability_floor_rel: 0.01,
            coefficient_sigma: 3.0,
            centre_radius_m: 0.03,
            excitation_tolerance: 1e-6,
            nonlinear_threshold: 0.05,
            onset_power_ratio: 30.0,
            shift_tolerance_rel: 0.2,
            coupled_snr: 10.0,
            min_driven_share: 0.15,
            max_residual_ratio: 1.5,
            use_pressure: true,
            onset_change: ChangePointConfig::default(),
            fit: ResonanceFitConfig::default(),
            control_loss: ControlLossConfig::default(),
            mask_rejected_fits: true,
            report_nonlinear_misfits: true,
            coherence: true,
        }
    }
}

/// Overall decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VerdictKind {
    /// Nothing loose.
    Pass,
    /// At least one loose part.
    LoosePart,
}

/// Kind of a finding.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "type")]
pub enum FindingKind {
    /// A resonance the baseline lacks.
    New,
    /// A baseline resonance that moved; `from_hz` is its baseline frequency.
    Shifted {
        /// Baseline frequency in Hz.
        from_hz: f64,
    },
    /// A baseline resonance the run lacks.
    Vanished,
}

/// Platform region of a finding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    /// Near the platform centre (offset below `centre_radius_m` or not significant).
    Centre,
    /// Off centre.
    Offset,
}

/// Where on the platform the part sits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Location {
    /// Centre or offset.
    pub region: Region,
    /// Direction in degrees (0 = +x, 90 = +y), in (-180, 180].
    pub azimuth_deg: f64,
    /// Distance from the centre in m (None without a bench model: only the direction is known).
    pub offset_m: Option<f64>,
}

/// One detected loose part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    /// Fitted natural frequency in Hz.
    pub frequency_hz: f64,
    /// 20 log10 of the largest |H_run|/|H_base| (inverse for vanished) over the half-power band
    /// on `strongest_channel`, in dB.
    pub strength_db: f64,
    /// Fitted damping ratio.
    pub damping_ratio: f64,
    /// Half-power damping ratio of the deviation peak on the strongest channel, if resolvable.
    pub half_power_damping_ratio: Option<f64>,
    /// Estimated part mass in kg (None without a bench model, or for a rotational sweep): the
    /// coefficient `m` of the driven DOF's apparent-mass difference `m D(f)` (the shape an
    /// ideal part on a spring gives), fitted at the finding's frequency and damping.
    pub mass_kg: Option<f64>,
    /// Standard error of `mass_kg` in kg, from the noise model, at the fitted frequency and
    /// damping (their own uncertainty not included).
    #[serde(default)]
    pub mass_std_err_kg: Option<f64>,
    /// Pose DOFs with a significant coefficient ("x".."yaw").
    pub dofs: Vec<String>,
    /// 1-based legs with a significant coefficient.
    pub legs: Vec<u8>,
    /// Location on the platform.
    pub location: Location,
    /// Time in s at which the part came loose, when significant: the change point of the
    /// driven-wrench residual ([`crate::onset`]), else a free-decay burst it does not contradict.
    pub onset_s: Option<f64>,
    /// Harmonic (2+3) over fundamental ratio, run minus baseline, near the finding.
    pub harmonic_ratio: f64,
    /// `harmonic_ratio > nonlinear_threshold`, or a resonance the linear model does not fit
    /// (see [`DetectConfig::max_residual_ratio`]).
    pub nonlinear: bool,
    /// New, shifted or vanished.
    pub kind: FindingKind,
    /// Confidence in [0, 1] (logistic in `snr - min_snr`).
    pub confidence: f64,
    /// Fit z-score (see [`crate::ResonanceFit::snr`]).
    pub snr: f64,
    /// Channel with the most significant coefficient among those the baseline moves.
    pub strongest_channel: String,
    /// Warnings (sweep rate, damping cross-check).
    pub warnings: Vec<String>,
}

/// The decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Pass or loose part.
    pub verdict: VerdictKind,
    /// Confidence in [0, 1] of that decision.
    pub confidence: f64,
    /// Findings, sorted by frequency.
    pub findings: Vec<Finding>,
    /// Global warnings.
    pub warnings: Vec<String>,
}

/// Plot-ready curves of one channel on the analysis grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChannelCurves {
    /// Channel name (pose, leg or wrench DOF).
    pub name: String,
    /// Whether the baseline moves this channel (ratio-based deviation).
    pub coupled: bool,
    /// |FRF| of the run (per reference unit; dynamic stiffness for wrench channels).
    pub run_magnitude: Vec<f64>,
    /// |FRF| of the (mean) baseline.
    pub baseline_magnitude: Vec<f64>,
    /// |H_run / H_base|.
    pub ratio_magnitude: Vec<f64>,
    /// Baseline band `mean - k sigma` (several baselines only).
    pub band_lower: Option<Vec<f64>>,
    /// Baseline band `mean + k sigma` (several baselines only).
    pub band_upper: Option<Vec<f64>>,
    /// Noise sigma of the deviation curve per point.
    pub noise_sigma: Vec<f64>,
}

/// Apparent-mass difference of one wrench DOF (kg, or kg m for moments per driven unit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DeltaMassCurve {
    /// DOF name.
    pub dof: String,
    /// Real part per grid point.
    pub re: Vec<f64>,
    /// Imaginary part per grid point.
    pub im: Vec<f64>,
}

/// Full report: verdict plus intermediate curves for a dashboard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Analysis {
    /// The decision.
    pub verdict: Verdict,
    /// Grid frequencies in Hz.
    pub freq_hz: Vec<f64>,
    /// Per-channel curves.
    pub channels: Vec<ChannelCurves>,
    /// Apparent-mass differences (with a bench model).
    pub delta_mass: Vec<DeltaMassCurve>,
    /// Welch coherence of the driven pose DOF vs the reference (empty if disabled).
    pub coherence: Vec<f64>,
    /// Bin spacing of `coherence` in Hz.
    pub coherence_df_hz: f64,
    /// Decimation factor used.
    pub decimation_factor: usize,
    /// Decimated sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Analysed band `[lo, hi]` in Hz.
    pub band_hz: [f64; 2],
    /// Reference command channel.
    pub reference: String,
    /// Driven DOFs (commands with nonzero RMS, without the `cmd_` prefix).
    pub driven_dofs: Vec<String>,
}

/// Reusable detector holding the FFT plans.
#[derive(Debug, Default)]
pub struct Detector {
    analyzer: SpectrumAnalyzer,
    /// Settings.
    pub config: DetectConfig,
}

/// One-shot convenience: [`Detector::detect`] with a fresh detector.
pub fn detect(run: &Recording, baselines: &[Recording], model: Option<&dyn BenchModel>, config: &DetectConfig) -> Result<Verdict> {
    Detector::new(*config).detect(run, baselines, model)
}

/// Checks that `run` and `base` can be compared.
pub fn check_compatible(run: &Recording, base: &Recording, tolerance: f64) -> Result<()> {
    check_same_layout(run, base)?;
    for c in &run.commands {
        let Some(o) = base.command(&c.name) else {
            continue;
        };
        let (r, diff) = rms_and_difference_rms(&c.samples, &o.samples);
        check_excitation(c, r, diff, tolerance)?;
    }
    Ok(())
}

/// [`check_compatible`] plus, in the same pass over the commands, the finiteness of both
/// recordings' commands and the RMS of each run command (in `run.commands` order). A
/// non-finite sample makes a sum of squares non-finite, so the commands are scanned for the
/// first bad sample only then.
fn check_compatible_commands(run: &Recording, base: &Recording, tolerance: f64) -> Result<Vec<f64>> {
    check_same_layout(run, base)?;
    run.commands
        .iter()
        .map(|c| {
            let Some(o) = base.command(&c.name) else {
                c.check_finite()?;
                return Ok(c.rms());
            };
            let (r, diff) = rms_and_difference_rms(&c.samples, &o.samples);
            if !(r.is_finite() && diff.is_finite()) {
                c.check_finite()?;
                o.check_finite()?;
            }
            check_excitation(c, r, diff, tolerance)?;
            Ok(r)
        })
        .collect()
}

/// Sample rate, channel set and length of `run` and `base` agree.
fn check_same_layout(run: &Recording, base: &Recording) -> Result<()> {
    if (run.sample_rate_hz - base.sample_rate_hz).abs() > 1e-9 * run.sample_rate_hz {
        return Err(AnalysisError::SampleRateMismatch { run_hz: run.sample_rate_hz, baseline_hz: base.sample_rate_hz });
    }
    let names = |r: &Recording| -> Vec<String> {
        let mut v: Vec<String> = r.channels.iter().chain(&r.commands).map(|c| c.name.clone()).collect();
        v.sort();
        v
    };
    let (a, b) = (names(run), names(base));
    if a != b {
        return Err(AnalysisError::ChannelSetMismatch {
            missing_in_baseline: a.iter().filter(|n| !b.contains(n)).cloned().collect(),
            missing_in_run: b.iter().filter(|n| !a.contains(n)).cloned().collect(),
        });
    }
    if run.len() != base.len() {
        return Err(AnalysisError::RecordingLengthMismatch { run: run.len(), baseline: base.len() });
    }
    Ok(())
}

/// The relative RMS difference `diff / r` of command `c` is within `tolerance`.
fn check_excitation(c: &Channel, r: f64, diff: f64, tolerance: f64) -> Result<()> {
    let rel = if r > 0.0 {
        diff / r
    } else if diff > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    if rel > tolerance {
        return Err(AnalysisError::ExcitationMismatch { channel: c.name.clone(), rms_difference: rel });
    }
    Ok(())
}

/// Decimated series of one recording: what [`Detector::spectra`] transforms, plus the
/// reference and driven-DOF series the time-domain steps (band, onset, harmonics) use.
struct Prepared {
    /// Decimated reference command (empty when `shares_reference`: the run's is used).
    ref_dec: Vec<f64>,
    /// The reference command is bit-identical to the run's (the usual case for a baseline):
    /// its decimated series and spectrum are the run's, not computed twice.
    shares_reference: bool,
    /// (name, decimated series) for pose and legs present. The series (and the wrench's) are
    /// taken by [`Detector::spectra`] as the transforms' input buffers, hence the cells.
    chans: Vec<(String, Cell<Vec<f64>>)>,
    /// Index of the driven pose DOF in `chans`.
    driven: usize,
    /// Decimated sample rate in Hz.
    sample_rate_hz: f64,
    driven_time: Vec<f64>,
    /// The driven pose DOF after the first (boxcar) stage only, at `Stages::fir` times
    /// `sample_rate_hz`: it keeps harmonics 2 and 3 for the harmonic ratio (empty when there
    /// is no second stage: `driven_time` is that series).
    harmonic_time: Vec<f64>,
    /// Wrench series in DOF order, and the actuators' axial inertia to remove from their
    /// spectra (Jacobian at the mean pose, masses), if any.
    wrench: Option<(WrenchSeries, Option<AxialInertia>)>,
}

impl Prepared {
    /// The driven pose DOF at the rate that keeps its harmonics 2 and 3.
    fn harmonic_series(&self) -> &[f64] {
        if self.harmonic_time.is_empty() { &self.driven_time } else { &self.harmonic_time }
    }

    /// Length of the spectra: the record's first [`fast_len_at_most`] samples (a fast FFT
    /// length; the few samples cut are the end of the sweep's fade-out).
    fn fft_len(&self) -> usize {
        fast_len_at_most(self.driven_time.len())
    }
}

/// Wrench series in DOF order (taken by [`Detector::spectra`]).
type WrenchSeries = [Cell<Vec<f64>>; 6];

/// The Jacobian `J0` at the mean pose and the per-leg axial masses (kg) of
/// [`remove_axial_inertia`].
type AxialInertia = (nalgebra::Matrix6<f64>, [f64; 6]);

/// The two decimation stages of an analysis: block averages by `boxcar` (keeping harmonics 2
/// and 3, see `decimation_headroom`), then the FIR `taps` by `fir` (see `frf_headroom`).
#[derive(Debug, Clone, PartialEq)]
struct Stages {
    boxcar: usize,
    fir: usize,
    taps: Vec<f64>,
}

impl Stages {
    /// The stages for a recording at `sample_rate_hz` swept up to `fmax_hz`.
    fn new(sample_rate_hz: f64, fmax_hz: f64, cfg: &DetectConfig) -> Result<Self> {
        let boxcar = choose_decimation_factor(sample_rate_hz, fmax_hz, cfg.decimation_headroom)?;
        let fs1 = sample_rate_hz / boxcar as f64;
        let fir = if cfg.frf_headroom < cfg.decimation_headroom {
            // At 1 the pass band would reach the output Nyquist: no transition band is left.
            if cfg.frf_headroom.is_nan() || cfg.frf_headroom < 1.05 {
                return Err(AnalysisError::InvalidParameter {
                    name: "frf_headroom",
                    reason: format!("must be at least 1.05 (the FIR needs a transition band), got {}", cfg.frf_headroom),
                });
            }
            choose_decimation_factor(fs1, fmax_hz, cfg.frf_headroom)?
        } else {
            1
        };
        let taps = antialias_taps(fs1, fir, fmax_hz, ANTIALIAS_STOPBAND_DB)?;
        Ok(Self { boxcar, fir, taps })
    }

    /// Both stages on one channel (the first checked, see [`decimate_checked`]).
    fn apply(&self, c: &Channel) -> Result<Vec<f64>> {
        self.second(decimate_checked(c, self.boxcar)?)
    }

    /// The second stage on the output of the first.
    fn second(&self, first: Vec<f64>) -> Result<Vec<f64>> {
        if self.fir == 1 { Ok(first) } else { decimate_fir(&first, self.fir, &self.taps) }
    }

    /// Overall decimation factor.
    fn factor(&self) -> usize {
        self.boxcar * self.fir
    }
}

/// Spectra of one [`Prepared`] recording, bins `0..bins` only (the analysed band ends below).
struct Spectra {
    ref_spec: Vec<Complex64>,
    /// (name, spectrum) for pose and legs present.
    chans: Vec<(String, Vec<Complex64>)>,
    driven_spec: Vec<Complex64>,
    wrench: Option<Vec<Vec<Complex64>>>,
    /// The driven wrench DOF as a time series (after [`remove_axial_inertia`]), for the
    /// change-point onset.
    driven_wrench_time: Option<Vec<f64>>,
}

/// A channel block-averaged by `factor`, with [`Channel::check_finite`]'s verdict at the cost
/// of checking the decimated values: a non-finite sample always makes its block's mean
/// non-finite (NaN, or an infinity that `1 / factor` keeps), so the full-rate check (which
/// names the first bad sample) runs only when a decimated value or a sample of the dropped
/// partial block is not finite.
fn decimate_checked(c: &Channel, factor: usize) -> Result<Vec<f64>> {
    let d = decimate_boxcar(&c.samples, factor)?;
    let tail = &c.samples[c.samples.len() - c.samples.len() % factor.max(1)..];
    if !(all_finite(&d) && all_finite(tail)) {
        c.check_finite()?;
    }
    Ok(d)
}

/// Highest frequency of a sweep from its zero crossings (99th percentile of half-period rates).
fn max_sweep_freq(x: &[f64], fs: f64) -> Option<f64> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut last: Option<f64> = None;
    let mut rates = Vec::new();
    for (i, (&p, &q)) in x.iter().zip(x.iter().skip(1)).enumerate() {
        let (a, b) = (p - mean, q - mean);
        if (a < 0.0) != (b < 0.0) && a != b {
            let t = i as f64 + a / (a - b);
            if let Some(l) = last {
                rates.push(fs / (2.0 * (t - l)));
            }
            last = Some(t);
        }
    }
    if rates.len() < 4 {
        return None;
    }
    rates.sort_by(f64::total_cmp);
    Some(rates[(rates.len() * 99) / 100])
}

/// The warning of a finding whose fit window (`fn (1 +- hw)`, see
/// [`ResonanceFitConfig::half_width_rel`]) is cut by an end of the analysed band `[lo, hi]`:
/// the part's resonance is only partly inside what the sweep characterises, so its frequency
/// and damping are biased (a 17 Hz part on a 0-18 Hz sweep is fitted at 16.76 Hz).
fn band_edge_warning(fn_hz: f64, zeta: f64, band_hz: [f64; 2], fit: &ResonanceFitConfig) -> Option<String> {
    let hw = fit.half_width_rel(zeta);
    if fn_hz * (1.0 + hw) > band_hz[1] {
        Some(format!(
            "near the top of the analysed band ({:.2} Hz): frequency and damping unreliable; sweep past {:.1} Hz",
            band_hz[1],
            fn_hz * (1.0 + hw)
        ))
    } else if fn_hz * (1.0 - hw) < band_hz[0] {
        Some(format!(
            "near the bottom of the analysed band ({:.2} Hz): frequency and damping unreliable; start the sweep below {:.1} Hz",
            band_hz[0],
            fn_hz * (1.0 - hw)
        ))
    } else {
        None
    }
}

/// Whether a fit moves the driven DOF (see [`DetectConfig::min_driven_share`]): its
/// coefficient there is significant in the full or the reduced model, and the reduced model
/// holds a fair share of the fit's GLRT.
/// The share applies to the driven wrench only (`min_share` is then
/// `min_driven_share`, else 0): the apparent mass of the driven DOF carries the whole part,
/// whereas pose-only analysis of an offset part sees most of it in roll or pitch.
fn moves_driven_dof(full_sigma: f64, shape_sigma: f64, glrt: f64, min_share: f64, coefficient_sigma: f64) -> bool {
    full_sigma.max(shape_sigma) > coefficient_sigma && 2.0 * shape_sigma * shape_sigma >= min_share * glrt
}

/// Loss of control ([`control_lost_at`]) of the driven DOF in one recording, in s.
fn control_loss_of(rec: &Recording, reference: &str, driven_pose: &str, cfg: &ControlLossConfig) -> Option<f64> {
    let (c, r) = (rec.command(reference)?, rec.channel(driven_pose)?);
    control_lost_at(&c.samples, &r.samples, rec.sample_rate_hz, cfg)
}

/// Validation as `Recording::validate` of the channels analysis does not decimate (the
/// decimated ones are checked in [`decimate_checked`], one pass over memory instead of two;
/// the commands in the compatibility pass).
fn check_unprepared(rec: &Recording, model: Option<&dyn BenchModel>) -> Result<()> {
    let actuators = model.map(|m| m.actuator_channels()).unwrap_or_default();
    let prepared_channel =
        |c: &Channel| POSE_CHANNELS.contains(&c.name.as_str()) || LEG_CHANNELS.contains(&c.name.as_str()) || actuators.contains(&c.name);
    rec.channels.iter().filter(|c| !prepared_channel(c)).try_for_each(Channel::check_finite)
}

/// The reference command (largest RMS), the driven pose DOF it commands and the driven DOFs
/// (every command with an RMS above `1e-12` of the largest), from the commands' RMS.
fn reference_of(rec: &Recording, cmd_rms: &[f64]) -> Result<(String, String, Vec<String>)> {
    let rms_max = cmd_rms.iter().copied().fold(0.0, f64::max);
    if rms_max <= 0.0 {
        return Err(AnalysisError::NoExcitation);
    }
    let driven_dofs: Vec<String> = rec
        .commands
        .iter()
        .zip(cmd_rms)
        .filter(|(_, r)| **r > 1e-12 * rms_max)
        .map(|(c, _)| c.name.trim_start_matches("cmd_").to_string())
        .collect();
    let reference = rec
        .commands
        .iter()
        .zip(cmd_rms)
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(c, _)| c.name.clone())
        .ok_or(AnalysisError::NoExcitation)?;
    let driven_pose = reference.trim_start_matches("cmd_").to_string();
    Ok((reference, driven_pose, driven_dofs))
}

/// The swept band of a prepared recording's reference and its frequency grid.
struct SweptBand {
    inst: Instantaneous,
    env_max: f64,
    lo: f64,
    hi: f64,
    grid: FrequencyGrid,
}

/// Swept band from the reference's Hilbert instantaneous frequency where the envelope is at
/// least `envelope_threshold` of its maximum, shrunk by `band_margin_rel`, and above
/// `min_band_fraction` of the top (of `design_top_hz`, the sweep as designed, for a record
/// cut short by a loss of control).
fn swept_band(an: &mut SpectrumAnalyzer, p: &Prepared, design_top_hz: Option<f64>, cfg: &DetectConfig) -> Result<SweptBand> {
    let (fs, n, len) = (p.sample_rate_hz, p.driven_time.len(), p.fft_len());
    if n < 64 {
        return Err(AnalysisError::TooShort { len: n, min: 64 });
    }
    let inst = instantaneous(an, &p.ref_dec, fs)?;
    let env_max = inst.envelope.iter().fold(0.0f64, |a, &b| a.max(b));
    let mut fin: Vec<f64> = inst
        .freq_hz
        .iter()
        .zip(&inst.envelope)
        .filter(|(f, e)| **e >= cfg.envelope_threshold * env_max && **f > 0.0)
        .map(|(f, _)| *f)
        .collect();
    if fin.len() < 16 {
        return Err(AnalysisError::NoExcitation);
    }
    fin.sort_by(f64::total_cmp);
    let hi = fin[fin.len() - 1 - fin.len() / 100] * (1.0 - cfg.band_margin_rel);
    // Below a fraction of the top frequency the dynamic stiffness is all static stiffness
    // and drift, and the apparent mass (S / w^2) only amplifies them: not analysed. The
    // fraction is of the sweep as designed: a record cut short by a loss of control keeps
    // the low limit of the full sweep.
    let lo = (fin[fin.len() / 100] * (1.0 + cfg.band_margin_rel)).max(cfg.min_band_fraction * design_top_hz.unwrap_or(hi).max(hi));
    let df = fs / len as f64;
    let k_lo = (lo / df).ceil() as usize;
    let k_hi = ((hi / df).floor() as usize).min(len / 2);
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || k_hi <= k_lo + 16 {
        return Err(AnalysisError::InvalidParameter { name: "band", reason: format!("swept band {lo:.3}..{hi:.3} Hz too narrow") });
    }
    let grid = FrequencyGrid::log_spaced(df, k_lo, k_hi, cfg.grid_step_rel);
    Ok(SweptBand { inst, env_max, lo, hi, grid })
}

/// The baselines of one analysis: recordings, or prepared once for many runs.
#[derive(Clone, Copy)]
enum Baselines<'a> {
    Raw(&'a [Recording]),
    Prepared(&'a [PreparedBaseline]),
}

/// A baseline prepared once ([`Detector::prepare_baseline`]) for any number of runs of the same
/// excitation: a stored known-good run, or the initial run of a specimen, against which every
/// later run is analysed ([`Detector::analyze_prepared`]).
pub struct PreparedBaseline {
    /// The recording itself: for the excitation check, and for a preparation that does not
    /// fit a run.
    raw: Recording,
    with_model: bool,
    reference: String,
    driven_pose: String,
    stages: Stages,
    /// The baseline's own loss of control, in s.
    control_loss_s: Option<f64>,
    /// Decimated series and spectra (none when the bench lost control in the baseline).
    ready: Option<ReadyBaseline>,
}

impl std::fmt::Debug for PreparedBaseline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PreparedBaseline")
            .field("samples", &self.raw.len())
            .field("reference", &self.reference)
            .field("factor", &self.stages.factor())
            .field("with_model", &self.with_model)
            .field("control_loss_s", &self.control_loss_s)
            .field("bins", &self.ready.as_ref().map(|r| r.bins))
            .finish()
    }
}

impl PreparedBaseline {
    /// The baseline recording.
    pub fn recording(&self) -> &Recording {
        &self.raw
    }
}

/// The stored preparation of a [`PreparedBaseline`].
struct ReadyBaseline {
    prepared: Prepared,
    spectra: Spectra,
    /// Number of spectrum bins kept (the band of the baseline's own reference).
    bins: usize,
}

/// Zeroes the weights of every channel over `window`: those bins take no part in a further
/// scan.
fn mask_window(weights: &mut [Vec<f64>], window: std::ops::Range<usize>) {
    for w in weights {
        let end = window.end.min(w.len());
        for v in &mut w[window.start.min(end)..end] {
            *v = 0.0;
        }
    }
}

/// The first `n` samples of every channel and command of a recording.
fn truncated(rec: &Recording, n: usize) -> Recording {
    let cut = |c: &Channel| Channel::new(c.name.clone(), c.unit.clone(), c.samples[..n.min(c.samples.len())].to_vec());
    Recording {
        sample_rate_hz: rec.sample_rate_hz,
        channels: rec.channels.iter().map(cut).collect(),
        commands: rec.commands.iter().map(cut).collect(),
    }
}

/// The element at index `len / 2` of `v` sorted in `total_cmp` order (by selection, O(len)).
///
/// # Panics
/// If `v` is empty.
fn upper_median(mut v: Vec<f64>) -> f64 {
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

fn logistic(snr: f64, thr: f64) -> f64 {
    1.0 / (1.0 + (-(snr - thr) / 2.0).exp())
}

impl Detector {
    /// New detector with `config`.
    pub fn new(config: DetectConfig) -> Self {
        Self { analyzer: SpectrumAnalyzer::new(), config }
    }

    /// Verdict only (see [`Detector::analyze`]).
    pub fn detect(&mut self, run: &Recording, baselines: &[Recording], model: Option<&dyn BenchModel>) -> Result<Verdict> {
        Ok(self.analyze(run, baselines, model)?.verdict)
    }

    /// Decimates the channels of `rec` that analysis needs (checking them) and computes its
    /// wrench series. `run_reference`: the run's reference command, for a baseline.
    fn prepare(
        &mut self,
        rec: &Recording,
        stages: &Stages,
        reference: &str,
        driven_pose: &str,
        model: Option<&dyn BenchModel>,
        run_reference: Option<&[f64]>,
    ) -> Result<Prepared> {
        let cmd = rec.command(reference).ok_or_else(|| AnalysisError::MissingChannel { channel: reference.into() })?;
        let shares_reference = run_reference.is_some_and(|samples| crate::recording::bit_identical(samples, &cmd.samples));
        let ref_dec = if shares_reference { Vec::new() } else { stages.second(decimate_boxcar(&cmd.samples, stages.boxcar)?)? };
        let mut dec_channels = Vec::new();
        let mut driven = None;
        let mut harmonic_time = Vec::new();
        for name in POSE_CHANNELS.iter().chain(&LEG_CHANNELS) {
            if let Some(c) = rec.channel(name) {
                let d = if *name == driven_pose {
                    driven = Some(dec_channels.len());
                    let first = decimate_checked(c, stages.boxcar)?;
                    if stages.fir > 1 {
                        harmonic_time = first.clone();
                    }
                    stages.second(first)?
                } else {
                    stages.apply(c)?
                };
                dec_channels.push(Channel::new(*name, c.unit.clone(), d));
            }
        }
        let driven = driven.ok_or_else(|| AnalysisError::MissingChannel { channel: driven_pose.into() })?;
        let driven_time = dec_channels[driven].samples.clone();
        let n_chans = dec_channels.len();
        let (wrench, dec_channels) = match model {
            Some(m) => {
                for a in m.actuator_channels() {
                    let c = rec.channel(&a).ok_or_else(|| AnalysisError::MissingChannel { channel: a.clone() })?;
                    dec_channels.push(Channel::new(a, c.unit.clone(), stages.apply(c)?));
                }
                let sub =
                    Recording { sample_rate_hz: rec.sample_rate_hz / stages.factor() as f64, channels: dec_channels, commands: vec![] };
                let w = wrench_series(&sub, m)?;
                w.iter().try_for_each(|s| crate::finite::check_finite(s))?;
                let inertia = m.axial_inertia_kg();
                let removal = if inertia.iter().any(|v| *v != 0.0) {
                    let mean = |name: &str| sub.channel(name).map(|c| c.samples.iter().sum::<f64>() / c.samples.len().max(1) as f64);
                    let q0: [f64; 6] = std::array::from_fn(|k| mean(POSE_CHANNELS[k]).unwrap_or(0.0));
                    Some((m.jacobian(&q0), inertia))
                } else {
                    None
                };
                (Some((w.map(Cell::new), removal)), sub.channels)
            }
            None => (None, dec_channels),
        };
        let chans = dec_channels.into_iter().take(n_chans).map(|c| (c.name, Cell::new(c.samples))).collect();
        let sample_rate_hz = rec.sample_rate_hz / stages.factor() as f64;
        Ok(Prepared { ref_dec, shares_reference, chans, driven, sample_rate_hz, driven_time, harmonic_time, wrench })
    }

    /// Spectra of `p` up to bin `bins` (exclusive), with the actuators' axial inertia removed
    /// from the wrench spectra. `run`: the run's spectra, for a baseline sharing its reference.
    /// Uses up the channel and wrench series of `p` (left empty).
    fn spectra(&mut self, p: &Prepared, run: Option<&Spectra>, bins: usize) -> Result<Spectra> {
        let an = &mut self.analyzer;
        let len = p.fft_len();
        let ref_spec = match run {
            Some(r) if p.shares_reference => r.ref_spec.clone(),
            _ => an.rfft_prefix(&p.ref_dec, len, bins)?,
        };
        let chans: Vec<(String, Vec<Complex64>)> = p
            .chans
            .iter()
            .map(|(name, x)| Ok((name.clone(), an.rfft_prefix_consuming(&mut x.take(), len, bins)?)))
            .collect::<Result<_>>()?;
        let driven_spec = chans[p.driven].1.clone();
        // The driven DOF's wrench as a time series, for the change-point onset.
        let driven_dof = POSE_CHANNELS.iter().position(|n| *n == p.chans[p.driven].0);
        let mut driven_wrench_series = None;
        let wrench = match &p.wrench {
            Some((w, removal)) => {
                if let (None, Some(d)) = (removal, driven_dof) {
                    let series = w[d].take();
                    driven_wrench_series = Some(series.clone());
                    w[d].set(series);
                }
                let mut ws = w.iter().map(|s| an.rfft_prefix_consuming(&mut s.take(), len, bins)).collect::<Result<Vec<_>>>()?;
                if let Some((j0, inertia)) = removal {
                    let legs: Vec<&[Complex64]> = LEG_CHANNELS
                        .iter()
                        .map(|n| {
                            chans
                                .iter()
                                .find(|(c, _)| c == n)
                                .map(|(_, s)| s.as_slice())
                                .ok_or(AnalysisError::MissingChannel { channel: (*n).into() })
                        })
                        .collect::<Result<_>>()?;
                    let legs: [&[Complex64]; 6] = std::array::from_fn(|i| legs[i]);
                    remove_axial_inertia(&mut ws, &legs, j0, inertia, p.sample_rate_hz, len);
                }
                Some(ws)
            }
            None => None,
        };
        let driven_wrench_time = match (&p.wrench, &wrench, driven_dof) {
            // The wrench series itself (its FFT consumed a copy) ...
            (Some((_, None)), _, Some(_)) => driven_wrench_series,
            // ... or, after the inertia removal, its spectrum back in time (band-limited to
            // the bins kept: the onset reads the fundamental of the sweep only).
            (Some((_, Some(_))), Some(ws), Some(d)) => {
                let mut full = ws[d].clone();
                full.resize(len / 2 + 1, Complex64::new(0.0, 0.0));
                let mut series = an.irfft(&full, len)?;
                // The samples past the spectra's length (the end of the fade-out) are zeros.
                series.resize(p.driven_time.len(), 0.0);
                Some(series)
            }
            _ => None,
        };
        Ok(Spectra { ref_spec, chans, driven_spec, wrench, driven_wrench_time })
    }

    /// Prepares `baseline` once for any number of runs of the same excitation
    /// ([`Detector::analyze_prepared`]): its checks, decimation, wrench and spectra are done
    /// here, as an analysis against it would do them. `model` must be the one the runs will
    /// be analysed with. A baseline in which the bench lost control is kept as it is: every
    /// analysis against it cuts and prepares it again.
    pub fn prepare_baseline(&mut self, baseline: Recording, model: Option<&dyn BenchModel>) -> Result<PreparedBaseline> {
        let cfg = self.config;
        let model = model.filter(|_| cfg.use_pressure);
        baseline.validate_layout()?;
        check_unprepared(&baseline, model)?;
        let cmd_rms: Vec<f64> = baseline
            .commands
            .iter()
            .map(|c| {
                c.check_finite()?;
                Ok(c.rms())
            })
            .collect::<Result<_>>()?;
        let (reference, driven_pose, _) = reference_of(&baseline, &cmd_rms)?;
        let control_loss_s = control_loss_of(&baseline, &reference, &driven_pose, &cfg.control_loss);
        let cmd = &baseline.command(&reference).ok_or(AnalysisError::NoExcitation)?.samples;
        let fmax = max_sweep_freq(cmd, baseline.sample_rate_hz).ok_or(AnalysisError::NoExcitation)?;
        let stages = Stages::new(baseline.sample_rate_hz, fmax, &cfg)?;
        let ready = match control_loss_s {
            Some(_) => None,
            None => {
                let p = self.prepare(&baseline, &stages, &reference, &driven_pose, model, None)?;
                let band = swept_band(&mut self.analyzer, &p, None, &cfg)?;
                let bins = band.grid.groups.last().map_or(0, |g| g.1);
                let spectra = self.spectra(&p, None, bins)?;
                Some(ReadyBaseline { prepared: p, spectra, bins })
            }
        };
        Ok(PreparedBaseline { raw: baseline, with_model: model.is_some(), reference, driven_pose, stages, control_loss_s, ready })
    }

    /// Full analysis: verdict plus curves. `baselines` must hold at least one recording made with
    /// the same excitation; `model` enables the wrench / apparent-mass channels.
    pub fn analyze(&mut self, run: &Recording, baselines: &[Recording], model: Option<&dyn BenchModel>) -> Result<Analysis> {
        self.analyze_with(run, Baselines::Raw(baselines), model)
    }

    /// [`Detector::analyze`] against baselines prepared by [`Detector::prepare_baseline`] (with
    /// the same `model`): the same result, without the baselines' preparation. A baseline whose
    /// preparation does not fit the run (another decimation factor, reference or band, a model
    /// given or not, a loss of control to cut at) is prepared again from its recording.
    pub fn analyze_prepared(
        &mut self,
        run: &Recording,
        baselines: &[PreparedBaseline],
        model: Option<&dyn BenchModel>,
    ) -> Result<Analysis> {
        self.analyze_with(run, Baselines::Prepared(baselines), model)
    }

    fn analyze_with(&mut self, run: &Recording, baselines: Baselines<'_>, model: Option<&dyn BenchModel>) -> Result<Analysis> {
        let cfg = self.config;
        let model = model.filter(|_| cfg.use_pressure);
        run.validate_layout()?;
        check_unprepared(run, model)?;
        let raws: Vec<&Recording> = match baselines {
            Baselines::Raw(b) => b.iter().collect(),
            Baselines::Prepared(b) => b.iter().map(|p| &p.raw).collect(),
        };
        if raws.is_empty() {
            return Err(AnalysisError::NoBaseline);
        }
        let mut cmd_rms = Vec::new();
        for b in &raws {
            if let Baselines::Raw(_) = baselines {
                b.validate_layout()?;
                check_unprepared(b, model)?;
            }
            // Command RMS from the same pass (each pass reads the whole record).
            cmd_rms = check_compatible_commands(run, b, cfg.excitation_tolerance)?;
        }
        let (reference, driven_pose, driven_dofs) = reference_of(run, &cmd_rms)?;
        let fs_full = run.sample_rate_hz;
        // A bench that lost control measures nothing from then on: every recording is cut at
        // the earliest loss (minus the guard) so run and baselines stay comparable.
        let loss_of = |k: usize| match baselines {
            Baselines::Prepared(b) if b[k].reference == reference && b[k].driven_pose == driven_pose => b[k].control_loss_s,
            _ => control_loss_of(raws[k], &reference, &driven_pose, &cfg.control_loss),
        };
        let control_loss = std::iter::once(("run".to_string(), control_loss_of(run, &reference, &driven_pose, &cfg.control_loss)))
            .chain((0..raws.len()).map(|k| (format!("baseline {}", k + 1), loss_of(k))))
            .filter_map(|(who, t)| t.map(|t| (t, who)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        // The top of the sweep as designed (before any cut), for the low band limit below.
        let design_top_hz = match control_loss {
            Some(_) => run.command(&reference).and_then(|c| max_sweep_freq(&c.samples, fs_full)).map(|f| f * (1.0 - cfg.band_margin_rel)),
            None => None,
        };
        let cut: Option<(Recording, Vec<Recording>)> = match control_loss {
            Some((t_loss, _)) => {
                let t_end = t_loss - cfg.control_loss.guard_s;
                let n_end = (t_end * fs_full).floor();
                if n_end < 1.0 {
                    return Err(AnalysisError::InvalidParameter {
                        name: "recording",
                        reason: format!("the bench lost control at t = {t_loss:.2} s: no controlled part of the record to analyse"),
                    });
                }
                let n_end = n_end as usize;
                Some((truncated(run, n_end), raws.iter().map(|b| truncated(b, n_end)).collect()))
            }
            None => None,
        };
        let (run, raws): (&Recording, Vec<&Recording>) = match &cut {
            Some((r, b)) => (r, b.iter().collect()),
            None => (run, raws),
        };
        let cmd = &run.command(&reference).ok_or(AnalysisError::NoExcitation)?.samples;
        let fmax = max_sweep_freq(cmd, fs_full).ok_or(AnalysisError::NoExcitation)?;
        let stages = Stages::new(fs_full, fmax, &cfg)?;
        let factor = stages.factor();
        let fs = fs_full / factor as f64;
        let runp = self.prepare(run, &stages, &reference, &driven_pose, model, None)?;
        let n = runp.driven_time.len();
        if n < 64 {
            return Err(AnalysisError::TooShort { len: n, min: 64 });
        }
        let SweptBand { inst, env_max, lo, hi, grid } = swept_band(&mut self.analyzer, &runp, design_top_hz, &cfg)?;
        let ref_dec = &runp.ref_dec;
        // Spectra only up to the band's last bin: the FRFs use nothing above it.
        let bins = grid.groups.last().map_or(0, |g| g.1);
        let runs = self.spectra(&runp, None, bins)?;
        // The baselines' preparation: stored, when it is the one this run needs.
        let ready: Option<Vec<&ReadyBaseline>> = match baselines {
            Baselines::Prepared(b) if cut.is_none() => b
                .iter()
                .map(|p| {
                    p.ready.as_ref().filter(|r| {
                        p.with_model == model.is_some()
                            && p.stages == stages
                            && p.reference == reference
                            && p.driven_pose == driven_pose
                            && r.bins == bins
                    })
                })
                .collect(),
            _ => None,
        };
        let owned: Vec<(Prepared, Spectra)> = match ready {
            Some(_) => Vec::new(),
            None => raws
                .iter()
                .map(|b| {
                    let p = self.prepare(b, &stages, &reference, &driven_pose, model, Some(cmd))?;
                    let s = self.spectra(&p, Some(&runs), bins)?;
                    Ok((p, s))
                })
                .collect::<Result<_>>()?,
        };
        let (basep, bases): (Vec<&Prepared>, Vec<&Spectra>) = match &ready {
            Some(r) => r.iter().map(|r| (&r.prepared, &r.spectra)).unzip(),
            None => owned.iter().map(|(p, s)| (p, s)).unzip(),
        };
        let freq = grid.freq_hz.clone();
        let nb = raws.len() as f64;

        // Deviation curves per channel.
        struct Dev {
            name: String,
            coupled: bool,
            wrench: bool,
            y_new: Vec<Complex64>,
            y_van: Vec<Complex64>,
            raw: Vec<Complex64>,
            weight: Vec<f64>,
            h_run: Vec<Complex64>,
            h_base: Vec<Complex64>,
            curves: ChannelCurves,
        }
        let tiny = 1e-300;
        let mut devs: Vec<Dev> = Vec::new();
        let mut make = |name: String, h_run: Vec<Complex64>, hb: Vec<Vec<Complex64>>, wrench: bool| {
            let (h_base, spread) = complex_mean_variance(&hb);
            let raw: Vec<Complex64> = if wrench {
                // Delta M = -(S_run - S_base) / w^2.
                h_run.iter().zip(&h_base).zip(&freq).map(|((r, b), f)| -(r - b) / (2.0 * PI * f).powi(2)).collect()
            } else {
                h_run.iter().zip(&h_base).map(|(r, b)| r - b).collect()
            };
            // Only the pose and leg channels can be coupled (the wrench needs no raw noise).
            let raw_noise = (!wrench).then(|| robust_noise_variance(&raw, cfg.noise_half_window));
            // |H_base| and |H_run| once: the tests below and the curves all read them.
            let base_mag: Vec<f64> = h_base.iter().map(|h| h.norm()).collect();
            let run_mag: Vec<f64> = h_run.iter().map(|h| h.norm()).collect();
            let coupled =
                raw_noise.as_ref().is_some_and(|nz| upper_median(base_mag.clone()) > cfg.coupled_snr * upper_median(nz.clone()).sqrt());
            // Coupled channels: difference of inverse FRFs, 1/H_base - 1/H_run. For a driven DOF
            // this equals w^2 Delta M / Z_servo (Z_servo smooth), i.e. c D(f) with a slowly varying
            // c, free of the servo-mode shift that the plain ratio shows above the part's frequency.
            let y_new: Vec<Complex64> =
                if coupled { h_run.iter().zip(&h_base).map(|(r, b)| 1.0 / b - 1.0 / r).collect() } else { raw.clone() };
            let y_van: Vec<Complex64> = y_new.iter().map(|v| -v).collect();
            // An uncoupled channel's deviation is `raw` itself: its noise is already known.
            let mut var = match raw_noise {
                Some(v) if !coupled => v,
                _ => robust_noise_variance(&y_new, cfg.noise_half_window),
            };
            // Sweep errors are correlated along frequency: the local level of the deviation
            // (robust to a narrow resonance) bounds the noise from below.
            if cfg.level_half_window > 0 {
                for (v, l) in var.iter_mut().zip(robust_level_variance(&y_new, cfg.level_lag, cfg.level_half_window)) {
                    *v = v.max(l);
                }
            }
            if hb.len() > 1 {
                for j in 0..var.len() {
                    let mut s = spread[j] * (1.0 + 1.0 / nb);
                    if wrench {
                        s /= (2.0 * PI * freq[j]).powi(4);
                    } else if coupled {
                        s /= h_base[j].norm_sqr().powi(2).max(tiny);
                    }
                    var[j] = var[j].max(s);
                }
            }
            // Repeatability floor: run-to-run variability one baseline cannot reveal.
            for j in 0..var.len() {
                let scale = if wrench {
                    base_mag[j] / (2.0 * PI * freq[j]).powi(2)
                } else if coupled {
                    1.0 / base_mag[j].max(tiny)
                } else {
                    0.0
                };
                var[j] = var[j].max((cfg.repeatability_floor_rel * scale).powi(2));
            }
            let floor = (upper_median(var.clone()) * 1e-3).max(tiny);
            let weight: Vec<f64> = var.iter().map(|v| 1.0 / v.max(floor)).collect();
            let band = (hb.len() > 1).then(|| magnitude_band(&hb, cfg.band_k_sigma));
            let curves = ChannelCurves {
                name: name.clone(),
                coupled,
                ratio_magnitude: run_mag.iter().zip(&base_mag).map(|(r, b)| r / b.max(tiny)).collect(),
                run_magnitude: run_mag,
                baseline_magnitude: base_mag,
                band_lower: band.as_ref().map(|b| b.lower.clone()),
                band_upper: band.map(|b| b.upper),
                noise_sigma: var.iter().map(|v| v.sqrt()).collect(),
            };
            devs.push(Dev { name, coupled, wrench, y_new, y_van, raw, weight, h_run, h_base, curves });
        };
        for (ci, (name, spec)) in runs.chans.iter().enumerate() {
            let h_run = grid.frf(spec, &runs.ref_spec);
            let hb = bases.iter().map(|b| grid.frf(&b.chans[ci].1, &b.ref_spec)).collect();
            make(name.clone(), h_run, hb, false);
        }
        if let Some(wr) = &runs.wrench {
            for (d, spec) in wr.iter().enumerate() {
                let s_run = grid.frf(spec, &runs.driven_spec);
                let hb = bases.iter().filter_map(|b| b.wrench.as_ref().map(|w| grid.frf(&w[d], &b.driven_spec))).collect();
                make(WRENCH_CHANNELS[d].to_string(), s_run, hb, true);
            }
        }

        // Joint scan over pose + wrench channels.
        // With a bench model: wrench DOFs plus the driven pose DOF; without: all pose DOFs.
        let scan: Vec<usize> = (0..devs.len())
            .filter(|&i| {
                devs[i].wrench || (POSE_CHANNELS.contains(&devs[i].name.as_str()) && (model.is_none() || devs[i].name == driven_pose))
            })
            .collect();
        let driven_scan = scan
            .iter()
            .position(|&i| devs[i].name == format!("wrench_{driven_pose}"))
            .or_else(|| scan.iter().position(|&i| devs[i].name == driven_pose));
        let (fmin, fmax_fit) = (freq[0] * 1.03, freq[freq.len() - 1] / 1.03);
        let mut work: Vec<Vec<Complex64>> = scan.iter().map(|&i| devs[i].y_new.clone()).collect();
        // Weights of the scan; a rejected fit's window is masked here (see below).
        let mut scan_weight: Vec<Vec<f64>> = scan.iter().map(|&i| devs[i].weight.clone()).collect();
        let mut fits: Vec<ResonanceFit> = Vec::new();
        let mut best_snr = f64::NEG_INFINITY;
        for _ in 0..cfg.max_findings {
            let chans: Vec<FitChannel> = work.iter().zip(&scan_weight).map(|(y, weight)| FitChannel { y, weight }).collect();
            let Some(fit) = fit_resonance(&freq, &chans, fmin, fmax_fit, &cfg.fit)? else {
                break;
            };
            if fit.snr < cfg.min_snr {
                best_snr = best_snr.max(fit.snr);
                break;
            }
            // A loose part always moves the driven DOF: a signature absent there (e.g. a
            // cross-axis servo mode seen only in roll/pitch) is subtracted but not reported.
            let driven_ok = match driven_scan {
                None => true,
                Some(d) => {
                    let ch = FitChannel { y: &work[d], weight: &scan_weight[d] };
                    let shape = shape_significance(&freq, &ch, fit.frequency_hz, fit.damping_ratio, fit.window.clone())?.unwrap_or(0.0);
                    let min_share = if devs[scan[d]].wrench { cfg.min_driven_share } else { 0.0 };
                    moves_driven_dof(fit.channels[d].significance(), shape, fit.glrt, min_share, cfg.coefficient_sigma)
                }
            };
            // What is left of a much stronger resonance close by after subtracting its fit is
            // model mismatch, not a second part: subtracted but not reported.
            let shadowed = fits.iter().any(|f: &ResonanceFit| {
                (fit.frequency_hz - f.frequency_hz).abs() < cfg.shadow_distance_rel * f.frequency_hz
                    && fit.snr < cfg.shadow_snr_ratio * f.snr
            });
            // A broad fit over a narrow accepted one: its tails, unless it adds to the narrow
            // resonance refitted over the broad window (see `tail_zeta_ratio`). The scan's data
            // serve as they are: the narrow fit's subtracted term lies in the span of the test's
            // first resonance, so putting it back would not change the added GLRT.
            let tail = cfg.tail_zeta_ratio > 0.0 && {
                let (lo_hz, hi_hz) = (freq[fit.window.start], freq[fit.window.end - 1]);
                let mut explained = false;
                for f in fits
                    .iter()
                    .filter(|f| fit.damping_ratio >= cfg.tail_zeta_ratio * f.damping_ratio && (lo_hz..=hi_hz).contains(&f.frequency_hz))
                {
                    let added = added_resonance_snr(&freq, &chans, f, (fit.frequency_hz, fit.damping_ratio), fit.window.clone())?;
                    if added.is_some_and(|s| s < cfg.tail_min_snr) {
                        explained = true;
                        break;
                    }
                }
                explained
            };
            // Run and baseline differing there by far more than a resonance plus noise: model
            // mismatch (see `max_residual_ratio`), not reported.
            let fits_well = fit.residual_ratio <= cfg.max_residual_ratio;
            // ... unless the resonance lies wholly inside the band: a strong deviation that
            // moves the driven DOF there but is not the shape of a linear resonance is a
            // non-linear part (a clearance: the part lifts off its mount near resonance, which
            // softens and spreads the peak), reported and flagged as such.
            let nonlinear_misfit = cfg.report_nonlinear_misfits
                && !fits_well
                && band_edge_warning(fit.frequency_hz, fit.damping_ratio, [freq[0], freq[freq.len() - 1]], &cfg.fit).is_none();
            let reported = driven_ok && !shadowed && !tail && (fits_well || nonlinear_misfit);
            if !reported && cfg.mask_rejected_fits {
                mask_window(&mut scan_weight, fit.window.clone());
                continue;
            }
            for (c, y) in work.iter_mut().enumerate() {
                for (j, v) in y.iter_mut().enumerate() {
                    *v -= fit.resonance_part(c, freq[j], &freq);
                }
            }
            if reported {
                best_snr = best_snr.max(fit.snr);
                fits.push(fit);
            }
        }

        let idx = |name: &str| devs.iter().position(|d| d.name == name);
        let driven_wrench = idx(&format!("wrench_{driven_pose}"));
        let driven_idx = idx(&driven_pose);
        let mut findings = Vec::new();
        let mut signatures: Vec<Option<PartSignature>> = Vec::new();
        // Per finding: the linear resonance model does not fit it (see `max_residual_ratio`).
        let mut misfits: Vec<bool> = Vec::new();
        let residual: Vec<f64> = {
            let mut e = runp.driven_time.clone();
            for b in &basep {
                for (v, w) in e.iter_mut().zip(&b.driven_time) {
                    *v -= w / nb;
                }
            }
            e
        };
        // Inputs of the change-point onset: the run's driven wrench, the baselines' mean driven
        // wrench and pose, and which samples are inside the sweep.
        let onset_inputs = runs.driven_wrench_time.as_deref().map(|w| {
            let mean = |series: Vec<Option<&[f64]>>| -> Vec<f64> {
                let mut m = vec![0.0; n];
                for x in series.into_iter().flatten() {
                    m.iter_mut().zip(x).for_each(|(a, v)| *a += v / nb);
                }
                m
            };
            let in_sweep: Vec<bool> = inst.envelope.iter().map(|e| *e >= cfg.envelope_threshold * env_max).collect();
            let wrench_mean = mean(bases.iter().map(|b| b.driven_wrench_time.as_deref()).collect());
            let pose_mean = mean(basep.iter().map(|b| Some(b.driven_time.as_slice())).collect());
            (w, wrench_mean, pose_mean, in_sweep)
        });
        for fit0 in &fits {
            // Direction from the physical sign of the driven channel's coefficient.
            // Both the apparent mass (c = m) and the driven pose deviation (c = w^2 m / Z_servo)
            // have a positive real coefficient for a new resonance.
            let sign = driven_scan.map_or(1.0, |d| fit0.channels[d].c0.re);
            let vanished = sign < 0.0;
            fn pick_y(d: &Dev, vanished: bool) -> &[Complex64] {
                if vanished { &d.y_van } else { &d.y_new }
            }
            let pick = |d| pick_y(d, vanished);
            let fit = fit0;
            let (fn_hz, zeta) = (fit.frequency_hz, fit.damping_ratio);
            let window = fit.window.clone();
            // All channels at the final (fn, zeta).
            let all: Vec<FitChannel> = devs.iter().map(|d| FitChannel { y: pick(d), weight: &d.weight }).collect();
            let Some(full) = fit_at(&freq, &all, fn_hz, zeta, window.clone())? else {
                continue;
            };
            let sig = |i: usize| full.channels[i].significance() > cfg.coefficient_sigma;
            let mut dofs = Vec::new();
            for p in POSE_CHANNELS {
                let hit = idx(p).is_some_and(sig) || idx(&format!("wrench_{p}")).is_some_and(sig);
                if hit {
                    dofs.push(p.to_string());
                }
            }
            let legs: Vec<u8> =
                LEG_CHANNELS.iter().enumerate().filter(|(_, l)| idx(l).is_some_and(sig)).map(|(k, _)| k as u8 + 1).collect();
            // Location.
            let location = {
                let (z, r, p, scale) = if model.is_some() {
                    (idx("wrench_z"), idx("wrench_roll"), idx("wrench_pitch"), true)
                } else {
                    (idx("z"), idx("roll"), idx("pitch"), false)
                };
                let raw_fit = match (z, r, p) {
                    (Some(z), Some(r), Some(p)) => {
                        let ch: Vec<FitChannel> =
                            [z, r, p].iter().map(|&i| FitChannel { y: &devs[i].raw, weight: &devs[i].weight }).collect();
                        // Raw differences share one scale; weights only need to be positive.
                        fit_at(&freq, &ch, fn_hz, zeta, window.clone())?
                    }
                    _ => None,
                };
                match raw_fit {
                    Some(lf) => {
                        let (cz, cr, cp) = (lf.channels[0], lf.channels[1], lf.channels[2]);
                        let x = -(cp.c0 / cz.c0).re;
                        let y = (cr.c0 / cz.c0).re;
                        let significant = cr.significance().max(cp.significance()) > cfg.coefficient_sigma;
                        let off = x.hypot(y);
                        let offset = significant && (!scale || off >= cfg.centre_radius_m);
                        Location {
                            region: if offset { Region::Offset } else { Region::Centre },
                            azimuth_deg: if offset { y.atan2(x).to_degrees() } else { 0.0 },
                            offset_m: scale.then_some(if offset { off } else { 0.0 }),
                        }
                    }
                    None => Location { region: Region::Centre, azimuth_deg: 0.0, offset_m: None },
                }
            };
            // Strongest coupled channel and strength.
            let strongest = (0..devs.len())
                .filter(|&i| devs[i].coupled || devs[i].wrench)
                .max_by(|&a, &b| full.channels[a].significance().total_cmp(&full.channels[b].significance()))
                .unwrap_or(0);
            let sd = &devs[strongest];
            let band_pts: Vec<usize> = (0..freq.len()).filter(|&j| (freq[j] - fn_hz).abs() <= zeta * fn_hz).collect();
            let nearest = (0..freq.len()).min_by(|&a, &b| (freq[a] - fn_hz).abs().total_cmp(&(freq[b] - fn_hz).abs())).unwrap_or(0);
            let pts = if band_pts.is_empty() { vec![nearest] } else { band_pts };
            let strength = pts
                .iter()
                .map(|&j| {
                    let r = sd.h_run[j].norm() / sd.h_base[j].norm().max(tiny);
                    if vanished { 1.0 / r.max(tiny) } else { r }
                })
                .fold(0.0f64, f64::max);
            let mut warnings = Vec::new();
            warnings.extend(band_edge_warning(fn_hz, zeta, [freq[0], freq[freq.len() - 1]], &cfg.fit));
            let misfit = fit0.residual_ratio > cfg.max_residual_ratio;
            if misfit {
                warnings.push(format!(
                    "the linear resonance model does not fit (residual {:.1} x the noise): a non-linear part (clearance, rattle) or a changed bench; frequency and damping are those of the best linear fit, and no onset is estimated",
                    fit0.residual_ratio
                ));
            }
            // Half-power cross-check on |y - b0| of the strongest channel.
            let cf = full.channels[strongest];
            let ys = pick(sd);
            let mag: Vec<f64> = window.clone().map(|j| (ys[j] - cf.b0).norm()).collect();
            let wf: Vec<f64> = freq[window.clone()].to_vec();
            let local_peak = (0..mag.len())
                .filter(|&k| (wf[k] - fn_hz).abs() <= 0.5 * zeta * fn_hz + 2.0 * cfg.grid_step_rel * fn_hz)
                .max_by(|&a, &b| mag[a].total_cmp(&mag[b]));
            let hp = local_peak
                .and_then(|k| half_power_band(&wf, &mag, k))
                .filter(|h| (h.f2_hz - h.f1_hz) >= 3.0 * cfg.grid_step_rel * fn_hz)
                .map(|h| h.damping_ratio);
            if let Some(h) = hp
                && (h - zeta).abs() > 0.3 * zeta
            {
                warnings.push(format!("half-power damping {h:.4} differs from fitted {zeta:.4} (noisy or distorted peak)"));
            }
            // Sweep rate adequacy.
            let near: Vec<usize> = (0..inst.freq_hz.len()).filter(|&i| (inst.freq_hz[i] - fn_hz).abs() <= 0.05 * fn_hz).collect();
            if let (Some(&a), Some(&b)) = (near.first(), near.last())
                && b > a
            {
                let rate = ((inst.freq_hz[b] - inst.freq_hz[a]) / ((b - a) as f64 / fs)).abs();
                let cross = 2.0 * zeta * fn_hz / rate.max(1e-12);
                let build = 1.0 / (2.0 * zeta * PI * fn_hz);
                if cross < build {
                    warnings.push(format!(
                        "sweep too fast at {fn_hz:.2} Hz: crosses the half-power band in {cross:.2} s, build-up time {build:.2} s; the tracked peak is under-measured"
                    ));
                }
            }
            let harmonic_ratio = harmonic_ratio(runp.harmonic_series(), basep[0].harmonic_series(), &inst, fs, stages.fir, fn_hz, zeta)?;
            // Both onset models assume a linear part: none for one the linear model does not fit.
            let free_decay_onset =
                if misfit { None } else { onset(&mut self.analyzer, &residual, fs, &inst, fn_hz, zeta, cfg.onset_power_ratio)? };
            // The driven wrench's coefficient is the part's mass for a translational sweep (an
            // apparent inertia, kg m^2, for a rotational one: not reported as a mass).
            let translational = ["x", "y", "z"].contains(&driven_pose.as_str());
            let driven_mass = driven_wrench.filter(|_| translational);
            let _ = driven_idx;
            // Plausibility: a best fit at the edge of the damping search is a broad trend, not
            // a resonance; an apparent mass below the bench's resolution is not a part (the
            // full model's coefficient: it also absorbs a slope the part's shape lacks).
            if zeta >= cfg.fit.zeta_max * 0.95 || driven_mass.is_some_and(|i| full.channels[i].c0.re.abs() < cfg.min_part_mass_kg) {
                continue;
            }
            // The reported mass: the part's own shape alone (`b0 + m D`; see
            // [`shape_coefficient`]). The full model's `c0` trades against its slope term and
            // scatters several times more (at 10x sensor noise, 0.10-0.67 kg for 0.5 kg at 6 Hz,
            // against 0.41-0.51 kg). Its standard error is complex (`E |m - m^|^2`); the real
            // part carries half of it.
            let mass = match driven_mass {
                Some(i) => {
                    shape_coefficient(&freq, &FitChannel { y: pick(&devs[i]), weight: &devs[i].weight }, fn_hz, zeta, window.clone())?
                }
                None => None,
            };
            let (mass_kg, mass_std_err_kg) = match mass {
                Some((c, se)) => (Some(c.re.abs()), Some(se / std::f64::consts::SQRT_2)),
                None => (None, None),
            };
            misfits.push(misfit);
            signatures.push(driven_wrench.filter(|_| !vanished).map(|dw| PartSignature { fn_hz, zeta, c0: full.channels[dw].c0 }));
            findings.push(Finding {
                frequency_hz: fn_hz,
                strength_db: 20.0 * strength.max(tiny).log10(),
                damping_ratio: zeta,
                half_power_damping_ratio: hp,
                mass_kg,
                mass_std_err_kg,
                dofs,
                legs,
                location,
                onset_s: free_decay_onset,
                harmonic_ratio,
                nonlinear: harmonic_ratio > cfg.nonlinear_threshold || misfit,
                kind: if vanished { FindingKind::Vanished } else { FindingKind::New },
                confidence: logistic(fit0.snr, cfg.min_snr),
                snr: fit0.snr,
                strongest_channel: sd.name.clone(),
                warnings,
            });
        }
        // Onsets: the change point of each part's driven-wrench residual, the other parts held
        // loose from the start (see `combine_onsets`).
        if let Some(inp) = &onset_inputs
            && signatures.iter().zip(&misfits).any(|(s, m)| s.is_some() && !m)
        {
            let s = OnsetSignals {
                sample_rate_hz: fs,
                wrench_run: inp.0,
                wrench_base: &inp.1,
                pose_run: &runp.driven_time,
                pose_base: &inp.2,
                phase_rad: &inst.phase_rad,
                phasor: Some(&inst.phasor),
                freq_hz: &inst.freq_hz,
                in_sweep: &inp.3,
            };
            let tracks = OnsetTracks::new(&s, &cfg.onset_change)?;
            for k in 0..findings.len() {
                let Some(part) = signatures[k].filter(|_| !misfits[k]) else { continue };
                let others: Vec<PartSignature> = (0..signatures.len()).filter(|&j| j != k).filter_map(|j| signatures[j]).collect();
                let blocks = tracks.residual_blocks(&part, &others, [lo, hi], &cfg.onset_change);
                findings[k].onset_s = combine_onsets(&blocks, findings[k].onset_s, cfg.onset_change.min_llr);
            }
        }
        // Pair new and vanished findings into shifts.
        let mut merged: Vec<Finding> = Vec::new();
        let mut used = vec![false; findings.len()];
        for i in 0..findings.len() {
            if used[i] || findings[i].kind != FindingKind::New {
                continue;
            }
            let partner = (0..findings.len())
                .filter(|&j| !used[j] && findings[j].kind == FindingKind::Vanished)
                .filter(|&j| {
                    (findings[j].frequency_hz - findings[i].frequency_hz).abs() <= cfg.shift_tolerance_rel * findings[i].frequency_hz
                })
                .min_by(|&a, &b| {
                    let d = |k: usize| (findings[k].frequency_hz - findings[i].frequency_hz).abs();
                    d(a).total_cmp(&d(b))
                });
            if let Some(j) = partner {
                used[j] = true;
                used[i] = true;
                let mut f = findings[i].clone();
                f.kind = FindingKind::Shifted { from_hz: findings[j].frequency_hz };
                f.confidence = f.confidence.max(findings[j].confidence);
                merged.push(f);
            }
        }
        for (i, f) in findings.into_iter().enumerate() {
            if !used[i] {
                merged.push(f);
            }
        }
        merged.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        let mut warnings = Vec::new();
        if raws.len() == 1 {
            warnings.push("single baseline: noise estimated from the ratio itself".to_string());
        }
        if let Some((t_loss, who)) = &control_loss {
            warnings.push(format!(
                "the bench lost control at t = {t_loss:.2} s in the {who} ({driven_pose} tracking error over {} x the command): analysed up to t = {:.2} s ({lo:.2}..{hi:.2} Hz) only",
                cfg.control_loss.ratio,
                run.len() as f64 / fs_full
            ));
        }
        let verdict = if merged.is_empty() {
            Verdict { verdict: VerdictKind::Pass, confidence: 1.0 - logistic(best_snr.max(-1e3), cfg.min_snr), findings: merged, warnings }
        } else {
            Verdict {
                verdict: VerdictKind::LoosePart,
                confidence: merged.iter().map(|f| f.confidence).fold(0.0, f64::max),
                findings: merged,
                warnings,
            }
        };
        let (coherence, coherence_df_hz) = if cfg.coherence {
            // Segments of 4096 samples at the first stage's rate (about 0.08 Hz resolution).
            let wc = WelchConfig { segment_len: (4096 / stages.fir).min(n), ..WelchConfig::default() };
            let c = welch_cross(&mut self.analyzer, ref_dec, &runp.driven_time, fs, &wc)?;
            (c.coherence(), c.df_hz)
        } else {
            (Vec::new(), 0.0)
        };
        let delta_mass = devs
            .iter()
            .filter(|d| d.wrench)
            .map(|d| DeltaMassCurve {
                dof: d.name.clone(),
                re: d.raw.iter().map(|v| v.re).collect(),
                im: d.raw.iter().map(|v| v.im).collect(),
            })
            .collect();
        Ok(Analysis {
            verdict,
            freq_hz: freq,
            channels: devs.into_iter().map(|d| d.curves).collect(),
            delta_mass,
            coherence,
            coherence_df_hz,
            decimation_factor: factor,
            sample_rate_hz: fs,
            band_hz: [lo, hi],
            reference,
            driven_dofs,
        })
    }
}

/// Harmonic (2 + 3) over fundamental tracking amplitude, run minus baseline, while the sweep is
/// within `max(2 zeta, 0.05) fn` of `fn`. `run` and `base` are sampled `up` times as fast as
/// `inst` (at `fs_hz`; sample `up m` of theirs is sample `m` of `inst`, see [`Stages`]), fast
/// enough for harmonic 3: the reference's phase is interpolated linearly between the samples of
/// `inst` (a sweep's phase is smooth: the error is `phi'' dt^2 / 8`, 3e-5 rad at 0.42 Hz/s
/// and 111 Hz).
fn harmonic_ratio(run: &[f64], base: &[f64], inst: &Instantaneous, fs_hz: f64, up: usize, fn_hz: f64, zeta: f64) -> Result<f64> {
    let tol = (2.0 * zeta).max(0.05) * fn_hz;
    let near2: Vec<usize> = (0..inst.freq_hz.len()).filter(|&i| (inst.freq_hz[i] - fn_hz).abs() <= tol).collect();
    let (Some(&a2), Some(&b2)) = (near2.first(), near2.last()) else {
        return Ok(0.0);
    };
    let n = run.len().min(base.len());
    // Samples of `run` inside the tolerance: those of `inst`'s samples in it, and the `up - 1`
    // samples after each.
    let near: Vec<usize> = near2.iter().flat_map(|&i| up * i..up * i + up).filter(|&j| j < n).collect();
    let (a, b) = (up * a2, (up * b2 + up - 1).min(n.saturating_sub(1)));
    let fs = fs_hz * up as f64;
    let l = ((fs * 5.0 / fn_hz).round() as usize).max(1);
    let (s, e) = (a.saturating_sub(2 * l), (b + 2 * l + 1).min(n));
    if s >= e {
        return Ok(0.0);
    }
    // exp(-i k phase) as powers of the reference's phasor.
    let p1: std::borrow::Cow<[Complex64]> = if up == 1 {
        std::borrow::Cow::Borrowed(&inst.phasor[s..e])
    } else {
        let last = inst.phase_rad.len() - 1;
        (s..e)
            .map(|j| {
                let (m, r) = ((j / up).min(last), (j % up) as f64 / up as f64);
                let phase =
                    if m < last { inst.phase_rad[m] + r * (inst.phase_rad[m + 1] - inst.phase_rad[m]) } else { inst.phase_rad[last] };
                Complex64::from_polar(1.0, -phase)
            })
            .collect()
    };
    let p1 = p1.as_ref();
    let p2: Vec<Complex64> = p1.iter().map(|z| z * z).collect();
    let p3: Vec<Complex64> = p1.iter().zip(&p2).map(|(a, b)| a * b).collect();
    let phasors = [p1, p2.as_slice(), p3.as_slice()];
    let ratio = |x: &[f64]| -> Result<f64> {
        let seg = &x[s..e];
        let a1 = track_with_phasor(seg, phasors[0], l)?;
        let a2 = track_with_phasor(seg, phasors[1], l)?;
        let a3 = track_with_phasor(seg, phasors[2], l)?;
        let (mut h, mut f) = (0.0, 0.0);
        for &i in &near {
            let k = i - s;
            h += a2[k].norm() + a3[k].norm();
            f += a1[k].norm();
        }
        Ok(if f > 0.0 { h / f } else { 0.0 })
    };
    Ok(ratio(run)? - ratio(base)?)
}

/// The reported onset: the change point of the driven-wrench residual ([`crate::onset`]) when
/// both its log-likelihood ratios reach `min_llr` (rigid before it against loose from the start,
/// and loose after it against never loose); otherwise the free-decay onset ([`onset`]), unless
/// the residual before it already shows the part loose (`LLR(t) < -min_llr`).
fn combine_onsets(blocks: &ResidualBlocks, free_decay: Option<f64>, min_llr: f64) -> Option<f64> {
    if let Some(cp) = blocks.change_point()
        && cp.llr >= min_llr
        && cp.presence_llr >= min_llr
    {
        return Some(cp.onset_s);
    }
    free_decay.filter(|&t| blocks.llr_at(t) >= -min_llr)
}

/// Onset of a part that came loose mid-test. The loose-from-start (time-invariant) hypothesis
/// predicts residual energy at `fn` only while the sweep (or its 1/2, 1/3 sub-harmonics) is near
/// `fn` and during the ringing after; a part coming loose drops onto its spring and rings at
/// `fn` (free decay) wherever the sweep is. The statistic is the strongest off-sweep-line STFT
/// energy of the run-minus-baseline residual in the `fn` band over its median; above
/// `power_ratio` the onset model is accepted and the onset time is that burst's start.
fn onset(
    an: &mut SpectrumAnalyzer,
    residual: &[f64],
    fs: f64,
    inst: &Instantaneous,
    fn_hz: f64,
    zeta: f64,
    power_ratio: f64,
) -> Result<Option<f64>> {
    let dur = residual.len() as f64 / fs;
    let frame_s = (6.0 / fn_hz).max(1.0).min(dur / 8.0);
    // A fast FFT length (a frame of 333 samples, 9 x 37, needs Rader's algorithm).
    let frame = fast_len((frame_s * fs).round() as usize);
    if frame < 8 || frame > residual.len() {
        return Ok(None);
    }
    let frame_s = frame as f64 / fs;
    let hop = (frame / 4).max(1);
    let sg = stft(an, residual, fs, frame, hop, WindowKind::Hann)?;
    let dfs = sg.df_hz;
    let bw = (2.0 * zeta * fn_hz).max(dfs);
    let k0 = ((fn_hz - bw) / dfs).floor().max(0.0) as usize;
    let k1 = ((fn_hz + bw) / dfs).ceil() as usize;
    let guard = 2.0 * dfs + 2.0 * zeta * fn_hz;
    let ring = ((5.0 / (2.0 * PI * fn_hz * zeta) + frame_s) * fs) as usize;
    let mut energy = Vec::new();
    let mut extrema = crate::sliding::SlidingMinMax::new(&inst.freq_hz);
    for (fi, mags) in sg.magnitude.iter().enumerate() {
        let start = fi * hop;
        let a = start.saturating_sub(frame + ring);
        let b = (start + 2 * frame).min(inst.freq_hz.len());
        let (fmin, fmax) = extrema.range(a, b);
        let on_line = (1..=3).any(|k| {
            let (l, h) = (k as f64 * fmin - guard, k as f64 * fmax + guard);
            fn_hz >= l && fn_hz <= h
        });
        if !on_line {
            let e: f64 = mags[k0.min(mags.len())..(k1 + 1).min(mags.len())].iter().map(|m| m * m).sum();
            energy.push((sg.times_s[fi], e));
        }
    }
    if energy.len() < 8 {
        return Ok(None);
    }
    let mut es: Vec<f64> = energy.iter().map(|e| e.1).collect();
    es.sort_by(f64::total_cmp);
    let median = es[es.len() / 2].max(1e-300);
    let (t, emax) = energy.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((0.0, 0.0));
    if emax / median < power_ratio {
        return Ok(None);
    }
    let tau = 1.0 / (2.0 * PI * fn_hz * zeta);
    Ok(Some((t - 0.5 * tau.min(0.5 * frame_s)).max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bad_index(samples: Vec<f64>, factor: usize) -> Option<usize> {
        match decimate_checked(&Channel::new("z", "m", samples), factor) {
            Err(AnalysisError::NonFinite { channel, index }) => {
                assert_eq!(channel, "z");
                Some(index)
            }
            Err(e) => panic!("unexpected error {e}"),
            Ok(_) => None,
        }
    }

    /// Blocks 0.5 s, 1.5 s, ...: prediction 1, variance 0.25, measured 0 before `t0` and 1 after
    /// (each rigid block is worth +4 for "loose from t0", each loose one -4).
    fn blocks(t0: f64) -> ResidualBlocks {
        let time_s: Vec<f64> = (0..20).map(|b| b as f64 + 0.5).collect();
        let measured = time_s.iter().map(|&t| Complex64::new(if t < t0 { 0.0 } else { 1.0 }, 0.0)).collect();
        ResidualBlocks { measured, predicted: vec![Complex64::new(1.0, 0.0); 20], variance: vec![0.25; 20], time_s, crossing: None }
    }

    #[test]
    fn issue3_onset_from_the_change_point_or_an_uncontradicted_free_decay() {
        // Change point at 7 s: LLR 28 >= 20, presence 13 x 4 = 52: reported, the free decay ignored.
        assert_eq!(combine_onsets(&blocks(7.0), Some(30.0), 20.0), Some(7.0));
        // At 3 s the change point is too weak (LLR 12): the free decay at 3.2 s stands (LLR 12 there).
        assert_eq!(combine_onsets(&blocks(3.0), Some(3.2), 20.0), Some(3.2));
        // Loose from the start: a free-decay "onset" at 10 s is contradicted (LLR -40): none.
        assert_eq!(combine_onsets(&blocks(0.0), Some(10.0), 20.0), None);
        assert_eq!(combine_onsets(&blocks(0.0), None, 20.0), None);
    }

    /// A 2-40 Hz linear sweep's phase at `fs` Hz, `secs` long.
    fn sweep_phase(fs: f64, secs: f64) -> Vec<f64> {
        (0..(fs * secs) as usize).map(|i| i as f64 / fs).map(|t| 2.0 * PI * (2.0 * t + 0.5 * (38.0 / secs) * t * t)).collect()
    }

    /// The instantaneous quantities of an ideal sweep of phase `phase` at `fs`.
    fn ideal(phase: &[f64], fs: f64) -> Instantaneous {
        let n = phase.len();
        let freq_hz = (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                (phase[b] - phase[a]) / (b - a) as f64 * fs / (2.0 * PI)
            })
            .collect();
        Instantaneous {
            envelope: vec![1.0; n],
            phase_rad: phase.to_vec(),
            freq_hz,
            phasor: phase.iter().map(|p| Complex64::from_polar(1.0, -p)).collect(),
        }
    }

    #[test]
    fn harmonic_ratio_from_the_slower_reference() {
        // Response cos(phi) + 0.1 cos(2 phi + 1) + 0.05 cos(3 phi) at 333 Hz against a pure
        // cosine: the ratio is 0.15 around any frequency of the sweep, whether the reference's
        // phase comes at the same rate or at a third of it (interpolated).
        let (fs, secs) = (1000.0 / 3.0, 90.0);
        let phase = sweep_phase(fs, secs);
        let run: Vec<f64> = phase.iter().map(|p| p.cos() + 0.1 * (2.0 * p + 1.0).cos() + 0.05 * (3.0 * p).cos()).collect();
        let base: Vec<f64> = phase.iter().map(|p| p.cos()).collect();
        let same = harmonic_ratio(&run, &base, &ideal(&phase, fs), fs, 1, 11.0, 0.02).unwrap();
        let slow: Vec<f64> = phase.iter().step_by(3).copied().collect();
        let third = harmonic_ratio(&run, &base, &ideal(&slow, fs / 3.0), fs / 3.0, 3, 11.0, 0.02).unwrap();
        assert!((same - 0.15).abs() < 2e-3, "{same}");
        assert!((third - same).abs() < 1e-4, "{third} vs {same}");
        // No sample of the sweep near the frequency: 0.
        assert_eq!(harmonic_ratio(&run, &base, &ideal(&slow, fs / 3.0), fs / 3.0, 3, 70.0, 0.02).unwrap(), 0.0);
    }

    #[test]
    fn stages_of_a_2_to_40_hz_sweep_at_1_khz() {
        let cfg = DetectConfig::default();
        let st = Stages::new(1000.0, 40.0, &cfg).unwrap();
        // Boxcar by 3 (Nyquist 167 Hz = 4.2 x 40 Hz >= 3.5), then the FIR by 3 (55.6 Hz = 1.39 x 40 Hz >= 1.25).
        assert_eq!((st.boxcar, st.fir, st.factor(), st.taps.len()), (3, 3, 9, 41));
        // A headroom at or above the first stage's skips the second.
        let one = Stages::new(1000.0, 40.0, &DetectConfig { frf_headroom: 3.5, ..cfg }).unwrap();
        assert_eq!((one.boxcar, one.fir, one.taps), (3, 1, vec![1.0]));
        let err = Stages::new(1000.0, 40.0, &DetectConfig { frf_headroom: 1.0, ..cfg }).unwrap_err();
        assert!(err.to_string().contains("frf_headroom"), "{err}");
    }

    #[test]
    fn a_stored_config_without_the_change_point_settings_still_decodes() {
        let mut v = serde_json::to_value(DetectConfig::default()).unwrap();
        v.as_object_mut().unwrap().remove("onset_change");
        v.as_object_mut().unwrap().remove("frf_headroom");
        let back: DetectConfig = serde_json::from_value(v).unwrap();
        assert_eq!(back, DetectConfig::default());
        let partial: ChangePointConfig = serde_json::from_str(r#"{"min_llr": 30.0}"#).unwrap();
        assert_eq!(partial, ChangePointConfig { min_llr: 30.0, ..ChangePointConfig::default() });
    }

    #[test]
    fn band_edge_warning_when_the_fit_window_is_cut() {
        let fit = ResonanceFitConfig::default();
        // zeta 0.02: window +-10 %.
        let top = band_edge_warning(16.76, 0.02, [1.7, 17.1], &fit).unwrap();
        assert!(top.starts_with("near the top of the analysed band (17.10 Hz)"), "{top}");
        assert!(band_edge_warning(17.0, 0.02, [2.0, 19.0], &fit).is_none());
        let bottom = band_edge_warning(2.0, 0.02, [1.9, 17.1], &fit).unwrap();
        assert!(bottom.starts_with("near the bottom"), "{bottom}");
    }

    #[test]
    fn driven_dof_gate() {
        let cfg = DetectConfig::default();
        // A strong part: both significant, share 0.53.
        assert!(moves_driven_dof(11.5, 75.4, 21576.0, cfg.min_driven_share, cfg.coefficient_sigma));
        // Full-model coefficient significant but a tiny share (a broad mismatch at 5x noise).
        assert!(!moves_driven_dof(4.17, 4.25, 1236.0, cfg.min_driven_share, cfg.coefficient_sigma));
        // A 6 Hz part at 10x noise: full 1.86 sigma, reduced 13.84, GLRT 452 (share 0.85).
        assert!(moves_driven_dof(1.86, 13.84, 452.5, cfg.min_driven_share, cfg.coefficient_sigma));
        // Servo-mode mismatch seen mostly in the lateral DOFs: reduced 3.82, GLRT 421 (share 0.07).
        assert!(!moves_driven_dof(1.16, 3.82, 421.4, cfg.min_driven_share, cfg.coefficient_sigma));
        // A large share but an insignificant coefficient.
        assert!(!moves_driven_dof(1.0, 2.5, 10.0, cfg.min_driven_share, cfg.coefficient_sigma));
        // Pose only (no share required): a significant coefficient with a small share passes.
        assert!(moves_driven_dof(1.16, 3.82, 421.4, 0.0, cfg.coefficient_sigma));
    }

    #[test]
    fn a_masked_window_takes_no_part_in_the_scan() {
        let mut w = vec![vec![1.0; 6], vec![2.0; 6]];
        mask_window(&mut w, 2..4);
        assert_eq!(w[0], [1.0, 1.0, 0.0, 0.0, 1.0, 1.0]);
        assert_eq!(w[1], [2.0, 2.0, 0.0, 0.0, 2.0, 2.0]);
        // A window reaching past the grid is clipped to it.
        mask_window(&mut w, 5..9);
        assert_eq!(w[0], [1.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn truncation_keeps_the_first_samples_of_every_signal() {
        let rec = Recording {
            sample_rate_hz: 10.0,
            channels: vec![Channel::new("z", "m", vec![1.0, 2.0, 3.0, 4.0])],
            commands: vec![Channel::new("cmd_z", "m", vec![5.0, 6.0, 7.0, 8.0])],
        };
        let t = truncated(&rec, 3);
        assert_eq!(t.channels[0].samples, [1.0, 2.0, 3.0]);
        assert_eq!(t.commands[0].samples, [5.0, 6.0, 7.0]);
        assert_eq!((t.sample_rate_hz, t.channels[0].name.as_str(), t.commands[0].unit.as_str()), (10.0, "z", "m"));
    }

    #[test]
    fn command_pass_checks_finiteness_and_measures_rms() {
        let rec = |cmd: Vec<f64>| Recording {
            sample_rate_hz: 100.0,
            channels: vec![Channel::new("z", "m", vec![0.0; 8])],
            commands: vec![Channel::new("cmd_z", "m", cmd), Channel::new("cmd_x", "m", vec![0.0; 8])],
        };
        let x: Vec<f64> = (0..8).map(|i| (i as f64 * 0.9).sin()).collect();
        let run = rec(x.clone());
        let rms = check_compatible_commands(&run, &rec(x.clone()), 1e-6).unwrap();
        assert_eq!(rms, vec![run.commands[0].rms(), 0.0]);
        for (in_run, bad) in [(true, f64::NAN), (false, f64::NAN), (false, f64::INFINITY), (true, f64::NEG_INFINITY)] {
            let mut y = x.clone();
            y[5] = bad;
            let (r, b) = if in_run { (rec(y), rec(x.clone())) } else { (rec(x.clone()), rec(y)) };
            match check_compatible_commands(&r, &b, 1e-6) {
                Err(AnalysisError::NonFinite { channel, index }) => assert_eq!((channel.as_str(), index), ("cmd_z", 5)),
                other => panic!("{in_run} {bad}: {other:?}"),
            }
        }
        let mut y = x.clone();
        y[2] += 0.1;
        assert!(matches!(check_compatible_commands(&run, &rec(y), 1e-6), Err(AnalysisError::ExcitationMismatch { .. })));
    }

    #[test]
    fn decimated_check_names_the_first_non_finite_sample() {
        let mut x = vec![1.0; 20];
        assert_eq!(bad_index(x.clone(), 3), None);
        x[7] = f64::NAN;
        x[11] = f64::INFINITY;
        assert_eq!(bad_index(x.clone(), 3), Some(7));
        // +inf and -inf in one block average to NaN: still caught.
        let mut y = vec![1.0; 20];
        y[3] = f64::INFINITY;
        y[4] = f64::NEG_INFINITY;
        assert_eq!(bad_index(y, 3), Some(3));
        // In the partial block that decimation drops.
        let mut z = vec![1.0; 20];
        z[19] = f64::NEG_INFINITY;
        assert_eq!(bad_index(z, 3), Some(19));
        // Finite samples whose block sum overflows are finite: no error here.
        assert_eq!(bad_index(vec![f64::MAX; 9], 3), None);
    }
}
