//! `hexbench study`: a randomized detection study (see `crate::study`).

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use super::CliError;
use crate::study::{self, StudySpec};

/// `hexbench study` options.
#[derive(Debug, clap::Args)]
pub struct StudyArgs {
    /// Number of cases to draw.
    #[arg(long, default_value_t = 1000)]
    pub draws: usize,
    /// Study seed: each draw's parameters and simulation seed come from (seed, draw index).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A JSON document laid over the default distributions (objects merge, anything else
    /// replaces); `--print-spec` prints the default.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Threads (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Write the whole report (rates, strata, POD fits, every draw) as JSON to this file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the POD curves as SVG to this file.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the spec in use (the default with `--spec` laid over it) as JSON and exit.
    #[arg(long)]
    pub print_spec: bool,
}

/// Runs the command: prints the tables to stdout, progress to stderr.
pub fn study(args: StudyArgs) -> Result<(), CliError> {
    let spec = match &args.spec {
        None => StudySpec::default(),
        Some(path) => {
            StudySpec::from_overrides(&super::read_text(path)?).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?
        }
    };
    if args.print_spec {
        let text = serde_json::to_string_pretty(&spec).map_err(|e| CliError::Other(e.into()))?;
        super::write_stdout(&text);
        return Ok(());
    }
    if args.draws == 0 {
        return Err(CliError::Input("--draws: must be at least 1".into()));
    }
    let threads = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(CliError::Input("--jobs: must be at least 1".into()));
    }
    let t0 = Instant::now();
    let finished = AtomicUsize::new(0);
    let n = args.draws;
    // One line per finished draw on a terminal; nothing but errors when stderr is not one.
    let on_terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let progress = |r: &study::DrawResult| {
        let k = finished.fetch_add(1, Ordering::Relaxed) + 1;
        if !on_terminal {
            return;
        }
        let found = r.parts.iter().filter(|p| p.found).count();
        let verdict = match (&r.verdict, &r.error) {
            (Some(v), _) => format!("{v:?}"),
            (None, Some(e)) => format!("failed: {e}"),
            (None, None) => "-".into(),
        };
        let line = format!(
            "study [{k:>w$}/{n}] draw {:>4} {} {} {} {}, noise {:.1}x, {}: {} parts, found {found}, extra {} -> {verdict} ({:.1} s, {:.0} s elapsed)\n",
            r.index,
            r.bench,
            r.sweep_dof,
            r.law,
            r.amplitude,
            r.noise_scale,
            match r.baseline {
                study::BaselineKind::RigidTwin => "twin",
                study::BaselineKind::StoredDrifted => "stored",
            },
            r.parts.len(),
            r.extra_findings,
            r.time_s,
            t0.elapsed().as_secs_f64(),
            w = n.to_string().len()
        );
        let mut err = std::io::stderr().lock();
        let _ = err.write_all(line.as_bytes());
    };
    let detect = hexbench_analysis::DetectConfig::default();
    let report = study::run_study(&spec, args.seed, n, threads, &detect, &progress);
    super::write_stdout(&study::table(&report));
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| CliError::Other(e.into()))?;
        std::fs::write(path, text).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    }
    if let Some(path) = &args.plot {
        std::fs::write(path, study::plot::svg(&report)).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    }
    Ok(())
}
