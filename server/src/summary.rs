//! The run summary: what one test gave, as `hexbench run` prints it and as the service stores
//! it with the run (`GET /api/runs/{id}` -> `summary`). One type; each side fills the parts it
//! has (the CLI its baseline, the service where the job ran and why it failed), and the two
//! differ only in where the verdict goes: at the top level in the CLI's summary, under
//! `verdict` in the service's (its documented `summary.verdict.findings`).

use hexbench_analysis::Verdict;
use hexbench_sim::ValidJob;
use serde::Serialize;

use crate::offline::PositioningSummary;
use crate::pipeline::{Outcome, Timing};

/// A run summary.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// The software version that ran it (crate version + git commit).
    pub software_version: &'static str,
    /// The job.
    pub job: JobInfo,
    /// Whether the run reached its end.
    pub completed: bool,
    /// What the run's own output says of it (not for a positioning job in the CLI).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stats: Option<Stats>,
    /// What it was compared against (the CLI; the service stores it with the run).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline: Option<BaselineInfo>,
    /// The verdict, placed as each side documents it.
    #[serde(flatten)]
    pub verdict: VerdictField,
    /// Stage times (not for a positioning job in the CLI).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    /// How the bench ran the job: `in_process` or `network` (the service).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub driver: Option<String>,
    /// The bench's name (the service).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bench: Option<String>,
    /// Why the run failed part-way (a link lost, an abort limit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
    /// The positioning report of a positioning job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub positioning: Option<PositioningSummary>,
    /// The confirmation measurements of the job (each finding carries its judgement).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub confirmations: Vec<ConfirmationInfo>,
}

/// One confirmation measurement of a summary.
#[derive(Debug, Clone, Serialize)]
pub struct ConfirmationInfo {
    /// The candidate's frequency in the first sweep, in Hz.
    pub candidate_hz: f64,
    /// The swept band `[start, end]`, in Hz.
    pub sweep_hz: [f64; 2],
    /// Its duration, in s.
    pub duration_s: f64,
    /// Samples per channel recorded (0 when not measured).
    pub samples: usize,
    /// Its noise seed.
    pub seed: u64,
    /// Its rigid twin's noise seed.
    pub twin_seed: u64,
    /// Whether it was measured.
    pub measured: bool,
    /// Whether it found the candidate again.
    pub confirmed: bool,
}

/// Where a summary's verdict goes.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum VerdictField {
    /// The verdict's fields (`verdict`, `confidence`, `findings`, `warnings`) at the top level
    /// (the CLI).
    Inline(Verdict),
    /// Under `verdict`, `null` when there was no analysis (the service).
    Nested {
        /// The verdict.
        verdict: Option<Verdict>,
    },
    /// No verdict at all (the CLI's positioning summary).
    Omitted {},
}

/// The job of a summary.
#[derive(Debug, Clone, Serialize)]
pub struct JobInfo {
    /// `pneumatic` or `electric`.
    pub bench: &'static str,
    /// The excitation's type (`sweep`, `dwell`, `move`).
    pub excitation: String,
    /// The profile's duration, in s.
    pub duration_s: f64,
    /// Sample rate, in Hz (not in the CLI's positioning summary).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_rate_hz: Option<f64>,
    /// Samples per channel recorded.
    pub samples: usize,
    /// Noise seed.
    pub seed: u64,
    /// Noise scale (not in the CLI's positioning summary).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_scale: Option<f64>,
}

/// What a run's output says of it.
#[derive(Debug, Clone, Serialize)]
pub struct Stats {
    /// Most Newton-Raphson iterations forward kinematics took for one sample.
    pub max_fk_iterations: usize,
    /// Largest leg-length error of the forward kinematics, in m.
    pub max_leg_error_m: f64,
    /// Lowest actuator reading (pressure in Pa, or current in A).
    pub actuator_min: f64,
    /// Highest actuator reading.
    pub actuator_max: f64,
}

/// What a CLI run was compared against.
#[derive(Debug, Clone, Serialize)]
pub struct BaselineInfo {
    /// `rigid_twin` or `recording`.
    pub kind: &'static str,
    /// The twin's noise seed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The recording's file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
}

impl RunSummary {
    /// The summary of a test's outcome, with the verdict nested (`VerdictField::Nested`) and
    /// no baseline, driver or bench: the parts each caller sets are left for it.
    pub fn of(job: &ValidJob, o: &Outcome) -> Self {
        let stats = &o.output.stats;
        RunSummary {
            software_version: crate::SOFTWARE_VERSION,
            job: JobInfo {
                bench: job.spec().bench.model(),
                excitation: excitation_name(job),
                duration_s: job.profile().duration_s(),
                sample_rate_hz: Some(job.spec().sample_rate_hz),
                samples: o.recording.len(),
                seed: job.spec().seed,
                noise_scale: Some(job.spec().noise.scale),
            },
            completed: o.output.completed,
            stats: Some(Stats {
                max_fk_iterations: stats.max_fk_iterations,
                max_leg_error_m: stats.max_leg_error_m,
                actuator_min: stats.actuator_range.0,
                actuator_max: stats.actuator_range.1,
            }),
            baseline: None,
            verdict: VerdictField::Nested { verdict: o.analysis.as_ref().map(|a| a.verdict.clone()) },
            timing: Some(o.timing),
            driver: None,
            bench: None,
            failure: o.failure.clone(),
            positioning: o.positioning.clone(),
            confirmations: o
                .confirmations
                .iter()
                .map(|c| ConfirmationInfo {
                    candidate_hz: c.candidate_hz,
                    sweep_hz: c.confirmation.sweep_hz,
                    duration_s: c.confirmation.duration_s,
                    samples: c.recording.len(),
                    seed: c.spec.seed,
                    twin_seed: c.twin_seed,
                    measured: c.confirmation.measured,
                    confirmed: c.confirmation.confirmed,
                })
                .collect(),
        }
    }
}

/// The excitation's `type`, as the job spec names it.
fn excitation_name(job: &ValidJob) -> String {
    serde_json::to_value(&job.spec().excitation)
        .ok()
        .and_then(|v| v.get("type").and_then(|t| t.as_str()).map(str::to_owned))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexbench_analysis::VerdictKind;

    fn summary(verdict: VerdictField) -> RunSummary {
        RunSummary {
            software_version: "0.1.0+test",
            job: JobInfo {
                bench: "pneumatic",
                excitation: "sweep".into(),
                duration_s: 1.0,
                sample_rate_hz: Some(1000.0),
                samples: 1001,
                seed: 1,
                noise_scale: None,
            },
            completed: true,
            stats: None,
            baseline: Some(BaselineInfo { kind: "rigid_twin", seed: Some(2), path: None }),
            verdict,
            timing: None,
            driver: None,
            bench: None,
            failure: None,
            positioning: None,
            confirmations: Vec::new(),
        }
    }

    #[test]
    fn the_verdict_goes_where_each_side_documents_it() {
        let v = Verdict {
            verdict: VerdictKind::LoosePart,
            confidence: 0.5,
            findings: Vec::new(),
            unconfirmed: Vec::new(),
            warnings: Vec::new(),
        };
        let cli = serde_json::to_value(summary(VerdictField::Inline(v.clone()))).unwrap();
        assert_eq!(cli["verdict"], "loose_part");
        assert_eq!(cli["confidence"], 0.5);
        assert!(cli["findings"].is_array());
        let service = serde_json::to_value(summary(VerdictField::Nested { verdict: Some(v) })).unwrap();
        assert_eq!(service["verdict"]["verdict"], "loose_part");
        assert!(service["verdict"]["findings"].is_array() && service.get("findings").is_none());
        let none = serde_json::to_value(summary(VerdictField::Nested { verdict: None })).unwrap();
        assert!(none["verdict"].is_null() && none.as_object().unwrap().contains_key("verdict"));
        let omitted = serde_json::to_value(summary(VerdictField::Omitted {})).unwrap();
        assert!(omitted.get("verdict").is_none());
        // Left-out parts are absent, not null.
        assert!(omitted.get("stats").is_none() && omitted["job"].get("noise_scale").is_none());
        // The struct's own order (the CLI prints it so).
        assert_eq!(
            serde_json::to_string(&summary(VerdictField::Omitted {})).unwrap(),
            r#"{"software_version":"0.1.0+test","job":{"bench":"pneumatic","excitation":"sweep","duration_s":1.0,"sample_rate_hz":1000.0,"samples":1001,"seed":1},"completed":true,"baseline":{"kind":"rigid_twin","seed":2}}"#
        );
    }
}
