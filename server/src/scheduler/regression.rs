//! A regression job on a worker: the cases of its snapshot, run with the same runner as
//! `hexbench regress`, each result stored as it finishes.

use std::sync::atomic::Ordering;

use super::{JobEvent, Live, Scheduler};
use crate::job::{EndReason, JobState};
use crate::regress::{CaseResult, CaseText, RunOptions, run_case_texts};
use crate::store::{self, regressions};

/// One case of a regression's snapshot.
#[derive(Debug, serde::Deserialize)]
struct CaseSnapshot {
    name: String,
    text: String,
}

impl Scheduler {
    /// Runs a regression job: the cases of its snapshot not yet stored (all of them, unless a
    /// restart interrupted it), up to `slots` in parallel with the same runner as
    /// `hexbench regress`, each result stored as it finishes; progress = cases done / total.
    pub(super) async fn execute_regression(&self, job: &store::JobRow, live: &Live) -> anyhow::Result<JobState> {
        let pool = &self.inner.pool;
        let reg = regressions::regression_of_job(pool, job.id)
            .await?
            .ok_or_else(|| anyhow::anyhow!("regression job {} has no regression", job.id))?;
        let snapshot: Vec<CaseSnapshot> = serde_json::from_str(&regressions::regression_cases_json(pool, reg.id).await?)?;
        let total = snapshot.len().max(1);
        let stored: std::collections::HashSet<usize> = regressions::cases(pool, reg.id).await?.into_iter().map(|(i, _)| i).collect();
        let todo: Vec<(usize, CaseText)> = snapshot
            .into_iter()
            .enumerate()
            .filter(|(i, _)| !stored.contains(i))
            .map(|(i, c)| (i, CaseText { name: c.name, text: c.text }))
            .collect();
        let mut done = stored.len();
        live.set_progress(done as f64 / total as f64);
        let threads = self.inner.sim_slots.min(todo.len()).max(1);
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(usize, CaseResult)>();
        let stop = live.cancel.clone();
        let runner = tokio::task::spawn_blocking(move || {
            let texts: Vec<CaseText> = todo.iter().map(|(_, c)| c.clone()).collect();
            let detect = hexbench_analysis::DetectConfig::default();
            let opts = RunOptions { detect: &detect, cancel: Some(stop.as_ref()), seeds: 1 };
            run_case_texts(&texts, threads, opts, &|i, r| {
                let _ = tx.send((todo[i].0, r.clone()));
            });
        });
        while let Some((idx, r)) = rx.recv().await {
            if r.cancelled {
                continue;
            }
            regressions::insert_case(pool, reg.id, idx, &regressions::case_row(&r)?).await?;
            done += 1;
            let f = done as f64 / total as f64;
            live.set_progress(f);
            self.emit(JobEvent::progress(job.id, f, live.started));
        }
        runner.await?;
        let state = if live.cancel.load(Ordering::Relaxed) && done < total { JobState::Cancelled } else { JobState::Succeeded };
        let reason = match state {
            JobState::Cancelled if live.flags.estop.load(Ordering::Relaxed) => EndReason::Estop,
            JobState::Cancelled => EndReason::Cancel,
            _ => EndReason::Completed,
        };
        if !store::finish_job(pool, job.id, self.holder(), state, done as f64 / total as f64, reason).await? {
            tracing::warn!(
                job = job.id,
                "the job is not this worker's any more (interrupted, or its lease ran out): its end is not recorded"
            );
        }
        tracing::info!(job = job.id, regression = reg.id, cases = done, %state, "regression done");
        Ok(state)
    }
}
