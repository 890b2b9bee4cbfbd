//! What a job is, as the service stores and serves it: its kind, its state and its baseline
//! choice. Each is an enum whose serde names are the strings of the database columns and of
//! the API (`"succeeded"`, `"specimen_baseline"`, ...): one spelling, written once.

use serde::{Deserialize, Serialize};

/// What a job does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    /// One test: run the job spec on its bench, get its baseline, analyse.
    Simulation,
    /// A regression run: cases of the fault catalog, each judged against its expectation.
    Regression,
    /// A randomized detection study: drawn cases, scored into rates with their intervals.
    Study,
}

/// Where a job is in its life: `queued -> running -> succeeded | failed | cancelled`; a job
/// found `running` after a crash is `interrupted`, then re-queued once or failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobState {
    /// Waiting for a bench slot.
    Queued,
    /// On a bench.
    Running,
    /// Finished: its run and verdict are stored.
    Succeeded,
    /// Stopped by an error (the reason in the job's `error`).
    Failed,
    /// Stopped on request (a running job keeps what it recorded).
    Cancelled,
    /// Stopped by the server, not by the job: found running after a crash, or still running
    /// when a graceful shutdown's grace ran out. It waits for a slot like a queued job and
    /// resumes from the start (`interruptions` counts them); interrupted a second time after a
    /// restart, it fails (end reason `interrupted`).
    Interrupted,
}

impl JobState {
    /// Every state, in the order of a job's life.
    pub const ALL: [JobState; 6] =
        [JobState::Queued, JobState::Running, JobState::Succeeded, JobState::Failed, JobState::Cancelled, JobState::Interrupted];

    /// Whether the state is final (nothing happens to the job any more).
    pub fn is_terminal(self) -> bool {
        matches!(self, JobState::Succeeded | JobState::Failed | JobState::Cancelled)
    }

    /// The name stored and served (`"succeeded"`): serde's.
    pub fn name(self) -> String {
        variant_name(&self)
    }
}

impl std::fmt::Display for JobState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// What a job's run is compared against: the `baseline` of `POST /api/jobs`, stored as the
/// job's `baseline_kind` (the `kind` here) and `baseline_run_id` columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BaselineChoice {
    /// The job's rigid twin (simulated benches only).
    #[default]
    RigidTwin,
    /// A stored run.
    Run {
        /// The run id.
        run_id: i64,
    },
    /// The specimen's marked baseline runs.
    SpecimenBaseline,
}

impl BaselineChoice {
    /// The `(baseline_kind, baseline_run_id)` columns: serde's tag and the run id.
    ///
    /// # Errors
    /// None in practice (a unit-tagged enum always serialises); an error rather than an empty
    /// column if it ever did not.
    pub fn columns(&self) -> Result<(String, Option<i64>), serde_json::Error> {
        let serde_json::Value::Object(map) = serde_json::to_value(self)? else {
            return Err(serde::ser::Error::custom("a baseline choice serialises as an object"));
        };
        let kind = map.get("kind").and_then(serde_json::Value::as_str).map(str::to_owned);
        let kind = kind.ok_or_else(|| <serde_json::Error as serde::ser::Error>::custom("a baseline choice without its kind"))?;
        Ok((kind, map.get("run_id").and_then(serde_json::Value::as_i64)))
    }

    /// The choice stored as `(baseline_kind, baseline_run_id)`.
    ///
    /// # Errors
    /// An unknown kind, or `run` without its run id.
    pub fn from_columns(kind: &str, run_id: Option<i64>) -> Result<Self, serde_json::Error> {
        let mut map = serde_json::Map::new();
        map.insert("kind".into(), kind.into());
        if kind == "run" {
            map.insert("run_id".into(), run_id.into());
        }
        serde_json::from_value(serde_json::Value::Object(map))
    }
}

/// Why a job ended, stored in its `end_reason` column and served with the job; the time in
/// the run when it ended is its `end_run_time_s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Ran to its end (`succeeded`).
    Completed,
    /// A cancel request (`cancelled`; a queued job has no run time).
    Cancel,
    /// An emergency stop (`POST /api/estop`): a simulation ends `cancelled`, a networked bench
    /// `failed`.
    Estop,
    /// An abort limit tripped (amplitude, tracking error, actuator range), on the service's
    /// side or the bench's.
    AbortLimit,
    /// The bench aborted the run on its own (a fault of its own; its abort limits count as
    /// `abort_limit`).
    BenchAbort,
    /// The bench link was lost (heartbeat timeout, closed connection, malformed frames).
    LinkLoss,
    /// Interrupted by server restarts twice and not re-queued.
    Interrupted,
    /// Any other error (simulation diverged, analysis refused the recordings, storage).
    Error,
}

impl EndReason {
    /// The reason of a failed run from the driver's message (`crate::link::host` words each
    /// failure in one of these forms).
    pub fn of_failure(message: &str) -> Self {
        let bench_abort = message.starts_with("aborted by the bench");
        // The bench's own limit trips carry their code: `(AbortTracking (21))`.
        if message.starts_with("aborted (service-side limit)") || (bench_abort && message.contains("(Abort")) {
            EndReason::AbortLimit
        } else if message.starts_with("emergency stop") {
            EndReason::Estop
        } else if bench_abort || message.starts_with("the bench reported done after") {
            EndReason::BenchAbort
        } else if message.starts_with("bench link lost") {
            EndReason::LinkLoss
        } else {
            EndReason::Error
        }
    }

    /// The name stored and served (`"abort_limit"`): serde's.
    pub fn name(self) -> String {
        variant_name(&self)
    }
}

/// The name serde gives a unit variant (its string form).
fn variant_name<T: Serialize>(v: &T) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        // Unit variants of a `rename_all` enum always serialise as strings.
        other => format!("{other:?}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The strings of databases and clients written before these enums existed.
    #[test]
    fn states_keep_their_stored_strings() {
        let old = ["queued", "running", "succeeded", "failed", "cancelled", "interrupted"];
        for (state, name) in JobState::ALL.into_iter().zip(old) {
            assert_eq!(state.name(), name);
            assert_eq!(serde_json::to_string(&state).unwrap(), format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<JobState>(&format!("\"{name}\"")).unwrap(), state);
        }
        let terminal: Vec<JobState> = JobState::ALL.into_iter().filter(|s| s.is_terminal()).collect();
        assert_eq!(terminal, [JobState::Succeeded, JobState::Failed, JobState::Cancelled]);
        assert!(serde_json::from_str::<JobState>("\"done\"").is_err());
    }

    #[test]
    fn end_reasons_from_the_link_messages() {
        let cases = [
            (
                "aborted (service-side limit): response amplitude 5.0012e-4 m over the limit 5e-4 m at t = 1.000 s; the bench ramped down",
                EndReason::AbortLimit,
            ),
            ("emergency stop at t = 0.120 s; the bench went safe", EndReason::Estop),
            ("aborted by the bench at t = 2.000 s (AbortTracking (21)): tracking error 2e-4 m", EndReason::AbortLimit),
            ("aborted by the bench at t = 2.000 s (Fault (30)): valve", EndReason::BenchAbort),
            ("the bench reported done after 10 of 20 samples", EndReason::BenchAbort),
            ("bench link lost at t = 3.000 s: no frame from the controller for 500 ms (heartbeat timeout)", EndReason::LinkLoss),
            ("simulation: diverged", EndReason::Error),
        ];
        for (msg, want) in cases {
            assert_eq!(EndReason::of_failure(msg), want, "{msg}");
        }
        assert_eq!(EndReason::AbortLimit.name(), "abort_limit");
        assert_eq!(EndReason::LinkLoss.name(), "link_loss");
    }

    #[test]
    fn kinds_keep_their_stored_strings() {
        for (kind, name) in [(JobKind::Simulation, "simulation"), (JobKind::Regression, "regression")] {
            assert_eq!(serde_json::to_value(kind).unwrap(), name);
            assert_eq!(serde_json::from_value::<JobKind>(name.into()).unwrap(), kind);
        }
    }

    #[test]
    fn baseline_choices_keep_their_stored_columns() {
        let cases = [
            (BaselineChoice::RigidTwin, ("rigid_twin", None)),
            (BaselineChoice::Run { run_id: 7 }, ("run", Some(7))),
            (BaselineChoice::SpecimenBaseline, ("specimen_baseline", None)),
        ];
        for (choice, (kind, run_id)) in cases {
            assert_eq!(choice.columns().unwrap(), (kind.to_owned(), run_id));
            assert_eq!(BaselineChoice::from_columns(kind, run_id).unwrap(), choice);
        }
        // A row of an old database: a run id left on a kind that has none is ignored.
        assert_eq!(BaselineChoice::from_columns("rigid_twin", Some(3)).unwrap(), BaselineChoice::RigidTwin);
        assert!(BaselineChoice::from_columns("run", None).is_err());
        assert!(BaselineChoice::from_columns("twin", None).is_err());
        // The API's request form.
        let body: BaselineChoice = serde_json::from_str(r#"{"kind": "run", "run_id": 4}"#).unwrap();
        assert_eq!(body, BaselineChoice::Run { run_id: 4 });
        assert!(serde_json::from_str::<BaselineChoice>(r#"{"kind": "run", "run_id": 4, "seed": 4}"#).is_err());
    }
}
