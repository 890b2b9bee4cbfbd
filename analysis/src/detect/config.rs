//! Detection thresholds and settings ([`DetectConfig`]), with their serde form: a stored
//! configuration decodes as long as every field keeps its name (fields added later have
//! defaults).

use crate::control::ControlLossConfig;
use crate::onset::ChangePointConfig;
use crate::resonance::ResonanceFitConfig;
use serde::{Deserialize, Serialize};

fn default_tail_zeta_ratio() -> f64 {
    2.5
}

fn default_tail_min_snr() -> f64 {
    2.5
}

fn default_frf_headroom() -> f64 {
    1.25
}

fn default_location_floor_m() -> f64 {
    0.002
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
    /// Systematic error of the wrench location, in m (default 0.002): added in quadrature to
    /// the offset's statistical standard error, so a centre part whose offset comes out a
    /// fraction of a millimetre off zero with a tighter interval still reads `centre` (the
    /// location model's own bias: the catalog's median offset error is 2 mm; on the compliant
    /// default bench a 15 Hz centre part read 0.75 +- 0.57 mm, "offset").
    #[serde(default = "default_location_floor_m")]
    pub location_floor_m: f64,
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
            location_floor_m: default_location_floor_m(),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stored_config_without_the_change_point_settings_still_decodes() {
        let mut v = serde_json::to_value(DetectConfig::default()).unwrap();
        v.as_object_mut().unwrap().remove("onset_change");
        v.as_object_mut().unwrap().remove("frf_headroom");
        v.as_object_mut().unwrap().remove("location_floor_m");
        let back: DetectConfig = serde_json::from_value(v).unwrap();
        assert_eq!(back, DetectConfig::default());
        let partial: ChangePointConfig = serde_json::from_str(r#"{"min_llr": 30.0}"#).unwrap();
        assert_eq!(partial, ChangePointConfig { min_llr: 30.0, ..ChangePointConfig::default() });
    }

    /// Every `(default X` in a field's doc comment of [`DetectConfig`] is the value
    /// `DetectConfig::default()` gives that field: a tuned threshold cannot move without its
    /// documentation (and the choice argued there) moving with it.
    #[test]
    fn the_documented_defaults_are_the_defaults() {
        let src = include_str!("config.rs");
        let body = &src[src.find("pub struct DetectConfig {").unwrap()..];
        let body = &body[..body.find("\n}").unwrap()];
        let defaults = serde_json::to_value(DetectConfig::default()).unwrap();
        let (mut documented, mut checked) = (None::<String>, 0);
        for line in body.lines().map(str::trim) {
            if let Some(doc) = line.strip_prefix("///") {
                if documented.is_none()
                    && let Some(at) = doc.find("(default ")
                {
                    let v = &doc[at + "(default ".len()..];
                    documented = Some(v[..v.find([';', ',', ')', ' ']).unwrap_or(v.len())].to_owned());
                }
            } else if let Some(field) = line.strip_prefix("pub ").and_then(|l| l.split(':').next())
                && let Some(v) = documented.take()
            {
                let actual = &defaults[field];
                let ok = match actual {
                    serde_json::Value::Bool(b) => v == b.to_string(),
                    serde_json::Value::Number(n) => v.parse::<f64>().ok() == n.as_f64(),
                    _ => false,
                };
                assert!(ok, "{field}: documented default {v}, actual {actual}");
                checked += 1;
            }
        }
        assert!(checked >= 25, "only {checked} documented defaults found");
    }
}
