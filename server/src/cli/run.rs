//! `hexbench run FILE`: run a job offline and print its verdict.

use std::io::IsTerminal;
use std::path::Path;

use anyhow::Context;
use hexbench_analysis::{Recording, write_csv};
use hexbench_sim::ValidJob;

use super::{CliError, read_recording, read_text};
use crate::jobfile::parse_and_validate;
use crate::pipeline::{self, Baseline, InProcess, Outcome, PipelineError};
use crate::summary::{BaselineInfo, RunSummary, VerdictField};

/// A progress bar on stderr when it is a terminal (nothing at all otherwise): `simulate` up to
/// 95 %, then `analyze`; [`Progress::clear`] removes it before anything is printed.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    fn new() -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(1000);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{msg:>10} [{bar:40}] {percent:>3}% eta {eta}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        Self { bar }
    }

    /// The pipeline's fraction done (it reports up to 0.95 while the run and its twin run, then
    /// 0.95 as the analysis starts).
    fn update(&self, f: f64) -> bool {
        if let Some(b) = &self.bar {
            b.set_message(if f < 0.95 { "simulate" } else { "analyze" });
            b.set_position((f * 1000.0) as u64);
        }
        true
    }

    /// Removes the bar from the terminal.
    fn clear(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Runs the command.
pub fn run(file: &Path, out: Option<&Path>, baseline: Option<&Path>, report: Option<&Path>) -> Result<(), CliError> {
    let text = read_text(file)?;
    let (_doc, job) = parse_and_validate(&text).map_err(|e| CliError::Input(format!("{}: {e}", file.display())))?;
    // A positioning job has no baseline (a given one is not read).
    let given = if pipeline::is_positioning(&job) { None } else { baseline.map(read_recording).transpose()? };
    let source = match given {
        Some(b) => Baseline::Recordings(vec![b]),
        None => Baseline::RigidTwin,
    };
    let progress = Progress::new();
    let detect = hexbench_analysis::DetectConfig::default();
    let o = pipeline::run(&InProcess, &job, source, &detect, &mut |f| progress.update(f));
    progress.clear();
    let o = o.map_err(|e| match (baseline, &e) {
        // A given recording that cannot be compared is bad input.
        (Some(p), PipelineError::Analysis(_)) => CliError::Input(format!("{}: {:#}", p.display(), anyhow::Error::from(e))),
        _ => CliError::Other(e.into()),
    })?;
    if o.positioning.is_some() {
        return print_positioning(&job, &o, out);
    }
    let analysis = o.analysis.as_ref().context("cancelled")?;
    if let Some(dir) = out {
        write_recordings(dir, &o.recording, &o.baselines[0])?;
    }
    if let Some(path) = report {
        let json = serde_json::to_string(analysis).context("serialising the report")?;
        std::fs::write(path, json).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    }
    let mut summary = RunSummary::of(&job, &o);
    summary.baseline = Some(match o.twin_seed {
        Some(seed) => BaselineInfo { kind: "rigid_twin", seed: Some(seed), path: None },
        None => BaselineInfo { kind: "recording", seed: None, path: baseline.map(|p| p.display().to_string()) },
    });
    summary.verdict = VerdictField::Inline(analysis.verdict.clone());
    super::write_stdout(&serde_json::to_string_pretty(&summary).context("serialising the summary")?);
    Ok(())
}

fn write_recordings(dir: &Path, rec: &Recording, base: &Recording) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| CliError::Input(format!("{}: {e}", dir.display())))?;
    for (name, r) in [("recording.csv", rec), ("baseline.csv", base)] {
        let csv = write_csv(r).map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
        let path = dir.join(name);
        std::fs::write(&path, csv).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    }
    Ok(())
}

/// A positioning job (seed 000's test): the report against the set pose instead of a verdict.
fn print_positioning(job: &ValidJob, o: &Outcome, out: Option<&Path>) -> Result<(), CliError> {
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| CliError::Input(format!("{}: {e}", dir.display())))?;
        let csv = write_csv(&o.recording).map_err(|e| CliError::Other(anyhow::anyhow!("{e}")))?;
        let path = dir.join("recording.csv");
        std::fs::write(&path, csv).map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
    }
    // As this summary always was: the job, whether it completed and the report.
    let mut summary = RunSummary::of(job, o);
    summary.job.sample_rate_hz = None;
    summary.job.noise_scale = None;
    summary.stats = None;
    summary.verdict = VerdictField::Omitted {};
    summary.timing = None;
    // Printed through a JSON value, whose keys are sorted, as this summary always was.
    let value = serde_json::to_value(&summary).context("serialising the summary")?;
    super::write_stdout(&serde_json::to_string_pretty(&value).context("serialising the summary")?);
    Ok(())
}
