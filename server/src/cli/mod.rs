//! Command-line interface: argument parsing, and the offline commands.

pub mod analyze;
pub mod catalog;
pub mod controller;
pub mod regress;
pub mod run;
pub mod serve;
pub mod study;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// The environment variables hexbench reads, as `--help` lists them.
pub const ENVIRONMENT_HELP: &str = "\
Environment:
  HEXBENCH_TOKEN             serve: bearer token that writes need (unset: no token, loopback only)
  HEXBENCH_LOG               serve, controller: log filter (tracing EnvFilter, e.g. debug or hexbench_server=debug) [default: info]
  HEXBENCH_ADDR              serve: --addr
  HEXBENCH_DB                serve: --db
  HEXBENCH_SIM_BENCHES       serve: --sim-benches
  HEXBENCH_QUEUE_CAPACITY    serve: --queue-capacity
  HEXBENCH_CONFIG            serve: --config
  HEXBENCH_CATALOG_DIR       serve: --catalog-dir
  HEXBENCH_SHUTDOWN_GRACE_S  serve: --shutdown-grace-s
  HEXBENCH_ROLE              serve: --role (all, api or worker; api and worker need PostgreSQL)
  HEXBENCH_WORKER_ID         serve: --worker-id (PostgreSQL job claiming) [default: the host name]
  HEXBENCH_LEASE_S           serve: --lease-s (PostgreSQL job leases)
Logs carry ANSI colour only when stderr is a terminal.";

/// hexbench: loose-part detection on a hexapod vibration test bench.
#[derive(Debug, Parser)]
#[command(name = "hexbench", version = crate::SOFTWARE_VERSION, about, after_help = ENVIRONMENT_HELP)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a job (or the job of a regression case file) offline on the simulated bench and
    /// print a JSON summary with the verdict to stdout.
    Run {
        /// Job spec or case file (JSON).
        file: PathBuf,
        /// Write the measured signals as CSV (`recording.csv`, `baseline.csv`) into this
        /// directory.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Compare against this recording (CSV) instead of the rigid twin.
        #[arg(long)]
        baseline: Option<PathBuf>,
        /// Also write the full analysis report (per-channel FRF curves, apparent-mass
        /// differences, coherence) as JSON to this file.
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Serve the REST API: job scheduler, SQLite or PostgreSQL store, SSE progress (see docs/SERVICE.md).
    Serve(serve::ServeArgs),
    /// The service's store: copy every run, job, specimen and signature from one store into
    /// another, empty one (`hexbench store copy --from sqlite://hexbench.db --to postgres://...`).
    Store {
        /// What to do.
        #[command(subcommand)]
        what: StoreCommand,
    },
    /// The virtual real-time controller: the simulated bench paced in real time behind the
    /// bench-link protocol (docs/PROTOCOL.md), a stand-in for the bench's own board.
    Controller(controller::ControllerArgs),
    /// Analyse CSV recordings (for example from another rig) against baselines.
    Analyze {
        /// The recording to judge (CSV, see README).
        recording: PathBuf,
        /// A baseline recording of the same excitation; repeat the option for more than one
        /// (`--baseline a.csv --baseline b.csv`), before or after the recording. The same file
        /// twice is refused.
        #[arg(long, required = true, action = clap::ArgAction::Append)]
        baseline: Vec<PathBuf>,
        /// Use the default pneumatic bench's force model and kinematics for the wrench
        /// channels (the recording must then hold pressure_1..6).
        #[arg(long)]
        pneumatic_model: bool,
    },
    /// Run the regression catalog of known faults in parallel and print a table with the
    /// detection rate, false-alarm rate and median frequency error; exits 1 on any failure.
    Regress {
        /// Directory of case files [default: the catalog built into the binary, the
        /// `tests/faults` of its build].
        dir: Option<PathBuf>,
        /// Also write JUnit XML to this file.
        #[arg(long)]
        junit: Option<PathBuf>,
        /// Threads (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run each case on at least N seeds: its `seeds` (or its job's seed), then seeds
        /// derived from the job's seed; a case passes only when every seed does.
        #[arg(long, default_value_t = 1)]
        seeds: usize,
    },
    /// A randomized detection study: draw cases from documented distributions (`--print-spec`),
    /// run them in parallel, and report the false-alarm and detection rates with their 95 %
    /// intervals, per stratum, and the POD curves (MIL-HDBK-1823A hit/miss).
    Study(study::StudyArgs),
    /// The fault catalog built into the binary (`tests/faults` of its build): list its cases,
    /// or print one's job, so examples need no checkout.
    Catalog {
        /// What to do.
        #[command(subcommand)]
        what: CatalogCommand,
    },
}

/// `hexbench store ...`.
#[derive(Debug, Subcommand)]
pub enum StoreCommand {
    /// Copy every row of one store into another that holds no runs yet (created and migrated
    /// if need be); prints the rows copied per table.
    Copy {
        /// The source: a SQLite file (path or sqlite://PATH) or postgres://...
        #[arg(long)]
        from: String,
        /// The target: a SQLite file or postgres://... (a PostgreSQL database must exist).
        #[arg(long)]
        to: String,
    },
}

/// `hexbench catalog ...`.
#[derive(Debug, Subcommand)]
pub enum CatalogCommand {
    /// List the built-in cases: name and why each is there.
    List,
    /// Print a built-in case's job spec as JSON (the body's `job` of `POST /api/jobs`, or a
    /// file for `hexbench run`).
    Show {
        /// Case name, e.g. `seed001-config1` (`hexbench catalog list` lists them).
        name: String,
        /// Print the whole case file (`description`, `job`, `expect`) instead of its job.
        #[arg(long)]
        case: bool,
    },
}

/// A failure of a command, with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(String),
    /// Anything else: exit code 1.
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

impl CliError {
    /// The process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Input(_) => 2,
            CliError::Other(_) => 1,
        }
    }
}

/// Writes `text` (and a newline if it has none) to stdout. A reader that stops early (`| head`)
/// ends the output quietly: `println!` would panic on the closed pipe.
pub(crate) fn write_stdout(text: &str) {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|_| if text.ends_with('\n') { Ok(()) } else { out.write_all(b"\n") });
    let _ = out.flush();
}

/// Reads a file as text, as an input error naming the path.
pub(crate) fn read_text(path: &std::path::Path) -> Result<String, CliError> {
    std::fs::read_to_string(path).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))
}

/// Reads and parses a CSV recording, as an input error naming the path and line.
pub(crate) fn read_recording(path: &std::path::Path) -> Result<hexbench_analysis::Recording, CliError> {
    let text = read_text(path)?;
    hexbench_analysis::read_csv(&text).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))
}

/// Runs a parsed command.
pub fn dispatch(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Run { file, out, baseline, report } => run::run(&file, out.as_deref(), baseline.as_deref(), report.as_deref()),
        Command::Analyze { recording, baseline, pneumatic_model } => analyze::analyze(&recording, &baseline, pneumatic_model),
        Command::Regress { dir, junit, jobs, seeds } => regress::regress(dir.as_deref(), junit.as_deref(), jobs, seeds),
        Command::Serve(args) => serve::serve(args),
        Command::Store { what: StoreCommand::Copy { from, to } } => store_copy(&from, &to),
        Command::Catalog { what } => catalog::catalog(what),
        Command::Study(args) => study::study(args),
        Command::Controller(args) => controller::controller(args),
    }
}

/// Logs to stderr, filtered by `HEXBENCH_LOG` (default `info`), coloured only on a terminal
/// (`serve` and `controller`).
fn init_logging() {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("HEXBENCH_LOG").unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
}

fn store_copy(from: &str, to: &str) -> Result<(), CliError> {
    let from_db = crate::store::Db::parse(from).map_err(|e| CliError::Input(format!("--from: {e}")))?;
    let to_db = crate::store::Db::parse(to).map_err(|e| CliError::Input(format!("--to: {e}")))?;
    if from_db == to_db {
        return Err(CliError::Input("--from and --to are the same store".into()));
    }
    if let crate::store::Db::Sqlite(p) = &from_db
        && !p.exists()
    {
        return Err(CliError::Input(format!("--from: {} does not exist", p.display())));
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| CliError::Other(e.into()))?;
    rt.block_on(async {
        let src = crate::store::open(&from_db).await?;
        let dst = crate::store::open(&to_db).await?;
        let copied = crate::store::copy::copy(&src, &dst).await?;
        let mut out = std::io::stdout().lock();
        for (table, n) in copied {
            use std::io::Write as _;
            writeln!(out, "{table}\t{n}")?;
        }
        anyhow::Ok(())
    })
    .map_err(CliError::Other)
}
