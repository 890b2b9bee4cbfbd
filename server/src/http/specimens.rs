//! `/api/specimens` and their baselines, and `/api/benches`.

use axum::Router;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::routing::{delete, get};
use axum::{Json, body::Bytes};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, from_value, json_body, only_params, page, parse_id, query_map};
use crate::store::{self, Bench, Specimen};

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/specimens", get(list).post(create))
        .route("/api/specimens/{id}", get(get_one))
        .route("/api/specimens/{id}/baselines", get(list_baselines).post(add_baseline))
        .route("/api/specimens/{id}/baselines/{run_id}", delete(remove_baseline))
        .route("/api/benches", get(benches).post(super::link::create_bench))
        .route("/api/benches/{id}", get(bench))
}

/// The body of `POST /api/specimens`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateSpecimen {
    /// Name (1..=200 characters).
    pub name: String,
    /// Free text (default empty).
    #[serde(default)]
    pub description: String,
    /// Mass in kg (> 0).
    pub mass_kg: f64,
    /// Centre of gravity in m (default: origin).
    #[serde(default)]
    pub cog_m: [f64; 3],
    /// Principal inertia in kg m^2 (default: zero).
    #[serde(default)]
    pub inertia_kg_m2: [f64; 3],
}

/// Create a specimen.
#[utoipa::path(post, path = "/api/specimens", tag = "specimens", request_body = CreateSpecimen,
    responses((status = 201, body = Specimen), (status = 400, body = ErrorBody), (status = 422, body = ErrorBody)))]
async fn create(State(s): State<AppState>, body: Result<Bytes, BytesRejection>) -> ApiResult<Response> {
    let c: CreateSpecimen = from_value(json_body(body)?, "")?;
    let name = c.name.trim();
    if name.is_empty() || name.chars().count() > 200 {
        return Err(ApiError::invalid("name", "must have 1..=200 characters"));
    }
    if c.description.len() > 10_000 {
        return Err(ApiError::invalid("description", "at most 10000 bytes"));
    }
    if !(c.mass_kg.is_finite() && c.mass_kg > 0.0 && c.mass_kg <= 10_000.0) {
        return Err(ApiError::invalid("mass_kg", "must be within (0, 10000] kg"));
    }
    if let Some(i) = c.cog_m.iter().position(|v| !v.is_finite() || v.abs() > 10.0) {
        return Err(ApiError::invalid(format!("cog_m[{i}]"), "must be finite, within 10 m"));
    }
    if let Some(i) = c.inertia_kg_m2.iter().position(|v| !v.is_finite() || *v < 0.0) {
        return Err(ApiError::invalid(format!("inertia_kg_m2[{i}]"), "must be finite and >= 0"));
    }
    let sp = store::insert_specimen(&s.pool, name, &c.description, c.mass_kg, c.cog_m, c.inertia_kg_m2).await?;
    Ok((StatusCode::CREATED, Json(sp)).into_response())
}

/// List specimens.
#[utoipa::path(get, path = "/api/specimens", tag = "specimens",
    params(("limit" = Option<i64>, Query), ("offset" = Option<i64>, Query)), responses((status = 200, body = Vec<Specimen>)))]
async fn list(State(s): State<AppState>, q: QueryMap) -> ApiResult<Json<Vec<Specimen>>> {
    let q = query_map(q)?;
    only_params(&q, &["limit", "offset"])?;
    let (limit, offset) = page(&q)?;
    Ok(Json(store::specimens(&s.pool, limit, offset).await?))
}

/// A specimen.
#[utoipa::path(get, path = "/api/specimens/{id}", tag = "specimens", params(("id" = i64, Path)),
    responses((status = 200, body = Specimen), (status = 404, body = ErrorBody)))]
async fn get_one(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<Specimen>> {
    let id = parse_id(&id, "specimen")?;
    Ok(Json(store::specimen(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "specimen" })?))
}

/// A specimen's baseline runs.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Baselines {
    /// Specimen.
    pub specimen_id: i64,
    /// Run ids marked as baselines.
    pub run_ids: Vec<i64>,
}

/// The body of `POST /api/specimens/{id}/baselines`.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct AddBaseline {
    /// A completed run.
    pub run_id: i64,
}

/// The specimen's baseline runs.
#[utoipa::path(get, path = "/api/specimens/{id}/baselines", tag = "specimens", params(("id" = i64, Path)),
    responses((status = 200, body = Baselines), (status = 404, body = ErrorBody)))]
async fn list_baselines(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<Baselines>> {
    let id = parse_id(&id, "specimen")?;
    store::specimen(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "specimen" })?;
    Ok(Json(Baselines { specimen_id: id, run_ids: store::baselines(&s.pool, id).await? }))
}

/// Mark a completed run as one of the specimen's baselines.
#[utoipa::path(post, path = "/api/specimens/{id}/baselines", tag = "specimens", params(("id" = i64, Path)), request_body = AddBaseline,
    responses((status = 200, body = Baselines), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
async fn add_baseline(
    State(s): State<AppState>,
    Path(id): Path<String>,
    body: Result<Bytes, BytesRejection>,
) -> ApiResult<Json<Baselines>> {
    let id = parse_id(&id, "specimen")?;
    store::specimen(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "specimen" })?;
    let b: AddBaseline = from_value(json_body(body)?, "")?;
    let run = store::run(&s.pool, b.run_id).await?.ok_or_else(|| ApiError::invalid("run_id", format!("no run {}", b.run_id)))?;
    if !run.completed {
        return Err(ApiError::invalid("run_id", "an incomplete (cancelled) run cannot be a baseline"));
    }
    store::add_baseline(&s.pool, id, b.run_id).await?;
    Ok(Json(Baselines { specimen_id: id, run_ids: store::baselines(&s.pool, id).await? }))
}

/// Unmark a baseline run.
#[utoipa::path(delete, path = "/api/specimens/{id}/baselines/{run_id}", tag = "specimens",
    params(("id" = i64, Path), ("run_id" = i64, Path)), responses((status = 204), (status = 404, body = ErrorBody)))]
async fn remove_baseline(State(s): State<AppState>, Path((id, run_id)): Path<(String, String)>) -> ApiResult<StatusCode> {
    let id = parse_id(&id, "specimen")?;
    let run_id = parse_id(&run_id, "baseline")?;
    if store::remove_baseline(&s.pool, id, run_id).await? {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(ApiError::NotFound { what: "baseline" })
    }
}

/// The benches.
#[utoipa::path(get, path = "/api/benches", tag = "benches", responses((status = 200, body = Vec<Bench>)))]
async fn benches(State(s): State<AppState>) -> ApiResult<Json<Vec<Bench>>> {
    Ok(Json(store::benches(&s.pool).await?))
}

/// A bench, with every model parameter and its limits.
#[utoipa::path(get, path = "/api/benches/{id}", tag = "benches", params(("id" = i64, Path)),
    responses((status = 200, body = Bench), (status = 404, body = ErrorBody)))]
async fn bench(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<Bench>> {
    let id = parse_id(&id, "bench")?;
    Ok(Json(store::bench(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "bench" })?))
}
