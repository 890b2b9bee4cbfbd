//! Where a part sits: the moments of its resonant wrench, as a measurement with an uncertainty.
//!
//! A part at `r` on the platform puts the force `F` on it, and with it the moment `M = r x F`
//! about the platform centre. The six resonance coefficients of the part's wrench (the fits of
//! `F_x .. M_z` at the part's `(fn, zeta)`, complex, with their standard errors from the noise
//! model) give `r` in the platform's plane (`z = 0`: the point where the force's line of action
//! crosses it) by least squares over every component, real and imaginary part:
//!
//! ```text
//! M_x = y F_z,   M_y = -x F_z,   M_z = x F_y - y F_x
//! ```
//!
//! Only the part of `r` across `F` is observable (moving the part along its force changes no
//! moment), so a horizontal force (a part loose in x on an x sweep) fixes one coordinate at most:
//! the place is then `unknown`, with the reason, not a number. The standard errors come from the
//! coefficients' by first-order propagation (a numerical Jacobian of the least-squares solution);
//! the coefficients of different channels are taken as independent.

use super::report::{Location, Region};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use rustfft::num_complex::Complex64;

/// Two-sided 95 % quantile of the normal distribution.
pub(super) const Z95: f64 = 1.959_963_984_540_054;

/// One component of the part's resonant wrench: its coefficient and standard error
/// (`E |c - c^|^2 = std_err^2`, half of it in each of the real and imaginary parts).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Component {
    pub c: Complex64,
    pub std_err: f64,
}

/// The part's resonant wrench: forces (x, y, z) and moments about the platform centre (x, y, z),
/// in one consistent unit (a force unit `U`, and `U m` for the moments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ResonantWrench {
    pub force: [Component; 3],
    pub moment: [Component; 3],
}

/// What bounds and decides a location.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LocateLimits {
    /// Radius of the platform's top, in m (no place beyond it is reported).
    pub platform_radius_m: f64,
    /// The least significance `|F| / std_err(F)` of the resonant force to locate anything.
    pub min_force_sigma: f64,
    /// The location's systematic error, in m, added in quadrature to the offset's standard
    /// error (`DetectConfig::location_floor_m`).
    pub std_err_floor_m: f64,
}

/// The least-squares place `(x, y)` in m from the 12 real inputs `v` (re, im of
/// F_x, F_y, F_z, M_x, M_y, M_z), each equation weighted by `w` (per moment component), or
/// `None` when the system cannot fix both coordinates (rank below 2).
fn solve_xy(v: &[f64; 12], w: &[f64; 3]) -> Option<Vector2<f64>> {
    // nalgebra's SVD panics on a NaN ("Singular value was NaN"): a non-finite input has no place.
    if !v.iter().chain(w).all(|x| x.is_finite()) {
        return None;
    }
    let f = |k: usize| Complex64::new(v[2 * k], v[2 * k + 1]);
    let m = |k: usize| Complex64::new(v[6 + 2 * k], v[6 + 2 * k + 1]);
    // Rows (per moment component, complex): M_x = y F_z; M_y = -x F_z; M_z = x F_y - y F_x.
    let rows: [(Complex64, Complex64, Complex64); 3] =
        [(Complex64::new(0.0, 0.0), f(2), m(0)), (-f(2), Complex64::new(0.0, 0.0), m(1)), (f(1), -f(0), m(2))];
    let mut a = DMatrix::<f64>::zeros(6, 2);
    let mut b = DVector::<f64>::zeros(6);
    for (k, (ax, ay, mk)) in rows.iter().enumerate() {
        let s = w[k].sqrt();
        for (p, part) in [|c: Complex64| c.re, |c: Complex64| c.im].iter().enumerate() {
            let row = 2 * k + p;
            a[(row, 0)] = s * part(*ax);
            a[(row, 1)] = s * part(*ay);
            b[row] = s * part(*mk);
        }
    }
    let svd = a.svd(true, true);
    let sv = &svd.singular_values;
    let (hi, lo) = (sv.max(), sv.min());
    // Rank 2 within the double precision of the data.
    if hi <= 0.0 || lo <= hi * 1e-9 {
        return None;
    }
    let x = svd.solve(&b, 0.0).ok()?;
    Some(Vector2::new(x[0], x[1]))
}

/// The place of a part from its resonant wrench `rw`, bounded by and decided within `limits`.
///
/// - `unknown` (with the reason) when the resonant force is not significant, when it is
///   horizontal (its line of action does not cross the platform's plane at a definite point:
///   the sweep axis cannot locate it), or when the whole 95 % interval lies off the platform.
/// - `centre` when the offset's 95 % interval `offset +- 1.96 std_err` includes zero, else
///   `offset`; the offset is never above the platform's radius. `std_err` is the statistical
///   one and `limits.std_err_floor_m` in quadrature.
pub(super) fn locate(rw: &ResonantWrench, limits: &LocateLimits) -> Location {
    let force_sigma = rw.force.iter().map(|c| significance(c).powi(2)).sum::<f64>().sqrt();
    if force_sigma < limits.min_force_sigma {
        return Location::unknown(format!(
            "the part's resonant force is not above its noise ({force_sigma:.1} sigma, {:.1} needed)",
            limits.min_force_sigma
        ));
    }
    let mut v = [0.0; 12];
    let mut var = [0.0; 12];
    for (k, c) in rw.force.iter().chain(&rw.moment).enumerate() {
        v[2 * k] = c.c.re;
        v[2 * k + 1] = c.c.im;
        var[2 * k] = 0.5 * c.std_err * c.std_err;
        var[2 * k + 1] = var[2 * k];
    }
    // Each moment equation weighted by the inverse variance of its moment (floored, so that a
    // noiseless component does not dominate by an infinite weight).
    let m_var: Vec<f64> = rw.moment.iter().map(|c| c.std_err * c.std_err).collect();
    let floor = m_var.iter().cloned().fold(0.0f64, f64::max) * 1e-6 + f64::MIN_POSITIVE;
    let w = [1.0 / m_var[0].max(floor), 1.0 / m_var[1].max(floor), 1.0 / m_var[2].max(floor)];
    let horizontal = (rw.force[2].c.norm() / rw.force.iter().map(|c| c.c.norm_sqr()).sum::<f64>().sqrt()) < 0.5;
    let Some(r) = solve_xy(&v, &w).filter(|_| !horizontal) else {
        return Location::unknown(
            "the part's resonant force is mostly horizontal: moving the part along it changes no moment, so this sweep cannot place it on the platform"
                .to_string(),
        );
    };
    let cov = covariance(&v, &var, &w);
    let off = r.norm();
    let bound = limits.platform_radius_m;
    // Radial and tangential variances (the tangential one is the azimuth's, times off^2).
    let (u, t) = if off > 0.0 { (r / off, Vector2::new(-r.y, r.x) / off) } else { (Vector2::new(1.0, 0.0), Vector2::new(0.0, 1.0)) };
    let off_se = ((u.transpose() * cov * u)[(0, 0)].max(0.0) + limits.std_err_floor_m.powi(2)).sqrt();
    let az_se_deg = if off > 0.0 { ((t.transpose() * cov * t)[(0, 0)].max(0.0).sqrt() / off).to_degrees() } else { 180.0 };
    if !off_se.is_finite() || off - Z95 * off_se > bound {
        return Location::unknown(format!(
            "the moments put the part {off:.2} m +- {:.2} m from the centre, off the platform (radius {bound:.3} m): the wrench does not place it",
            Z95 * off_se
        ));
    }
    let azimuth_deg = r.y.atan2(r.x).to_degrees();
    let centre = off - Z95 * off_se <= 0.0;
    Location {
        region: if centre { Region::Centre } else { Region::Offset },
        azimuth_deg,
        azimuth_std_err_deg: Some(az_se_deg.min(180.0)),
        offset_m: Some(off.min(bound)),
        offset_std_err_m: Some(off_se),
        reason: None,
    }
}

/// `|c| / std_err` (0 without a standard error).
fn significance(c: &Component) -> f64 {
    if c.std_err > 0.0 { c.c.norm() / c.std_err } else { 0.0 }
}

/// First-order covariance of the solution `r` of [`solve_xy`] at the inputs `v`, whose real
/// components have the variances `var`: `J diag(var) J^T` with `J = d r / d v` by central
/// differences (step a small fraction of each input's standard error).
fn covariance(v: &[f64; 12], var: &[f64; 12], w: &[f64; 3]) -> Matrix2<f64> {
    let mut cov = Matrix2::zeros();
    for k in 0..12 {
        let sd = var[k].sqrt();
        if sd <= 0.0 {
            continue;
        }
        let h = 1e-4 * sd;
        let (mut lo, mut hi) = (*v, *v);
        lo[k] -= h;
        hi[k] += h;
        let d = match (solve_xy(&hi, w), solve_xy(&lo, w)) {
            (Some(a), Some(b)) => (a - b) / (2.0 * h),
            _ => return Matrix2::from_element(f64::INFINITY),
        };
        cov += d * d.transpose() * var[k];
    }
    cov
}

#[cfg(test)]
mod tests {
    use super::*;

    fn comp(re: f64, im: f64, se: f64) -> Component {
        Component { c: Complex64::new(re, im), std_err: se }
    }

    /// The wrench of a point force `f` (complex amplitude per component) at `r`.
    fn wrench_at(r: [f64; 3], f: [Complex64; 3], se_f: f64, se_m: f64) -> ResonantWrench {
        let m = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]];
        ResonantWrench { force: f.map(|c| Component { c, std_err: se_f }), moment: m.map(|c| Component { c, std_err: se_m }) }
    }

    const LIMITS: LocateLimits = LocateLimits { platform_radius_m: 0.15, min_force_sigma: 3.0, std_err_floor_m: 0.0 };

    /// The place needs rank 2: no force (every singular value 0), a NaN, or a force along x
    /// only (its moment `M_z = -y F_x` fixes y, nothing fixes x) give none; a vertical force
    /// fixes both.
    #[test]
    fn solve_xy_needs_rank_two() {
        let w = [1.0; 3];
        assert_eq!(solve_xy(&[0.0; 12], &w), None);
        let mut nan = [0.0; 12];
        nan[4] = f64::NAN;
        assert_eq!(solve_xy(&nan, &w), None);
        // F_x = 1, M_z = -y F_x with y = 0.05.
        let mut fx = [0.0; 12];
        (fx[0], fx[10]) = (1.0, -0.05);
        assert_eq!(solve_xy(&fx, &w), None);
        // F_z = 1 at (0.03, -0.04): M_x = y F_z, M_y = -x F_z.
        let mut fz = [0.0; 12];
        (fz[4], fz[6], fz[8]) = (1.0, -0.04, -0.03);
        let xy = solve_xy(&fz, &w).unwrap();
        assert!((xy[0] - 0.03).abs() < 1e-12 && (xy[1] + 0.04).abs() < 1e-12, "{xy:?}");
    }

    #[test]
    fn a_vertical_point_force_at_r_gives_r_back() {
        // 0.5 kg-ish apparent mass at 60 deg phase, at (0.06, -0.08) m, 0.07 m up.
        let fz = Complex64::from_polar(0.5, 1.0);
        let rw = wrench_at([0.06, -0.08, 0.07], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-3, 1e-4);
        let loc = locate(&rw, &LIMITS);
        assert_eq!(loc.region, Region::Offset);
        assert!((loc.offset_m.unwrap() - 0.1).abs() < 1e-12, "{loc:?}");
        assert!((loc.azimuth_deg - (-0.08f64).atan2(0.06).to_degrees()).abs() < 1e-9, "{loc:?}");
    }

    #[test]
    fn a_tilted_force_is_placed_where_its_line_of_action_crosses_the_platform() {
        // A force with a small y component at (0.1, 0, 0) on the plane: moments r x F exactly.
        let f = [Complex64::new(0.0, 0.0), Complex64::new(0.05, 0.0), Complex64::new(0.5, 0.0)];
        let loc = locate(&wrench_at([0.1, 0.0, 0.0], f, 1e-3, 1e-4), &LIMITS);
        assert!((loc.offset_m.unwrap() - 0.1).abs() < 1e-12 && loc.azimuth_deg.abs() < 1e-9, "{loc:?}");
    }

    #[test]
    fn the_offset_std_err_is_the_moment_noise_over_the_force() {
        // F_z = 2 (real, exactly known), M noise 0.01 per component (complex, so 0.01 / sqrt 2
        // in its real part): x = -Re M_y / F_z (the imaginary rows carry Im F_z = 0) has the
        // std err 0.01 / sqrt(2) / 2 = 0.003536 m, and so has y.
        let fz = Complex64::new(2.0, 0.0);
        let rw = wrench_at([0.1, 0.0, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        let loc = locate(&rw, &LIMITS);
        assert!((loc.offset_std_err_m.unwrap() - 0.01 / 2.0 / 2f64.sqrt()).abs() < 1e-6, "{loc:?}");
        // Azimuth: the same std err across, over the 0.1 m offset, in rad.
        assert!((loc.azimuth_std_err_deg.unwrap() - (0.01 / 2.0 / 2f64.sqrt() / 0.1f64).to_degrees()).abs() < 1e-4, "{loc:?}");
        assert_eq!(loc.region, Region::Offset);
    }

    /// The std errs are radial and tangential, not along x and y: at (0, 0.1) m with the noise
    /// of `M_x` (which fixes y, the radial direction there) 0.01 and of `M_y` (x, across)
    /// 0.04, the offset's std err is 0.01 / sqrt(2) / 2 and the azimuth's 0.04 / sqrt(2) / 2
    /// over 0.1 m.
    #[test]
    fn the_std_errs_are_radial_and_tangential() {
        let fz = Complex64::new(2.0, 0.0);
        let mut rw = wrench_at([0.0, 0.1, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        rw.moment[1].std_err = 0.04;
        let loc = locate(&rw, &LIMITS);
        assert!((loc.offset_std_err_m.unwrap() - 0.01 / 2.0 / 2f64.sqrt()).abs() < 1e-6, "{loc:?}");
        assert!((loc.azimuth_std_err_deg.unwrap() - (0.04 / 2.0 / 2f64.sqrt() / 0.1f64).to_degrees()).abs() < 1e-3, "{loc:?}");
    }

    #[test]
    fn an_interval_that_includes_zero_is_the_centre() {
        // Offset 0.004 m with std err 0.00354 m: 0.004 - 1.96 * 0.00354 < 0.
        let fz = Complex64::new(2.0, 0.0);
        let rw = wrench_at([0.004, 0.0, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        assert_eq!(locate(&rw, &LIMITS).region, Region::Centre);
        // Offset 0.008 m: 0.008 - 0.0069 > 0, off centre, though well inside any fixed radius.
        let rw = wrench_at([0.008, 0.0, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        assert_eq!(locate(&rw, &LIMITS).region, Region::Offset);
    }

    #[test]
    fn the_systematic_floor_widens_a_tight_interval_around_a_small_offset() {
        // Offset 0.75 mm with std err 0.29 mm: statistically off centre (0.75 - 0.57 > 0).
        // With a 2 mm floor the std err is sqrt(0.29^2 + 2^2) = 2.02 mm: 0.75 - 3.96 < 0.
        let fz = Complex64::new(2.0, 0.0);
        let rw = wrench_at(
            [0.00075, 0.0, 0.0],
            [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz],
            1e-9,
            0.00029 * 2.0 * std::f64::consts::SQRT_2,
        );
        let tight = locate(&rw, &LIMITS);
        assert_eq!(tight.region, Region::Offset, "{tight:?}");
        let floored = locate(&rw, &LocateLimits { std_err_floor_m: 0.002, ..LIMITS });
        assert_eq!(floored.region, Region::Centre, "{floored:?}");
        let se = floored.offset_std_err_m.unwrap();
        let stat = tight.offset_std_err_m.unwrap();
        assert!((se - (stat * stat + 0.002f64.powi(2)).sqrt()).abs() < 1e-12, "{se} {stat}");
        // A part 0.1 m out stays offset: the floor is far below its offset.
        let rw = wrench_at([0.1, 0.0, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        assert_eq!(locate(&rw, &LocateLimits { std_err_floor_m: 0.002, ..LIMITS }).region, Region::Offset);
    }

    #[test]
    fn a_horizontal_force_cannot_be_placed() {
        // A part loose in x on an x sweep, at 0.07 m height: F along x only.
        let f = [Complex64::new(0.5, 0.1), Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0)];
        let loc = locate(&wrench_at([0.0, 0.05, 0.07], f, 1e-3, 1e-4), &LIMITS);
        assert_eq!(loc.region, Region::Unknown);
        assert!(loc.offset_m.is_none() && loc.reason.as_deref().unwrap().contains("horizontal"), "{loc:?}");
    }

    #[test]
    fn a_force_in_the_noise_cannot_be_placed() {
        let f = [comp(0.0, 0.0, 0.1).c, comp(0.0, 0.0, 0.1).c, Complex64::new(0.2, 0.0)];
        let loc = locate(&wrench_at([0.1, 0.0, 0.0], f, 0.1, 0.01), &LIMITS);
        assert_eq!(loc.region, Region::Unknown);
        assert!(loc.reason.as_deref().unwrap().contains("noise"), "{loc:?}");
    }

    #[test]
    fn a_place_off_the_platform_is_never_reported() {
        // Moments that put the part at 2 m: far beyond the 0.15 m platform, well outside noise.
        let fz = Complex64::new(2.0, 0.0);
        let rw = wrench_at([2.0, 0.0, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        let loc = locate(&rw, &LIMITS);
        assert_eq!(loc.region, Region::Unknown);
        assert!(loc.reason.as_deref().unwrap().contains("off the platform"), "{loc:?}");
        // Just past the edge, within the noise: the edge.
        let rw = wrench_at([0.152, 0.0, 0.0], [Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), fz], 1e-9, 0.01);
        let loc = locate(&rw, &LIMITS);
        assert_eq!((loc.region, loc.offset_m), (Region::Offset, Some(0.15)));
    }
}
