//! Findings of a run's verdict, with the signature match stored when the run was stored.

use hexbench_analysis::Finding;
use serde::Serialize;
use sqlx::Row;
use sqlx::any::AnyRow;
use sqlx::{AnyConnection, AnyPool};

use super::{from_json, name_of, now_ms, signatures, to_json};
use crate::signatures::SignatureMatch;

/// A finding row.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct FindingRow {
    /// Id.
    pub id: i64,
    /// Run.
    pub run_id: i64,
    /// Frequency in Hz.
    pub frequency_hz: f64,
    /// Strength in dB.
    pub strength_db: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// DOFs.
    pub dofs: Vec<String>,
    /// Legs.
    pub legs: Vec<u8>,
    /// `centre` / `offset`.
    pub region: String,
    /// Direction in degrees.
    pub azimuth_deg: f64,
    /// Distance from the centre in m.
    pub offset_m: Option<f64>,
    /// Onset time in s.
    pub onset_s: Option<f64>,
    /// Estimated part mass in kg.
    pub mass_kg: Option<f64>,
    /// Standard error of `mass_kg` in kg.
    pub mass_std_err_kg: Option<f64>,
    /// `new` / `shifted` / `vanished`.
    pub kind: String,
    /// Confidence in [0, 1].
    pub confidence: f64,
    /// The known fault it matches (`null`: none; see `novel`).
    pub signature: Option<SignatureMatch>,
    /// Whether it matches no signature of the library.
    pub novel: bool,
}

/// Findings of a run, by frequency, each with its signature match: the one stored when the
/// run was stored or, for runs stored before the library existed or with `rematch`, the
/// best match in the library as it is now.
pub async fn findings(pool: &AnyPool, run_id: i64, rematch: bool) -> sqlx::Result<Vec<FindingRow>> {
    let rows = sqlx::query(
        "SELECT f.*, m.finding_id AS m_finding, m.signature_id AS m_sig, m.signature_name AS m_name, m.confidence AS m_conf, \
         r.specimen_id AS run_specimen FROM findings f JOIN runs r ON r.id = f.run_id \
         LEFT JOIN finding_matches m ON m.finding_id = f.id WHERE f.run_id = $1 ORDER BY f.frequency_hz, f.id",
    )
    .bind(run_id)
    .fetch_all(pool)
    .await?;
    let mut library = None;
    let mut out = Vec::with_capacity(rows.len());
    for r in &rows {
        let mut row = finding_of(r)?;
        let stored: Option<i64> = r.try_get("m_finding")?;
        if stored.is_some() && !rematch {
            let name: Option<String> = r.try_get("m_name")?;
            row.signature = match name {
                Some(name) => Some(SignatureMatch {
                    id: r.try_get("m_sig")?,
                    name,
                    confidence: r.try_get::<Option<f64>, _>("m_conf")?.unwrap_or(0.0),
                }),
                None => None,
            };
        } else {
            if library.is_none() {
                library = Some(signatures::signature_keys(pool).await?);
            }
            let key = crate::signatures::FindingKey {
                frequency_hz: row.frequency_hz,
                damping_ratio: row.damping_ratio,
                dofs: &row.dofs,
                region: &row.region,
                azimuth_deg: row.azimuth_deg,
                specimen_id: r.try_get("run_specimen")?,
            };
            row.signature = crate::signatures::best_match(library.as_deref().unwrap_or_default(), &key);
        }
        row.novel = row.signature.is_none();
        out.push(row);
    }
    Ok(out)
}

/// One finding by id (without its match).
pub async fn finding(pool: &AnyPool, id: i64) -> sqlx::Result<Option<FindingRow>> {
    sqlx::query("SELECT * FROM findings WHERE id = $1").bind(id).fetch_optional(pool).await?.as_ref().map(finding_of).transpose()
}

fn finding_of(r: &AnyRow) -> sqlx::Result<FindingRow> {
    // Fields added after the findings table: from the stored finding itself (rows stored
    // before `detail_json` existed have none).
    let detail: Option<&str> = r.try_get("detail_json")?;
    let detail: serde_json::Value = detail.map(|d| from_json("detail_json", d)).transpose()?.unwrap_or_default();
    Ok(FindingRow {
        id: r.try_get("id")?,
        run_id: r.try_get("run_id")?,
        frequency_hz: r.try_get("frequency_hz")?,
        strength_db: r.try_get("strength_db")?,
        damping_ratio: r.try_get("damping_ratio")?,
        dofs: from_json("dofs", r.try_get("dofs")?)?,
        legs: from_json("legs", r.try_get("legs")?)?,
        region: r.try_get("region")?,
        azimuth_deg: r.try_get("azimuth_deg")?,
        offset_m: r.try_get("offset_m")?,
        onset_s: r.try_get("onset_s")?,
        mass_kg: r.try_get("mass_kg")?,
        mass_std_err_kg: detail.get("mass_std_err_kg").and_then(serde_json::Value::as_f64),
        kind: r.try_get("kind")?,
        confidence: r.try_get("confidence")?,
        signature: None,
        novel: true,
    })
}

/// Inserts a verdict's findings with their matches (`matches[i]` for `findings[i]`; `None`:
/// novel), inside the transaction that stores the run.
pub(crate) async fn insert_findings(
    tx: &mut AnyConnection,
    run_id: i64,
    findings: &[Finding],
    matches: &[Option<SignatureMatch>],
) -> sqlx::Result<()> {
    let now = now_ms();
    for (i, f) in findings.iter().enumerate() {
        let kind = serde_json::to_value(f.kind).map_err(|e| sqlx::Error::Encode(Box::new(e)))?;
        let kind =
            kind.get("type").and_then(|t| t.as_str()).ok_or_else(|| sqlx::Error::Encode("a finding kind without its type".into()))?;
        let finding_id: i64 = sqlx::query(
            "INSERT INTO findings (run_id, frequency_hz, strength_db, damping_ratio, dofs, legs, region, azimuth_deg, offset_m, \
             onset_s, mass_kg, kind, confidence, detail_json) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14) RETURNING id",
        )
        .bind(run_id)
        .bind(f.frequency_hz)
        .bind(f.strength_db)
        .bind(f.damping_ratio)
        .bind(to_json(&f.dofs)?)
        .bind(to_json(&f.legs)?)
        .bind(name_of(&f.location.region)?)
        .bind(f.location.azimuth_deg)
        .bind(f.location.offset_m)
        .bind(f.onset_s)
        .bind(f.mass_kg)
        .bind(kind)
        .bind(f.confidence)
        .bind(to_json(f)?)
        .fetch_one(&mut *tx)
        .await?
        .try_get("id")?;
        signatures::insert_match(&mut *tx, finding_id, run_id, matches.get(i).and_then(Option::as_ref), now).await?;
    }
    Ok(())
}
