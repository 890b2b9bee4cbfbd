//! Reading job specs and regression case files, with errors that name the field.

use hexbench_sim::{JobSpec, SimError, ValidJob};
use serde_json::Value;
use thiserror::Error;

/// Why a job document was refused.
#[derive(Debug, Error)]
pub enum JobFileError {
    /// Not JSON at all.
    #[error("line {line}, column {column}: {reason}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser said.
        reason: String,
    },
    /// JSON, but a field has the wrong shape or is unknown.
    #[error("{field}: {reason}")]
    Field {
        /// JSON path of the field.
        field: String,
        /// Why.
        reason: String,
    },
    /// A well-formed job that fails validation (bad value, profile outside the workspace).
    #[error("{0}")]
    Invalid(#[from] SimError),
}

impl JobFileError {
    /// The JSON path of the offending field, when there is one.
    pub fn field(&self) -> Option<String> {
        match self {
            JobFileError::Syntax { .. } => None,
            JobFileError::Field { field, .. } => Some(field.clone()),
            JobFileError::Invalid(SimError::Invalid { field, .. }) => Some(field.clone()),
            JobFileError::Invalid(SimError::LimitViolation { .. }) => Some("excitation".into()),
            JobFileError::Invalid(_) => None,
        }
    }
}

/// A parsed document: the job and, for a regression case, its expectation.
#[derive(Debug, Clone)]
pub struct JobDocument {
    /// The job spec.
    pub job: JobSpec,
    /// The `expect` object of a regression case file.
    pub expect: Option<Value>,
    /// JSON path prefix of the job inside the document (`""` or `"job."`).
    pub prefix: &'static str,
    /// The `seeds` of a regression case file: the noise seeds it must pass on (`None`: the
    /// job's own seed).
    pub seeds: Option<Vec<u64>>,
    /// The `baseline` of a regression case file: fields laid over the rigid twin (with
    /// [`hexbench_sim::overlay`]) to make the baseline differ from the run by a nuisance, as
    /// another day on the bench would (`None`: the rigid twin itself).
    pub baseline: Option<Value>,
}

impl JobDocument {
    /// The baseline job of a case file run on `seed`: the rigid twin of the job on that seed
    /// (with [`crate::pipeline::twin_seed`]), with the case's `baseline` fields laid over it.
    /// `None` when the case has no `baseline` (the pipeline's own rigid twin is used).
    ///
    /// # Errors
    /// When the overlaid spec is not a job, or does not validate, naming the `baseline.` field.
    pub fn baseline_job(&self, seed: u64) -> Result<Option<ValidJob>, JobFileError> {
        let Some(over) = &self.baseline else { return Ok(None) };
        let twin = JobSpec { seed, ..self.job.clone() }.rigid_twin(crate::pipeline::twin_seed(seed));
        let mut v = serde_json::to_value(&twin).map_err(|e| JobFileError::Field { field: "baseline".into(), reason: e.to_string() })?;
        hexbench_sim::overlay(&mut v, over.clone());
        let spec = job_from_value(v, "baseline.")?;
        spec.validate().map(Some).map_err(|e| match e {
            SimError::Invalid { field, reason } => JobFileError::Invalid(SimError::Invalid { field: format!("baseline.{field}"), reason }),
            other => JobFileError::Invalid(other),
        })
    }
}

/// Deserializes a job from a JSON value, naming the offending field on error.
pub fn job_from_value(v: Value, prefix: &str) -> Result<JobSpec, JobFileError> {
    // Kept for the bench's second reading below (only when the first one fails there).
    let bench = v.get("bench").cloned();
    serde_path_to_error::deserialize::<_, JobSpec>(v).map_err(|e| {
        let path = e.path().to_string();
        if path == "bench"
            && let Some((inner, reason)) = bench.as_ref().and_then(bench_params_error)
        {
            return JobFileError::Field { field: format!("{prefix}bench.params.{inner}"), reason };
        }
        let field = if path == "." { prefix.trim_end_matches('.').to_owned() } else { format!("{prefix}{path}") };
        JobFileError::Field { field: if field.is_empty() { "(document)".into() } else { field }, reason: e.into_inner().to_string() }
    })
}

/// Where in a bench's `params` its reading fails, and why. serde reads the bench's `model` tag
/// first and its fields from a buffer, which loses their path, so that any error inside reads
/// as `bench` alone (a negative `pole_pairs` as `bench: invalid value: integer -1`). Read
/// again as the model's own parameter type (the pneumatic ones laid over their preset, as the
/// bench reads them), the error names the field. `None` when the params read (the error is
/// elsewhere in the bench: its model or preset).
fn bench_params_error(bench: &Value) -> Option<(String, String)> {
    use hexbench_sim::electric::ElectricParams;
    use hexbench_sim::pneumatic::{PneumaticParams, PneumaticPreset};
    let params = bench.get("params")?.clone();
    let located = |e: serde_path_to_error::Error<serde_json::Error>| (e.path().to_string(), e.into_inner().to_string());
    match bench.get("model")?.as_str()? {
        "electric" => serde_path_to_error::deserialize::<_, ElectricParams>(params).err().map(located),
        "pneumatic" => {
            let params = match bench.get("preset") {
                None => params,
                Some(name) => {
                    let mut merged = serde_json::to_value(PneumaticPreset::from_name(name.as_str()?)?.params()).ok()?;
                    hexbench_sim::overlay(&mut merged, params);
                    merged
                }
            };
            serde_path_to_error::deserialize::<_, PneumaticParams>(params).err().map(located)
        }
        _ => None,
    }
}

/// Parses a job spec or a regression case `{"job": {...}, "expect": {...}}`.
pub fn parse_document(text: &str) -> Result<JobDocument, JobFileError> {
    let v: Value =
        serde_json::from_str(text).map_err(|e| JobFileError::Syntax { line: e.line(), column: e.column(), reason: e.to_string() })?;
    match v {
        Value::Object(mut map) if map.contains_key("job") => {
            let job = map.remove("job").unwrap_or(Value::Null);
            let expect = map.remove("expect");
            let seeds = match map.remove("seeds") {
                None => None,
                Some(v) => match serde_json::from_value::<Vec<u64>>(v) {
                    Ok(s) if !s.is_empty() => Some(s),
                    Ok(_) => return Err(JobFileError::Field { field: "seeds".into(), reason: "must list at least one seed".into() }),
                    Err(e) => {
                        return Err(JobFileError::Field { field: "seeds".into(), reason: format!("a list of seeds (integers >= 0): {e}") });
                    }
                },
            };
            let baseline = match map.remove("baseline") {
                None => None,
                Some(v @ Value::Object(_)) => Some(v),
                Some(_) => {
                    return Err(JobFileError::Field {
                        field: "baseline".into(),
                        reason: "an object of job fields laid over the rigid twin".into(),
                    });
                }
            };
            if let Some(k) = map.keys().find(|k| *k != "description") {
                return Err(JobFileError::Field {
                    field: k.clone(),
                    reason: "unknown field of a case file (expected `job`, `expect`, `seeds`, `baseline`, `description`)".into(),
                });
            }
            Ok(JobDocument { job: job_from_value(job, "job.")?, expect, prefix: "job.", seeds, baseline })
        }
        other => Ok(JobDocument { job: job_from_value(other, "")?, expect: None, prefix: "", seeds: None, baseline: None }),
    }
}

/// Parses and validates, prefixing field paths of validation errors the same way.
pub fn parse_and_validate(text: &str) -> Result<(JobDocument, ValidJob), JobFileError> {
    let doc = parse_document(text)?;
    let valid = doc.job.validate().map_err(|e| match e {
        SimError::Invalid { field, reason } => JobFileError::Invalid(SimError::Invalid { field: format!("{}{field}", doc.prefix), reason }),
        other => JobFileError::Invalid(other),
    })?;
    Ok((doc, valid))
}

#[cfg(test)]
mod tests {
    use super::*;

    const JOB: &str = r#"{"bench": {"model": "pneumatic"}, "payload": {"mass_kg": 20},
        "excitation": {"type": "dwell", "dofs": {"z": 1}, "freq_hz": 5, "duration_s": 1, "amplitude": {"displacement": 0.0005}}}"#;

    /// A case's `baseline`: its fields laid over the rigid twin of the job on each seed.
    #[test]
    fn a_case_baseline_is_the_rigid_twin_with_its_fields() {
        let part = r#"{"mass_kg": 0.5, "position_m": [0, 0, 0.07], "damping_ratio": 0.02,
            "freq_hz": {"x": 60, "y": 60, "z": 11, "roll": 60, "pitch": 60, "yaw": 60}}"#;
        let job = JOB
            .replace("\"duration_s\": 1,", "\"duration_s\": 4,")
            .replace("\"mass_kg\": 20}", &format!("\"mass_kg\": 20, \"loose_parts\": [{part}]}}"));
        let case = |baseline: &str| format!(r#"{{"job": {job}, "expect": {{"verdict": "pass"}}, "baseline": {baseline}}}"#);
        let doc = parse_document(&case(r#"{"payload": {"mass_kg": 20.4}, "noise": {"scale": 0.5}}"#)).unwrap();
        let b = doc.baseline_job(7).unwrap().unwrap();
        let b = b.spec();
        assert_eq!(b.payload.mass_kg, 20.4);
        assert_eq!(b.noise.scale, 0.5);
        assert_eq!(b.seed, crate::pipeline::twin_seed(7), "the twin's noise seed of the run's seed");
        assert!(b.payload.loose_parts.iter().all(|p| p.rigid), "the twin's parts are rigid");
        assert_eq!(b.payload.loose_parts[0].mass_kg, 0.5, "fields not given are the twin's");
        // Without `baseline`: the pipeline's own twin.
        let plain = format!(r#"{{"job": {job}, "expect": {{"verdict": "pass"}}}}"#);
        assert!(parse_document(&plain).unwrap().baseline_job(7).unwrap().is_none());
        // A bad field names itself under `baseline.`; a baseline that is no object is refused.
        let e = parse_document(&case(r#"{"payload": {"mass_kg": -1}}"#)).unwrap().baseline_job(7).unwrap_err();
        assert_eq!(e.to_string().split(':').next(), Some("baseline.payload.mass_kg"), "{e}");
        let e = parse_document(&case(r#"{"payload": {"colour": 1}}"#)).unwrap().baseline_job(7).unwrap_err();
        assert!(e.to_string().starts_with("baseline.payload") && e.to_string().contains("colour"), "{e}");
        let e = parse_document(&case("[1]")).unwrap_err();
        assert_eq!(e.field().as_deref(), Some("baseline"), "{e}");
    }

    #[test]
    fn errors_name_the_field() {
        let e = parse_document(&JOB.replace("\"mass_kg\": 20", "\"mass_kg\": \"heavy\"")).unwrap_err();
        assert_eq!(e.field().as_deref(), Some("payload.mass_kg"), "{e}");
        let e = parse_document(&JOB.replace("pneumatic", "hydraulic")).unwrap_err();
        assert_eq!(e.field().as_deref(), Some("bench.model"), "{e}");
        let e = parse_document("{\"job\": 3}").unwrap_err();
        assert_eq!(e.field().as_deref(), Some("job"), "{e}");
        let case = format!("{{\"job\": {}, \"expect\": {{}}}}", JOB.replace("\"freq_hz\": 5", "\"freq_hz\": 900"));
        let e = parse_and_validate(&case).unwrap_err();
        assert_eq!(e.field().as_deref(), Some("job.excitation.freq_hz"), "{e}");
    }

    /// Issue 19: an error inside a bench's params names its field, not `bench` alone, on both
    /// models and through a preset; an error in the bench itself still names the bench.
    #[test]
    fn bench_parameter_errors_name_the_field() {
        let with_bench = |bench: &str| JOB.replace(r#"{"model": "pneumatic"}"#, bench);
        let cases = [
            (r#"{"model": "electric", "params": {"drive": {"motor": {"pole_pairs": -1}}}}"#, "bench.params.drive.motor.pole_pairs", "-1"),
            (r#"{"model": "electric", "params": {"drive": {"motor": {"pole_pairs": 2.5}}}}"#, "bench.params.drive.motor.pole_pairs", "2.5"),
            (r#"{"model": "electric", "params": {"drvie": {}}}"#, "bench.params.drvie", "drvie"),
            (r#"{"model": "pneumatic", "params": {"substeps": "four"}}"#, "bench.params.substeps", "four"),
            (
                r#"{"model": "pneumatic", "preset": "seed001-fig5", "params": {"control": {"position_bandwidth_hz": "x"}}}"#,
                "bench.params.control.position_bandwidth_hz",
                "x",
            ),
            (
                r#"{"model": "pneumatic", "params": {"spring": {"stiffness": [1, 2, 3, 4, 5, "six"]}}}"#,
                "bench.params.spring.stiffness[5]",
                "six",
            ),
        ];
        for (bench, field, says) in cases {
            let e = parse_document(&with_bench(bench)).unwrap_err();
            assert_eq!(e.field().as_deref(), Some(field), "{bench}: {e}");
            assert!(e.to_string().contains(says), "{bench}: {e}");
        }
        // In a case file, under `job.`.
        let e = parse_document(&format!("{{\"job\": {}, \"expect\": {{}}}}", with_bench(cases[0].0))).unwrap_err();
        assert_eq!(e.field().as_deref(), Some("job.bench.params.drive.motor.pole_pairs"), "{e}");
        // Not in the params: the bench's own fields.
        let e = parse_document(&with_bench(r#"{"model": "pneumatic", "preset": "stiff"}"#)).unwrap_err();
        assert!(e.field().is_some_and(|f| f.starts_with("bench")) && e.to_string().contains("stiff"), "{e}");
    }

    #[test]
    fn syntax_errors_give_the_line() {
        match parse_document("{\n  \"bench\": ,\n}") {
            Err(JobFileError::Syntax { line, .. }) => assert_eq!(line, 2),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn case_files_yield_their_job() {
        let case = format!("{{\"description\": \"why\", \"job\": {JOB}, \"expect\": {{\"verdict\": \"pass\"}}}}");
        let doc = parse_document(&case).unwrap();
        assert!(doc.expect.is_some());
        assert_eq!(doc.job.payload.mass_kg, 20.0);
        assert_eq!(doc.seeds, None);
        let seeded = parse_document(&case.replace("\"description\"", "\"seeds\": [3, 4], \"description\"")).unwrap();
        assert_eq!(seeded.seeds, Some(vec![3, 4]));
        for bad in ["[]", "[-1]", "\"3\""] {
            let e = parse_document(&case.replace("\"description\"", &format!("\"seeds\": {bad}, \"description\""))).unwrap_err();
            assert_eq!(e.field().as_deref(), Some("seeds"), "{bad}: {e}");
        }
    }
}
