//! What detection reports: the [`Verdict`] with its [`Finding`]s, the candidates it rejected
//! and why ([`RejectedCandidate`], [`Rejection`]), and the curves of the [`Analysis`].

use serde::{Deserialize, Serialize};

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
    /// At the platform centre: the offset's 95 % interval includes zero.
    Centre,
    /// Off centre: the offset's 95 % interval excludes zero.
    Offset,
    /// Not located: the sweep axis cannot place the part, or its force is in the noise
    /// ([`Location::reason`] says which).
    Unknown,
}

/// Where on the platform the part sits: a measurement from the moments of its resonant wrench,
/// with its standard errors from the noise model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Location {
    /// Centre, offset, or unknown (with [`Location::reason`]).
    pub region: Region,
    /// Direction in degrees (0 = +x, 90 = +y), in (-180, 180] (0 when unknown).
    pub azimuth_deg: f64,
    /// Standard error of `azimuth_deg`, in degrees (None when unknown or without a bench model).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub azimuth_std_err_deg: Option<f64>,
    /// Distance from the centre in m, never beyond the platform's radius (None when unknown, and
    /// without a bench model: only the direction is known).
    pub offset_m: Option<f64>,
    /// Standard error of `offset_m`, in m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset_std_err_m: Option<f64>,
    /// Why the place is unknown (None when it is known).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

impl Location {
    /// A place that cannot be given, and why.
    pub fn unknown(reason: String) -> Self {
        Self {
            region: Region::Unknown,
            azimuth_deg: 0.0,
            azimuth_std_err_deg: None,
            offset_m: None,
            offset_std_err_m: None,
            reason: Some(reason),
        }
    }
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
    /// (see [`crate::DetectConfig::max_residual_ratio`]).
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
    /// Its confirmation measurement, when it had one (see [`crate::detect::confirm`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confirmation: Option<super::confirm::Confirmation>,
}

/// The decision.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// Pass or loose part.
    pub verdict: VerdictKind,
    /// Confidence in [0, 1] of that decision.
    pub confidence: f64,
    /// Findings, sorted by frequency: those that count.
    pub findings: Vec<Finding>,
    /// Findings that needed confirmation and were not found again by it: listed, with their
    /// confirmation, but not counted (sorted by frequency).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unconfirmed: Vec<Finding>,
    /// Global warnings.
    pub warnings: Vec<String>,
}

/// Why a candidate resonance was not reported: the acceptance rule that rejected it. The scan
/// ([`crate::detect`] step 5) judges each fit by its rules in the order of the variants below
/// up to `Misfit`, and reports the first that rejects; characterisation (step 6) adds the
/// plausibility rules after it. The thresholds are those of [`crate::DetectConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "rule")]
pub enum Rejection {
    /// The strongest fit left is below the detection threshold (`snr < min_snr`): the scan
    /// stops here.
    BelowMinSnr {
        /// The threshold (`DetectConfig::min_snr`).
        min_snr: f64,
    },
    /// The fit does not move the driven DOF: a loose part always does (a cross-axis servo mode
    /// seen only in roll or pitch does not). See `DetectConfig::min_driven_share`.
    NotInDrivenDof {
        /// Significance of the driven channel's coefficient, the larger of the full and the
        /// reduced model's (sigmas; needs more than `coefficient_sigma`).
        significance: f64,
        /// Share of the fit's GLRT the driven channel holds in the reduced model (needs at
        /// least `min_share`).
        share: f64,
        /// The share required: `min_driven_share` on the driven wrench, 0 pose only.
        min_share: f64,
    },
    /// A much weaker fit close to an accepted one: what is left of that resonance after its
    /// subtraction (model mismatch), not a second part. See `DetectConfig::shadow_distance_rel`.
    Shadow {
        /// Frequency of the accepted fit, in Hz.
        of_hz: f64,
        /// Its snr.
        of_snr: f64,
    },
    /// A broad fit over a narrow accepted one that adds too little to it: the accepted
    /// resonance's own tails. See `DetectConfig::tail_zeta_ratio`.
    Tail {
        /// Frequency of the accepted fit, in Hz.
        of_hz: f64,
        /// The broad fit's added GLRT z-score (needs `tail_min_snr`).
        added_snr: f64,
    },
    /// The linear resonance model does not fit (residual above `max_residual_ratio` x the
    /// noise), and the fit is not reported as a non-linear part: its window is cut by the
    /// analysed band's edge, or `report_nonlinear_misfits` is off.
    Misfit {
        /// Weighted residual in the fit window over its noise-only expectation.
        residual_ratio: f64,
        /// Whether the fit window reaches past an end of the analysed band.
        cut_by_band_edge: bool,
    },
    /// The joint fit over every channel at the candidate's frequency and damping is singular
    /// (too few or degenerate bins): nothing to characterise.
    Degenerate,
    /// The best damping is at the edge of the damping search (at least 0.95 x `fit.zeta_max`):
    /// a broad trend, not a resonance.
    BroadTrend {
        /// The damping search's upper limit.
        zeta_max: f64,
    },
    /// The apparent mass in the driven DOF (the full model's coefficient) is below what the
    /// bench resolves: not a part. See `DetectConfig::min_part_mass_kg`.
    BelowMinMass {
        /// The coefficient's magnitude, in kg.
        mass_kg: f64,
        /// The threshold, in kg.
        min_part_mass_kg: f64,
    },
}

/// A candidate resonance that was found and not reported, with the reason.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RejectedCandidate {
    /// Fitted natural frequency in Hz.
    pub frequency_hz: f64,
    /// Fitted damping ratio.
    pub damping_ratio: f64,
    /// Fit z-score (see [`crate::ResonanceFit::snr`]).
    pub snr: f64,
    /// The rule that rejected it.
    pub reason: Rejection,
}

impl RejectedCandidate {
    /// The candidate of `fit`, rejected for `reason`.
    pub(super) fn new(fit: &crate::resonance::ResonanceFit, reason: Rejection) -> Self {
        Self { frequency_hz: fit.frequency_hz, damping_ratio: fit.damping_ratio, snr: fit.snr, reason }
    }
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

/// The phase of one channel's FRFs and the run's coherence on the analysis grid, beside the
/// magnitudes of its [`ChannelCurves`] (same channel order, same grid): `run_magnitude *
/// exp(i run_phase_rad)` is the run's complex FRF.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelPhase {
    /// Channel name (as in [`ChannelCurves`]).
    pub name: String,
    /// Phase of the run's FRF in rad, in (-pi, pi] (the same single-block estimate as
    /// `run_magnitude`).
    pub run_phase_rad: Vec<f64>,
    /// Phase of the (mean) baseline's FRF in rad.
    pub baseline_phase_rad: Vec<f64>,
    /// Magnitude-squared coherence of the run's channel with its reference, in [0, 1]:
    /// segment-averaged (Welch: Hann, 50 % overlap, segments of 4096 samples at the first
    /// decimation stage's rate, as [`Analysis::coherence`]) and interpolated linearly onto the
    /// grid. The reference is the driven DOF's command for pose and legs, the driven pose DOF
    /// for wrench channels (whose wrench is taken before the axial-inertia removal). Empty
    /// when the channel's series could not be averaged.
    pub coherence: Vec<f64>,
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
    /// The candidates that were found and not reported, each with the rule that rejected it,
    /// in the order they were judged (the scan's, then characterisation's).
    #[serde(default)]
    pub rejected: Vec<RejectedCandidate>,
    /// Grid frequencies in Hz.
    pub freq_hz: Vec<f64>,
    /// Per-channel curves.
    pub channels: Vec<ChannelCurves>,
    /// Per-channel phase and coherence (same order as `channels`). Not in the serialised
    /// report, which is as it was; the service stores them with the spectra.
    #[serde(skip)]
    pub phases: Vec<ChannelPhase>,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A verdict as the service stored it (seed 001's config 2, before detection was split
    /// into stages) decodes, and encodes to the same JSON: the serde names are unchanged.
    #[test]
    fn a_stored_verdict_decodes_and_encodes_the_same() {
        let stored = serde_json::json!({"verdict": "loose_part", "confidence": 1.0, "findings": [{"confidence": 1.0,
            "damping_ratio": 0.03912018633626572, "dofs": ["x", "z", "pitch"], "frequency_hz": 10.951642916189721,
            "half_power_damping_ratio": 0.02786805909235987, "harmonic_ratio": 6.935520089609761e-05, "kind": {"type": "new"},
            "legs": [1, 2, 4, 5], "location": {"azimuth_deg": 0.03525110372507998, "offset_m": 0.12078904939032953, "region": "offset"},
            "mass_kg": 0.5131985002179859, "mass_std_err_kg": 0.006289382143290311, "nonlinear": false, "onset_s": null,
            "snr": 2390.87741180922, "strength_db": -1.7495291363314678, "strongest_channel": "leg_1", "warnings": []}],
            "warnings": ["single baseline: noise estimated from the ratio itself"]});
        let v: Verdict = serde_json::from_value(stored.clone()).unwrap();
        assert_eq!((v.verdict, v.findings[0].location.region), (VerdictKind::LoosePart, Region::Offset));
        assert_eq!(serde_json::to_value(&v).unwrap(), stored);
        let shifted: FindingKind = serde_json::from_str(r#"{"type": "shifted", "from_hz": 9.5}"#).unwrap();
        assert_eq!(shifted, FindingKind::Shifted { from_hz: 9.5 });
    }

    #[test]
    fn a_rejection_is_tagged_by_its_rule() {
        let r = RejectedCandidate {
            frequency_hz: 13.8,
            damping_ratio: 0.2,
            snr: 249.3,
            reason: Rejection::NotInDrivenDof { significance: 0.35, share: 1e-4, min_share: 0.15 },
        };
        let json = serde_json::to_value(r).unwrap();
        assert_eq!(json["reason"]["rule"], "not_in_driven_dof");
        assert_eq!(json["reason"]["min_share"], 0.15);
        assert_eq!(serde_json::from_value::<RejectedCandidate>(json).unwrap(), r);
        assert_eq!(serde_json::to_value(Rejection::Degenerate).unwrap(), serde_json::json!({"rule": "degenerate"}));
    }
}
