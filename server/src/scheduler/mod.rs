//! The job scheduler: a bounded priority queue (FIFO within a priority) and a pool of workers,
//! one per simulated bench slot. CPU work runs on blocking threads, never on the async ones.
//!
//! A physical bench is one resource: it gets one slot (one job at a time). The simulated
//! bench is a pool of `sim_benches` slots. Each job runs through a bench driver
//! ([`crate::pipeline::BenchDriver`]): the in-process simulator, or a networked real-time
//! controller over the bench link ([`crate::link`]); the baseline and the analysis are the same.
//!
//! `mod.rs` holds the queue, the slots and the workers; `test_job.rs` runs one test (driver,
//! baseline, the pipeline, the run stored); `regression.rs` runs a regression's case jobs (a
//! regression fans out into one job per case, which any worker's simulator slot takes).

mod regression;
pub mod relay;
mod study;
mod test_job;

use std::cmp::Ordering as CmpOrdering;
use std::collections::{BinaryHeap, HashMap, HashSet};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use hexbench_sim::ValidJob;
use serde::Serialize;
use sqlx::AnyPool;
use tokio::sync::{Notify, broadcast};

use crate::job::{JobKind, JobState};
use crate::store;

/// A state change or progress report of a job, as sent over SSE.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct JobEvent {
    /// The job.
    pub job_id: i64,
    /// `state` or `progress`.
    pub kind: &'static str,
    /// The job's state.
    pub state: JobState,
    /// Fraction done, 0..=1.
    pub progress: f64,
    /// Estimated seconds left.
    pub eta_s: Option<f64>,
    /// Verdict once succeeded.
    pub verdict: Option<String>,
    /// Run once stored.
    pub run_id: Option<i64>,
    /// Why it failed.
    pub error: Option<String>,
    /// What a running job is doing (progress events): `measure`, `analyse`, or `confirm K/N`
    /// (its K-th confirmation measurement of N).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase: Option<String>,
}

impl JobEvent {
    /// A progress report of a running job: `fraction` done, ETA from its start, its phase.
    fn progress(job_id: i64, fraction: f64, started: Instant, phase: Option<String>) -> Self {
        Self {
            job_id,
            kind: "progress",
            state: JobState::Running,
            progress: fraction,
            eta_s: eta(fraction, started),
            verdict: None,
            run_id: None,
            error: None,
            phase,
        }
    }

    /// The `state` event of a job as its row stands.
    pub fn state_of(job: &store::JobRow) -> Self {
        Self {
            job_id: job.id,
            kind: "state",
            state: job.state,
            progress: job.progress,
            eta_s: None,
            verdict: job.verdict.clone(),
            run_id: job.run_id,
            error: job.error.clone(),
            phase: None,
        }
    }
}

#[derive(Debug, PartialEq, Eq)]
struct Entry {
    priority: i64,
    id: i64,
    bench_id: i64,
}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> CmpOrdering {
        self.priority.cmp(&other.priority).then(other.id.cmp(&self.id))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<CmpOrdering> {
        Some(self.cmp(other))
    }
}

/// What the scheduler and a running job share: the cancel request, the progress, the start
/// time and the e-stop flags.
#[derive(Debug, Clone)]
struct Live {
    cancel: Arc<AtomicBool>,
    progress: Arc<AtomicU64>,
    started: Instant,
    flags: Arc<crate::link::host::Flags>,
    phase: Arc<Mutex<Option<String>>>,
}

impl Live {
    fn new() -> Self {
        Self {
            cancel: Arc::new(AtomicBool::new(false)),
            progress: Arc::new(AtomicU64::new(0f64.to_bits())),
            started: Instant::now(),
            flags: Arc::new(crate::link::host::Flags::default()),
            phase: Arc::new(Mutex::new(None)),
        }
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    fn set_progress(&self, f: f64) {
        self.progress.store(f.to_bits(), Ordering::Relaxed);
    }

    fn progress(&self) -> f64 {
        f64::from_bits(self.progress.load(Ordering::Relaxed))
    }

    fn set_phase(&self, phase: String) {
        *self.phase.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(phase);
    }

    fn phase(&self) -> Option<String> {
        self.phase.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone()
    }
}

/// Which slots are taken: the simulator pool, and each physical bench (one job at a time).
#[derive(Debug, Default)]
struct Slots {
    sim_running: usize,
    busy: HashSet<i64>,
    physical: HashSet<i64>,
}

pub use crate::metrics::Metrics;

/// Job claiming in a shared database (PostgreSQL): instead of its own queue, each instance
/// claims waiting jobs in the database (`FOR UPDATE SKIP LOCKED`) under a lease that it renews
/// while they run; a job whose lease ran out (its worker died) is interrupted and resumed by
/// any worker, or fails after its retries, as after a restart.
#[derive(Debug, Clone)]
pub struct Claiming {
    /// This instance's worker id (unique among the instances sharing the database).
    pub worker_id: String,
    /// How long a claim holds without renewal.
    pub lease: std::time::Duration,
    /// The networked benches this instance runs (the others' are theirs).
    pub owned_benches: Vec<i64>,
    /// The database's URL, for the listener of the other instances' job events ([`relay`]).
    pub db_url: String,
}

#[derive(Debug)]
struct Inner {
    pool: AnyPool,
    queue: Mutex<BinaryHeap<Entry>>,
    notify: Notify,
    capacity: usize,
    live: Mutex<HashMap<i64, Live>>,
    /// Queued jobs validated at submission, so that a job is validated once (a job queued
    /// before a restart is validated again when it runs).
    validated: Mutex<HashMap<i64, ValidJob>>,
    events: broadcast::Sender<JobEvent>,
    metrics: Metrics,
    /// Simulated bench slots (a regression's case jobs take them like any simulation job).
    sim_slots: usize,
    slots: Mutex<Slots>,
    /// Set by a graceful shutdown: no job is taken or started any more.
    draining: AtomicBool,
    /// Claiming in the database (PostgreSQL), instead of the in-memory queue.
    claiming: Option<Claiming>,
    /// With claiming: the events this instance emits, to be sent to the other instances.
    relay: Option<tokio::sync::mpsc::UnboundedSender<JobEvent>>,
    /// With claiming: the jobs waiting in the database, as last counted (plus own submissions).
    waiting: AtomicUsize,
}

/// A handle on the scheduler (cheap to clone).
#[derive(Debug, Clone)]
pub struct Scheduler {
    inner: Arc<Inner>,
}

/// Why a submission was refused.
#[derive(Debug)]
pub enum SubmitError {
    /// The queue holds `capacity` jobs already.
    Full,
    /// The server is shutting down and takes no jobs.
    Draining,
    /// The database failed.
    Db(sqlx::Error),
}

/// The outcome of a cancel request.
#[derive(Debug, PartialEq, Eq)]
pub enum CancelOutcome {
    /// Was queued: now cancelled.
    Cancelled,
    /// Is running: it stops within one control cycle and ends `cancelled`.
    Stopping,
    /// Not there.
    NotFound,
    /// Already final.
    Final(JobState),
}

/// Workers beyond the simulator pool, for jobs on physical benches (mostly waiting on I/O).
const PHYSICAL_WORKERS: usize = 16;

/// With claiming, how often a worker reads the jobs it holds (a cancel asked through another
/// instance, a lease lost): the cancel's latency across instances.
const HELD_POLL: std::time::Duration = std::time::Duration::from_millis(500);

fn eta(progress: f64, started: Instant) -> Option<f64> {
    (progress > 0.01).then(|| started.elapsed().as_secs_f64() * (1.0 - progress) / progress)
}

impl Scheduler {
    /// Starts `slots` workers and loads the queued jobs (after restart recovery).
    pub async fn start(pool: AnyPool, slots: usize, capacity: usize) -> anyhow::Result<Self> {
        Self::start_with(pool, slots, capacity, None, true).await
    }

    /// [`Scheduler::start`], with `claiming` for a shared database, and without workers when
    /// `run_jobs` is false (`--role api`: it queues jobs that other instances run).
    pub async fn start_with(
        pool: AnyPool,
        slots: usize,
        capacity: usize,
        claiming: Option<Claiming>,
        run_jobs: bool,
    ) -> anyhow::Result<Self> {
        let (events, _) = broadcast::channel(1024);
        let inner = Arc::new(Inner {
            pool: pool.clone(),
            queue: Mutex::new(BinaryHeap::new()),
            notify: Notify::new(),
            capacity,
            live: Mutex::new(HashMap::new()),
            validated: Mutex::new(HashMap::new()),
            events: events.clone(),
            metrics: Metrics::default(),
            sim_slots: slots.max(1),
            slots: Mutex::new(Slots::default()),
            draining: AtomicBool::new(false),
            relay: claiming.as_ref().map(|c| relay::start(pool.clone(), c.db_url.clone(), events.clone())),
            claiming,
            waiting: AtomicUsize::new(0),
        });
        if let Some(c) = inner.claiming.clone() {
            inner.slots.lock().unwrap_or_else(|e| e.into_inner()).physical.extend(c.owned_benches.iter().copied());
            let s = Self { inner };
            if run_jobs {
                // This worker's own jobs left running died with its last process.
                let (resuming, failed) = store::jobs::recover_expired(&s.inner.pool, Some(&c.worker_id)).await?;
                if resuming + failed > 0 {
                    tracing::warn!(resuming, failed, "jobs whose worker died or restarted");
                }
                s.recover_regressions().await?;
                let workers = slots.max(1) + c.owned_benches.len();
                for _ in 0..workers {
                    let w = s.clone();
                    tokio::spawn(async move { w.worker().await });
                }
                let l = s.clone();
                tokio::spawn(async move { l.leases().await });
                let h = s.clone();
                tokio::spawn(async move { h.watch_held().await });
            }
            s.count_waiting().await;
            return Ok(s);
        }
        for b in store::benches(&inner.pool).await? {
            if b.driver == "network" {
                inner.slots.lock().unwrap_or_else(|e| e.into_inner()).physical.insert(b.id);
            }
        }
        let (resuming, failed) = store::recover_interrupted(&inner.pool).await?;
        if resuming + failed > 0 {
            tracing::warn!(resuming, failed, "jobs interrupted by a restart or shutdown");
        }
        let s = Self { inner };
        s.recover_regressions().await?;
        let queued = store::queued_jobs(&s.inner.pool).await?;
        s.inner.queue.lock().unwrap_or_else(|e| e.into_inner()).extend(queued.into_iter().map(|(id, priority, bench_id)| Entry {
            priority,
            id,
            bench_id,
        }));
        // Workers for the simulator pool plus one per physical bench (up to 16); `pick` keeps
        // each resource to its slots.
        for _ in 0..slots.max(1) + PHYSICAL_WORKERS {
            let w = s.clone();
            tokio::spawn(async move { w.worker().await });
        }
        s.inner.notify.notify_waiters();
        Ok(s)
    }

    /// The counters.
    pub fn metrics(&self) -> &Metrics {
        &self.inner.metrics
    }

    /// Jobs waiting (with claiming: in the database, for every instance, as last counted).
    pub fn queue_len(&self) -> usize {
        if self.inner.claiming.is_some() {
            return self.inner.waiting.load(Ordering::Relaxed);
        }
        self.inner.queue.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    async fn count_waiting(&self) {
        match store::jobs::waiting_count(&self.inner.pool).await {
            Ok(n) => self.inner.waiting.store(usize::try_from(n).unwrap_or(0), Ordering::Relaxed),
            Err(e) => tracing::warn!(error = %e, "cannot count the waiting jobs"),
        }
    }

    /// With claiming: renews this worker's leases every third of a lease, and recovers the jobs
    /// whose lease ran out (a dead worker's), waking the workers when there are any.
    async fn leases(self) {
        let Some(c) = self.inner.claiming.clone() else { return };
        let lease_ms = c.lease.as_millis() as i64;
        loop {
            tokio::time::sleep(c.lease / 3).await;
            if let Err(e) = store::jobs::renew_leases(&self.inner.pool, &c.worker_id, lease_ms).await {
                tracing::error!(error = %e, "cannot renew the leases of the running jobs");
            }
            match store::jobs::recover_expired(&self.inner.pool, None).await {
                Ok((resuming, failed)) if resuming + failed > 0 => {
                    tracing::warn!(resuming, failed, "jobs whose worker's lease ran out");
                    self.inner.notify.notify_waiters();
                }
                Ok(_) => {}
                Err(e) => tracing::error!(error = %e, "cannot recover the jobs of expired leases"),
            }
            // A case job failed for good above, or a worker died between a case's end and its
            // regression's: the regressions follow their case jobs.
            if let Err(e) = self.recover_regressions().await {
                tracing::error!(error = %e, "cannot bring the regressions up to date with their case jobs");
            }
            self.count_waiting().await;
        }
    }

    /// Who holds the jobs this instance runs, for the lease guard of the writes that end them:
    /// its worker id with claiming, `""` on a single instance.
    fn holder(&self) -> &str {
        self.inner.claiming.as_ref().map_or("", |c| c.worker_id.as_str())
    }

    /// With claiming: every [`HELD_POLL`] the jobs this worker holds in the database, against
    /// the ones it runs. A run whose job has a cancel requested (by any instance) is cancelled,
    /// as a local cancel would; a run whose job it no longer holds (its lease ran out and the
    /// job was recovered, perhaps for another worker) is stopped, and the lease guard keeps its
    /// result out of the store.
    async fn watch_held(self) {
        let Some(c) = self.inner.claiming.clone() else { return };
        loop {
            tokio::time::sleep(HELD_POLL).await;
            // The runs first: a run registered after the query would not be in its answer yet.
            let running: Vec<(i64, Live)> =
                self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).iter().map(|(id, l)| (*id, l.clone())).collect();
            if running.is_empty() {
                continue;
            }
            let held = match store::jobs::held_jobs(&self.inner.pool, &c.worker_id).await {
                Ok(h) => h.into_iter().collect::<HashMap<i64, bool>>(),
                Err(e) => {
                    tracing::warn!(error = %e, "cannot read the jobs this worker holds");
                    continue;
                }
            };
            for (id, live) in running {
                if live.cancelled() {
                    continue;
                }
                match held.get(&id) {
                    Some(true) => {
                        tracing::info!(job = id, "cancel requested through another instance");
                        live.cancel.store(true, Ordering::Relaxed);
                    }
                    Some(false) => {}
                    None => {
                        tracing::warn!(job = id, worker = %c.worker_id, "lease lost: the job is not this worker's any more; its run stops and is not stored");
                        live.cancel.store(true, Ordering::Relaxed);
                    }
                }
            }
        }
    }

    /// With claiming: takes a free slot (a physical bench this instance runs first, else the
    /// simulator pool) and claims a job for it in the database; gives the slot back when there
    /// is none.
    async fn claim(&self) -> Option<Entry> {
        let c = self.inner.claiming.as_ref()?;
        if self.is_draining() {
            return None;
        }
        let candidates: Vec<store::jobs::ClaimFor> = {
            let slots = self.inner.slots.lock().unwrap_or_else(|e| e.into_inner());
            let mut v: Vec<_> =
                slots.physical.iter().filter(|b| !slots.busy.contains(b)).map(|b| store::jobs::ClaimFor::Bench(*b)).collect();
            v.sort_unstable_by_key(|w| match w {
                store::jobs::ClaimFor::Bench(b) => *b,
                store::jobs::ClaimFor::Simulator => -1,
            });
            if slots.sim_running < self.inner.sim_slots {
                v.push(store::jobs::ClaimFor::Simulator);
            }
            v
        };
        for what in candidates {
            {
                let mut slots = self.inner.slots.lock().unwrap_or_else(|e| e.into_inner());
                match what {
                    store::jobs::ClaimFor::Bench(b) if slots.busy.insert(b) => {}
                    store::jobs::ClaimFor::Simulator if slots.sim_running < self.inner.sim_slots => slots.sim_running += 1,
                    _ => continue,
                }
            }
            match store::jobs::claim_job(&self.inner.pool, &c.worker_id, c.lease.as_millis() as i64, what).await {
                Ok(Some((id, priority, bench_id))) => {
                    let _ = self.inner.waiting.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |n| Some(n.saturating_sub(1)));
                    return Some(Entry { priority, id, bench_id });
                }
                Ok(None) => {}
                Err(e) => tracing::warn!(error = %e, "cannot claim a job"),
            }
            let mut slots = self.inner.slots.lock().unwrap_or_else(|e| e.into_inner());
            match what {
                store::jobs::ClaimFor::Bench(b) => {
                    slots.busy.remove(&b);
                }
                store::jobs::ClaimFor::Simulator => slots.sim_running = slots.sim_running.saturating_sub(1),
            }
        }
        None
    }

    /// Jobs running.
    pub fn running(&self) -> usize {
        self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Bench slots running a job, and all bench slots (the simulator pool and each
    /// physical bench).
    pub fn slots(&self) -> (usize, usize) {
        let slots = self.inner.slots.lock().unwrap_or_else(|e| e.into_inner());
        (slots.sim_running + slots.busy.len(), self.inner.sim_slots + slots.physical.len())
    }

    /// Queue capacity.
    pub fn capacity(&self) -> usize {
        self.inner.capacity
    }

    /// Whether a submission would be refused now (the queue is full, or the server is
    /// draining): checked before a job's costly validation, so a refusal costs microseconds.
    /// [`Scheduler::submit`] checks again, atomically.
    pub fn refuses(&self) -> Option<SubmitError> {
        if self.is_draining() {
            return Some(SubmitError::Draining);
        }
        (self.queue_len() >= self.inner.capacity).then_some(SubmitError::Full)
    }

    /// Whether a graceful shutdown has begun.
    pub fn is_draining(&self) -> bool {
        self.inner.draining.load(Ordering::Relaxed)
    }

    /// Begins a graceful shutdown: submissions are refused, and no queued job starts; running
    /// jobs go on.
    pub fn drain(&self) {
        self.inner.draining.store(true, Ordering::Relaxed);
        self.inner.notify.notify_waiters();
    }

    /// Ends a graceful shutdown whose grace ran out: every job still running is marked
    /// `interrupted` in the database (it resumes after the restart) and its in-process run is
    /// asked to stop. Returns the jobs interrupted.
    pub async fn interrupt_running(&self) -> sqlx::Result<Vec<i64>> {
        let mut ids: Vec<i64> = {
            let live = self.inner.live.lock().unwrap_or_else(|e| e.into_inner());
            live.keys().copied().collect()
        };
        ids.sort_unstable();
        if ids.is_empty() {
            return Ok(ids);
        }
        store::interrupt_running(&self.inner.pool, &ids).await?;
        // Stop the runs without storing them: a job that is no longer `running` in the
        // database cannot be finished (see `process`).
        for l in self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).values() {
            l.cancel.store(true, Ordering::Relaxed);
        }
        tracing::warn!(jobs = ?ids, "shutdown grace over: jobs interrupted, to resume after the restart");
        Ok(ids)
    }

    /// Subscribes to every job's events.
    pub fn subscribe(&self) -> broadcast::Receiver<JobEvent> {
        self.inner.events.subscribe()
    }

    /// Live progress and ETA of a running job.
    pub fn live_progress(&self, id: i64) -> Option<(f64, Option<f64>)> {
        let live = self.inner.live.lock().unwrap_or_else(|e| e.into_inner());
        live.get(&id).map(|l| {
            let p = f64::from_bits(l.progress.load(Ordering::Relaxed));
            (p, eta(p, l.started))
        })
    }

    fn emit(&self, e: JobEvent) {
        if let Some(relay) = &self.inner.relay {
            let _ = relay.send(e.clone());
        }
        let _ = self.inner.events.send(e);
    }

    fn state_event(&self, job: &store::JobRow) {
        self.emit(JobEvent::state_of(job));
    }

    /// Queues a new job, or refuses when the queue is full. `valid` is the job spec as the
    /// submission validated it (a simulation job); the worker runs it without validating again.
    /// A regression queues one case job per case instead of itself, and needs room for them all.
    pub async fn submit(&self, job: store::NewJob, valid: Option<ValidJob>) -> Result<store::JobRow, SubmitError> {
        if self.is_draining() {
            return Err(SubmitError::Draining);
        }
        if let Some(children) = job.children() {
            return self.submit_batch(job, children).await;
        }
        // Reserve a place first so concurrent submissions cannot overshoot the capacity.
        {
            let q = self.inner.queue.lock().unwrap_or_else(|e| e.into_inner());
            if q.len() >= self.inner.capacity {
                self.inner.metrics.rejected_full(job.kind);
                return Err(SubmitError::Full);
            }
        }
        if self.inner.claiming.is_some() {
            if self.queue_len() >= self.inner.capacity {
                self.inner.metrics.rejected_full(job.kind);
                return Err(SubmitError::Full);
            }
            // Any instance's worker may take it: it validates the spec again when it runs.
            let row = store::insert_job(&self.inner.pool, &job).await.map_err(SubmitError::Db)?;
            self.inner.waiting.fetch_add(1, Ordering::Relaxed);
            self.inner.metrics.submitted(job.kind);
            self.state_event(&row);
            self.inner.notify.notify_one();
            return Ok(row);
        }
        let row = store::insert_job(&self.inner.pool, &job).await.map_err(SubmitError::Db)?;
        let full = {
            let mut q = self.inner.queue.lock().unwrap_or_else(|e| e.into_inner());
            let full = q.len() >= self.inner.capacity;
            if !full {
                if let Some(v) = valid {
                    self.inner.validated.lock().unwrap_or_else(|e| e.into_inner()).insert(row.id, v);
                }
                q.push(Entry { priority: row.priority, id: row.id, bench_id: row.bench_id });
            }
            full
        };
        if full {
            // Lost a race for the last place: the row never becomes visible as a job.
            let _ = store::delete_queued(&self.inner.pool, row.id).await;
            self.inner.metrics.rejected_full(job.kind);
            return Err(SubmitError::Full);
        }
        self.inner.metrics.submitted(job.kind);
        self.state_event(&row);
        self.inner.notify.notify_one();
        Ok(row)
    }

    /// Queues a regression or a study: its job and one child job per case or draw, in one
    /// transaction; refused when the queue has no room for `cases` more jobs (the queue may
    /// overshoot its capacity by a batch that raced another submission for the last places).
    async fn submit_batch(&self, job: store::NewJob, cases: usize) -> Result<store::JobRow, SubmitError> {
        if self.inner.claiming.is_some() {
            // The shared queue as it stands now, not as last counted.
            self.count_waiting().await;
        }
        if self.queue_len() + cases > self.inner.capacity {
            self.inner.metrics.rejected_full(job.kind);
            return Err(SubmitError::Full);
        }
        let row = store::insert_job(&self.inner.pool, &job).await.map_err(SubmitError::Db)?;
        let children = store::jobs::case_jobs(&self.inner.pool, row.id).await.map_err(SubmitError::Db)?;
        if self.inner.claiming.is_some() {
            self.inner.waiting.fetch_add(children.len(), Ordering::Relaxed);
        } else {
            self.inner.queue.lock().unwrap_or_else(|e| e.into_inner()).extend(children.iter().map(|&(id, priority, bench_id, _)| Entry {
                priority,
                id,
                bench_id,
            }));
        }
        self.inner.metrics.submitted(job.kind);
        self.state_event(&row);
        self.inner.notify.notify_waiters();
        Ok(row)
    }

    /// Cancels a regression's or a study's job: each of its child jobs (queued ones at once,
    /// running ones within a control cycle); it ends `cancelled` with the last of them.
    async fn cancel_batch(&self, parent: &store::JobRow) -> Result<CancelOutcome, sqlx::Error> {
        if parent.state.is_terminal() {
            return Ok(CancelOutcome::Final(parent.state));
        }
        let mut stopping = false;
        for (id, _, _, state) in store::jobs::case_jobs(&self.inner.pool, parent.id).await? {
            if !state.is_terminal() {
                stopping |= Box::pin(self.cancel(id)).await? == CancelOutcome::Stopping;
            }
        }
        self.settle_parent(parent.id).await;
        Ok(if stopping { CancelOutcome::Stopping } else { CancelOutcome::Cancelled })
    }

    /// Cancels a job.
    pub async fn cancel(&self, id: i64) -> Result<CancelOutcome, sqlx::Error> {
        if let Some(l) = self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).get(&id) {
            l.cancel.store(true, Ordering::Relaxed);
            return Ok(CancelOutcome::Stopping);
        }
        let row = store::job(&self.inner.pool, id).await?;
        if let Some(parent) = row.as_ref().filter(|j| matches!(j.kind, JobKind::Regression | JobKind::Study) && j.parent_job_id.is_none()) {
            return self.cancel_batch(parent).await;
        }
        if store::cancel_queued(&self.inner.pool, id).await? {
            self.inner.queue.lock().unwrap_or_else(|e| e.into_inner()).retain(|e| e.id != id);
            self.inner.validated.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
            if self.inner.claiming.is_some() {
                // The shared queue's length is a count of its rows: a cancelled one frees a place.
                self.count_waiting().await;
            }
            if let Some(j) = store::job(&self.inner.pool, id).await? {
                self.inner.metrics.finished(&crate::metrics::job_kind(&j), JobState::Cancelled, 0.0);
                self.state_event(&j);
                if let Some(parent) = j.parent_job_id {
                    self.settle_parent(parent).await;
                }
            }
            return Ok(CancelOutcome::Cancelled);
        }
        // Running on another instance (or claimed here and not registered yet): the request
        // goes through the database to the worker that holds it (`watch_held`).
        if self.inner.claiming.is_some() && store::jobs::request_cancel(&self.inner.pool, id).await? {
            return Ok(CancelOutcome::Stopping);
        }
        match store::job(&self.inner.pool, id).await? {
            None => Ok(CancelOutcome::NotFound),
            Some(j) if j.state == JobState::Running => {
                // Between the queue and the worker's registration: ask again shortly.
                tokio::time::sleep(std::time::Duration::from_millis(20)).await;
                if let Some(l) = self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).get(&id) {
                    l.cancel.store(true, Ordering::Relaxed);
                    return Ok(CancelOutcome::Stopping);
                }
                Ok(CancelOutcome::Final(j.state))
            }
            Some(j) => Ok(CancelOutcome::Final(j.state)),
        }
    }

    /// Marks a bench as physical (one job at a time, run over the bench link).
    pub fn register_physical(&self, bench_id: i64) {
        self.inner.slots.lock().unwrap_or_else(|e| e.into_inner()).physical.insert(bench_id);
        self.inner.notify.notify_waiters();
    }

    /// Emergency stop: every running job gets an e-stop (networked benches ramp down fast and
    /// go safe; the job fails with the reason) and a cancel (in-process simulations stop within
    /// a control cycle). With `bench`, only that bench's jobs. Returns the job ids stopped.
    pub fn estop(&self, bench: Option<i64>) -> Vec<i64> {
        let live = self.inner.live.lock().unwrap_or_else(|e| e.into_inner());
        let mut ids: Vec<i64> = live
            .iter()
            .filter(|(_, l)| bench.is_none_or(|b| b == l.flags.bench_id.load(Ordering::Relaxed) as i64))
            .map(|(id, l)| {
                l.flags.estop.store(true, Ordering::Relaxed);
                l.cancel.store(true, Ordering::Relaxed);
                *id
            })
            .collect();
        ids.sort_unstable();
        if !ids.is_empty() {
            tracing::warn!(jobs = ?ids, "emergency stop");
        }
        ids
    }

    /// The highest-priority queued job whose bench has a free slot; takes the slot.
    fn pick(&self) -> Option<Entry> {
        if self.is_draining() {
            return None;
        }
        let mut q = self.inner.queue.lock().unwrap_or_else(|e| e.into_inner());
        let mut slots = self.inner.slots.lock().unwrap_or_else(|e| e.into_inner());
        let mut skipped = Vec::new();
        let mut found = None;
        while let Some(e) = q.pop() {
            let free = if slots.physical.contains(&e.bench_id) {
                !slots.busy.contains(&e.bench_id)
            } else {
                slots.sim_running < self.inner.sim_slots
            };
            if free {
                if slots.physical.contains(&e.bench_id) {
                    slots.busy.insert(e.bench_id);
                } else {
                    slots.sim_running += 1;
                }
                found = Some(e);
                break;
            }
            skipped.push(e);
        }
        q.extend(skipped);
        found
    }

    fn release(&self, e: &Entry) {
        {
            let mut slots = self.inner.slots.lock().unwrap_or_else(|e| e.into_inner());
            if slots.physical.contains(&e.bench_id) {
                slots.busy.remove(&e.bench_id);
            } else {
                slots.sim_running = slots.sim_running.saturating_sub(1);
            }
        }
        self.inner.notify.notify_waiters();
    }

    async fn worker(self) {
        loop {
            let next = if self.inner.claiming.is_some() { self.claim().await } else { self.pick() };
            match next {
                Some(e) => {
                    if let Err(err) = self.process(e.id).await {
                        tracing::error!(job = e.id, error = %err, "job processing failed");
                        self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).remove(&e.id);
                        self.settle(&e, &format!("{err:#}")).await;
                    }
                    self.release(&e);
                }
                // A slot freed by another worker wakes every waiter; the timeout covers a
                // wake-up that falls between `pick` and the wait.
                None => {
                    let _ = tokio::time::timeout(std::time::Duration::from_millis(250), self.inner.notify.notified()).await;
                }
            }
        }
    }

    /// A job whose processing failed (most often a storage error: a full disk, a locked or
    /// unreachable database) must still end, or run again. A job the database still has as
    /// waiting (its start could not be written) goes back into the queue after a pause; a
    /// running one is failed with the reason, and the write is retried with a growing pause
    /// (up to 5 s) until the storage takes it. Nothing is left `running` or lost from the queue.
    async fn settle(&self, e: &Entry, reason: &str) {
        let mut pause = std::time::Duration::from_millis(100);
        loop {
            match store::job(&self.inner.pool, e.id).await {
                Ok(None) => return,
                Ok(Some(j)) if j.state.is_terminal() => {
                    self.state_event(&j);
                    if let Some(parent) = j.parent_job_id {
                        self.settle_parent(parent).await;
                    }
                    return;
                }
                // Recovered after this worker's lease ran out, and running on another: not ours.
                Ok(Some(j)) if j.state == JobState::Running && j.worker_id.as_deref().unwrap_or("") != self.holder() => {
                    tracing::warn!(job = e.id, worker = ?j.worker_id, "the job runs on another worker now (this one's lease ran out)");
                    return;
                }
                Ok(Some(j)) if matches!(j.state, JobState::Queued | JobState::Interrupted) => {
                    if self.is_draining() || self.inner.claiming.is_some() {
                        return; // it stays waiting in the database: a worker claims it again
                    }
                    let (s, entry) = (self.clone(), Entry { priority: e.priority, id: e.id, bench_id: e.bench_id });
                    tokio::spawn(async move {
                        tokio::time::sleep(std::time::Duration::from_secs(1)).await;
                        s.inner.queue.lock().unwrap_or_else(|e| e.into_inner()).push(entry);
                        s.inner.notify.notify_one();
                    });
                    tracing::warn!(job = e.id, "job could not start; back in the queue");
                    return;
                }
                Ok(Some(j)) => match store::fail_job(&self.inner.pool, e.id, self.holder(), &format!("internal error: {reason}")).await {
                    Ok(failed) => {
                        // Counted only when this write ended it (not when it ended meanwhile).
                        if failed {
                            self.inner.metrics.finished(&crate::metrics::job_kind(&j), JobState::Failed, 0.0);
                        }
                        continue; // read it back and announce it
                    }
                    Err(err) => tracing::error!(job = e.id, error = %err, "cannot record the job's failure; retrying"),
                },
                Err(err) => tracing::error!(job = e.id, error = %err, "cannot read the job back; retrying"),
            }
            tokio::time::sleep(pause).await;
            pause = (pause * 2).min(std::time::Duration::from_secs(5));
        }
    }

    async fn process(&self, id: i64) -> anyhow::Result<()> {
        let pool = &self.inner.pool;
        let live = Live::new();
        // Register before the state change so a cancel never falls between the two.
        self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).insert(id, live.clone());
        let valid = self.inner.validated.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
        // A claimed job is `running` already (its claim started it).
        if self.inner.claiming.is_none() && !store::start_job(pool, id).await? {
            self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
            return Ok(());
        }
        let job = store::job(pool, id).await?.ok_or_else(|| anyhow::anyhow!("job {id} vanished"))?;
        self.state_event(&job);
        live.flags.bench_id.store(job.bench_id as u64, Ordering::Relaxed);
        let result = match job.kind {
            JobKind::Simulation => self.execute_test(&job, valid, &live).await,
            JobKind::Regression if job.parent_job_id.is_some() => self.execute_case(&job, &live).await,
            JobKind::Study if job.parent_job_id.is_some() => self.execute_draw(&job, &live).await,
            JobKind::Regression => Err(anyhow::anyhow!("a regression's own job is not run by a worker: its case jobs are")),
            JobKind::Study => Err(anyhow::anyhow!("a study's own job is not run by a worker: its draw jobs are")),
        };
        self.inner.live.lock().unwrap_or_else(|e| e.into_inner()).remove(&id);
        let seconds = live.started.elapsed().as_secs_f64();
        let outcome = match &result {
            Ok(JobState::Succeeded) => JobState::Succeeded,
            Ok(JobState::Failed) | Err(_) => JobState::Failed,
            Ok(_) => JobState::Cancelled,
        };
        if let Err(e) = result {
            match store::fail_job(pool, id, self.holder(), &e.to_string()).await {
                Ok(true) => {}
                // Not running here any more: interrupted by a shutdown, or (with claiming) its
                // lease ran out and it is another worker's; its end is theirs to record.
                Ok(false) => {
                    tracing::warn!(job = id, error = %e, "the job ended here, but it is not this worker's any more: nothing recorded");
                    return Ok(());
                }
                // `settle` records it once the storage takes it.
                Err(db) => return Err(e.context(format!("recording the failure: {db}"))),
            }
        }
        self.inner.metrics.finished(&crate::metrics::job_kind(&job), outcome, seconds);
        if let Some(j) = store::job(pool, id).await? {
            self.state_event(&j);
        }
        if let Some(parent) = job.parent_job_id {
            self.settle_parent(parent).await;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn higher_priority_first_then_fifo() {
        let mut q = BinaryHeap::new();
        for (id, priority) in [(1, 0), (2, 5), (3, 0), (4, 5), (5, -1)] {
            q.push(Entry { priority, id, bench_id: 1 });
        }
        let order: Vec<i64> = std::iter::from_fn(|| q.pop().map(|e| e.id)).collect();
        assert_eq!(order, [2, 4, 1, 3, 5]);
    }

    #[test]
    fn eta_from_progress() {
        assert_eq!(eta(0.0, Instant::now()), None);
        assert!(eta(0.5, Instant::now()).is_some_and(|e| e >= 0.0));
    }
}
