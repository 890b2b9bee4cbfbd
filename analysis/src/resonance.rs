//! Resonance model fit by variable projection.
//!
//! Model: a loose part of natural frequency `fn` and damping ratio `zeta` changes a channel's
//! run/baseline FRF as `y(f) = b0 + (c0 + c1 t) D(f)`, with
//! `D(f) = w^2 / (wn^2 - w^2 + 2 i zeta wn w)` ([`resonance_shape`]), `t = (f - fn) / fn`,
//! a per-channel complex background `b0` (gain drift, tails of other resonances; far from `fn`
//! the slope term `c1 t D ~ -c1 t` also acts as a background slope) and a
//! per-channel complex, slowly varying coefficient `c0 + c1 t`. For the apparent-mass
//! difference `c0` is the part's mass in kg (real, positive for a new resonance).
//!
//! `(fn, zeta)` are common to all channels. For fixed `(fn, zeta)` the coefficients are linear
//! least squares (weights `1 / sigma^2` per bin and channel), so only `(fn, zeta)` is searched:
//! a grid (relative `fn` step, log grid in `zeta`) on a reduced model (`b0 + c0 D`), then
//! golden-section refinement of the full model in `ln fn` and `ln zeta` on a fixed window.
//! The fit is local: bins within `fn (1 +- hw)`, `hw = clamp(window_zeta_factor zeta, min, max)`.
//!
//! Statistic: `glrt = 2 (RSS_0 - RSS_1)` in noise units, where `RSS_0` is the background-only
//! model. Under noise only it is chi-square with `dof = 4 n_channels` (two complex parameters
//! per channel), and `snr = (glrt - dof) / sqrt(2 dof)` is its z-score.

use crate::error::{AnalysisError, Result};
use crate::simd::{fused, simd};
use nalgebra::{Cholesky, SMatrix, SVector};
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::ops::Range;

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// Single-DOF resonance shape `D(f) = r^2 / (1 - r^2 + 2 i zeta r)`, `r = f / fn`
/// (0 below, `Q = 1/(2 zeta)` in magnitude at `fn`, -1 far above).
pub fn resonance_shape(freq_hz: f64, fn_hz: f64, zeta: f64) -> Complex64 {
    let r = freq_hz / fn_hz;
    let r2 = r * r;
    Complex64::new(r2, 0.0) / Complex64::new(1.0 - r2, 2.0 * zeta * r)
}

/// One channel's data for the fit, on the common frequency grid.
#[derive(Debug, Clone, Copy)]
pub struct FitChannel<'a> {
    /// Complex deviation curve (e.g. `1 - H_base/H_run`, or the apparent-mass difference in kg).
    pub y: &'a [Complex64],
    /// Weight per bin `1 / sigma^2`, `sigma^2 = E|noise|^2` (0 excludes a bin).
    pub weight: &'a [f64],
}

/// Search settings for [`fit_resonance`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ResonanceFitConfig {
    /// Relative step of the coarse `fn` grid (default 0.01; refinement reaches < 0.01 %).
    pub fn_step_rel: f64,
    /// Smallest damping ratio searched (default 0.005).
    pub zeta_min: f64,
    /// Largest damping ratio searched (default 0.2).
    pub zeta_max: f64,
    /// Number of log-spaced damping values on the coarse grid (default 7).
    pub zeta_steps: usize,
    /// Fit window half width as a multiple of zeta (default 5).
    pub window_zeta_factor: f64,
    /// Minimum relative window half width (default 0.03).
    pub window_min_rel: f64,
    /// Maximum relative window half width (default 0.3).
    pub window_max_rel: f64,
    /// Minimum number of bins in a window (default 8).
    pub min_bins: usize,
    /// Golden-section iterations per parameter and round (default 14, two rounds).
    pub refine_iterations: usize,
}

impl Default for ResonanceFitConfig {
    fn default() -> Self {
        Self {
            fn_step_rel: 0.01,
            zeta_min: 0.005,
            zeta_max: 0.2,
            zeta_steps: 7,
            window_zeta_factor: 5.0,
            window_min_rel: 0.03,
            window_max_rel: 0.3,
            min_bins: 8,
            refine_iterations: 14,
        }
    }
}

impl ResonanceFitConfig {
    /// Relative window half width for a damping ratio.
    pub fn half_width_rel(&self, zeta: f64) -> f64 {
        (self.window_zeta_factor * zeta).clamp(self.window_min_rel, self.window_max_rel)
    }
}

/// Per-channel result of a resonance fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelFit {
    /// Resonance coefficient at `fn`.
    pub c0: Complex64,
    /// Its slope per unit `t = (f - fn)/fn`.
    pub c1: Complex64,
    /// Background level `b0`.
    pub b0: Complex64,
    /// Standard error of `c0` (same unit, from the weighted normal equations).
    pub c0_std_err: f64,
    /// Weighted sum of squares explained by the resonance over the background (noise units).
    pub explained: f64,
}

impl ChannelFit {
    /// Significance `|c0| / std_err(c0)`.
    pub fn significance(&self) -> f64 {
        if self.c0_std_err > 0.0 { self.c0.norm() / self.c0_std_err } else { 0.0 }
    }
}

/// Result of a resonance fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ResonanceFit {
    /// Fitted natural frequency in Hz.
    pub frequency_hz: f64,
    /// Fitted damping ratio.
    pub damping_ratio: f64,
    /// Bin range of the fit window on the grid.
    pub window: Range<usize>,
    /// Per-channel coefficients, in input order.
    pub channels: Vec<ChannelFit>,
    /// GLRT statistic `2 (RSS_0 - RSS_1)` (noise units).
    pub glrt: f64,
    /// Degrees of freedom of `glrt` under noise only.
    pub dof: f64,
    /// z-score `(glrt - dof) / sqrt(2 dof)`.
    pub snr: f64,
    /// Weighted residual sum of squares of the full model in the window (noise units).
    pub residual: f64,
    /// `residual` over its noise-only expectation (about 1 for a good fit and a right noise model).
    pub residual_ratio: f64,
}

impl ResonanceFit {
    /// The fitted resonance term `(c0 + c1 t) D(f)` of channel `c` at `freq_hz`, with `t`
    /// clamped to the window so the slope is not extrapolated.
    pub fn resonance_part(&self, c: usize, freq_hz: f64, grid: &[f64]) -> Complex64 {
        let ch = &self.channels[c];
        let (lo, hi) = (grid[self.window.start], grid[self.window.end.saturating_sub(1).max(self.window.start)]);
        let t = (freq_hz.clamp(lo, hi) - self.frequency_hz) / self.frequency_hz;
        (ch.c0 + ch.c1 * t) * resonance_shape(freq_hz, self.frequency_hz, self.damping_ratio)
    }
}

fn check(freq_hz: &[f64], channels: &[FitChannel]) -> Result<()> {
    if channels.is_empty() {
        return Err(AnalysisError::InvalidParameter { name: "channels", reason: "no channels to fit".into() });
    }
    for c in channels {
        if c.y.len() != freq_hz.len() || c.weight.len() != freq_hz.len() {
            return Err(AnalysisError::SliceLengthMismatch { left: c.y.len().min(c.weight.len()), right: freq_hz.len() });
        }
    }
    if freq_hz.windows(2).any(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater)) || freq_hz.first().is_none_or(|f| *f <= 0.0)
    {
        return Err(AnalysisError::InvalidParameter { name: "freq_hz", reason: "grid must be positive and strictly increasing".into() });
    }
    Ok(())
}

/// Bin range of the window around `fn_hz` with relative half width `hw`.
pub fn window_range(freq_hz: &[f64], fn_hz: f64, hw: f64) -> Range<usize> {
    let a = freq_hz.partition_point(|&f| f < fn_hz * (1.0 - hw));
    let b = freq_hz.partition_point(|&f| f <= fn_hz * (1.0 + hw));
    a..b
}

/// Per-bin shape data of one `(fn, zeta)` over a window: `D`, `|D|^2` and `t = (f - fn)/fn`.
#[derive(Debug, Default)]
struct Shape {
    d_re: Vec<f64>,
    d_im: Vec<f64>,
    d_n2: Vec<f64>,
    t: Vec<f64>,
}

impl Shape {
    #[inline(always)]
    fn fill(&mut self, freq_hz: &[f64], fn_hz: f64, zeta: f64, with_t: bool) {
        let n = freq_hz.len();
        self.d_re.resize(n, 0.0);
        self.d_im.resize(n, 0.0);
        self.d_n2.resize(n, 0.0);
        let inv_fn = 1.0 / fn_hz;
        let tz = 2.0 * zeta;
        for (((&f, dr), di), dn) in freq_hz.iter().zip(&mut self.d_re).zip(&mut self.d_im).zip(&mut self.d_n2) {
            // D = r^2 / (1 - r^2 + 2 i zeta r) = r^2 (a - i b) / (a^2 + b^2).
            let r = f * inv_fn;
            let r2 = r * r;
            let (a, b) = (1.0 - r2, tz * r);
            let s = r2 / (a * a + b * b);
            *dr = s * a;
            *di = -s * b;
            *dn = r2 * s;
        }
        self.t.clear();
        if with_t {
            self.t.extend(freq_hz.iter().map(|&f| (f - fn_hz) / fn_hz));
        }
    }
}

/// A channel's weights (bins with `w <= 0` zeroed) and weighted data `w y`, split into real
/// arrays so the per-bin sums of the normal equations vectorise.
#[derive(Debug, Default, Clone)]
struct Prepared {
    w: Vec<f64>,
    wy_re: Vec<f64>,
    wy_im: Vec<f64>,
}

impl Prepared {
    fn new(ch: &FitChannel) -> Self {
        let w: Vec<f64> = ch.weight.iter().map(|&w| if w <= 0.0 { 0.0 } else { w }).collect();
        let wy_re = w.iter().zip(ch.y).map(|(w, y)| w * y.re).collect();
        let wy_im = w.iter().zip(ch.y).map(|(w, y)| w * y.im).collect();
        Self { w, wy_re, wy_im }
    }
}

/// Number of independent accumulator lanes in the per-bin sums.
const LANES: usize = 2;

/// Sums over a window of the full-model normal equations of one channel (basis `1, D, D t`):
/// `[sum w, sum w D, sum w D t, sum w |D|^2, sum w |D|^2 t, sum w |D|^2 t^2]` (complex entries as
/// re/im pairs) and `[sum w y, sum conj(D) w y, sum conj(D) t w y]`.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    g00: f64,
    g01: Complex64,
    g02: Complex64,
    g11: f64,
    g12: f64,
    g22: f64,
    b0: Complex64,
    b1: Complex64,
    b2: Complex64,
}

#[allow(clippy::needless_range_loop)] // lane-indexed accumulators (vectorise)
#[inline(always)]
fn full_sums(p: &Prepared, s: &Shape, start: usize) -> Sums {
    let n = s.d_re.len();
    let w = &p.w[start..start + n];
    let yr = &p.wy_re[start..start + n];
    let yi = &p.wy_im[start..start + n];
    let (dr, di, dn, t) = (&s.d_re[..n], &s.d_im[..n], &s.d_n2[..n], &s.t[..n]);
    let mut a = [[0.0f64; LANES]; 15];
    let mut k = 0;
    while k + LANES <= n {
        for l in 0..LANES {
            let j = k + l;
            let (w, tj) = (w[j], t[j]);
            let (wdr, wdi, wn) = (w * dr[j], w * di[j], w * dn[j]);
            let (br, bi) = (dr[j] * yr[j] + di[j] * yi[j], dr[j] * yi[j] - di[j] * yr[j]);
            a[0][l] += w;
            a[1][l] += wdr;
            a[2][l] += wdi;
            a[3][l] += wdr * tj;
            a[4][l] += wdi * tj;
            a[5][l] += wn;
            a[6][l] += wn * tj;
            a[7][l] += wn * tj * tj;
            a[8][l] += yr[j];
            a[9][l] += yi[j];
            a[10][l] += br;
            a[11][l] += bi;
            a[12][l] += br * tj;
            a[13][l] += bi * tj;
        }
        k += LANES;
    }
    let mut r = [0.0f64; 14];
    for (ri, ai) in r.iter_mut().zip(&a) {
        *ri = ai.iter().sum();
    }
    for j in k..n {
        let (w, tj) = (w[j], t[j]);
        let (wdr, wdi, wn) = (w * dr[j], w * di[j], w * dn[j]);
        let (br, bi) = (dr[j] * yr[j] + di[j] * yi[j], dr[j] * yi[j] - di[j] * yr[j]);
        r[0] += w;
        r[1] += wdr;
        r[2] += wdi;
        r[3] += wdr * tj;
        r[4] += wdi * tj;
        r[5] += wn;
        r[6] += wn * tj;
        r[7] += wn * tj * tj;
        r[8] += yr[j];
        r[9] += yi[j];
        r[10] += br;
        r[11] += bi;
        r[12] += br * tj;
        r[13] += bi * tj;
    }
    Sums {
        g00: r[0],
        g01: Complex64::new(r[1], r[2]),
        g02: Complex64::new(r[3], r[4]),
        g11: r[5],
        g12: r[6],
        g22: r[7],
        b0: Complex64::new(r[8], r[9]),
        b1: Complex64::new(r[10], r[11]),
        b2: Complex64::new(r[12], r[13]),
    }
}

/// Weighted least squares of the full model from its sums: the coefficients, the explained sum
/// of squares `b^H G^-1 b` and, if asked, `G^-1` (coefficient covariance).
#[allow(clippy::type_complexity)]
fn solve_full(s: &Sums, covariance: bool) -> Option<(SVector<Complex64, 3>, f64, Option<SMatrix<Complex64, 3, 3>>)> {
    let re = |v: f64| Complex64::new(v, 0.0);
    let g =
        SMatrix::<Complex64, 3, 3>::new(re(s.g00), s.g01, s.g02, s.g01.conj(), re(s.g11), re(s.g12), s.g02.conj(), re(s.g12), re(s.g22));
    let b = SVector::<Complex64, 3>::new(s.b0, s.b1, s.b2);
    let chol = Cholesky::new(g)?;
    let beta = chol.solve(&b);
    let explained = b.dotc(&beta).re.max(0.0);
    let cov = covariance.then(|| chol.inverse());
    Some((beta, explained, cov))
}

/// Explained sum of squares of the background-only model (`b0`), `|sum w y|^2 / sum w`.
fn background_explained(s: &Sums) -> Option<f64> {
    (s.g00 > 0.0).then(|| (s.b0.norm_sqr() / s.g00).max(0.0))
}

/// GLRT of the full model at `(fn, zeta)` over `range` (as [`fit_at`]), without coefficients.
#[inline(always)]
fn glrt_at(freq_hz: &[f64], prepared: &[Prepared], fn_hz: f64, zeta: f64, range: Range<usize>, shape: &mut Shape) -> Option<f64> {
    if range.end > freq_hz.len() || range.len() < 5 {
        return None;
    }
    shape.fill(&freq_hz[range.clone()], fn_hz, zeta, true);
    let mut glrt = 0.0;
    for p in prepared {
        let s = full_sums(p, shape, range.start);
        let (_, e1, _) = solve_full(&s, false)?;
        let e0 = background_explained(&s)?;
        glrt += 2.0 * (e1 - e0).max(0.0);
    }
    Some(glrt)
}

/// Full-model fit at fixed `(fn, zeta)` over a bin range; `t` is taken relative to `fn`.
/// Returns `None` if the normal equations are singular (too few or degenerate bins).
pub fn fit_at(freq_hz: &[f64], channels: &[FitChannel], fn_hz: f64, zeta: f64, range: Range<usize>) -> Result<Option<ResonanceFit>> {
    check(freq_hz, channels)?;
    if range.end > freq_hz.len() || range.len() < 5 {
        return Ok(None);
    }
    let mut shape = Shape::default();
    shape.fill(&freq_hz[range.clone()], fn_hz, zeta, true);
    let mut out = Vec::with_capacity(channels.len());
    let (mut glrt, mut rss, mut nbins) = (0.0, 0.0, 0usize);
    for ch in channels {
        let p = Prepared::new(&window_of(ch, range.clone()));
        let s = full_sums(&p, &shape, 0);
        let Some((beta, e1, cov)) = solve_full(&s, true) else {
            return Ok(None);
        };
        let Some(e0) = background_explained(&s) else {
            return Ok(None);
        };
        let cov = cov.unwrap_or_else(SMatrix::zeros);
        let total: f64 = range.clone().map(|j| ch.weight[j].max(0.0) * ch.y[j].norm_sqr()).sum();
        nbins += range.clone().filter(|&j| ch.weight[j] > 0.0).count();
        let explained = (e1 - e0).max(0.0);
        glrt += 2.0 * explained;
        rss += (total - e1).max(0.0);
        out.push(ChannelFit { b0: beta[0], c0: beta[1], c1: beta[2], c0_std_err: cov[(1, 1)].re.max(0.0).sqrt(), explained });
    }
    let dof = 4.0 * channels.len() as f64;
    let expect = (nbins as f64 - dof).max(1.0);
    Ok(Some(ResonanceFit {
        frequency_hz: fn_hz,
        damping_ratio: zeta,
        window: range,
        channels: out,
        glrt,
        dof,
        snr: (glrt - dof) / (2.0 * dof).sqrt(),
        residual: rss,
        residual_ratio: rss / expect,
    }))
}

/// GLRT z-score of a second resonance `(fn2, zeta2)` added to an earlier fit `first` over
/// `range`: the model `b0 + (a0 + a1 t1) D1` against `b0 + (a0 + a1 t1) D1 + (e0 + e1 t2) D2`,
/// every coefficient free per channel. `t1` is clamped to `first`'s window, as in
/// [`ResonanceFit::resonance_part`]: the first term has the shape of what subtracting `first`
/// removed, with its coefficients refitted; `t2 = (f - fn2) / fn2`. Because that subtracted
/// term lies in the span of both models, the result is the same on the data before or after
/// `first` was subtracted. Under "the first
/// resonance explains it" the GLRT is chi-square with `4 n_channels` degrees of freedom, as in
/// [`fit_resonance`]. `None` if the normal equations are singular.
///
/// What it is for: a fit found after a narrow one was subtracted, broad and overlapping it, may
/// be the narrow one's own tails. Its coefficients were fitted on its narrow window only, and
/// at a high noise their extrapolation outside it (the plateau above `fn`, the slope term) can
/// be off by far more than the noise; refitted over the broad window, the narrow shape alone
/// then explains what the broad fit took for a resonance.
pub fn added_resonance_snr(
    freq_hz: &[f64],
    channels: &[FitChannel],
    first: &ResonanceFit,
    second: (f64, f64),
    range: Range<usize>,
) -> Result<Option<f64>> {
    check(freq_hz, channels)?;
    if range.end > freq_hz.len() || range.len() < 10 || first.window.end > freq_hz.len() || first.window.is_empty() {
        return Ok(None);
    }
    let (f1, z1) = (first.frequency_hz, first.damping_ratio);
    let (t_lo, t_hi) = (freq_hz[first.window.start], freq_hz[first.window.end - 1]);
    let (f2, z2) = second;
    let mut glrt = 0.0;
    for ch in channels {
        let mut g = SMatrix::<Complex64, 5, 5>::zeros();
        let mut b = SVector::<Complex64, 5>::zeros();
        for j in range.clone() {
            let w = ch.weight[j];
            if w <= 0.0 {
                continue;
            }
            let f = freq_hz[j];
            let (d1, d2) = (resonance_shape(f, f1, z1), resonance_shape(f, f2, z2));
            let t1 = (f.clamp(t_lo, t_hi) - f1) / f1;
            let phi = [Complex64::new(1.0, 0.0), d1, d1 * t1, d2, d2 * ((f - f2) / f2)];
            for r in 0..5 {
                b[r] += phi[r].conj() * ch.y[j] * w;
                for c in 0..5 {
                    g[(r, c)] += phi[r].conj() * phi[c] * w;
                }
            }
        }
        let explained = |n: usize| -> Option<f64> {
            let gn = g.view((0, 0), (n, n)).clone_owned();
            let bn = b.rows(0, n).clone_owned();
            let beta = Cholesky::new(gn)?.solve(&bn);
            Some(bn.dotc(&beta).re.max(0.0))
        };
        let (Some(e3), Some(e5)) = (explained(3), explained(5)) else {
            return Ok(None);
        };
        glrt += 2.0 * (e5 - e3).max(0.0);
    }
    let dof = 4.0 * channels.len() as f64;
    Ok(Some((glrt - dof) / (2.0 * dof).sqrt()))
}

/// Significance `|c0| / std_err(c0)` of the resonance term alone, in the reduced model
/// `y = b0 + c0 D(f)` at fixed `(fn, zeta)` over `range` (no slope term `c1 t D`).
///
/// Why not [`ChannelFit::significance`]: near `fn` the slope basis is almost a combination of
/// the other two, `t D = -1/2 + i zeta D` (exactly so for `r^2 ~ 1`), so in the full model `c0`
/// trades against `c1` and its standard error grows like `1 / zeta`; a strong, lightly damped
/// resonance can then have a full-model `c0` below 2 sigma while the channel's GLRT is in the
/// hundreds. The reduced model asks the plain question "is this resonance shape in the
/// channel". Returns `None` if the window has fewer than 5 bins or no positive weight.
pub fn shape_significance(freq_hz: &[f64], channel: &FitChannel, fn_hz: f64, zeta: f64, range: Range<usize>) -> Result<Option<f64>> {
    Ok(shape_coefficient(freq_hz, channel, fn_hz, zeta, range)?.map(|(c, se)| c.norm() / se))
}

/// The resonance coefficient `c0` of the reduced model `y = b0 + c0 D(f)` at fixed
/// `(fn, zeta)` over `range` and its standard error (see [`shape_significance`]).
pub fn shape_coefficient(
    freq_hz: &[f64],
    channel: &FitChannel,
    fn_hz: f64,
    zeta: f64,
    range: Range<usize>,
) -> Result<Option<(Complex64, f64)>> {
    check(freq_hz, std::slice::from_ref(channel))?;
    if range.end > freq_hz.len() || range.len() < 5 {
        return Ok(None);
    }
    let mut shape = Shape::default();
    shape.fill(&freq_hz[range.clone()], fn_hz, zeta, true);
    let p = Prepared::new(&window_of(channel, range));
    let s = full_sums(&p, &shape, 0);
    if s.g00 <= 0.0 {
        return Ok(None);
    }
    let schur = s.g11 - s.g01.norm_sqr() / s.g00;
    if schur <= 1e-12 * s.g11 {
        return Ok(None);
    }
    Ok(Some(((s.b1 - s.g01.conj() * s.b0 / s.g00) / schur, 1.0 / schur.sqrt())))
}

/// The part of a channel inside `range`.
fn window_of<'a>(ch: &FitChannel<'a>, range: Range<usize>) -> FitChannel<'a> {
    FitChannel { y: &ch.y[range.clone()], weight: &ch.weight[range] }
}

/// Channels per group of the scan's per-bin sums: one group's sums for all its channels in one
/// pass over the window, the channels side by side (they vectorise across channels).
const GROUP: usize = 4;

/// The scan's channel data by groups of [`GROUP`] channels, bin-major: `(w, w y re, w y im)` of
/// the group's channels at each bin (channels past the last are zero).
type ChannelGroup = Vec<([f64; GROUP], [f64; GROUP], [f64; GROUP])>;

fn channel_groups(prepared: &[Prepared]) -> Vec<ChannelGroup> {
    prepared
        .chunks(GROUP)
        .map(|g| {
            let n = g[0].w.len();
            let mut out = vec![([0.0; GROUP], [0.0; GROUP], [0.0; GROUP]); n];
            for (l, p) in g.iter().enumerate() {
                for (o, ((w, yr), yi)) in out.iter_mut().zip(p.w.iter().zip(&p.wy_re).zip(&p.wy_im)) {
                    (o.0[l], o.1[l], o.2[l]) = (*w, *yr, *yi);
                }
            }
            out
        })
        .collect()
}

/// Fast reduced-model statistic (`b0 + c0 D` against `b0`): sum over channels of the explained
/// weighted sum of squares, using the Schur complement of the 2x2 normal equations.
///
/// `rest[c]` bounds what channels `c..` can still add (see [`fit_resonance`]): once the sum so
/// far plus that bound is below `beat` (checked before each group of channels), the cell cannot
/// win and `None` is returned without computing the remaining groups. A returned sum is always
/// complete (channels in order, same value).
#[allow(clippy::needless_range_loop)] // lane-indexed accumulators (vectorise)
#[inline(always)]
fn scan_stat<const FMA: bool>(
    groups: &[ChannelGroup],
    prefix: &[(Vec<f64>, Vec<Complex64>)],
    range: Range<usize>,
    shape: &Shape,
    rest: &[f64],
    beat: f64,
) -> Option<f64> {
    let n = shape.d_re.len();
    let (dr, di, dn) = (&shape.d_re[..n], &shape.d_im[..n], &shape.d_n2[..n]);
    let mut total = 0.0;
    for (gi, g) in groups.iter().enumerate() {
        let first = gi * GROUP;
        if total + rest[first] < beat {
            return None;
        }
        let mut a = [[0.0f64; GROUP]; 5];
        for ((&(w, yr, yi), &dr), (&di, &dn)) in g[range.start..range.start + n].iter().zip(dr).zip(di.iter().zip(dn)) {
            for l in 0..GROUP {
                a[0][l] += w[l] * dr;
                a[1][l] += w[l] * di;
                a[2][l] += w[l] * dn;
                // Each sum's chain stays one addition per bin (a fused multiply-add on it
                // would lengthen the loop-carried latency): only the pairs are fused.
                if FMA {
                    a[3][l] += dr.mul_add(yr[l], di * yi[l]);
                    a[4][l] += dr.mul_add(yi[l], -(di * yr[l]));
                } else {
                    a[3][l] += dr * yr[l] + di * yi[l];
                    a[4][l] += dr * yi[l] - di * yr[l];
                }
            }
        }
        for l in 0..GROUP.min(prefix.len() - first) {
            let (pw, pwy) = &prefix[first + l];
            let g00 = pw[range.end] - pw[range.start];
            if g00 <= 0.0 {
                continue;
            }
            let b0 = pwy[range.end] - pwy[range.start];
            let (g01, g11, b1) = (Complex64::new(a[0][l], a[1][l]), a[2][l], Complex64::new(a[3][l], a[4][l]));
            let schur = g11 - g01.norm_sqr() / g00;
            if schur > 1e-12 * g11 {
                total += (b1 - g01.conj() * b0 / g00).norm_sqr() / schur;
            }
        }
    }
    Some(total)
}

/// Searches `(fn, zeta)` with `fn` in `[fn_min_hz, fn_max_hz]` for the resonance that best
/// explains all channels jointly, then refines it. Returns `None` if no window has enough bins.
pub fn fit_resonance(
    freq_hz: &[f64],
    channels: &[FitChannel],
    fn_min_hz: f64,
    fn_max_hz: f64,
    cfg: &ResonanceFitConfig,
) -> Result<Option<ResonanceFit>> {
    check(freq_hz, channels)?;
    if !(fn_min_hz > 0.0 && fn_max_hz > fn_min_hz && cfg.fn_step_rel > 0.0 && cfg.zeta_steps >= 1) {
        return Err(AnalysisError::InvalidParameter {
            name: "fit_resonance",
            reason: format!("bad search range {fn_min_hz}..{fn_max_hz} Hz or grid"),
        });
    }
    let prefix = weighted_prefix_sums(channels);
    let zetas = zeta_grid(cfg);
    let prepared: Vec<Prepared> = channels.iter().map(Prepared::new).collect();
    let groups = channel_groups(&prepared);
    let cells = Cells::new(freq_hz, channels, &prefix, (fn_min_hz, fn_max_hz), &zetas, cfg);
    let mut shape = Shape::default();
    let Some((f0, z0)) = cells.best(freq_hz, &groups, &prefix, &mut shape) else {
        return Ok(None);
    };
    let (fr, zr) = refine(freq_hz, &prepared, (f0, z0), &zetas, cfg, &mut shape);
    let range = window_range(freq_hz, fr, cfg.half_width_rel(zr));
    let range = if range.len() >= cfg.min_bins { range } else { window_range(freq_hz, f0, cfg.half_width_rel(z0)) };
    fit_at(freq_hz, channels, fr, zr, range)
}

/// Per channel, the prefix sums of the weights `w` and of `w y` (weights below 0 as 0), one
/// more than the bins, starting at 0.
fn weighted_prefix_sums(channels: &[FitChannel]) -> Vec<(Vec<f64>, Vec<Complex64>)> {
    channels
        .iter()
        .map(|ch| {
            let mut pw = vec![0.0];
            let mut pwy = vec![ZERO];
            for (w, y) in ch.weight.iter().zip(ch.y) {
                let w = w.max(0.0);
                pw.push(pw[pw.len() - 1] + w);
                pwy.push(pwy[pwy.len() - 1] + y * w);
            }
            (pw, pwy)
        })
        .collect()
}

/// The coarse grid's damping ratios: `zeta_steps` log-spaced from `zeta_min` to `zeta_max`.
fn zeta_grid(cfg: &ResonanceFitConfig) -> Vec<f64> {
    (0..cfg.zeta_steps)
        .map(|i| {
            if cfg.zeta_steps == 1 {
                cfg.zeta_min
            } else {
                let a = i as f64 / (cfg.zeta_steps - 1) as f64;
                cfg.zeta_min * (cfg.zeta_max / cfg.zeta_min).powf(a)
            }
        })
        .collect()
}

/// The coarse grid's cells with their upper bounds.
struct Cells {
    /// `(fn, zeta, window, bound)` per cell, in scan order (fn ascending, then zeta).
    list: Vec<(f64, f64, Range<usize>, f64)>,
    /// Per cell, `rest[c]` for channels `c..` (`n_channels + 1` values), so a visited cell
    /// stops once it cannot reach the best.
    rest: Vec<f64>,
}

impl Cells {
    /// Every cell of the `fn` range `fn_hz` (steps of `fn_step_rel`) by `zetas` whose window
    /// has `min_bins`, with its bounds. The explained sum of squares of a channel is at most
    /// its weighted variance about the weighted mean in the window (Cauchy-Schwarz; from the
    /// prefix sums of `w |y|^2` and `prefix`), so a cell whose total bound is below the best
    /// statistic so far cannot win and is skipped.
    fn new(
        freq_hz: &[f64],
        channels: &[FitChannel],
        prefix: &[(Vec<f64>, Vec<Complex64>)],
        (fn_min_hz, fn_max_hz): (f64, f64),
        zetas: &[f64],
        cfg: &ResonanceFitConfig,
    ) -> Self {
        let prefix_yy: Vec<Vec<f64>> = channels
            .iter()
            .map(|ch| {
                let mut p = Vec::with_capacity(ch.y.len() + 1);
                p.push(0.0);
                for (w, y) in ch.weight.iter().zip(ch.y) {
                    p.push(p[p.len() - 1] + w.max(0.0) * y.norm_sqr());
                }
                p
            })
            .collect();
        let slack = 1e-9 * prefix_yy.iter().map(|p| p[p.len() - 1]).sum::<f64>();
        let nc = channels.len();
        let mut cells = Cells { list: Vec::new(), rest: Vec::new() };
        let channel_bound = |range: &Range<usize>, c: usize| {
            let ((pw, pwy), pyy) = (&prefix[c], &prefix_yy[c]);
            let g00 = pw[range.end] - pw[range.start];
            let yy = pyy[range.end] - pyy[range.start];
            if g00 > 0.0 { (yy - (pwy[range.end] - pwy[range.start]).norm_sqr() / g00).max(0.0) } else { 0.0 }
        };
        let mut bounds = vec![0.0; nc];
        let mut fn_hz = fn_min_hz;
        while fn_hz <= fn_max_hz {
            for &z in zetas {
                let range = window_range(freq_hz, fn_hz, cfg.half_width_rel(z));
                if range.len() < cfg.min_bins {
                    continue;
                }
                for (c, b) in bounds.iter_mut().enumerate() {
                    *b = channel_bound(&range, c);
                }
                let bound: f64 = bounds.iter().sum();
                // Generous margin for rounding of the prefix differences.
                cells.list.push((fn_hz, z, range, bound * (1.0 + 1e-6) + slack));
                let at = cells.rest.len();
                cells.rest.resize(at + nc + 1, slack);
                for c in (0..nc).rev() {
                    cells.rest[at + c] = cells.rest[at + c + 1] + bounds[c] * (1.0 + 1e-6);
                }
            }
            fn_hz *= 1.0 + cfg.fn_step_rel;
        }
        cells
    }

    /// `(fn, zeta)` of the best cell: the first maximum in scan order. Visiting cells by
    /// decreasing bound finds it while skipping every cell whose bound is below the best
    /// statistic already found. Bounds are positive: their bit patterns order as the values
    /// do, so the sort key is the complement of the bits (decreasing bound), then the index.
    fn best(
        &self,
        freq_hz: &[f64],
        groups: &[ChannelGroup],
        prefix: &[(Vec<f64>, Vec<Complex64>)],
        shape: &mut Shape,
    ) -> Option<(f64, f64)> {
        let mut order: Vec<(u64, usize)> = self.list.iter().enumerate().map(|(i, c)| (!c.3.to_bits(), i)).collect();
        order.sort_unstable();
        // The visit runs with the best instruction set the CPU has (see [`simd`]), with fused
        // multiply-adds where it has them ([`fused`]).
        let fma = fused();
        let visit = Visit { order: &order, cells: &self.list, cell_rest: &self.rest, freq_hz, groups, prefix };
        let best = simd(
            #[inline(always)]
            || if fma { visit.best::<true>(shape) } else { visit.best::<false>(shape) },
        );
        best.map(|(_, i)| (self.list[i].0, self.list[i].1))
    }
}

/// Refinement of the best cell `(f0, z0)` on its fixed window (a smooth objective): two rounds
/// of golden-section search in `ln fn` (+-1.5 grid steps) and `ln zeta` (+-1 step of `zetas`,
/// within `zeta_min / 2 .. zeta_max`). Returns the refined `(fn, zeta)`.
fn refine(
    freq_hz: &[f64],
    prepared: &[Prepared],
    (f0, z0): (f64, f64),
    zetas: &[f64],
    cfg: &ResonanceFitConfig,
    shape: &mut Shape,
) -> (f64, f64) {
    let range = window_range(freq_hz, f0, cfg.half_width_rel(z0));
    let zeta_ratio = if zetas.len() > 1 { zetas[1] / zetas[0] } else { 2.0 };
    let (mut lf, mut lz) = (f0.ln(), z0.ln());
    let df = 1.5 * (1.0 + cfg.fn_step_rel).ln();
    let dz = zeta_ratio.ln();
    let (zlo, zhi) = ((0.5 * cfg.zeta_min).ln(), cfg.zeta_max.ln());
    let iters = cfg.refine_iterations;
    simd(
        #[inline(always)]
        || {
            for _ in 0..2 {
                lf = golden(
                    lf - df,
                    lf + df,
                    iters,
                    #[inline(always)]
                    |x| neg_glrt_ln(freq_hz, prepared, x, lz, &range, shape),
                );
                lz = golden(
                    (lz - dz).max(zlo),
                    (lz + dz).min(zhi),
                    iters,
                    #[inline(always)]
                    |x| neg_glrt_ln(freq_hz, prepared, lf, x, &range, shape),
                );
            }
        },
    );
    (lf.exp(), lz.exp())
}

/// The scan's visit of the cells (see [`fit_resonance`]).
struct Visit<'a> {
    /// Cells by decreasing bound (sort key, index).
    order: &'a [(u64, usize)],
    /// `(fn, zeta, window, bound)` per cell, in scan order.
    cells: &'a [(f64, f64, Range<usize>, f64)],
    /// Per cell, `rest[c]` for channels `c..` (`n_channels + 1` values).
    cell_rest: &'a [f64],
    freq_hz: &'a [f64],
    groups: &'a [ChannelGroup],
    prefix: &'a [(Vec<f64>, Vec<Complex64>)],
}

impl Visit<'_> {
    /// The best cell `(statistic, index)`: the first maximum in scan order.
    #[inline(always)]
    fn best<const FMA: bool>(&self, shape: &mut Shape) -> Option<(f64, usize)> {
        let nc = self.prefix.len();
        let mut best: Option<(f64, usize)> = None;
        for &(_, i) in self.order {
            let (fn_hz, z, ref range, bound) = self.cells[i];
            if best.is_some_and(|b| bound < b.0) {
                break;
            }
            let rest = &self.cell_rest[i * (nc + 1)..(i + 1) * (nc + 1)];
            shape.fill(&self.freq_hz[range.clone()], fn_hz, z, false);
            let beat = best.map_or(f64::NEG_INFINITY, |b| b.0);
            let Some(s) = scan_stat::<FMA>(self.groups, self.prefix, range.clone(), shape, rest, beat) else {
                continue;
            };
            if best.is_none_or(|b| s > b.0 || (s == b.0 && i < b.1)) {
                best = Some((s, i));
            }
        }
        best
    }
}

/// The refinement's objective: minus [`glrt_at`] at `(e^lf, e^lz)` (`+inf` where it is undefined).
#[inline(always)]
fn neg_glrt_ln(freq_hz: &[f64], prepared: &[Prepared], lf: f64, lz: f64, range: &Range<usize>, shape: &mut Shape) -> f64 {
    glrt_at(freq_hz, prepared, lf.exp(), lz.exp(), range.clone(), shape).map_or(f64::INFINITY, |g| -g)
}

/// Golden-section minimisation of `f` on `[a, b]`.
#[inline(always)]
fn golden(mut a: f64, mut b: f64, iters: usize, mut f: impl FnMut(f64) -> f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iters {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    if fc < fd { c } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn grid() -> Vec<f64> {
        let mut f = vec![2.0];
        while *f.last().unwrap() < 40.0 {
            let l = *f.last().unwrap();
            f.push(l * 1.005);
        }
        f
    }

    #[test]
    fn recovers_two_channel_resonance() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let nd = Normal::new(0.0, 0.01).unwrap();
        let (fn_hz, zeta) = (11.0, 0.02);
        let c = [Complex64::new(0.05, 0.01), Complex64::new(-0.5, 0.0)];
        let ys: Vec<Vec<Complex64>> = c
            .iter()
            .map(|ci| {
                f.iter()
                    .map(|&fi| {
                        ci * resonance_shape(fi, fn_hz, zeta)
                            + Complex64::new(0.3, -0.1)
                            + Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng))
                    })
                    .collect()
            })
            .collect();
        let w = vec![1.0 / 2e-4; f.len()];
        let chans: Vec<FitChannel> = ys.iter().map(|y| FitChannel { y, weight: &w }).collect();
        let fit = fit_resonance(&f, &chans, 2.5, 38.0, &ResonanceFitConfig::default()).unwrap().unwrap();
        assert!((fit.frequency_hz - fn_hz).abs() < 0.002 * fn_hz, "{fit:?}");
        assert!((fit.damping_ratio - zeta).abs() < 0.05 * zeta, "{fit:?}");
        assert!((fit.channels[1].c0 - c[1]).norm() < 0.05 * c[1].norm(), "{fit:?}");
        assert!(fit.snr > 50.0);
        assert!(fit.residual_ratio < 1.5 && fit.residual_ratio > 0.6, "{}", fit.residual_ratio);
    }

    /// The coarse damping grid runs log-spaced from `zeta_min` to exactly `zeta_max`.
    #[test]
    fn zeta_grid_spans_min_to_max_log_spaced() {
        let cfg = ResonanceFitConfig::default();
        let z = zeta_grid(&cfg);
        assert_eq!(z.len(), cfg.zeta_steps);
        assert_eq!(z[0], cfg.zeta_min);
        assert!((z[z.len() - 1] / cfg.zeta_max - 1.0).abs() < 1e-12, "{z:?}");
        let ratio = z[1] / z[0];
        assert!(z.windows(2).all(|w| (w[1] / w[0] / ratio - 1.0).abs() < 1e-12), "{z:?}");
        let one = ResonanceFitConfig { zeta_steps: 1, ..cfg };
        assert_eq!(zeta_grid(&one), vec![cfg.zeta_min]);
    }

    /// Each input guard holds on its own: a weight series of the wrong length alone is refused,
    /// an empty search range (`fn_min = fn_max`) is refused, and a fit over a range of 4 bins
    /// inside the grid, a range past its end, or against a first fit whose window is empty
    /// declines (`None`) instead of fitting what it cannot.
    #[test]
    fn each_input_guard_holds_on_its_own() {
        let f = grid();
        let cfg = ResonanceFitConfig::default();
        let y: Vec<Complex64> = f.iter().map(|&fi| 0.5 * resonance_shape(fi, 11.0, 0.02) + Complex64::new(0.1, 0.0)).collect();
        let w = vec![1.0; f.len()];
        let ch = FitChannel { y: &y, weight: &w };
        let short = FitChannel { y: &y, weight: &w[..f.len() - 1] };
        let err = fit_at(&f, &[short], 11.0, 0.02, 0..20).unwrap_err();
        assert!(matches!(err, AnalysisError::SliceLengthMismatch { left, right } if left == f.len() - 1 && right == f.len()), "{err:?}");
        let err = fit_resonance(&f, &[ch], 10.0, 10.0, &cfg).unwrap_err();
        assert!(matches!(err, AnalysisError::InvalidParameter { name: "fit_resonance", .. }), "{err:?}");
        let at = f.iter().position(|&fi| fi >= 11.0).unwrap();
        assert!(fit_at(&f, &[ch], 11.0, 0.02, at - 2..at + 3).unwrap().is_some(), "5 bins fit");
        assert!(fit_at(&f, &[ch], 11.0, 0.02, at - 2..at + 2).unwrap().is_none(), "4 bins do not");
        assert!(fit_at(&f, &[ch], 11.0, 0.02, f.len() - 10..f.len() + 1).unwrap().is_none());
        let mut first = fit_at(&f, &[ch], 11.0, 0.02, window_range(&f, 11.0, cfg.half_width_rel(0.02))).unwrap().unwrap();
        let broad = window_range(&f, 12.0, cfg.half_width_rel(0.1));
        assert!(added_resonance_snr(&f, &[ch], &first, (12.0, 0.1), broad.clone()).unwrap().is_some());
        first.window = at..at;
        assert!(added_resonance_snr(&f, &[ch], &first, (12.0, 0.1), broad).unwrap().is_none());
        // One damping step: the refinement's step is then a factor 2, not the grid's ratio.
        let one = ResonanceFitConfig { zeta_steps: 1, ..cfg };
        let fit = fit_resonance(&f, &[ch], 5.0, 20.0, &one).unwrap().unwrap();
        assert!((fit.frequency_hz / 11.0 - 1.0).abs() < 0.01, "{fit:?}");
    }

    /// Bins of zero weight are excluded: the residual ratio divides the weighted residual by
    /// the weighted bins less the 4 fitted real coefficients, whatever the excluded bins hold.
    #[test]
    fn zero_weight_bins_do_not_count() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let nd = Normal::new(0.0, 0.1).unwrap();
        let (fn_hz, zeta) = (11.0, 0.02);
        let y: Vec<Complex64> =
            f.iter().map(|&fi| 0.5 * resonance_shape(fi, fn_hz, zeta) + Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng))).collect();
        let range = window_range(&f, fn_hz, ResonanceFitConfig::default().half_width_rel(zeta));
        // Every third bin excluded, and its value made absurd.
        let w: Vec<f64> = (0..f.len()).map(|j| if j % 3 == 0 { 0.0 } else { 50.0 }).collect();
        let y2: Vec<Complex64> = y.iter().enumerate().map(|(j, v)| if j % 3 == 0 { Complex64::new(1e6, 0.0) } else { *v }).collect();
        let fit = fit_at(&f, &[FitChannel { y: &y2, weight: &w }], fn_hz, zeta, range.clone()).unwrap().unwrap();
        let weighted = range.clone().filter(|j| j % 3 != 0).count() as f64;
        assert_eq!(fit.residual_ratio, fit.residual / (weighted - 4.0));
        assert!(fit.residual_ratio > 0.5 && fit.residual_ratio < 2.0, "{}", fit.residual_ratio);
    }

    /// A lightly damped resonance in noise: the full model's `c0` trades against the slope
    /// term (`t D = -1/2 + i zeta D` near `fn`) and comes out barely significant, while the
    /// reduced model sees it clearly; on noise only both stay small.
    #[test]
    fn shape_significance_of_a_lightly_damped_resonance() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let nd = Normal::new(0.0, 1.0).unwrap();
        let (fn_hz, zeta, c0) = (6.0, 0.02, Complex64::new(0.5, 0.0));
        let y: Vec<Complex64> = f
            .iter()
            .map(|&fi| c0 * resonance_shape(fi, fn_hz, zeta) + 0.5 * Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng)))
            .collect();
        let w = vec![1.0 / 0.5; f.len()];
        let ch = FitChannel { y: &y, weight: &w };
        let range = window_range(&f, fn_hz, ResonanceFitConfig::default().half_width_rel(zeta));
        let full = fit_at(&f, &[ch], fn_hz, zeta, range.clone()).unwrap().unwrap();
        let shape = shape_significance(&f, &ch, fn_hz, zeta, range.clone()).unwrap().unwrap();
        let (c, se) = shape_coefficient(&f, &ch, fn_hz, zeta, range.clone()).unwrap().unwrap();
        assert!(shape > 3.0 * full.channels[0].significance(), "shape {shape}, full {}", full.channels[0].significance());
        assert!(shape > 10.0, "{shape}");
        assert!((c - c0).norm() < 4.0 * se, "{c} +- {se}");
        let noise: Vec<Complex64> = f.iter().map(|_| 0.5 * Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng))).collect();
        let s0 = shape_significance(&f, &FitChannel { y: &noise, weight: &w }, fn_hz, zeta, range).unwrap().unwrap();
        assert!(s0 < 4.0, "{s0}");
        assert!(shape_significance(&f, &ch, fn_hz, zeta, 0..3).unwrap().is_none());
    }

    /// Data holding one narrow resonance: a broad resonance over it adds nothing once the
    /// narrow one is refitted over the broad window (added z-score near 0; only the narrow
    /// fit's frequency, damping and window are used, not its coefficients, which is what
    /// makes mis-scaled tails explainable). A true broad resonance next to it adds a lot.
    #[test]
    fn added_resonance_tells_tails_from_a_second_resonance() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let nd = Normal::new(0.0, 0.05).unwrap();
        let (f1, z1, c1) = (6.0, 0.02, Complex64::new(0.5, 0.0));
        let noise = |rng: &mut rand_chacha::ChaCha8Rng| Complex64::new(nd.sample(rng), nd.sample(rng));
        let narrow: Vec<Complex64> = f.iter().map(|&fi| c1 * resonance_shape(fi, f1, z1) + noise(&mut rng)).collect();
        let both: Vec<Complex64> =
            narrow.iter().zip(&f).map(|(y, &fi)| y + Complex64::new(0.8, 0.0) * resonance_shape(fi, 7.4, 0.12)).collect();
        let w = vec![1.0 / (2.0 * 0.05f64.powi(2)); f.len()];
        let cfg = ResonanceFitConfig::default();
        let first_range = window_range(&f, f1, cfg.half_width_rel(z1));
        let first = fit_at(&f, &[FitChannel { y: &narrow, weight: &w }], f1, z1, first_range).unwrap().unwrap();
        let broad = window_range(&f, 7.4, cfg.half_width_rel(0.12));
        let tails = added_resonance_snr(&f, &[FitChannel { y: &narrow, weight: &w }], &first, (7.4, 0.12), broad.clone()).unwrap().unwrap();
        assert!(tails.abs() < 3.0, "{tails}");
        let second = added_resonance_snr(&f, &[FitChannel { y: &both, weight: &w }], &first, (7.4, 0.12), broad.clone()).unwrap().unwrap();
        assert!(second > 20.0, "{second}");
        assert!(added_resonance_snr(&f, &[FitChannel { y: &narrow, weight: &w }], &first, (7.4, 0.12), 0..5).unwrap().is_none());
    }

    /// The added GLRT does not depend on whether `first`, with any coefficients, was subtracted.
    #[test]
    fn added_resonance_is_the_same_after_the_first_is_subtracted() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let nd = Normal::new(0.0, 0.05).unwrap();
        let y: Vec<Complex64> = f
            .iter()
            .map(|&fi| Complex64::new(0.5, 0.0) * resonance_shape(fi, 6.0, 0.02) + Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng)))
            .collect();
        let w = vec![800.0; f.len()];
        let cfg = ResonanceFitConfig::default();
        let mut first =
            fit_at(&f, &[FitChannel { y: &y, weight: &w }], 6.0, 0.02, window_range(&f, 6.0, cfg.half_width_rel(0.02))).unwrap().unwrap();
        // A mis-scaled fit, subtracted over the whole grid as the detector does.
        first.channels[0].c0 *= 0.2;
        first.channels[0].c1 = Complex64::new(3.0, -1.0);
        let left: Vec<Complex64> = y.iter().zip(&f).map(|(v, &fi)| v - first.resonance_part(0, fi, &f)).collect();
        let broad = window_range(&f, 7.4, cfg.half_width_rel(0.12));
        let at = |y: &[Complex64]| {
            added_resonance_snr(&f, &[FitChannel { y, weight: &w }], &first, (7.4, 0.12), broad.clone()).unwrap().unwrap()
        };
        let (before, after) = (at(&y), at(&left));
        assert!((before - after).abs() < 1e-6 * before.abs().max(1.0), "{before} {after}");
    }

    /// The scan's statistic with fused multiply-adds equals the plain one to rounding, and
    /// both equal the reduced model's explained sum of squares from [`shape_coefficient`].
    #[test]
    fn scan_statistic_with_and_without_fused_multiply_adds() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let nd = Normal::new(0.0, 0.05).unwrap();
        let ys: Vec<Vec<Complex64>> = (0..7)
            .map(|c| {
                f.iter()
                    .map(|&fi| {
                        Complex64::new(0.1 * c as f64, 0.02) * resonance_shape(fi, 9.0, 0.03)
                            + Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng))
                    })
                    .collect()
            })
            .collect();
        let ws: Vec<Vec<f64>> = (0..7).map(|c| f.iter().map(|&fi| 100.0 + c as f64 * fi).collect()).collect();
        let chans: Vec<FitChannel> = ys.iter().zip(&ws).map(|(y, weight)| FitChannel { y, weight }).collect();
        let prepared: Vec<Prepared> = chans.iter().map(Prepared::new).collect();
        let groups = channel_groups(&prepared);
        let prefix: Vec<(Vec<f64>, Vec<Complex64>)> = chans
            .iter()
            .map(|ch| {
                let (mut pw, mut pwy) = (vec![0.0], vec![ZERO]);
                for (w, y) in ch.weight.iter().zip(ch.y) {
                    pw.push(pw[pw.len() - 1] + w);
                    pwy.push(pwy[pwy.len() - 1] + y * w);
                }
                (pw, pwy)
            })
            .collect();
        let rest = vec![0.0; chans.len() + 1];
        let mut shape = Shape::default();
        for (fn_hz, zeta) in [(9.0, 0.03), (8.7, 0.005), (20.0, 0.2)] {
            let range = window_range(&f, fn_hz, ResonanceFitConfig::default().half_width_rel(zeta));
            shape.fill(&f[range.clone()], fn_hz, zeta, false);
            let plain = scan_stat::<false>(&groups, &prefix, range.clone(), &shape, &rest, f64::NEG_INFINITY).unwrap();
            let fused = scan_stat::<true>(&groups, &prefix, range.clone(), &shape, &rest, f64::NEG_INFINITY).unwrap();
            let reduced: f64 = chans
                .iter()
                .map(|ch| {
                    let (c, se) = shape_coefficient(&f, ch, fn_hz, zeta, range.clone()).unwrap().unwrap();
                    (c.norm() / se).powi(2)
                })
                .sum();
            assert!((plain - fused).abs() <= 1e-10 * plain, "{fn_hz} {zeta}: {plain} {fused}");
            assert!((plain - reduced).abs() <= 1e-8 * plain, "{fn_hz} {zeta}: {plain} {reduced}");
        }
    }

    #[test]
    fn noise_only_is_not_significant() {
        let f = grid();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let nd = Normal::new(0.0, 1.0).unwrap();
        let ys: Vec<Vec<Complex64>> =
            (0..8).map(|_| f.iter().map(|_| Complex64::new(nd.sample(&mut rng), nd.sample(&mut rng))).collect()).collect();
        let w = vec![0.5; f.len()];
        let chans: Vec<FitChannel> = ys.iter().map(|y| FitChannel { y, weight: &w }).collect();
        let fit = fit_resonance(&f, &chans, 2.5, 38.0, &ResonanceFitConfig::default()).unwrap().unwrap();
        assert!(fit.snr < 8.0, "{}", fit.snr);
        assert!(fit_resonance(&f, &chans, 5.0, 1.0, &ResonanceFitConfig::default()).is_err());
    }
}
