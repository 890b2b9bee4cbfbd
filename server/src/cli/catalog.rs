//! `hexbench catalog list | show NAME`: the fault catalog built into the binary.

use anyhow::Context;

use super::{CatalogCommand, CliError};
use crate::catalog::Catalog;

/// Runs the command; an unknown case name is bad input (exit code 2).
pub fn catalog(what: CatalogCommand) -> Result<(), CliError> {
    let catalog = Catalog::embedded().map_err(|e| CliError::Other(e.context("the built-in catalog")))?;
    match what {
        CatalogCommand::List => {
            let w = catalog.cases.iter().map(|c| c.name.len()).max().unwrap_or(0);
            for c in &catalog.cases {
                println!("{:<w$}  {}", c.name, c.why);
            }
        }
        CatalogCommand::Show { name, case } => {
            let c = catalog.get(&name).ok_or_else(|| {
                CliError::Input(format!("no built-in case `{name}` (`hexbench catalog list` lists the {})", catalog.cases.len()))
            })?;
            if case {
                print!("{}", c.text);
                if !c.text.ends_with('\n') {
                    println!();
                }
            } else {
                println!("{}", serde_json::to_string_pretty(&c.job).context("serialising the job")?);
            }
        }
    }
    Ok(())
}
