//! Regression runs (a snapshot of catalog cases run as one job) and their case results.

use serde::Serialize;
use sqlx::AnyPool;
use sqlx::Row;
use sqlx::any::AnyRow;

use super::{from_json, from_name, name_of, to_json};
use crate::job::JobState;

/// One case's stored result.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct CaseRow {
    /// Case name.
    pub case: String,
    /// Why the case is in the catalog.
    pub why: String,
    /// `pass` or `loose_part` (`null`: the case file was unreadable).
    pub expected_verdict: Option<String>,
    /// What was found (`null`: the case could not run).
    pub found_verdict: Option<String>,
    /// Whether the case passed.
    pub pass: bool,
    /// Wall time, in s.
    pub time_s: f64,
    /// Expected finding frequencies, in Hz.
    pub expected_freq_hz: Vec<f64>,
    /// Reported finding frequencies, in Hz.
    pub found_freq_hz: Vec<f64>,
    /// Largest relative frequency error of an expected finding against the nearest reported
    /// one (0.01 = 1 %); `null` when nothing was expected or nothing found.
    pub freq_error: Option<f64>,
    /// Why it failed (empty when it passed).
    pub message: String,
    /// The case job that ran it (`null`: a regression from before they fanned out into jobs).
    pub job_id: Option<i64>,
    /// The worker (`--worker-id`) that ran it, on PostgreSQL (`null`: not recorded, and always on
    /// SQLite).
    pub worker_id: Option<String>,
    /// Each expected finding's relative error (for the median).
    #[serde(skip)]
    pub freq_errors: Vec<f64>,
}

fn case_of(r: &AnyRow) -> sqlx::Result<CaseRow> {
    let arr = |k: &str| -> sqlx::Result<Vec<f64>> { from_json(k, r.try_get(k)?) };
    let freq_errors = arr("freq_errors")?;
    Ok(CaseRow {
        case: r.try_get("name")?,
        why: r.try_get("why")?,
        expected_verdict: r.try_get("expected_verdict")?,
        found_verdict: r.try_get("found_verdict")?,
        pass: r.try_get::<i64, _>("pass")? != 0,
        time_s: r.try_get("time_s")?,
        expected_freq_hz: arr("expected_freq_hz")?,
        found_freq_hz: arr("found_freq_hz")?,
        freq_error: freq_errors.iter().copied().reduce(f64::max),
        message: r.try_get("message")?,
        job_id: r.try_get("job_id")?,
        worker_id: r.try_get("case_worker_id")?,
        freq_errors,
    })
}

/// Stores one case's result, run by the case job `job_id` (idempotent per position: a re-run
/// after a restart overwrites).
pub(crate) async fn insert_case(
    ex: impl sqlx::Executor<'_, Database = sqlx::Any>,
    regression_id: i64,
    idx: usize,
    c: &CaseRow,
    job_id: i64,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO regression_cases (regression_id, idx, name, why, expected_verdict, found_verdict, pass, time_s, \
         expected_freq_hz, found_freq_hz, freq_errors, message, job_id) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13) \
         ON CONFLICT (regression_id, idx) DO UPDATE SET name = excluded.name, why = excluded.why, \
         expected_verdict = excluded.expected_verdict, found_verdict = excluded.found_verdict, pass = excluded.pass, \
         time_s = excluded.time_s, expected_freq_hz = excluded.expected_freq_hz, found_freq_hz = excluded.found_freq_hz, \
         freq_errors = excluded.freq_errors, message = excluded.message, job_id = excluded.job_id",
    )
    .bind(regression_id)
    .bind(idx as i64)
    .bind(&c.case)
    .bind(&c.why)
    .bind(&c.expected_verdict)
    .bind(&c.found_verdict)
    .bind(i64::from(c.pass))
    .bind(c.time_s)
    .bind(to_json(&c.expected_freq_hz)?)
    .bind(to_json(&c.found_freq_hz)?)
    .bind(to_json(&c.freq_errors)?)
    .bind(&c.message)
    .bind(job_id)
    .execute(ex)
    .await?;
    Ok(())
}

/// A regression run's row (without the aggregate figures).
#[derive(Debug, Clone)]
pub struct RegressionRow {
    /// Id.
    pub id: i64,
    /// Its job.
    pub job_id: i64,
    /// The job's state.
    pub state: JobState,
    /// Software version that ran it.
    pub software_version: String,
    /// Creation time, ms since the epoch.
    pub created_at_ms: i64,
    /// Cases in the run.
    pub cases_total: i64,
}

fn regression_of(r: &AnyRow) -> sqlx::Result<RegressionRow> {
    Ok(RegressionRow {
        id: r.try_get("id")?,
        job_id: r.try_get("job_id")?,
        state: from_name("state", r.try_get("state")?)?,
        software_version: r.try_get("software_version")?,
        created_at_ms: r.try_get("created_at_ms")?,
        cases_total: r.try_get("cases_total")?,
    })
}

macro_rules! regression_select {
    () => {
        "SELECT g.id, g.job_id, j.state, g.software_version, g.created_at_ms, g.cases_total FROM regressions g JOIN jobs j ON j.id = g.job_id"
    };
}

/// A regression by id.
pub async fn regression(pool: &AnyPool, id: i64) -> sqlx::Result<Option<RegressionRow>> {
    sqlx::query(concat!(regression_select!(), " WHERE g.id = $1"))
        .bind(id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(regression_of)
        .transpose()
}

/// The regression of a job.
pub async fn regression_of_job(pool: &AnyPool, job_id: i64) -> sqlx::Result<Option<RegressionRow>> {
    sqlx::query(concat!(regression_select!(), " WHERE g.job_id = $1"))
        .bind(job_id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(regression_of)
        .transpose()
}

/// Regressions, newest first, a page.
pub async fn regressions(pool: &AnyPool, limit: i64, offset: i64) -> sqlx::Result<Vec<RegressionRow>> {
    sqlx::query(concat!(regression_select!(), " ORDER BY g.id DESC LIMIT $1 OFFSET $2"))
        .bind(limit)
        .bind(offset)
        .fetch_all(pool)
        .await?
        .iter()
        .map(regression_of)
        .collect()
}

/// The cases a regression runs: its snapshot `[{name, text}]`.
pub async fn regression_cases_json(pool: &AnyPool, id: i64) -> sqlx::Result<String> {
    sqlx::query("SELECT cases_json FROM regressions WHERE id = $1").bind(id).fetch_one(pool).await?.try_get(0)
}

/// The stored case results of a regression, in run order, with their positions.
pub async fn cases(pool: &AnyPool, regression_id: i64) -> sqlx::Result<Vec<(usize, CaseRow)>> {
    let rows = sqlx::query(
        "SELECT c.*, j.worker_id AS case_worker_id FROM regression_cases c LEFT JOIN jobs j ON j.id = c.job_id \
             WHERE c.regression_id = $1 ORDER BY c.idx",
    )
    .bind(regression_id)
    .fetch_all(pool)
    .await?;
    rows.iter().map(|r| Ok((r.try_get::<i64, _>("idx")? as usize, case_of(r)?))).collect()
}

/// One entry of a case's history.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct CaseHistoryItem {
    /// The regression run.
    pub regression_id: i64,
    /// Software version that ran it.
    pub software_version: String,
    /// When the regression was submitted, ms since the epoch.
    pub created_at_ms: i64,
    /// Whether the case passed.
    pub pass: bool,
    /// Reported finding frequencies, in Hz.
    pub found_freq_hz: Vec<f64>,
}

/// A case's results across regression runs, newest first.
pub async fn case_history(pool: &AnyPool, name: &str, limit: i64) -> sqlx::Result<Vec<CaseHistoryItem>> {
    let rows = sqlx::query(
        "SELECT c.regression_id, g.software_version, g.created_at_ms, c.pass, c.found_freq_hz FROM regression_cases c \
         JOIN regressions g ON g.id = c.regression_id WHERE c.name = $1 ORDER BY c.regression_id DESC LIMIT $2",
    )
    .bind(name)
    .bind(limit)
    .fetch_all(pool)
    .await?;
    rows.iter()
        .map(|r| {
            Ok(CaseHistoryItem {
                regression_id: r.try_get("regression_id")?,
                software_version: r.try_get("software_version")?,
                created_at_ms: r.try_get("created_at_ms")?,
                pass: r.try_get::<i64, _>("pass")? != 0,
                found_freq_hz: from_json("found_freq_hz", r.try_get("found_freq_hz")?)?,
            })
        })
        .collect()
}

/// A case result as stored.
///
/// # Errors
/// A verdict that does not serialise to its name.
pub fn case_row(r: &crate::regress::CaseResult) -> sqlx::Result<CaseRow> {
    let verdict_name = |v: Option<hexbench_analysis::VerdictKind>| v.as_ref().map(name_of).transpose();
    let freq_errors = match (&r.expected, &r.found) {
        (Some(e), Some(v)) => crate::regress::frequency_errors(e, v),
        _ => Vec::new(),
    };
    Ok(CaseRow {
        case: r.name.clone(),
        why: r.description.clone(),
        expected_verdict: verdict_name(r.expected.as_ref().map(|e| e.verdict))?,
        found_verdict: verdict_name(r.found.as_ref().map(|v| v.verdict))?,
        pass: r.pass,
        time_s: r.time_s,
        expected_freq_hz: r.expected.as_ref().map(|e| e.findings.iter().map(|f| f.frequency_hz).collect()).unwrap_or_default(),
        found_freq_hz: r.found.as_ref().map(|v| v.findings.iter().map(|f| f.frequency_hz).collect()).unwrap_or_default(),
        freq_error: freq_errors.iter().copied().reduce(f64::max),
        message: r.reasons.join("; "),
        job_id: None,
        worker_id: None,
        freq_errors,
    })
}

/// Inserts a regression's row with its case snapshot (inside the transaction that inserts its
/// job); returns its id.
pub(crate) async fn insert_regression(
    ex: impl sqlx::Executor<'_, Database = sqlx::Any>,
    job_id: i64,
    total: usize,
    cases_json: &str,
    now: i64,
) -> sqlx::Result<i64> {
    sqlx::query(
        "INSERT INTO regressions (job_id, software_version, cases_json, cases_total, created_at_ms) VALUES ($1, $2, $3, $4, $5) RETURNING id",
    )
        .bind(job_id)
        .bind(crate::SOFTWARE_VERSION)
        .bind(cases_json)
        .bind(total as i64)
        .bind(now)
        .fetch_one(ex)
        .await?
        .try_get("id")
}

/// One case of a regression's snapshot (`cases_json`: `[{name, text}]`).
#[derive(Debug, Clone, serde::Deserialize)]
pub struct CaseSnapshot {
    /// The case's name.
    pub name: String,
    /// The case file's text.
    pub text: String,
}

/// The cases of a snapshot.
///
/// # Errors
/// A snapshot that is not `[{name, text}]` (a decode error naming `cases_json`).
pub fn snapshot(cases_json: &str) -> sqlx::Result<Vec<CaseSnapshot>> {
    from_json("cases_json", cases_json)
}

/// The case names of a snapshot, in run order.
///
/// # Errors
/// As [`snapshot`].
pub fn snapshot_names(cases_json: &str) -> sqlx::Result<Vec<String>> {
    Ok(snapshot(cases_json)?.into_iter().map(|c| c.name).collect())
}
