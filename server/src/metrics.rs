//! The service's Prometheus metrics, kept and encoded by the `prometheus-client` crate (the
//! Prometheus project's Rust client): counters, gauges and histograms with `_bucket`, `_sum`
//! and `_count`, served at `/metrics` in the OpenMetrics text format.
//!
//! | metric | type | labels |
//! |---|---|---|
//! | `hexbench_http_requests_total` | counter | `method`, `route` (the matched route template, `unmatched` for 404s of the fallback), `status` |
//! | `hexbench_http_request_duration_seconds` | histogram | `method`, `route` |
//! | `hexbench_jobs_submitted_total` | counter | `kind` (`simulation`, `regression`, `study`) |
//! | `hexbench_jobs_rejected_queue_full_total` | counter | `kind` |
//! | `hexbench_jobs_finished_total` | counter | `kind` (`simulation`, `regression`, `study`, `regression_case` and `study_draw`: one per case or draw job), `outcome` (`succeeded`, `failed`, `cancelled`) |
//! | `hexbench_job_duration_seconds` | histogram | `kind`, `outcome` |
//! | `hexbench_queue_depth`, `hexbench_queue_capacity` | gauge | |
//! | `hexbench_jobs_running` | gauge | |
//! | `hexbench_bench_slots_busy`, `hexbench_bench_slots` | gauge | |
//! | `hexbench_jobs` | gauge | `state` (jobs in the database per state) |
//! | `hexbench_runs_stored` | gauge | |
//! | `hexbench_store_bytes` | gauge | (the database's size: pages times page size) |

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

use crate::job::{JobKind, JobState};

/// The `Content-Type` of the exposition.
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

/// Labels of an HTTP request.
#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
pub struct RequestLabels {
    /// `GET`, `POST`, ...
    pub method: String,
    /// The route template (`/api/jobs/{id}`), not the path: bounded cardinality.
    pub route: String,
    /// The status code.
    pub status: String,
}

/// Labels of a request's duration.
#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
pub struct RouteLabels {
    /// `GET`, `POST`, ...
    pub method: String,
    /// The route template.
    pub route: String,
}

/// A job kind.
#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
pub struct KindLabels {
    /// `simulation` or `regression`.
    pub kind: String,
}

/// A job kind and how it ended.
#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
pub struct OutcomeLabels {
    /// `simulation` or `regression`.
    pub kind: String,
    /// `succeeded`, `failed` or `cancelled`.
    pub outcome: String,
}

/// A job state.
#[derive(Debug, Clone, PartialEq, Eq, Hash, EncodeLabelSet)]
pub struct StateLabels {
    /// `queued`, `running`, ...
    pub state: String,
}

type HistogramFamily<L> = Family<L, Histogram, fn() -> Histogram>;

fn request_histogram() -> Histogram {
    // 0.5 ms .. about 16 s.
    Histogram::new(exponential_buckets(0.0005, 2.0, 16))
}

fn job_histogram() -> Histogram {
    // 0.1 s .. about 1.9 h.
    Histogram::new(exponential_buckets(0.1, 2.0, 17))
}

/// Every metric of the service, registered once.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    requests: Family<RequestLabels, Counter>,
    request_seconds: HistogramFamily<RouteLabels>,
    submitted: Family<KindLabels, Counter>,
    rejected_full: Family<KindLabels, Counter>,
    finished: Family<OutcomeLabels, Counter>,
    job_seconds: HistogramFamily<OutcomeLabels>,
    queue_depth: Gauge,
    queue_capacity: Gauge,
    jobs_running: Gauge,
    slots_busy: Gauge,
    slots: Gauge,
    jobs: Family<StateLabels, Gauge>,
    runs_stored: Gauge,
    store_bytes: Gauge,
}

impl Default for Metrics {
    fn default() -> Self {
        let mut registry = Registry::with_prefix("hexbench");
        let requests = Family::<RequestLabels, Counter>::default();
        registry.register("http_requests", "HTTP requests served, by method, route and status", requests.clone());
        let request_seconds: HistogramFamily<RouteLabels> = Family::new_with_constructor(request_histogram);
        registry.register("http_request_duration_seconds", "Time to the response head, in s", request_seconds.clone());
        let submitted = Family::<KindLabels, Counter>::default();
        registry.register("jobs_submitted", "Jobs accepted into the queue, by kind", submitted.clone());
        let rejected_full = Family::<KindLabels, Counter>::default();
        registry.register("jobs_rejected_queue_full", "Submissions refused with 429 (queue full), by kind", rejected_full.clone());
        let finished = Family::<OutcomeLabels, Counter>::default();
        registry.register("jobs_finished", "Job attempts finished, by kind and outcome", finished.clone());
        let job_seconds: HistogramFamily<OutcomeLabels> = Family::new_with_constructor(job_histogram);
        registry.register("job_duration_seconds", "Wall time of finished job attempts, in s", job_seconds.clone());
        let gauge = |registry: &mut Registry, name: &str, help: &str| {
            let g = Gauge::default();
            registry.register(name, help, g.clone());
            g
        };
        let queue_depth = gauge(&mut registry, "queue_depth", "Jobs waiting in the queue");
        let queue_capacity = gauge(&mut registry, "queue_capacity", "Queue capacity");
        let jobs_running = gauge(&mut registry, "jobs_running", "Jobs running");
        let slots_busy = gauge(&mut registry, "bench_slots_busy", "Bench slots running a job (simulated and physical)");
        let slots = gauge(&mut registry, "bench_slots", "Bench slots (simulated and physical)");
        let jobs = Family::<StateLabels, Gauge>::default();
        registry.register("jobs", "Jobs in the database, by state", jobs.clone());
        let runs_stored = gauge(&mut registry, "runs_stored", "Runs in the run store");
        let store_bytes = gauge(&mut registry, "store_bytes", "Size of the run store's database, in bytes");
        Self {
            registry,
            requests,
            request_seconds,
            submitted,
            rejected_full,
            finished,
            job_seconds,
            queue_depth,
            queue_capacity,
            jobs_running,
            slots_busy,
            slots,
            jobs,
            runs_stored,
            store_bytes,
        }
    }
}

fn kind_name(kind: JobKind) -> String {
    serde_json::to_value(kind).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_default()
}

/// The `kind` label of a job that ended: its kind, or `regression_case` / `study_draw` for a
/// regression's case job / a study's draw job (their own jobs are `regression` / `study`).
pub fn job_kind(job: &crate::store::JobRow) -> String {
    match (job.parent_job_id, job.kind) {
        (Some(_), JobKind::Study) => "study_draw".into(),
        (Some(_), _) => "regression_case".into(),
        (None, kind) => kind_name(kind),
    }
}

/// What the service's state is at a scrape (sampled by the `/metrics` handler).
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Jobs waiting.
    pub queue_depth: usize,
    /// Queue capacity.
    pub queue_capacity: usize,
    /// Jobs running.
    pub jobs_running: usize,
    /// Bench slots running a job.
    pub slots_busy: usize,
    /// Bench slots.
    pub slots: usize,
    /// Jobs in the database per state.
    pub jobs: Vec<(JobState, i64)>,
    /// Runs stored.
    pub runs_stored: i64,
    /// Database size in bytes.
    pub store_bytes: i64,
}

impl Metrics {
    /// Counts a request and its time.
    pub fn request(&self, method: &str, route: &str, status: u16, seconds: f64) {
        let (method, route) = (method.to_owned(), route.to_owned());
        self.requests.get_or_create(&RequestLabels { method: method.clone(), route: route.clone(), status: status.to_string() }).inc();
        self.request_seconds.get_or_create(&RouteLabels { method, route }).observe(seconds);
    }

    /// Counts an accepted job.
    pub fn submitted(&self, kind: JobKind) {
        self.submitted.get_or_create(&KindLabels { kind: kind_name(kind) }).inc();
    }

    /// Counts a submission refused because the queue is full.
    pub fn rejected_full(&self, kind: JobKind) {
        self.rejected_full.get_or_create(&KindLabels { kind: kind_name(kind) }).inc();
    }

    /// Counts a job attempt that ended in `outcome` after `seconds` (a job cancelled while
    /// queued ran for 0 s), labelled with [`job_kind`].
    pub fn finished(&self, kind: &str, outcome: JobState, seconds: f64) {
        let labels = OutcomeLabels { kind: kind.to_owned(), outcome: outcome.name() };
        self.finished.get_or_create(&labels).inc();
        self.job_seconds.get_or_create(&labels).observe(seconds);
    }

    /// Encodes every metric, with the gauges set from `now`.
    pub fn encode(&self, now: &Snapshot) -> Result<String, std::fmt::Error> {
        let g = |v: usize| i64::try_from(v).unwrap_or(i64::MAX);
        self.queue_depth.set(g(now.queue_depth));
        self.queue_capacity.set(g(now.queue_capacity));
        self.jobs_running.set(g(now.jobs_running));
        self.slots_busy.set(g(now.slots_busy));
        self.slots.set(g(now.slots));
        for s in JobState::ALL {
            let n = now.jobs.iter().find(|(st, _)| *st == s).map_or(0, |(_, n)| *n);
            self.jobs.get_or_create(&StateLabels { state: s.name() }).set(n);
        }
        self.runs_stored.set(now.runs_stored);
        self.store_bytes.set(now.store_bytes);
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histograms_have_buckets_sum_and_count_and_counters_their_labels() {
        let m = Metrics::default();
        m.request("GET", "/api/jobs/{id}", 404, 0.002);
        m.submitted(JobKind::Simulation);
        m.finished("simulation", JobState::Succeeded, 3.0);
        let out = m.encode(&Snapshot { slots: 2, slots_busy: 1, ..Snapshot::default() }).unwrap();
        for needle in [
            "# TYPE hexbench_http_requests counter",
            r#"hexbench_http_requests_total{method="GET",route="/api/jobs/{id}",status="404"} 1"#,
            "# TYPE hexbench_job_duration_seconds histogram",
            r#"hexbench_job_duration_seconds_sum{kind="simulation",outcome="succeeded"} 3.0"#,
            r#"hexbench_job_duration_seconds_count{kind="simulation",outcome="succeeded"} 1"#,
            r#"hexbench_job_duration_seconds_bucket{le="3.2",kind="simulation",outcome="succeeded"} 1"#,
            r#"hexbench_jobs_submitted_total{kind="simulation"} 1"#,
            "hexbench_bench_slots_busy 1",
            r#"hexbench_jobs{state="queued"} 0"#,
            "# EOF",
        ] {
            assert!(out.contains(needle), "{needle} not in\n{out}");
        }
    }
}
