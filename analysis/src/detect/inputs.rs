//! What is compared ([`Inputs`]): the run and baselines checked, their reference, and the part
//! of the record in which the bench was in control.

use super::band::max_sweep_freq;
use super::baseline::Baselines;
use super::checks::{Reference, check_compatible_commands, check_unprepared, truncated};
use super::config::DetectConfig;
use crate::error::{AnalysisError, Result};
use crate::recording::Recording;
use crate::wrench::BenchModel;
use std::borrow::Cow;

/// The earliest loss of control among the recordings.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct ControlLoss {
    /// When, in s.
    pub t_s: f64,
    /// In which recording ("run", "baseline 1", ...).
    pub who: String,
}

/// The checked recordings of one analysis, cut before a loss of control.
pub(super) struct Inputs<'a> {
    /// The run (cut when the bench lost control).
    pub run: Cow<'a, Recording>,
    /// The baseline recordings (cut as the run).
    pub baselines: Vec<Cow<'a, Recording>>,
    /// The reference command of the run.
    pub reference: Reference,
    /// The earliest loss of control, if any.
    pub control_loss: Option<ControlLoss>,
    /// The top of the sweep as designed (before any cut) less the band margin, for the low
    /// band limit; only with a loss of control.
    pub design_top_hz: Option<f64>,
    /// The top swept frequency of the (cut) run's reference, in Hz.
    pub top_hz: f64,
}

impl<'a> Inputs<'a> {
    /// Checks `run` against `baselines` (layout, finiteness, excitation), finds its reference
    /// and cuts every recording at the earliest loss of control (minus the guard), so run and
    /// baselines stay comparable: a bench that lost control measures nothing from then on.
    pub(super) fn new(run: &'a Recording, baselines: Baselines<'a>, model: Option<&dyn BenchModel>, cfg: &DetectConfig) -> Result<Self> {
        run.validate_layout()?;
        check_unprepared(run, model)?;
        let raws = baselines.recordings();
        if raws.is_empty() {
            return Err(AnalysisError::NoBaseline);
        }
        let mut cmd_rms = Vec::new();
        for b in &raws {
            if baselines.unchecked() {
                b.validate_layout()?;
                check_unprepared(b, model)?;
            }
            // Command RMS from the same pass (each pass reads the whole record).
            cmd_rms = check_compatible_commands(run, b, cfg.excitation_tolerance)?;
        }
        let reference = Reference::of(run, &cmd_rms)?;
        let control_loss = earliest_control_loss(run, &baselines, &reference, cfg);
        let design_top_hz = match control_loss {
            Some(_) => run
                .command(&reference.command)
                .and_then(|c| max_sweep_freq(&c.samples, run.sample_rate_hz))
                .map(|f| f * (1.0 - cfg.band_margin_rel)),
            None => None,
        };
        let (run, baselines) = match &control_loss {
            Some(loss) => cut_before(loss, run, &raws, cfg)?,
            None => (Cow::Borrowed(run), raws.into_iter().map(Cow::Borrowed).collect()),
        };
        let top_hz = max_sweep_freq(reference.samples(&run)?, run.sample_rate_hz).ok_or(AnalysisError::NoExcitation)?;
        Ok(Self { run, baselines, reference, control_loss, design_top_hz, top_hz })
    }

    /// The recordings were cut before a loss of control.
    pub(super) fn is_cut(&self) -> bool {
        self.control_loss.is_some()
    }
}

/// The earliest loss of control of the driven DOF in the run or a baseline.
fn earliest_control_loss(run: &Recording, baselines: &Baselines<'_>, reference: &Reference, cfg: &DetectConfig) -> Option<ControlLoss> {
    let n = baselines.recordings().len();
    std::iter::once(("run".to_string(), reference.control_loss_in(run, &cfg.control_loss)))
        .chain((0..n).map(|k| (format!("baseline {}", k + 1), baselines.control_loss(k, reference, cfg))))
        .filter_map(|(who, t)| t.map(|t| (t, who)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(t_s, who)| ControlLoss { t_s, who })
}

/// A cut run and its cut baselines.
type Cut<'a> = (Cow<'a, Recording>, Vec<Cow<'a, Recording>>);

/// The first samples of `run` and `baselines` up to the guard before `loss`; an error when
/// nothing of the record is left.
fn cut_before<'a>(loss: &ControlLoss, run: &Recording, baselines: &[&Recording], cfg: &DetectConfig) -> Result<Cut<'a>> {
    let t_end = loss.t_s - cfg.control_loss.guard_s;
    let n_end = (t_end * run.sample_rate_hz).floor();
    if n_end < 1.0 {
        return Err(AnalysisError::InvalidParameter {
            name: "recording",
            reason: format!("the bench lost control at t = {:.2} s: no controlled part of the record to analyse", loss.t_s),
        });
    }
    let n_end = n_end as usize;
    Ok((Cow::Owned(truncated(run, n_end)), baselines.iter().map(|b| Cow::Owned(truncated(b, n_end))).collect()))
}
