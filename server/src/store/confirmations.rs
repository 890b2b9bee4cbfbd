//! The confirmation measurements of a run (`confirmations`, `confirmation_channels`): each
//! narrow sweep's job, judgement and channels, stored in the run's transaction.

use hexbench_analysis::{Channel, Recording};
use serde::Serialize;
use sqlx::{AnyConnection, AnyPool, Row};

use super::codec;
use super::runs::Blob;

/// A confirmation measurement ready to store.
#[derive(Debug, Clone)]
pub struct NewConfirmation {
    /// The finding's frequency in the first sweep, in Hz.
    pub candidate_hz: f64,
    /// The confirmation's job spec (JSON).
    pub spec_json: String,
    /// Its rigid twin's seed.
    pub twin_seed: u64,
    /// Sample rate, in Hz.
    pub sample_rate_hz: f64,
    /// Samples per channel (0 when not measured).
    pub samples: usize,
    /// Whether it ran.
    pub measured: bool,
    /// Whether it found the finding again.
    pub confirmed: bool,
    /// The judgement (JSON), as the finding carries it.
    pub confirmation_json: String,
    /// Its channels, encoded ([`super::encode_channels`]).
    pub blobs: Vec<Blob>,
}

/// A stored confirmation measurement, without its channels.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct ConfirmationRow {
    /// Its index in the run, from 0 (the order of the findings it confirms).
    pub idx: i64,
    /// The finding's frequency in the first sweep, in Hz.
    pub candidate_hz: f64,
    /// The confirmation's job spec.
    #[schema(value_type = Object)]
    pub spec: serde_json::Value,
    /// Its rigid twin's noise seed (decimal text: a u64).
    pub twin_seed: String,
    /// Sample rate, in Hz.
    pub sample_rate_hz: f64,
    /// Samples per channel recorded (0 when not measured).
    pub samples: i64,
    /// Whether it ran.
    pub measured: bool,
    /// Whether it found the finding again.
    pub confirmed: bool,
    /// The judgement, as the finding carries it (`method`, `confirmed`, `frequency_hz`,
    /// `damping_ratio`, `mass_kg`, ...).
    #[schema(value_type = Object)]
    pub confirmation: serde_json::Value,
}

/// Stores a run's confirmations and their channels.
pub(super) async fn insert(tx: &mut AnyConnection, run_id: i64, confirmations: Vec<NewConfirmation>) -> sqlx::Result<()> {
    for (k, c) in confirmations.into_iter().enumerate() {
        sqlx::query(
            "INSERT INTO confirmations (run_id, idx, candidate_hz, spec_json, twin_seed, sample_rate_hz, samples, measured, confirmed, \
             confirmation_json) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10)",
        )
        .bind(run_id)
        .bind(k as i64)
        .bind(c.candidate_hz)
        .bind(c.spec_json)
        .bind(c.twin_seed.to_string())
        .bind(c.sample_rate_hz)
        .bind(c.samples as i64)
        .bind(i64::from(c.measured))
        .bind(i64::from(c.confirmed))
        .bind(c.confirmation_json)
        .execute(&mut *tx)
        .await?;
        super::runs::insert_blobs(
            tx,
            "INSERT INTO confirmation_channels (run_id, confirmation_idx, idx, kind, name, unit, data) VALUES ($1, $2, $3, $4, $5, $6, $7)",
            &[run_id, k as i64],
            c.blobs,
        )
        .await?;
    }
    Ok(())
}

/// A run's confirmations, in order.
pub async fn confirmations(pool: &AnyPool, run_id: i64) -> anyhow::Result<Vec<ConfirmationRow>> {
    let rows = sqlx::query(
        "SELECT idx, candidate_hz, spec_json, twin_seed, sample_rate_hz, samples, measured, confirmed, confirmation_json \
         FROM confirmations WHERE run_id = $1 ORDER BY idx",
    )
    .bind(run_id)
    .fetch_all(pool)
    .await?;
    rows.iter()
        .map(|r| {
            Ok(ConfirmationRow {
                idx: r.try_get("idx")?,
                candidate_hz: r.try_get("candidate_hz")?,
                spec: serde_json::from_str(&r.try_get::<String, _>("spec_json")?)?,
                twin_seed: r.try_get("twin_seed")?,
                sample_rate_hz: r.try_get("sample_rate_hz")?,
                samples: r.try_get("samples")?,
                measured: r.try_get::<i64, _>("measured")? != 0,
                confirmed: r.try_get::<i64, _>("confirmed")? != 0,
                confirmation: serde_json::from_str(&r.try_get::<String, _>("confirmation_json")?)?,
            })
        })
        .collect()
}

/// The recording of a run's confirmation `idx` (`None`: no such confirmation).
pub async fn recording(pool: &AnyPool, run_id: i64, idx: i64) -> anyhow::Result<Option<Recording>> {
    let Some(head) = sqlx::query("SELECT sample_rate_hz FROM confirmations WHERE run_id = $1 AND idx = $2")
        .bind(run_id)
        .bind(idx)
        .fetch_optional(pool)
        .await?
    else {
        return Ok(None);
    };
    let mut rec = Recording { sample_rate_hz: head.try_get("sample_rate_hz")?, channels: Vec::new(), commands: Vec::new() };
    let rows =
        sqlx::query("SELECT kind, name, unit, data FROM confirmation_channels WHERE run_id = $1 AND confirmation_idx = $2 ORDER BY idx")
            .bind(run_id)
            .bind(idx)
            .fetch_all(pool)
            .await?;
    for r in rows {
        let c = Channel::new(
            r.try_get::<String, _>("name")?,
            r.try_get::<String, _>("unit")?,
            codec::decode(&r.try_get::<Vec<u8>, _>("data")?)?,
        );
        if r.try_get::<String, _>("kind")? == "command" { rec.commands.push(c) } else { rec.channels.push(c) }
    }
    Ok(Some(rec))
}
