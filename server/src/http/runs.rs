//! `/api/runs`: summary, signals, spectra, findings, comparison and exports.

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use hexbench_analysis::{Channel, Recording, Verdict};
use serde::Serialize;

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, only_params, parse_id, query_map};
use crate::store::{self, FindingRow, RunRow, SpectrumPoint};

/// Rows per piece of a streamed CSV.
const CSV_ROWS_PER_PIECE: usize = 4096;

/// A streamed body: the pieces `produce` sends, made on a blocking thread and at most two
/// pieces ahead of the client (bounded memory whatever the run's length). `permit` (a place
/// among the expensive reads) is held until the last piece is made.
fn stream_body(
    permit: tokio::sync::OwnedSemaphorePermit,
    produce: impl FnOnce(&mut dyn FnMut(String) -> bool) + Send + 'static,
) -> axum::body::Body {
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<axum::body::Bytes, std::io::Error>>(2);
    tokio::task::spawn_blocking(move || {
        let _permit = permit;
        produce(&mut |piece| tx.blocking_send(Ok(axum::body::Bytes::from(piece))).is_ok());
    });
    axum::body::Body::from_stream(tokio_stream::wrappers::ReceiverStream::new(rx))
}

/// A recording's full-rate CSV, streamed ([`stream_body`]).
fn csv_stream(permit: tokio::sync::OwnedSemaphorePermit, rec: Recording) -> ApiResult<axum::body::Body> {
    // Checked before the first byte, so a bad recording is a status, not a cut stream.
    hexbench_analysis::csv_chunks(&rec, 0.0, CSV_ROWS_PER_PIECE).map_err(|e| ApiError::Internal(anyhow::anyhow!("{e}")))?;
    Ok(stream_body(permit, move |send| {
        if let Ok(pieces) = hexbench_analysis::csv_chunks(&rec, 0.0, CSV_ROWS_PER_PIECE) {
            for p in pieces {
                if !send(p) {
                    return; // the client went away
                }
            }
        }
    }))
}

/// Full-rate signals as JSON, streamed one channel at a time ([`stream_body`]): the same
/// document as [`Signals`] serialised whole.
fn json_stream(permit: tokio::sync::OwnedSemaphorePermit, run_id: i64, rec: Recording) -> axum::body::Body {
    stream_body(permit, move |send| {
        let head =
            serde_json::json!({"run_id": run_id, "sample_rate_hz": rec.sample_rate_hz, "decimate": 1, "method": "none", "t0_s": 0.0});
        let mut head = head.to_string();
        head.pop(); // the closing brace: the channels follow
        head.push_str(",\"channels\":[");
        if !send(head) {
            return;
        }
        let kinds = rec.channels.into_iter().map(|c| ("measured", c)).chain(rec.commands.into_iter().map(|c| ("command", c)));
        for (i, (kind, c)) in kinds.enumerate() {
            let ch = SignalChannel { name: c.name, unit: c.unit, kind, samples: c.samples, min: None, max: None };
            let Ok(mut text) = serde_json::to_string(&ch) else { return };
            if i > 0 {
                text.insert(0, ',');
            }
            if !send(text) {
                return;
            }
        }
        send("]}".to_owned());
    })
}

/// A place among the expensive reads (full recordings, comparisons), waiting up to 30 s for
/// one; past that, 503 `busy` with `Retry-After`.
async fn heavy_read(s: &AppState) -> ApiResult<tokio::sync::OwnedSemaphorePermit> {
    match tokio::time::timeout(std::time::Duration::from_secs(30), s.heavy_reads.clone().acquire_owned()).await {
        Ok(Ok(p)) => Ok(p),
        _ => Err(ApiError::Busy { retry_after_s: 5 }),
    }
}

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/runs/{id}", get(summary))
        .route("/api/runs/{id}/signals", get(signals))
        .route("/api/runs/{id}/spectra", get(spectra))
        .route("/api/runs/{id}/findings", get(findings))
        .route("/api/runs/{a}/compare/{b}", get(compare))
        .route("/api/runs/{id}/export", get(export))
        .route("/api/runs/{id}/report", get(report))
        .route("/api/runs/{id}/confirmations", get(confirmations))
        .route("/api/runs/{id}/confirmations/{idx}/signals", get(confirmation_signals))
}

/// A run's confirmation measurements (the narrow sweeps its job added around uncertain
/// findings), in the order of the findings they confirm: each one's job spec, twin seed,
/// samples and judgement (empty when it had none).
#[utoipa::path(get, path = "/api/runs/{id}/confirmations", tag = "runs", params(("id" = i64, Path)),
    responses((status = 200, body = Vec<store::confirmations::ConfirmationRow>), (status = 404, body = ErrorBody)))]
async fn confirmations(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Json<Vec<store::confirmations::ConfirmationRow>>> {
    let run = load_run(&s, &id).await?;
    Ok(Json(store::confirmations::confirmations(&s.pool, run.id).await?))
}

/// The full-rate signals of a run's confirmation measurement `idx` (from 0), as JSON (the
/// layout of `/api/runs/{id}/signals`) or CSV.
#[utoipa::path(get, path = "/api/runs/{id}/confirmations/{idx}/signals", tag = "runs",
    params(("id" = i64, Path), ("idx" = i64, Path, description = "the confirmation's index, from 0"),
           ("format" = Option<String>, Query, description = "json (default) | csv")),
    responses((status = 200, body = Signals), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 503, body = ErrorBody)))]
async fn confirmation_signals(State(s): State<AppState>, Path((id, idx)): Path<(String, String)>, q: QueryMap) -> ApiResult<Response> {
    let q = query_map(q)?;
    only_params(&q, &["format"])?;
    let format = q.get("format").map_or("json", String::as_str);
    if format != "json" && format != "csv" {
        return Err(ApiError::bad("format", "must be json or csv"));
    }
    let run = load_run(&s, &id).await?;
    let idx = idx.parse::<i64>().ok().filter(|i| *i >= 0).ok_or(ApiError::NotFound { what: "confirmation" })?;
    let permit = heavy_read(&s).await?;
    let rec = store::confirmations::recording(&s.pool, run.id, idx).await?.ok_or(ApiError::NotFound { what: "confirmation" })?;
    if format == "csv" {
        return Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv_stream(permit, rec)?).into_response());
    }
    Ok(([(header::CONTENT_TYPE, "application/json")], json_stream(permit, run.id, rec)).into_response())
}

/// A run's printable test report: one HTML page laid out for A4 (print it to paper or PDF
/// from the browser): the specimen, the bench and every parameter, the excitation, the
/// software version, the verdict with each finding and its confirmation, the spectra overlays
/// as SVG, and who ran it and when.
#[utoipa::path(get, path = "/api/runs/{id}/report", tag = "runs", params(("id" = i64, Path)),
    responses((status = 200, description = "The report page", content_type = "text/html", body = String), (status = 404, body = ErrorBody)))]
async fn report(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    let mut run = load_run(&s, &id).await?;
    annotate_findings(&s, &mut run).await?;
    let job = store::job(&s.pool, run.job_id).await?;
    let specimen = match run.specimen_id {
        Some(sid) => store::specimen(&s.pool, sid).await?,
        None => None,
    };
    let bench = match &job {
        Some(j) => store::bench(&s.pool, j.bench_id).await?,
        None => None,
    };
    let findings = store::findings(&s.pool, run.id, false).await?;
    let reference = reference_of(&s, &run).await?;
    let spectra: Vec<crate::report::PlotSpectrum> = store::spectra(&s.pool, run.id, None)
        .await?
        .into_iter()
        .map(|(channel, points)| {
            let c = ChannelSpectrum::new(channel, &reference, points);
            crate::report::PlotSpectrum { channel: c.channel, reference: c.reference, frf_unit: c.frf_unit, points: c.points }
        })
        .collect();
    let page = crate::report::html(&crate::report::ReportInput {
        run: &run,
        job: job.as_ref(),
        specimen: specimen.as_ref(),
        bench: bench.as_ref(),
        findings: &findings,
        spectra: &spectra,
        generated_at_ms: crate::store::now_ms(),
    });
    Ok(([(header::CONTENT_TYPE, "text/html; charset=utf-8")], page).into_response())
}

async fn load_run(s: &AppState, id: &str) -> ApiResult<RunRow> {
    let id = parse_id(id, "run")?;
    store::run(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "run" })
}

/// A run's summary: verdict, findings, seed, software version, spec and every parameter.
#[utoipa::path(get, path = "/api/runs/{id}", tag = "runs", params(("id" = i64, Path)),
    responses((status = 200, body = RunRow), (status = 404, body = ErrorBody)))]
async fn summary(State(s): State<AppState>, Path(id): Path<String>) -> ApiResult<Response> {
    const CACHED_SUMMARIES: usize = 4096;
    let key = parse_id(&id, "run")?;
    let hit = s.summaries.lock().unwrap_or_else(|e| e.into_inner()).get(&key).cloned();
    let body = match hit {
        Some(b) => b,
        None => {
            let mut run = load_run(&s, &id).await?;
            annotate_findings(&s, &mut run).await?;
            let b = axum::body::Bytes::from(serde_json::to_vec(&run).map_err(|e| ApiError::Internal(e.into()))?);
            let mut cache = s.summaries.lock().unwrap_or_else(|e| e.into_inner());
            if cache.len() >= CACHED_SUMMARIES {
                cache.clear();
            }
            cache.insert(key, b.clone());
            b
        }
    };
    Ok(([(header::CONTENT_TYPE, "application/json")], body).into_response())
}

/// Gives each finding of the summary's verdict its `finding_id`, `signature` and `novel`
/// (the findings rows were stored in the verdict's order).
async fn annotate_findings(s: &AppState, run: &mut RunRow) -> ApiResult<()> {
    let mut rows = store::findings(&s.pool, run.id, false).await?;
    rows.sort_by_key(|f| f.id);
    if let Some(list) = run.summary.pointer_mut("/verdict/findings").and_then(|v| v.as_array_mut()) {
        for (f, row) in list.iter_mut().zip(&rows) {
            if let Some(o) = f.as_object_mut() {
                o.insert("finding_id".into(), row.id.into());
                o.insert("signature".into(), serde_json::to_value(&row.signature).unwrap_or_default());
                o.insert("novel".into(), row.novel.into());
            }
        }
    }
    Ok(())
}

/// One channel of signals.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct SignalChannel {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// `measured` or `command`.
    pub kind: &'static str,
    /// Samples at `sample_rate_hz`, sample `k` at `t0_s + k / sample_rate_hz`: the recorded
    /// samples, or decimated each block's mean.
    pub samples: Vec<f64>,
    /// With `method=minmax`: the smallest sample of each block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<Vec<f64>>,
    /// With `method=minmax`: the largest sample of each block.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<Vec<f64>>,
}

/// Signals of a run.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Signals {
    /// Run.
    pub run_id: i64,
    /// Sample rate of these samples (the run's divided by `decimate`).
    pub sample_rate_hz: f64,
    /// Decimation factor (1: full rate, bit for bit as recorded).
    pub decimate: usize,
    /// How blocks of `decimate` samples became one: `none` (full rate), `mean` (the block's
    /// mean, a boxcar) or `minmax` (the mean, and the block's min and max: an envelope). A
    /// trailing partial block is dropped.
    pub method: &'static str,
    /// Time of the first value in s: the centre of the first block, `(decimate - 1) / 2`
    /// recorded samples after the run's start (0 at full rate).
    pub t0_s: f64,
    /// Channels.
    pub channels: Vec<SignalChannel>,
}

async fn load_recording(s: &AppState, run: &RunRow) -> ApiResult<Recording> {
    Ok(store::recording(&s.pool, run.id, run.sample_rate_hz).await?)
}

/// A run's signals, full rate or decimated by blocks of `decimate` samples (`method=mean`: each
/// block's mean; `minmax`: its mean, min and max), each value stamped at its block's centre
/// (`t0_s`; the CSV's time column), as JSON or CSV.
#[utoipa::path(get, path = "/api/runs/{id}/signals", tag = "runs",
    params(("id" = i64, Path), ("decimate" = Option<usize>, Query, description = "1..=10000, default 1"),
           ("format" = Option<String>, Query, description = "json (default) | csv"),
           ("method" = Option<String>, Query, description = "mean (default) | minmax: how a block becomes one value; minmax adds each block's min and max (CSV columns NAME_min, NAME_max)"),
           ("channels" = Option<String>, Query, description = "comma-separated names (default: all)")),
    responses((status = 200, body = Signals), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
              (status = 503, body = ErrorBody)))]
async fn signals(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Response> {
    let q = query_map(q)?;
    only_params(&q, &["decimate", "format", "channels", "method"])?;
    let run = load_run(&s, &id).await?;
    let decimate = match q.get("decimate") {
        None => 1,
        Some(v) => v
            .parse::<usize>()
            .ok()
            .filter(|d| (1..=10_000).contains(d))
            .ok_or_else(|| ApiError::bad("decimate", "must be an integer within 1..=10000"))?,
    };
    let format = q.get("format").map_or("json", String::as_str);
    if format != "json" && format != "csv" {
        return Err(ApiError::bad("format", "must be json or csv"));
    }
    let minmax = match q.get("method").map(String::as_str) {
        None | Some("mean") => false,
        Some("minmax") => true,
        Some(_) => return Err(ApiError::bad("method", "must be mean or minmax")),
    };
    let permit = heavy_read(&s).await?;
    let mut rec = load_recording(&s, &run).await?;
    if let Some(names) = q.get("channels") {
        let want: Vec<&str> = names.split(',').map(str::trim).filter(|n| !n.is_empty()).collect();
        if want.iter().any(|n| rec.channel(n).is_none() && rec.command(n).is_none()) {
            return Err(ApiError::NotFound { what: "channel" });
        }
        rec.channels.retain(|c| want.contains(&c.name.as_str()));
        rec.commands.retain(|c| want.contains(&c.name.as_str()));
    }
    let method = match (decimate, minmax) {
        (1, _) => "none",
        (_, false) => "mean",
        (_, true) => "minmax",
    };
    if decimate == 1 {
        // Full rate: streamed, never built whole.
        if format == "csv" {
            return Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv_stream(permit, rec)?).into_response());
        }
        debug_assert_eq!(method, "none");
        return Ok(([(header::CONTENT_TYPE, "application/json")], json_stream(permit, run.id, rec)).into_response());
    }
    let t0_s = (decimate - 1) as f64 / 2.0 / rec.sample_rate_hz;
    // Each channel's (mean, min and max) blocks.
    type Blocks = Vec<Block>;
    let (fs, measured, commands) = tokio::task::spawn_blocking(move || -> hexbench_analysis::Result<(f64, Blocks, Blocks)> {
        let dec = |cs: Vec<Channel>| -> hexbench_analysis::Result<Blocks> {
            cs.into_iter()
                .map(|c| {
                    let env = minmax.then(|| hexbench_analysis::decimate_minmax(&c.samples, decimate)).transpose()?;
                    let mean = hexbench_analysis::decimate_boxcar(&c.samples, decimate)?;
                    Ok((Channel::new(c.name, c.unit, mean), env))
                })
                .collect()
        };
        if !rec.is_empty() {
            rec.validate()?;
        }
        Ok((rec.sample_rate_hz / decimate as f64, dec(rec.channels)?, dec(rec.commands)?))
    })
    .await
    .map_err(|e| ApiError::Internal(e.into()))?
    .map_err(|e| ApiError::bad("decimate", e.to_string()))?;
    if format == "csv" {
        // With minmax, NAME_min and NAME_max follow each channel's mean.
        let cols = |blocks: &Blocks| -> Vec<Channel> {
            blocks
                .iter()
                .flat_map(|(c, env)| {
                    let mut v = vec![c.clone()];
                    if let Some((lo, hi)) = env {
                        v.push(Channel::new(format!("{}_min", c.name), c.unit.clone(), lo.clone()));
                        v.push(Channel::new(format!("{}_max", c.name), c.unit.clone(), hi.clone()));
                    }
                    v
                })
                .collect()
        };
        let out = Recording { sample_rate_hz: fs, channels: cols(&measured), commands: cols(&commands) };
        let csv = hexbench_analysis::write_csv_from(&out, t0_s).map_err(|e| ApiError::Internal(anyhow::anyhow!("{e}")))?;
        return Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv).into_response());
    }
    let chan = |kind: &'static str| {
        move |(c, env): Block| {
            let (min, max) = env.map_or((None, None), |(lo, hi)| (Some(lo), Some(hi)));
            SignalChannel { name: c.name, unit: c.unit, kind, samples: c.samples, min, max }
        }
    };
    let mut channels: Vec<SignalChannel> = measured.into_iter().map(chan("measured")).collect();
    channels.extend(commands.into_iter().map(chan("command")));
    Ok(Json(Signals { run_id: run.id, sample_rate_hz: fs, decimate, method, t0_s, channels }).into_response())
}

/// A decimated channel: its block means, and with `minmax` each block's min and max.
type Block = (Channel, Option<(Vec<f64>, Vec<f64>)>);

/// Spectra of one channel.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ChannelSpectrum {
    /// Channel (pose, leg or wrench DOF).
    pub channel: String,
    /// The channel's unit (`m`, `rad`, `N`, `N m`).
    pub unit: String,
    /// What the FRF is referred to: the driven DOF's command (`cmd_z`), or for a wrench
    /// channel the driven pose DOF (`z`).
    pub reference: String,
    /// The reference's unit.
    pub reference_unit: String,
    /// The FRF's unit, `unit/reference_unit` (`m/m`, `rad/m`, `N/m`).
    pub frf_unit: String,
    /// Points on the analysis grid: magnitudes, phases (rad) and the run's coherence.
    pub points: Vec<SpectrumPoint>,
}

impl ChannelSpectrum {
    fn new(channel: String, reference: &str, points: Vec<SpectrumPoint>) -> Self {
        let (unit, reference, reference_unit) = match crate::uff::frf_axes(&channel, reference) {
            Some((r, q)) => (r.unit.to_owned(), q.name, q.unit.to_owned()),
            None => (String::new(), reference.to_owned(), String::new()),
        };
        let frf_unit = format!("{unit}/{reference_unit}");
        Self { channel, unit, reference, reference_unit, frf_unit, points }
    }
}

/// The command a run's FRFs are referred to: the one its analysis stored, or for a run stored
/// before, its excitation's largest DOF weight.
async fn reference_of(s: &AppState, run: &RunRow) -> ApiResult<String> {
    if let Some(r) = store::run_reference(&s.pool, run.id).await? {
        return Ok(r);
    }
    let dofs = run.spec.pointer("/excitation/dofs").and_then(serde_json::Value::as_object);
    let top = dofs.and_then(|d| {
        d.iter().filter_map(|(k, v)| Some((k, v.as_f64()?.abs()))).max_by(|a, b| a.1.total_cmp(&b.1)).map(|(k, _)| k.clone())
    });
    Ok(format!("cmd_{}", top.unwrap_or_else(|| "z".into())))
}

/// FRFs per channel on the analysis grid: magnitudes (run, baseline, ratio), phases (run,
/// baseline) and the run's segment-averaged coherence, with the channel's, the reference's
/// and the FRF's units.
#[utoipa::path(get, path = "/api/runs/{id}/spectra", tag = "runs",
    params(("id" = i64, Path), ("channel" = Option<String>, Query, description = "one channel (default: all)")),
    responses((status = 200, body = Vec<ChannelSpectrum>), (status = 404, body = ErrorBody)))]
async fn spectra(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Json<Vec<ChannelSpectrum>>> {
    let q = query_map(q)?;
    only_params(&q, &["channel"])?;
    let run = load_run(&s, &id).await?;
    let rows = store::spectra(&s.pool, run.id, q.get("channel").map(String::as_str)).await?;
    if rows.is_empty() && q.contains_key("channel") {
        return Err(ApiError::NotFound { what: "channel" });
    }
    let reference = reference_of(&s, &run).await?;
    Ok(Json(rows.into_iter().map(|(channel, points)| ChannelSpectrum::new(channel, &reference, points)).collect()))
}

/// Findings of a run, by frequency, each with the known fault it matches (`signature`,
/// `novel`): the match stored with the run, or with `rematch=true` the library as it is now.
#[utoipa::path(get, path = "/api/runs/{id}/findings", tag = "runs",
    params(("id" = i64, Path), ("rematch" = Option<bool>, Query, description = "match against the current library (default false)")),
    responses((status = 200, body = Vec<FindingRow>), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn findings(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Json<Vec<FindingRow>>> {
    let q = query_map(q)?;
    only_params(&q, &["rematch"])?;
    let rematch = match q.get("rematch").map(String::as_str) {
        None | Some("false") | Some("0") => false,
        Some("true") | Some("1") => true,
        Some(_) => return Err(ApiError::bad("rematch", "must be true or false")),
    };
    let run = load_run(&s, &id).await?;
    Ok(Json(store::findings(&s.pool, run.id, rematch).await?))
}

/// The analysis model of the bench a run was recorded on (pneumatic or electric, from its
/// spec's `bench.model`, with its stored parameters).
fn bench_model(run: &RunRow, field: &str) -> ApiResult<Box<dyn hexbench_analysis::BenchModel + Send + Sync>> {
    let unusable = |e: String| ApiError::invalid(field, format!("run {}'s bench parameters cannot be used: {e}", run.id));
    let bench = match run.spec.pointer("/bench/model").and_then(serde_json::Value::as_str) {
        Some("electric") => {
            let params: hexbench_sim::electric::ElectricParams =
                serde_json::from_value(run.bench_params.clone()).map_err(|e| unusable(e.to_string()))?;
            hexbench_sim::Bench::Electric(Box::new(
                hexbench_sim::electric::ElectricBench::new(params).map_err(|e| unusable(e.to_string()))?,
            ))
        }
        _ => {
            let params: hexbench_sim::pneumatic::PneumaticParams =
                serde_json::from_value(run.bench_params.clone()).map_err(|e| unusable(e.to_string()))?;
            hexbench_sim::Bench::Pneumatic(Box::new(
                hexbench_sim::pneumatic::PneumaticBench::new(params).map_err(|e| unusable(e.to_string()))?,
            ))
        }
    };
    let payload: Option<hexbench_sim::Payload> = match run.spec.get("payload") {
        Some(p) => Some(serde_json::from_value(p.clone()).map_err(|e| unusable(format!("payload: {e}")))?),
        None => None,
    };
    Ok(crate::bridge::model_of(&bench, payload.as_ref()))
}

/// Why a run has no spectra (a 409 naming it): its job ended before the analysis, or it is a
/// positioning run.
async fn no_spectra(s: &AppState, run: &RunRow) -> ApiResult<ApiError> {
    let job = store::job(&s.pool, run.job_id).await?;
    let why = match job.as_ref().and_then(|j| j.end_reason.map(|r| (r, j.end_run_time_s))) {
        Some((crate::job::EndReason::Completed, _)) => "it has no frequency analysis (a positioning run)".to_owned(),
        Some((r, Some(t))) => format!("its job ended ({}) at t = {t:.3} s of the run, before the analysis", r.name()),
        Some((r, None)) => format!("its job ended ({}) before the analysis", r.name()),
        None if !run.completed => "it is incomplete: its job ended before the analysis".to_owned(),
        None => "it has no frequency analysis".to_owned(),
    };
    Ok(ApiError::Conflict { field: None, message: format!("run {} has no spectra: {why} ({} samples recorded)", run.id, run.samples) })
}

/// Compare two runs: the analysis of `a` against `b` as its baseline.
#[utoipa::path(get, path = "/api/runs/{a}/compare/{b}", tag = "runs", params(("a" = i64, Path), ("b" = i64, Path)),
    responses((status = 200, body = Object), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody),
              (status = 503, body = ErrorBody)))]
async fn compare(State(s): State<AppState>, Path((a, b)): Path<(String, String)>) -> ApiResult<Json<Verdict>> {
    let ra = load_run(&s, &a).await?;
    let rb = load_run(&s, &b).await?;
    let model = bench_model(&ra, "a")?;
    let permit = heavy_read(&s).await?;
    let (reca, recb) = (load_recording(&s, &ra).await?, load_recording(&s, &rb).await?);
    let v = tokio::task::spawn_blocking(move || {
        let _permit = permit;
        hexbench_analysis::Detector::new(hexbench_analysis::DetectConfig::default()).detect(
            &reca,
            std::slice::from_ref(&recb),
            Some(model.as_ref()),
        )
    })
    .await
    .map_err(|e| ApiError::Internal(e.into()))?
    .map_err(|e| ApiError::invalid("b", format!("runs {} and {} cannot be compared: {e}", ra.id, rb.id)))?;
    Ok(Json(v))
}

/// Export a run: `format=json` (summary, findings, spectra), `csv` (full-rate signals) or
/// `uff58` (spectra and FRFs as UFF dataset 58, ASCII).
#[utoipa::path(get, path = "/api/runs/{id}/export", tag = "runs",
    params(("id" = i64, Path), ("format" = Option<String>, Query, description = "json (default) | csv | uff58")),
    responses((status = 200, description = "the export file"), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody),
               (status = 409, description = "uff58 of a run without spectra (its job ended before the analysis)", body = ErrorBody),
               (status = 503, body = ErrorBody)))]
async fn export(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Response> {
    let q = query_map(q)?;
    only_params(&q, &["format"])?;
    let run = load_run(&s, &id).await?;
    let disposition = |ext: &str| format!("attachment; filename=\"run-{}.{ext}\"", run.id);
    match q.get("format").map_or("json", String::as_str) {
        "json" => {
            let findings = store::findings(&s.pool, run.id, false).await?;
            let reference = reference_of(&s, &run).await?;
            let spectra: Vec<ChannelSpectrum> = store::spectra(&s.pool, run.id, None)
                .await?
                .into_iter()
                .map(|(channel, points)| ChannelSpectrum::new(channel, &reference, points))
                .collect();
            let body = serde_json::json!({"run": run, "findings": findings, "spectra": spectra});
            Ok(([(header::CONTENT_DISPOSITION, disposition("json"))], Json(body)).into_response())
        }
        "csv" => {
            let permit = heavy_read(&s).await?;
            let rec = load_recording(&s, &run).await?;
            let csv = csv_stream(permit, rec)?;
            Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()), (header::CONTENT_DISPOSITION, disposition("csv"))], csv)
                .into_response())
        }
        "uff58" => {
            let spectra = store::spectra(&s.pool, run.id, None).await?;
            if spectra.is_empty() {
                return Err(no_spectra(&s, &run).await?);
            }
            let text = crate::uff::write_uff58(run.id, &reference_of(&s, &run).await?, &spectra);
            Ok((
                [(header::CONTENT_TYPE, "text/plain; charset=us-ascii".to_owned()), (header::CONTENT_DISPOSITION, disposition("uff"))],
                text,
            )
                .into_response())
        }
        _ => Err(ApiError::bad("format", "must be json, csv or uff58")),
    }
}
