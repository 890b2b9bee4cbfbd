//! `/api/runs`: summary, signals, spectra, findings, comparison and exports.

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use hexbench_analysis::{Recording, Verdict};
use serde::Serialize;

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, only_params, parse_id, query_map};
use crate::bridge::PneumaticModel;
use crate::store::{self, FindingRow, RunRow, SpectrumPoint};

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/runs/{id}", get(summary))
        .route("/api/runs/{id}/signals", get(signals))
        .route("/api/runs/{id}/spectra", get(spectra))
        .route("/api/runs/{id}/findings", get(findings))
        .route("/api/runs/{a}/compare/{b}", get(compare))
        .route("/api/runs/{id}/export", get(export))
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
    /// Samples at `sample_rate_hz`.
    pub samples: Vec<f64>,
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
    /// Channels.
    pub channels: Vec<SignalChannel>,
}

async fn load_recording(s: &AppState, run: &RunRow) -> ApiResult<Recording> {
    Ok(store::recording(&s.pool, run.id, run.sample_rate_hz).await?)
}

/// A run's signals, full rate or decimated (boxcar block averages), as JSON or CSV.
#[utoipa::path(get, path = "/api/runs/{id}/signals", tag = "runs",
    params(("id" = i64, Path), ("decimate" = Option<usize>, Query, description = "1..=10000, default 1"),
           ("format" = Option<String>, Query, description = "json (default) | csv"),
           ("channels" = Option<String>, Query, description = "comma-separated names (default: all)")),
    responses((status = 200, body = Signals), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn signals(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Response> {
    let q = query_map(q)?;
    only_params(&q, &["decimate", "format", "channels"])?;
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
    let mut rec = load_recording(&s, &run).await?;
    if let Some(names) = q.get("channels") {
        let want: Vec<&str> = names.split(',').map(str::trim).filter(|n| !n.is_empty()).collect();
        if want.iter().any(|n| rec.channel(n).is_none() && rec.command(n).is_none()) {
            return Err(ApiError::NotFound { what: "channel" });
        }
        rec.channels.retain(|c| want.contains(&c.name.as_str()));
        rec.commands.retain(|c| want.contains(&c.name.as_str()));
    }
    if decimate > 1 {
        rec = tokio::task::spawn_blocking(move || rec.decimated(decimate))
            .await
            .map_err(|e| ApiError::Internal(e.into()))?
            .map_err(|e| ApiError::bad("decimate", e.to_string()))?;
    }
    if format == "csv" {
        let csv = hexbench_analysis::write_csv(&rec).map_err(|e| ApiError::Internal(anyhow::anyhow!("{e}")))?;
        return Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv).into_response());
    }
    let mut channels: Vec<SignalChannel> =
        rec.channels.into_iter().map(|c| SignalChannel { name: c.name, unit: c.unit, kind: "measured", samples: c.samples }).collect();
    channels.extend(rec.commands.into_iter().map(|c| SignalChannel { name: c.name, unit: c.unit, kind: "command", samples: c.samples }));
    Ok(Json(Signals { run_id: run.id, sample_rate_hz: rec.sample_rate_hz, decimate, channels }).into_response())
}

/// Spectra of one channel.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct ChannelSpectrum {
    /// Channel (pose, leg or wrench DOF).
    pub channel: String,
    /// Points on the analysis grid.
    pub points: Vec<SpectrumPoint>,
}

/// FRF magnitudes (run, baseline, ratio) per channel on the analysis grid.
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
    Ok(Json(rows.into_iter().map(|(channel, points)| ChannelSpectrum { channel, points }).collect()))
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

fn bench_model(run: &RunRow) -> ApiResult<PneumaticModel> {
    let params: hexbench_sim::pneumatic::PneumaticParams =
        serde_json::from_value(run.bench_params.clone()).map_err(|e| ApiError::Internal(e.into()))?;
    let bench = hexbench_sim::pneumatic::PneumaticBench::new(params).map_err(|e| ApiError::Internal(e.into()))?;
    Ok(PneumaticModel::new(bench))
}

/// Compare two runs: the analysis of `a` against `b` as its baseline.
#[utoipa::path(get, path = "/api/runs/{a}/compare/{b}", tag = "runs", params(("a" = i64, Path), ("b" = i64, Path)),
    responses((status = 200, body = Object), (status = 404, body = ErrorBody), (status = 422, body = ErrorBody)))]
async fn compare(State(s): State<AppState>, Path((a, b)): Path<(String, String)>) -> ApiResult<Json<Verdict>> {
    let ra = load_run(&s, &a).await?;
    let rb = load_run(&s, &b).await?;
    let model = bench_model(&ra)?;
    let (reca, recb) = (load_recording(&s, &ra).await?, load_recording(&s, &rb).await?);
    let v = tokio::task::spawn_blocking(move || {
        hexbench_analysis::Detector::new(hexbench_analysis::DetectConfig::default()).detect(
            &reca,
            std::slice::from_ref(&recb),
            Some(&model),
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
    responses((status = 200, description = "the export file"), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn export(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Response> {
    let q = query_map(q)?;
    only_params(&q, &["format"])?;
    let run = load_run(&s, &id).await?;
    let disposition = |ext: &str| format!("attachment; filename=\"run-{}.{ext}\"", run.id);
    match q.get("format").map_or("json", String::as_str) {
        "json" => {
            let findings = store::findings(&s.pool, run.id, false).await?;
            let spectra: Vec<ChannelSpectrum> = store::spectra(&s.pool, run.id, None)
                .await?
                .into_iter()
                .map(|(channel, points)| ChannelSpectrum { channel, points })
                .collect();
            let body = serde_json::json!({"run": run, "findings": findings, "spectra": spectra});
            Ok(([(header::CONTENT_DISPOSITION, disposition("json"))], Json(body)).into_response())
        }
        "csv" => {
            let rec = load_recording(&s, &run).await?;
            let csv = hexbench_analysis::write_csv(&rec).map_err(|e| ApiError::Internal(anyhow::anyhow!("{e}")))?;
            Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()), (header::CONTENT_DISPOSITION, disposition("csv"))], csv)
                .into_response())
        }
        "uff58" => {
            let spectra = store::spectra(&s.pool, run.id, None).await?;
            let text = crate::uff::write_uff58(run.id, &spectra);
            Ok((
                [(header::CONTENT_TYPE, "text/plain; charset=us-ascii".to_owned()), (header::CONTENT_DISPOSITION, disposition("uff"))],
                text,
            )
                .into_response())
        }
        _ => Err(ApiError::bad("format", "must be json, csv or uff58")),
    }
}
