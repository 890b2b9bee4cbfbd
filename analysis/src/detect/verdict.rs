//! The verdict: pass or loose part, its confidence, and the analysis-wide warnings.

use super::config::DetectConfig;
use super::inputs::Inputs;
use super::report::{Finding, Verdict, VerdictKind};

/// Confidence of an snr against the threshold `thr`: logistic in `(snr - thr) / 2`.
pub(super) fn logistic(snr: f64, thr: f64) -> f64 {
    1.0 / (1.0 + (-(snr - thr) / 2.0).exp())
}

/// The decision from the findings (sorted): a loose part with the largest confidence of its
/// findings, or a pass whose confidence is that the strongest fit (`best_snr`) was noise.
pub(super) fn decide(findings: Vec<Finding>, best_snr: f64, warnings: Vec<String>, cfg: &DetectConfig) -> Verdict {
    if findings.is_empty() {
        Verdict {
            verdict: VerdictKind::Pass,
            confidence: 1.0 - logistic(best_snr.max(-1e3), cfg.min_snr),
            findings,
            unconfirmed: Vec::new(),
            warnings,
        }
    } else {
        Verdict {
            verdict: VerdictKind::LoosePart,
            confidence: findings.iter().map(|f| f.confidence).fold(0.0, f64::max),
            findings,
            unconfirmed: Vec::new(),
            warnings,
        }
    }
}

/// The warnings of the whole analysis: a single baseline, a loss of control (and the band that
/// was analysed, `band_hz`).
pub(super) fn global_warnings(inputs: &Inputs<'_>, band_hz: [f64; 2], cfg: &DetectConfig) -> Vec<String> {
    let mut warnings = Vec::new();
    if inputs.baselines.len() == 1 {
        warnings.push("single baseline: noise estimated from the ratio itself".to_string());
    }
    if let Some(loss) = &inputs.control_loss {
        let [lo, hi] = band_hz;
        warnings.push(format!(
            "the bench lost control at t = {:.2} s in the {} ({} tracking error over {} x the command): analysed up to t = {:.2} s ({lo:.2}..{hi:.2} Hz) only",
            loss.t_s,
            loss.who,
            inputs.reference.driven_pose,
            cfg.control_loss.ratio,
            inputs.run.len() as f64 / inputs.run.sample_rate_hz
        ));
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_is_one_half_at_the_threshold() {
        assert_eq!(logistic(8.0, 8.0), 0.5);
        assert!((logistic(12.0, 8.0) - 1.0 / (1.0 + (-2.0f64).exp())).abs() < 1e-15);
        let cfg = DetectConfig::default();
        let pass = decide(vec![], f64::NEG_INFINITY, vec![], &cfg);
        assert_eq!((pass.verdict, pass.confidence), (VerdictKind::Pass, 1.0 - logistic(-1e3, 8.0)));
    }
}
