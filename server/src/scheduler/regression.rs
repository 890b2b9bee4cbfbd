//! A regression on the workers: it fans out into one job per case (inserted with it), which any
//! worker with a simulator slot takes, on any instance sharing the database. A case job runs its
//! case with the runner of `hexbench regress` and stores the result with its own end, in one
//! transaction; the regression's own job is run by no worker: it follows its case jobs
//! ([`store::jobs::settle_parent`]) and ends with the last of them.

use std::sync::atomic::Ordering;

use anyhow::Context;

use super::{Live, Scheduler};
use crate::job::{EndReason, JobState};
use crate::regress::{CaseText, RunOptions, run_case_text};
use crate::store::{self, jobs::CaseJobSpec, regressions};

impl Scheduler {
    /// Runs a regression's case job: its case from the regression's snapshot, on this slot,
    /// stored with the job's end. A cancel (or e-stop) stops the case within a control cycle
    /// and stores no result for it.
    pub(super) async fn execute_case(&self, job: &store::JobRow, live: &Live) -> anyhow::Result<JobState> {
        let pool = &self.inner.pool;
        let spec: CaseJobSpec = serde_json::from_value(job.spec.clone()).context("the spec of a regression's case job")?;
        if let Some(parent) = job.parent_job_id {
            // The regression runs from its first case's start.
            self.settle_parent(parent).await;
        }
        let snapshot = regressions::snapshot(&regressions::regression_cases_json(pool, spec.regression_id).await?)?;
        let case = snapshot
            .into_iter()
            .nth(spec.case_idx)
            .ok_or_else(|| anyhow::anyhow!("regression {} has no case {}", spec.regression_id, spec.case_idx))?;
        let stop = live.cancel.clone();
        let text = CaseText { name: case.name, text: case.text };
        let result = tokio::task::spawn_blocking(move || {
            let detect = hexbench_analysis::DetectConfig::default();
            run_case_text(
                &text,
                RunOptions {
                    detect: &detect,
                    confirm: &hexbench_analysis::ConfirmConfig::default(),
                    cancel: Some(stop.as_ref()),
                    seeds: 1,
                },
            )
        })
        .await?;
        live.set_progress(1.0);
        if result.cancelled || live.cancelled() {
            let reason = if live.flags.estop.load(Ordering::Relaxed) { EndReason::Estop } else { EndReason::Cancel };
            if !store::finish_job(pool, job.id, self.holder(), JobState::Cancelled, 0.0, reason).await? {
                tracing::warn!(job = job.id, "the case job is not this worker's any more: its cancel is not recorded");
            }
            return Ok(JobState::Cancelled);
        }
        let row = regressions::case_row(&result)?;
        if !store::jobs::finish_case_job(pool, job.id, self.holder(), &spec, &row).await? {
            tracing::warn!(
                job = job.id,
                "the case job is not this worker's any more (interrupted, or its lease ran out): its result is not stored"
            );
        }
        tracing::info!(job = job.id, regression = spec.regression_id, case = %spec.case, pass = row.pass, "regression case done");
        Ok(JobState::Succeeded)
    }

    /// Brings a regression's job up to date with its case jobs (see
    /// [`store::jobs::settle_parent`]) and announces a change; an error is logged (the next
    /// case job's end, or restart recovery, settles it again).
    pub(super) async fn settle_parent(&self, parent: i64) {
        match store::jobs::settle_parent(&self.inner.pool, parent).await {
            Ok(true) => match store::job(&self.inner.pool, parent).await {
                Ok(Some(j)) => {
                    if j.state.is_terminal() {
                        let seconds = match (j.started_at_ms, j.finished_at_ms) {
                            (Some(a), Some(b)) => (b - a).max(0) as f64 / 1000.0,
                            _ => 0.0,
                        };
                        self.inner.metrics.finished(&crate::metrics::job_kind(&j), j.state, seconds);
                        tracing::info!(job = parent, state = %j.state, "regression done");
                    }
                    self.state_event(&j);
                    if j.state == JobState::Running
                        && let Some(started) = j.started_at_ms
                    {
                        // Its ETA from the cases done since its first case started.
                        let elapsed_s = (store::now_ms() - started).max(0) as f64 / 1000.0;
                        let eta_s = (j.progress > 0.01).then(|| elapsed_s * (1.0 - j.progress) / j.progress);
                        self.emit(super::JobEvent { kind: "progress", eta_s, ..super::JobEvent::state_of(&j) });
                    }
                }
                Ok(None) => {}
                Err(e) => tracing::warn!(job = parent, error = %e, "cannot read the regression's job back"),
            },
            Ok(false) => {}
            Err(e) => tracing::warn!(job = parent, error = %e, "cannot bring the regression's job up to date with its cases"),
        }
    }

    /// Restart recovery of the regressions and studies: one from before regressions fanned out gets case
    /// jobs for the cases it has no result of, and every open one is settled against its case
    /// jobs (a worker that died between a case's end and its regression's). Returns the case
    /// jobs created, to be queued.
    pub(super) async fn recover_regressions(&self) -> anyhow::Result<usize> {
        let mut created = 0;
        for (parent, kind) in store::jobs::open_parents(&self.inner.pool).await? {
            if kind == crate::job::JobKind::Regression {
                created += store::jobs::fan_out_legacy(&self.inner.pool, parent).await?;
            }
            self.settle_parent(parent).await;
        }
        Ok(created)
    }
}
