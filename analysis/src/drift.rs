//! Drift of a run's spectrum against a reference (a specimen's stored baselines): how far the
//! magnitude of one channel's FRF has moved, in dB, over the band the two share. A test
//! engineer reads its trend over a specimen's runs (wear, a mount settling, a bench that
//! changed) before any finding appears.
//!
//! Curves are `(frequency_hz, magnitude)` points on ascending grids; the reference is read
//! at the run's frequencies by linear interpolation in log-frequency and in dB, and only
//! points inside both grids, with positive finite magnitudes, count.

/// Fewer shared points than this give no drift (a partial run, a disjoint band).
pub const MIN_POINTS: usize = 8;

/// A run's drift against its reference, in dB (20 log10 of the magnitude ratio).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Drift {
    /// Mean level change (positive: the run responds more than the reference).
    pub mean_db: f64,
    /// Median of the absolute change: the typical distance, robust to a resonance that moved.
    pub median_abs_db: f64,
    /// 95th percentile of the absolute change (nearest rank): the largest local changes.
    pub p95_abs_db: f64,
    /// Points compared.
    pub points: usize,
}

/// `20 log10 |m|`, for a positive finite magnitude.
fn db(m: f64) -> Option<f64> {
    (m.is_finite() && m > 0.0).then(|| 20.0 * m.log10())
}

/// The curve `(f, dB)` read at `f_hz`: linear in log f between its neighbours; `None` outside
/// its range or where a neighbour has no level.
fn level_at(curve: &[(f64, Option<f64>)], f_hz: f64) -> Option<f64> {
    let i = curve.partition_point(|(f, _)| *f < f_hz);
    if i < curve.len() && curve[i].0 == f_hz {
        return curve[i].1;
    }
    if i == 0 || i == curve.len() {
        return None;
    }
    let ((f0, a), (f1, b)) = (curve[i - 1], curve[i]);
    let (a, b) = (a?, b?);
    if !(f0 > 0.0 && f1 > f0 && f_hz > 0.0) {
        return None;
    }
    let t = (f_hz / f0).ln() / (f1 / f0).ln();
    Some(a + t * (b - a))
}

/// The reference of several curves: at the first curve's frequencies, the mean of their
/// levels in dB (the geometric mean of the magnitudes), over the curves that reach each point.
/// Returns `(f, magnitude)` points; empty for no curves.
pub fn reference_curve(curves: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
    let Some(first) = curves.first() else { return Vec::new() };
    let levels: Vec<Vec<(f64, Option<f64>)>> = curves.iter().map(|c| c.iter().map(|(f, m)| (*f, db(*m))).collect()).collect();
    first
        .iter()
        .filter_map(|(f, _)| {
            let at: Vec<f64> = levels.iter().filter_map(|c| level_at(c, *f)).collect();
            (!at.is_empty()).then(|| (*f, 10f64.powf(at.iter().sum::<f64>() / at.len() as f64 / 20.0)))
        })
        .collect()
}

/// The drift of `run` against `reference` (both `(f, magnitude)`, ascending), over the
/// run's points inside the reference's range; `None` with fewer than [`MIN_POINTS`] of them.
pub fn drift_db(run: &[(f64, f64)], reference: &[(f64, f64)]) -> Option<Drift> {
    let reference: Vec<(f64, Option<f64>)> = reference.iter().map(|(f, m)| (*f, db(*m))).collect();
    let diffs: Vec<f64> = run.iter().filter_map(|(f, m)| Some(db(*m)? - level_at(&reference, *f)?)).collect();
    if diffs.len() < MIN_POINTS {
        return None;
    }
    let mut abs: Vec<f64> = diffs.iter().map(|d| d.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let n = abs.len();
    let median = if n % 2 == 1 { abs[n / 2] } else { 0.5 * (abs[n / 2 - 1] + abs[n / 2]) };
    // Nearest rank: the smallest value with at least 95 % of the points at or below it.
    let p95 = abs[(0.95 * n as f64).ceil() as usize - 1];
    Some(Drift { mean_db: diffs.iter().sum::<f64>() / n as f64, median_abs_db: median, p95_abs_db: p95, points: n })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, f0: f64, f1: f64) -> Vec<f64> {
        (0..n).map(|i| f0 * (f1 / f0).powf(i as f64 / (n - 1) as f64)).collect()
    }

    /// A run twice the reference everywhere: +6.02 dB (20 log10 2) at every point.
    #[test]
    fn a_constant_ratio_is_its_level_in_db() {
        let f = grid(50, 1.0, 18.0);
        let reference: Vec<(f64, f64)> = f.iter().map(|f| (*f, 0.01 * f)).collect();
        let run: Vec<(f64, f64)> = f.iter().map(|f| (*f, 0.02 * f)).collect();
        let d = drift_db(&run, &reference).unwrap();
        let six = 20.0 * 2f64.log10();
        assert!((d.mean_db - six).abs() < 1e-12 && (d.median_abs_db - six).abs() < 1e-12 && (d.p95_abs_db - six).abs() < 1e-12, "{d:?}");
        assert_eq!(d.points, 50);
        assert_eq!(drift_db(&reference, &reference).unwrap().median_abs_db, 0.0);
    }

    /// On another grid the reference is interpolated in log f and dB: a power law (a straight
    /// line in log-log) is read exactly between its points; points outside its range are left
    /// out; too few shared points give none.
    #[test]
    fn the_reference_is_read_between_its_points() {
        let reference: Vec<(f64, f64)> = grid(20, 2.0, 16.0).iter().map(|f| (*f, f.powi(-2))).collect();
        let run: Vec<(f64, f64)> = grid(77, 1.0, 18.0).iter().map(|f| (*f, f.powi(-2))).collect();
        let d = drift_db(&run, &reference).unwrap();
        assert!(d.median_abs_db < 1e-9 && d.p95_abs_db < 1e-9, "{d:?}");
        let inside = run.iter().filter(|(f, _)| *f >= 2.0 && *f <= 16.0 + 1e-9).count();
        assert_eq!(d.points, inside);
        assert!(drift_db(&run[..5], &reference).is_none());
        assert!(drift_db(&run, &[]).is_none());
    }

    /// One point in ten 20 dB off (a resonance that moved): the median stays at 0, the 95th
    /// percentile sees it; zero and negative magnitudes are skipped.
    #[test]
    fn the_median_ignores_a_local_change_the_p95_sees_it() {
        let f = grid(100, 1.0, 18.0);
        let reference: Vec<(f64, f64)> = f.iter().map(|f| (*f, 1.0)).collect();
        let run: Vec<(f64, f64)> = f
            .iter()
            .enumerate()
            .map(|(i, f)| {
                (
                    *f,
                    if i % 10 == 0 {
                        10.0
                    } else if i == 5 {
                        0.0
                    } else {
                        1.0
                    },
                )
            })
            .collect();
        let d = drift_db(&run, &reference).unwrap();
        assert_eq!((d.points, d.median_abs_db, d.p95_abs_db), (99, 0.0, 20.0), "{d:?}");
        assert!((d.mean_db - 200.0 / 99.0).abs() < 1e-12, "{d:?}");
    }

    /// The reference of two curves 6.02 dB apart lies 3.01 dB from each (their geometric mean).
    #[test]
    fn the_reference_of_several_is_their_mean_in_db() {
        let f = grid(30, 1.0, 18.0);
        let a: Vec<(f64, f64)> = f.iter().map(|f| (*f, 1.0)).collect();
        let b: Vec<(f64, f64)> = f.iter().map(|f| (*f, 2.0)).collect();
        let r = reference_curve(&[a.clone(), b]);
        assert_eq!(r.len(), 30);
        assert!(r.iter().all(|(_, m)| (m - 2f64.sqrt()).abs() < 1e-12), "{r:?}");
        let d = drift_db(&a, &r).unwrap();
        assert!((d.mean_db + 10.0 * 2f64.log10()).abs() < 1e-12, "{d:?}");
        assert!(reference_curve(&[]).is_empty());
    }
}
