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
        .route("/api/specimens/{id}/drift", get(drift))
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

/// One run's drift against its specimen's baselines, in dB (`hexbench_analysis::drift`).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct RunDrift {
    /// The run.
    pub run_id: i64,
    /// Its job.
    pub job_id: i64,
    /// When it was stored, ms since the epoch.
    pub created_at_ms: i64,
    /// Its verdict.
    pub verdict: Option<String>,
    /// Whether it is one of the baselines.
    pub baseline: bool,
    /// Mean level change of the channel's |FRF|, dB (positive: it responds more); null when
    /// it shares too few points with the baselines (no spectra, another band).
    pub mean_db: Option<f64>,
    /// Median absolute change, dB: the typical distance, robust to one resonance that moved.
    pub median_abs_db: Option<f64>,
    /// 95th percentile of the absolute change, dB: the largest local changes.
    pub p95_abs_db: Option<f64>,
    /// Points compared.
    pub points: usize,
}

/// The drift of a specimen's runs against its baselines.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct SpecimenDrift {
    /// Specimen.
    pub specimen_id: i64,
    /// The channel compared (the baselines' driven DOF by default).
    pub channel: String,
    /// The baselines whose mean (in dB) is the reference.
    pub baseline_run_ids: Vec<i64>,
    /// Every run of the specimen, oldest first (at most 1000).
    pub runs: Vec<RunDrift>,
}

/// The drift of each of a specimen's runs against its baselines: the change of one channel's
/// |FRF| (default: the baselines' driven DOF), in dB, against the baselines' mean level, over
/// the band they share. A trend before any finding: wear, a mount settling, a bench that
/// changed. 409 when the specimen has no baselines.
#[utoipa::path(get, path = "/api/specimens/{id}/drift", tag = "specimens",
    params(("id" = i64, Path), ("channel" = Option<String>, Query, description = "channel to compare (default: the baselines' driven DOF, e.g. `z`; a channel no baseline has: 404)")),
    responses((status = 200, body = SpecimenDrift), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
        (status = 409, body = ErrorBody), (status = 422, body = ErrorBody)))]
async fn drift(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Json<SpecimenDrift>> {
    use hexbench_analysis::drift::{drift_db, reference_curve};
    let q = query_map(q)?;
    only_params(&q, &["channel"])?;
    let id = parse_id(&id, "specimen")?;
    store::specimen(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "specimen" })?;
    let bases = store::baselines(&s.pool, id).await?;
    let Some(first) = bases.first() else {
        return Err(ApiError::Conflict {
            field: Some("baselines".into()),
            message: format!("specimen {id} has no baselines: mark a run as its baseline first"),
        });
    };
    let channel = match q.get("channel") {
        Some(c) => c.clone(),
        None => store::run_reference(&s.pool, *first).await?.map_or_else(|| "z".to_owned(), |r| r.trim_start_matches("cmd_").to_owned()),
    };
    let curve_of = async |run_id: i64| -> ApiResult<Vec<(f64, f64)>> {
        let rows = store::spectra(&s.pool, run_id, Some(&channel)).await?;
        Ok(rows.into_iter().next().map(|(_, pts)| pts.iter().map(|p| (p.freq_hz, p.run_magnitude)).collect()).unwrap_or_default())
    };
    let mut refs = Vec::new();
    for b in &bases {
        let c = curve_of(*b).await?;
        if !c.is_empty() {
            refs.push(c);
        }
    }
    if refs.is_empty() {
        // A channel asked for that no baseline has is not there (as on the run endpoints); no
        // spectra at all (positioning runs, runs that recorded nothing) is the baselines' state.
        if q.contains_key("channel") {
            return Err(ApiError::NotFound { what: "channel" });
        }
        return Err(ApiError::Conflict {
            field: Some("baselines".into()),
            message: format!(
                "specimen {id}'s baselines hold no spectra of their driven channel `{channel}` (positioning runs, or runs that recorded nothing): mark an analysed run as its baseline"
            ),
        });
    }
    let reference = reference_curve(&refs);
    let mut runs = Vec::new();
    for r in store::specimen_runs(&s.pool, id, 1000).await? {
        let d = drift_db(&curve_of(r.id).await?, &reference);
        runs.push(RunDrift {
            run_id: r.id,
            job_id: r.job_id,
            created_at_ms: r.created_at_ms,
            verdict: r.verdict.clone(),
            baseline: bases.contains(&r.id),
            mean_db: d.map(|d| d.mean_db),
            median_abs_db: d.map(|d| d.median_abs_db),
            p95_abs_db: d.map(|d| d.p95_abs_db),
            points: d.map_or(0, |d| d.points),
        });
    }
    Ok(Json(SpecimenDrift { specimen_id: id, channel, baseline_run_ids: bases, runs }))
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
