//! `hexbench serve`: configuration, database, scheduler, HTTP server.

use std::io::Write;
use std::path::PathBuf;

use super::CliError;
use crate::config::{Config, Overrides};

/// Flags of `hexbench serve` (each also an environment variable; see docs/SERVICE.md).
#[derive(Debug, clap::Args)]
#[command(after_help = super::ENVIRONMENT_HELP)]
pub struct ServeArgs {
    /// Listen address, `IP:PORT` (port 0: any free port) [default: 127.0.0.1:8080].
    #[arg(long, env = "HEXBENCH_ADDR")]
    pub addr: Option<String>,
    /// The store: a SQLite file (a path or sqlite://PATH), created and migrated on first start,
    /// or a PostgreSQL database (postgres://USER:PASSWORD@HOST:PORT/DB), migrated on first start
    /// [default: hexbench.db].
    #[arg(long, env = "HEXBENCH_DB")]
    pub db: Option<String>,
    /// Simulated bench slots run in parallel [default: one per core].
    #[arg(long, env = "HEXBENCH_SIM_BENCHES")]
    pub sim_benches: Option<usize>,
    /// Jobs that may wait in the queue before submissions get 429 [default: 256].
    #[arg(long, env = "HEXBENCH_QUEUE_CAPACITY")]
    pub queue_capacity: Option<usize>,
    /// TOML configuration file (keys: addr, db, token, sim_benches, queue_capacity, max_body_bytes,
    /// catalog_dir, [[benches]]).
    #[arg(long, env = "HEXBENCH_CONFIG")]
    pub config: Option<PathBuf>,
    /// A networked pneumatic bench, `NAME=HOST:PORT` (a `hexbench controller` or a real board); repeatable.
    #[arg(long = "bench")]
    pub benches: Vec<String>,
    /// Folder of regression case files (`*.json`) to serve and run, read at start
    /// [default: the tests/faults catalog embedded in the binary].
    #[arg(long, env = "HEXBENCH_CATALOG_DIR")]
    pub catalog_dir: Option<PathBuf>,
    /// Seconds SIGTERM / Ctrl-C waits for running jobs before it marks them `interrupted`
    /// (they resume after the restart); no job is taken meanwhile [default: 30].
    #[arg(long, env = "HEXBENCH_SHUTDOWN_GRACE_S")]
    pub shutdown_grace_s: Option<f64>,
    /// What this instance does: `all` (serve the API and dashboard, and run jobs), `api` (serve
    /// only; other instances run the jobs) or `worker` (run jobs only, no listener). `api` and
    /// `worker` need a PostgreSQL --db [default: all].
    #[arg(long, env = "HEXBENCH_ROLE", value_parser = ["all", "api", "worker"])]
    pub role: Option<String>,
    /// With a PostgreSQL --db: this instance's worker id, unique among the instances sharing the
    /// database (its running jobs are recovered when an instance of this id starts)
    /// [default: the host name].
    #[arg(long, env = "HEXBENCH_WORKER_ID")]
    pub worker_id: Option<String>,
    /// With a PostgreSQL --db: seconds a job's claim holds without renewal (renewed every third
    /// of it); a dead worker's jobs resume elsewhere after it [default: 30].
    #[arg(long, env = "HEXBENCH_LEASE_S")]
    pub lease_s: Option<f64>,
}

/// How an instance takes part: what `--role` gave, with its worker id and lease.
#[derive(Debug, Clone)]
struct Role {
    serve: bool,
    run_jobs: bool,
    worker_id: String,
    lease: std::time::Duration,
}

fn role_of((role, worker_id, lease_s): (Option<String>, Option<String>, Option<f64>), postgres: bool) -> Result<Role, CliError> {
    let role = role.as_deref().unwrap_or("all");
    if role != "all" && !postgres {
        return Err(CliError::Input(format!(
            "--role {role}: needs a PostgreSQL --db (a SQLite file serves one instance, which does both)"
        )));
    }
    let lease_s = lease_s.unwrap_or(30.0);
    if !(lease_s.is_finite() && (1.0..=3600.0).contains(&lease_s)) {
        return Err(CliError::Input(format!("--lease-s must be within 1..=3600 s, got {lease_s}")));
    }
    let worker_id = match &worker_id {
        Some(w) if w.trim().is_empty() || w.len() > 100 => {
            return Err(CliError::Input("--worker-id must be 1..=100 characters".into()));
        }
        Some(w) => w.clone(),
        None => std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .map(|h| h.trim().to_owned())
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "hexbench".into()),
    };
    Ok(Role { serve: role != "worker", run_jobs: role != "api", worker_id, lease: std::time::Duration::from_secs_f64(lease_s) })
}

/// Runs the service until Ctrl-C / SIGTERM.
///
/// # Errors
/// Bad configuration (exit code 2), or a failure to open the database or bind.
pub fn serve(args: ServeArgs) -> Result<(), CliError> {
    super::init_logging();
    let role_args = (args.role.clone(), args.worker_id.clone(), args.lease_s);
    let token = std::env::var("HEXBENCH_TOKEN").ok();
    let config = Config::resolve(Overrides {
        addr: args.addr,
        db: args.db,
        token,
        sim_benches: args.sim_benches,
        queue_capacity: args.queue_capacity,
        config: args.config,
        benches: args.benches,
        catalog_dir: args.catalog_dir,
        shutdown_grace_s: args.shutdown_grace_s,
    })
    .map_err(|e| CliError::Input(e.to_string()))?;
    let role = role_of(role_args, config.db.is_postgres())?;
    let catalog = match &config.catalog_dir {
        Some(dir) => crate::catalog::Catalog::from_dir(dir),
        None => crate::catalog::Catalog::embedded(),
    }
    .map_err(|e| CliError::Input(format!("{e:#}")))?;
    if config.token.is_none() {
        tracing::warn!("HEXBENCH_TOKEN is not set: writes need no token; listening on loopback only");
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .max_blocking_threads(config.sim_benches + 8)
        .build()
        .map_err(|e| CliError::Other(e.into()))?;
    let result = rt.block_on(run(config, catalog, role));
    // Simulations still running were interrupted and are stored as such: do not wait for them.
    rt.shutdown_timeout(std::time::Duration::from_secs(1));
    result.map_err(CliError::Other)
}

async fn run(config: Config, catalog: crate::catalog::Catalog, role: Role) -> anyhow::Result<()> {
    let pool = crate::store::open(&config.db).await?;
    let bench_id = crate::store::ensure_sim_bench(&pool).await?;
    let mut owned_benches = Vec::new();
    for b in &config.benches {
        let model = b.model.as_deref().unwrap_or("pneumatic");
        let id = crate::store::upsert_network_bench(&pool, &b.name, model, &b.addr, &b.abort.unwrap_or_default()).await?;
        tracing::info!(bench = %b.name, id, addr = %b.addr, "networked bench");
        owned_benches.push(id);
    }
    let claiming = config.db.is_postgres().then(|| crate::scheduler::Claiming {
        worker_id: role.worker_id.clone(),
        lease: role.lease,
        owned_benches,
        db_url: match &config.db {
            crate::store::Db::Postgres(url) => url.clone(),
            crate::store::Db::Sqlite(_) => String::new(),
        },
    });
    let sched =
        crate::scheduler::Scheduler::start_with(pool.clone(), config.sim_benches, config.queue_capacity, claiming, role.run_jobs).await?;
    // Rigid twins kept for the next job of the same specimen go once unused for a while, so an
    // idle service gives their memory back.
    tokio::spawn(async {
        let twins = crate::twin_cache::global();
        loop {
            tokio::time::sleep(twins.max_idle() / 4).await;
            twins.expire();
        }
    });
    let config_grace = config.shutdown_grace;
    if !role.serve {
        tracing::info!(worker = %role.worker_id, db = %config.db.display(), sim_benches = config.sim_benches, "hexbench worker");
        {
            let mut out = std::io::stdout().lock();
            writeln!(out, "worker {} running jobs", role.worker_id)?;
            out.flush()?;
        }
        signal().await;
        drain(&sched, config_grace).await;
        return stop(&sched, &pool).await;
    }
    let listener = tokio::net::TcpListener::bind(config.addr).await?;
    let addr = listener.local_addr()?;
    tracing::info!(%addr, db = %config.db.display(), sim_benches = config.sim_benches, "hexbench serve");
    tracing::info!(cases = catalog.cases.len(), dir = ?config.catalog_dir, "fault catalog");
    let mut state = crate::http::AppState::new(pool.clone(), sched.clone(), config, bench_id);
    state.catalog = std::sync::Arc::new(catalog);
    let app = crate::http::app(state);
    {
        let mut out = std::io::stdout().lock();
        writeln!(out, "listening on http://{addr}")?;
        out.flush()?;
    }
    let grace = config_grace;
    let (signalled_tx, signalled_rx) = tokio::sync::watch::channel(false);
    let drain = {
        let sched = sched.clone();
        async move {
            signal().await;
            let _ = signalled_tx.send(true);
            drain(&sched, grace).await;
        }
    };
    let server = axum::serve(listener, app).with_graceful_shutdown(drain);
    // Open streams (SSE followers) would hold a graceful shutdown forever: a second after the
    // grace, the server stops whatever is still open.
    let bounded = async move {
        let mut rx = signalled_rx;
        let _ = rx.wait_for(|s| *s).await;
        tokio::time::sleep(grace + std::time::Duration::from_secs(1)).await;
    };
    tokio::select! {
        r = server => r?,
        () = bounded => tracing::info!("closing the connections still open"),
    }
    stop(&sched, &pool).await
}

/// After the drain: the jobs still running are marked `interrupted`, and the pool closes.
async fn stop(sched: &crate::scheduler::Scheduler, pool: &sqlx::AnyPool) -> anyhow::Result<()> {
    if !sched.is_draining() {
        sched.drain();
    }
    let interrupted = sched.interrupt_running().await?;
    if !interrupted.is_empty() {
        tracing::warn!(jobs = ?interrupted, "interrupted; they resume after the restart");
    }
    let _ = tokio::time::timeout(std::time::Duration::from_secs(2), pool.close()).await;
    tracing::info!("stopped");
    Ok(())
}

/// A graceful shutdown: no job is taken any more; running jobs get `grace` to finish.
async fn drain(sched: &crate::scheduler::Scheduler, grace: std::time::Duration) {
    sched.drain();
    let running = sched.running();
    tracing::info!(running, grace_s = grace.as_secs_f64(), "shutting down: no new jobs; waiting for the running ones");
    let t = tokio::time::Instant::now();
    while sched.running() > 0 && t.elapsed() < grace {
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
}

async fn signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        if let Ok(mut s) = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            s.recv().await;
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! { () = ctrl_c => {}, () = term => {} }
    tracing::info!("shutdown requested");
}
