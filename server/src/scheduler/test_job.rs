//! One test job through its life on a worker: its bench's driver, its baseline, the pipeline
//! on a blocking thread (progress events on the way), its summary, the findings matched
//! against the signature library, then everything stored in one transaction.

use std::time::Instant;

use hexbench_sim::ValidJob;
use sqlx::AnyPool;

use super::{JobEvent, Live, Scheduler};
use crate::job::{BaselineChoice, EndReason, JobState};
use crate::pipeline::{self, Baseline, BenchDriver, Outcome};
use crate::store;
use crate::summary::{RunSummary, VerdictField};

impl Scheduler {
    /// Runs a test job and stores its run; returns the job's final state.
    pub(super) async fn execute_test(&self, job: &store::JobRow, valid: Option<ValidJob>, live: &Live) -> anyhow::Result<JobState> {
        let pool = &self.inner.pool;
        let bench = store::bench(pool, job.bench_id).await?.ok_or_else(|| anyhow::anyhow!("bench {} is gone", job.bench_id))?;
        let driver = driver_for(&bench, job.id, live)?;
        let valid = match valid {
            Some(v) => v,
            // Queued before a restart: validated at submission, but not kept across it.
            None => crate::jobfile::job_from_value(job.spec.clone(), "job.")?.validate()?,
        };
        let (baseline, mut baseline_json) = baseline_for(pool, job).await?;
        let (valid, o, blobs, confirmation_blobs) = self.run_blocking(job.id, driver, valid, baseline, live).await?;
        if let Some(seed) = o.twin_seed {
            baseline_json["seed"] = serde_json::json!(seed.to_string());
        }
        let mut summary = RunSummary::of(&valid, &o);
        summary.verdict = VerdictField::Nested { verdict: o.analysis.as_ref().map(|a| a.verdict.clone()) };
        summary.driver = Some(bench.driver.clone());
        summary.bench = Some(bench.name.clone());
        let final_state = o.final_state();
        // Matched against the library as it is now, before the store's transaction; the match
        // is kept as history.
        let matches = match &o.analysis {
            Some(a) => {
                crate::signatures::match_findings(&store::signatures::signature_keys(pool).await?, &a.verdict.findings, job.specimen_id)
            }
            None => Vec::new(),
        };
        let rec = store::RunRecord {
            job_id: job.id,
            holder: self.holder(),
            specimen_id: job.specimen_id,
            seed: valid.spec().seed,
            spec_json: serde_json::to_string(valid.spec())?,
            bench_params_json: match valid.bench() {
                hexbench_sim::Bench::Pneumatic(b) => serde_json::to_string(b.params())?,
                hexbench_sim::Bench::Electric(b) => serde_json::to_string(b.params())?,
            },
            baseline_json: baseline_json.to_string(),
            recording: &o.recording,
            completed: o.output.completed,
            analysis: o.analysis.as_ref(),
            matches: &matches,
            summary_json: serde_json::to_string(&summary)?,
            end: store::JobEnd {
                state: final_state,
                reason: end_reason(&o, live),
                run_time_s: o.recording.len() as f64 / o.recording.sample_rate_hz,
            },
            error: o.failure.clone(),
            verdict: o.positioning.as_ref().map(|p| if p.within_tolerance { "pass" } else { "out_of_tolerance" }.to_owned()),
            confirmations: o
                .confirmations
                .iter()
                .zip(confirmation_blobs)
                .map(|(c, blobs)| {
                    Ok(store::confirmations::NewConfirmation {
                        candidate_hz: c.candidate_hz,
                        spec_json: serde_json::to_string(&c.spec)?,
                        twin_seed: c.twin_seed,
                        sample_rate_hz: c.recording.sample_rate_hz,
                        samples: c.recording.len(),
                        measured: c.confirmation.measured,
                        confirmed: c.confirmation.confirmed,
                        confirmation_json: serde_json::to_string(&c.confirmation)?,
                        blobs,
                    })
                })
                .collect::<serde_json::Result<_>>()?,
        };
        let t = Instant::now();
        let run_id = store::store_run(pool, rec, blobs).await?;
        tracing::info!(job = job.id, run = run_id, state = %final_state, store_ms = t.elapsed().as_millis() as u64, "job done");
        Ok(final_state)
    }

    /// The pipeline on a blocking thread, with progress events at most every 100 ms and 1 %
    /// (and at each change of phase), then the channels encoded for the store (CPU work too),
    /// the run's and each confirmation's.
    async fn run_blocking(
        &self,
        job_id: i64,
        driver: Box<dyn BenchDriver + Send>,
        valid: ValidJob,
        baseline: Baseline,
        live: &Live,
    ) -> anyhow::Result<(ValidJob, Outcome, Vec<store::Blob>, Vec<Vec<store::Blob>>)> {
        let me = self.clone();
        let live = live.clone();
        let outcome = tokio::task::spawn_blocking(move || {
            let mut last_sent = 0.0f64;
            let mut last_t = Instant::now();
            let detect = hexbench_analysis::DetectConfig::default();
            let out = pipeline::run_phased(
                driver.as_ref(),
                &valid,
                baseline,
                &detect,
                &hexbench_analysis::ConfirmConfig::default(),
                &mut |f| {
                    live.set_progress(f);
                    if f - last_sent >= 0.01 && last_t.elapsed().as_millis() >= 100 {
                        last_sent = f;
                        last_t = Instant::now();
                        me.emit(JobEvent::progress(job_id, f, live.started, live.phase()));
                    }
                    !live.cancelled()
                },
                &mut |phase| {
                    live.set_phase(phase.to_string());
                    me.emit(JobEvent::progress(job_id, live.progress(), live.started, live.phase()));
                },
            );
            out.map(|o| {
                let t = Instant::now();
                let steps = crate::bridge::sensor_resolution(valid.bench());
                let blobs = store::encode_channels(&o.recording, &steps, Some(valid.bench().hexapod()));
                let confirmation_blobs = o.confirmations.iter().map(|c| store::encode_channels(&c.recording, &steps, None)).collect();
                tracing::debug!(job = job_id, encode_ms = t.elapsed().as_millis() as u64, "channels encoded");
                (valid, o, blobs, confirmation_blobs)
            })
        })
        .await?;
        Ok(outcome?)
    }
}

/// Why a test ended: the driver's failure, an e-stop or a cancel request, or its end.
fn end_reason(o: &Outcome, live: &Live) -> EndReason {
    match (&o.failure, o.final_state()) {
        (Some(f), _) => EndReason::of_failure(f),
        (None, JobState::Cancelled) if live.flags.estop.load(std::sync::atomic::Ordering::Relaxed) => EndReason::Estop,
        (None, JobState::Cancelled) => EndReason::Cancel,
        _ => EndReason::Completed,
    }
}

/// The driver of a job's bench: the in-process simulator, or the networked controller.
fn driver_for(bench: &store::Bench, job_id: i64, live: &Live) -> anyhow::Result<Box<dyn BenchDriver + Send>> {
    Ok(match (bench.driver.as_str(), &bench.addr) {
        ("network", Some(addr)) => {
            let abort: crate::link::AbortConfig = bench.abort.clone().and_then(|a| serde_json::from_value(a).ok()).unwrap_or_default();
            Box::new(crate::link::host::NetworkDriver {
                cfg: crate::link::host::LinkConfig {
                    addr: addr.clone(),
                    abort,
                    heartbeat_timeout: std::time::Duration::from_millis(abort.link_timeout_ms),
                },
                job_id,
                flags: live.flags.clone(),
            })
        }
        ("network", None) => anyhow::bail!("bench {} is networked but has no address", bench.name),
        _ => Box::new(pipeline::InProcess),
    })
}

/// The baseline a job chose, loaded, and its description as the run stores it
/// (`{"kind", "run_ids"}`).
async fn baseline_for(pool: &AnyPool, job: &store::JobRow) -> anyhow::Result<(Baseline, serde_json::Value)> {
    let run_ids = match job.baseline {
        BaselineChoice::RigidTwin => return Ok((Baseline::RigidTwin, serde_json::json!({"kind": "rigid_twin"}))),
        BaselineChoice::Run { run_id } => vec![run_id],
        BaselineChoice::SpecimenBaseline => {
            let sid = job.specimen_id.ok_or_else(|| anyhow::anyhow!("specimen missing"))?;
            let ids = store::baselines(pool, sid).await?;
            if ids.is_empty() {
                anyhow::bail!("specimen {sid} has no baseline runs");
            }
            ids
        }
    };
    let mut recs = Vec::with_capacity(run_ids.len());
    for rid in &run_ids {
        let run = store::run(pool, *rid).await?.ok_or_else(|| anyhow::anyhow!("baseline run {rid} is gone"))?;
        recs.push(store::recording(pool, *rid, run.sample_rate_hz).await?);
    }
    let (kind, _) = job.baseline.columns()?;
    Ok((Baseline::Recordings(recs), serde_json::json!({"kind": kind, "run_ids": run_ids})))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_in_process_bench_gets_the_simulator_and_a_network_one_needs_its_address() {
        let mut bench = store::Bench {
            id: 1,
            name: "rig".into(),
            kind: "physical".into(),
            model: "pneumatic".into(),
            params: serde_json::json!({}),
            limits: serde_json::json!({}),
            driver: "network".into(),
            addr: None,
            abort: None,
        };
        let live = Live::new();
        assert!(driver_for(&bench, 1, &live).err().is_some_and(|e| e.to_string().contains("no address")));
        bench.addr = Some("127.0.0.1:1".into());
        assert!(driver_for(&bench, 1, &live).is_ok());
        bench.driver = "in_process".into();
        assert!(driver_for(&bench, 1, &live).is_ok());
    }
}
