//! The signature library (known faults confirmed by an operator) and the matches of stored
//! findings against it.

use serde::Serialize;
use sqlx::AnyPool;
use sqlx::Row;
use sqlx::any::AnyRow;

use super::{from_json, now_ms, to_json};
use crate::signatures::{SignatureKey, SignatureMatch};

/// A signature of the library.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SignatureRow {
    /// Id.
    pub id: i64,
    /// Unique name of the known fault.
    pub name: String,
    /// Free text.
    pub description: String,
    /// The specimen it was confirmed on (matches on other specimens get a lower confidence).
    pub specimen_id: Option<i64>,
    /// The run of the confirmed finding (`null` once that run is gone).
    pub run_id: Option<i64>,
    /// The confirmed finding.
    pub finding_id: Option<i64>,
    /// The confirmed finding's frequency, in Hz.
    pub frequency_hz: f64,
    /// Frequency band `[lo, hi]` in Hz a finding must fall in to match.
    pub freq_band_hz: [f64; 2],
    /// Damping ratio range `[lo, hi]`.
    pub damping_range: [f64; 2],
    /// Pose DOFs.
    pub dofs: Vec<String>,
    /// `centre` or `offset`.
    pub region: String,
    /// Direction of the offset in degrees (0 = +x).
    pub azimuth_deg: f64,
    /// Distance from the centre in m.
    pub offset_m: Option<f64>,
    /// Times, ms since the epoch.
    pub created_at_ms: i64,
    /// Last edit.
    pub updated_at_ms: i64,
}

impl SignatureRow {
    /// What matching needs.
    pub fn key(&self) -> SignatureKey {
        SignatureKey {
            id: self.id,
            name: self.name.clone(),
            specimen_id: self.specimen_id,
            freq_band_hz: self.freq_band_hz,
            damping_range: self.damping_range,
            dofs: self.dofs.clone(),
            region: self.region.clone(),
            azimuth_deg: self.azimuth_deg,
        }
    }
}

fn signature_of(r: &AnyRow) -> sqlx::Result<SignatureRow> {
    Ok(SignatureRow {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        description: r.try_get("description")?,
        specimen_id: r.try_get("specimen_id")?,
        run_id: r.try_get("run_id")?,
        finding_id: r.try_get("finding_id")?,
        frequency_hz: r.try_get("frequency_hz")?,
        freq_band_hz: [r.try_get("freq_lo_hz")?, r.try_get("freq_hi_hz")?],
        damping_range: [r.try_get("damping_lo")?, r.try_get("damping_hi")?],
        dofs: from_json("dofs", r.try_get("dofs")?)?,
        region: r.try_get("region")?,
        azimuth_deg: r.try_get("azimuth_deg")?,
        offset_m: r.try_get("offset_m")?,
        created_at_ms: r.try_get("created_at_ms")?,
        updated_at_ms: r.try_get("updated_at_ms")?,
    })
}

/// Every signature, by id.
pub async fn signatures(ex: impl sqlx::Executor<'_, Database = sqlx::Any>) -> sqlx::Result<Vec<SignatureRow>> {
    sqlx::query("SELECT * FROM signatures ORDER BY id").fetch_all(ex).await?.iter().map(signature_of).collect()
}

/// The library as matching needs it.
pub async fn signature_keys(ex: impl sqlx::Executor<'_, Database = sqlx::Any>) -> sqlx::Result<Vec<SignatureKey>> {
    Ok(signatures(ex).await?.iter().map(SignatureRow::key).collect())
}

/// A signature by id.
pub async fn signature(pool: &AnyPool, id: i64) -> sqlx::Result<Option<SignatureRow>> {
    sqlx::query("SELECT * FROM signatures WHERE id = $1").bind(id).fetch_optional(pool).await?.as_ref().map(signature_of).transpose()
}

/// A signature by name.
pub async fn signature_named(pool: &AnyPool, name: &str) -> sqlx::Result<Option<SignatureRow>> {
    sqlx::query("SELECT * FROM signatures WHERE name = $1").bind(name).fetch_optional(pool).await?.as_ref().map(signature_of).transpose()
}

/// Inserts a signature (`id`, times ignored); returns it as stored.
pub async fn insert_signature(pool: &AnyPool, s: &SignatureRow) -> sqlx::Result<SignatureRow> {
    let now = now_ms();
    let row = sqlx::query(
        "INSERT INTO signatures (name, description, specimen_id, run_id, finding_id, frequency_hz, freq_lo_hz, freq_hi_hz, \
         damping_lo, damping_hi, dofs, region, azimuth_deg, offset_m, created_at_ms, updated_at_ms) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16) RETURNING *",
    )
    .bind(&s.name)
    .bind(&s.description)
    .bind(s.specimen_id)
    .bind(s.run_id)
    .bind(s.finding_id)
    .bind(s.frequency_hz)
    .bind(s.freq_band_hz[0])
    .bind(s.freq_band_hz[1])
    .bind(s.damping_range[0])
    .bind(s.damping_range[1])
    .bind(to_json(&s.dofs)?)
    .bind(&s.region)
    .bind(s.azimuth_deg)
    .bind(s.offset_m)
    .bind(now)
    .bind(now)
    .fetch_one(pool)
    .await?;
    signature_of(&row)
}

/// Rewrites the editable fields of a signature; `None` when it does not exist.
pub async fn update_signature(pool: &AnyPool, s: &SignatureRow) -> sqlx::Result<Option<SignatureRow>> {
    let row = sqlx::query(
        "UPDATE signatures SET name = $1, description = $2, specimen_id = $3, freq_lo_hz = $4, freq_hi_hz = $5, damping_lo = $6, \
         damping_hi = $7, dofs = $8, region = $9, azimuth_deg = $10, updated_at_ms = $11 WHERE id = $12 RETURNING *",
    )
    .bind(&s.name)
    .bind(&s.description)
    .bind(s.specimen_id)
    .bind(s.freq_band_hz[0])
    .bind(s.freq_band_hz[1])
    .bind(s.damping_range[0])
    .bind(s.damping_range[1])
    .bind(to_json(&s.dofs)?)
    .bind(&s.region)
    .bind(s.azimuth_deg)
    .bind(now_ms())
    .bind(s.id)
    .fetch_optional(pool)
    .await?;
    row.as_ref().map(signature_of).transpose()
}

/// Deletes a signature; false when there was none. Stored matches keep its name.
pub async fn delete_signature(pool: &AnyPool, id: i64) -> sqlx::Result<bool> {
    Ok(sqlx::query("DELETE FROM signatures WHERE id = $1").bind(id).execute(pool).await?.rows_affected() == 1)
}

/// Records a finding's match (or, with `None`, that it was novel) when its run is stored.
pub async fn insert_match(
    ex: impl sqlx::Executor<'_, Database = sqlx::Any>,
    finding_id: i64,
    run_id: i64,
    m: Option<&SignatureMatch>,
    now: i64,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO finding_matches (finding_id, run_id, signature_id, signature_name, confidence, matched_at_ms) VALUES ($1, $2, $3, $4, $5, $6)",
    )
    .bind(finding_id)
    .bind(run_id)
    .bind(m.and_then(|m| m.id))
    .bind(m.map(|m| m.name.as_str()))
    .bind(m.map(|m| m.confidence))
    .bind(now)
    .execute(ex)
    .await?;
    Ok(())
}
