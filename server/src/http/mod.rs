//! The HTTP API (axum): one file per route group, each with `pub(crate) fn router()`.

mod dash;
pub mod error;
mod jobs;
mod link;
mod meta;
mod regressions;
mod runs;
mod signatures;
mod specimens;
mod web;

use std::sync::Arc;
use std::time::Instant;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{Method, header};
use axum::middleware::Next;
use axum::response::Response;
use sqlx::SqlitePool;

use crate::config::Config;
use crate::scheduler::Scheduler;
pub use dash::RecordingCache;
pub use error::{ApiError, ApiResult, ErrorBody};

/// What every handler gets.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The database.
    pub pool: SqlitePool,
    /// The job scheduler.
    pub sched: Scheduler,
    /// The configuration.
    pub config: Arc<Config>,
    /// The default (simulated) bench.
    pub bench_id: i64,
    /// Start time, for `/healthz`.
    pub started: Instant,
    /// Rendered run summaries (runs never change once stored), by run id.
    pub summaries: Arc<std::sync::Mutex<std::collections::HashMap<i64, axum::body::Bytes>>>,
    /// Decoded recordings of the runs the dashboard shows (envelope, spectrogram).
    pub recordings: Arc<RecordingCache>,
    /// The fault catalog regressions run (embedded, or `catalog_dir` read at start).
    pub catalog: Arc<crate::catalog::Catalog>,
}

impl AppState {
    /// Bundles the state.
    pub fn new(pool: SqlitePool, sched: Scheduler, config: Config, bench_id: i64) -> Self {
        Self {
            pool,
            sched,
            config: Arc::new(config),
            bench_id,
            started: Instant::now(),
            summaries: Arc::default(),
            recordings: Arc::default(),
            catalog: Arc::default(),
        }
    }
}

async fn auth_and_count(State(s): State<AppState>, req: Request, next: Next) -> Response {
    use axum::response::IntoResponse;
    s.sched.metrics().http_requests.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let write = !matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS);
    if write && let Some(token) = &s.config.token {
        let ok = req
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .is_some_and(|t| constant_time_eq(t.trim().as_bytes(), token.as_bytes()));
        if !ok {
            return ApiError::Unauthorized.into_response();
        }
    }
    next.run(req).await
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn not_found() -> ApiError {
    ApiError::NotFound { what: "resource" }
}

/// The whole application.
pub fn app(state: AppState) -> Router {
    let limit = state.config.max_body_bytes;
    Router::new()
        .merge(meta::router())
        .merge(specimens::router())
        .merge(jobs::router())
        .merge(runs::router())
        .merge(link::router())
        .merge(dash::router())
        .merge(web::router())
        .merge(regressions::router())
        .merge(signatures::router())
        .fallback(not_found)
        .layer(axum::middleware::from_fn_with_state(state.clone(), auth_and_count))
        .layer(DefaultBodyLimit::max(limit))
        .with_state(state)
}

/// Parses a path id; anything but a positive integer is a 404 (no such resource).
pub(crate) fn parse_id(s: &str, what: &'static str) -> ApiResult<i64> {
    s.parse::<i64>().ok().filter(|v| *v > 0).ok_or(ApiError::NotFound { what })
}

/// Reads `limit` and `offset` query parameters (defaults 50 and 0; limit at most 500).
pub(crate) fn page(q: &std::collections::HashMap<String, String>) -> ApiResult<(i64, i64)> {
    let limit = match q.get("limit") {
        None => 50,
        Some(v) => v
            .parse::<i64>()
            .ok()
            .filter(|l| (1..=500).contains(l))
            .ok_or_else(|| ApiError::bad("limit", "must be an integer within 1..=500"))?,
    };
    let offset = match q.get("offset") {
        None => 0,
        Some(v) => v.parse::<i64>().ok().filter(|o| *o >= 0).ok_or_else(|| ApiError::bad("offset", "must be a non-negative integer"))?,
    };
    Ok((limit, offset))
}

/// The query string as a map (the extractor's rejection becomes a 400).
pub(crate) type QueryMap =
    Result<axum::extract::Query<std::collections::HashMap<String, String>>, axum::extract::rejection::QueryRejection>;

/// Unwraps a [`QueryMap`].
pub(crate) fn query_map(q: QueryMap) -> ApiResult<std::collections::HashMap<String, String>> {
    q.map(|q| q.0).map_err(|e| ApiError::BadRequest { field: None, message: e.body_text() })
}

/// Refuses query parameters other than `known`.
pub(crate) fn only_params(q: &std::collections::HashMap<String, String>, known: &[&str]) -> ApiResult<()> {
    match q.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => Err(ApiError::bad(k.clone(), format!("unknown query parameter (expected one of: {})", known.join(", ")))),
        None => Ok(()),
    }
}

/// A JSON body: parsed from bytes so that every failure comes back in the API's error format.
pub(crate) fn json_body(body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>) -> ApiResult<serde_json::Value> {
    let bytes = body?;
    serde_json::from_slice::<serde_json::Value>(&bytes).map_err(|e| ApiError::BadRequest {
        field: None,
        message: format!("malformed JSON at line {}, column {}: {e}", e.line(), e.column()),
    })
}

/// Deserialises a JSON value, naming the offending field (400).
pub(crate) fn from_value<T: serde::de::DeserializeOwned>(v: serde_json::Value, prefix: &str) -> ApiResult<T> {
    serde_path_to_error::deserialize::<_, T>(v).map_err(|e| {
        let path = e.path().to_string();
        let message = e.into_inner().to_string();
        let mut field = if path == "." { prefix.trim_end_matches('.').to_owned() } else { format!("{prefix}{path}") };
        // A missing field is named by the message, not the path (which points at its parent).
        if let Some(name) = message.strip_prefix("missing field `").and_then(|m| m.split('`').next()) {
            field = if field.is_empty() { name.to_owned() } else { format!("{field}.{name}") };
        }
        ApiError::BadRequest { field: Some(if field.is_empty() { "(body)".into() } else { field }), message }
    })
}
