//! The SQLite store (sqlx): specimens, benches, jobs, runs with their binary channels,
//! spectra, findings and baselines. SQL only through bound parameters.

pub mod codec;
pub mod library;

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use hexbench_analysis::{Analysis, Channel, Recording};
use serde::{Deserialize, Serialize};
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous};
use sqlx::{Row, Sqlite, Transaction};

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64)
}

/// Opens (creating if missing) and migrates the database.
///
/// # Errors
/// When the file cannot be opened or a migration fails.
pub async fn open(path: &Path) -> anyhow::Result<SqlitePool> {
    let opts = SqliteConnectOptions::from_str("sqlite:")?
        .filename(path)
        .create_if_missing(true)
        .journal_mode(SqliteJournalMode::Wal)
        .synchronous(SqliteSynchronous::Full)
        .foreign_keys(true)
        .busy_timeout(Duration::from_secs(10));
    let pool = SqlitePoolOptions::new().max_connections(8).connect_with(opts).await?;
    sqlx::migrate!("../migrations").run(&pool).await?;
    Ok(pool)
}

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

fn specimen_of(r: &sqlx::sqlite::SqliteRow) -> sqlx::Result<Specimen> {
    let cog: String = r.try_get("cog_m")?;
    let inertia: String = r.try_get("inertia_kg_m2")?;
    Ok(Specimen {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        description: r.try_get("description")?,
        mass_kg: r.try_get("mass_kg")?,
        cog_m: serde_json::from_str(&cog).unwrap_or_default(),
        inertia_kg_m2: serde_json::from_str(&inertia).unwrap_or_default(),
        created_at_ms: r.try_get("created_at_ms")?,
    })
}

/// Inserts a specimen.
pub async fn insert_specimen(
    pool: &SqlitePool,
    name: &str,
    description: &str,
    mass_kg: f64,
    cog: [f64; 3],
    inertia: [f64; 3],
) -> sqlx::Result<Specimen> {
    let now = now_ms();
    let id: i64 = sqlx::query(
        "INSERT INTO specimens (name, description, mass_kg, cog_m, inertia_kg_m2, created_at_ms) VALUES (?, ?, ?, ?, ?, ?) RETURNING id",
    )
    .bind(name)
    .bind(description)
    .bind(mass_kg)
    .bind(serde_json::to_string(&cog).unwrap_or_default())
    .bind(serde_json::to_string(&inertia).unwrap_or_default())
    .bind(now)
    .fetch_one(pool)
    .await?
    .try_get("id")?;
    Ok(Specimen { id, name: name.into(), description: description.into(), mass_kg, cog_m: cog, inertia_kg_m2: inertia, created_at_ms: now })
}

/// A specimen by id.
pub async fn specimen(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<Specimen>> {
    sqlx::query("SELECT * FROM specimens WHERE id = ?").bind(id).fetch_optional(pool).await?.as_ref().map(specimen_of).transpose()
}

/// Specimens by id, a page.
pub async fn specimens(pool: &SqlitePool, limit: i64, offset: i64) -> sqlx::Result<Vec<Specimen>> {
    sqlx::query("SELECT * FROM specimens ORDER BY id LIMIT ? OFFSET ?")
        .bind(limit)
        .bind(offset)
        .fetch_all(pool)
        .await?
        .iter()
        .map(specimen_of)
        .collect()
}

/// A bench row.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct Bench {
    /// Id.
    pub id: i64,
    /// Unique name.
    pub name: String,
    /// `simulated` (a pool) or `physical` (one job at a time).
    pub kind: String,
    /// Model (`pneumatic`).
    pub model: String,
    /// Every model parameter.
    #[schema(value_type = Object)]
    pub params: serde_json::Value,
    /// Leg limits.
    #[schema(value_type = Object)]
    pub limits: serde_json::Value,
    /// How jobs run: `in_process` (the simulator in the service) or `network` (a real-time
    /// controller over the bench link).
    pub driver: String,
    /// The controller's `host:port` (network benches).
    pub addr: Option<String>,
    /// Abort limits (network benches; `null` = the defaults).
    #[schema(value_type = Option<Object>)]
    pub abort: Option<serde_json::Value>,
}

fn bench_of(r: &sqlx::sqlite::SqliteRow) -> sqlx::Result<Bench> {
    let p: String = r.try_get("params_json")?;
    let l: String = r.try_get("limits_json")?;
    Ok(Bench {
        id: r.try_get("id")?,
        name: r.try_get("name")?,
        kind: r.try_get("kind")?,
        model: r.try_get("model")?,
        params: serde_json::from_str(&p).unwrap_or_default(),
        limits: serde_json::from_str(&l).unwrap_or_default(),
        driver: r.try_get("driver")?,
        addr: r.try_get("addr")?,
        abort: r.try_get::<Option<String>, _>("abort_json")?.and_then(|a| serde_json::from_str(&a).ok()),
    })
}

/// Registers (or updates, by name) a networked bench; returns its id.
pub async fn upsert_network_bench(
    pool: &SqlitePool,
    name: &str,
    model: &str,
    addr: &str,
    abort: &crate::link::AbortConfig,
) -> sqlx::Result<i64> {
    let abort_json = serde_json::to_string(abort).unwrap_or_default();
    sqlx::query(
        "INSERT INTO benches (name, kind, model, params_json, limits_json, driver, addr, abort_json) \
         VALUES (?, 'physical', ?, '{}', '{\"from\": \"handshake\"}', 'network', ?, ?) \
         ON CONFLICT (name) DO UPDATE SET kind = 'physical', model = excluded.model, driver = 'network', addr = excluded.addr, \
         abort_json = excluded.abort_json",
    )
    .bind(name)
    .bind(model)
    .bind(addr)
    .bind(&abort_json)
    .execute(pool)
    .await?;
    sqlx::query("SELECT id FROM benches WHERE name = ?").bind(name).fetch_one(pool).await?.try_get("id")
}

/// Makes sure the default simulated bench exists; returns its id.
pub async fn ensure_sim_bench(pool: &SqlitePool) -> anyhow::Result<i64> {
    let params = hexbench_sim::pneumatic::PneumaticParams::default();
    let bench = hexbench_sim::pneumatic::PneumaticBench::new(params)?;
    let l = bench.leg_limits();
    let limits = serde_json::json!({
        "min_length_m": l.min_length_m, "max_length_m": l.max_length_m,
        "debug": format!("{l:?}"),
    });
    sqlx::query(
        "INSERT INTO benches (name, kind, model, params_json, limits_json) VALUES ('sim-pneumatic', 'simulated', 'pneumatic', ?, ?) \
         ON CONFLICT (name) DO NOTHING",
    )
    .bind(serde_json::to_string(&params)?)
    .bind(limits.to_string())
    .execute(pool)
    .await?;
    Ok(sqlx::query("SELECT id FROM benches WHERE name = 'sim-pneumatic'").fetch_one(pool).await?.try_get("id")?)
}

/// Every bench.
pub async fn benches(pool: &SqlitePool) -> sqlx::Result<Vec<Bench>> {
    sqlx::query("SELECT * FROM benches ORDER BY id").fetch_all(pool).await?.iter().map(bench_of).collect()
}

/// A bench by id.
pub async fn bench(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<Bench>> {
    sqlx::query("SELECT * FROM benches WHERE id = ?").bind(id).fetch_optional(pool).await?.as_ref().map(bench_of).transpose()
}

/// What a job does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum JobKind {
    /// One test: simulate the job spec, get its baseline, analyse.
    Simulation,
    /// A regression run: cases of the fault catalog, each judged against its expectation.
    Regression,
}

impl JobKind {
    /// The name stored in `jobs.kind`.
    pub fn as_str(self) -> &'static str {
        match self {
            JobKind::Simulation => "simulation",
            JobKind::Regression => "regression",
        }
    }
}

/// A job row.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct JobRow {
    /// Id.
    pub id: i64,
    /// `simulation` or `regression`.
    pub kind: JobKind,
    /// `queued`, `running`, `succeeded`, `failed`, `cancelled` or `interrupted`.
    pub state: String,
    /// Higher runs first; FIFO within a priority.
    pub priority: i64,
    /// The job spec.
    #[schema(value_type = Object)]
    pub spec: serde_json::Value,
    /// Specimen.
    pub specimen_id: Option<i64>,
    /// Bench.
    pub bench_id: i64,
    /// How the bench runs the job: `in_process` (simulator) or `network` (a real-time
    /// controller over the bench link).
    pub bench_driver: Option<String>,
    /// `rigid_twin`, `run` or `specimen_baseline`.
    pub baseline_kind: String,
    /// The baseline run for `run`.
    pub baseline_run_id: Option<i64>,
    /// Times started.
    pub attempts: i64,
    /// Times found running after a crash.
    pub interruptions: i64,
    /// Fraction done, 0..=1.
    pub progress: f64,
    /// Estimated seconds left while running.
    pub eta_s: Option<f64>,
    /// Why it failed.
    pub error: Option<String>,
    /// `pass` or `loose_part` when succeeded.
    pub verdict: Option<String>,
    /// The run it recorded.
    pub run_id: Option<i64>,
    /// Times, ms since the epoch.
    pub created_at_ms: i64,
    /// Start of the last attempt.
    pub started_at_ms: Option<i64>,
    /// End.
    pub finished_at_ms: Option<i64>,
}

fn job_of(r: &sqlx::sqlite::SqliteRow) -> sqlx::Result<JobRow> {
    let spec: String = r.try_get("spec_json")?;
    let kind: String = r.try_get("kind")?;
    Ok(JobRow {
        id: r.try_get("id")?,
        kind: if kind == "regression" { JobKind::Regression } else { JobKind::Simulation },
        state: r.try_get("state")?,
        priority: r.try_get("priority")?,
        spec: serde_json::from_str(&spec).unwrap_or_default(),
        specimen_id: r.try_get("specimen_id")?,
        bench_id: r.try_get("bench_id")?,
        bench_driver: r.try_get::<Option<String>, _>("bench_driver").ok().flatten(),
        baseline_kind: r.try_get("baseline_kind")?,
        baseline_run_id: r.try_get("baseline_run_id")?,
        attempts: r.try_get("attempts")?,
        interruptions: r.try_get("interruptions")?,
        progress: r.try_get("progress")?,
        eta_s: None,
        error: r.try_get("error")?,
        verdict: r.try_get("verdict")?,
        run_id: r.try_get("run_id")?,
        created_at_ms: r.try_get("created_at_ms")?,
        started_at_ms: r.try_get("started_at_ms")?,
        finished_at_ms: r.try_get("finished_at_ms")?,
    })
}

/// A new job's fields.
#[derive(Debug, Clone)]
pub struct NewJob {
    /// What it does.
    pub kind: JobKind,
    /// For a regression: the cases it runs, a JSON array `[{name, text}]` (stored with its
    /// `regressions` row, created in the same transaction as the job).
    pub regression_cases: Option<(usize, String)>,
    /// Canonical spec JSON.
    pub spec_json: String,
    /// Priority.
    pub priority: i64,
    /// Specimen.
    pub specimen_id: Option<i64>,
    /// Bench.
    pub bench_id: i64,
    /// Baseline kind.
    pub baseline_kind: &'static str,
    /// Baseline run.
    pub baseline_run_id: Option<i64>,
}

/// Inserts a queued job (and, for a regression, its `regressions` row in the same transaction).
pub async fn insert_job(pool: &SqlitePool, j: &NewJob) -> sqlx::Result<JobRow> {
    let mut tx = pool.begin().await?;
    let now = now_ms();
    let row = sqlx::query(
        "INSERT INTO jobs (kind, state, priority, spec_json, specimen_id, bench_id, baseline_kind, baseline_run_id, created_at_ms) \
         VALUES (?, 'queued', ?, ?, ?, ?, ?, ?, ?) RETURNING *",
    )
    .bind(j.kind.as_str())
    .bind(j.priority)
    .bind(&j.spec_json)
    .bind(j.specimen_id)
    .bind(j.bench_id)
    .bind(j.baseline_kind)
    .bind(j.baseline_run_id)
    .bind(now)
    .fetch_one(&mut *tx)
    .await?;
    let job = job_of(&row)?;
    if let Some((total, cases)) = &j.regression_cases {
        sqlx::query("INSERT INTO regressions (job_id, software_version, cases_json, cases_total, created_at_ms) VALUES (?, ?, ?, ?, ?)")
            .bind(job.id)
            .bind(crate::SOFTWARE_VERSION)
            .bind(cases)
            .bind(*total as i64)
            .bind(now)
            .execute(&mut *tx)
            .await?;
    }
    tx.commit().await?;
    Ok(job)
}

/// A job by id.
pub async fn job(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<JobRow>> {
    sqlx::query("SELECT jobs.*, (SELECT driver FROM benches b WHERE b.id = jobs.bench_id) AS bench_driver FROM jobs WHERE id = ?")
        .bind(id)
        .fetch_optional(pool)
        .await?
        .as_ref()
        .map(job_of)
        .transpose()
}

/// Job list filter.
#[derive(Debug, Clone, Default)]
pub struct JobFilter {
    /// Only this state.
    pub state: Option<String>,
    /// Only this specimen.
    pub specimen_id: Option<i64>,
    /// Only this verdict.
    pub verdict: Option<String>,
}

/// A page of jobs (newest first) and the total matching.
pub async fn jobs(pool: &SqlitePool, f: &JobFilter, limit: i64, offset: i64) -> sqlx::Result<(Vec<JobRow>, i64)> {
    let rows = sqlx::query(
        "SELECT jobs.*, (SELECT driver FROM benches b WHERE b.id = jobs.bench_id) AS bench_driver FROM jobs WHERE (?1 IS NULL OR state = ?1) AND (?2 IS NULL OR specimen_id = ?2) AND (?3 IS NULL OR verdict = ?3) \
         ORDER BY id DESC LIMIT ?4 OFFSET ?5",
    )
    .bind(&f.state)
    .bind(f.specimen_id)
    .bind(&f.verdict)
    .bind(limit)
    .bind(offset)
    .fetch_all(pool)
    .await?;
    let total: i64 = sqlx::query(
        "SELECT count(*) AS n FROM jobs WHERE (?1 IS NULL OR state = ?1) AND (?2 IS NULL OR specimen_id = ?2) AND (?3 IS NULL OR verdict = ?3)",
    )
    .bind(&f.state)
    .bind(f.specimen_id)
    .bind(&f.verdict)
    .fetch_one(pool)
    .await?
    .try_get("n")?;
    Ok((rows.iter().map(job_of).collect::<sqlx::Result<_>>()?, total))
}

/// Ids of queued jobs with their priority, oldest first.
pub async fn queued_jobs(pool: &SqlitePool) -> sqlx::Result<Vec<(i64, i64, i64)>> {
    let rows = sqlx::query("SELECT id, priority, bench_id FROM jobs WHERE state = 'queued' ORDER BY id").fetch_all(pool).await?;
    rows.iter().map(|r| Ok((r.try_get("id")?, r.try_get("priority")?, r.try_get("bench_id")?))).collect()
}

/// Job counts per state.
pub async fn job_counts(pool: &SqlitePool) -> sqlx::Result<Vec<(String, i64)>> {
    let rows = sqlx::query("SELECT state, count(*) AS n FROM jobs GROUP BY state").fetch_all(pool).await?;
    rows.iter().map(|r| Ok((r.try_get("state")?, r.try_get("n")?))).collect()
}

/// Restart recovery: every job left `running` by a crash becomes `interrupted`; then an
/// interrupted job started only once is re-queued, one started twice fails. Returns
/// (re-queued, failed).
pub async fn recover_interrupted(pool: &SqlitePool) -> sqlx::Result<(u64, u64)> {
    let mut tx = pool.begin().await?;
    sqlx::query("UPDATE jobs SET state = 'interrupted', interruptions = interruptions + 1 WHERE state = 'running'")
        .execute(&mut *tx)
        .await?;
    let requeued = sqlx::query("UPDATE jobs SET state = 'queued', progress = 0 WHERE state = 'interrupted' AND attempts < 2")
        .execute(&mut *tx)
        .await?
        .rows_affected();
    let failed = sqlx::query(
        "UPDATE jobs SET state = 'failed', error = 'interrupted by a server restart twice; not re-queued again', finished_at_ms = ? \
         WHERE state = 'interrupted'",
    )
    .bind(now_ms())
    .execute(&mut *tx)
    .await?
    .rows_affected();
    tx.commit().await?;
    Ok((requeued, failed))
}

/// `queued -> running` (only from queued); false when the job was not queued any more.
pub async fn start_job(pool: &SqlitePool, id: i64) -> sqlx::Result<bool> {
    let r = sqlx::query(
        "UPDATE jobs SET state = 'running', attempts = attempts + 1, started_at_ms = ?, progress = 0 WHERE id = ? AND state = 'queued'",
    )
    .bind(now_ms())
    .bind(id)
    .execute(pool)
    .await?;
    Ok(r.rows_affected() == 1)
}

/// `queued -> cancelled`; false when it was not queued.
pub async fn cancel_queued(pool: &SqlitePool, id: i64) -> sqlx::Result<bool> {
    let r = sqlx::query("UPDATE jobs SET state = 'cancelled', finished_at_ms = ? WHERE id = ? AND state = 'queued'")
        .bind(now_ms())
        .bind(id)
        .execute(pool)
        .await?;
    Ok(r.rows_affected() == 1)
}

/// `running -> failed`.
pub async fn fail_job(pool: &SqlitePool, id: i64, error: &str) -> sqlx::Result<()> {
    sqlx::query("UPDATE jobs SET state = 'failed', error = ?, finished_at_ms = ? WHERE id = ? AND state = 'running'")
        .bind(error)
        .bind(now_ms())
        .bind(id)
        .execute(pool)
        .await?;
    Ok(())
}

/// Everything a finished (or cancelled) job stores, written in one transaction together with
/// the job's final state, so nothing is half-visible.
#[derive(Debug)]
pub struct RunRecord<'a> {
    /// Job.
    pub job_id: i64,
    /// Specimen.
    pub specimen_id: Option<i64>,
    /// Seed.
    pub seed: u64,
    /// Canonical spec with every parameter.
    pub spec_json: String,
    /// Bench parameters.
    pub bench_params_json: String,
    /// Baseline description.
    pub baseline_json: String,
    /// The recording.
    pub recording: &'a Recording,
    /// Whether the run reached its end.
    pub completed: bool,
    /// The analysis, if any.
    pub analysis: Option<&'a Analysis>,
    /// The summary JSON.
    pub summary: serde_json::Value,
    /// Final job state: `succeeded`, `cancelled`, or `failed` (a partial run: link lost, abort).
    pub final_state: &'static str,
    /// Why it failed (with `final_state == "failed"`).
    pub error: Option<String>,
    /// The verdict of a run that has no analysis (a positioning job: `pass` or
    /// `out_of_tolerance`); ignored when `analysis` is set.
    pub verdict: Option<String>,
}

/// Encodes the channels (CPU work: call from a blocking thread), returns (kind, name, unit, blob).
/// With the bench's hexapod, the pose channels are stored as FK residuals of the legs
/// (encoding 3: exact whatever the prediction, since the residual holds every differing bit).
pub fn encode_channels(
    rec: &Recording,
    steps: &dyn Fn(&str) -> Option<f64>,
    hex: Option<&hexbench_sim::Hexapod>,
) -> Vec<(&'static str, String, String, Vec<u8>)> {
    let enc = |kind: &'static str, c: &Channel| (kind, c.name.clone(), c.unit.clone(), codec::encode(&c.samples, steps(&c.name)));
    let mut out: Vec<_> = rec.channels.iter().map(|c| enc("measured", c)).chain(rec.commands.iter().map(|c| enc("command", c))).collect();
    if let Some(hex) = hex
        && let Some(legs) = six(rec, |k| format!("leg_{}", k + 1))
        && let Some(pose) = six(rec, |k| codec::POSE[k].to_owned())
        && let Some(blobs) = codec::encode_pose(hex, &legs, &pose)
    {
        for (k, blob) in blobs.into_iter().enumerate() {
            if let Some(slot) = out.iter_mut().find(|c| c.0 == "measured" && c.1 == codec::POSE[k])
                && blob.len() < slot.3.len()
            {
                slot.3 = blob;
            }
        }
    }
    out
}

fn six(rec: &Recording, name: impl Fn(usize) -> String) -> Option<[&[f64]; 6]> {
    let mut out: [&[f64]; 6] = [&[]; 6];
    for (k, slot) in out.iter_mut().enumerate() {
        *slot = rec.channel(&name(k))?.samples.as_slice();
    }
    Some(out)
}

/// Stores a run with its channels, spectra and findings, and moves the job to its final state.
/// Returns the run id.
pub async fn store_run(pool: &SqlitePool, r: &RunRecord<'_>, blobs: Vec<(&'static str, String, String, Vec<u8>)>) -> sqlx::Result<i64> {
    let mut tx: Transaction<'_, Sqlite> = pool.begin().await?;
    let bytes: usize = blobs.iter().map(|b| b.3.len()).sum();
    let verdict = r.analysis.map(|a| serde_json::to_value(a.verdict.verdict).ok().and_then(|v| v.as_str().map(str::to_owned)));
    let verdict = verdict.flatten().or_else(|| r.verdict.clone());
    let run_id: i64 = sqlx::query(
        "INSERT INTO runs (job_id, specimen_id, software_version, seed, spec_json, bench_params_json, baseline_json, sample_rate_hz, \
         samples, completed, verdict, confidence, summary_json, stored_bytes, created_at_ms) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
    )
    .bind(r.job_id)
    .bind(r.specimen_id)
    .bind(crate::SOFTWARE_VERSION)
    .bind(r.seed.to_string())
    .bind(&r.spec_json)
    .bind(&r.bench_params_json)
    .bind(&r.baseline_json)
    .bind(r.recording.sample_rate_hz)
    .bind(r.recording.len() as i64)
    .bind(r.completed)
    .bind(&verdict)
    .bind(r.analysis.map(|a| a.verdict.confidence))
    .bind(r.summary.to_string())
    .bind(bytes as i64)
    .bind(now_ms())
    .fetch_one(&mut *tx)
    .await?
    .try_get("id")?;
    for (idx, (kind, name, unit, blob)) in blobs.into_iter().enumerate() {
        sqlx::query("INSERT INTO channels (run_id, idx, kind, name, unit, data) VALUES (?, ?, ?, ?, ?, ?)")
            .bind(run_id)
            .bind(idx as i64)
            .bind(kind)
            .bind(name)
            .bind(unit)
            .bind(blob)
            .execute(&mut *tx)
            .await?;
    }
    if let Some(a) = r.analysis {
        // One statement per channel: the points go in as one bound JSON array.
        for c in &a.channels {
            let points: Vec<(usize, [f64; 4])> = a
                .freq_hz
                .iter()
                .enumerate()
                .filter_map(|(i, f)| {
                    let p = [*f, *c.run_magnitude.get(i)?, *c.baseline_magnitude.get(i)?, *c.ratio_magnitude.get(i)?];
                    p.iter().all(|v| v.is_finite()).then_some((i, p))
                })
                .collect();
            sqlx::query(
                "INSERT INTO spectra (run_id, channel, idx, freq_hz, run_magnitude, baseline_magnitude, ratio_magnitude) \
                 SELECT ?1, ?2, json_extract(value, '$[0]'), json_extract(value, '$[1][0]'), json_extract(value, '$[1][1]'), \
                 json_extract(value, '$[1][2]'), json_extract(value, '$[1][3]') FROM json_each(?3)",
            )
            .bind(run_id)
            .bind(&c.name)
            .bind(serde_json::to_string(&points).unwrap_or_default())
            .execute(&mut *tx)
            .await?;
        }
        let library = library::signature_keys(&mut *tx).await?;
        let now = now_ms();
        for f in &a.verdict.findings {
            let kind = serde_json::to_value(f.kind).ok().and_then(|v| v.get("type").and_then(|t| t.as_str()).map(str::to_owned));
            let region = serde_json::to_value(f.location.region).ok().and_then(|v| v.as_str().map(str::to_owned));
            let finding_id: i64 = sqlx::query(
                "INSERT INTO findings (run_id, frequency_hz, strength_db, damping_ratio, dofs, legs, region, azimuth_deg, offset_m, \
                 onset_s, mass_kg, kind, confidence, detail_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
            )
            .bind(run_id)
            .bind(f.frequency_hz)
            .bind(f.strength_db)
            .bind(f.damping_ratio)
            .bind(serde_json::to_string(&f.dofs).unwrap_or_default())
            .bind(serde_json::to_string(&f.legs).unwrap_or_default())
            .bind(region.clone().unwrap_or_default())
            .bind(f.location.azimuth_deg)
            .bind(f.location.offset_m)
            .bind(f.onset_s)
            .bind(f.mass_kg)
            .bind(kind.unwrap_or_default())
            .bind(f.confidence)
            .bind(serde_json::to_string(f).unwrap_or_default())
            .fetch_one(&mut *tx)
            .await?
            .try_get("id")?;
            // Matched against the library as it is now; the match is kept as history.
            let region = region.unwrap_or_default();
            let key = crate::signatures::FindingKey {
                frequency_hz: f.frequency_hz,
                damping_ratio: f.damping_ratio,
                dofs: &f.dofs,
                region: &region,
                azimuth_deg: f.location.azimuth_deg,
                specimen_id: r.specimen_id,
            };
            let m = crate::signatures::best_match(&library, &key);
            library::insert_match(&mut *tx, finding_id, run_id, m.as_ref(), now).await?;
        }
    }
    sqlx::query("UPDATE jobs SET state = ?, run_id = ?, verdict = ?, progress = ?, finished_at_ms = ?, error = ? WHERE id = ?")
        .bind(r.final_state)
        .bind(run_id)
        .bind(&verdict)
        .bind(if r.final_state == "succeeded" { 1.0 } else { 0.0 })
        .bind(now_ms())
        .bind(&r.error)
        .bind(r.job_id)
        .execute(&mut *tx)
        .await?;
    tx.commit().await?;
    Ok(run_id)
}

/// A run's summary row.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct RunRow {
    /// Id.
    pub id: i64,
    /// The job that recorded it.
    pub job_id: i64,
    /// Specimen.
    pub specimen_id: Option<i64>,
    /// Software version that recorded it.
    pub software_version: String,
    /// Noise seed (decimal; a u64).
    pub seed: String,
    /// The job spec with every bench parameter.
    #[schema(value_type = Object)]
    pub spec: serde_json::Value,
    /// Every bench model parameter.
    #[schema(value_type = Object)]
    pub bench_params: serde_json::Value,
    /// What it was compared against.
    #[schema(value_type = Object)]
    pub baseline: serde_json::Value,
    /// Sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Samples per channel.
    pub samples: i64,
    /// False when cancelled: the samples so far.
    pub completed: bool,
    /// `pass` / `loose_part`.
    pub verdict: Option<String>,
    /// Confidence of the verdict.
    pub confidence: Option<f64>,
    /// Summary (verdict, findings, timing, stats).
    #[schema(value_type = Object)]
    pub summary: serde_json::Value,
    /// Bytes of channel blobs stored.
    pub stored_bytes: i64,
    /// Creation time, ms since the epoch.
    pub created_at_ms: i64,
}

fn run_of(r: &sqlx::sqlite::SqliteRow) -> sqlx::Result<RunRow> {
    let j = |k: &str| -> sqlx::Result<serde_json::Value> {
        let s: String = r.try_get(k)?;
        Ok(serde_json::from_str(&s).unwrap_or_default())
    };
    Ok(RunRow {
        id: r.try_get("id")?,
        job_id: r.try_get("job_id")?,
        specimen_id: r.try_get("specimen_id")?,
        software_version: r.try_get("software_version")?,
        seed: r.try_get("seed")?,
        spec: j("spec_json")?,
        bench_params: j("bench_params_json")?,
        baseline: j("baseline_json")?,
        sample_rate_hz: r.try_get("sample_rate_hz")?,
        samples: r.try_get("samples")?,
        completed: r.try_get("completed")?,
        verdict: r.try_get("verdict")?,
        confidence: r.try_get("confidence")?,
        summary: j("summary_json")?,
        stored_bytes: r.try_get("stored_bytes")?,
        created_at_ms: r.try_get("created_at_ms")?,
    })
}

/// A run by id.
pub async fn run(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<RunRow>> {
    sqlx::query("SELECT * FROM runs WHERE id = ?").bind(id).fetch_optional(pool).await?.as_ref().map(run_of).transpose()
}

/// A run's stored channels, decoded: (kind, name, unit, samples).
pub async fn run_channels(pool: &SqlitePool, id: i64) -> anyhow::Result<Vec<(String, String, String, Vec<f64>)>> {
    let rows = sqlx::query("SELECT kind, name, unit, data FROM channels WHERE run_id = ? ORDER BY idx").bind(id).fetch_all(pool).await?;
    let mut out = Vec::with_capacity(rows.len());
    let mut residuals: Vec<(usize, Vec<u8>)> = Vec::new();
    for r in rows {
        let data: Vec<u8> = r.try_get("data")?;
        let samples = if codec::is_pose_residual(&data) {
            residuals.push((out.len(), data));
            Vec::new()
        } else {
            codec::decode(&data)?
        };
        out.push((r.try_get("kind")?, r.try_get("name")?, r.try_get("unit")?, samples));
    }
    if !residuals.is_empty() {
        // The stored spec holds every bench parameter: the kinematics of whichever bench ran it.
        let spec: String = sqlx::query("SELECT spec_json FROM runs WHERE id = ?").bind(id).fetch_one(pool).await?.try_get(0)?;
        let bench = serde_json::from_str::<hexbench_sim::JobSpec>(&spec)?.bench.build()?;
        let find = |name: &str| out.iter().position(|c: &(String, String, String, Vec<f64>)| c.1 == name);
        let mut legs_idx = [0usize; 6];
        let mut blob_of: [Option<usize>; 6] = [None; 6];
        for k in 0..6 {
            legs_idx[k] = find(&format!("leg_{}", k + 1)).ok_or_else(|| anyhow::anyhow!("run {id}: pose residuals without legs"))?;
            let at = find(codec::POSE[k]).ok_or_else(|| anyhow::anyhow!("run {id}: missing pose channel"))?;
            blob_of[k] = residuals.iter().position(|(i, _)| *i == at);
        }
        let blobs: Option<Vec<&[u8]>> = blob_of.iter().map(|b| b.map(|j| residuals[j].1.as_slice())).collect();
        let blobs = blobs.ok_or_else(|| anyhow::anyhow!("run {id}: pose channels partly residuals"))?;
        let legs: [&[f64]; 6] = std::array::from_fn(|k| out[legs_idx[k]].3.as_slice());
        let refs: [&[u8]; 6] = std::array::from_fn(|k| blobs[k]);
        let pose = codec::decode_pose(bench.hexapod(), &legs, &refs)?;
        let at: Vec<Option<usize>> = (0..6).map(|k| find(codec::POSE[k])).collect();
        for (k, samples) in pose.into_iter().enumerate() {
            if let Some(at) = at[k] {
                out[at].3 = samples;
            }
        }
    }
    Ok(out)
}

/// A run's recording.
pub async fn recording(pool: &SqlitePool, run_id: i64, sample_rate_hz: f64) -> anyhow::Result<Recording> {
    let mut rec = Recording { sample_rate_hz, channels: Vec::new(), commands: Vec::new() };
    for (kind, name, unit, samples) in run_channels(pool, run_id).await? {
        let c = Channel::new(name, unit, samples);
        if kind == "command" { rec.commands.push(c) } else { rec.channels.push(c) }
    }
    Ok(rec)
}

/// One spectrum point.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct SpectrumPoint {
    /// Frequency in Hz.
    pub freq_hz: f64,
    /// |FRF| of the run.
    pub run_magnitude: f64,
    /// |FRF| of the baseline.
    pub baseline_magnitude: f64,
    /// |H_run / H_base|.
    pub ratio_magnitude: f64,
}

/// A run's spectra: channel -> points.
pub async fn spectra(pool: &SqlitePool, run_id: i64, channel: Option<&str>) -> sqlx::Result<Vec<(String, Vec<SpectrumPoint>)>> {
    let rows = sqlx::query(
        "SELECT channel, freq_hz, run_magnitude, baseline_magnitude, ratio_magnitude FROM spectra \
         WHERE run_id = ? AND (? IS NULL OR channel = ?) ORDER BY channel, idx",
    )
    .bind(run_id)
    .bind(channel)
    .bind(channel)
    .fetch_all(pool)
    .await?;
    let mut out: Vec<(String, Vec<SpectrumPoint>)> = Vec::new();
    for r in rows {
        let ch: String = r.try_get("channel")?;
        let p = SpectrumPoint {
            freq_hz: r.try_get("freq_hz")?,
            run_magnitude: r.try_get("run_magnitude")?,
            baseline_magnitude: r.try_get("baseline_magnitude")?,
            ratio_magnitude: r.try_get("ratio_magnitude")?,
        };
        match out.last_mut() {
            Some((c, v)) if *c == ch => v.push(p),
            _ => out.push((ch, vec![p])),
        }
    }
    Ok(out)
}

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
    pub signature: Option<crate::signatures::SignatureMatch>,
    /// Whether it matches no signature of the library.
    pub novel: bool,
}

/// Findings of a run, by frequency, each with its signature match: the one stored when the
/// run was stored or, for runs stored before the library existed or with `rematch`, the
/// best match in the library as it is now.
pub async fn findings(pool: &SqlitePool, run_id: i64, rematch: bool) -> sqlx::Result<Vec<FindingRow>> {
    let rows = sqlx::query(
        "SELECT f.*, m.finding_id AS m_finding, m.signature_id AS m_sig, m.signature_name AS m_name, m.confidence AS m_conf, \
         r.specimen_id AS run_specimen FROM findings f JOIN runs r ON r.id = f.run_id \
         LEFT JOIN finding_matches m ON m.finding_id = f.id WHERE f.run_id = ? ORDER BY f.frequency_hz, f.id",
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
                Some(name) => Some(crate::signatures::SignatureMatch {
                    id: r.try_get("m_sig")?,
                    name,
                    confidence: r.try_get::<Option<f64>, _>("m_conf")?.unwrap_or(0.0),
                }),
                None => None,
            };
        } else {
            if library.is_none() {
                library = Some(library::signature_keys(pool).await?);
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
pub async fn finding(pool: &SqlitePool, id: i64) -> sqlx::Result<Option<FindingRow>> {
    sqlx::query("SELECT * FROM findings WHERE id = ?").bind(id).fetch_optional(pool).await?.as_ref().map(finding_of).transpose()
}

fn finding_of(r: &sqlx::sqlite::SqliteRow) -> sqlx::Result<FindingRow> {
    let dofs: String = r.try_get("dofs")?;
    let legs: String = r.try_get("legs")?;
    // Fields added after the findings table: from the stored finding itself.
    let detail: Option<String> = r.try_get("detail_json")?;
    let detail: serde_json::Value = detail.and_then(|d| serde_json::from_str(&d).ok()).unwrap_or_default();
    Ok(FindingRow {
        id: r.try_get("id")?,
        run_id: r.try_get("run_id")?,
        frequency_hz: r.try_get("frequency_hz")?,
        strength_db: r.try_get("strength_db")?,
        damping_ratio: r.try_get("damping_ratio")?,
        dofs: serde_json::from_str(&dofs).unwrap_or_default(),
        legs: serde_json::from_str(&legs).unwrap_or_default(),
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

/// Marks a run as a specimen's baseline (idempotent).
pub async fn add_baseline(pool: &SqlitePool, specimen_id: i64, run_id: i64) -> sqlx::Result<()> {
    sqlx::query("INSERT INTO baselines (specimen_id, run_id, created_at_ms) VALUES (?, ?, ?) ON CONFLICT DO NOTHING")
        .bind(specimen_id)
        .bind(run_id)
        .bind(now_ms())
        .execute(pool)
        .await?;
    Ok(())
}

/// Unmarks; false when it was not marked.
pub async fn remove_baseline(pool: &SqlitePool, specimen_id: i64, run_id: i64) -> sqlx::Result<bool> {
    let r = sqlx::query("DELETE FROM baselines WHERE specimen_id = ? AND run_id = ?").bind(specimen_id).bind(run_id).execute(pool).await?;
    Ok(r.rows_affected() == 1)
}

/// A specimen's baseline runs.
pub async fn baselines(pool: &SqlitePool, specimen_id: i64) -> sqlx::Result<Vec<i64>> {
    let rows = sqlx::query("SELECT run_id FROM baselines WHERE specimen_id = ? ORDER BY run_id").bind(specimen_id).fetch_all(pool).await?;
    rows.iter().map(|r| r.try_get("run_id")).collect()
}
