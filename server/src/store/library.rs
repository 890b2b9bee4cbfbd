//! Store additions of issue 8: regression runs and their case results, the signature library
//! and the matches of findings against it. SQL only through bound parameters.

use serde::Serialize;
use sqlx::sqlite::{SqlitePool, SqliteRow};
use sqlx::{Row, SqliteExecutor};

use super::now_ms;
use crate::signatures::{SignatureKey, SignatureMatch};

// ---- signatures ----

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

fn signature_of(r: &SqliteRow) -> sqlx::Result<SignatureRow> {
    let dofs: String = r.try_get("dofs")?;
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
        dofs: serde_json::from_str(&dofs).unwrap_or_default(),
        region: r.try_get("region")?,
        azimuth_deg: r.try_get("azimuth_deg")?,
        offset_m: r.try_get("offset_m")?,
        created_at_ms: r.try_get("created_at_ms")?,
        updated_at_ms: r.try_get("updated_at_ms")?,
    })
}

/// Every signature, by id.
pub async fn signatures(ex: impl SqliteExecutor<'_>) -> sqlx::Result<Vec<SignatureRow>> {
    sqlx::query("SELECT * FROM signatures ORDER BY id").fetch_all(ex).await?.iter().map(signature_of).collect()
}

/// The library as matching needs it.
pub async fn signature_keys(ex: impl SqliteExecutor<'_>) -> sqlx::Result<Vec<SignatureKey>> {
    Ok(signatures(ex).await?.iter().map(SignatureRow::key).collect())
}

/// A signature by id.
pub async fn signature(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<SignatureRow>> {
    sqlx::query("SELECT * FROM signatures WHERE id = ?").bind(id).fetch_optional(pool).await?.as_ref().map(signature_of).transpose()
}

/// A signature by name.
pub async fn signature_named(pool: &SqlitePool, name: &str) -> sqlx::Result<Option<SignatureRow>> {
    sqlx::query("SELECT * FROM signatures WHERE name = ?").bind(name).fetch_optional(pool).await?.as_ref().map(signature_of).transpose()
}

/// Inserts a signature (`id`, times ignored); returns it as stored.
pub async fn insert_signature(pool: &SqlitePool, s: &SignatureRow) -> sqlx::Result<SignatureRow> {
    let now = now_ms();
    let row = sqlx::query(
        "INSERT INTO signatures (name, description, specimen_id, run_id, finding_id, frequency_hz, freq_lo_hz, freq_hi_hz, \
         damping_lo, damping_hi, dofs, region, azimuth_deg, offset_m, created_at_ms, updated_at_ms) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING *",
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
    .bind(serde_json::to_string(&s.dofs).unwrap_or_default())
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
pub async fn update_signature(pool: &SqlitePool, s: &SignatureRow) -> sqlx::Result<Option<SignatureRow>> {
    let row = sqlx::query(
        "UPDATE signatures SET name = ?, description = ?, specimen_id = ?, freq_lo_hz = ?, freq_hi_hz = ?, damping_lo = ?, \
         damping_hi = ?, dofs = ?, region = ?, azimuth_deg = ?, updated_at_ms = ? WHERE id = ? RETURNING *",
    )
    .bind(&s.name)
    .bind(&s.description)
    .bind(s.specimen_id)
    .bind(s.freq_band_hz[0])
    .bind(s.freq_band_hz[1])
    .bind(s.damping_range[0])
    .bind(s.damping_range[1])
    .bind(serde_json::to_string(&s.dofs).unwrap_or_default())
    .bind(&s.region)
    .bind(s.azimuth_deg)
    .bind(now_ms())
    .bind(s.id)
    .fetch_optional(pool)
    .await?;
    row.as_ref().map(signature_of).transpose()
}

/// Deletes a signature; false when there was none. Stored matches keep its name.
pub async fn delete_signature(pool: &SqlitePool, id: i64) -> sqlx::Result<bool> {
    Ok(sqlx::query("DELETE FROM signatures WHERE id = ?").bind(id).execute(pool).await?.rows_affected() == 1)
}

/// Records a finding's match (or, with `None`, that it was novel) when its run is stored.
pub async fn insert_match(
    ex: impl SqliteExecutor<'_>,
    finding_id: i64,
    run_id: i64,
    m: Option<&SignatureMatch>,
    now: i64,
) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO finding_matches (finding_id, run_id, signature_id, signature_name, confidence, matched_at_ms) VALUES (?, ?, ?, ?, ?, ?)",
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

// ---- regressions ----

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
    /// Each expected finding's relative error (for the median).
    #[serde(skip)]
    pub freq_errors: Vec<f64>,
}

fn case_of(r: &SqliteRow) -> sqlx::Result<CaseRow> {
    let arr = |k: &str| -> sqlx::Result<Vec<f64>> {
        let s: String = r.try_get(k)?;
        Ok(serde_json::from_str(&s).unwrap_or_default())
    };
    let freq_errors = arr("freq_errors")?;
    Ok(CaseRow {
        case: r.try_get("name")?,
        why: r.try_get("why")?,
        expected_verdict: r.try_get("expected_verdict")?,
        found_verdict: r.try_get("found_verdict")?,
        pass: r.try_get("pass")?,
        time_s: r.try_get("time_s")?,
        expected_freq_hz: arr("expected_freq_hz")?,
        found_freq_hz: arr("found_freq_hz")?,
        freq_error: freq_errors.iter().copied().reduce(f64::max),
        message: r.try_get("message")?,
        freq_errors,
    })
}

/// Stores one case's result (idempotent per position: a re-run after a restart overwrites).
pub async fn insert_case(pool: &SqlitePool, regression_id: i64, idx: usize, c: &CaseRow) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT OR REPLACE INTO regression_cases (regression_id, idx, name, why, expected_verdict, found_verdict, pass, time_s, \
         expected_freq_hz, found_freq_hz, freq_errors, message) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(regression_id)
    .bind(idx as i64)
    .bind(&c.case)
    .bind(&c.why)
    .bind(&c.expected_verdict)
    .bind(&c.found_verdict)
    .bind(c.pass)
    .bind(c.time_s)
    .bind(serde_json::to_string(&c.expected_freq_hz).unwrap_or_default())
    .bind(serde_json::to_string(&c.found_freq_hz).unwrap_or_default())
    .bind(serde_json::to_string(&c.freq_errors).unwrap_or_default())
    .bind(&c.message)
    .execute(pool)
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
    pub state: String,
    /// Software version that ran it.
    pub software_version: String,
    /// Creation time, ms since the epoch.
    pub created_at_ms: i64,
    /// Cases in the run.
    pub cases_total: i64,
}

fn regression_of(r: &SqliteRow) -> sqlx::Result<RegressionRow> {
    Ok(RegressionRow {
        id: r.try_get("id")?,
        job_id: r.try_get("job_id")?,
        state: r.try_get("state")?,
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
pub async fn regression(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<RegressionRow>> {
    sqlx::query(concat!(regression_select!(), " WHERE g.id = ?"))
        .bind(id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(regression_of)
        .transpose()
}

/// The regression of a job.
pub async fn regression_of_job(pool: &SqlitePool, job_id: i64) -> sqlx::Result<Option<RegressionRow>> {
    sqlx::query(concat!(regression_select!(), " WHERE g.job_id = ?"))
        .bind(job_id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(regression_of)
        .transpose()
}

/// Regressions, newest first, a page.
pub async fn regressions(pool: &SqlitePool, limit: i64, offset: i64) -> sqlx::Result<Vec<RegressionRow>> {
    sqlx::query(concat!(regression_select!(), " ORDER BY g.id DESC LIMIT ? OFFSET ?"))
        .bind(limit)
        .bind(offset)
        .fetch_all(pool)
        .await?
        .iter()
        .map(regression_of)
        .collect()
}

/// The cases a regression runs: its snapshot `[{name, text}]`.
pub async fn regression_cases_json(pool: &SqlitePool, id: i64) -> sqlx::Result<String> {
    sqlx::query("SELECT cases_json FROM regressions WHERE id = ?").bind(id).fetch_one(pool).await?.try_get(0)
}

/// The stored case results of a regression, in run order, with their positions.
pub async fn cases(pool: &SqlitePool, regression_id: i64) -> sqlx::Result<Vec<(usize, CaseRow)>> {
    let rows =
        sqlx::query("SELECT * FROM regression_cases WHERE regression_id = ? ORDER BY idx").bind(regression_id).fetch_all(pool).await?;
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
pub async fn case_history(pool: &SqlitePool, name: &str, limit: i64) -> sqlx::Result<Vec<CaseHistoryItem>> {
    let rows = sqlx::query(
        "SELECT c.regression_id, g.software_version, g.created_at_ms, c.pass, c.found_freq_hz FROM regression_cases c \
         JOIN regressions g ON g.id = c.regression_id WHERE c.name = ? ORDER BY c.regression_id DESC LIMIT ?",
    )
    .bind(name)
    .bind(limit)
    .fetch_all(pool)
    .await?;
    rows.iter()
        .map(|r| {
            let f: String = r.try_get("found_freq_hz")?;
            Ok(CaseHistoryItem {
                regression_id: r.try_get("regression_id")?,
                software_version: r.try_get("software_version")?,
                created_at_ms: r.try_get("created_at_ms")?,
                pass: r.try_get("pass")?,
                found_freq_hz: serde_json::from_str(&f).unwrap_or_default(),
            })
        })
        .collect()
}

/// Ends a regression job: `running -> succeeded | cancelled`, progress = cases done / total.
pub async fn finish_regression_job(pool: &SqlitePool, job_id: i64, state: &str, progress: f64) -> sqlx::Result<()> {
    sqlx::query("UPDATE jobs SET state = ?, progress = ?, finished_at_ms = ? WHERE id = ? AND state = 'running'")
        .bind(state)
        .bind(progress)
        .bind(now_ms())
        .bind(job_id)
        .execute(pool)
        .await?;
    Ok(())
}

/// A case result as stored.
pub fn case_row(r: &crate::regress::CaseResult) -> CaseRow {
    let verdict_name = |v: hexbench_analysis::VerdictKind| serde_json::to_value(v).ok().and_then(|v| v.as_str().map(str::to_owned));
    let freq_errors = match (&r.expected, &r.found) {
        (Some(e), Some(v)) => crate::regress::frequency_errors(e, v),
        _ => Vec::new(),
    };
    CaseRow {
        case: r.name.clone(),
        why: r.description.clone(),
        expected_verdict: r.expected.as_ref().and_then(|e| verdict_name(e.verdict)),
        found_verdict: r.found.as_ref().and_then(|v| verdict_name(v.verdict)),
        pass: r.pass,
        time_s: r.time_s,
        expected_freq_hz: r.expected.as_ref().map(|e| e.findings.iter().map(|f| f.frequency_hz).collect()).unwrap_or_default(),
        found_freq_hz: r.found.as_ref().map(|v| v.findings.iter().map(|f| f.frequency_hz).collect()).unwrap_or_default(),
        freq_error: freq_errors.iter().copied().reduce(f64::max),
        message: r.reasons.join("; "),
        freq_errors,
    }
}
