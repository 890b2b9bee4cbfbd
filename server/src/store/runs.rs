//! Runs: the recorded channels (binary blobs, see `codec.rs`), the spectra of the analysis,
//! and storing a finished job's run in one transaction.

use hexbench_analysis::{Analysis, Channel, Recording};
use hexbench_core::layout::{DOF_NAMES, LEG_NAMES};
use serde::Serialize;
use sqlx::Row;
use sqlx::any::AnyRow;
use sqlx::{AnyConnection, AnyPool};

use super::{codec, from_json, name_of, now_ms};
use crate::signatures::SignatureMatch;

/// Everything a finished (or cancelled) job stores, written in one transaction together with
/// the job's final state, so nothing is half-visible.
#[derive(Debug)]
pub struct RunRecord<'a> {
    /// Job.
    pub job_id: i64,
    /// The worker that ran it (`""` on a single instance): the run is stored only while it
    /// still holds the job (the lease guard of `store::jobs`).
    pub holder: &'a str,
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
    /// Each finding's match against the signature library (in the verdict's order), matched
    /// before the transaction.
    pub matches: &'a [Option<SignatureMatch>],
    /// The summary JSON.
    pub summary_json: String,
    /// Final job state: `succeeded`, `cancelled`, or `failed` (a partial run: link lost, abort),
    /// why and when in the run it ended.
    pub end: super::jobs::JobEnd,
    /// Why it failed (with `end.state == Failed`).
    pub error: Option<String>,
    /// The verdict of a run that has no analysis (a positioning job: `pass` or
    /// `out_of_tolerance`); ignored when `analysis` is set.
    pub verdict: Option<String>,
    /// Its confirmation measurements, with their channels encoded.
    pub confirmations: Vec<super::confirmations::NewConfirmation>,
}

/// One channel encoded for the `channels` table.
#[derive(Debug, Clone)]
pub struct Blob {
    /// `measured` or `command`.
    pub kind: &'static str,
    /// Channel name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// The encoded samples (`codec.rs`).
    pub data: Vec<u8>,
}

/// Encodes the channels (CPU work: call from a blocking thread). `steps(name)` is a channel's
/// sensor resolution, when it has one (quantised channels are stored as integers; lossless
/// either way). With the bench's hexapod, the pose channels are stored as FK residuals of the
/// legs (encoding 3: exact whatever the prediction, since the residual holds every differing bit).
pub fn encode_channels(rec: &Recording, steps: &dyn Fn(&str) -> Option<f64>, hex: Option<&hexbench_sim::Hexapod>) -> Vec<Blob> {
    // The pose as FK residuals first: a residual of at most a byte a sample (a bench whose
    // FK the codec's is, all zeros but for their header) is kept without trying the generic
    // encodings, which would cost more time than the FK does and could not beat it by much.
    let mut residuals: [Option<Vec<u8>>; 6] = Default::default();
    if let Some(hex) = hex
        && let Some(legs) = six(rec, &LEG_NAMES)
        && let Some(pose) = six(rec, &DOF_NAMES)
        && let Some(blobs) = codec::encode_pose(hex, &legs, &pose)
    {
        residuals = blobs.map(Some);
    }
    let enc = |kind: &'static str, c: &Channel, pose_slot: Option<usize>| {
        let residual = pose_slot.and_then(|k| residuals[k].as_ref());
        let data = match residual {
            Some(r) if r.len() <= c.samples.len() => r.clone(),
            Some(r) => {
                let generic = codec::encode(&c.samples, steps(&c.name));
                if r.len() < generic.len() { r.clone() } else { generic }
            }
            None => codec::encode(&c.samples, steps(&c.name)),
        };
        Blob { kind, name: c.name.clone(), unit: c.unit.clone(), data }
    };
    let pose_slot = |name: &str| DOF_NAMES.iter().position(|d| *d == name);
    rec.channels
        .iter()
        .map(|c| enc("measured", c, pose_slot(&c.name)))
        .chain(rec.commands.iter().map(|c| enc("command", c, None)))
        .collect()
}

fn six<'a>(rec: &'a Recording, names: &[&str; 6]) -> Option<[&'a [f64]; 6]> {
    let mut out: [&[f64]; 6] = [&[]; 6];
    for (slot, name) in out.iter_mut().zip(names) {
        *slot = rec.channel(name)?.samples.as_slice();
    }
    Some(out)
}

/// Stores a run with its channels, spectra and findings (with their matches), and moves the
/// job to its final state, in one transaction. Returns the run id.
pub async fn store_run(pool: &AnyPool, r: RunRecord<'_>, blobs: Vec<Blob>) -> sqlx::Result<i64> {
    let verdict = match r.analysis {
        Some(a) => Some(name_of(&a.verdict.verdict)?),
        None => r.verdict.clone(),
    };
    let t = std::time::Instant::now();
    let ms = |t: std::time::Instant| t.elapsed().as_secs_f64() * 1e3;
    let mut tx = pool.begin().await?;
    let bytes = blobs.iter().chain(r.confirmations.iter().flat_map(|c| &c.blobs)).map(|b| b.data.len()).sum();
    let run_id = insert_run(&mut tx, &r, verdict.as_deref(), bytes).await?;
    let t_channels = std::time::Instant::now();
    insert_channels(&mut tx, run_id, blobs).await?;
    let channels_ms = ms(t_channels);
    let t_spectra = std::time::Instant::now();
    if let Some(a) = r.analysis {
        insert_spectra(&mut tx, run_id, a, super::is_postgres(pool)).await?;
        super::findings::insert_findings(&mut tx, run_id, &a.verdict.findings, r.matches).await?;
    }
    let spectra_ms = ms(t_spectra);
    super::confirmations::insert(&mut tx, run_id, r.confirmations).await?;
    super::jobs::finish_with_run(&mut tx, r.job_id, r.holder, r.end, run_id, verdict.as_deref(), r.error.as_deref()).await?;
    let t_commit = std::time::Instant::now();
    tx.commit().await?;
    tracing::debug!(run = run_id, total_ms = ms(t), channels_ms, spectra_ms, commit_ms = ms(t_commit), "run stored");
    Ok(run_id)
}

async fn insert_run(tx: &mut AnyConnection, r: &RunRecord<'_>, verdict: Option<&str>, bytes: usize) -> sqlx::Result<i64> {
    sqlx::query(
        "INSERT INTO runs (job_id, specimen_id, software_version, seed, spec_json, bench_params_json, baseline_json, sample_rate_hz, \
         samples, completed, verdict, confidence, summary_json, stored_bytes, created_at_ms, reference) \
         VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14, $15, $16) RETURNING id",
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
    .bind(i64::from(r.completed))
    .bind(verdict)
    .bind(r.analysis.map(|a| a.verdict.confidence))
    .bind(&r.summary_json)
    .bind(bytes as i64)
    .bind(now_ms())
    .bind(r.analysis.map(|a| a.reference.as_str()))
    .fetch_one(tx)
    .await?
    .try_get("id")
}

async fn insert_channels(tx: &mut AnyConnection, run_id: i64, blobs: Vec<Blob>) -> sqlx::Result<()> {
    insert_blobs(tx, "INSERT INTO channels (run_id, idx, kind, name, unit, data) VALUES ($1, $2, $3, $4, $5, $6)", &[run_id], blobs).await
}

/// Inserts encoded channels with `sql`, whose parameters are `keys`, then the channel's index,
/// kind, name, unit and data (the `channels` table, and the confirmations' own).
pub(super) async fn insert_blobs(tx: &mut AnyConnection, sql: &'static str, keys: &[i64], blobs: Vec<Blob>) -> sqlx::Result<()> {
    for (idx, b) in blobs.into_iter().enumerate() {
        let mut q = sqlx::query(sql);
        for k in keys {
            q = q.bind(*k);
        }
        q.bind(idx as i64).bind(b.kind).bind(b.name).bind(b.unit).bind(b.data).execute(&mut *tx).await?;
    }
    Ok(())
}

/// Spectrum rows a statement: at most 12 x 256 = 3072 parameters, within SQLite's 32766 and
/// PostgreSQL's 65535.
const SPECTRA_ROWS: usize = 256;

/// `INSERT INTO spectra ... VALUES` with `rows` rows of placeholders. PostgreSQL's share
/// `$1` and `$2` (run and channel), ten a row after them; SQLite's are anonymous, twelve a
/// row (SQLite looks a named parameter up by a linear search, which made a statement of
/// thousands of them 5 times slower than the JSON it replaces).
fn spectra_insert_sql(rows: usize, pg: bool) -> String {
    use std::fmt::Write;
    let mut sql = String::with_capacity(200 + rows * 64);
    sql.push_str(
        "INSERT INTO spectra (run_id, channel, idx, freq_hz, run_magnitude, baseline_magnitude, ratio_magnitude, \
         run_phase_rad, baseline_phase_rad, coherence, baseline_band_lower, baseline_band_upper) VALUES ",
    );
    for r in 0..rows {
        sql.push_str(if r == 0 { "(" } else { ", (" });
        if pg {
            let b = 3 + 10 * r;
            let _ = write!(sql, "$1, $2");
            for k in 0..10 {
                let _ = write!(sql, ", ${}", b + k);
            }
        } else {
            sql.push_str("?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?");
        }
        sql.push(')');
    }
    sql
}

/// Each channel's spectrum points (those with every value finite) as multi-row inserts of at
/// most [`SPECTRA_ROWS`] rows, every number bound.
async fn insert_spectra(tx: &mut AnyConnection, run_id: i64, a: &Analysis, pg: bool) -> sqlx::Result<()> {
    for c in &a.channels {
        let phase = a.phases.iter().find(|p| p.name == c.name);
        let at = |v: Option<&Vec<f64>>, i: usize| v.and_then(|v| v.get(i)).copied().filter(|x| x.is_finite());
        type Point = (usize, [f64; 4], [Option<f64>; 5]);
        let points: Vec<Point> = a
            .freq_hz
            .iter()
            .enumerate()
            .filter_map(|(i, f)| {
                let p = [*f, *c.run_magnitude.get(i)?, *c.baseline_magnitude.get(i)?, *c.ratio_magnitude.get(i)?];
                let extra = [
                    at(phase.map(|p| &p.run_phase_rad), i),
                    at(phase.map(|p| &p.baseline_phase_rad), i),
                    at(phase.map(|p| &p.coherence), i),
                    at(c.band_lower.as_ref(), i),
                    at(c.band_upper.as_ref(), i),
                ];
                p.iter().all(|v| v.is_finite()).then_some((i, p, extra))
            })
            .collect();
        // Multi-row inserts with every number bound (exact in both stores, no text on the
        // way), `SPECTRA_ROWS` rows a statement.
        for chunk in points.chunks(SPECTRA_ROWS) {
            // Placeholders only: no value is in the text.
            let sql = sqlx::AssertSqlSafe(spectra_insert_sql(chunk.len(), pg));
            let mut q = sqlx::query(sql).persistent(chunk.len() == SPECTRA_ROWS);
            if pg {
                q = q.bind(run_id).bind(&c.name);
            }
            for (i, p, extra) in chunk {
                if !pg {
                    q = q.bind(run_id).bind(&c.name);
                }
                q = q.bind(*i as i64);
                for v in p {
                    q = q.bind(*v);
                }
                for v in extra {
                    q = q.bind(*v);
                }
            }
            q.execute(&mut *tx).await?;
        }
    }
    Ok(())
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

fn run_of(r: &AnyRow) -> sqlx::Result<RunRow> {
    let j = |k: &str| -> sqlx::Result<serde_json::Value> { from_json(k, r.try_get(k)?) };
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
        completed: r.try_get::<i64, _>("completed")? != 0,
        verdict: r.try_get("verdict")?,
        confidence: r.try_get("confidence")?,
        summary: j("summary_json")?,
        stored_bytes: r.try_get("stored_bytes")?,
        created_at_ms: r.try_get("created_at_ms")?,
    })
}

/// A run by id.
pub async fn run(pool: &AnyPool, id: i64) -> sqlx::Result<Option<RunRow>> {
    sqlx::query("SELECT * FROM runs WHERE id = $1").bind(id).fetch_optional(pool).await?.as_ref().map(run_of).transpose()
}

/// The runs of a specimen, oldest first, at most `limit`.
pub async fn specimen_runs(pool: &AnyPool, specimen_id: i64, limit: i64) -> sqlx::Result<Vec<RunRow>> {
    sqlx::query("SELECT * FROM runs WHERE specimen_id = $1 ORDER BY id LIMIT $2")
        .bind(specimen_id)
        .bind(limit)
        .fetch_all(pool)
        .await?
        .iter()
        .map(run_of)
        .collect()
}

/// A run's stored channels, decoded: (kind, name, unit, samples).
pub async fn run_channels(pool: &AnyPool, id: i64) -> anyhow::Result<Vec<(String, String, String, Vec<f64>)>> {
    let rows = sqlx::query("SELECT kind, name, unit, data FROM channels WHERE run_id = $1 ORDER BY idx").bind(id).fetch_all(pool).await?;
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
        let spec: String = sqlx::query("SELECT spec_json FROM runs WHERE id = $1").bind(id).fetch_one(pool).await?.try_get(0)?;
        let bench = serde_json::from_str::<hexbench_sim::JobSpec>(&spec)?.bench.build()?;
        let find = |name: &str| out.iter().position(|c: &(String, String, String, Vec<f64>)| c.1 == name);
        let mut legs_idx = [0usize; 6];
        let mut blob_of: [Option<usize>; 6] = [None; 6];
        for k in 0..6 {
            legs_idx[k] = find(LEG_NAMES[k]).ok_or_else(|| anyhow::anyhow!("run {id}: pose residuals without legs"))?;
            let at = find(DOF_NAMES[k]).ok_or_else(|| anyhow::anyhow!("run {id}: missing pose channel"))?;
            blob_of[k] = residuals.iter().position(|(i, _)| *i == at);
        }
        let blobs: Option<Vec<&[u8]>> = blob_of.iter().map(|b| b.map(|j| residuals[j].1.as_slice())).collect();
        let blobs = blobs.ok_or_else(|| anyhow::anyhow!("run {id}: pose channels partly residuals"))?;
        let legs: [&[f64]; 6] = std::array::from_fn(|k| out[legs_idx[k]].3.as_slice());
        let refs: [&[u8]; 6] = std::array::from_fn(|k| blobs[k]);
        let pose = codec::decode_pose(bench.hexapod(), &legs, &refs)?;
        let at: Vec<Option<usize>> = (0..6).map(|k| find(DOF_NAMES[k])).collect();
        for (k, samples) in pose.into_iter().enumerate() {
            if let Some(at) = at[k] {
                out[at].3 = samples;
            }
        }
    }
    Ok(out)
}

/// A run's recording.
pub async fn recording(pool: &AnyPool, run_id: i64, sample_rate_hz: f64) -> anyhow::Result<Recording> {
    let mut rec = Recording { sample_rate_hz, channels: Vec::new(), commands: Vec::new() };
    for (kind, name, unit, samples) in run_channels(pool, run_id).await? {
        let c = Channel::new(name, unit, samples);
        if kind == "command" { rec.commands.push(c) } else { rec.channels.push(c) }
    }
    Ok(rec)
}

/// The command a run's FRFs are referred to (`cmd_z`), when it has an analysis.
pub async fn run_reference(pool: &AnyPool, run_id: i64) -> sqlx::Result<Option<String>> {
    Ok(sqlx::query("SELECT reference FROM runs WHERE id = $1")
        .bind(run_id)
        .fetch_optional(pool)
        .await?
        .and_then(|r| r.try_get("reference").ok()))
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
    /// Phase of the run's FRF in rad (null for runs stored before phases were).
    pub run_phase_rad: Option<f64>,
    /// Phase of the baseline's FRF in rad.
    pub baseline_phase_rad: Option<f64>,
    /// The run's segment-averaged coherence with the reference, 0..=1 (docs/SERVICE.md).
    pub coherence: Option<f64>,
    /// Against several baselines (a specimen's): the lower edge of the band of their
    /// magnitudes, mean |FRF| minus `band_k_sigma` standard deviations (null against one
    /// baseline). `baseline_magnitude` is |mean FRF|, at most their mean |FRF|.
    pub baseline_band_lower: Option<f64>,
    /// The upper edge of the baselines' band, mean plus `band_k_sigma` standard deviations.
    pub baseline_band_upper: Option<f64>,
}

/// A run's spectra: channel -> points.
pub async fn spectra(pool: &AnyPool, run_id: i64, channel: Option<&str>) -> sqlx::Result<Vec<(String, Vec<SpectrumPoint>)>> {
    let rows = sqlx::query(
        "SELECT channel, freq_hz, run_magnitude, baseline_magnitude, ratio_magnitude, run_phase_rad, baseline_phase_rad, coherence, \
         baseline_band_lower, baseline_band_upper FROM spectra \
         WHERE run_id = $1 AND ($2 IS NULL OR channel = $3) ORDER BY channel, idx",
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
            run_phase_rad: r.try_get("run_phase_rad")?,
            baseline_phase_rad: r.try_get("baseline_phase_rad")?,
            coherence: r.try_get("coherence")?,
            baseline_band_lower: r.try_get("baseline_band_lower")?,
            baseline_band_upper: r.try_get("baseline_band_upper")?,
        };
        match out.last_mut() {
            Some((c, v)) if *c == ch => v.push(p),
            _ => out.push((ch, vec![p])),
        }
    }
    Ok(out)
}
