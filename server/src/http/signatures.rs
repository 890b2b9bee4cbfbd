//! `/api/signatures`: the library of known faults, made from findings an operator confirmed.
//! Matching itself is in `crate::signatures`; stored runs are matched when they are stored.

use axum::Router;
use axum::extract::rejection::BytesRejection;
use axum::extract::{Path, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, body::Bytes};
use serde::{Deserialize, Serialize};

use super::{ApiError, ApiResult, AppState, ErrorBody, from_value, json_body, parse_id};
use crate::signatures::{default_band, default_damping_range};
use crate::store::{self, signatures::SignatureRow};

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/signatures", get(list).post(create))
        .route("/api/signatures/{id}", get(get_one).put(put).patch(patch).delete(delete))
}

/// A signature's DOFs are pose channels.
const DOFS: [&str; 6] = hexbench_core::layout::DOF_NAMES;

/// The body of `POST /api/signatures`: "this finding is fault `name`".
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct CreateSignature {
    /// Unique name of the known fault (1..=200 characters).
    pub name: String,
    /// Free text (default empty).
    #[serde(default)]
    pub description: String,
    /// The specimen (default: the run's specimen, if it has one).
    #[serde(default)]
    pub specimen_id: Option<i64>,
    /// The run of the confirmed finding.
    pub run_id: i64,
    /// The finding (an id of `GET /api/runs/{id}/findings`) ...
    #[serde(default)]
    pub finding_id: Option<i64>,
    /// ... or its 0-based position in that list (by frequency).
    #[serde(default)]
    pub finding_index: Option<usize>,
    /// Frequency band `[lo, hi]` in Hz (default: the finding's frequency +-3 %).
    #[serde(default)]
    pub freq_band_hz: Option<[f64; 2]>,
    /// Damping range `[lo, hi]` within (0, 1) (default: the finding's damping / 2 and x 2).
    #[serde(default)]
    pub damping_range: Option<[f64; 2]>,
}

/// The editable fields of a signature: the body of `PUT` (every field but `description`,
/// `specimen_id` and `azimuth_deg` required) and, merged over the current values, of `PATCH`.
#[derive(Debug, Deserialize, Serialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct EditSignature {
    /// Unique name (1..=200 characters).
    pub name: String,
    /// Free text (default empty).
    #[serde(default)]
    pub description: String,
    /// The specimen (`null`: any specimen matches at full confidence).
    #[serde(default)]
    pub specimen_id: Option<i64>,
    /// Frequency band `[lo, hi]` in Hz, `0 < lo < hi`.
    pub freq_band_hz: [f64; 2],
    /// Damping range `[lo, hi]`, `0 < lo < hi < 1`.
    pub damping_range: [f64; 2],
    /// Pose DOFs (`x`, `y`, `z`, `roll`, `pitch`, `yaw`).
    pub dofs: Vec<String>,
    /// `centre` or `offset`.
    pub region: String,
    /// Direction of the offset in degrees (0 = +x) (default 0).
    #[serde(default)]
    pub azimuth_deg: f64,
}

fn check_name(name: &str) -> ApiResult<String> {
    let n = name.trim();
    if n.is_empty() || n.chars().count() > 200 {
        return Err(ApiError::invalid("name", "must have 1..=200 characters"));
    }
    Ok(n.to_owned())
}

fn check_band(b: [f64; 2]) -> ApiResult<()> {
    if !(b[0].is_finite() && b[1].is_finite()) || b[0] <= 0.0 {
        return Err(ApiError::invalid("freq_band_hz[0]", "must be a finite frequency > 0 Hz"));
    }
    if b[1] <= b[0] {
        return Err(ApiError::invalid("freq_band_hz[1]", format!("must be above the band's low end {} Hz", b[0])));
    }
    Ok(())
}

fn check_damping(d: [f64; 2]) -> ApiResult<()> {
    if !(d[0].is_finite() && d[0] > 0.0 && d[0] < 1.0) {
        return Err(ApiError::invalid("damping_range[0]", "must be within (0, 1)"));
    }
    if !(d[1].is_finite() && d[1] > d[0] && d[1] < 1.0) {
        return Err(ApiError::invalid("damping_range[1]", format!("must be within ({}, 1)", d[0])));
    }
    Ok(())
}

async fn check_specimen(s: &AppState, id: Option<i64>) -> ApiResult<()> {
    if let Some(id) = id
        && store::specimen(&s.pool, id).await?.is_none()
    {
        return Err(ApiError::invalid("specimen_id", format!("no specimen {id}")));
    }
    Ok(())
}

async fn check_unique(s: &AppState, name: &str, me: Option<i64>) -> ApiResult<()> {
    match store::signatures::signature_named(&s.pool, name).await? {
        Some(other) if Some(other.id) != me => Err(ApiError::invalid("name", format!("signature {} is already named `{name}`", other.id))),
        _ => Ok(()),
    }
}

fn db_error(e: sqlx::Error) -> ApiError {
    if e.as_database_error().is_some_and(|d| d.is_unique_violation()) {
        return ApiError::invalid("name", "a signature of that name exists");
    }
    e.into()
}

/// Later summaries show matches computed against the edited library for runs stored before it.
fn forget_summaries(s: &AppState) {
    s.summaries.lock().unwrap_or_else(|e| e.into_inner()).clear();
}

/// Confirm a finding as a known fault: a new signature whose band and damping range default
/// from the finding (+-3 % and / x 2), with the finding's DOFs and location.
#[utoipa::path(post, path = "/api/signatures", tag = "signatures", request_body = CreateSignature,
    responses((status = 201, body = SignatureRow), (status = 400, body = ErrorBody), (status = 401, body = ErrorBody),
              (status = 422, body = ErrorBody)))]
async fn create(State(s): State<AppState>, body: Result<Bytes, BytesRejection>) -> ApiResult<Response> {
    let c: CreateSignature = from_value(json_body(body)?, "")?;
    let name = check_name(&c.name)?;
    if c.description.len() > 10_000 {
        return Err(ApiError::invalid("description", "at most 10000 bytes"));
    }
    let run = store::run(&s.pool, c.run_id).await?.ok_or_else(|| ApiError::invalid("run_id", format!("no run {}", c.run_id)))?;
    let findings = store::findings(&s.pool, run.id, false).await?;
    let f = match (c.finding_id, c.finding_index) {
        (Some(_), Some(_)) => return Err(ApiError::invalid("finding_index", "give finding_id or finding_index, not both")),
        (None, None) => return Err(ApiError::invalid("finding_id", "name the confirmed finding: finding_id or finding_index")),
        (Some(id), None) => findings
            .iter()
            .find(|f| f.id == id)
            .ok_or_else(|| ApiError::invalid("finding_id", format!("run {} has no finding {id}", run.id)))?,
        (None, Some(i)) => {
            findings.get(i).ok_or_else(|| ApiError::invalid("finding_index", format!("run {} has {} findings", run.id, findings.len())))?
        }
    };
    let band = c.freq_band_hz.unwrap_or_else(|| default_band(f.frequency_hz));
    check_band(band)?;
    let damping = c.damping_range.unwrap_or_else(|| default_damping_range(f.damping_ratio));
    check_damping(damping)?;
    let specimen_id = c.specimen_id.or(run.specimen_id);
    check_specimen(&s, specimen_id).await?;
    check_unique(&s, &name, None).await?;
    let row = SignatureRow {
        id: 0,
        name,
        description: c.description,
        specimen_id,
        run_id: Some(run.id),
        finding_id: Some(f.id),
        frequency_hz: f.frequency_hz,
        freq_band_hz: band,
        damping_range: damping,
        dofs: f.dofs.clone(),
        region: f.region.clone(),
        azimuth_deg: f.azimuth_deg,
        offset_m: f.offset_m,
        created_at_ms: 0,
        updated_at_ms: 0,
    };
    let stored = store::signatures::insert_signature(&s.pool, &row).await.map_err(db_error)?;
    forget_summaries(&s);
    let loc = format!("/api/signatures/{}", stored.id);
    Ok((StatusCode::CREATED, [(header::LOCATION, loc)], Json(stored)).into_response())
}

/// The library.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct SignatureList {
    /// By id.
    pub items: Vec<SignatureRow>,
}

/// Every signature of the library.
#[utoipa::path(get, path = "/api/signatures", tag = "signatures", responses((status = 200, body = SignatureList)))]
async fn list(State(s): State<AppState>) -> ApiResult<Json<SignatureList>> {
    Ok(Json(SignatureList { items: store::signatures::signatures(&s.pool).await? }))
}

async fn load(s: &AppState, id: &str) -> ApiResult<SignatureRow> {
    let id = parse_id(id, "signature")?;
    store::signatures::signature(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "signature" })
}

/// A signature.
#[utoipa::path(get, path = "/api/signatures/{id}", tag = "signatures", params(("id" = i64, Path)),
    responses((status = 200, body = SignatureRow), (status = 404, body = ErrorBody)))]
async fn get_one(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<SignatureRow>> {
    Ok(Json(load(&s, &id).await?))
}

async fn apply(s: &AppState, mut row: SignatureRow, e: EditSignature) -> ApiResult<Json<SignatureRow>> {
    let name = check_name(&e.name)?;
    if e.description.len() > 10_000 {
        return Err(ApiError::invalid("description", "at most 10000 bytes"));
    }
    check_band(e.freq_band_hz)?;
    check_damping(e.damping_range)?;
    for (i, d) in e.dofs.iter().enumerate() {
        if !DOFS.contains(&d.as_str()) {
            return Err(ApiError::invalid(format!("dofs[{i}]"), format!("must be one of {}", DOFS.join(", "))));
        }
        if e.dofs[..i].contains(d) {
            return Err(ApiError::invalid(format!("dofs[{i}]"), format!("`{d}` is listed twice")));
        }
    }
    if e.region != "centre" && e.region != "offset" {
        return Err(ApiError::invalid("region", "must be centre or offset"));
    }
    if !(e.azimuth_deg.is_finite() && e.azimuth_deg.abs() <= 360.0) {
        return Err(ApiError::invalid("azimuth_deg", "must be finite, within +-360 degrees"));
    }
    check_specimen(s, e.specimen_id).await?;
    check_unique(s, &name, Some(row.id)).await?;
    row.name = name;
    row.description = e.description;
    row.specimen_id = e.specimen_id;
    row.freq_band_hz = e.freq_band_hz;
    row.damping_range = e.damping_range;
    row.dofs = e.dofs;
    row.region = e.region;
    row.azimuth_deg = e.azimuth_deg;
    let stored =
        store::signatures::update_signature(&s.pool, &row).await.map_err(db_error)?.ok_or(ApiError::NotFound { what: "signature" })?;
    forget_summaries(s);
    Ok(Json(stored))
}

/// Replace a signature's editable fields (same validation as creation). Matches stored with
/// runs before the edit stay as they were.
#[utoipa::path(put, path = "/api/signatures/{id}", tag = "signatures", params(("id" = i64, Path)), request_body = EditSignature,
    responses((status = 200, body = SignatureRow), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 422, body = ErrorBody)))]
async fn put(State(s): State<AppState>, Path(id): Path<String>, body: Result<Bytes, BytesRejection>) -> ApiResult<Json<SignatureRow>> {
    let row = load(&s, &id).await?;
    let e: EditSignature = from_value(json_body(body)?, "")?;
    apply(&s, row, e).await
}

/// Change some of a signature's editable fields (`specimen_id: null` clears the specimen).
#[utoipa::path(patch, path = "/api/signatures/{id}", tag = "signatures", params(("id" = i64, Path)), request_body = Object,
    responses((status = 200, body = SignatureRow), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 422, body = ErrorBody)))]
async fn patch(State(s): State<AppState>, Path(id): Path<String>, body: Result<Bytes, BytesRejection>) -> ApiResult<Json<SignatureRow>> {
    let row = load(&s, &id).await?;
    let serde_json::Value::Object(changes) = json_body(body)? else {
        return Err(ApiError::bad("(body)", "expected a JSON object of the fields to change"));
    };
    let current = EditSignature {
        name: row.name.clone(),
        description: row.description.clone(),
        specimen_id: row.specimen_id,
        freq_band_hz: row.freq_band_hz,
        damping_range: row.damping_range,
        dofs: row.dofs.clone(),
        region: row.region.clone(),
        azimuth_deg: row.azimuth_deg,
    };
    let mut merged = serde_json::to_value(current).map_err(|e| ApiError::Internal(e.into()))?;
    if let Some(m) = merged.as_object_mut() {
        m.extend(changes);
    }
    let e: EditSignature = from_value(merged, "")?;
    apply(&s, row, e).await
}

/// Delete a signature. Runs matched to it keep the match's name (their history).
#[utoipa::path(delete, path = "/api/signatures/{id}", tag = "signatures", params(("id" = i64, Path)),
    responses((status = 204), (status = 401, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn delete(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<StatusCode> {
    let id = parse_id(&id, "signature")?;
    if store::signatures::delete_signature(&s.pool, id).await? {
        forget_summaries(&s);
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(ApiError::NotFound { what: "signature" })
    }
}
