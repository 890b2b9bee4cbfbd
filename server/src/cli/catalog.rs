//! `hexbench catalog list | show NAME`: the fault catalog built into the binary.

use std::io::Write;

use anyhow::Context;

use super::{CatalogCommand, CliError};
use crate::catalog::Catalog;

/// Runs the command; an unknown case name is bad input (exit code 2).
pub fn catalog(what: CatalogCommand) -> Result<(), CliError> {
    let catalog = Catalog::embedded().map_err(|e| CliError::Other(e.context("the built-in catalog")))?;
    match what {
        CatalogCommand::List => {
            // Written, not printed: a reader that stops early (`| head`) ends the output quietly.
            let mut out = std::io::stdout().lock();
            let w = catalog.cases.iter().map(|c| c.name.len()).max().unwrap_or(0);
            for c in &catalog.cases {
                if writeln!(out, "{:<w$}  {}", c.name, c.why).is_err() {
                    break;
                }
            }
            let _ = out.flush();
        }
        CatalogCommand::Show { name, case } => {
            let c = catalog.get(&name).ok_or_else(|| {
                CliError::Input(format!("no built-in case `{name}` (`hexbench catalog list` lists the {})", catalog.cases.len()))
            })?;
            let text = if case { c.text.clone() } else { serde_json::to_string_pretty(&c.job).context("serialising the job")? };
            super::write_stdout(&text);
        }
    }
    Ok(())
}
