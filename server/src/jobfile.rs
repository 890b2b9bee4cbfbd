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
}

/// Deserializes a job from a JSON value, naming the offending field on error.
pub fn job_from_value(v: Value, prefix: &str) -> Result<JobSpec, JobFileError> {
    serde_path_to_error::deserialize::<_, JobSpec>(v).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." { prefix.trim_end_matches('.').to_owned() } else { format!("{prefix}{path}") };
        JobFileError::Field { field: if field.is_empty() { "(document)".into() } else { field }, reason: e.into_inner().to_string() }
    })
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
            if let Some(k) = map.keys().find(|k| *k != "description") {
                return Err(JobFileError::Field {
                    field: k.clone(),
                    reason: "unknown field of a case file (expected `job`, `expect`, `seeds`, `description`)".into(),
                });
            }
            Ok(JobDocument { job: job_from_value(job, "job.")?, expect, prefix: "job.", seeds })
        }
        other => Ok(JobDocument { job: job_from_value(other, "")?, expect: None, prefix: "", seeds: None }),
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
