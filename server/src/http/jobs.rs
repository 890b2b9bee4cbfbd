//! `/api/jobs`: create, list (filter, paginate), get, cancel, and SSE events.

use std::convert::Infallible;
use std::time::Duration;

use axum::Router;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, body::Bytes};
use hexbench_sim::SimError;
use serde::{Deserialize, Serialize};
use tokio_stream::wrappers::ReceiverStream;

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, from_value, json_body, only_params, page, parse_id, query_map};
use crate::job::{BaselineChoice, JobKind, JobState};
use crate::jobfile::{JobFileError, job_from_value};
use crate::scheduler::{CancelOutcome, JobEvent};
use crate::store::{self, JobFilter, JobRow, NewJob};

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/jobs", post(create).get(list))
        .route("/api/jobs/{id}", get(get_job).patch(patch_job))
        .route("/api/jobs/{id}/cancel", post(cancel))
        .route("/api/jobs/{id}/events", get(events))
}

/// The body of `POST /api/jobs`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateJob {
    /// The job spec (the simulator's JSON job format, version 1).
    #[schema(value_type = Object)]
    pub job: serde_json::Value,
    /// The specimen under test.
    #[serde(default)]
    pub specimen_id: Option<i64>,
    /// The bench (default: the simulated pneumatic bench).
    #[serde(default)]
    pub bench_id: Option<i64>,
    /// The baseline (default: `{"kind": "rigid_twin"}`).
    #[serde(default)]
    pub baseline: Option<BaselineChoice>,
    /// Higher first; FIFO within a priority (default 0, within -100..=100).
    #[serde(default)]
    pub priority: Option<i64>,
    /// A name for the job, shown in the job list and kept with it (1..=100 characters, not
    /// blank; default: none).
    #[serde(default)]
    pub name: Option<String>,
    /// Free-text notes on the job, kept with it and shown on its run page and report
    /// (1..=4000 characters, not blank; default: none).
    #[serde(default)]
    pub notes: Option<String>,
    /// Who runs the job, printed on its report (1..=100 characters, not blank; default: not
    /// recorded).
    #[serde(default)]
    pub operator: Option<String>,
}

/// The body of `PATCH /api/jobs/{id}`: the labels to set; a field that is `null` clears it, a
/// field left out keeps it.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PatchJob {
    /// A new name (1..=100 characters), or `null` to clear it.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<String>)]
    pub name: Option<Option<String>>,
    /// New notes (1..=4000 characters), or `null` to clear them.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<String>)]
    pub notes: Option<Option<String>>,
    /// A new operator (1..=100 characters), or `null` to clear it.
    #[serde(default, deserialize_with = "present")]
    #[schema(value_type = Option<String>)]
    pub operator: Option<Option<String>>,
}

/// A field that is present (`Some`), possibly `null` (`Some(None)`); absent stays `None`.
fn present<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Option<String>>, D::Error> {
    Ok(Some(Option::<String>::deserialize(d)?))
}

/// The most characters a job's name may have.
pub const JOB_NAME_MAX_CHARS: usize = 100;
/// The most characters a job's notes may have.
pub const JOB_NOTES_MAX_CHARS: usize = 4000;
/// The most characters a job's operator may have.
pub const JOB_OPERATOR_MAX_CHARS: usize = 100;

/// A job's text label `field`, trimmed: 1..=`max` characters (Unicode scalar values, as JSON
/// Schema's `maxLength` counts them), not blank.
fn check_text(field: &str, max: usize, text: Option<String>) -> ApiResult<Option<String>> {
    let Some(n) = text else { return Ok(None) };
    let n = n.trim();
    if n.is_empty() || n.chars().count() > max {
        return Err(ApiError::invalid(field, format!("must have 1..={max} characters, not all blank (leave it out for none)")));
    }
    Ok(Some(n.to_owned()))
}

fn job_error(e: JobFileError) -> ApiError {
    match e {
        JobFileError::Syntax { .. } | JobFileError::Field { .. } => ApiError::BadRequest { field: e.field(), message: e.to_string() },
        JobFileError::Invalid(SimError::Invalid { field, reason }) => ApiError::invalid(format!("job.{field}"), reason),
        JobFileError::Invalid(e @ SimError::LimitViolation { .. }) => {
            ApiError::invalid("job.excitation", format!("the profile leaves the bench's limits: {e}"))
        }
        JobFileError::Invalid(e) => ApiError::Invalid { field: Some("job".into()), message: e.to_string() },
    }
}

/// Submit a job: validated (including IK over the whole trajectory) before it is queued.
#[utoipa::path(post, path = "/api/jobs", tag = "jobs", request_body = CreateJob,
    responses((status = 201, body = JobRow), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
              (status = 413, body = ErrorBody), (status = 422, body = ErrorBody), (status = 429, body = ErrorBody),
              (status = 503, body = ErrorBody)))]
async fn create(State(s): State<AppState>, body: Result<Bytes, BytesRejection>) -> ApiResult<Response> {
    // A full queue (or a shutdown) refuses before the costly validation of the trajectory.
    if let Some(refused) = s.sched.refuses() {
        return Err(refused.into());
    }
    let v = json_body(body)?;
    if !v.is_object() {
        return Err(ApiError::bad(
            "(body)",
            "expected a JSON object {job, specimen_id, bench_id, baseline, priority, name, notes, operator}",
        ));
    }
    let req: CreateJob = from_value(v, "")?;
    let name = check_text("name", JOB_NAME_MAX_CHARS, req.name)?;
    let notes = check_text("notes", JOB_NOTES_MAX_CHARS, req.notes)?;
    let operator = check_text("operator", JOB_OPERATOR_MAX_CHARS, req.operator)?;
    let spec = job_from_value(req.job, "job.").map_err(job_error)?;
    let priority = super::priority_of(req.priority)?;
    if let Some(id) = req.specimen_id
        && store::specimen(&s.pool, id).await?.is_none()
    {
        return Err(ApiError::invalid("specimen_id", format!("no specimen {id}")));
    }
    let bench_id = req.bench_id.unwrap_or(s.bench_id);
    let Some(bench) = store::bench(&s.pool, bench_id).await? else {
        return Err(ApiError::invalid("bench_id", format!("no bench {bench_id}")));
    };
    if bench.driver == "network" && bench.model != spec.bench.model() {
        return Err(ApiError::invalid(
            "bench_id",
            format!("bench {bench_id} is a {} bench; the job is for {}", bench.model, spec.bench.model()),
        ));
    }
    let baseline = req.baseline.unwrap_or_default();
    match baseline {
        BaselineChoice::RigidTwin => {}
        BaselineChoice::Run { run_id } => {
            let run = store::run(&s.pool, run_id).await?.ok_or_else(|| ApiError::invalid("baseline.run_id", format!("no run {run_id}")))?;
            if !run.completed {
                return Err(ApiError::invalid("baseline.run_id", format!("run {run_id} is incomplete (cancelled)")));
            }
        }
        BaselineChoice::SpecimenBaseline => {
            let Some(sid) = req.specimen_id else {
                return Err(ApiError::invalid("specimen_id", "a specimen_baseline needs a specimen_id"));
            };
            if store::baselines(&s.pool, sid).await?.is_empty() {
                return Err(ApiError::invalid("baseline", format!("specimen {sid} has no baseline runs")));
            }
        }
    }
    // Validation checks the whole trajectory by IK: CPU work, off the async threads.
    let valid = tokio::task::spawn_blocking(move || spec.validate())
        .await
        .map_err(|e| ApiError::Internal(e.into()))?
        .map_err(|e| job_error(JobFileError::Invalid(e)))?;
    let spec_json = serde_json::to_string(valid.spec()).map_err(|e| ApiError::Internal(e.into()))?;
    let new = NewJob {
        kind: JobKind::Simulation,
        regression_cases: None,
        spec_json,
        priority,
        specimen_id: req.specimen_id,
        bench_id,
        baseline,
        name,
        notes,
        operator,
        study: None,
    };
    let row = s.sched.submit(new, Some(valid)).await?;
    let loc = format!("/api/jobs/{}", row.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(row)).into_response())
}

/// A page of jobs.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct JobPage {
    /// The jobs, newest first.
    pub items: Vec<JobRow>,
    /// Jobs matching the filter.
    pub total: i64,
    /// Page size.
    pub limit: i64,
    /// Offset of the page.
    pub offset: i64,
}

/// List jobs, newest first, filtered by state, specimen and verdict. A regression's case jobs
/// are listed with `parent_job_id`, not among the jobs of their own.
#[utoipa::path(get, path = "/api/jobs", tag = "jobs",
    params(("state" = Option<String>, Query, description = "queued|running|succeeded|failed|cancelled|interrupted"),
           ("specimen_id" = Option<i64>, Query), ("verdict" = Option<String>, Query, description = "pass|loose_part"),
           ("q" = Option<String>, Query, description = "only jobs whose name, notes or operator contain this text (1..=100 characters, case-insensitive for ASCII)"),
           ("parent_job_id" = Option<i64>, Query, description = "only the case jobs of this regression's job; without it, only jobs of their own (a regression's case jobs are left out)"),
           ("limit" = Option<i64>, Query, description = "1..=500, default 50"), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = JobPage), (status = 400, body = ErrorBody)))]
async fn list(State(s): State<AppState>, q: QueryMap) -> ApiResult<Json<JobPage>> {
    let q = query_map(q)?;
    only_params(&q, &["state", "specimen_id", "verdict", "q", "parent_job_id", "limit", "offset"])?;
    let text = match q.get("q") {
        Some(t) if t.is_empty() || t.chars().count() > 100 => return Err(ApiError::bad("q", "must have 1..=100 characters")),
        other => other.cloned(),
    };
    let (limit, offset) = page(&q)?;
    let state = match q.get("state") {
        None => None,
        Some(st) => Some(serde_json::from_value::<JobState>(st.as_str().into()).map_err(|_| {
            let names: Vec<String> = JobState::ALL.iter().map(|s| s.name()).collect();
            ApiError::bad("state", format!("must be one of {}", names.join(", ")))
        })?),
    };
    let verdict = match q.get("verdict") {
        Some(v) if v != "pass" && v != "loose_part" => return Err(ApiError::bad("verdict", "must be pass or loose_part")),
        other => other.cloned(),
    };
    let specimen_id = match q.get("specimen_id") {
        Some(v) => Some(v.parse::<i64>().map_err(|_| ApiError::bad("specimen_id", "must be an integer"))?),
        None => None,
    };
    let parent_job_id = match q.get("parent_job_id") {
        Some(v) => Some(v.parse::<i64>().map_err(|_| ApiError::bad("parent_job_id", "must be an integer"))?),
        None => None,
    };
    let filter = JobFilter { state, specimen_id, verdict, text, parent_job_id };
    let (mut items, total) = store::jobs(&s.pool, &filter, limit, offset).await?;
    for j in &mut items {
        live(&s, j);
    }
    Ok(Json(JobPage { items, total, limit, offset }))
}

fn live(s: &AppState, j: &mut JobRow) {
    if j.state == JobState::Running
        && let Some((p, eta)) = s.sched.live_progress(j.id)
    {
        j.progress = p;
        j.eta_s = eta;
    }
}

/// A job, with live progress and ETA while running.
#[utoipa::path(get, path = "/api/jobs/{id}", tag = "jobs", params(("id" = i64, Path)),
    responses((status = 200, body = JobRow), (status = 404, body = ErrorBody)))]
async fn get_job(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<JobRow>> {
    let id = parse_id(&id, "job")?;
    let mut j = store::job(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "job" })?;
    live(&s, &mut j);
    Ok(Json(j))
}

/// Set a job's name, notes or operator, at any state (a finished job's notes are what an
/// engineer adds after looking at its run). A field that is `null` clears it; one left out is
/// kept.
#[utoipa::path(patch, path = "/api/jobs/{id}", tag = "jobs", params(("id" = i64, Path)), request_body = PatchJob,
    responses((status = 200, body = JobRow), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
              (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
async fn patch_job(State(s): State<AppState>, Path(id): Path<String>, body: Result<Bytes, BytesRejection>) -> ApiResult<Json<JobRow>> {
    let id = parse_id(&id, "job")?;
    let v = json_body(body)?;
    if !v.is_object() {
        return Err(ApiError::bad("(body)", "expected a JSON object of the fields to change {name, notes, operator}"));
    }
    let req: PatchJob = from_value(v, "")?;
    let check = |field: &str, max: usize, v: Option<Option<String>>| -> ApiResult<Option<Option<String>>> {
        v.map(|x| check_text(field, max, x)).transpose()
    };
    let name = check("name", JOB_NAME_MAX_CHARS, req.name)?;
    let notes = check("notes", JOB_NOTES_MAX_CHARS, req.notes)?;
    let operator = check("operator", JOB_OPERATOR_MAX_CHARS, req.operator)?;
    if !store::update_labels(&s.pool, id, name, notes, operator).await? {
        return Err(ApiError::NotFound { what: "job" });
    }
    let mut j = store::job(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "job" })?;
    live(&s, &mut j);
    Ok(Json(j))
}

/// Cancel a job: a queued job is cancelled at once (200); a running one stops within one
/// control cycle (running on another instance sharing the PostgreSQL store: within 500 ms),
/// keeps what it recorded (an incomplete run) and ends `cancelled` (202).
/// A finished job: 409.
#[utoipa::path(post, path = "/api/jobs/{id}/cancel", tag = "jobs", params(("id" = i64, Path)),
    responses((status = 200, body = JobRow), (status = 202, body = JobRow), (status = 404, body = ErrorBody), (status = 409, body = ErrorBody)))]
async fn cancel(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    let id = parse_id(&id, "job")?;
    let status = match s.sched.cancel(id).await? {
        CancelOutcome::Cancelled => StatusCode::OK,
        CancelOutcome::Stopping => StatusCode::ACCEPTED,
        CancelOutcome::NotFound => return Err(ApiError::NotFound { what: "job" }),
        CancelOutcome::Final(state) => {
            return Err(ApiError::Conflict {
                field: Some("state".into()),
                message: format!("job {id} is {state}: it cannot be cancelled"),
            });
        }
    };
    let mut j = store::job(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "job" })?;
    live(&s, &mut j);
    Ok((status, Json(j)).into_response())
}

fn event_of(e: &JobEvent) -> Event {
    Event::default().event(e.kind).data(serde_json::to_string(e).unwrap_or_default())
}

/// Server-sent events of a job: a `state` event with the current state first, then
/// `progress` and `state` events; the stream ends after the final state.
#[utoipa::path(get, path = "/api/jobs/{id}/events", tag = "jobs", params(("id" = i64, Path)),
    responses((status = 200, description = "text/event-stream of JobEvent", body = JobEvent), (status = 404, body = ErrorBody)))]
async fn events(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    let id = parse_id(&id, "job")?;
    let mut rx = s.sched.subscribe();
    let j = store::job(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "job" })?;
    let (tx, out) = tokio::sync::mpsc::channel::<Result<Event, Infallible>>(64);
    let pool = s.pool.clone();
    tokio::spawn(async move {
        if tx.send(Ok(event_of(&JobEvent::state_of(&j)))).await.is_err() || j.state.is_terminal() {
            return;
        }
        loop {
            // A quiet stream reads the job back every 5 s: an event lost on its way from
            // another instance (scheduler::relay) cannot leave the stream open after the end.
            let Ok(next) = tokio::time::timeout(Duration::from_secs(5), rx.recv()).await else {
                match store::job(&pool, id).await {
                    Ok(Some(j)) if j.state.is_terminal() => {
                        let _ = tx.send(Ok(event_of(&JobEvent::state_of(&j)))).await;
                        return;
                    }
                    Ok(None) => return,
                    _ => continue,
                }
            };
            match next {
                Ok(e) if e.job_id == id => {
                    let end = e.kind == "state" && e.state.is_terminal();
                    if tx.send(Ok(event_of(&e))).await.is_err() || end {
                        return;
                    }
                }
                Ok(_) => {}
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {
                    // Missed events: resynchronise from the database.
                    if let Ok(Some(j)) = store::job(&pool, id).await
                        && j.state.is_terminal()
                    {
                        let _ = tx.send(Ok(event_of(&JobEvent::state_of(&j)))).await;
                        return;
                    }
                }
                Err(_) => return,
            }
        }
    });
    Ok(Sse::new(ReceiverStream::new(out)).keep_alive(KeepAlive::new().interval(Duration::from_secs(10))).into_response())
}
