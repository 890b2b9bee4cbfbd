//! Networked benches and the emergency stop: `POST /api/benches`, `POST /api/estop`,
//! `POST /api/benches/{id}/estop`.

use axum::Router;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::post;
use axum::{Json, body::Bytes};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiResult, AppState, ErrorBody, from_value, json_body, parse_id};
use crate::link::AbortConfig;
use crate::store::{self, Bench};

pub(crate) fn router() -> Router<AppState> {
    Router::new().route("/api/estop", post(estop)).route("/api/benches/{id}/estop", post(estop_bench))
}

/// The body of `POST /api/benches`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateBench {
    /// Unique name (registering a name again updates that bench).
    pub name: String,
    /// `network`: a real-time controller over the bench link (the only driver that can be added).
    pub driver: String,
    /// The controller's `host:port`.
    pub addr: String,
    /// `pneumatic` (default) or `electric`.
    #[serde(default)]
    pub model: Option<String>,
    /// Abort limits (every field optional; see docs/PROTOCOL.md for the defaults).
    #[serde(default)]
    pub abort: Option<AbortConfig>,
}

/// Register a networked bench (a real-time controller reached over TCP).
#[utoipa::path(post, path = "/api/benches", tag = "benches", request_body = CreateBench,
    responses((status = 201, body = Bench), (status = 400, body = ErrorBody), (status = 422, body = ErrorBody)))]
pub(crate) async fn create_bench(State(s): State<AppState>, body: Result<Bytes, BytesRejection>) -> ApiResult<Response> {
    let v = json_body(body)?;
    if !v.is_object() {
        return Err(ApiError::bad("(body)", "expected a JSON object {name, driver, addr, model, abort}"));
    }
    let req: CreateBench = from_value(v, "")?;
    let abort = req.abort.unwrap_or_default();
    let model = crate::config::check_bench(&req.name, &req.driver, &req.addr, req.model.as_deref(), &abort)
        .map_err(|(field, message)| ApiError::invalid(field, message))?;
    if store::benches(&s.pool).await?.iter().any(|b| b.name == req.name && b.driver != "network") {
        return Err(ApiError::invalid("name", format!("`{}` is an in-process bench", req.name)));
    }
    let id = store::upsert_network_bench(&s.pool, &req.name, &model, &req.addr, &abort).await?;
    s.sched.register_physical(id);
    let bench = store::bench(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "bench" })?;
    Ok((StatusCode::CREATED, Json(bench)).into_response())
}

/// The answer of an emergency stop.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Stopped {
    /// The running jobs that were stopped.
    pub stopped_jobs: Vec<i64>,
}

/// Emergency stop of every running job: networked benches get an e-stop frame (fast ramp to
/// neutral, then their safe state; the job fails with the reason), in-process simulations are
/// cancelled.
#[utoipa::path(post, path = "/api/estop", tag = "benches", responses((status = 202, body = Stopped)))]
async fn estop(State(s): State<AppState>) -> (StatusCode, Json<Stopped>) {
    (StatusCode::ACCEPTED, Json(Stopped { stopped_jobs: s.sched.estop(None) }))
}

/// Emergency stop of one bench's running jobs.
#[utoipa::path(post, path = "/api/benches/{id}/estop", tag = "benches", params(("id" = i64, Path)),
    responses((status = 202, body = Stopped), (status = 404, body = ErrorBody)))]
async fn estop_bench(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<(StatusCode, Json<Stopped>)> {
    let id = parse_id(&id, "bench")?;
    store::bench(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "bench" })?;
    Ok((StatusCode::ACCEPTED, Json(Stopped { stopped_jobs: s.sched.estop(Some(id)) })))
}
