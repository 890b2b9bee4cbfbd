//! `hexbench regress [DIR]`: run the catalog of known faults (the one built into the binary,
//! or the case files of DIR), printing each case's line as it finishes.

use std::io::Write;
use std::path::Path;

use super::CliError;
use crate::catalog::{CaseText, Catalog};
use crate::regress::{RunOptions, junit as junit_xml, name_width, run_case_texts, table_header, table_line, table_rates};

/// The cases of `dir`, or the built-in catalog without one.
fn cases(dir: Option<&Path>) -> Result<Vec<CaseText>, CliError> {
    let catalog = match dir {
        Some(d) => Catalog::from_dir(d).map_err(|e| CliError::Input(format!("{e:#}")))?,
        None => Catalog::embedded().map_err(|e| CliError::Other(e.context("the built-in catalog")))?,
    };
    if catalog.cases.is_empty() {
        return Err(CliError::Input(match dir {
            Some(d) => format!("{}: no case files (*.json)", d.display()),
            None => "this build has no built-in catalog (tests/faults was missing); name a folder".into(),
        }));
    }
    Ok(catalog.cases.iter().map(Catalog::text_of).collect())
}

/// Runs the command: exit 0 when every case passes, 1 otherwise, 2 for a bad directory.
/// Each case's line is printed (and flushed) as the case finishes, in the order they finish;
/// the rates follow once all have.
pub fn regress(dir: Option<&Path>, junit: Option<&Path>, jobs: Option<usize>, seeds: usize) -> Result<(), CliError> {
    let cases = cases(dir)?;
    let threads = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(CliError::Input("--jobs: must be at least 1".into()));
    }
    if seeds == 0 {
        return Err(CliError::Input("--seeds: must be at least 1".into()));
    }
    let w = name_width(cases.iter().map(|c| c.name.as_str()));
    // One write per line under stdout's lock: lines from the worker threads never interleave.
    let print = |text: &str| {
        let mut out = std::io::stdout().lock();
        let _ = out.write_all(text.as_bytes());
        let _ = out.flush();
    };
    print(&table_header(w));
    let detect = hexbench_analysis::DetectConfig::default();
    let results = run_case_texts(
        &cases,
        threads,
        RunOptions { detect: &detect, confirm: &hexbench_analysis::ConfirmConfig::default(), cancel: None, seeds },
        &|_, r| print(&table_line(r, w)),
    );
    print(&table_rates(&results));
    if let Some(path) = junit {
        std::fs::write(path, junit_xml(&results)).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    }
    let failed = results.iter().filter(|r| !r.pass).count();
    if failed > 0 {
        return Err(CliError::Other(anyhow::anyhow!("{failed} of {} cases failed", results.len())));
    }
    Ok(())
}
