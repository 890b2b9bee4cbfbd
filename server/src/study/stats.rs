//! The statistics of a detection study: Wilson score intervals for rates, and the hit/miss
//! probability-of-detection (POD) curve of MIL-HDBK-1823A (logistic regression on log size,
//! fitted by maximum likelihood, with the a90 and a90/95 sizes from a Wald confidence bound).

use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use serde::Serialize;

/// One-sided 95 % standard normal quantile (`Phi^-1(0.95)`), the confidence level of a90/95.
pub const Z_ONE_SIDED_95: f64 = 1.644_853_626_951_472_2;

/// Two-sided 95 % standard normal quantile (`Phi^-1(0.975)`), the Wilson intervals' level.
pub const Z_TWO_SIDED_95: f64 = 1.959_963_984_540_054;

/// A proportion with its Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Proportion {
    /// Successes.
    pub k: usize,
    /// Trials.
    pub n: usize,
    /// `k / n` (`None` without trials).
    pub rate: Option<f64>,
    /// Lower end of the two-sided 95 % Wilson interval.
    pub lower95: Option<f64>,
    /// Upper end of the two-sided 95 % Wilson interval.
    pub upper95: Option<f64>,
}

/// The Wilson score interval of `k` successes in `n` trials at normal quantile `z`:
/// `(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)` with `p = k/n`
/// (Wilson 1927). `None` for `n = 0`.
pub fn wilson(k: usize, n: usize, z: f64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = p + z2 / (2.0 * n);
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    let denom = 1.0 + z2 / n;
    Some((((centre - half) / denom).max(0.0), ((centre + half) / denom).min(1.0)))
}

impl Proportion {
    /// `k` of `n`, with its 95 % Wilson interval.
    pub fn new(k: usize, n: usize) -> Self {
        let ci = wilson(k, n, Z_TWO_SIDED_95);
        Self { k, n, rate: (n > 0).then(|| k as f64 / n as f64), lower95: ci.map(|c| c.0), upper95: ci.map(|c| c.1) }
    }
}

/// The `q` quantile (0..=1) of `values` by linear interpolation between order statistics
/// (the "type 7" definition); `None` when empty.
pub fn quantile(values: &[f64], q: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let h = (v.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    Some(v[lo] + (h - lo as f64) * (v[hi] - v[lo]))
}

/// A logistic regression `P(hit) = 1 / (1 + exp(-(b0 + b1 x)))` fitted by maximum likelihood.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogisticFit {
    /// Intercept `b0` and slope `b1`.
    pub beta: Vector2<f64>,
    /// Their asymptotic covariance: the inverse of the Fisher information `X^T W X` at the
    /// estimate.
    pub covariance: Matrix2<f64>,
    /// Newton iterations taken.
    pub iterations: usize,
}

/// Why a logistic fit failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Too few points, or no hit or no miss among them.
    #[error("not estimable: {0}")]
    TooFew(String),
    /// The hits and misses are separated by size: the maximum-likelihood slope is infinite.
    #[error("not estimable: hits and misses separated ({0})")]
    Separated(String),
    /// Newton-Raphson (IRLS) did not converge, or the information matrix was singular.
    #[error("not estimable: {0}")]
    NoConvergence(String),
}

fn sigmoid(t: f64) -> f64 {
    if t >= 0.0 {
        1.0 / (1.0 + (-t).exp())
    } else {
        let e = t.exp();
        e / (1.0 + e)
    }
}

/// Fits `P(hit | x) = sigmoid(b0 + b1 x)` to `(x, hit)` points by maximum likelihood, with
/// Newton-Raphson on the log-likelihood (iteratively reweighted least squares): each step
/// solves `(X^T W X) d = X^T (y - p)` by nalgebra's Cholesky factorisation.
///
/// # Errors
/// Fewer than `min_points` points, no hit or no miss, hits and misses completely separated in
/// `x` (then the likelihood has no maximum), or no convergence in 100 steps.
pub fn fit_logistic(points: &[(f64, bool)], min_points: usize) -> Result<LogisticFit, FitError> {
    let n = points.len();
    let hits = points.iter().filter(|p| p.1).count();
    if n < min_points.max(3) {
        return Err(FitError::TooFew(format!("{n} points, at least {} needed", min_points.max(3))));
    }
    if hits == 0 || hits == n {
        return Err(FitError::TooFew(format!("{hits} hits of {n}: no {}", if hits == 0 { "hit" } else { "miss" })));
    }
    let max_miss = points.iter().filter(|p| !p.1).map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let min_hit = points.iter().filter(|p| p.1).map(|p| p.0).fold(f64::INFINITY, f64::min);
    if max_miss < min_hit {
        return Err(FitError::Separated(format!("every miss below x = {max_miss:.4}, every hit above x = {min_hit:.4}")));
    }
    let x = DMatrix::from_fn(n, 2, |i, j| if j == 0 { 1.0 } else { points[i].0 });
    let y = DVector::from_fn(n, |i, _| if points[i].1 { 1.0 } else { 0.0 });
    // Start from the intercept of the mean rate, slope 0.
    let p0 = hits as f64 / n as f64;
    let mut beta = Vector2::new((p0 / (1.0 - p0)).ln(), 0.0);
    for it in 1..=100 {
        let eta = &x * DVector::from_column_slice(beta.as_slice());
        let p = eta.map(sigmoid);
        let w = p.map(|q| (q * (1.0 - q)).max(1e-12));
        let xtw = DMatrix::from_fn(2, n, |j, i| x[(i, j)] * w[i]);
        let info = &xtw * &x;
        let grad = x.transpose() * (&y - &p);
        let chol = info.clone().cholesky().ok_or_else(|| FitError::NoConvergence("singular information matrix".into()))?;
        let step = chol.solve(&grad);
        beta += Vector2::new(step[0], step[1]);
        if !(beta[0].is_finite() && beta[1].is_finite()) || beta[1].abs() > 1e6 {
            return Err(FitError::Separated("the slope diverges (quasi-complete separation)".into()));
        }
        if step.norm() < 1e-10 * (1.0 + beta.norm()) {
            // The covariance at the converged estimate.
            let eta = &x * DVector::from_column_slice(beta.as_slice());
            let w = eta.map(|t| {
                let q = sigmoid(t);
                q * (1.0 - q)
            });
            let xtw = DMatrix::from_fn(2, n, |j, i| x[(i, j)] * w[i]);
            let info = Matrix2::from_iterator((&xtw * &x).iter().copied());
            let covariance = info.try_inverse().ok_or_else(|| FitError::NoConvergence("singular information matrix".into()))?;
            return Ok(LogisticFit { beta, covariance, iterations: it });
        }
    }
    Err(FitError::NoConvergence("Newton-Raphson did not converge in 100 steps".into()))
}

impl LogisticFit {
    /// The fitted probability at `x`.
    pub fn prob(&self, x: f64) -> f64 {
        sigmoid(self.beta[0] + self.beta[1] * x)
    }

    /// The one-sided lower Wald confidence bound on the probability at `x` (the lower bound on
    /// the linear predictor `b0 + b1 x - z sqrt(var)`, mapped through the logistic function),
    /// as MIL-HDBK-1823A draws it for hit/miss data with the Wald method.
    pub fn prob_lower(&self, x: f64, z: f64) -> f64 {
        let g = Vector2::new(1.0, x);
        let var = (g.transpose() * self.covariance * g)[(0, 0)].max(0.0);
        sigmoid(self.beta[0] + self.beta[1] * x - z * var.sqrt())
    }

    /// `x` where the fitted probability is `p` (`None` for a slope <= 0).
    pub fn x_at(&self, p: f64) -> Option<f64> {
        (self.beta[1] > 0.0).then(|| ((p / (1.0 - p)).ln() - self.beta[0]) / self.beta[1])
    }

    /// `x` where the lower bound [`Self::prob_lower`] reaches `p`: the larger root of
    /// `(b0 + b1 x - L)^2 = z^2 (v00 + 2 v01 x + v11 x^2)`, `L = logit p`, on the side where
    /// `b0 + b1 x > L`. `None` when the bound never reaches `p` (too little data: the slope is
    /// not significant at this level) or the slope is not positive.
    pub fn x_lower_at(&self, p: f64, z: f64) -> Option<f64> {
        let (b0, b1) = (self.beta[0], self.beta[1]);
        if b1 <= 0.0 {
            return None;
        }
        let l = (p / (1.0 - p)).ln();
        let (v00, v01, v11) = (self.covariance[(0, 0)], self.covariance[(0, 1)], self.covariance[(1, 1)]);
        let z2 = z * z;
        let a = b1 * b1 - z2 * v11;
        let b = 2.0 * (b1 * (b0 - l) - z2 * v01);
        let c = (b0 - l) * (b0 - l) - z2 * v00;
        if a <= 0.0 {
            return None;
        }
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        let root = (-b + disc.sqrt()) / (2.0 * a);
        (b0 + b1 * root >= l).then_some(root)
    }
}

/// A POD curve against size (mass) of one group: the fit on `ln(mass)` and its a90, a90/95.
#[derive(Debug, Clone, Serialize)]
pub struct Pod {
    /// Parts in the group.
    pub parts: usize,
    /// Parts found.
    pub hits: usize,
    /// Whether the fit and a90/95 exist.
    pub estimable: bool,
    /// Why not, when not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Intercept and slope of `logit P = b0 + b1 ln(m / 1 kg)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta: Option<[f64; 2]>,
    /// Mass found with probability 0.9 on the fitted curve, in kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a90_kg: Option<f64>,
    /// Mass where the one-sided 95 % lower Wald bound of the curve reaches 0.9, in kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a90_95_kg: Option<f64>,
    /// Detection rate of the parts at or above a90/95, with its Wilson interval.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tpr_above_a90_95: Option<Proportion>,
    /// The points `(mass_kg, hit)`.
    #[serde(skip)]
    pub points: Vec<(f64, bool)>,
    /// The fit.
    #[serde(skip)]
    pub fit: Option<LogisticFit>,
}

/// Points needed before a POD curve is fitted at all.
pub const POD_MIN_POINTS: usize = 8;

/// The POD of `(mass_kg, hit)` points: the fit on the natural log of the mass.
pub fn pod(points: &[(f64, bool)]) -> Pod {
    let hits = points.iter().filter(|p| p.1).count();
    let logs: Vec<(f64, bool)> = points.iter().map(|&(m, h)| (m.ln(), h)).collect();
    let mut out = Pod {
        parts: points.len(),
        hits,
        estimable: false,
        reason: None,
        beta: None,
        a90_kg: None,
        a90_95_kg: None,
        tpr_above_a90_95: None,
        points: points.to_vec(),
        fit: None,
    };
    let max_mass = points.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    match fit_logistic(&logs, POD_MIN_POINTS) {
        Err(e) => out.reason = Some(e.to_string()),
        Ok(fit) => {
            out.beta = Some([fit.beta[0], fit.beta[1]]);
            out.fit = Some(fit);
            // a90 beyond the heaviest part drawn is an extrapolation: not reported.
            out.a90_kg = fit.x_at(0.9).map(f64::exp).filter(|a| *a <= max_mass);
            match fit.x_lower_at(0.9, Z_ONE_SIDED_95).map(f64::exp) {
                None => {
                    out.reason = Some(if fit.beta[1] <= 0.0 {
                        "not estimable: POD does not rise with mass".into()
                    } else {
                        "not estimable: the 95 % lower bound never reaches 0.9 (too few points)".into()
                    })
                }
                Some(a) if a > max_mass => {
                    out.reason = Some(format!(
                        "not estimable: the 95 % lower bound reaches 0.9 only at {a:.3e} kg, above the heaviest part drawn ({max_mass:.3e} kg)"
                    ))
                }
                Some(a) => {
                    out.estimable = true;
                    out.a90_95_kg = Some(a);
                    let above: Vec<&(f64, bool)> = points.iter().filter(|p| p.0 >= a).collect();
                    out.tpr_above_a90_95 = Some(Proportion::new(above.iter().filter(|p| p.1).count(), above.len()));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Wilson 95 % intervals checked against published values: 0 of 10 gives [0, 0.2775],
    /// 5 of 10 gives [0.2366, 0.7634], 1 of 100 gives [0.0018, 0.0545] (Newcombe 1998, table I
    /// lists 0/10 -> 0 to 0.2775 and 81/263 -> 0.2553 to 0.3662).
    #[test]
    fn wilson_known_values() {
        let (lo, hi) = wilson(0, 10, Z_TWO_SIDED_95).unwrap();
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-4, "{lo} {hi}");
        let (lo, hi) = wilson(5, 10, Z_TWO_SIDED_95).unwrap();
        assert!((lo - 0.2366).abs() < 1e-4 && (hi - 0.7634).abs() < 1e-4, "{lo} {hi}");
        let (lo, hi) = wilson(81, 263, Z_TWO_SIDED_95).unwrap();
        assert!((lo - 0.2553).abs() < 1e-4 && (hi - 0.3662).abs() < 1e-4, "{lo} {hi}");
        let (lo, hi) = wilson(1, 100, Z_TWO_SIDED_95).unwrap();
        assert!((lo - 0.0018).abs() < 1e-4 && (hi - 0.0545).abs() < 1e-4, "{lo} {hi}");
        assert!(wilson(0, 0, Z_TWO_SIDED_95).is_none());
        let p = Proportion::new(0, 0);
        assert_eq!((p.rate, p.upper95), (None, None));
    }

    #[test]
    fn quantile_interpolates() {
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), Some(2.5));
        assert_eq!(quantile(&[0.0, 10.0], 0.95), Some(9.5));
        assert_eq!(quantile(&[], 0.5), None);
    }

    /// A hand-checkable fit, the saturated two-level case: 1 of 4 hits at x = 0 and 3 of 4 at
    /// x = 1 give `b0 = ln(1/3)`, `b1 = 2 ln 3` exactly (the fit reproduces each level's
    /// rate), with variances `1/(n p q)` per level: `var b0 = 4/3`, `var b1 = 8/3`.
    #[test]
    fn logistic_two_levels_exact() {
        let pts = [(0.0, true), (0.0, false), (0.0, false), (0.0, false), (1.0, true), (1.0, true), (1.0, true), (1.0, false)];
        let fit = fit_logistic(&pts, 3).unwrap();
        assert!((fit.beta[0] - (1.0f64 / 3.0).ln()).abs() < 1e-9, "{:?}", fit.beta);
        assert!((fit.beta[1] - 2.0 * 3.0f64.ln()).abs() < 1e-9, "{:?}", fit.beta);
        assert!((fit.covariance[(0, 0)] - 4.0 / 3.0).abs() < 1e-9, "{}", fit.covariance);
        assert!((fit.covariance[(1, 1)] - 8.0 / 3.0).abs() < 1e-9, "{}", fit.covariance);
        assert!((fit.prob(1.0) - 0.75).abs() < 1e-9);
        // x90 from the closed form.
        let x90 = fit.x_at(0.9).unwrap();
        assert!((x90 - (9.0f64.ln() - (1.0f64 / 3.0).ln()) / (2.0 * 3.0f64.ln())).abs() < 1e-12);
        // The lower bound at x_lower_at is 0.9.
        if let Some(xl) = fit.x_lower_at(0.9, Z_ONE_SIDED_95) {
            assert!((fit.prob_lower(xl, Z_ONE_SIDED_95) - 0.9).abs() < 1e-9);
        }
    }

    /// Synthetic hit/miss data drawn from a known curve: the fit recovers its parameters
    /// within a few standard errors, and a90/95 lies above a90 which is near the true one.
    #[test]
    fn logistic_recovers_known_parameters() {
        let (b0, b1) = (2.0, 3.0);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let pts: Vec<(f64, bool)> = (0..4000)
            .map(|_| {
                let x: f64 = rng.random_range(-3.0..2.0);
                let hit = rng.random::<f64>() < sigmoid(b0 + b1 * x);
                (x, hit)
            })
            .collect();
        let fit = fit_logistic(&pts, 8).unwrap();
        let se0 = fit.covariance[(0, 0)].sqrt();
        let se1 = fit.covariance[(1, 1)].sqrt();
        assert!((fit.beta[0] - b0).abs() < 4.0 * se0, "{:?} se {se0}", fit.beta);
        assert!((fit.beta[1] - b1).abs() < 4.0 * se1, "{:?} se {se1}", fit.beta);
        assert!(se1 < 0.3, "{se1}");
        let true_x90 = (9.0f64.ln() - b0) / b1;
        let x90 = fit.x_at(0.9).unwrap();
        let x9095 = fit.x_lower_at(0.9, Z_ONE_SIDED_95).unwrap();
        assert!((x90 - true_x90).abs() < 0.1, "{x90} vs {true_x90}");
        assert!(x9095 > x90 && x9095 - x90 < 0.2, "{x9095} {x90}");
        assert!((fit.prob_lower(x9095, Z_ONE_SIDED_95) - 0.9).abs() < 1e-9);
    }

    #[test]
    fn separated_or_thin_data_is_not_estimable() {
        let sep = [(0.0, false), (1.0, false), (2.0, true), (3.0, true), (4.0, true), (5.0, true), (0.5, false), (6.0, true)];
        assert!(matches!(fit_logistic(&sep, 3), Err(FitError::Separated(_))));
        assert!(matches!(fit_logistic(&[(0.0, true), (1.0, true), (2.0, true)], 3), Err(FitError::TooFew(_))));
        assert!(matches!(fit_logistic(&[(0.0, true), (1.0, false)], 3), Err(FitError::TooFew(_))));
        let p = pod(&[(0.1, false), (0.2, false), (1.0, true), (2.0, true)]);
        assert!(!p.estimable && p.a90_95_kg.is_none() && p.reason.as_deref().unwrap().contains("not estimable"), "{p:?}");
    }

    /// Overlapping but thin data: a fit exists, and a90/95 is either above a90 or reported as
    /// not estimable, never below it.
    #[test]
    fn pod_bound_is_conservative() {
        let pts: Vec<(f64, bool)> = [
            (0.02, false),
            (0.03, false),
            (0.05, true),
            (0.04, false),
            (0.1, true),
            (0.08, false),
            (0.2, true),
            (0.5, true),
            (1.0, true),
            (0.06, true),
        ]
        .to_vec();
        let p = pod(&pts);
        if let (Some(a90), Some(a9095)) = (p.a90_kg, p.a90_95_kg) {
            assert!(a9095 > a90, "{p:?}");
        } else {
            assert!(!p.estimable && p.reason.is_some(), "{p:?}");
        }
    }
}
