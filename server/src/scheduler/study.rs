//! A study on the workers: it fans out into one job per draw (inserted with it), which any
//! worker with a simulator slot takes, on any instance sharing the database. A draw job draws
//! its case from the study's spec and seed (the same case as `hexbench study` draws at that
//! index), runs and scores it, and stores the result with its own end in one transaction; the
//! study's own job follows its draw jobs ([`store::jobs::settle_parent`]).

use std::sync::atomic::Ordering;

use anyhow::Context;

use super::{Live, Scheduler};
use crate::job::{EndReason, JobState};
use crate::store::{self, jobs::DrawJobSpec, studies};
use crate::study::{self, StudySpec};

impl Scheduler {
    /// Runs a study's draw job on this slot. A cancel (or e-stop) stops the draw within a
    /// control cycle and stores nothing for it.
    pub(super) async fn execute_draw(&self, job: &store::JobRow, live: &Live) -> anyhow::Result<JobState> {
        let pool = &self.inner.pool;
        let spec: DrawJobSpec = serde_json::from_value(job.spec.clone()).context("the spec of a study's draw job")?;
        if let Some(parent) = job.parent_job_id {
            self.settle_parent(parent).await;
        }
        let row = studies::study(pool, spec.study_id).await?.ok_or_else(|| anyhow::anyhow!("no study {}", spec.study_id))?;
        let study_spec: StudySpec = serde_json::from_str(&row.spec_json).context("the stored study spec")?;
        let (seed, idx) = (row.seed, spec.draw_idx);
        let stop = live.cancel.clone();
        let (result, refused) = tokio::task::spawn_blocking(move || match study::draw(&study_spec, seed, idx) {
            Ok(d) => {
                let detect = hexbench_analysis::DetectConfig::default();
                let r = study::run_draw(&study_spec, &d, &detect, Some(stop.as_ref()));
                (Some(r), d.refused)
            }
            Err(refused) => (None, refused),
        })
        .await?;
        live.set_progress(1.0);
        if live.cancelled() {
            let reason = if live.flags.estop.load(Ordering::Relaxed) { EndReason::Estop } else { EndReason::Cancel };
            if !store::finish_job(pool, job.id, self.holder(), JobState::Cancelled, 0.0, reason).await? {
                tracing::warn!(job = job.id, "the draw job is not this worker's any more: its cancel is not recorded");
            }
            return Ok(JobState::Cancelled);
        }
        let verdict = match result.as_ref().and_then(|r| r.verdict) {
            Some(v) => Some(store::name_of(&v)?),
            None => None,
        };
        let result_json = result.as_ref().map(serde_json::to_string).transpose()?;
        let refused_json = serde_json::to_string(&refused)?;
        if !store::jobs::finish_draw_job(pool, job.id, self.holder(), &spec, verdict.as_deref(), result_json.as_deref(), &refused_json)
            .await?
        {
            tracing::warn!(
                job = job.id,
                "the draw job is not this worker's any more (interrupted, or its lease ran out): its result is not stored"
            );
        }
        tracing::info!(job = job.id, study = spec.study_id, draw = idx, "study draw done");
        Ok(JobState::Succeeded)
    }
}
