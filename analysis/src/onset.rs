//! Onset of a part that works loose mid-test, as a change point of the driven-wrench residual.
//!
//! Once a part is found (`fn`, `zeta` and the apparent-mass coefficient `c0` of the driven
//! wrench from the resonance fit), the time-invariant model predicts the residual of the driven
//! wrench over the *whole* swept-sine record, not only near `fn`: the part adds the apparent mass
//! `Delta M(f) = c0 D(f)` ([`crate::resonance_shape`]) at the instantaneous sweep frequency `f`,
//! e.g. `+1 kg` at 9 Hz for 0.5 kg at 11 Hz. A part held rigid until `t0` produces that residual
//! only after `t0`.
//!
//! Per block `b` (a tracking-filter sample, blocks independent), with the run's driven pose
//! amplitude `Z_b` and the baseline's dynamic stiffness `S_b = W_base / Z_base` at the sweep
//! frequency, the measured force residual is `e_b = W_run,b - S_b Z_b` (N) and the prediction of
//! the loose-from-start model is `p_b = -w_b^2 c0 D(f_b) Z_b`. With complex Gaussian noise of
//! variance `v_b` per block, the log-likelihood ratio of "loose from `t0`" against "loose from
//! the start" is
//!
//! ```text
//! LLR(t0) = sum_{b : t_b < t0} (|e_b - p_b|^2 - |e_b|^2) / v_b
//! ```
//!
//! maximised over the block boundaries `t0` (`LLR = 0` at the record start). Under "loose from
//! the start" the partial sums are a random walk with drift `-|p_b|^2 / v_b` and variance
//! `2 |p_b|^2 / v_b` per step, so `P(max LLR > lambda) ~ exp(-lambda)`: a threshold `lambda`
//! is a false-onset probability of about `exp(-lambda)` (see [`ChangePointConfig::min_llr`]).
//! `v_b = s^2 + rho^2 (|p_b|^2 + sum_k |p_k,b|^2)`: the noise `s^2` from the blocks' second
//! differences (robust, free of the smooth sweep response) plus a model floor `rho` for the
//! fit's error, on this part's prediction and on those of the other parts found in the run
//! (whose predictions are subtracted, held loose from the start). The search stops where the
//! sweep reaches `fn` (the fit saw the part there), and an onset also needs the part present
//! after it: `sum_{t_b >= t0} (|e_b|^2 - |e_b - p_b|^2) / v_b >= lambda` ("loose from `t0`"
//! against "never loose").
//!
//! A run and its baseline also differ in ways that are not a part: a payload 2 % heavier than
//! the baseline's, a bench a little stiffer or better damped on another day. Each adds a
//! residual `a_j q_b,j` with a known shape (`q = -w^2 Z` for a rigid mass, `Z` for a stiffness,
//! `i w Z` for a viscous damping, [`Nuisance`]) and an unknown real size `a_j`, on every block,
//! rigid part or loose. Left in `e_b`, a heavier baseline cancels the part's growing residual on
//! the blocks far below `fn` and reads as a part that came loose mid-sweep. The sizes are
//! therefore fitted by weighted least squares under each hypothesis (profiled out): with
//! `R(H) = min_a sum_b |e_b - m_b,H p_b - sum_j a_j q_b,j|^2 / v_b` (`m_b,H` = 1 where `H`
//! holds the part loose), `LLR(t0) = R(start) - R(t0)` and the presence ratio is
//! `R(never) - R(t0)`; without nuisance terms these are the sums above. The part's shape
//! (`-w^2 c0 r^2 / (1 - r^2 + 2 i zeta r)`, growing as `w^6` far below `fn` and resonant at it)
//! is not one of the nuisance shapes, so the fit keeps most of the power to see a real onset
//! ([`ChangePointConfig::nuisance`] gives what it costs).
//!
//! The ratios assume that one of the hypotheses explains the residual down to its noise. When
//! none does (a baseline from another day with the bench's damping changed, a sweep axis where
//! the quasi-static model is poor) the residual left by the best-fitting hypothesis is many
//! times its noise, and the ratios between hypotheses, all of them wrong, are inflated by the
//! same factor. They are therefore divided by the dispersion `phi = max(1, R_min / (n - K))`
//! (`R_min` the least residual sum over the boundaries, `n` blocks, `K` nuisance sizes): a
//! quasi-likelihood, as for over-dispersed counts.

use crate::error::{AnalysisError, Result};
use crate::resonance::resonance_shape;
use crate::tracking::{reference_phasor, track_at};
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::{LN_2, PI};

/// Settings of the change-point onset detector (all with documented defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ChangePointConfig {
    /// Length of one tracking-filter block in s (default 1.0): the triangular kernel spans
    /// the block, consecutive blocks do not overlap (independent noise).
    pub block_s: f64,
    /// Log-likelihood ratio (natural log) of "loose from `t0`" over "loose from the start" (and
    /// of "loose from `t0`" over "never loose") above which an onset is reported (default 20: a
    /// false onset on a part loose from the start has a probability of about `exp(-20) = 2e-9`
    /// under the Gaussian model, leaving margin for correlated model errors; on the catalog's
    /// parts loose from the start, 3 seeds each, the largest ratio with a presence above 20 is
    /// 18.5, noise10x-config1 (2.5 without the mass nuisance fitted), against 60-69 for
    /// onset-45s (146-178 without)). A free-decay onset ([`crate::DetectConfig::onset_power_ratio`])
    /// is dropped when the log-likelihood ratio at its time is below `-min_llr` (the residual
    /// before it shows the part already loose).
    pub min_llr: f64,
    /// Relative model error floor `rho` of the predicted residual (default 0.25): the fit's
    /// `c0`, `fn` and `zeta` and the quasi-static reading of a sweep are good to a few tens of
    /// percent, so one block never counts for more than `1 / rho^2 = 16`.
    pub model_floor_rel: f64,
    /// Run-versus-baseline differences that are not a part, fitted under every hypothesis
    /// (module docs; default: a rigid mass difference). The fit costs power: on a randomized
    /// study of 200 loose-part draws (seed 7, half the parts working loose mid-run), with the
    /// dispersion, the mass term takes false onsets on parts loose from the start from 6 of 69
    /// to 3 of 69 and observable onsets found from 5 of 26 to 2 of 26; mass, stiffness and
    /// damping together give 8 of 69 and 2 of 26. Without it a baseline 2 % heavier than the
    /// run reads as an onset (nuisance-loose-payload-plus2pct, log-likelihood ratio 127-149).
    pub nuisance: Nuisance,
    /// Divide the log-likelihood ratios by the dispersion `max(1, R_min / (n_blocks - n_nuisance))`
    /// of the best-fitting hypothesis (a quasi-likelihood: when no hypothesis explains the
    /// residual to its noise, the ratios between them are worth less; default on). On the
    /// study above, without any nuisance term, it takes false onsets from 9 of 69 to 6 of 69
    /// and keeps the 5 of 26 observable onsets found.
    pub dispersion: bool,
}

impl Default for ChangePointConfig {
    fn default() -> Self {
        Self { block_s: 1.0, min_llr: 20.0, model_floor_rel: 0.25, nuisance: Nuisance::default(), dispersion: true }
    }
}

/// Which run-versus-baseline differences the change-point model fits as nuisances (module docs):
/// each is a residual of known shape and unknown real size on every block.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Nuisance {
    /// A rigid mass difference `Delta M` (payload not weighed the same; residual `-w^2 Delta M Z`,
    /// default on).
    pub mass: bool,
    /// A stiffness difference `Delta K` (residual `Delta K Z`, default off).
    pub stiffness: bool,
    /// A viscous damping difference `Delta C` (residual `i w Delta C Z`, default off).
    pub damping: bool,
}

impl Default for Nuisance {
    fn default() -> Self {
        Self { mass: true, stiffness: false, damping: false }
    }
}

impl Nuisance {
    /// The nuisance shapes at angular frequency `w` (rad/s) for the run's driven pose `z`.
    fn shapes(&self, w: f64, z: Complex64) -> Vec<Complex64> {
        let mut q = Vec::with_capacity(3);
        if self.mass {
            q.push(-w * w * z);
        }
        if self.stiffness {
            q.push(z);
        }
        if self.damping {
            q.push(Complex64::new(0.0, w) * z);
        }
        q
    }
}

/// Measured and predicted residual per block.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResidualBlocks {
    /// Block centre times in s, increasing.
    pub time_s: Vec<f64>,
    /// Measured residual `e_b`.
    pub measured: Vec<Complex64>,
    /// Predicted residual `p_b` of the loose-from-start model.
    pub predicted: Vec<Complex64>,
    /// Noise variance `v_b = E|noise|^2` per block.
    pub variance: Vec<f64>,
    /// Nuisance shapes `q_b,j` per block (module docs; empty, or one vector of the same length
    /// per block).
    pub nuisance: Vec<Vec<Complex64>>,
    /// Whether the log-likelihood ratios are divided by the dispersion
    /// ([`ChangePointConfig::dispersion`]).
    pub dispersion_scaled: bool,
    /// First block at which the sweep reaches the part's frequency (within its half-power
    /// band, or crossing it), if it does. The resonance fit saw the part there, so it was
    /// loose by then: change points are searched up to this block only.
    pub crossing: Option<usize>,
}

/// The best change point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChangePoint {
    /// Estimated onset time in s (a block boundary).
    pub onset_s: f64,
    /// Maximum log-likelihood ratio (>= 0) over "loose from the start".
    pub llr: f64,
    /// Log-likelihood ratio of "loose from the onset" over "never loose".
    pub presence_llr: f64,
    /// Number of blocks before the onset.
    pub blocks_before: usize,
}

impl ResidualBlocks {
    /// `LLR(t0)` (module docs): the blocks with `t_b < t0` counted as rigid.
    pub fn llr_at(&self, t0_s: f64) -> f64 {
        let k = self.time_s.iter().take_while(|&&t| t < t0_s).count();
        let scan = self.scan();
        scan.llr[k] / scan.dispersion
    }

    fn term(&self, b: usize) -> f64 {
        ((self.measured[b] - self.predicted[b]).norm_sqr() - self.measured[b].norm_sqr()) / self.variance[b]
    }

    /// The change point maximising `LLR` over the block boundaries up to [`Self::crossing`];
    /// `None` without blocks, or when the best boundary is after the last block (no sign of
    /// the part anywhere on the sweep line: no onset can be read from it).
    pub fn change_point(&self) -> Option<ChangePoint> {
        let nb = self.time_s.len();
        if nb == 0 {
            return None;
        }
        let scan = self.scan();
        let (mut best, mut k_best) = (0.0, 0usize);
        for k in 1..=self.crossing.unwrap_or(nb).min(nb) {
            if scan.llr[k] > best {
                best = scan.llr[k];
                k_best = k;
            }
        }
        if k_best == nb {
            return None;
        }
        let onset_s = if k_best == 0 { self.time_s[0] } else { 0.5 * (self.time_s[k_best - 1] + self.time_s[k_best]) };
        let presence_llr = (best - scan.llr[nb]) / scan.dispersion;
        Some(ChangePoint { onset_s, llr: best / scan.dispersion, presence_llr, blocks_before: k_best })
    }

    /// `LLR(k)` for every boundary `k = 0..=nb` (blocks `0..k` rigid; module docs), with the
    /// nuisance sizes fitted, and the dispersion it is divided by.
    fn scan(&self) -> Scan {
        let nb = self.time_s.len();
        let profile = Profile::new(self);
        let g0 = profile.gain(0);
        let mut llr = Vec::with_capacity(nb + 1);
        llr.push(0.0);
        let mut acc = 0.0;
        for b in 0..nb {
            acc += self.term(b);
            llr.push(acc + profile.gain(b + 1) - g0);
        }
        let dispersion = if self.dispersion_scaled && nb > 0 {
            // R(start) = sum |e - p|^2 / v - gain(0); the best-fitting boundary's R is lower by
            // its LLR. A right model leaves R about 1 per block (|noise|^2 / v has mean 1).
            let r_start: f64 = (0..nb).map(|b| (self.measured[b] - self.predicted[b]).norm_sqr() / self.variance[b]).sum::<f64>() - g0;
            let r_best = r_start - llr.iter().copied().fold(0.0, f64::max);
            let dof = nb.saturating_sub(profile.terms()).max(1) as f64;
            (r_best / dof).max(1.0)
        } else {
            1.0
        };
        Scan { llr, dispersion }
    }

    /// Noise variance from the second differences of the measured blocks: for white noise of
    /// variance `s^2`, `e_{b+1} - 2 e_b + e_{b-1}` has variance `6 s^2`, and a smooth response
    /// cancels; `|d|^2` is exponential for complex Gaussian noise, so `s^2 = median |d|^2 / (6 ln 2)`.
    fn noise_variance(measured: &[Complex64]) -> f64 {
        let mut d: Vec<f64> = measured.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).norm_sqr()).collect();
        if d.is_empty() {
            return 0.0;
        }
        d.sort_by(f64::total_cmp);
        d[d.len() / 2] / (6.0 * LN_2)
    }
}

/// The nuisance fit of [`ResidualBlocks`] for every boundary `k` (blocks `0..k` rigid, `k..`
/// loose): with the shapes normalised to unit weighted norm, Gram matrix
/// `G_ij = sum_b Re(conj(q_b,i) q_b,j) / v_b` and `s_j(k) = sum_b Re(conj(q_b,j) (e_b - m_b p_b)) / v_b`,
/// the fit lowers the residual sum by `gain(k) = s(k)^T G^+ s(k)`, so `R(k) = raw(k) - gain(k)`.
/// `s(k) = s(0) + sum_{b < k} Re(conj(q_b) p_b) / v_b`.
struct Profile {
    /// `s(k)` for `k = 0..=nb`, one vector per boundary (empty without nuisance terms).
    s: Vec<nalgebra::DVector<f64>>,
    /// Pseudo-inverse of the Gram matrix.
    g_pinv: nalgebra::DMatrix<f64>,
}

impl Profile {
    fn new(r: &ResidualBlocks) -> Self {
        let nb = r.time_s.len();
        let kq = r.nuisance.first().map_or(0, Vec::len);
        let empty = Self { s: Vec::new(), g_pinv: nalgebra::DMatrix::zeros(0, 0) };
        if kq == 0 || r.nuisance.len() != nb {
            return empty;
        }
        let mut g = nalgebra::DMatrix::<f64>::zeros(kq, kq);
        for (q, v) in r.nuisance.iter().zip(&r.variance) {
            for i in 0..kq {
                for j in 0..kq {
                    g[(i, j)] += (q[i].conj() * q[j]).re / v;
                }
            }
        }
        // Unit weighted norm per shape: their scales differ by w^2 (about 1e4 at 18 Hz).
        let scale: Vec<f64> = (0..kq).map(|i| if g[(i, i)] > 0.0 { 1.0 / g[(i, i)].sqrt() } else { 0.0 }).collect();
        for i in 0..kq {
            for j in 0..kq {
                g[(i, j)] *= scale[i] * scale[j];
            }
        }
        let Ok(g_pinv) = g.pseudo_inverse(1e-9) else {
            return empty;
        };
        let dot =
            |b: usize, x: Complex64| nalgebra::DVector::from_fn(kq, |j, _| (r.nuisance[b][j].conj() * x).re * scale[j] / r.variance[b]);
        let mut s0 = nalgebra::DVector::zeros(kq);
        for b in 0..nb {
            s0 += dot(b, r.measured[b] - r.predicted[b]);
        }
        let mut s = Vec::with_capacity(nb + 1);
        s.push(s0);
        for b in 0..nb {
            let next = &s[b] + dot(b, r.predicted[b]);
            s.push(next);
        }
        Self { s, g_pinv }
    }

    /// Number of nuisance sizes fitted.
    fn terms(&self) -> usize {
        self.g_pinv.nrows()
    }

    /// Reduction of the residual sum by the nuisance fit at boundary `k` (0 without terms).
    fn gain(&self, k: usize) -> f64 {
        self.s.get(k).map_or(0.0, |s| (s.transpose() * &self.g_pinv * s)[(0, 0)])
    }
}

/// `LLR(k)` of every boundary and the dispersion ([`ResidualBlocks::scan`]).
struct Scan {
    llr: Vec<f64>,
    dispersion: f64,
}

/// The series a change point is read from, all at one sample rate and of one length.
#[derive(Debug, Clone, Copy)]
pub struct OnsetSignals<'a> {
    /// Sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Driven wrench DOF of the run (N, or N m).
    pub wrench_run: &'a [f64],
    /// Driven wrench DOF of the (mean) baseline.
    pub wrench_base: &'a [f64],
    /// Driven pose DOF of the run (m, or rad).
    pub pose_run: &'a [f64],
    /// Driven pose DOF of the (mean) baseline.
    pub pose_base: &'a [f64],
    /// Unwrapped reference phase in rad ([`crate::Instantaneous::phase_rad`]).
    pub phase_rad: &'a [f64],
    /// The phasor `exp(-i phase)` if known ([`crate::Instantaneous::phasor`]); else it is
    /// computed from `phase_rad`.
    pub phasor: Option<&'a [Complex64]>,
    /// Instantaneous reference frequency in Hz.
    pub freq_hz: &'a [f64],
    /// Whether each sample is inside the sweep (e.g. reference envelope above a threshold).
    pub in_sweep: &'a [bool],
}

/// A found part as the time-invariant model sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartSignature {
    /// Natural frequency in Hz.
    pub fn_hz: f64,
    /// Damping ratio.
    pub zeta: f64,
    /// Apparent-mass coefficient of the driven wrench (kg, or kg m^2): `Delta M = c0 D(f)`.
    pub c0: Complex64,
}

impl PartSignature {
    fn apparent_mass(&self, f_hz: f64) -> Complex64 {
        self.c0 * resonance_shape(f_hz, self.fn_hz, self.zeta)
    }
}

/// The tracked driven-DOF signals at the centres of the change-point blocks: computed once per
/// analysis, they serve every part's [`OnsetTracks::residual_blocks`].
#[derive(Debug, Clone, Default)]
pub struct OnsetTracks {
    time_s: Vec<f64>,
    freq_hz: Vec<f64>,
    /// Run wrench, baseline wrench, run pose and baseline pose tracking amplitudes.
    wr: Vec<Complex64>,
    wb: Vec<Complex64>,
    zr: Vec<Complex64>,
    zb: Vec<Complex64>,
}

impl OnsetTracks {
    /// Tracks the four series of `s` (fundamental, one block per `block_s`) and keeps the
    /// blocks that lie wholly inside the sweep.
    pub fn new(s: &OnsetSignals<'_>, cfg: &ChangePointConfig) -> Result<Self> {
        let n = s.wrench_run.len();
        for len in [s.wrench_base.len(), s.pose_run.len(), s.pose_base.len(), s.phase_rad.len(), s.freq_hz.len(), s.in_sweep.len()] {
            if len != n {
                return Err(AnalysisError::SliceLengthMismatch { left: len, right: n });
            }
        }
        if !(cfg.block_s > 0.0 && cfg.model_floor_rel >= 0.0) {
            return Err(AnalysisError::InvalidParameter {
                name: "onset_change",
                reason: "block_s must be > 0, model_floor_rel >= 0".into(),
            });
        }
        let half = ((0.5 * cfg.block_s * s.sample_rate_hz).round() as usize).max(1);
        let mut out = Self::default();
        if n < 4 * half {
            return Ok(out);
        }
        // Kernel support 2 half - 1: centres 2 half apart do not share samples.
        let centres: Vec<usize> =
            (half..=n - half).step_by(2 * half).filter(|&i| s.in_sweep[i - half + 1..i + half].iter().all(|&v| v)).collect();
        let own;
        let phasor = match s.phasor {
            Some(p) if p.len() == n => p,
            Some(p) => return Err(AnalysisError::SliceLengthMismatch { left: p.len(), right: n }),
            None => {
                own = reference_phasor(s.phase_rad, 1);
                &own
            }
        };
        let track = |x: &[f64]| track_at(x, phasor, half, centres.iter().copied());
        let (wr, wb, zr, zb) = (track(s.wrench_run)?, track(s.wrench_base)?, track(s.pose_run)?, track(s.pose_base)?);
        for (k, &i) in centres.iter().enumerate() {
            if zb[k].norm() > 0.0 {
                out.time_s.push(i as f64 / s.sample_rate_hz);
                out.freq_hz.push(s.freq_hz[i]);
                out.wr.push(wr[k]);
                out.wb.push(wb[k]);
                out.zr.push(zr[k]);
                out.zb.push(zb[k]);
            }
        }
        Ok(out)
    }

    /// The residual blocks (module docs) for `part`, using blocks whose frequency lies within
    /// `band_hz`. The `others` (the other parts found in the same run) are held loose from the
    /// start: their predicted residual is subtracted from the measured one.
    pub fn residual_blocks(
        &self,
        part: &PartSignature,
        others: &[PartSignature],
        band_hz: [f64; 2],
        cfg: &ChangePointConfig,
    ) -> ResidualBlocks {
        let mut out = ResidualBlocks { dispersion_scaled: cfg.dispersion, ..ResidualBlocks::default() };
        let (mut others_pred, mut freqs) = (Vec::new(), Vec::new());
        for b in 0..self.time_s.len() {
            let f = self.freq_hz[b];
            if f >= band_hz[0] && f <= band_hz[1] {
                let w2 = (2.0 * PI * f).powi(2);
                let stiffness = self.wb[b] / self.zb[b];
                let zr = self.zr[b];
                out.time_s.push(self.time_s[b]);
                let others_r: Vec<Complex64> = others.iter().map(|o| -w2 * o.apparent_mass(f) * zr).collect();
                out.measured.push(self.wr[b] - stiffness * zr - others_r.iter().sum::<Complex64>());
                others_pred.push(others_r.iter().map(|r| r.norm_sqr()).sum::<f64>());
                freqs.push(f);
                out.predicted.push(-w2 * part.apparent_mass(f) * zr);
                out.nuisance.push(cfg.nuisance.shapes(2.0 * PI * f, zr));
            }
        }
        let s2 = ResidualBlocks::noise_variance(&out.measured);
        let tiny = 1e-300;
        // The model floor applies to every predicted term: this part's and the others'.
        out.variance = out
            .predicted
            .iter()
            .zip(&others_pred)
            .map(|(p, o)| (s2 + cfg.model_floor_rel.powi(2) * (p.norm_sqr() + o)).max(tiny))
            .collect();
        let side = |f: f64| (f - part.fn_hz).signum();
        out.crossing = freqs
            .first()
            .and_then(|&f0| freqs.iter().position(|&f| (f - part.fn_hz).abs() <= part.zeta * part.fn_hz || side(f) != side(f0)));
        out
    }
}

/// Builds the residual blocks (module docs) for `part` in one call: [`OnsetTracks::new`] then
/// [`OnsetTracks::residual_blocks`] (an analysis with several parts tracks once instead).
pub fn residual_blocks(
    s: &OnsetSignals<'_>,
    part: &PartSignature,
    others: &[PartSignature],
    band_hz: [f64; 2],
    cfg: &ChangePointConfig,
) -> Result<ResidualBlocks> {
    Ok(OnsetTracks::new(s, cfg)?.residual_blocks(part, others, band_hz, cfg))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Hand-checkable blocks: prediction 1 per block, noise-free measurement 0 before `t0` and
    /// 1 after, variance 0.25. Each rigid block adds `(1 - 0) / 0.25 = 4`, each loose one
    /// `(0 - 1) / 0.25 = -4` (the detector's onset tests use them too).
    pub(crate) fn blocks(t0: f64, loose_value: f64) -> ResidualBlocks {
        let time_s: Vec<f64> = (0..20).map(|b| b as f64 + 0.5).collect();
        let measured = time_s.iter().map(|&t| Complex64::new(if t < t0 { 0.0 } else { loose_value }, 0.0)).collect();
        ResidualBlocks {
            measured,
            predicted: vec![Complex64::new(1.0, 0.0); 20],
            variance: vec![0.25; 20],
            time_s,
            crossing: None,
            nuisance: vec![],
            dispersion_scaled: false,
        }
    }

    #[test]
    fn change_point_at_a_known_onset() {
        let b = blocks(7.0, 1.0);
        let cp = b.change_point().unwrap();
        assert_eq!(cp.blocks_before, 7);
        assert_eq!(cp.onset_s, 7.0);
        assert_eq!(cp.llr, 28.0);
        assert_eq!(cp.presence_llr, 13.0 * 4.0);
        assert_eq!(b.llr_at(7.0), 28.0);
        assert_eq!(b.llr_at(10.0), 28.0 - 12.0);
    }

    #[test]
    fn loose_from_the_start_has_no_positive_llr() {
        let b = blocks(0.0, 1.0);
        let cp = b.change_point().unwrap();
        assert_eq!((cp.blocks_before, cp.llr), (0, 0.0));
        assert_eq!(b.llr_at(5.0), -20.0);
        // No residual anywhere on the sweep line: no onset can be read.
        assert!(blocks(100.0, 1.0).change_point().is_none());
    }

    /// Synthetic recording: a 0..18 Hz sweep over 90 s at 100 Hz; the baseline is a 20 kg mass
    /// (`W = -w^2 20 z`, i.e. `W = 20 z''`), the run adds a 0.5 kg, 11 Hz, 2 % part from
    /// `t0 = 45 s` on in its quasi-static form, plus noise. The change point lands on `t0`, and
    /// with the part loose from the start no onset is reported. `base_extra_kg` makes the
    /// baseline's rigid payload heavier than the run's.
    fn synthetic(t0: f64, seed: u64) -> ResidualBlocks {
        synthetic_with(t0, seed, 0.0, &ChangePointConfig::default())
    }

    fn synthetic_with(t0: f64, seed: u64, base_extra_kg: f64, cfg: &ChangePointConfig) -> ResidualBlocks {
        let fs = 100.0;
        let n = 9000;
        let (fn_hz, zeta, m) = (11.0, 0.02, 0.5);
        let mut rng = seed;
        let mut noise = || {
            // xorshift64*, two uniforms summed (triangular, zero mean).
            let mut u = || {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                (rng >> 11) as f64 / (1u64 << 53) as f64
            };
            u() + u() - 1.0
        };
        let (mut phase, mut freq, mut wr, mut wb, mut z) = (vec![], vec![], vec![], vec![], vec![]);
        for i in 0..n {
            let t = i as f64 / fs;
            let f = 0.2 * t;
            let ph = 2.0 * PI * 0.1 * t * t;
            let w2 = (2.0 * PI * f).powi(2);
            let zc = Complex64::from_polar(1e-3, ph);
            let dm = if t >= t0 { m * resonance_shape(f.max(1e-9), fn_hz, zeta) } else { Complex64::new(0.0, 0.0) };
            phase.push(ph);
            freq.push(f);
            z.push(zc.re);
            wb.push((-w2 * (20.0 + base_extra_kg) * zc).re + 0.05 * noise());
            wr.push((-w2 * (20.0 + dm) * zc).re + 0.05 * noise());
        }
        let in_sweep = vec![true; n];
        let s = OnsetSignals {
            sample_rate_hz: fs,
            wrench_run: &wr,
            wrench_base: &wb,
            pose_run: &z,
            pose_base: &z,
            phase_rad: &phase,
            phasor: None,
            freq_hz: &freq,
            in_sweep: &in_sweep,
        };
        let part = PartSignature { fn_hz, zeta, c0: Complex64::new(m, 0.0) };
        residual_blocks(&s, &part, &[], [1.5, 10.5], cfg).unwrap()
    }

    #[test]
    fn synthetic_sweep_residual_switching_on_at_45_s() {
        let cfg = ChangePointConfig::default();
        for seed in [1, 2, 3] {
            let cp = synthetic(45.0, seed).change_point().unwrap();
            assert!((cp.onset_s - 45.0).abs() <= 1.0, "{cp:?}");
            assert!(cp.llr > cfg.min_llr, "{cp:?}");
            let start = synthetic(0.0, seed).change_point().unwrap();
            assert!(start.llr < cfg.min_llr, "{start:?}");
        }
    }

    /// The baseline payload 0.4 kg heavier than the run's (seed 001's 20 kg, +2 %), the part
    /// loose from the start: left in the residual, the mismatch cancels the part's growing
    /// residual below `fn` and reads as an onset mid-sweep; fitted as a nuisance, it does not,
    /// and a real onset at 45 s is still found on the mismatched baseline.
    #[test]
    fn a_heavier_baseline_is_not_an_onset() {
        let fitted = ChangePointConfig::default();
        assert!(fitted.nuisance.mass);
        let raw = ChangePointConfig { nuisance: Nuisance { mass: false, stiffness: false, damping: false }, dispersion: false, ..fitted };
        for seed in [1, 2, 3] {
            let unfitted = synthetic_with(0.0, seed, 0.4, &raw).change_point().unwrap();
            assert!(unfitted.llr > fitted.min_llr && unfitted.presence_llr > fitted.min_llr, "{unfitted:?}");
            let start = synthetic_with(0.0, seed, 0.4, &fitted).change_point().unwrap();
            assert!(start.llr < fitted.min_llr, "{start:?}");
            let late = synthetic_with(45.0, seed, 0.4, &fitted).change_point().unwrap();
            assert!((late.onset_s - 45.0).abs() <= 1.0 && late.llr > fitted.min_llr, "{late:?}");
            // Every nuisance shape fitted at once: still no onset from the start, still 45 s.
            let all = ChangePointConfig { nuisance: Nuisance { mass: true, stiffness: true, damping: true }, ..fitted };
            assert!(synthetic_with(0.0, seed, 0.4, &all).change_point().unwrap().llr < fitted.min_llr);
            let late = synthetic_with(45.0, seed, 0.4, &all).change_point().unwrap();
            assert!((late.onset_s - 45.0).abs() <= 1.0 && late.llr > fitted.min_llr, "{late:?}");
        }
    }

    /// Hand-checkable profile: blocks as in [`blocks`] with one nuisance shape `q = 1` on every
    /// block, so the nuisance can absorb a constant. Measured 0.5 everywhere, prediction 1:
    /// "never loose" fits `a = 0.5` exactly (R = 0), "loose from the start" fits `a = -0.5` (R = 0)
    /// too, so no boundary is favoured over the start by the constant, and the partial
    /// boundaries fit worse (LLR < 0).
    #[test]
    fn a_constant_nuisance_is_profiled_out() {
        let mut b = blocks(0.0, 0.5);
        b.measured = vec![Complex64::new(0.5, 0.0); 20];
        let raw = b.clone();
        b.nuisance = vec![vec![Complex64::new(1.0, 0.0)]; 20];
        // Without the nuisance every block's term is (0.25 - 0.25) / 0.25 = 0.
        assert_eq!(raw.llr_at(10.0), 0.0);
        // With it: R(start) = R(never) = 0; at k = 10, m = (0 x 10, 1 x 10): e - m p = 0.5, -0.5,
        // best a = 0, R = 20 x 0.25 / 0.25 = 20, so LLR(10) = -20 and presence(10) = -20.
        assert!((b.llr_at(10.0) + 20.0).abs() < 1e-9, "{}", b.llr_at(10.0));
        let cp = b.change_point().unwrap();
        assert_eq!((cp.blocks_before, cp.llr), (0, 0.0));
    }

    /// The search for a change point stops where the sweep reaches the part: inside its
    /// half-power band, or where the sweep steps over it between two blocks (a lightly damped
    /// part's band can fall between blocks). Blocks at 1, 2, ..., 20 Hz.
    #[test]
    fn the_crossing_is_the_first_block_at_or_past_the_part() {
        let n = 20;
        let one = vec![Complex64::new(1.0, 0.0); n];
        let tracks = OnsetTracks {
            time_s: (0..n).map(|b| b as f64).collect(),
            freq_hz: (1..=n).map(|f| f as f64).collect(),
            wr: one.clone(),
            wb: one.clone(),
            zr: one.clone(),
            zb: one,
        };
        let cfg = ChangePointConfig::default();
        let at = |fn_hz: f64, zeta: f64| {
            let part = PartSignature { fn_hz, zeta, c0: Complex64::new(1.0, 0.0) };
            tracks.residual_blocks(&part, &[], [0.0, 100.0], &cfg).crossing
        };
        // 10.5 Hz at 0.5 %: its band (10.45-10.55 Hz) holds no block; 11 Hz (index 10) is past it.
        assert_eq!(at(10.5, 0.005), Some(10));
        // 10.5 Hz at 5 %: 10 Hz (index 9) is inside its band (9.975-11.025 Hz).
        assert_eq!(at(10.5, 0.05), Some(9));
        // Below the first block: the sweep starts past it and never crosses it.
        assert_eq!(at(0.5, 0.005), None);
        // Band limits: only the blocks inside `band_hz` count.
        let part = PartSignature { fn_hz: 10.5, zeta: 0.005, c0: Complex64::new(1.0, 0.0) };
        let r = tracks.residual_blocks(&part, &[], [5.0, 15.0], &cfg);
        assert_eq!((r.time_s.len(), r.crossing), (11, Some(6)));
        // The blocks carry the configuration's dispersion setting and one mass shape each.
        assert!(r.dispersion_scaled && r.nuisance.iter().all(|q| q.len() == 1));
        let raw = ChangePointConfig { dispersion: false, nuisance: Nuisance { mass: false, stiffness: true, damping: true }, ..cfg };
        let r = tracks.residual_blocks(&part, &[], [5.0, 15.0], &raw);
        assert!(!r.dispersion_scaled && r.nuisance.iter().all(|q| q.len() == 2));
        // Shapes at 10 Hz for the unit pose: stiffness 1, damping i w.
        let w = 2.0 * PI * 10.0;
        assert_eq!(r.nuisance[5], vec![Complex64::new(1.0, 0.0), Complex64::new(0.0, w)]);
    }

    /// Dispersion, by hand: the blocks of [`change_point_at_a_known_onset`] (LLR 28 at 7 s,
    /// presence 52) plus an unexplained residual `+-i` on every block, orthogonal to the
    /// prediction, so every term and ratio is unchanged before scaling. The best fit leaves
    /// `|i|^2 / 0.25 = 4` per block where 1 is expected: the ratios are worth a quarter.
    #[test]
    fn unexplained_residual_divides_the_ratios() {
        let mut b = blocks(7.0, 1.0);
        for (k, e) in b.measured.iter_mut().enumerate() {
            *e += Complex64::new(0.0, if k % 2 == 0 { 1.0 } else { -1.0 });
        }
        let raw = b.change_point().unwrap();
        assert_eq!((raw.blocks_before, raw.llr, raw.presence_llr), (7, 28.0, 52.0));
        b.dispersion_scaled = true;
        let cp = b.change_point().unwrap();
        assert_eq!((cp.blocks_before, cp.llr, cp.presence_llr), (7, 7.0, 13.0));
        assert_eq!(b.llr_at(10.0), (28.0 - 12.0) / 4.0);
        // Explained to its noise (the blocks as they were): no scaling.
        let mut clean = blocks(7.0, 1.0);
        clean.dispersion_scaled = true;
        assert_eq!(clean.change_point().unwrap().llr, 28.0);
    }
}
