//! Specimens (the objects under test) and their baseline runs.

use serde::{Deserialize, Serialize};
use sqlx::AnyPool;
use sqlx::Row;
use sqlx::any::AnyRow;

use super::{from_json, now_ms, to_json};

/// A specimen row.
#[derive(Debug, Clone, Serialize, Deserialize, utoipa::ToSchema)]
pub struct Specimen {
    /// Id.
    pub id: i64,
    /// Name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Mass in kg.
    pub mass_kg: f64,
    /// Centre of gravity in m, platform frame.
    pub cog_m: [f64; 3],
    /// Principal inertia in kg m^2.
    pub inertia_kg_m2: [f64; 3],
    /// Creation time, ms since the epoch.
    pub created_at_ms: i64,
}

fn specimen_of(r: &AnyRow) -> sqlx::Result<Specimen> {
    Ok(Specimen {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        description: r.try_get("description")?,
        mass_kg: r.try_get("mass_kg")?,
        cog_m: from_json("cog_m", r.try_get("cog_m")?)?,
        inertia_kg_m2: from_json("inertia_kg_m2", r.try_get("inertia_kg_m2")?)?,
        created_at_ms: r.try_get("created_at_ms")?,
    })
}

/// Inserts a specimen.
pub async fn insert_specimen(
    pool: &AnyPool,
    name: &str,
    description: &str,
    mass_kg: f64,
    cog: [f64; 3],
    inertia: [f64; 3],
) -> sqlx::Result<Specimen> {
    let now = now_ms();
    let id: i64 = sqlx::query(
        "INSERT INTO specimens (name, description, mass_kg, cog_m, inertia_kg_m2, created_at_ms) VALUES ($1, $2, $3, $4, $5, $6) RETURNING id",
    )
    .bind(name)
    .bind(description)
    .bind(mass_kg)
    .bind(to_json(&cog)?)
    .bind(to_json(&inertia)?)
    .bind(now)
    .fetch_one(pool)
    .await?
    .try_get("id")?;
    Ok(Specimen { id, name: name.into(), description: description.into(), mass_kg, cog_m: cog, inertia_kg_m2: inertia, created_at_ms: now })
}

/// A specimen by id.
pub async fn specimen(pool: &AnyPool, id: i64) -> sqlx::Result<Option<Specimen>> {
    sqlx::query("SELECT * FROM specimens WHERE id = $1").bind(id).fetch_optional(pool).await?.as_ref().map(specimen_of).transpose()
}

/// Specimens by id, a page.
pub async fn specimens(pool: &AnyPool, limit: i64, offset: i64) -> sqlx::Result<Vec<Specimen>> {
    sqlx::query("SELECT * FROM specimens ORDER BY id LIMIT $1 OFFSET $2")
        .bind(limit)
        .bind(offset)
        .fetch_all(pool)
        .await?
        .iter()
        .map(specimen_of)
        .collect()
}

/// Marks a run as a specimen's baseline (idempotent).
pub async fn add_baseline(pool: &AnyPool, specimen_id: i64, run_id: i64) -> sqlx::Result<()> {
    sqlx::query("INSERT INTO baselines (specimen_id, run_id, created_at_ms) VALUES ($1, $2, $3) ON CONFLICT DO NOTHING")
        .bind(specimen_id)
        .bind(run_id)
        .bind(now_ms())
        .execute(pool)
        .await?;
    Ok(())
}

/// Unmarks; false when it was not marked.
pub async fn remove_baseline(pool: &AnyPool, specimen_id: i64, run_id: i64) -> sqlx::Result<bool> {
    let r =
        sqlx::query("DELETE FROM baselines WHERE specimen_id = $1 AND run_id = $2").bind(specimen_id).bind(run_id).execute(pool).await?;
    Ok(r.rows_affected() == 1)
}

/// A specimen's baseline runs.
pub async fn baselines(pool: &AnyPool, specimen_id: i64) -> sqlx::Result<Vec<i64>> {
    let rows = sqlx::query("SELECT run_id FROM baselines WHERE specimen_id = $1 ORDER BY run_id").bind(specimen_id).fetch_all(pool).await?;
    rows.iter().map(|r| r.try_get("run_id")).collect()
}
