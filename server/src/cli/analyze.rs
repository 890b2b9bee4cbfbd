//! `hexbench analyze RECORDING --baseline RECORDING...`: judge CSV recordings.

use std::path::{Path, PathBuf};

use hexbench_analysis::{BenchModel, DetectConfig, Detector};
use hexbench_sim::pneumatic::{PneumaticBench, PneumaticParams};

use super::{CliError, read_recording};
use crate::bridge::PneumaticModel;

/// Runs the command.
pub fn analyze(recording: &Path, baselines: &[PathBuf], pneumatic_model: bool) -> Result<(), CliError> {
    refuse_repeated(baselines)?;
    let run = read_recording(recording)?;
    let bases = baselines.iter().map(|p| read_recording(p)).collect::<Result<Vec<_>, _>>()?;
    let model = if pneumatic_model {
        let bench = PneumaticBench::new(PneumaticParams::default()).map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
        Some(PneumaticModel::new(bench))
    } else {
        None
    };
    let verdict = Detector::new(DetectConfig::default())
        .detect(&run, &bases, model.as_ref().map(|m| m as &dyn BenchModel))
        .map_err(|e| CliError::Input(format!("{}: {e}", recording.display())))?;
    super::write_stdout(&serde_json::to_string_pretty(&verdict).map_err(|e| CliError::Other(e.into()))?);
    Ok(())
}

/// A baseline file given twice (by the same or another path to it) would weigh that
/// recording twice: refused as bad input.
fn refuse_repeated(baselines: &[PathBuf]) -> Result<(), CliError> {
    let mut seen: Vec<(PathBuf, &Path)> = Vec::with_capacity(baselines.len());
    for p in baselines {
        let key = std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
        if let Some((_, first)) = seen.iter().find(|(k, _)| *k == key) {
            let also = if *first == p.as_path() { String::new() } else { format!(" (as {})", first.display()) };
            return Err(CliError::Input(format!("--baseline {}: given twice{also}; each baseline recording counts once", p.display())));
        }
        seen.push((key, p));
    }
    Ok(())
}
