//! Jobs: the queue's rows, their states and restart recovery.

use serde::Serialize;
use sqlx::Row;
use sqlx::any::AnyRow;
use sqlx::{AnyConnection, AnyPool};

use super::{from_json, from_name, name_of, now_ms};
use crate::job::{BaselineChoice, EndReason, JobKind, JobState};

/// The lease guard of every write that ends a running job: the job must still be held by the
/// worker ending it (`holder`: its `--worker-id` with claiming, `""` on a single instance).
/// A worker whose lease ran out while it ran the job (it lost the database for longer than
/// the lease, or stalled) finds the job recovered, and perhaps claimed and running on another
/// worker: its late result must not overwrite that (issue 21).
macro_rules! held_by {
    () => {
        "COALESCE(worker_id, '') = "
    };
}

/// `running -> failed` (end reason `error`), when `holder` still holds the job (the lease guard, `held_by!`);
/// false when it does not (it ended meanwhile, or another worker holds it now).
pub async fn fail_job(pool: &AnyPool, id: i64, holder: &str, error: &str) -> sqlx::Result<bool> {
    let r = sqlx::query(concat!(
        "UPDATE jobs SET state = 'failed', error = $1, end_reason = 'error', finished_at_ms = $2 WHERE id = $3 AND state = 'running' \
         AND ",
        held_by!(),
        "$4"
    ))
    .bind(error)
    .bind(now_ms())
    .bind(id)
    .bind(holder)
    .execute(pool)
    .await?;
    Ok(r.rows_affected() == 1)
}

/// A job row.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct JobRow {
    /// Id.
    pub id: i64,
    /// `simulation` or `regression` (a regression's own job, and each of its case jobs).
    pub kind: JobKind,
    /// A regression's case job: the regression's own job (`null`: a job of its own). A
    /// regression fans out into one job per case, which any worker with a simulator slot takes;
    /// the regression's job is run by no worker and ends when its last case job ends.
    pub parent_job_id: Option<i64>,
    /// The name it was submitted with (`null`: none).
    pub name: Option<String>,
    /// Free-text notes (`null`: none).
    pub notes: Option<String>,
    /// Who ran it (`null`: not recorded).
    pub operator: Option<String>,
    /// `queued`, `running`, `succeeded`, `failed`, `cancelled` or `interrupted`.
    pub state: JobState,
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
    /// What the run is compared against, served as its columns: `baseline_kind`
    /// (`rigid_twin`, `run` or `specimen_baseline`) and `baseline_run_id` (the run of `run`).
    #[serde(flatten, serialize_with = "baseline_columns")]
    #[schema(value_type = BaselineColumns)]
    pub baseline: BaselineChoice,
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
    /// Why it ended, once it has: `completed`, `cancel`, `estop`, `abort_limit`,
    /// `bench_abort`, `link_loss`, `interrupted` or `error`.
    pub end_reason: Option<EndReason>,
    /// The time in the run when it ended, in s from the run's first sample (the samples
    /// recorded over the sample rate); `None` without a run.
    pub end_run_time_s: Option<f64>,
    /// `pass` or `loose_part` when succeeded.
    pub verdict: Option<String>,
    /// The run it recorded.
    pub run_id: Option<i64>,
    /// On PostgreSQL: the worker (`--worker-id`) that runs it or ran it last (`null`: none yet,
    /// and always on SQLite).
    pub worker_id: Option<String>,
    /// Times, ms since the epoch.
    pub created_at_ms: i64,
    /// Start of the last attempt.
    pub started_at_ms: Option<i64>,
    /// End.
    pub finished_at_ms: Option<i64>,
}

/// A job's baseline as its row serves it (the `jobs` columns of the same names).
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct BaselineColumns {
    /// `rigid_twin`, `run` or `specimen_baseline`.
    pub baseline_kind: String,
    /// The baseline run for `run`.
    pub baseline_run_id: Option<i64>,
}

fn baseline_columns<S: serde::Serializer>(b: &BaselineChoice, s: S) -> Result<S::Ok, S::Error> {
    let (baseline_kind, baseline_run_id) = b.columns().map_err(serde::ser::Error::custom)?;
    BaselineColumns { baseline_kind, baseline_run_id }.serialize(s)
}

fn job_of(r: &AnyRow) -> sqlx::Result<JobRow> {
    let baseline_kind: &str = r.try_get("baseline_kind")?;
    let baseline = BaselineChoice::from_columns(baseline_kind, r.try_get("baseline_run_id")?)
        .map_err(|e| sqlx::Error::ColumnDecode { index: "baseline_kind".into(), source: Box::new(e) })?;
    Ok(JobRow {
        id: r.try_get("id")?,
        kind: from_name("kind", r.try_get("kind")?)?,
        parent_job_id: r.try_get("parent_job_id")?,
        name: r.try_get("name")?,
        notes: r.try_get("notes")?,
        operator: r.try_get("operator")?,
        state: from_name("state", r.try_get("state")?)?,
        priority: r.try_get("priority")?,
        spec: from_json("spec_json", r.try_get("spec_json")?)?,
        specimen_id: r.try_get("specimen_id")?,
        bench_id: r.try_get("bench_id")?,
        bench_driver: r.try_get::<Option<String>, _>("bench_driver").ok().flatten(),
        baseline,
        attempts: r.try_get("attempts")?,
        interruptions: r.try_get("interruptions")?,
        progress: r.try_get("progress")?,
        eta_s: None,
        error: r.try_get("error")?,
        end_reason: r.try_get::<Option<String>, _>("end_reason")?.map(|n| from_name("end_reason", n)).transpose()?,
        end_run_time_s: r.try_get("end_run_time_s")?,
        verdict: r.try_get("verdict")?,
        run_id: r.try_get("run_id")?,
        worker_id: r.try_get("worker_id")?,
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
    /// What its run is compared against.
    pub baseline: BaselineChoice,
    /// Its name, shown in the job list (validated by the API: 1..=100 characters).
    pub name: Option<String>,
    /// Free-text notes (validated by the API: 1..=4000 characters).
    pub notes: Option<String>,
    /// Who runs it (validated by the API: 1..=100 characters).
    pub operator: Option<String>,
    /// For a study: its spec, seed and draws (stored with its `studies` row and one draw job
    /// per draw, in the same transaction as the job).
    pub study: Option<NewStudy>,
}

/// A new study's fields.
#[derive(Debug, Clone)]
pub struct NewStudy {
    /// The study spec, every default filled in (JSON).
    pub spec_json: String,
    /// The seed.
    pub seed: u64,
    /// Draws.
    pub draws: usize,
}

impl NewJob {
    /// The child jobs it fans out into: a regression's cases, a study's draws.
    pub fn children(&self) -> Option<usize> {
        self.regression_cases.as_ref().map(|(n, _)| *n).or(self.study.as_ref().map(|s| s.draws))
    }
}

/// Inserts a queued job (and, for a regression, its `regressions` row and one queued case job
/// per case; for a study its `studies` row and one queued draw job per draw; in the same
/// transaction: [`case_jobs`] lists them).
pub async fn insert_job(pool: &AnyPool, j: &NewJob) -> sqlx::Result<JobRow> {
    let (baseline_kind, baseline_run_id) = j.baseline.columns().map_err(|e| sqlx::Error::Encode(Box::new(e)))?;
    let mut tx = pool.begin().await?;
    let now = now_ms();
    let row = sqlx::query(
        "INSERT INTO jobs (kind, state, priority, spec_json, specimen_id, bench_id, baseline_kind, baseline_run_id, created_at_ms, name, notes, operator) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12) RETURNING *",
    )
    .bind(name_of(&j.kind)?)
    .bind(name_of(&JobState::Queued)?)
    .bind(j.priority)
    .bind(&j.spec_json)
    .bind(j.specimen_id)
    .bind(j.bench_id)
    .bind(baseline_kind)
    .bind(baseline_run_id)
    .bind(now)
    .bind(&j.name)
    .bind(&j.notes)
    .bind(&j.operator)
    .fetch_one(&mut *tx)
    .await?;
    let job = job_of(&row)?;
    if let Some((total, cases)) = &j.regression_cases {
        let regression_id = super::regressions::insert_regression(&mut *tx, job.id, *total, cases, now).await?;
        let names: Vec<String> = super::regressions::snapshot_names(cases)?;
        insert_case_jobs(&mut tx, &job, regression_id, names.iter().enumerate(), now).await?;
    }
    if let Some(st) = &j.study {
        let study_id = super::studies::insert_study(&mut *tx, job.id, &st.spec_json, st.seed, st.draws, now).await?;
        let mut children = Vec::with_capacity(st.draws);
        for draw_idx in 0..st.draws {
            children.push((super::to_json(&DrawJobSpec { study_id, draw_idx })?, format!("draw {draw_idx}")));
        }
        insert_child_jobs(&mut tx, &job, JobKind::Study, children, now).await?;
    }
    tx.commit().await?;
    Ok(job)
}

/// The spec of a regression's case job: which case of which regression's snapshot it runs.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseJobSpec {
    /// The regression.
    pub regression_id: i64,
    /// The case's position in the regression's snapshot.
    pub case_idx: usize,
    /// The case's name.
    pub case: String,
}

/// The spec of a study's draw job: which draw of which study it runs.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawJobSpec {
    /// The study.
    pub study_id: i64,
    /// The draw's index (its random stream of the study's seed).
    pub draw_idx: usize,
}

/// Inserts one queued case job per `(idx, name)` for the regression `regression_id` of the job
/// `parent` (its priority and bench; named after its case).
async fn insert_case_jobs<'a>(
    tx: &mut AnyConnection,
    parent: &JobRow,
    regression_id: i64,
    cases: impl Iterator<Item = (usize, &'a String)>,
    now: i64,
) -> sqlx::Result<()> {
    let mut children = Vec::new();
    for (case_idx, name) in cases {
        children.push((super::to_json(&CaseJobSpec { regression_id, case_idx, case: name.clone() })?, name.clone()));
    }
    insert_child_jobs(tx, parent, JobKind::Regression, children, now).await
}

/// Inserts one queued child job of `kind` per `(spec JSON, name)` under the job `parent`
/// (with its priority and bench).
async fn insert_child_jobs(
    tx: &mut AnyConnection,
    parent: &JobRow,
    kind: JobKind,
    children: Vec<(String, String)>,
    now: i64,
) -> sqlx::Result<()> {
    for (spec_json, name) in children {
        sqlx::query(
            "INSERT INTO jobs (kind, state, priority, spec_json, bench_id, baseline_kind, created_at_ms, name, parent_job_id) \
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9)",
        )
        .bind(name_of(&kind)?)
        .bind(name_of(&JobState::Queued)?)
        .bind(parent.priority)
        .bind(&spec_json)
        .bind(parent.bench_id)
        .bind("rigid_twin")
        .bind(now)
        .bind(&name)
        .bind(parent.id)
        .execute(&mut *tx)
        .await?;
    }
    Ok(())
}

/// The child jobs of a regression's or a study's job, by id: (id, priority, bench, state).
pub async fn case_jobs(pool: &AnyPool, parent: i64) -> sqlx::Result<Vec<(i64, i64, i64, JobState)>> {
    sqlx::query("SELECT id, priority, bench_id, state FROM jobs WHERE parent_job_id = $1 ORDER BY id")
        .bind(parent)
        .fetch_all(pool)
        .await?
        .iter()
        .map(|r| Ok((r.try_get("id")?, r.try_get("priority")?, r.try_get("bench_id")?, from_name("state", r.try_get("state")?)?)))
        .collect()
}

/// A regression's job from before regressions fanned out (or one whose case jobs were never
/// written): its case jobs for the cases it has no result of yet. Returns how many it got
/// (0: it had case jobs already, or every case has a result: then it ends `succeeded`).
pub async fn fan_out_legacy(pool: &AnyPool, parent: i64) -> sqlx::Result<usize> {
    let mut tx = pool.begin().await?;
    let has: i64 =
        sqlx::query("SELECT count(*) AS n FROM jobs WHERE parent_job_id = $1").bind(parent).fetch_one(&mut *tx).await?.try_get("n")?;
    let Some(reg) = sqlx::query("SELECT id, cases_json FROM regressions WHERE job_id = $1").bind(parent).fetch_optional(&mut *tx).await?
    else {
        return Ok(0);
    };
    if has > 0 {
        return Ok(0);
    }
    let regression_id: i64 = reg.try_get("id")?;
    let names = super::regressions::snapshot_names(&reg.try_get::<String, _>("cases_json")?)?;
    let stored: std::collections::HashSet<i64> = sqlx::query("SELECT idx FROM regression_cases WHERE regression_id = $1")
        .bind(regression_id)
        .fetch_all(&mut *tx)
        .await?
        .iter()
        .map(|r| r.try_get("idx"))
        .collect::<sqlx::Result<_>>()?;
    let row = sqlx::query("SELECT jobs.*, NULL AS bench_driver FROM jobs WHERE id = $1").bind(parent).fetch_one(&mut *tx).await?;
    let parent_row = job_of(&row)?;
    let todo: Vec<(usize, &String)> = names.iter().enumerate().filter(|(i, _)| !stored.contains(&(*i as i64))).collect();
    let n = todo.len();
    if n == 0 {
        // Every case has its result: the regression ended but for its own row.
        sqlx::query(
            "UPDATE jobs SET state = 'succeeded', progress = 1, end_reason = 'completed', finished_at_ms = $1 \
             WHERE id = $2 AND state IN ('queued', 'running', 'interrupted')",
        )
        .bind(now_ms())
        .bind(parent)
        .execute(&mut *tx)
        .await?;
    }
    insert_case_jobs(&mut tx, &parent_row, regression_id, todo.into_iter(), now_ms()).await?;
    tx.commit().await?;
    Ok(n)
}

/// The regressions' and studies' jobs not ended yet (each ends with its last child job:
/// [`settle_parent`]), with their kind.
pub async fn open_parents(pool: &AnyPool) -> sqlx::Result<Vec<(i64, JobKind)>> {
    sqlx::query(
        "SELECT id, kind FROM jobs WHERE kind IN ('regression', 'study') AND parent_job_id IS NULL \
         AND state IN ('queued', 'running', 'interrupted') ORDER BY id",
    )
    .fetch_all(pool)
    .await?
    .iter()
    .map(|r| Ok((r.try_get("id")?, from_name("kind", r.try_get("kind")?)?)))
    .collect()
}

/// A regression's (or a study's) job follows its case (draw) jobs: `running` once one of them has started, with
/// progress = case jobs ended / all; once every one has ended it ends too: `cancelled` when one
/// was cancelled (end reason `estop` when one was e-stopped, else `cancel`), `failed` when one
/// failed (the error names them), else `succeeded`. Any instance may call it at any time (each
/// case job's end does, and restart recovery): it writes only a change, and only to a job not
/// ended yet. Returns whether it wrote one.
pub async fn settle_parent(pool: &AnyPool, parent: i64) -> sqlx::Result<bool> {
    let rows = sqlx::query("SELECT kind, state, end_reason, error, name FROM jobs WHERE parent_job_id = $1 ORDER BY id")
        .bind(parent)
        .fetch_all(pool)
        .await?;
    if rows.is_empty() {
        return Ok(false);
    }
    let (mut ended, mut succeeded, mut started, mut cancelled, mut estop) = (0usize, 0usize, false, false, false);
    let mut failures = Vec::new();
    for r in &rows {
        let state: JobState = from_name("state", r.try_get("state")?)?;
        started |= state != JobState::Queued;
        if !state.is_terminal() {
            continue;
        }
        ended += 1;
        match state {
            JobState::Succeeded => succeeded += 1,
            JobState::Cancelled => {
                cancelled = true;
                estop |= r.try_get::<Option<String>, _>("end_reason")?.as_deref() == Some("estop");
            }
            _ => failures.push(format!(
                "{}: {}",
                r.try_get::<Option<String>, _>("name")?.unwrap_or_default(),
                r.try_get::<Option<String>, _>("error")?.unwrap_or_default()
            )),
        }
    }
    let total = rows.len();
    let now = now_ms();
    if ended < total {
        if !started {
            return Ok(false);
        }
        let progress = ended as f64 / total as f64;
        let r = sqlx::query(
            "UPDATE jobs SET state = 'running', progress = $1, started_at_ms = COALESCE(started_at_ms, $2), \
             attempts = CASE WHEN attempts = 0 THEN 1 ELSE attempts END WHERE id = $3 \
             AND (state IN ('queued', 'interrupted') OR (state = 'running' AND progress <> $1))",
        )
        .bind(progress)
        .bind(now)
        .bind(parent)
        .execute(pool)
        .await?;
        return Ok(r.rows_affected() == 1);
    }
    let (state, reason, error) = if cancelled {
        (JobState::Cancelled, if estop { EndReason::Estop } else { EndReason::Cancel }, None)
    } else if !failures.is_empty() {
        let n = failures.len();
        let what = if rows[0].try_get::<String, _>("kind")? == "study" { "draw" } else { "case" };
        (JobState::Failed, EndReason::Error, Some(format!("{n} of {total} {what} jobs failed: {}", failures.join("; "))))
    } else {
        (JobState::Succeeded, EndReason::Completed, None)
    };
    let r = sqlx::query(
        "UPDATE jobs SET state = $1, progress = $2, end_reason = $3, error = $4, finished_at_ms = $5, \
         started_at_ms = CASE WHEN $6 THEN COALESCE(started_at_ms, $5) ELSE started_at_ms END, \
         attempts = CASE WHEN $6 AND attempts = 0 THEN 1 ELSE attempts END \
         WHERE id = $7 AND state IN ('queued', 'running', 'interrupted')",
    )
    .bind(name_of(&state)?)
    .bind(succeeded as f64 / total as f64)
    .bind(reason.name())
    .bind(error)
    .bind(now)
    .bind(started)
    .bind(parent)
    .execute(pool)
    .await?;
    Ok(r.rows_affected() == 1)
}

/// A regression's case job that ran to its end: its case result stored and the job
/// `succeeded` with the case's found verdict, in one transaction, when `holder` still holds the
/// job (the lease guard, `held_by!`); false (nothing written) when it does not.
pub async fn finish_case_job(
    pool: &AnyPool,
    id: i64,
    holder: &str,
    spec: &CaseJobSpec,
    case: &super::regressions::CaseRow,
) -> sqlx::Result<bool> {
    let mut tx = pool.begin().await?;
    if !mark_succeeded(&mut tx, id, holder, case.found_verdict.as_deref()).await? {
        return Ok(false);
    }
    super::regressions::insert_case(&mut *tx, spec.regression_id, spec.case_idx, case, id).await?;
    tx.commit().await?;
    Ok(true)
}

/// A study's draw job that ran to its end: its result (`None`: every attempt refused) and
/// refused attempts stored and the job `succeeded` with the draw's verdict, in one
/// transaction, when `holder` still holds the job (the lease guard); false (nothing written)
/// when it does not.
pub async fn finish_draw_job(
    pool: &AnyPool,
    id: i64,
    holder: &str,
    spec: &DrawJobSpec,
    verdict: Option<&str>,
    result_json: Option<&str>,
    refused_json: &str,
) -> sqlx::Result<bool> {
    let mut tx = pool.begin().await?;
    if !mark_succeeded(&mut tx, id, holder, verdict).await? {
        return Ok(false);
    }
    super::studies::insert_draw(&mut *tx, spec.study_id, spec.draw_idx, id, result_json, refused_json).await?;
    tx.commit().await?;
    Ok(true)
}

/// `running -> succeeded` with `verdict` (a child job without a run), under the lease guard;
/// false when `holder` does not hold it.
async fn mark_succeeded(tx: &mut AnyConnection, id: i64, holder: &str, verdict: Option<&str>) -> sqlx::Result<bool> {
    let r = sqlx::query(concat!(
        "UPDATE jobs SET state = 'succeeded', verdict = $1, progress = 1, end_reason = 'completed', finished_at_ms = $2 \
         WHERE id = $3 AND state = 'running' AND ",
        held_by!(),
        "$4"
    ))
    .bind(verdict)
    .bind(now_ms())
    .bind(id)
    .bind(holder)
    .execute(&mut *tx)
    .await?;
    Ok(r.rows_affected() == 1)
}

/// A job by id.
pub async fn job(pool: &AnyPool, id: i64) -> sqlx::Result<Option<JobRow>> {
    sqlx::query("SELECT jobs.*, (SELECT driver FROM benches b WHERE b.id = jobs.bench_id) AS bench_driver FROM jobs WHERE id = $1")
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
    pub state: Option<JobState>,
    /// Only this specimen.
    pub specimen_id: Option<i64>,
    /// Only this verdict.
    pub verdict: Option<String>,
    /// Only jobs whose name, notes or operator contain this text (case-insensitive for ASCII).
    pub text: Option<String>,
    /// Only the case jobs of this regression's job; `None`: only jobs of their own (no case jobs).
    pub parent_job_id: Option<i64>,
}

/// A LIKE pattern matching `text` anywhere, with `\` escaping LIKE's own `%` and `_`.
fn contains_pattern(text: &str) -> String {
    let mut p = String::from("%");
    for c in text.to_lowercase().chars() {
        if matches!(c, '%' | '_' | '\\') {
            p.push('\\');
        }
        p.push(c);
    }
    p.push('%');
    p
}

/// The `WHERE` of [`jobs`]: state $1, specimen $2, verdict $3, text pattern $4, parent $5.
macro_rules! job_filter {
    () => {
        "($1 IS NULL OR state = $1) AND ($2 IS NULL OR specimen_id = $2) AND ($3 IS NULL OR verdict = $3) \
     AND ($4 IS NULL OR lower(coalesce(name, '')) LIKE $4 ESCAPE '\\' OR lower(coalesce(notes, '')) LIKE $4 ESCAPE '\\' \
          OR lower(coalesce(operator, '')) LIKE $4 ESCAPE '\\') \
     AND (($5 IS NULL AND parent_job_id IS NULL) OR parent_job_id = $5)"
    };
}

/// Sets a job's name, notes and operator: `Some(None)` clears one, `None` keeps it. False when
/// there is no such job.
pub async fn update_labels(
    pool: &AnyPool,
    id: i64,
    name: Option<Option<String>>,
    notes: Option<Option<String>>,
    operator: Option<Option<String>>,
) -> sqlx::Result<bool> {
    let r = sqlx::query(
        "UPDATE jobs SET name = CASE WHEN $2 THEN $3 ELSE name END, notes = CASE WHEN $4 THEN $5 ELSE notes END, \
         operator = CASE WHEN $6 THEN $7 ELSE operator END WHERE id = $1",
    )
    .bind(id)
    .bind(name.is_some())
    .bind(name.flatten())
    .bind(notes.is_some())
    .bind(notes.flatten())
    .bind(operator.is_some())
    .bind(operator.flatten())
    .execute(pool)
    .await?;
    Ok(r.rows_affected() > 0)
}

/// A page of jobs (newest first) and the total matching.
pub async fn jobs(pool: &AnyPool, f: &JobFilter, limit: i64, offset: i64) -> sqlx::Result<(Vec<JobRow>, i64)> {
    let state = f.state.as_ref().map(name_of).transpose()?;
    let pattern = f.text.as_deref().map(contains_pattern);
    let rows = sqlx::query(concat!(
        "SELECT jobs.*, (SELECT driver FROM benches b WHERE b.id = jobs.bench_id) AS bench_driver FROM jobs WHERE ",
        job_filter!(),
        " ORDER BY id DESC LIMIT $6 OFFSET $7"
    ))
    .bind(&state)
    .bind(f.specimen_id)
    .bind(&f.verdict)
    .bind(&pattern)
    .bind(f.parent_job_id)
    .bind(limit)
    .bind(offset)
    .fetch_all(pool)
    .await?;
    let total: i64 = sqlx::query(concat!("SELECT count(*) AS n FROM jobs WHERE ", job_filter!()))
        .bind(&state)
        .bind(f.specimen_id)
        .bind(&f.verdict)
        .bind(&pattern)
        .bind(f.parent_job_id)
        .fetch_one(pool)
        .await?
        .try_get("n")?;
    Ok((rows.iter().map(job_of).collect::<sqlx::Result<_>>()?, total))
}

/// The jobs a worker runs: every job but a regression's or a study's own (their case and draw
/// jobs are run instead).
macro_rules! worker_job {
    () => {
        "NOT (kind IN ('regression', 'study') AND parent_job_id IS NULL)"
    };
}

/// Ids of the jobs waiting for a slot (queued, or interrupted and waiting to resume) with their
/// priority and bench, oldest first.
pub async fn queued_jobs(pool: &AnyPool) -> sqlx::Result<Vec<(i64, i64, i64)>> {
    let rows = sqlx::query(concat!(
        "SELECT id, priority, bench_id FROM jobs WHERE state IN ('queued', 'interrupted') AND ",
        worker_job!(),
        " ORDER BY id"
    ))
    .fetch_all(pool)
    .await?;
    rows.iter().map(|r| Ok((r.try_get("id")?, r.try_get("priority")?, r.try_get("bench_id")?))).collect()
}

/// Job counts per state.
pub async fn job_counts(pool: &AnyPool) -> sqlx::Result<Vec<(JobState, i64)>> {
    let rows = sqlx::query("SELECT state, count(*) AS n FROM jobs GROUP BY state").fetch_all(pool).await?;
    rows.iter().map(|r| Ok((from_name("state", r.try_get("state")?)?, r.try_get("n")?))).collect()
}

/// The run store's size: runs stored, and the database's bytes (pages times page size).
pub async fn store_size(pool: &AnyPool) -> sqlx::Result<(i64, i64)> {
    let runs: i64 = sqlx::query("SELECT count(*) AS n FROM runs").fetch_one(pool).await?.try_get("n")?;
    if super::is_postgres(pool) {
        let bytes: i64 = sqlx::query("SELECT pg_database_size(current_database()) AS n").fetch_one(pool).await?.try_get("n")?;
        return Ok((runs, bytes));
    }
    let pages: i64 = sqlx::query("PRAGMA page_count").fetch_one(pool).await?.try_get(0)?;
    let page_size: i64 = sqlx::query("PRAGMA page_size").fetch_one(pool).await?.try_get(0)?;
    Ok((runs, pages.saturating_mul(page_size)))
}

/// Deletes a job that never became visible (it lost the race for the queue's last place).
pub async fn delete_queued(pool: &AnyPool, id: i64) -> sqlx::Result<()> {
    sqlx::query("DELETE FROM jobs WHERE id = $1 AND state = 'queued'").bind(id).execute(pool).await?;
    Ok(())
}

/// Restart recovery: every job left `running` by a crash becomes `interrupted`
/// (`interruptions` + 1). An interrupted job started only once stays `interrupted` and waits for
/// a slot like a queued one (it resumes from the start); one started twice fails. Returns
/// (waiting to resume, failed).
pub async fn recover_interrupted(pool: &AnyPool) -> sqlx::Result<(u64, u64)> {
    let mut tx = pool.begin().await?;
    sqlx::query(concat!(
        "UPDATE jobs SET state = 'interrupted', interruptions = interruptions + 1, progress = 0 WHERE state = 'running' AND ",
        worker_job!()
    ))
    .execute(&mut *tx)
    .await?;
    let failed = sqlx::query(concat!(
        "UPDATE jobs SET state = 'failed', error = 'interrupted twice (server restart or shutdown); not resumed again', \
         end_reason = 'interrupted', finished_at_ms = $1 \
         WHERE state = 'interrupted' AND attempts >= 2 AND ",
        worker_job!()
    ))
    .bind(now_ms())
    .execute(&mut *tx)
    .await?
    .rows_affected();
    let waiting: i64 = sqlx::query(concat!("SELECT count(*) AS n FROM jobs WHERE state = 'interrupted' AND ", worker_job!()))
        .fetch_one(&mut *tx)
        .await?
        .try_get("n")?;
    tx.commit().await?;
    Ok((u64::try_from(waiting).unwrap_or(0), failed))
}

/// A graceful shutdown whose grace ran out: the running jobs `ids` become `interrupted`
/// (`interruptions` + 1), to resume after the restart. Returns how many changed.
pub async fn interrupt_running(pool: &AnyPool, ids: &[i64]) -> sqlx::Result<u64> {
    let mut n = 0;
    let mut tx = pool.begin().await?;
    for id in ids {
        n += sqlx::query(
            "UPDATE jobs SET state = 'interrupted', interruptions = interruptions + 1, progress = 0 WHERE id = $1 AND state = 'running'",
        )
        .bind(id)
        .execute(&mut *tx)
        .await?
        .rows_affected();
    }
    tx.commit().await?;
    Ok(n)
}

/// `queued | interrupted -> running` on a single instance (no claiming: the job is held by no
/// worker id, the holder `""`); false when the job was not waiting any more.
pub async fn start_job(pool: &AnyPool, id: i64) -> sqlx::Result<bool> {
    let r = sqlx::query(
        "UPDATE jobs SET state = 'running', attempts = attempts + 1, started_at_ms = $1, progress = 0, worker_id = NULL, \
         lease_until_ms = NULL, cancel_requested_ms = NULL WHERE id = $2 AND state IN ('queued', 'interrupted')",
    )
    .bind(now_ms())
    .bind(id)
    .execute(pool)
    .await?;
    Ok(r.rows_affected() == 1)
}

/// `queued | interrupted -> cancelled`; false when it was not waiting.
pub async fn cancel_queued(pool: &AnyPool, id: i64) -> sqlx::Result<bool> {
    let r = sqlx::query("UPDATE jobs SET state = 'cancelled', end_reason = 'cancel', finished_at_ms = $1 WHERE id = $2 AND state IN ('queued', 'interrupted')")
        .bind(now_ms())
        .bind(id)
        .execute(pool)
        .await?;
    Ok(r.rows_affected() == 1)
}

/// `running -> succeeded | cancelled` for a job without a run (a regression), with its
/// progress (cases done / total) and why it ended, when `holder` still holds it
/// (the lease guard, `held_by!`); false when it does not.
pub async fn finish_job(pool: &AnyPool, id: i64, holder: &str, state: JobState, progress: f64, reason: EndReason) -> sqlx::Result<bool> {
    let r = sqlx::query(concat!(
        "UPDATE jobs SET state = $1, progress = $2, end_reason = $3, finished_at_ms = $4 WHERE id = $5 AND state = 'running' AND ",
        held_by!(),
        "$6"
    ))
    .bind(name_of(&state)?)
    .bind(progress)
    .bind(reason.name())
    .bind(now_ms())
    .bind(id)
    .bind(holder)
    .execute(pool)
    .await?;
    Ok(r.rows_affected() == 1)
}

/// How a job with a run ended: its final state, why and when in the run.
#[derive(Debug, Clone, Copy)]
pub struct JobEnd {
    /// Final state.
    pub state: JobState,
    /// Why it ended.
    pub reason: EndReason,
    /// The time in the run when it ended, in s.
    pub run_time_s: f64,
}

/// A job's final state with the run it recorded (inside the transaction that stores the run).
/// Only a `running` job its `holder` still holds (the lease guard, `held_by!`) finishes: one a shutdown marked
/// `interrupted` meanwhile, or one whose lease ran out (recovered, perhaps running on another
/// worker), gives `RowNotFound`, and the transaction (its run) is rolled back, as the job runs
/// again.
pub(crate) async fn finish_with_run(
    tx: &mut AnyConnection,
    id: i64,
    holder: &str,
    end: JobEnd,
    run_id: i64,
    verdict: Option<&str>,
    error: Option<&str>,
) -> sqlx::Result<()> {
    let state = end.state;
    let r = sqlx::query(concat!(
        "UPDATE jobs SET state = $1, run_id = $2, verdict = $3, progress = $4, finished_at_ms = $5, error = $6, end_reason = $7, \
         end_run_time_s = $8 WHERE id = $9 AND state = 'running' AND ",
        held_by!(),
        "$10"
    ))
    .bind(name_of(&state)?)
    .bind(run_id)
    .bind(verdict)
    .bind(if state == JobState::Succeeded { 1.0 } else { 0.0 })
    .bind(now_ms())
    .bind(error)
    .bind(end.reason.name())
    .bind(end.run_time_s)
    .bind(id)
    .bind(holder)
    .execute(tx)
    .await?;
    if r.rows_affected() == 0 {
        return Err(sqlx::Error::RowNotFound);
    }
    Ok(())
}

/// Which bench a worker claims a job for: its simulator pool, or one physical bench it runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClaimFor {
    /// A job on any in-process (simulated) bench.
    Simulator,
    /// A job on this bench.
    Bench(i64),
}

/// Claims the next waiting job (highest priority, then oldest) for `worker`, PostgreSQL's way:
/// the row is locked with `FOR UPDATE SKIP LOCKED`, so that concurrent workers never take the
/// same job and never wait on each other, and becomes `running` with the worker's id and a
/// lease until `now + lease_ms`. Returns (id, priority, bench id).
pub async fn claim_job(pool: &AnyPool, worker: &str, lease_ms: i64, what: ClaimFor) -> sqlx::Result<Option<(i64, i64, i64)>> {
    let now = now_ms();
    let bench = match what {
        ClaimFor::Simulator => -1,
        ClaimFor::Bench(id) => id,
    };
    let row = sqlx::query(
        "UPDATE jobs SET state = 'running', attempts = attempts + 1, started_at_ms = $1, progress = 0, worker_id = $2, \
         lease_until_ms = $3, cancel_requested_ms = NULL \
         WHERE id = (SELECT j.id FROM jobs j WHERE j.state IN ('queued', 'interrupted') \
             AND NOT (j.kind IN ('regression', 'study') AND j.parent_job_id IS NULL) \
             AND (($4 < 0 AND j.bench_id IN (SELECT b.id FROM benches b WHERE b.driver = 'in_process')) OR j.bench_id = $4) \
             ORDER BY j.priority DESC, j.id LIMIT 1 FOR UPDATE SKIP LOCKED) \
         AND state IN ('queued', 'interrupted') \
         RETURNING id, priority, bench_id",
    )
    .bind(now)
    .bind(worker)
    .bind(now + lease_ms)
    .bind(bench)
    .fetch_optional(pool)
    .await?;
    row.map(|r| Ok((r.try_get("id")?, r.try_get("priority")?, r.try_get("bench_id")?))).transpose()
}

/// Renews the leases of `worker`'s running jobs to `now + lease_ms`; returns how many it holds.
pub async fn renew_leases(pool: &AnyPool, worker: &str, lease_ms: i64) -> sqlx::Result<u64> {
    Ok(sqlx::query("UPDATE jobs SET lease_until_ms = $1 WHERE worker_id = $2 AND state = 'running'")
        .bind(now_ms() + lease_ms)
        .bind(worker)
        .execute(pool)
        .await?
        .rows_affected())
}

/// Lease recovery: every running job whose lease ran out (its worker died or lost the
/// database), and with `own` every running job of that worker (it has just started, so none of
/// them runs any more), becomes `interrupted` (`interruptions` + 1) and waits for any worker,
/// like a job a restart interrupted; one started twice fails (the same rule as
/// [`recover_interrupted`]). Returns (waiting to resume, failed).
pub async fn recover_expired(pool: &AnyPool, own: Option<&str>) -> sqlx::Result<(u64, u64)> {
    let mut tx = pool.begin().await?;
    let now = now_ms();
    // A job someone asked to cancel does not resume: it ends `cancelled`, without a run.
    sqlx::query(concat!(
        "UPDATE jobs SET state = 'cancelled', end_reason = 'cancel', finished_at_ms = $1, progress = 0, worker_id = NULL, \
         lease_until_ms = NULL WHERE state = 'running' AND cancel_requested_ms IS NOT NULL \
         AND (lease_until_ms < $1 OR lease_until_ms IS NULL OR worker_id = $2) AND ",
        worker_job!()
    ))
    .bind(now)
    .bind(own)
    .execute(&mut *tx)
    .await?;
    let ids: Vec<i64> = sqlx::query(concat!(
        "UPDATE jobs SET state = 'interrupted', interruptions = interruptions + 1, progress = 0, worker_id = NULL, lease_until_ms = NULL \
         WHERE state = 'running' AND (lease_until_ms < $1 OR lease_until_ms IS NULL OR worker_id = $2) AND ",
        worker_job!(),
        " RETURNING id"
    ))
    .bind(now)
    .bind(own)
    .fetch_all(&mut *tx)
    .await?
    .iter()
    .map(|r| r.try_get("id"))
    .collect::<sqlx::Result<_>>()?;
    let mut failed = 0;
    for id in &ids {
        failed += sqlx::query(
            "UPDATE jobs SET state = 'failed', error = 'interrupted twice (its worker died, restarted or shut down); not resumed again', \
             end_reason = 'interrupted', finished_at_ms = $1 WHERE id = $2 AND state = 'interrupted' AND attempts >= 2",
        )
        .bind(now)
        .bind(id)
        .execute(&mut *tx)
        .await?
        .rows_affected();
    }
    tx.commit().await?;
    Ok((ids.len() as u64 - failed, failed))
}

/// A cancel for a job another instance runs (with claiming): the request is written to the
/// job, whose worker polls it ([`held_jobs`]) and stops the run. False when the job is not
/// running (any more).
pub async fn request_cancel(pool: &AnyPool, id: i64) -> sqlx::Result<bool> {
    let r = sqlx::query("UPDATE jobs SET cancel_requested_ms = $1 WHERE id = $2 AND state = 'running'")
        .bind(now_ms())
        .bind(id)
        .execute(pool)
        .await?;
    Ok(r.rows_affected() == 1)
}

/// The running jobs `worker` holds, each with whether a cancel was asked for it
/// ([`request_cancel`]). A job the worker runs that is not among them is not its any more (its
/// lease ran out).
pub async fn held_jobs(pool: &AnyPool, worker: &str) -> sqlx::Result<Vec<(i64, bool)>> {
    sqlx::query("SELECT id, cancel_requested_ms FROM jobs WHERE worker_id = $1 AND state = 'running'")
        .bind(worker)
        .fetch_all(pool)
        .await?
        .iter()
        .map(|r| Ok((r.try_get("id")?, r.try_get::<Option<i64>, _>("cancel_requested_ms")?.is_some())))
        .collect()
}

/// Jobs waiting for a worker (queued or interrupted), on any instance.
pub async fn waiting_count(pool: &AnyPool) -> sqlx::Result<i64> {
    sqlx::query(concat!("SELECT count(*) AS n FROM jobs WHERE state IN ('queued', 'interrupted') AND ", worker_job!()))
        .fetch_one(pool)
        .await?
        .try_get("n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::regressions::{self, CaseRow};

    async fn store_with_regression(cases: &[&str]) -> (tempfile::TempDir, AnyPool, JobRow) {
        let dir = tempfile::tempdir().unwrap();
        let pool = super::super::open(&super::super::Db::Sqlite(dir.path().join("s.db"))).await.unwrap();
        let bench_id = super::super::benches::ensure_sim_bench(&pool).await.unwrap();
        let snapshot: Vec<serde_json::Value> = cases.iter().map(|c| serde_json::json!({"name": c, "text": "{}"})).collect();
        let job = NewJob {
            kind: JobKind::Regression,
            regression_cases: Some((cases.len(), serde_json::Value::Array(snapshot).to_string())),
            spec_json: serde_json::json!({ "cases": cases }).to_string(),
            priority: 3,
            specimen_id: None,
            bench_id,
            baseline: BaselineChoice::RigidTwin,
            name: None,
            notes: None,
            operator: None,
            study: None,
        };
        let parent = insert_job(&pool, &job).await.unwrap();
        (dir, pool, parent)
    }

    fn case(name: &str, pass: bool) -> CaseRow {
        CaseRow {
            case: name.into(),
            why: String::new(),
            expected_verdict: Some("pass".into()),
            found_verdict: Some("pass".into()),
            pass,
            time_s: 1.0,
            expected_freq_hz: vec![],
            found_freq_hz: vec![],
            freq_error: None,
            message: String::new(),
            job_id: None,
            worker_id: None,
            freq_errors: vec![],
        }
    }

    async fn state(pool: &AnyPool, id: i64) -> (JobState, f64, Option<EndReason>, Option<String>) {
        let j = job(pool, id).await.unwrap().unwrap();
        (j.state, j.progress, j.end_reason, j.error)
    }

    /// A regression's job fans out into a queued case job per case, is never a worker's job
    /// itself, runs from its first case's start with progress = cases ended / all, and ends with
    /// its last case job: succeeded, or cancelled / failed (naming the case) when one was.
    #[tokio::test]
    async fn a_regression_follows_its_case_jobs() {
        let (_dir, pool, parent) = store_with_regression(&["a", "b", "c"]).await;
        let kids = case_jobs(&pool, parent.id).await.unwrap();
        assert_eq!(kids.len(), 3);
        assert!(kids.iter().all(|k| k.1 == 3 && k.3 == JobState::Queued));
        let waiting: Vec<i64> = queued_jobs(&pool).await.unwrap().into_iter().map(|q| q.0).collect();
        assert_eq!(waiting, kids.iter().map(|k| k.0).collect::<Vec<_>>(), "the regression's own job waits for no worker");
        assert_eq!(waiting_count(&pool).await.unwrap(), 3);
        let spec: CaseJobSpec = serde_json::from_value(job(&pool, kids[1].0).await.unwrap().unwrap().spec).unwrap();
        assert_eq!((spec.case_idx, spec.case.as_str()), (1, "b"));
        // Nothing started: nothing to write.
        assert!(!settle_parent(&pool, parent.id).await.unwrap());
        assert_eq!(state(&pool, parent.id).await.0, JobState::Queued);
        assert!(start_job(&pool, kids[0].0).await.unwrap());
        assert!(settle_parent(&pool, parent.id).await.unwrap());
        assert_eq!(state(&pool, parent.id).await.0, JobState::Running);
        assert!(!settle_parent(&pool, parent.id).await.unwrap(), "no change, no write");
        assert!(finish_case_job(&pool, kids[0].0, "", &spec_of(&pool, kids[0].0).await, &case("a", true)).await.unwrap());
        assert!(settle_parent(&pool, parent.id).await.unwrap());
        let (st, progress, ..) = state(&pool, parent.id).await;
        assert_eq!(st, JobState::Running);
        assert!((progress - 1.0 / 3.0).abs() < 1e-12);
        // A restart leaves the regression's job alone (it is no worker's).
        recover_interrupted(&pool).await.unwrap();
        assert_eq!(state(&pool, parent.id).await.0, JobState::Running);
        // The other two: one cancelled while queued, one failed.
        assert!(cancel_queued(&pool, kids[1].0).await.unwrap());
        assert!(start_job(&pool, kids[2].0).await.unwrap());
        assert!(fail_job(&pool, kids[2].0, "", "disk full").await.unwrap());
        assert!(settle_parent(&pool, parent.id).await.unwrap());
        let (st, progress, reason, error) = state(&pool, parent.id).await;
        assert_eq!((st, reason, error), (JobState::Cancelled, Some(EndReason::Cancel), None));
        assert!((progress - 1.0 / 3.0).abs() < 1e-12, "succeeded / all");
        assert!(!settle_parent(&pool, parent.id).await.unwrap(), "an ended regression stays ended");
        let stored = regressions::cases(&pool, regressions::regression_of_job(&pool, parent.id).await.unwrap().unwrap().id).await.unwrap();
        assert_eq!(stored.len(), 1);
        assert_eq!((stored[0].0, stored[0].1.job_id), (0, Some(kids[0].0)));

        // Without a cancel, a failed case job fails the regression and is named.
        let (_dir, pool, parent) = store_with_regression(&["a", "b"]).await;
        let kids = case_jobs(&pool, parent.id).await.unwrap();
        for (k, name) in kids.iter().zip(["a", "b"]) {
            assert!(start_job(&pool, k.0).await.unwrap());
            if name == "a" {
                assert!(finish_case_job(&pool, k.0, "", &spec_of(&pool, k.0).await, &case(name, false)).await.unwrap());
            } else {
                assert!(fail_job(&pool, k.0, "", "disk full").await.unwrap());
            }
        }
        assert!(settle_parent(&pool, parent.id).await.unwrap());
        let (st, progress, reason, error) = state(&pool, parent.id).await;
        assert_eq!((st, reason), (JobState::Failed, Some(EndReason::Error)));
        assert_eq!(error.as_deref(), Some("1 of 2 case jobs failed: b: disk full"));
        assert!((progress - 0.5).abs() < 1e-12);
        // A case that failed its expectation is a succeeded case job: all succeeded -> succeeded.
        let (_dir, pool, parent) = store_with_regression(&["a"]).await;
        let k = case_jobs(&pool, parent.id).await.unwrap()[0].0;
        assert!(start_job(&pool, k).await.unwrap());
        // The lease guard: a worker that does not hold the job stores nothing.
        assert!(!finish_case_job(&pool, k, "someone-else", &spec_of(&pool, k).await, &case("a", false)).await.unwrap());
        assert!(finish_case_job(&pool, k, "", &spec_of(&pool, k).await, &case("a", false)).await.unwrap());
        assert!(settle_parent(&pool, parent.id).await.unwrap());
        assert_eq!(state(&pool, parent.id).await, (JobState::Succeeded, 1.0, Some(EndReason::Completed), None));
    }

    async fn spec_of(pool: &AnyPool, id: i64) -> CaseJobSpec {
        serde_json::from_value(job(pool, id).await.unwrap().unwrap().spec).unwrap()
    }

    /// A regression stored before case jobs existed (no case jobs) gets them on start-up for
    /// the cases it has no result of; a second call adds none.
    #[tokio::test]
    async fn a_regression_without_case_jobs_gets_them_for_the_cases_left() {
        let (_dir, pool, parent) = store_with_regression(&["a", "b", "c"]).await;
        let reg = regressions::regression_of_job(&pool, parent.id).await.unwrap().unwrap();
        regressions::insert_case(&pool, reg.id, 1, &case("b", true), parent.id).await.unwrap();
        sqlx::query("DELETE FROM jobs WHERE parent_job_id = $1").bind(parent.id).execute(&pool).await.unwrap();
        assert_eq!(open_parents(&pool).await.unwrap(), vec![(parent.id, JobKind::Regression)]);
        assert_eq!(fan_out_legacy(&pool, parent.id).await.unwrap(), 2);
        assert_eq!(fan_out_legacy(&pool, parent.id).await.unwrap(), 0);
        let names: Vec<String> = {
            let mut v = Vec::new();
            for k in case_jobs(&pool, parent.id).await.unwrap() {
                v.push(job(&pool, k.0).await.unwrap().unwrap().name.unwrap());
            }
            v
        };
        assert_eq!(names, ["a", "c"]);
        // Every case stored: no case job, and the regression ends.
        let (_dir, pool, parent) = store_with_regression(&["a"]).await;
        let reg = regressions::regression_of_job(&pool, parent.id).await.unwrap().unwrap();
        regressions::insert_case(&pool, reg.id, 0, &case("a", true), parent.id).await.unwrap();
        sqlx::query("DELETE FROM jobs WHERE parent_job_id = $1").bind(parent.id).execute(&pool).await.unwrap();
        assert_eq!(fan_out_legacy(&pool, parent.id).await.unwrap(), 0);
        assert_eq!(state(&pool, parent.id).await.0, JobState::Succeeded);
        assert!(open_parents(&pool).await.unwrap().is_empty());
    }

    /// A job row serves its baseline as the two columns clients read (`baseline_kind`,
    /// `baseline_run_id`), and its kind and state by their stored names.
    #[test]
    fn a_job_row_serves_the_strings_it_always_served() {
        let row = JobRow {
            id: 1,
            kind: JobKind::Simulation,
            parent_job_id: None,
            name: Some("config 1".into()),
            notes: None,
            operator: None,
            state: JobState::Succeeded,
            priority: 0,
            spec: serde_json::json!({}),
            specimen_id: Some(2),
            bench_id: 1,
            bench_driver: Some("in_process".into()),
            baseline: BaselineChoice::Run { run_id: 5 },
            attempts: 1,
            interruptions: 0,
            progress: 1.0,
            eta_s: None,
            error: None,
            end_reason: Some(EndReason::Completed),
            end_run_time_s: Some(90.0),
            verdict: Some("pass".into()),
            run_id: Some(6),
            worker_id: None,
            created_at_ms: 0,
            started_at_ms: None,
            finished_at_ms: None,
        };
        let v = serde_json::to_value(&row).unwrap();
        assert_eq!((v["kind"].as_str(), v["state"].as_str()), (Some("simulation"), Some("succeeded")));
        assert_eq!((v["baseline_kind"].as_str(), v["baseline_run_id"].as_i64()), (Some("run"), Some(5)));
        assert!(v.get("baseline").is_none());
        assert_eq!(v["name"], "config 1");
        assert_eq!((v["end_reason"].as_str(), v["end_run_time_s"].as_f64()), (Some("completed"), Some(90.0)));
        let twin = serde_json::to_value(JobRow { baseline: BaselineChoice::RigidTwin, ..row }).unwrap();
        assert_eq!(twin["baseline_kind"], "rigid_twin");
        assert!(twin["baseline_run_id"].is_null());
    }
}
