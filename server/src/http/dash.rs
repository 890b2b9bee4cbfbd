//! Endpoints the dashboard needs beyond the REST API: one SSE stream of every job's events, a
//! min/max envelope of a run's signals (overview, or a full-resolution window on zoom) and a
//! spectrogram.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Json;
use axum::Router;
use axum::extract::{Path, State};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde::Serialize;
use tokio_stream::wrappers::ReceiverStream;

use super::{ApiError, ApiResult, AppState, ErrorBody, QueryMap, only_params, parse_id, query_map};
use crate::scheduler::JobEvent;
use crate::store::{self, RunRow};
use hexbench_analysis::{Channel, Recording};
use tokio::sync::OnceCell;

/// Decoded recordings of the runs viewed last (stored runs never change): the overview, each
/// zoom and the spectrogram of a run page decode the channels (and rebuild the pose by forward
/// kinematics) once, not once per request. Concurrent requests for one run wait for one decode.
#[derive(Debug, Default)]
pub struct RecordingCache {
    entries: Mutex<VecDeque<(i64, Slot)>>,
}

/// One run's decoded recording, filled by the first request that needs it.
type Slot = Arc<OnceCell<Arc<Recording>>>;

/// Recordings kept decoded (a 90 s run of 24 channels is ~17 MB).
const CACHED_RECORDINGS: usize = 2;

impl RecordingCache {
    async fn get(&self, pool: &sqlx::AnyPool, run: &RunRow) -> ApiResult<Arc<Recording>> {
        let cell = {
            let mut e = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            let cell = match e.iter().position(|(id, _)| *id == run.id) {
                Some(pos) => e.remove(pos).map(|(_, c)| c).unwrap_or_default(),
                None => Arc::default(),
            };
            e.push_back((run.id, cell.clone()));
            while e.len() > CACHED_RECORDINGS {
                e.pop_front();
            }
            cell
        };
        let rec = cell.get_or_try_init(|| async { store::recording(pool, run.id, run.sample_rate_hz).await.map(Arc::new) }).await?;
        Ok(rec.clone())
    }
}

async fn load(s: &AppState, id: &str) -> ApiResult<(RunRow, Arc<Recording>)> {
    let id = parse_id(id, "run")?;
    let run = store::run(&s.pool, id).await?.ok_or(ApiError::NotFound { what: "run" })?;
    let rec = s.recordings.get(&s.pool, &run).await?;
    Ok((run, rec))
}

pub(crate) fn router() -> Router<AppState> {
    Router::new()
        .route("/api/events", get(events))
        .route("/api/runs/{id}/envelope", get(envelope))
        .route("/api/runs/{id}/spectrogram", get(spectrogram))
}

/// Server-sent events of every job: `state` and `progress` events (the same `JobEvent` as
/// `/api/jobs/{id}/events`) as they happen; a `resync` event when some were missed (the client
/// then re-reads `/api/jobs`). The stream never ends by itself.
#[utoipa::path(get, path = "/api/events", tag = "jobs", operation_id = "all_events",
    responses((status = 200, description = "text/event-stream of JobEvent (events `state`, `progress`, `resync`)", body = JobEvent)))]
async fn events(State(s): State<AppState>) -> Response {
    let mut rx = s.sched.subscribe();
    let (tx, out) = tokio::sync::mpsc::channel::<Result<Event, Infallible>>(256);
    tokio::spawn(async move {
        // A first event, so a client knows at once that the stream is open.
        if tx.send(Ok(Event::default().event("resync").data("{}"))).await.is_err() {
            return;
        }
        loop {
            let ev = match rx.recv().await {
                Ok(e) => Event::default().event(e.kind).data(serde_json::to_string(&e).unwrap_or_default()),
                Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => Event::default().event("resync").data("{}"),
                Err(_) => return,
            };
            if tx.send(Ok(ev)).await.is_err() {
                return;
            }
        }
    });
    Sse::new(ReceiverStream::new(out)).keep_alive(KeepAlive::new().interval(Duration::from_secs(10))).into_response()
}

/// One channel of an envelope.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct EnvelopeChannel {
    /// Name.
    pub name: String,
    /// Unit.
    pub unit: String,
    /// `measured` or `command`.
    pub kind: &'static str,
    /// Smallest sample of each bucket (the sample itself at full resolution).
    pub min: Vec<f32>,
    /// Largest sample of each bucket (the sample itself at full resolution).
    pub max: Vec<f32>,
}

/// A min/max envelope of a run's signals over a time window.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Envelope {
    /// Run.
    pub run_id: i64,
    /// The run's sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Start of the window in s.
    pub t0_s: f64,
    /// End of the window in s.
    pub t1_s: f64,
    /// Samples per bucket (1: every sample, full resolution).
    pub bucket: usize,
    /// Start time of each bucket in s.
    pub time_s: Vec<f64>,
    /// Channels.
    pub channels: Vec<EnvelopeChannel>,
}

/// Min/max buckets of `x[i0..i1]`, `bucket` samples each (the last one may be shorter).
fn min_max(x: &[f64], bucket: usize) -> (Vec<f32>, Vec<f32>) {
    x.chunks(bucket)
        .map(|c| {
            let (lo, hi) = c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
            (lo as f32, hi as f32)
        })
        .unzip()
}

fn float_param(q: &std::collections::HashMap<String, String>, name: &str) -> ApiResult<Option<f64>> {
    q.get(name)
        .map(|v| v.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(|| ApiError::bad(name, "must be a finite number (seconds)")))
        .transpose()
}

/// A run's signals as min/max buckets over `[t0, t1]` (default: the whole run), at most
/// `points` buckets per channel; a window with at most `points` samples comes back at full
/// resolution (`bucket` = 1), so zooming in ends at the recorded samples.
#[utoipa::path(get, path = "/api/runs/{id}/envelope", tag = "runs",
    params(("id" = i64, Path), ("points" = Option<usize>, Query, description = "buckets per channel, 10..=20000, default 1000"),
           ("t0" = Option<f64>, Query, description = "window start in s (default 0)"),
           ("t1" = Option<f64>, Query, description = "window end in s (default: the end)"),
           ("channels" = Option<String>, Query, description = "comma-separated names (default: all)")),
    responses((status = 200, body = Envelope), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn envelope(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Json<Envelope>> {
    let q = query_map(q)?;
    only_params(&q, &["points", "t0", "t1", "channels"])?;
    let points = match q.get("points") {
        None => 1000,
        Some(v) => v
            .parse::<usize>()
            .ok()
            .filter(|p| (10..=20_000).contains(p))
            .ok_or_else(|| ApiError::bad("points", "must be an integer within 10..=20000"))?,
    };
    let (t0, t1) = (float_param(&q, "t0")?, float_param(&q, "t1")?);
    let (run, rec) = load(&s, &id).await?;
    let want: Option<Vec<String>> =
        q.get("channels").map(|names| names.split(',').map(str::trim).filter(|n| !n.is_empty()).map(str::to_owned).collect());
    if want.iter().flatten().any(|n| rec.channel(n).is_none() && rec.command(n).is_none()) {
        return Err(ApiError::NotFound { what: "channel" });
    }
    let chosen = move |c: &Channel| want.as_ref().is_none_or(|w| w.contains(&c.name));
    let fs = run.sample_rate_hz;
    let n = rec.channels.iter().chain(&rec.commands).filter(|c| chosen(c)).map(|c| c.samples.len()).max().unwrap_or(0);
    let end_s = n.saturating_sub(1) as f64 / fs;
    let (t0, t1) = (t0.unwrap_or(0.0).clamp(0.0, end_s), t1.unwrap_or(end_s).clamp(0.0, end_s));
    if t1 < t0 {
        return Err(ApiError::bad("t1", "must not be before t0"));
    }
    let i0 = (t0 * fs).floor() as usize;
    let i1 = ((t1 * fs).ceil() as usize + 1).min(n);
    let len = i1.saturating_sub(i0);
    let bucket = len.div_ceil(points).max(1);
    let env = tokio::task::spawn_blocking(move || {
        let time_s = (i0..i1).step_by(bucket).map(|i| i as f64 / fs).collect();
        let kinds = rec.channels.iter().map(|c| (c, "measured")).chain(rec.commands.iter().map(|c| (c, "command")));
        let channels = kinds
            .filter(|(c, _)| chosen(c))
            .map(|(c, kind)| {
                let (min, max) = min_max(&c.samples[i0.min(c.samples.len())..i1.min(c.samples.len())], bucket);
                EnvelopeChannel { name: c.name.clone(), unit: c.unit.clone(), kind, min, max }
            })
            .collect();
        Envelope {
            run_id: run.id,
            sample_rate_hz: fs,
            t0_s: i0 as f64 / fs,
            t1_s: i1.saturating_sub(1) as f64 / fs,
            bucket,
            time_s,
            channels,
        }
    })
    .await
    .map_err(|e| ApiError::Internal(e.into()))?;
    Ok(Json(env))
}

/// A spectrogram of one channel.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct SpectrogramBody {
    /// Run.
    pub run_id: i64,
    /// Channel.
    pub channel: String,
    /// Unit of the magnitudes (the channel's).
    pub unit: String,
    /// Centre time of each frame in s.
    pub times_s: Vec<f64>,
    /// Bin frequencies in Hz, 0 to `max_hz`.
    pub freq_hz: Vec<f64>,
    /// Frame length in s.
    pub frame_s: f64,
    /// Amplitude per frame and bin (frames x bins), Hann window.
    pub magnitude: Vec<Vec<f32>>,
}

/// The spectrogram (STFT magnitude, Hann window, mean removed per frame) of one channel, from
/// 0 to `max_hz`.
#[utoipa::path(get, path = "/api/runs/{id}/spectrogram", tag = "runs",
    params(("id" = i64, Path), ("channel" = String, Query, description = "a channel name, e.g. z or leg_1"),
           ("max_hz" = Option<f64>, Query, description = "highest frequency shown, default 30"),
           ("frame_s" = Option<f64>, Query, description = "frame length in s, 0.25..=20, default 2")),
    responses((status = 200, body = SpectrogramBody), (status = 400, body = ErrorBody), (status = 404, body = ErrorBody)))]
async fn spectrogram(State(s): State<AppState>, Path(id): Path<String>, q: QueryMap) -> ApiResult<Json<SpectrogramBody>> {
    let q = query_map(q)?;
    only_params(&q, &["channel", "max_hz", "frame_s"])?;
    let name = q.get("channel").cloned().ok_or_else(|| ApiError::bad("channel", "required: a channel name"))?;
    let frame_s = float_param(&q, "frame_s")?.unwrap_or(2.0);
    if !(0.25..=20.0).contains(&frame_s) {
        return Err(ApiError::bad("frame_s", "must be within 0.25..=20"));
    }
    let max_hz = float_param(&q, "max_hz")?.unwrap_or(30.0);
    if max_hz <= 0.0 {
        return Err(ApiError::bad("max_hz", "must be positive"));
    }
    let (run, rec) = load(&s, &id).await?;
    let fs = run.sample_rate_hz;
    let frame_len = ((frame_s * fs).round() as usize).max(2);
    let hop = (frame_len / 4).max(1);
    let key = name.clone();
    let sg = tokio::task::spawn_blocking(move || {
        let c = rec.channel(&key).or_else(|| rec.command(&key))?;
        let mut an = hexbench_analysis::SpectrumAnalyzer::new();
        Some(
            hexbench_analysis::stft(&mut an, &c.samples, fs, frame_len, hop, hexbench_analysis::WindowKind::Hann)
                .map(|sg| (sg, c.unit.clone())),
        )
    })
    .await
    .map_err(|e| ApiError::Internal(e.into()))?
    .ok_or(ApiError::NotFound { what: "channel" })?
    .map_err(|e| ApiError::invalid("frame_s", format!("no spectrogram of `{name}`: {e}")))?;
    let (sg, unit) = sg;
    let bins = ((max_hz / sg.df_hz).floor() as usize + 1).min(sg.frame_len / 2 + 1);
    let freq_hz = (0..bins).map(|k| k as f64 * sg.df_hz).collect();
    let magnitude = sg.magnitude.iter().map(|m| m[..bins].iter().map(|v| *v as f32).collect()).collect();
    Ok(Json(SpectrogramBody {
        run_id: run.id,
        channel: name,
        unit,
        times_s: sg.times_s,
        freq_hz,
        frame_s: frame_len as f64 / fs,
        magnitude,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_max_buckets_keep_the_extremes() {
        let x = [0.0, 3.0, -1.0, 2.0, 5.0, 4.0, -2.0];
        let (lo, hi) = min_max(&x, 3);
        assert_eq!(lo, vec![-1.0, 2.0, -2.0]);
        assert_eq!(hi, vec![3.0, 5.0, -2.0]);
        let (lo, hi) = min_max(&x, 1);
        assert_eq!(lo, hi);
        assert_eq!(lo.len(), x.len());
    }
}
