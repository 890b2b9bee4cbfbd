//! `/healthz`, `/metrics`, `/api/openapi.json` and `/api/docs`.

use std::sync::atomic::Ordering;

use axum::Json;
use axum::Router;

use axum::extract::State;
use axum::http::header;
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use serde::Serialize;
use utoipa::OpenApi;

use super::{ApiResult, AppState, QueryMap, query_map};
use crate::store;

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/api/openapi.json", get(openapi))
        .route("/api/docs", get(docs))
}

/// The OpenAPI document of the service.
#[derive(Debug, OpenApi)]
#[openapi(
    info(title = "hexbench", description = "Vibration test-bench fault detection: jobs, runs, findings."),
    paths(
        healthz,
        super::jobs::create,
        super::jobs::list,
        super::jobs::get_job,
        super::jobs::cancel,
        super::jobs::events,
        super::dash::events,
        super::runs::summary,
        super::runs::signals,
        super::runs::spectra,
        super::runs::findings,
        super::runs::compare,
        super::runs::export,
        super::dash::envelope,
        super::dash::spectrogram,
        super::specimens::create,
        super::specimens::list,
        super::specimens::get_one,
        super::specimens::list_baselines,
        super::specimens::add_baseline,
        super::specimens::remove_baseline,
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
    /// `ok`.
    pub status: &'static str,
    /// Software version.
    pub version: &'static str,
    /// Seconds since start.
    pub uptime_s: f64,
    /// Jobs waiting.
    pub queued: usize,
    /// Jobs running.
    pub running: usize,
    /// `PRAGMA integrity_check` result, with `?integrity=1`.
    pub integrity_check: Option<String>,
}

/// Liveness and database check (`?integrity=1` also runs `PRAGMA integrity_check`).
#[utoipa::path(get, path = "/healthz", tag = "meta", params(("integrity" = Option<u8>, Query)), responses((status = 200, body = Health)))]
async fn healthz(State(s): State<AppState>, q: QueryMap) -> ApiResult<Json<Health>> {
    sqlx::query("SELECT 1").execute(&s.pool).await?;
    let deep = query_map(q)?.get("integrity").is_some_and(|v| v == "1");
    let integrity_check = if deep {
        let rows = sqlx::query("PRAGMA integrity_check").fetch_all(&s.pool).await?;
        let parts: Vec<String> = rows.iter().filter_map(|r| sqlx::Row::try_get::<String, _>(r, 0).ok()).collect();
        Some(parts.join("; "))
    } else {
        None
    };
    Ok(Json(Health {
        status: "ok",
        version: crate::SOFTWARE_VERSION,
        uptime_s: s.started.elapsed().as_secs_f64(),
        queued: s.sched.queue_len(),
        running: s.sched.running(),
        integrity_check,
    }))
}

async fn metrics(State(s): State<AppState>) -> ApiResult<Response> {
    let m = s.sched.metrics();
    let mut out = String::new();
    let mut counter = |name: &str, help: &str, kind: &str, v: String| {
        out.push_str(&format!("# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {v}\n"));
    };
    counter("hexbench_http_requests_total", "HTTP requests served.", "counter", m.http_requests.load(Ordering::Relaxed).to_string());
    counter("hexbench_jobs_submitted_total", "Jobs accepted.", "counter", m.submitted.load(Ordering::Relaxed).to_string());
    counter(
        "hexbench_jobs_rejected_queue_full_total",
        "Submissions refused with 429.",
        "counter",
        m.rejected_full.load(Ordering::Relaxed).to_string(),
    );
    counter("hexbench_jobs_succeeded_total", "Jobs succeeded.", "counter", m.succeeded.load(Ordering::Relaxed).to_string());
    counter("hexbench_jobs_failed_total", "Jobs failed.", "counter", m.failed.load(Ordering::Relaxed).to_string());
    counter("hexbench_jobs_cancelled_total", "Jobs cancelled.", "counter", m.cancelled.load(Ordering::Relaxed).to_string());
    counter(
        "hexbench_job_seconds_sum",
        "Wall time of finished job attempts, in s.",
        "counter",
        format!("{}", m.job_ms_sum.load(Ordering::Relaxed) as f64 / 1000.0),
    );
    counter("hexbench_queue_depth", "Jobs waiting.", "gauge", s.sched.queue_len().to_string());
    counter("hexbench_queue_capacity", "Queue capacity.", "gauge", s.sched.capacity().to_string());
    counter("hexbench_jobs_running", "Jobs running.", "gauge", s.sched.running().to_string());
    out.push_str("# HELP hexbench_jobs Jobs in the database per state.\n# TYPE hexbench_jobs gauge\n");
    for (state, n) in store::job_counts(&s.pool).await? {
        out.push_str(&format!("hexbench_jobs{{state=\"{state}\"}} {n}\n"));
    }
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], out).into_response())
}

async fn openapi() -> Json<utoipa::openapi::OpenApi> {
    Json(ApiDoc::openapi())
}

async fn docs() -> Html<&'static str> {
    Html(include_str!("docs.html"))
}
