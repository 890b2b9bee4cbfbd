//! The job spec: the one public, versioned document that describes a test run.
//!
//! The same JSON is the REST body, the CLI file and the `job` of a regression case:
//! ```json
//! {
//!   "version": 1,
//!   "bench": {"model": "pneumatic", "params": {"control": {"position_bandwidth_hz": 12}}},
//!   "payload": {"mass_kg": 20, "loose_parts": [...]},
//!   "excitation": {"type": "sweep", "dofs": {"z": 1}, "law": "linear", "start_hz": 0,
//!                  "end_hz": 18, "duration_s": 90, "amplitude": {"displacement": 0.001}},
//!   "sample_rate_hz": 1000,
//!   "noise": {"scale": 1},
//!   "seed": 1
//! }
//! ```
//! [`JobSpec::validate`] turns it into a [`ValidJob`], which cannot be invalid: every field
//! checked, and the whole trajectory checked sample by sample against the bench's limits.

use serde::{Deserialize, Serialize};

use crate::electric::{ElectricBench, ElectricParams};
use crate::error::SimError;
use crate::excitation::{Excitation, LegLimits, Profile, ProfileReport, check_profile};
use crate::kinematics::Hexapod;
use crate::output::{CycleObserver, RunOutput};
use crate::payload::Payload;
use crate::pneumatic::{PneumaticBench, PneumaticParams, PneumaticPreset};
use crate::run::RunOptions;
use crate::trajectory::Trajectory;

/// The job-spec version this build reads and writes.
pub const JOB_SPEC_VERSION: u32 = 1;

/// Highest number of samples (duration times sample rate) one job may ask for: bounds the
/// memory a run can take (18 channels of f64 at 1.2 M samples is about 170 MB).
pub const MAX_SAMPLES: f64 = 1.2e6;

/// The bench a job runs on, with parameter overrides (any field left out keeps the bench's
/// default, or the preset's).
///
/// A pneumatic bench may name a [`PneumaticPreset`]:
/// `{"model": "pneumatic", "preset": "seed001-fig5", "params": {"control": {...}}}`. The
/// explicit `params` are then laid over the preset's value by value (an object merges, anything
/// else replaces); without a preset they are laid over the default, as before. The spec keeps
/// the resolved parameters, so it reads back to the same bench.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields, try_from = "BenchSpecIn")]
pub enum BenchSpec {
    /// The pneumatic muscle hexapod of seed 001.
    Pneumatic {
        /// The named parameter set the params were laid over (none: the default bench).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        preset: Option<PneumaticPreset>,
        /// The resolved [`PneumaticParams`]: the preset's (or the defaults), with the job's
        /// overrides.
        #[serde(default)]
        params: PneumaticParams,
    },
    /// The stepper linear-drive hexapod of seed 000.
    Electric {
        /// Overrides of [`ElectricParams`].
        #[serde(default)]
        params: ElectricParams,
    },
}

/// The bench spec as written: the pneumatic params still to be laid over their preset.
#[derive(Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
enum BenchSpecIn {
    Pneumatic {
        #[serde(default)]
        preset: Option<String>,
        #[serde(default)]
        params: Option<serde_json::Value>,
    },
    Electric {
        #[serde(default)]
        params: Box<ElectricParams>,
    },
}

/// Lays `over` on `base`: objects merge key by key, any other value replaces (how a bench's
/// partial `params` override its preset; the study's `--spec` uses it the same way).
pub fn overlay(base: &mut serde_json::Value, over: serde_json::Value) {
    match (base, over) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => overlay(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

impl TryFrom<BenchSpecIn> for BenchSpec {
    type Error = String;

    fn try_from(raw: BenchSpecIn) -> Result<Self, String> {
        Ok(match raw {
            BenchSpecIn::Electric { params } => BenchSpec::Electric { params: *params },
            BenchSpecIn::Pneumatic { preset: None, params } => {
                let params = match params {
                    None => PneumaticParams::default(),
                    Some(v) => serde_json::from_value(v).map_err(|e| format!("params: {e}"))?,
                };
                BenchSpec::Pneumatic { preset: None, params }
            }
            BenchSpecIn::Pneumatic { preset: Some(name), params } => {
                let preset = PneumaticPreset::from_name(&name).ok_or_else(|| {
                    let known: Vec<String> = PneumaticPreset::ALL.iter().map(|p| format!("`{}`", p.name())).collect();
                    format!("preset: unknown pneumatic preset `{name}` (expected one of {})", known.join(", "))
                })?;
                let mut merged = serde_json::to_value(preset.params()).map_err(|e| format!("preset: {e}"))?;
                if let Some(v) = params {
                    overlay(&mut merged, v);
                }
                let params = serde_json::from_value(merged).map_err(|e| format!("params: {e}"))?;
                BenchSpec::Pneumatic { preset: Some(preset), params }
            }
        })
    }
}

impl BenchSpec {
    /// The model's name as written in the spec.
    pub fn model(&self) -> &'static str {
        match self {
            BenchSpec::Pneumatic { .. } => hexbench_core::layout::PNEUMATIC.model,
            BenchSpec::Electric { .. } => hexbench_core::layout::ELECTRIC.model,
        }
    }

    /// Validates the parameters and builds the bench.
    pub fn build(&self) -> Result<Bench, SimError> {
        Ok(match self {
            BenchSpec::Pneumatic { params, .. } => Bench::Pneumatic(Box::new(PneumaticBench::new(*params)?)),
            BenchSpec::Electric { params } => Bench::Electric(Box::new(ElectricBench::new(*params)?)),
        })
    }
}

/// A ready-to-run bench of either model.
#[derive(Debug, Clone)]
pub enum Bench {
    /// The pneumatic muscle hexapod (seed 001).
    Pneumatic(Box<PneumaticBench>),
    /// The electric stepper-drive hexapod (seed 000).
    Electric(Box<ElectricBench>),
}

impl Bench {
    /// The kinematic model.
    pub fn hexapod(&self) -> &Hexapod {
        match self {
            Bench::Pneumatic(b) => b.hexapod(),
            Bench::Electric(b) => b.hexapod(),
        }
    }

    /// The channels a recording of this bench holds, in sample-row order.
    pub fn layout(&self) -> &'static hexbench_core::BenchLayout {
        match self {
            Bench::Pneumatic(_) => &hexbench_core::layout::PNEUMATIC,
            Bench::Electric(_) => &hexbench_core::layout::ELECTRIC,
        }
    }

    /// The bench's leg limits (checked against every trajectory before it runs).
    pub fn leg_limits(&self) -> LegLimits {
        match self {
            Bench::Pneumatic(b) => b.leg_limits(),
            Bench::Electric(b) => b.leg_limits(),
        }
    }

    /// Runs a trajectory with a payload (see each bench's `run`).
    pub fn run(
        &self,
        payload: &Payload,
        traj: &dyn Trajectory,
        opts: &RunOptions,
        progress: &mut dyn FnMut(f64) -> bool,
    ) -> Result<RunOutput, SimError> {
        match self {
            Bench::Pneumatic(b) => b.run(payload, traj, opts, progress),
            Bench::Electric(b) => b.run(payload, traj, opts, progress),
        }
    }

    /// [`Self::run`] with a [`CycleObserver`] called once per control cycle.
    ///
    /// # Errors
    /// As [`Self::run`].
    pub fn run_observed(
        &self,
        payload: &Payload,
        traj: &dyn Trajectory,
        opts: &RunOptions,
        progress: &mut dyn FnMut(f64) -> bool,
        observer: &mut dyn CycleObserver,
    ) -> Result<RunOutput, SimError> {
        match self {
            Bench::Pneumatic(b) => b.run_observed(payload, traj, opts, progress, Some(observer)),
            Bench::Electric(b) => b.run_observed(payload, traj, opts, progress, Some(observer)),
        }
    }

    /// The pneumatic bench, if it is one.
    pub fn as_pneumatic(&self) -> Option<&PneumaticBench> {
        match self {
            Bench::Pneumatic(b) => Some(b),
            Bench::Electric(_) => None,
        }
    }

    /// The electric bench, if it is one.
    pub fn as_electric(&self) -> Option<&ElectricBench> {
        match self {
            Bench::Electric(b) => Some(b),
            Bench::Pneumatic(_) => None,
        }
    }
}

/// Sensor noise of a job.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// Factor on every sensor noise of the bench (default: `1`; `10` is "noise raised 10x").
    pub scale: f64,
}

impl Default for NoiseSpec {
    fn default() -> Self {
        Self { scale: 1.0 }
    }
}

fn default_version() -> u32 {
    JOB_SPEC_VERSION
}

fn default_sample_rate() -> f64 {
    1000.0
}

/// A test job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobSpec {
    /// Spec version (default and only accepted value: `1`).
    #[serde(default = "default_version")]
    pub version: u32,
    /// The bench model and its parameter overrides.
    pub bench: BenchSpec,
    /// The test object.
    pub payload: Payload,
    /// The commanded motion.
    pub excitation: Excitation,
    /// Sample rate of sensors and controller, in Hz (default: `1000`, seed 001's 1 ms cycle).
    #[serde(default = "default_sample_rate")]
    pub sample_rate_hz: f64,
    /// Sensor noise.
    #[serde(default)]
    pub noise: NoiseSpec,
    /// Seed of every random number of the run (default: `0`).
    #[serde(default)]
    pub seed: u64,
    /// Whether uncertain findings get a confirmation measurement on the same bench in the
    /// same job (default: `auto`). Read by the service's pipeline, not by the simulator: it
    /// changes no sample of this run.
    #[serde(default, skip_serializing_if = "Confirm::is_auto")]
    pub confirm: Confirm,
}

/// When a job's findings are confirmed by a second, narrow measurement around each (the
/// resonance search, track and dwell of a sine controller): `"auto"`, `"off"` or `"always"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Confirm {
    /// Only findings that are not certain (low snr or confidence, near the band's edge,
    /// non-linear, broad, or with a mass the wrench does not resolve).
    #[default]
    Auto,
    /// Never: the first sweep's findings stand.
    Off,
    /// Every finding.
    Always,
}

impl Confirm {
    /// Whether this is the default, `auto` (left out of the serialised spec).
    pub fn is_auto(&self) -> bool {
        *self == Confirm::Auto
    }
}

/// A checked job, ready to run.
#[derive(Debug, Clone)]
pub struct ValidJob {
    spec: JobSpec,
    bench: Bench,
    profile: Profile,
    report: ProfileReport,
}

impl JobSpec {
    /// Checks every field and the whole trajectory against the bench's limits.
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the field, or [`SimError::LimitViolation`] with the time,
    /// leg and limit of the first violating sample.
    pub fn validate(&self) -> Result<ValidJob, SimError> {
        if self.version != JOB_SPEC_VERSION {
            return Err(SimError::invalid(
                "version",
                format!("unsupported job-spec version {}; this build reads version {JOB_SPEC_VERSION}", self.version),
            ));
        }
        if !(self.sample_rate_hz.is_finite() && (100.0..=20_000.0).contains(&self.sample_rate_hz)) {
            return Err(SimError::invalid(
                "sample_rate_hz",
                format!("must be within 100..=20000 Hz, got {}", crate::error::compact(self.sample_rate_hz)),
            ));
        }
        if !(self.noise.scale.is_finite() && (0.0..=1000.0).contains(&self.noise.scale)) {
            return Err(SimError::invalid(
                "noise.scale",
                format!("must be within 0..=1000, got {}", crate::error::compact(self.noise.scale)),
            ));
        }
        let valid = self.excitation.validate("excitation", self.sample_rate_hz)?;
        let duration = valid.duration_s();
        if duration * self.sample_rate_hz > MAX_SAMPLES {
            return Err(SimError::invalid(
                "excitation",
                format!(
                    "{duration} s at {} Hz is {:.0} samples; at most {MAX_SAMPLES:.0} per job",
                    self.sample_rate_hz,
                    duration * self.sample_rate_hz
                ),
            ));
        }
        self.payload.validate("payload", duration, self.sample_rate_hz / 2.0)?;
        let bench = self.bench.build()?;
        let profile = Profile::new(valid, bench.hexapod().neutral_pose());
        let report = check_profile(bench.hexapod(), &profile, &bench.leg_limits(), self.sample_rate_hz)?;
        Ok(ValidJob { spec: self.clone(), bench, profile, report })
    }

    /// The rigid twin of this job: every loose part made rigid, with its own noise seed (as
    /// a real repeated run would have); its `confirm` is the default (a twin confirms nothing).
    pub fn rigid_twin(&self, seed: u64) -> JobSpec {
        JobSpec { payload: self.payload.rigid_twin(), seed, confirm: Confirm::Auto, ..self.clone() }
    }
}

impl ValidJob {
    /// The spec this job was validated from.
    pub fn spec(&self) -> &JobSpec {
        &self.spec
    }

    /// The bench.
    pub fn bench(&self) -> &Bench {
        &self.bench
    }

    /// The commanded profile.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// Margins of the trajectory against the bench's limits.
    pub fn profile_report(&self) -> &ProfileReport {
        &self.report
    }

    /// Number of samples the run records.
    pub fn sample_count(&self) -> usize {
        (self.profile.duration_s() * self.spec.sample_rate_hz).round() as usize + 1
    }

    /// Runs the job. `progress` gets the fraction done and returns `false` to cancel.
    pub fn run(&self, progress: &mut dyn FnMut(f64) -> bool) -> Result<RunOutput, SimError> {
        self.run_with(false, progress)
    }

    /// Runs the job, optionally recording simulator truth (tests and diagnostics).
    pub fn run_with(&self, record_truth: bool, progress: &mut dyn FnMut(f64) -> bool) -> Result<RunOutput, SimError> {
        let opts =
            RunOptions { sample_rate_hz: self.spec.sample_rate_hz, noise_scale: self.spec.noise.scale, seed: self.spec.seed, record_truth };
        self.bench.run(&self.spec.payload, &self.profile, &opts, progress)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(json: &str) -> JobSpec {
        serde_json::from_str(json).unwrap()
    }

    const BASE: &str = r#"{"bench": {"model": "pneumatic"}, "payload": {"mass_kg": 20},
        "excitation": {"type": "sweep", "dofs": {"z": 1}, "law": "linear", "start_hz": 1, "end_hz": 10,
                       "duration_s": 2, "amplitude": {"displacement": 0.001}, "fade_in_s": 0.2, "fade_out_s": 0.2},
        "seed": 3}"#;

    #[test]
    fn a_minimal_job_validates_with_defaults() {
        let j = spec(BASE).validate().unwrap();
        assert_eq!(j.spec().sample_rate_hz, 1000.0);
        assert_eq!(j.sample_count(), 2001);
    }

    #[test]
    fn unknown_fields_are_refused() {
        let e = serde_json::from_str::<JobSpec>(&BASE.replace("\"seed\"", "\"sead\"")).unwrap_err();
        assert!(e.to_string().contains("sead"), "{e}");
    }

    #[test]
    fn bad_values_name_their_field() {
        let cases = [
            (BASE.replace("\"mass_kg\": 20", "\"mass_kg\": -1"), "payload.mass_kg"),
            (BASE.replace("\"end_hz\": 10", "\"end_hz\": 500"), "excitation.end_hz"),
            (BASE.replace("\"seed\": 3", "\"seed\": 3, \"sample_rate_hz\": 5"), "sample_rate_hz"),
            (BASE.replace("\"seed\": 3", "\"seed\": 3, \"version\": 2"), "version"),
            (BASE.replace("\"seed\": 3", "\"seed\": 3, \"noise\": {\"scale\": -1}"), "noise.scale"),
        ];
        for (json, field) in cases {
            match spec(&json).validate() {
                Err(SimError::Invalid { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }

    fn pneumatic(bench: &str) -> PneumaticParams {
        match spec(&BASE.replace(r#"{"model": "pneumatic"}"#, bench)).bench {
            BenchSpec::Pneumatic { params, .. } => params,
            BenchSpec::Electric { .. } => unreachable!(),
        }
    }

    #[test]
    fn a_preset_sets_its_params_and_explicit_params_override_it() {
        assert_eq!(pneumatic(r#"{"model": "pneumatic"}"#), PneumaticParams::default());
        assert_eq!(pneumatic(r#"{"model": "pneumatic", "preset": "seed001-fig5"}"#), PneumaticParams::default());
        let servo = PneumaticPreset::DampedServo.params();
        assert_ne!(servo, PneumaticParams::default());
        assert_eq!(pneumatic(r#"{"model": "pneumatic", "preset": "damped-servo"}"#), servo);
        // An explicit value wins; its siblings keep the preset's values, not the defaults.
        let p = pneumatic(
            r#"{"model": "pneumatic", "preset": "damped-servo", "params": {"control": {"position_damping": 0.5}, "spring": {"preload_n": 2000}}}"#,
        );
        assert_eq!(p.control.position_damping, 0.5);
        assert_eq!(p.control.position_bandwidth_hz, 8.0);
        assert_eq!(p.spring.preload_n, 2000.0);
        assert_eq!(p.spring.stiffness, servo.spring.stiffness);
        // An array replaces as a whole.
        let p = pneumatic(r#"{"model": "pneumatic", "preset": "damped-servo", "params": {"spring": {"stiffness": [1, 2, 3, 4, 5, 6]}}}"#);
        assert_eq!(p.spring.stiffness, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(p.muscle_damping_n_s_per_m, 100.0);
    }

    #[test]
    fn a_preset_spec_reads_back_to_the_same_bench() {
        let s = spec(&BASE.replace(r#"{"model": "pneumatic"}"#, r#"{"model": "pneumatic", "preset": "seed001-fig5"}"#));
        let text = serde_json::to_string(&s).unwrap();
        assert!(text.contains(r#""preset":"seed001-fig5""#), "{text}");
        // (Through a JSON value: serde_json's text parser without `float_roundtrip` may move
        // the last bit of the muscle-force coefficients, preset or not.)
        assert_eq!(serde_json::from_value::<JobSpec>(serde_json::to_value(&s).unwrap()).unwrap(), s);
        // Without a preset the spec writes no preset key (as before presets existed).
        let text = serde_json::to_string(&spec(BASE)).unwrap();
        assert!(!text.contains("preset"), "{text}");
    }

    #[test]
    fn an_unknown_preset_or_param_is_refused_by_name() {
        let e =
            serde_json::from_str::<JobSpec>(&BASE.replace(r#"{"model": "pneumatic"}"#, r#"{"model": "pneumatic", "preset": "compliant"}"#))
                .unwrap_err()
                .to_string();
        assert!(e.contains("preset") && e.contains("`compliant`") && e.contains("`seed001-fig5`"), "{e}");
        for bench in [
            r#"{"model": "pneumatic", "preset": "seed001-fig5", "params": {"control": {"bandwidth": 3}}}"#,
            r#"{"model": "pneumatic", "params": {"control": {"bandwidth": 3}}}"#,
        ] {
            let e = serde_json::from_str::<JobSpec>(&BASE.replace(r#"{"model": "pneumatic"}"#, bench)).unwrap_err().to_string();
            assert!(e.contains("params") && e.contains("bandwidth"), "{e}");
        }
        let e = serde_json::from_str::<JobSpec>(
            &BASE.replace(r#"{"model": "pneumatic"}"#, r#"{"model": "electric", "preset": "seed001-fig5"}"#),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("preset"), "{e}");
    }

    #[test]
    fn a_profile_outside_the_workspace_is_refused_with_time_and_leg() {
        let j = spec(&BASE.replace("\"displacement\": 0.001", "\"displacement\": 0.05"));
        match j.validate() {
            Err(SimError::LimitViolation { leg, time_s, .. }) => assert!(leg >= 1 && time_s > 0.0),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn same_job_same_numbers() {
        let j = spec(BASE).validate().unwrap();
        let a = j.run(&mut |_| true).unwrap();
        let b = j.run(&mut |_| true).unwrap();
        assert_eq!(a, b);
        let c = spec(&BASE.replace("\"seed\": 3", "\"seed\": 4")).validate().unwrap().run(&mut |_| true).unwrap();
        assert_ne!(a.channels[0].samples, c.channels[0].samples);
    }

    /// Records every row it is given; stops after `stop_at` cycles.
    struct Rows(Vec<Vec<f64>>, usize);

    impl CycleObserver for Rows {
        fn cycle(&mut self, step: usize, measured: &[f64]) -> bool {
            assert_eq!(step, self.0.len());
            self.0.push(measured.to_vec());
            self.0.len() < self.1
        }
    }

    #[test]
    fn an_observed_run_is_the_batch_run_bit_for_bit_and_sees_every_sample() {
        for model in ["pneumatic", "electric"] {
            // The electric bench is slow (0.34 mm/s legs): a smaller amplitude.
            let amp = if model == "electric" { "0.000002" } else { "0.001" };
            let json = BASE.replace("\"model\": \"pneumatic\"", &format!("\"model\": \"{model}\"")).replace("0.001", amp);
            let j = spec(&json).validate().unwrap();
            let a = j.run(&mut |_| true).unwrap();
            let mut rows = Rows(Vec::new(), usize::MAX);
            let opts = RunOptions { sample_rate_hz: 1000.0, noise_scale: 1.0, seed: 3, record_truth: false };
            let b = j.bench().run_observed(&j.spec().payload, j.profile(), &opts, &mut |_| true, &mut rows).unwrap();
            assert_eq!(a, b, "{model}");
            assert_eq!(rows.0.len(), a.len());
            for (c, ch) in a.channels.iter().enumerate() {
                assert!(rows.0.iter().zip(&ch.samples).all(|(r, v)| r[c].to_bits() == v.to_bits()), "{model} {}", ch.name);
            }
            // An observer that says stop ends the run there, samples kept.
            let mut rows = Rows(Vec::new(), 100);
            let c = j.bench().run_observed(&j.spec().payload, j.profile(), &opts, &mut |_| true, &mut rows).unwrap();
            assert!(!c.completed && c.len() == 100, "{model}");
            // With truth recorded too: every channel, truth included, ends at the same sample.
            let mut rows = Rows(Vec::new(), 100);
            let truth = RunOptions { record_truth: true, ..opts };
            let c = j.bench().run_observed(&j.spec().payload, j.profile(), &truth, &mut |_| true, &mut rows).unwrap();
            assert!(!c.truth.is_empty() && c.channels.iter().chain(&c.commands).chain(&c.truth).all(|s| s.samples.len() == 100), "{model}");
        }
    }

    #[test]
    fn cancelling_keeps_what_was_recorded() {
        let j = spec(BASE).validate().unwrap();
        let mut calls = 0;
        let out = j
            .run(&mut |_| {
                calls += 1;
                calls < 5
            })
            .unwrap();
        assert!(!out.completed);
        assert!(!out.is_empty() && out.len() < j.sample_count());
    }
}
