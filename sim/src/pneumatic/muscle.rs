//! FESTO-type fluidic muscle: force (seed 001 eqs. 14-15), geometry and volume.
//!
//! # Source of the force coefficients
//! Seed 001 gives the form of eq. 15 but no coefficients. The defaults model a FESTO
//! DMSP-20-300N (inner diameter 20 mm, nominal length 300 mm). The Festo "Fluidic Muscle
//! DMSP/MAS" catalogue pages state, for DMSP-20: a theoretical force of 1500 N at 6 bar and
//! 0 % contraction, a usable contraction of up to 25 % of the nominal length, and a force that
//! "is at its maximum at the start of the contraction and then decreases in a virtually
//! linear manner" to zero. The force/contraction curves are generated from the Tondu-Lopez
//! McKibben model `F = pi r0^2 p (a (1 - k eps)^2 - b) - E eps` anchored to those figures
//! (braid angle 25.3 deg, `a = 13.44`, `b = 5.48`, so that `F(6 bar, 0) = 1500 N`; rubber term
//! `E = 800 N` and end-effect factor `k = 1.21` so that the 6 bar curve ends at 25 % and the
//! 2 bar curve near 19 %),
//! sampled at 1..6 bar and 0..25 %, and eq. 15 is fitted to those samples by linear least
//! squares ([`MuscleForce::fit`]). The curves are NOT digitised from the datasheet chart;
//! replace [`DMSP20_POINTS`] with digitised points when a datasheet is at hand and re-fit.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Contraction in percent of the nominal length (seed 001 eq. 14):
/// `h = (l_0 - l) / l_0 * 100 %`, with `l` the current and `l_0` the nominal muscle length.
/// (The seed prints `h = l / l_0 * 100 %` with `l` the contraction length; this is that
/// reading.)
pub fn contraction_pct(muscle_length_m: f64, nominal_length_m: f64) -> f64 {
    (nominal_length_m - muscle_length_m) / nominal_length_m * 100.0
}

/// Force model of seed 001 eq. 15: `F = sum_j a_j h^j p + sum_k b_k h^k`, with `h` in percent
/// and `p` the gauge pressure in bar; `F` in N, positive pulling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleForce {
    /// `a_0..a_4`, in N / (bar %^j).
    pub a: [f64; 5],
    /// `b_0..b_7`, in N / %^k.
    pub b: [f64; 8],
}

/// (gauge pressure in bar, contraction in %, force in N) samples the default coefficients
/// are fitted to; see the module doc for where they come from.
pub const DMSP20_POINTS: [(f64, f64, f64); 36] = dmsp20_points();

const fn dmsp20_points() -> [(f64, f64, f64); 36] {
    // Tondu-Lopez anchored model, evaluated at compile time: see the module doc.
    let area = std::f64::consts::PI * 0.01 * 0.01;
    let a = 13.44;
    let b = 5.48;
    let k = 1.2095;
    let e = 800.0;
    let mut out = [(0.0, 0.0, 0.0); 36];
    let mut i = 0;
    while i < 6 {
        let p_bar = (i + 1) as f64;
        let mut j = 0;
        while j < 6 {
            let h = 5.0 * j as f64;
            let eps = h / 100.0;
            let s = 1.0 - k * eps;
            let f = area * p_bar * 1e5 * (a * s * s - b) - e * eps;
            out[i * 6 + j] = (p_bar, h, f);
            j += 1;
        }
        i += 1;
    }
    out
}

impl MuscleForce {
    /// Pulling force from contraction and gauge pressure (seed 001 eq. 15), in N; negative
    /// values mean the model asks for a push, which a muscle cannot give (see
    /// [`MuscleForce::pull_n`]).
    pub fn eq15_n(&self, contraction_pct: f64, gauge_pressure_pa: f64) -> f64 {
        let p_bar = gauge_pressure_pa * 1e-5;
        let h = contraction_pct;
        let pa = self.a.iter().rev().fold(0.0, |acc, c| acc * h + c);
        let pb = self.b.iter().rev().fold(0.0, |acc, c| acc * h + c);
        pa * p_bar + pb
    }

    /// The force a muscle actually gives: eq. 15 clipped at zero, since muscles only pull.
    pub fn pull_n(&self, contraction_pct: f64, gauge_pressure_pa: f64) -> f64 {
        self.eq15_n(contraction_pct, gauge_pressure_pa).max(0.0)
    }

    /// The gauge pressure that gives a pulling force, inverting eq. 15 (for the controller),
    /// in Pa; `None` where the pressure term vanishes.
    pub fn pressure_for_pa(&self, contraction_pct: f64, pull_n: f64) -> Option<f64> {
        let h = contraction_pct;
        let pa = self.a.iter().rev().fold(0.0, |acc, c| acc * h + c);
        let pb = self.b.iter().rev().fold(0.0, |acc, c| acc * h + c);
        (pa > 1e-9).then(|| (pull_n - pb) / pa * 1e5)
    }

    /// `dF/dp` at a contraction, in N/Pa.
    pub fn pressure_gain_n_per_pa(&self, contraction_pct: f64) -> f64 {
        let h = contraction_pct;
        self.a.iter().rev().fold(0.0, |acc, c| acc * h + c) * 1e-5
    }

    /// Least-squares fit of eq. 15 with `na` a-terms and `nb` b-terms (the rest zero) to
    /// `(bar, %, N)` points, by nalgebra's SVD. Columns are scaled by powers of 25 % for
    /// conditioning.
    pub fn fit(points: &[(f64, f64, f64)], na: usize, nb: usize) -> MuscleForce {
        let scale = 25.0f64;
        let rows = points.len();
        let mut m = DMatrix::zeros(rows, na + nb);
        let mut y = DVector::zeros(rows);
        for (r, &(p, h, f)) in points.iter().enumerate() {
            let x = h / scale;
            for j in 0..na {
                m[(r, j)] = x.powi(j as i32) * p;
            }
            for k in 0..nb {
                m[(r, na + k)] = x.powi(k as i32);
            }
            y[r] = f;
        }
        let sol = m.svd(true, true).solve(&y, 1e-12).expect("SVD least squares");
        let mut out = MuscleForce { a: [0.0; 5], b: [0.0; 8] };
        for j in 0..na {
            out.a[j] = sol[j] / scale.powi(j as i32);
        }
        for k in 0..nb {
            out.b[k] = sol[na + k] / scale.powi(k as i32);
        }
        out
    }

    /// The default: eq. 15 fitted (a_0..a_2, b_0..b_3) to [`DMSP20_POINTS`].
    pub fn festo_dmsp20() -> MuscleForce {
        MuscleForce::fit(&DMSP20_POINTS, 3, 4)
    }
}

impl Default for MuscleForce {
    fn default() -> Self {
        Self::festo_dmsp20()
    }
}

/// Geometry of a muscle inside its leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MuscleGeometry {
    /// Nominal (uncontracted) muscle length `l_0`, in m (default: `0.3`, DMSP-20-300N).
    pub nominal_length_m: f64,
    /// Inner diameter, in m (default: `0.02`).
    pub inner_diameter_m: f64,
    /// Contraction in the neutral pose, in % (default: `10`); fixes the rigid length of the
    /// leg hardware in series with the muscle.
    pub neutral_contraction_pct: f64,
    /// Dead volume of fittings and hose per muscle, in m^3 (default: `5e-5`).
    pub dead_volume_m3: f64,
    /// Relative growth of the muscle's volume per unit contraction ratio: `V = V_dead + V_0
    /// (1 + c eps)`, `V_0 = pi d^2 / 4 l_0` (default: `2.5`; a McKibben muscle bulges as it
    /// contracts). An assumption: seed 001 gives no volume data.
    pub volume_growth: f64,
}

impl Default for MuscleGeometry {
    fn default() -> Self {
        Self { nominal_length_m: 0.3, inner_diameter_m: 0.02, neutral_contraction_pct: 10.0, dead_volume_m3: 5e-5, volume_growth: 2.5 }
    }
}

impl MuscleGeometry {
    /// Chamber volume at a contraction (in %), in m^3.
    pub fn volume_m3(&self, contraction_pct: f64) -> f64 {
        let v0 = std::f64::consts::PI * 0.25 * self.inner_diameter_m.powi(2) * self.nominal_length_m;
        self.dead_volume_m3 + v0 * (1.0 + self.volume_growth * contraction_pct / 100.0)
    }

    /// `dV/dh`, in m^3 per %.
    pub fn volume_slope_m3_per_pct(&self) -> f64 {
        let v0 = std::f64::consts::PI * 0.25 * self.inner_diameter_m.powi(2) * self.nominal_length_m;
        v0 * self.volume_growth / 100.0
    }
}

/// One leg of the pneumatic bench: rigid hardware of a fixed length in series with a muscle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleLeg {
    /// Length of the rigid hardware, m.
    pub fixed_length_m: f64,
    /// Nominal (uncontracted) muscle length `l_0`, m.
    pub nominal_length_m: f64,
}

impl MuscleLeg {
    /// Contraction (%) of the muscle in a leg of a given length (eq. 14 on the muscle's part
    /// of the leg).
    pub fn contraction_pct(&self, leg_length_m: f64) -> f64 {
        contraction_pct(leg_length_m - self.fixed_length_m, self.nominal_length_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn contraction_of_a_hand_checkable_length() {
        assert_relative_eq!(contraction_pct(0.27, 0.3), 10.0, epsilon = 1e-12);
        // A 0.4 m leg with 0.13 m of hardware holds a 0.27 m muscle.
        let leg = MuscleLeg { fixed_length_m: 0.13, nominal_length_m: 0.3 };
        assert_relative_eq!(leg.contraction_pct(0.4), 10.0, epsilon = 1e-12);
    }

    #[test]
    fn default_fit_reproduces_the_datasheet_anchor() {
        let m = MuscleForce::festo_dmsp20();
        assert_relative_eq!(m.eq15_n(0.0, 6e5), 1500.0, max_relative = 0.01);
        // Zero force near 25 % at 6 bar.
        assert!(m.eq15_n(25.0, 6e5).abs() < 40.0, "{}", m.eq15_n(25.0, 6e5));
        // Every fitted point within 2 % of full scale.
        for &(p, h, f) in DMSP20_POINTS.iter() {
            assert!((m.eq15_n(h, p * 1e5) - f).abs() < 30.0, "{p} bar {h} %: {} vs {f}", m.eq15_n(h, p * 1e5));
        }
    }

    #[test]
    fn muscles_never_push() {
        let m = MuscleForce::festo_dmsp20();
        for h in 0..40 {
            for p in 0..8 {
                assert!(m.pull_n(h as f64, p as f64 * 1e5) >= 0.0);
            }
        }
        // At zero pressure and a large contraction eq. 15 alone would push.
        assert!(m.eq15_n(20.0, 0.0) < 0.0);
        assert_eq!(m.pull_n(20.0, 0.0), 0.0);
    }

    #[test]
    fn pressure_inverse_round_trips() {
        let m = MuscleForce::festo_dmsp20();
        let p = m.pressure_for_pa(10.0, 300.0).unwrap();
        assert_relative_eq!(m.eq15_n(10.0, p), 300.0, epsilon = 1e-9);
    }

    #[test]
    fn fit_recovers_known_coefficients() {
        let truth = MuscleForce { a: [250.0, -15.0, 0.2, 0.0, 0.0], b: [0.0, -30.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0] };
        let pts: Vec<_> = (0..30)
            .map(|i| {
                let (p, h) = ((i % 6) as f64 + 0.5, (i / 6) as f64 * 5.0);
                (p, h, truth.eq15_n(h, p * 1e5))
            })
            .collect();
        let fit = MuscleForce::fit(&pts, 3, 3);
        for j in 0..3 {
            assert_relative_eq!(fit.a[j], truth.a[j], epsilon = 1e-8);
            assert_relative_eq!(fit.b[j], truth.b[j], epsilon = 1e-8);
        }
    }
}
