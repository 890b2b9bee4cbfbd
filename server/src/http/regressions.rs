//! `/api/catalog` and `/api/regressions`: the fault catalog, regression runs as jobs, their
//! results per case and each case's history across software versions.

use axum::Router;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, body::Bytes};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, from_value, json_body, only_params, page, parse_id, query_map};
use crate::catalog::CatalogCase;
use crate::job::{BaselineChoice, JobKind, JobState};
use crate::store::NewJob;
use crate::store::regressions::{self, CaseHistoryItem, CaseRow, RegressionRow};

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/catalog", get(catalog))
        .route("/api/regressions", get(list).post(create))
        .route("/api/regressions/{id}", get(get_one))
        .route("/api/regressions/cases/{case}/history", get(history))
}

/// The catalog.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct CatalogList {
    /// The cases, by name.
    pub items: Vec<CatalogCase>,
}

/// The fault catalog the service runs: embedded at build time, or `catalog_dir` read at start.
#[utoipa::path(get, path = "/api/catalog", tag = "regressions", responses((status = 200, body = CatalogList)))]
async fn catalog(State(s): State<AppState>) -> Json<CatalogList> {
    Json(CatalogList { items: s.catalog.cases.clone() })
}

/// The body of `POST /api/regressions`: `{"cases": "all"}` runs the whole catalog, `{"cases":
/// [names]}` those cases.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateRegression {
    /// `"all"` (every case of the catalog), or case names of the catalog, run in this order.
    #[schema(value_type = Object)]
    pub cases: CaseChoice,
    /// Higher first; FIFO within a priority (default 0, within -100..=100).
    #[serde(default)]
    pub priority: Option<i64>,
}

/// Which cases a regression runs.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum CaseChoice {
    /// `"all"`.
    All(String),
    /// Case names.
    Names(Vec<String>),
}

/// A submitted regression.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Created {
    /// The regression.
    pub id: i64,
    /// Its job (kind `regression`), in `/api/jobs`.
    pub job_id: i64,
}

/// Submit a regression run: a job of kind `regression`, which fans out into one case job per
/// case (kind `regression`, `parent_job_id` the regression's job), queued and scheduled like
/// every job: any worker with a simulator slot takes them. The queue must have room for every
/// case job (429 when it has not now; 422 when it never could).
#[utoipa::path(post, path = "/api/regressions", tag = "regressions", request_body = CreateRegression,
    responses((status = 201, body = Created), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
              (status = 422, body = ErrorBody), (status = 429, body = ErrorBody), (status = 503, body = ErrorBody)))]
async fn create(State(s): State<AppState>, body: Result<Bytes, BytesRejection>) -> ApiResult<Response> {
    if let Some(refused) = s.sched.refuses() {
        return Err(refused.into());
    }
    let v = json_body(body)?;
    if !v.is_object() {
        return Err(ApiError::bad("(body)", "expected a JSON object {cases, priority}"));
    }
    let req: CreateRegression = from_value(v, "").map_err(|e| match e {
        ApiError::BadRequest { field: Some(f), .. } if f == "cases" => ApiError::bad("cases", "must be \"all\" or a list of case names"),
        e => e,
    })?;
    let priority = super::priority_of(req.priority)?;
    if s.catalog.cases.is_empty() {
        return Err(ApiError::invalid("cases", "the catalog is empty"));
    }
    let chosen: Vec<&CatalogCase> = match &req.cases {
        CaseChoice::All(all) if all == "all" => s.catalog.cases.iter().collect(),
        CaseChoice::All(_) => return Err(ApiError::bad("cases", "must be \"all\" or a list of case names")),
        CaseChoice::Names(names) if names.is_empty() => return Err(ApiError::invalid("cases", "name at least one case, or \"all\"")),
        CaseChoice::Names(names) => {
            let mut v = Vec::with_capacity(names.len());
            for (i, n) in names.iter().enumerate() {
                let c =
                    s.catalog.get(n).ok_or_else(|| ApiError::invalid(format!("cases[{i}]"), format!("no case `{n}` in the catalog")))?;
                if names[..i].contains(n) {
                    return Err(ApiError::invalid(format!("cases[{i}]"), format!("`{n}` is listed twice")));
                }
                v.push(c);
            }
            v
        }
    };
    super::fits_queue(&s, chosen.len(), "cases", "case", "run fewer cases at a time")?;
    let names: Vec<&str> = chosen.iter().map(|c| c.name.as_str()).collect();
    let snapshot: Vec<serde_json::Value> = chosen.iter().map(|c| serde_json::json!({"name": c.name, "text": c.text})).collect();
    let new = NewJob {
        kind: JobKind::Regression,
        regression_cases: Some((chosen.len(), serde_json::Value::Array(snapshot).to_string())),
        spec_json: serde_json::json!({ "cases": names }).to_string(),
        priority,
        specimen_id: None,
        bench_id: s.bench_id,
        baseline: BaselineChoice::RigidTwin,
        name: None,
        notes: None,
        operator: None,
        study: None,
    };
    let job = s.sched.submit(new, None).await?;
    let reg =
        regressions::regression_of_job(&s.pool, job.id).await?.ok_or_else(|| anyhow::anyhow!("regression of job {} missing", job.id))?;
    let loc = format!("/api/regressions/{}", reg.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(Created { id: reg.id, job_id: job.id })).into_response())
}

/// A regression run and its figures.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RegressionSummary {
    /// Id.
    pub id: i64,
    /// Its job.
    pub job_id: i64,
    /// The job's state (`queued`, `running`, `succeeded`, `cancelled`, ...).
    pub state: JobState,
    /// Software version that ran it (crate version + git commit).
    pub software_version: String,
    /// Submission time, ms since the epoch.
    pub created_at_ms: i64,
    /// Cases in the run.
    pub cases_total: i64,
    /// Cases stored so far that passed.
    pub cases_passed: i64,
    /// Cases stored so far.
    pub cases_done: i64,
    /// Cases expecting a loose part that got one, over those cases (`null`: none yet).
    pub detection_rate: Option<f64>,
    /// Cases expecting a pass that got a loose part, over those cases (`null`: none yet).
    pub false_alarm_rate: Option<f64>,
    /// Median relative frequency error of the expected findings (0.01 = 1 %; `null`: none).
    pub median_freq_error: Option<f64>,
}

/// A regression run with its case results.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RegressionDetail {
    /// The run and its figures.
    #[serde(flatten)]
    pub summary: RegressionSummary,
    /// The stored case results, in run order.
    pub cases: Vec<CaseRow>,
}

fn summarise(r: RegressionRow, cases: &[CaseRow]) -> RegressionSummary {
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    let count = |want: &str, found: Option<&str>| {
        cases
            .iter()
            .filter(|c| c.expected_verdict.as_deref() == Some(want) && c.found_verdict.is_some())
            .filter(|c| found.is_none() || c.found_verdict.as_deref() == found)
            .count()
    };
    let loose = count("loose_part", None);
    let detected = count("loose_part", Some("loose_part"));
    let passes = count("pass", None);
    let alarms = count("pass", Some("loose_part"));
    let mut errors: Vec<f64> = cases.iter().flat_map(|c| c.freq_errors.iter().copied()).collect();
    errors.sort_by(f64::total_cmp);
    RegressionSummary {
        id: r.id,
        job_id: r.job_id,
        state: r.state,
        software_version: r.software_version,
        created_at_ms: r.created_at_ms,
        cases_total: r.cases_total,
        cases_passed: cases.iter().filter(|c| c.pass).count() as i64,
        cases_done: cases.len() as i64,
        detection_rate: ratio(detected, loose),
        false_alarm_rate: ratio(alarms, passes),
        median_freq_error: errors.get(errors.len() / 2).copied(),
    }
}

/// The regressions.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RegressionList {
    /// Newest first.
    pub items: Vec<RegressionSummary>,
}

/// Regression runs, newest first, with their figures.
#[utoipa::path(get, path = "/api/regressions", tag = "regressions",
    params(("limit" = Option<i64>, Query, description = "1..=500, default 50"), ("offset" = Option<i64>, Query)),
    responses((status = 200, body = RegressionList), (status = 400, body = ErrorBody)))]
async fn list(State(s): State<AppState>, q: QueryMap) -> ApiResult<Json<RegressionList>> {
    let q = query_map(q)?;
    only_params(&q, &["limit", "offset"])?;
    let (limit, offset) = page(&q)?;
    let mut items = Vec::new();
    for r in regressions::regressions(&s.pool, limit, offset).await? {
        let cases: Vec<CaseRow> = regressions::cases(&s.pool, r.id).await?.into_iter().map(|(_, c)| c).collect();
        items.push(summarise(r, &cases));
    }
    Ok(Json(RegressionList { items }))
}

/// A regression run with every stored case result.
#[utoipa::path(get, path = "/api/regressions/{id}", tag = "regressions", params(("id" = i64, Path)),
    responses((status = 200, body = RegressionDetail), (status = 404, body = ErrorBody)))]
async fn get_one(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<RegressionDetail>> {
    let id = parse_id(&id, "regression")?;
    let r = regressions::regression(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "regression" })?;
    let cases: Vec<CaseRow> = regressions::cases(&s.pool, r.id).await?.into_iter().map(|(_, c)| c).collect();
    Ok(Json(RegressionDetail { summary: summarise(r, &cases), cases }))
}

/// A case's history.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct CaseHistory {
    /// Newest first.
    pub items: Vec<CaseHistoryItem>,
}

/// One case's results across regression runs and software versions, newest first.
#[utoipa::path(get, path = "/api/regressions/cases/{case}/history", tag = "regressions",
    params(("case" = String, Path), ("limit" = Option<i64>, Query, description = "1..=500, default 50")),
    responses((status = 200, body = CaseHistory), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn history(State(s): State<AppState>, Path(case): Path<String>, q: QueryMap) -> ApiResult<Json<CaseHistory>> {
    let q = query_map(q)?;
    only_params(&q, &["limit"])?;
    let (limit, _) = page(&q)?;
    let items = regressions::case_history(&s.pool, &case, limit).await?;
    if items.is_empty() && s.catalog.get(&case).is_none() {
        return Err(ApiError::NotFound { what: "case" });
    }
    Ok(Json(CaseHistory { items }))
}
