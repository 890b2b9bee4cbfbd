//! Studies (a randomized detection study run as a job, each draw a job of its own) and the
//! results of their draws.

use sqlx::any::AnyRow;
use sqlx::{AnyPool, Row};

use super::{from_json, from_name};
use crate::job::JobState;

/// A study's row, with its job's state and progress.
#[derive(Debug, Clone)]
pub struct StudyRow {
    /// Id.
    pub id: i64,
    /// Its job.
    pub job_id: i64,
    /// The job's state.
    pub state: JobState,
    /// The job's progress (draws ended / all).
    pub progress: f64,
    /// Software version that ran it.
    pub software_version: String,
    /// The study spec, every default filled in (JSON).
    pub spec_json: String,
    /// The study's seed.
    pub seed: u64,
    /// Draws in the study.
    pub draws_total: i64,
    /// Submission time, ms since the epoch.
    pub created_at_ms: i64,
    /// The job's start (its first draw's), ms since the epoch.
    pub started_at_ms: Option<i64>,
    /// The job's end, ms since the epoch.
    pub finished_at_ms: Option<i64>,
}

fn study_of(r: &AnyRow) -> sqlx::Result<StudyRow> {
    let seed: String = r.try_get("seed")?;
    Ok(StudyRow {
        id: r.try_get("id")?,
        job_id: r.try_get("job_id")?,
        state: from_name("state", r.try_get("state")?)?,
        progress: r.try_get("progress")?,
        software_version: r.try_get("software_version")?,
        spec_json: r.try_get("spec_json")?,
        seed: seed.parse().map_err(|e| sqlx::Error::ColumnDecode { index: "seed".into(), source: Box::new(e) })?,
        draws_total: r.try_get("draws_total")?,
        created_at_ms: r.try_get("created_at_ms")?,
        started_at_ms: r.try_get("started_at_ms")?,
        finished_at_ms: r.try_get("finished_at_ms")?,
    })
}

macro_rules! study_select {
    () => {
        "SELECT s.id, s.job_id, j.state, j.progress, s.software_version, s.spec_json, s.seed, s.draws_total, s.created_at_ms, \
         j.started_at_ms, j.finished_at_ms FROM studies s JOIN jobs j ON j.id = s.job_id"
    };
}

/// Inserts a study's row (inside the transaction that inserts its job); returns its id.
pub(crate) async fn insert_study(
    ex: impl sqlx::Executor<'_, Database = sqlx::Any>,
    job_id: i64,
    spec_json: &str,
    seed: u64,
    draws: usize,
    now: i64,
) -> sqlx::Result<i64> {
    sqlx::query(
        "INSERT INTO studies (job_id, software_version, spec_json, seed, draws_total, created_at_ms) VALUES ($1, $2, $3, $4, $5, $6) \
         RETURNING id",
    )
    .bind(job_id)
    .bind(crate::SOFTWARE_VERSION)
    .bind(spec_json)
    .bind(seed.to_string())
    .bind(draws as i64)
    .bind(now)
    .fetch_one(ex)
    .await?
    .try_get("id")
}

/// A study by id.
pub async fn study(pool: &AnyPool, id: i64) -> sqlx::Result<Option<StudyRow>> {
    sqlx::query(concat!(study_select!(), " WHERE s.id = $1")).bind(id).fetch_optional(pool).await?.as_ref().map(study_of).transpose()
}

/// The study of a job.
pub async fn study_of_job(pool: &AnyPool, job_id: i64) -> sqlx::Result<Option<StudyRow>> {
    sqlx::query(concat!(study_select!(), " WHERE s.job_id = $1"))
        .bind(job_id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(study_of)
        .transpose()
}

/// Studies, newest first, a page.
pub async fn studies(pool: &AnyPool, limit: i64, offset: i64) -> sqlx::Result<Vec<StudyRow>> {
    sqlx::query(concat!(study_select!(), " ORDER BY s.id DESC LIMIT $1 OFFSET $2"))
        .bind(limit)
        .bind(offset)
        .fetch_all(pool)
        .await?
        .iter()
        .map(study_of)
        .collect()
}

/// A stored draw.
#[derive(Debug, Clone)]
pub struct DrawRow {
    /// The draw's index.
    pub idx: usize,
    /// The draw job that ran it.
    pub job_id: Option<i64>,
    /// What became of it (JSON `DrawResult`); `None`: every attempt was refused.
    pub result_json: Option<String>,
    /// The refused attempts, with why.
    pub refused: Vec<String>,
}

/// The stored draws of a study, by index.
pub async fn draws(pool: &AnyPool, study_id: i64) -> sqlx::Result<Vec<DrawRow>> {
    sqlx::query("SELECT idx, job_id, result_json, refused_json FROM study_draws WHERE study_id = $1 ORDER BY idx")
        .bind(study_id)
        .fetch_all(pool)
        .await?
        .iter()
        .map(|r| {
            Ok(DrawRow {
                idx: r.try_get::<i64, _>("idx")? as usize,
                job_id: r.try_get("job_id")?,
                result_json: r.try_get("result_json")?,
                refused: from_json("refused_json", r.try_get("refused_json")?)?,
            })
        })
        .collect()
}

/// Draws stored of a study.
pub async fn draws_done(pool: &AnyPool, study_id: i64) -> sqlx::Result<i64> {
    sqlx::query("SELECT count(*) AS n FROM study_draws WHERE study_id = $1").bind(study_id).fetch_one(pool).await?.try_get("n")
}

/// Stores a draw's result (idempotent per index: a re-run after a restart overwrites).
pub(crate) async fn insert_draw(
    ex: impl sqlx::Executor<'_, Database = sqlx::Any>,
    study_id: i64,
    idx: usize,
    job_id: i64,
    result_json: Option<&str>,
    refused_json: &str,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO study_draws (study_id, idx, job_id, result_json, refused_json) VALUES ($1, $2, $3, $4, $5) \
         ON CONFLICT (study_id, idx) DO UPDATE SET job_id = excluded.job_id, result_json = excluded.result_json, \
         refused_json = excluded.refused_json",
    )
    .bind(study_id)
    .bind(idx as i64)
    .bind(job_id)
    .bind(result_json)
    .bind(refused_json)
    .execute(ex)
    .await?;
    Ok(())
}
