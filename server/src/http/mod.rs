//! The HTTP API (axum): one file per route group, each with `pub(crate) fn router()`.

mod dash;
pub mod error;
mod jobs;
mod link;
mod meta;
pub mod openapi;
#[cfg(test)]
mod openapi_ranges;
mod regressions;
mod runs;
mod signatures;
mod specimens;
mod studies;
mod web;

use std::sync::Arc;
use std::time::Instant;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{Method, header};
use axum::middleware::Next;
use axum::response::Response;
use sqlx::AnyPool;

use crate::config::Config;
use crate::scheduler::Scheduler;
pub use dash::RecordingCache;
pub use error::{ApiError, ApiResult, ErrorBody};

/// What every handler gets.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The database.
    pub pool: AnyPool,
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
    /// Places for expensive reads (a run's full recording, a comparison): each holds a
    /// decoded recording, so their number bounds the memory they take together.
    pub heavy_reads: Arc<tokio::sync::Semaphore>,
}

/// Expensive reads served at once ([`AppState::heavy_reads`]); more wait (up to 30 s, then 503).
pub const HEAVY_READS: usize = 2;

impl AppState {
    /// Bundles the state.
    pub fn new(pool: AnyPool, sched: Scheduler, config: Config, bench_id: i64) -> Self {
        Self {
            pool,
            sched,
            config: Arc::new(config),
            bench_id,
            started: Instant::now(),
            summaries: Arc::default(),
            recordings: Arc::default(),
            catalog: Arc::default(),
            heavy_reads: Arc::new(tokio::sync::Semaphore::new(HEAVY_READS)),
        }
    }
}

/// Counts every request (method, route template, status, time) and checks the token.
async fn auth_and_count(State(s): State<AppState>, req: Request, next: Next) -> Response {
    let started = Instant::now();
    let method = req.method().as_str().to_owned();
    let route = req.extensions().get::<axum::extract::MatchedPath>().map_or("unmatched", |p| p.as_str()).to_owned();
    let r = authorised(&s, req, next).await;
    s.sched.metrics().request(&method, &route, r.status().as_u16(), started.elapsed().as_secs_f64());
    r
}

async fn authorised(s: &AppState, req: Request, next: Next) -> Response {
    use axum::response::IntoResponse;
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

/// Every error is JSON ([`ErrorBody`]), also those the router gives on its own (405, a path
/// that is not UTF-8, ...); a request body must be `application/json` (415 otherwise).
async fn json_errors(req: Request, next: Next) -> Response {
    use axum::http::StatusCode;
    use axum::response::IntoResponse;
    let has_body = req.headers().get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()).is_some_and(|v| v.trim() != "0")
        || req.headers().contains_key(header::TRANSFER_ENCODING);
    let content_type = req.headers().get(header::CONTENT_TYPE).map(|v| v.to_str().unwrap_or("").to_owned());
    let json = |c: &str| {
        let mime = c.split(';').next().unwrap_or("").trim().to_ascii_lowercase();
        mime == "application/json" || (mime.starts_with("application/") && mime.ends_with("+json"))
    };
    if matches!(*req.method(), Method::POST | Method::PUT | Method::PATCH)
        && (content_type.as_deref().is_some_and(|c| !json(c)) || (has_body && content_type.is_none()))
    {
        let body = ErrorBody {
            error: "unsupported_media_type",
            field: Some("content-type".into()),
            message: format!("a request body must be application/json, got {}", content_type.as_deref().unwrap_or("no content-type")),
        };
        return (StatusCode::UNSUPPORTED_MEDIA_TYPE, axum::Json(body)).into_response();
    }
    let r = next.run(req).await;
    let status = r.status();
    let is_json = r.headers().get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).is_some_and(json);
    if !(status.is_client_error() || status.is_server_error()) || is_json {
        return r;
    }
    let (mut parts, body) = r.into_parts();
    let bytes = axum::body::to_bytes(body, 64 * 1024).await.unwrap_or_default();
    let text = String::from_utf8_lossy(&bytes).trim().to_owned();
    let error = match status {
        StatusCode::BAD_REQUEST => "bad_request",
        StatusCode::NOT_FOUND => "not_found",
        StatusCode::METHOD_NOT_ALLOWED => "method_not_allowed",
        StatusCode::PAYLOAD_TOO_LARGE => "payload_too_large",
        StatusCode::UNSUPPORTED_MEDIA_TYPE => "unsupported_media_type",
        s if s.is_server_error() => "internal",
        _ => "error",
    };
    let message = if text.is_empty() { status.canonical_reason().unwrap_or("error").to_lowercase() } else { text };
    let body = serde_json::to_vec(&ErrorBody { error, field: None, message }).unwrap_or_default();
    parts.headers.insert(header::CONTENT_TYPE, axum::http::HeaderValue::from_static("application/json"));
    parts.headers.remove(header::CONTENT_LENGTH);
    Response::from_parts(parts, axum::body::Body::from(body))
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
        .merge(studies::router())
        .merge(signatures::router())
        .fallback(not_found)
        .layer(axum::middleware::from_fn(json_errors))
        .layer(axum::middleware::from_fn_with_state(state.clone(), auth_and_count))
        .layer(DefaultBodyLimit::max(limit))
        .with_state(state)
}

/// Parses a path id; anything but a positive integer is a 404 (no such resource).
pub(crate) fn parse_id(s: &str, what: &'static str) -> ApiResult<i64> {
    s.parse::<i64>().ok().filter(|v| *v > 0).ok_or(ApiError::NotFound { what })
}

/// A submission's `priority`: 0 when not given, else within -100..=100 (422 naming it).
pub(crate) fn priority_of(priority: Option<i64>) -> ApiResult<i64> {
    let p = priority.unwrap_or(0);
    if !(-100..=100).contains(&p) {
        return Err(ApiError::invalid("priority", "must be within -100..=100"));
    }
    Ok(p)
}

/// A batch of `n` child jobs (a regression's cases, a study's draws: `what`) must fit in the
/// job queue at all: else 422 naming `field`, with `advice`. (Whether it fits now is the
/// scheduler's 429.)
pub(crate) fn fits_queue(s: &AppState, n: usize, field: &str, what: &str, advice: &str) -> ApiResult<()> {
    let cap = s.sched.capacity();
    if n > cap {
        return Err(ApiError::invalid(
            field,
            format!("{n} {what}s are {n} {what} jobs, more than the job queue holds ({cap}: `--queue-capacity`); {advice}"),
        ));
    }
    Ok(())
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
pub(crate) fn from_value<T: serde::de::DeserializeOwned>(mut v: serde_json::Value, prefix: &str) -> ApiResult<T> {
    integral_floats_as_integers(&mut v);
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

/// JSON Schema's `integer` includes `3.0`: every float with an integral value that fits an
/// integer becomes that integer, so that an integer field accepts what the document allows.
/// Lossless (the integer is the float's exact value, and a float field reads it back exactly).
pub(crate) fn integral_floats_as_integers(v: &mut serde_json::Value) {
    use serde_json::Value;
    match v {
        Value::Number(n) => {
            if let Some(f) = n.as_f64().filter(|f| n.is_f64() && f.fract() == 0.0) {
                // 2^63 and 2^64 are exact as f64; `as` is exact for integral values in range.
                if (-9_223_372_036_854_775_808.0..9_223_372_036_854_775_808.0).contains(&f) {
                    *v = Value::from(f as i64);
                } else if (0.0..18_446_744_073_709_551_616.0).contains(&f) {
                    *v = Value::from(f as u64);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(integral_floats_as_integers),
        Value::Object(m) => m.values_mut().for_each(integral_floats_as_integers),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    #[test]
    fn integral_floats_become_integers_and_nothing_else_changes() {
        let mut v = json!({"a": 113.0, "b": [-479001601.0, 0.5, 1e300, -0.0], "c": "3.0", "d": 18446744073709549568.0});
        super::integral_floats_as_integers(&mut v);
        assert_eq!(v, json!({"a": 113, "b": [-479001601, 0.5, 1e300, 0], "c": "3.0", "d": 18446744073709549568u64}));
    }
}
