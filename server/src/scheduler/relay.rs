//! Job events across the instances sharing a PostgreSQL store (issue 21): every event an
//! instance emits (a job's state changes and progress) is also sent with `pg_notify` on one
//! channel, and every instance listens to it (`LISTEN`) and hands the other instances' events to
//! its own subscribers. So a front end with `--role api`, which runs no job, streams the
//! progress and end of the jobs its workers run (`/api/jobs/{id}/events`, `/api/events`, the
//! dashboard), and every instance's stream shows every job.
//!
//! Events keep their order: one task per instance sends them in turn. A payload carries the
//! sending process's token, so an instance skips its own (it delivered them already). Lost
//! events (the listener's connection dropped: it connects again) are not replayed; a job's
//! event stream reads the job back after 5 s without an event, so that it still ends with the
//! job's final state.

use serde::{Deserialize, Serialize};
use tokio::sync::{broadcast, mpsc};

use super::JobEvent;
use crate::job::JobState;

/// The notification channel.
pub const CHANNEL: &str = "hexbench_job_events";

/// NOTIFY payloads are limited to 8000 bytes: an error message is cut to this many characters.
const MAX_ERROR_CHARS: usize = 2000;

/// An event on the wire: the sender's token with the event.
#[derive(Debug, Serialize, Deserialize, PartialEq)]
struct Wire {
    from: u64,
    job_id: i64,
    kind: String,
    state: JobState,
    progress: f64,
    eta_s: Option<f64>,
    verdict: Option<String>,
    run_id: Option<i64>,
    error: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    phase: Option<String>,
}

impl Wire {
    fn of(from: u64, e: &JobEvent) -> Self {
        Self {
            from,
            job_id: e.job_id,
            kind: e.kind.to_owned(),
            state: e.state,
            progress: e.progress,
            eta_s: e.eta_s,
            verdict: e.verdict.clone(),
            run_id: e.run_id,
            error: e.error.as_ref().map(|m| m.chars().take(MAX_ERROR_CHARS).collect()),
            phase: e.phase.clone(),
        }
    }

    /// The event, when its kind is one this build knows (`None`: a newer instance's).
    fn event(self) -> Option<JobEvent> {
        let kind = match self.kind.as_str() {
            "state" => "state",
            "progress" => "progress",
            _ => return None,
        };
        Some(JobEvent {
            job_id: self.job_id,
            kind,
            state: self.state,
            progress: self.progress,
            eta_s: self.eta_s,
            verdict: self.verdict,
            run_id: self.run_id,
            error: self.error,
            phase: self.phase,
        })
    }
}

/// This process's token: different for every instance (the process id and the start time),
/// whatever their `--worker-id`.
fn token() -> u64 {
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    (u64::from(std::process::id()) << 40) ^ nanos
}

/// Starts the relay on the database `url`: returns the sender the scheduler puts its events
/// into (to be notified to the others), and delivers the others' events to `local`.
pub fn start(pool: sqlx::AnyPool, url: String, local: broadcast::Sender<JobEvent>) -> mpsc::UnboundedSender<JobEvent> {
    let me = token();
    let (tx, mut rx) = mpsc::unbounded_channel::<JobEvent>();
    tokio::spawn(async move {
        while let Some(e) = rx.recv().await {
            let Ok(payload) = serde_json::to_string(&Wire::of(me, &e)) else { continue };
            if let Err(err) = sqlx::query("SELECT pg_notify($1, $2)").bind(CHANNEL).bind(payload).execute(&pool).await {
                tracing::warn!(error = %err, job = e.job_id, "cannot send a job event to the other instances");
            }
        }
    });
    tokio::spawn(async move {
        loop {
            match listen(&url, me, &local).await {
                Ok(()) => return,
                Err(err) => {
                    tracing::warn!(error = %err, "job events of the other instances: listener lost; again in 1 s");
                    tokio::time::sleep(std::time::Duration::from_secs(1)).await;
                }
            }
        }
    });
    tx
}

async fn listen(url: &str, me: u64, local: &broadcast::Sender<JobEvent>) -> sqlx::Result<()> {
    let mut listener = sqlx::postgres::PgListener::connect(url).await?;
    listener.listen(CHANNEL).await?;
    loop {
        let n = listener.recv().await?;
        match serde_json::from_str::<Wire>(n.payload()) {
            Ok(w) if w.from == me => {}
            Ok(w) => {
                if let Some(e) = w.event() {
                    let _ = local.send(e);
                }
            }
            Err(err) => tracing::warn!(error = %err, "a job event from another instance that does not read"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An event reads back as itself through its wire form, with a long error cut to fit a
    /// NOTIFY payload; an unknown kind is dropped.
    #[test]
    fn events_round_trip_through_the_wire() {
        let e = JobEvent {
            job_id: 7,
            kind: "state",
            state: JobState::Failed,
            progress: 0.25,
            eta_s: Some(3.5),
            verdict: None,
            run_id: Some(9),
            error: Some("x".repeat(10_000)),
            phase: Some("confirm 1/2".into()),
        };
        let text = serde_json::to_string(&Wire::of(42, &e)).unwrap();
        assert!(text.len() < 8000, "{} bytes", text.len());
        let w: Wire = serde_json::from_str(&text).unwrap();
        assert_eq!(w.from, 42);
        let back = w.event().unwrap();
        assert_eq!(
            (back.job_id, back.kind, back.state, back.progress, back.eta_s, back.run_id),
            (7, "state", JobState::Failed, 0.25, Some(3.5), Some(9))
        );
        assert_eq!(back.error.unwrap().len(), MAX_ERROR_CHARS);
        assert_eq!(back.phase.as_deref(), Some("confirm 1/2"));
        let mut other = Wire::of(1, &e);
        other.kind = "heartbeat".into();
        assert!(other.event().is_none());
        assert_ne!(token(), 0);
    }
}
