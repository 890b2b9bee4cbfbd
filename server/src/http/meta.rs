//! `/healthz`, `/metrics`, `/api/openapi.json` and `/api/docs`.

use axum::Json;
use axum::Router;

use axum::extract::State;
use axum::http::header;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use serde::Serialize;

use super::{ApiError, ApiResult, AppState, QueryMap, query_map};
use crate::store;

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/api/openapi.json", get(openapi))
        .route("/api/docs", get(docs))
}

/// The OpenAPI document of the service.
#[derive(Debug, utoipa::OpenApi)]
#[openapi(
    info(title = "hexbench", description = "Vibration test-bench fault detection: jobs, runs, findings."),
    paths(
        healthz,
        super::jobs::create,
        super::jobs::list,
        super::jobs::get_job,
        super::jobs::patch_job,
        super::jobs::cancel,
        super::jobs::events,
        super::dash::events,
        super::runs::summary,
        super::runs::signals,
        super::runs::spectra,
        super::runs::findings,
        super::runs::compare,
        super::runs::export,
        super::runs::report,
        super::runs::confirmations,
        super::runs::confirmation_signals,
        super::dash::envelope,
        super::dash::spectrogram,
        super::specimens::create,
        super::specimens::list,
        super::specimens::get_one,
        super::specimens::list_baselines,
        super::specimens::add_baseline,
        super::specimens::remove_baseline,
        super::specimens::drift,
        super::specimens::benches,
        super::specimens::bench,
        super::link::create_bench,
        super::link::estop,
        super::link::estop_bench,
        super::regressions::catalog,
        super::regressions::create,
        super::regressions::list,
        super::regressions::get_one,
        super::regressions::history,
        super::studies::create,
        super::studies::list,
        super::studies::get_one,
        super::signatures::create,
        super::signatures::list,
        super::signatures::get_one,
        super::signatures::put,
        super::signatures::patch,
        super::signatures::delete,
    ),
    components(schemas(super::ErrorBody, crate::scheduler::JobEvent))
)]
pub struct ApiDoc;

/// Health.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Health {
    /// `ok`, or `draining` during a graceful shutdown (no job is taken; running ones finish).
    pub status: &'static str,
    /// Software version.
    pub version: &'static str,
    /// Seconds since start.
    pub uptime_s: f64,
    /// Jobs waiting.
    pub queued: usize,
    /// Jobs running.
    pub running: usize,
    /// `PRAGMA integrity_check` result, with `?integrity=1` (on PostgreSQL `ok` once every table
    /// reads through).
    pub integrity_check: Option<String>,
}

/// Liveness and database check (`?integrity=1` also runs `PRAGMA integrity_check`).
#[utoipa::path(get, path = "/healthz", tag = "meta", params(("integrity" = Option<u8>, Query)), responses((status = 200, body = Health)))]
async fn healthz(State(s): State<AppState>, q: QueryMap) -> ApiResult<Json<Health>> {
    sqlx::query("SELECT 1").execute(&s.pool).await?;
    let q = query_map(q)?;
    super::only_params(&q, &["integrity"])?;
    let deep = match q.get("integrity").map(String::as_str) {
        None | Some("0") => false,
        Some("1") => true,
        Some(_) => return Err(ApiError::bad("integrity", "must be 0 or 1")),
    };
    let integrity_check = if deep && crate::store::is_postgres(&s.pool) {
        // PostgreSQL checks its pages itself (checksums, WAL): every table is read through.
        for table in crate::store::TABLES {
            sqlx::query(sqlx::AssertSqlSafe(format!("SELECT count(*) FROM {table}"))).fetch_one(&s.pool).await?;
        }
        Some("ok".to_owned())
    } else if deep {
        let rows = sqlx::query("PRAGMA integrity_check").fetch_all(&s.pool).await?;
        let parts: Vec<String> = rows.iter().filter_map(|r| sqlx::Row::try_get::<String, _>(r, 0).ok()).collect();
        Some(parts.join("; "))
    } else {
        None
    };
    Ok(Json(Health {
        status: if s.sched.is_draining() { "draining" } else { "ok" },
        version: crate::SOFTWARE_VERSION,
        uptime_s: s.started.elapsed().as_secs_f64(),
        queued: s.sched.queue_len(),
        running: s.sched.running(),
        integrity_check,
    }))
}

async fn metrics(State(s): State<AppState>) -> ApiResult<Response> {
    let (slots_busy, slots) = s.sched.slots();
    let (runs_stored, store_bytes) = store::store_size(&s.pool).await?;
    let now = crate::metrics::Snapshot {
        queue_depth: s.sched.queue_len(),
        queue_capacity: s.sched.capacity(),
        jobs_running: s.sched.running(),
        slots_busy,
        slots,
        jobs: store::job_counts(&s.pool).await?,
        runs_stored,
        store_bytes,
    };
    let out = s.sched.metrics().encode(&now).map_err(|e| ApiError::Internal(e.into()))?;
    Ok(([(header::CONTENT_TYPE, crate::metrics::CONTENT_TYPE)], out).into_response())
}

/// The document, built once (about 15 ms: the bench parameters' ranges are probed from the
/// benches) and served from memory after.
async fn openapi() -> Json<serde_json::Value> {
    static DOC: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    Json(DOC.get_or_init(super::openapi::document).clone())
}

async fn docs() -> Html<&'static str> {
    Html(include_str!("docs.html"))
}
