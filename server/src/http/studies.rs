//! `/api/studies`: randomized detection studies as jobs. A study fans out into one draw job per
//! draw, which any worker with a simulator slot takes; its report (rates with their intervals,
//! strata, POD) is computed from the draws stored so far, so it fills in while the study runs.

use axum::Router;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, body::Bytes};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, from_value, json_body, only_params, page, parse_id, query_map};
use crate::job::{BaselineChoice, JobKind, JobState};
use crate::store::jobs::NewStudy;
use crate::store::studies::{self, StudyRow};
use crate::store::{self, NewJob};
use crate::study::{self, DrawResult, StudySpec};

pub(crate) fn router() -> Router<AppState> {
    Router::new().route("/api/studies", get(list).post(create)).route("/api/studies/{id}", get(get_one))
}

/// Most draws one study may have.
pub const MAX_DRAWS: usize = 10_000;

/// Largest seed (2^53 - 1: every seed reads back exactly in JSON clients that hold numbers as
/// doubles).
pub const MAX_SEED: u64 = (1 << 53) - 1;

/// The body of `POST /api/studies`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateStudy {
    /// Draws (1..=10000; each is a job of its own, so at most the queue's capacity).
    pub draws: usize,
    /// The seed (default 1): the same spec and seed draw the same cases as `hexbench study`.
    #[serde(default)]
    pub seed: Option<u64>,
    /// The study spec's overrides, laid over the default (`hexbench study --print-spec`), as
    /// `hexbench study --spec` takes them (default: none).
    #[serde(default)]
    #[schema(value_type = Option<Object>)]
    pub spec: Option<serde_json::Value>,
    /// Higher first; FIFO within a priority (default 0, within -100..=100).
    #[serde(default)]
    pub priority: Option<i64>,
}

/// A submitted study.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Created {
    /// The study.
    pub id: i64,
    /// Its job (kind `study`), in `/api/jobs`.
    pub job_id: i64,
}

/// Submit a randomized detection study: a job of kind `study`, which fans out into one draw
/// job per draw (kind `study`, `parent_job_id` the study's job), queued and scheduled like every
/// job: any worker with a simulator slot takes them. The queue must have room for every draw
/// job (429 when it has not now; 422 when it never could).
#[utoipa::path(post, path = "/api/studies", tag = "studies", request_body = CreateStudy,
    responses((status = 201, body = Created), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
              (status = 422, body = ErrorBody), (status = 429, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn create(State(s): State<AppState>, body: Result<Bytes, BytesRejection>) -> ApiResult<Response> {
    if let Some(refused) = s.sched.refuses() {
        return Err(refused.into());
    }
    let v = json_body(body)?;
    if !v.is_object() {
        return Err(ApiError::bad("(body)", "expected a JSON object {draws, seed, spec, priority}"));
    }
    let req: CreateStudy = from_value(v, "")?;
    if !(1..=MAX_DRAWS).contains(&req.draws) {
        return Err(ApiError::invalid("draws", format!("must be within 1..={MAX_DRAWS}")));
    }
    super::fits_queue(&s, req.draws, "draws", "draw", "run a smaller study")?;
    let seed = req.seed.unwrap_or(1);
    if seed > MAX_SEED {
        return Err(ApiError::invalid("seed", format!("must be within 0..={MAX_SEED}")));
    }
    let priority = super::priority_of(req.priority)?;
    let over = req.spec.unwrap_or_else(|| serde_json::json!({}));
    // The spec check builds the pneumatic bench: off the async threads.
    let spec = tokio::task::spawn_blocking(move || StudySpec::from_overrides(&over.to_string()))
        .await
        .map_err(|e| ApiError::Internal(e.into()))?
        .map_err(|e| match e.split_once(": ") {
            Some((field, why)) => ApiError::invalid(field.to_owned(), why.to_owned()),
            None => ApiError::invalid("spec", e),
        })?;
    let spec_json = serde_json::to_string(&spec).map_err(|e| ApiError::Internal(e.into()))?;
    let new = NewJob {
        kind: JobKind::Study,
        regression_cases: None,
        spec_json: serde_json::json!({ "draws": req.draws, "seed": seed }).to_string(),
        priority,
        specimen_id: None,
        bench_id: s.bench_id,
        baseline: BaselineChoice::RigidTwin,
        name: None,
        notes: None,
        operator: None,
        study: Some(NewStudy { spec_json, seed, draws: req.draws }),
    };
    let job = s.sched.submit(new, None).await?;
    let st = studies::study_of_job(&s.pool, job.id).await?.ok_or_else(|| anyhow::anyhow!("study of job {} missing", job.id))?;
    let loc = format!("/api/studies/{}", st.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(Created { id: st.id, job_id: job.id })).into_response())
}

/// A study and how far it is.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct StudySummary {
    /// Id.
    pub id: i64,
    /// Its job.
    pub job_id: i64,
    /// The job's state (`queued`, `running`, `succeeded`, `cancelled`, ...).
    pub state: JobState,
    /// Draw jobs ended over all.
    pub progress: f64,
    /// Software version that ran it (crate version + git commit).
    pub software_version: String,
    /// Submission time, ms since the epoch.
    pub created_at_ms: i64,
    /// The seed.
    pub seed: u64,
    /// Draws in the study.
    pub draws_total: i64,
    /// Draws stored so far.
    pub draws_done: i64,
}

fn summary(r: &StudyRow, draws_done: i64) -> StudySummary {
    StudySummary {
        id: r.id,
        job_id: r.job_id,
        state: r.state,
        progress: r.progress,
        software_version: r.software_version.clone(),
        created_at_ms: r.created_at_ms,
        seed: r.seed,
        draws_total: r.draws_total,
        draws_done,
    }
}

/// The studies.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct StudyList {
    /// Newest first.
    pub items: Vec<StudySummary>,
}

/// Studies, newest first.
#[utoipa::path(get, path = "/api/studies", tag = "studies",
    params(("limit" = Option<i64>, Query, description = "1..=500, default 50"), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = StudyList), (status = 400, body = ErrorBody)))]
async fn list(State(s): State<AppState>, q: QueryMap) -> ApiResult<Json<StudyList>> {
    let q = query_map(q)?;
    only_params(&q, &["limit", "offset"])?;
    let (limit, offset) = page(&q)?;
    let mut items = Vec::new();
    for r in studies::studies(&s.pool, limit, offset).await? {
        let done = studies::draws_done(&s.pool, r.id).await?;
        items.push(summary(&r, done));
    }
    Ok(Json(StudyList { items }))
}

/// A study with its report.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct StudyDetail {
    /// The study and how far it is.
    #[serde(flatten)]
    pub summary: StudySummary,
    /// The study spec it runs, every default filled in.
    #[schema(value_type = Object)]
    pub spec: serde_json::Value,
    /// The report over the draws stored so far: the same document as `hexbench study --json`
    /// with this spec and seed once every draw is stored (its `wall_time_s` from the first
    /// draw's start to the last one's end, or to now).
    #[schema(value_type = Object)]
    pub report: serde_json::Value,
    /// The report as `hexbench study` prints it.
    pub table: String,
}

/// A study with the report of its stored draws (rates with their 95 % intervals, strata, POD,
/// every draw's result).
#[utoipa::path(get, path = "/api/studies/{id}", tag = "studies", params(("id" = i64, Path)),
    responses((status = 200, body = StudyDetail), (status = 404, body = ErrorBody)))]
async fn get_one(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<StudyDetail>> {
    let id = parse_id(&id, "study")?;
    let r = studies::study(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "study" })?;
    let spec: StudySpec = serde_json::from_str(&r.spec_json).map_err(|e| ApiError::Internal(e.into()))?;
    let rows = studies::draws(&s.pool, r.id).await?;
    let done = rows.len() as i64;
    let (mut results, mut refused, mut infeasible) = (Vec::new(), Vec::new(), 0);
    for d in rows {
        refused.extend(d.refused);
        match d.result_json {
            Some(text) => results.push(store::from_json::<DrawResult>("result_json", &text)?),
            None => infeasible += 1,
        }
    }
    let wall_time_s = match r.started_at_ms {
        Some(t0) => (r.finished_at_ms.unwrap_or_else(store::now_ms) - t0).max(0) as f64 / 1000.0,
        None => 0.0,
    };
    let report = study::report(&spec, r.seed, r.draws_total as usize, results, refused, infeasible, wall_time_s);
    let table = study::table(&report);
    Ok(Json(StudyDetail {
        summary: summary(&r, done),
        spec: serde_json::to_value(&spec).map_err(|e| ApiError::Internal(e.into()))?,
        report: serde_json::to_value(&report).map_err(|e| ApiError::Internal(e.into()))?,
        table,
    }))
}
