//! Elasto-plastic friction in the linear drive (Dupont, Armstrong & Hayward, ACC 2000;
//! seed 000 eqs. 5-7).
//!
//! ```text
//! F   = sigma_0 z + sigma_1 z' + sigma_2 x'                                   (eq. 5)
//! z'  = x' (1 - alpha(z, x') sigma_0 z / f_ss(x'))                           (eq. 5)
//! f_ss(x') = f_c + (f_ba - f_c) exp(-|x'| / v_s)                              (eq. 6)
//! alpha = 0                                                 |z| <= z_ba       (eq. 7)
//!       = 0.5 sin(pi (|z| - (z_ss + z_ba)/2) / (z_ss - z_ba)) + 0.5   z_ba < |z| < z_ss
//!       = 1                                                 |z| >= z_ss
//!       = 0                                                 sgn(x') != sgn(z)
//! ```
//!
//! `x'` is the leg (nut) velocity, m/s; `z` the bristle deflection, m. For `|z| <= z_ba` the
//! contact is purely elastic (`z' = x'`, true stiction: no drift under any force below the
//! break-away threshold); beyond it, plastic sliding blends in.
//!
//! # Reading of the seed's `z_ss = 1.2 f_c / sigma_0`
//!
//! In Dupont's model the sliding threshold should satisfy `z_ss <= f_ss(x') / sigma_0` for all
//! `x'` so that `alpha = 1` at the steady deflection `f_ss / sigma_0`. With the seed's numbers
//! `sigma_0 z_ba = 14 N`, `sigma_0 z_ss = 24 N`, `f_c = 20 N`, `f_ba = 30 N`. Consequences:
//!
//! * **Break-away is still at `f_ba`.** For creep speeds `f_ss ~ f_ba = 30 N > 24 N`, so the
//!   bristle enters `alpha = 1` before the force reaches `f_ba`, and the quasi-static
//!   displacement `dx = dF / (sigma_0 (1 - alpha F / f_ss))` diverges as `F -> f_ba`: gross
//!   sliding starts at `F = f_ba` (see [`FrictionParams::breakaway_force_n`], = 30 N).
//! * **Steady sliding at high speed is above `f_c`.** Once `f_ss(x') < 24 N`, i.e.
//!   `|x'| > v_s ln(2.5) = 0.916 v_s = 0.046 m/s`, the steady deflection lies inside the
//!   transition band where `alpha < 1`, and solves `alpha(z) sigma_0 z = f_ss`. For
//!   `|x'| >> v_s` this gives `sigma_0 z = 22.03 N` instead of `f_c = 20 N` (see
//!   [`FrictionParams::steady_sliding_force_n`]). Setting `z_ss_factor <= 1` restores
//!   `f_c + sigma_2 x'`. This is irrelevant to the seed's drive, whose back-EMF speed limit
//!   (0.38 mm/s) is far below `v_s`; there `f_ss ~ 29.9 N` and the model is Dupont-consistent.
//!
//! # Integration of the stiff bristle state
//!
//! The bristle relaxation rate `sigma_0 |x'| / f_ss` reaches 1e6 1/s at 0.5 m/s, so explicit
//! Euler would need `dt < 2 f_ss / (sigma_0 |x'|)`. [`FrictionState::step`] instead uses an
//! **implicit (backward-Euler) update** of z with the velocity held over the step, solved
//! exactly: the right-hand side is linear in z outside `(z_ba, z_ss)` (closed form) and inside
//! it the scalar equation is strictly monotone, so a bracketed Newton iteration (bisection
//! safeguard) converges. Backward Euler is L-stable and monotone for any `dt`, and its fixed
//! point is the exact steady state. The `sigma_1 z'` term uses the
//! implicit `z'` = `(z_1 - z_0) / dt`. (Invariant: `|z|` never overshoots the steady
//! deflection `w*` of [`FrictionParams::steady_bristle_deflection_m`].) Coupling the returned force explicitly to a mass `m`
//! (velocity from the previous step) is stable for `dt < 2 sqrt(m / sigma_0)` and
//! `dt < 2 m / sigma_1` (20 kg: 1.3 ms and 13 ms; the drive's reflected 6.9e5 kg: no limit in
//! practice).

use serde::{Deserialize, Serialize};

use super::error::ElectricError;

/// Elasto-plastic friction parameters; defaults are the seed's (seed 000 §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrictionParams {
    /// Bristle stiffness `sigma_0`, N/m. Default 5e7.
    pub sigma0_n_per_m: f64,
    /// Bristle damping `sigma_1`, N s/m. Default 3e3.
    pub sigma1_n_s_per_m: f64,
    /// Viscous friction `sigma_2`, N s/m. Default 10.
    pub sigma2_n_s_per_m: f64,
    /// Coulomb (dry) friction force `f_c`, N. Default 20.
    pub coulomb_force_n: f64,
    /// Break-away (static) friction force `f_ba`, N. Default 30.
    pub breakaway_force_n: f64,
    /// Stribeck velocity `v_s`, m/s. Default 0.05.
    pub stribeck_velocity_m_s: f64,
    /// Break-away (elastic limit) deflection as a multiple of `f_c / sigma_0`:
    /// `z_ba = z_ba_factor f_c / sigma_0`, dimensionless. Default 0.7 (z_ba = 0.28 um).
    pub z_ba_factor: f64,
    /// Sliding threshold deflection as a multiple of `f_c / sigma_0`:
    /// `z_ss = z_ss_factor f_c / sigma_0`, dimensionless. Default 1.2 as printed (z_ss = 0.48 um;
    /// see the module doc for what this implies).
    pub z_ss_factor: f64,
}

impl Default for FrictionParams {
    fn default() -> Self {
        Self {
            sigma0_n_per_m: 5e7,
            sigma1_n_s_per_m: 3e3,
            sigma2_n_s_per_m: 10.0,
            coulomb_force_n: 20.0,
            breakaway_force_n: 30.0,
            stribeck_velocity_m_s: 0.05,
            z_ba_factor: 0.7,
            z_ss_factor: 1.2,
        }
    }
}

impl FrictionParams {
    /// Checks signs and the ordering `0 <= z_ba < z_ss`, `0 < f_c <= f_ba`.
    pub fn validate(&self) -> Result<(), ElectricError> {
        let positive = [
            ("sigma0_n_per_m", self.sigma0_n_per_m),
            ("coulomb_force_n", self.coulomb_force_n),
            ("stribeck_velocity_m_s", self.stribeck_velocity_m_s),
            ("z_ss_factor", self.z_ss_factor),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ElectricError::InvalidParameter { name, value });
            }
        }
        let non_negative =
            [("sigma1_n_s_per_m", self.sigma1_n_s_per_m), ("sigma2_n_s_per_m", self.sigma2_n_s_per_m), ("z_ba_factor", self.z_ba_factor)];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ElectricError::InvalidParameter { name, value });
            }
        }
        if !(self.breakaway_force_n.is_finite() && self.breakaway_force_n >= self.coulomb_force_n) {
            return Err(ElectricError::InvalidParameter { name: "breakaway_force_n", value: self.breakaway_force_n });
        }
        if self.z_ss_factor <= self.z_ba_factor {
            return Err(ElectricError::InvalidParameter { name: "z_ss_factor", value: self.z_ss_factor });
        }
        Ok(())
    }

    /// Elastic-limit deflection `z_ba`, m (0.28 um by default).
    pub fn z_ba_m(&self) -> f64 {
        self.z_ba_factor * self.coulomb_force_n / self.sigma0_n_per_m
    }

    /// Sliding-threshold deflection `z_ss`, m (0.48 um by default).
    pub fn z_ss_m(&self) -> f64 {
        self.z_ss_factor * self.coulomb_force_n / self.sigma0_n_per_m
    }

    /// Stribeck curve, N (seed 000 eq. 6): `f_ss = f_c + (f_ba - f_c) exp(-|x'| / v_s)`.
    pub fn stribeck_force_n(&self, velocity_m_s: f64) -> f64 {
        self.coulomb_force_n + (self.breakaway_force_n - self.coulomb_force_n) * (-velocity_m_s.abs() / self.stribeck_velocity_m_s).exp()
    }

    /// `alpha` for a deflection `w >= 0` measured along the direction of motion
    /// (negative `w` = sign mismatch -> 0), and its derivative `d alpha / d w`.
    fn alpha_along(&self, w: f64) -> (f64, f64) {
        let (z_ba, z_ss) = (self.z_ba_m(), self.z_ss_m());
        if w <= z_ba {
            (0.0, 0.0)
        } else if w >= z_ss {
            (1.0, 0.0)
        } else {
            let k = std::f64::consts::PI / (z_ss - z_ba);
            let arg = k * (w - 0.5 * (z_ss + z_ba));
            (0.5 * arg.sin() + 0.5, 0.5 * k * arg.cos())
        }
    }

    /// Transition function `alpha(z, x')`, dimensionless in [0, 1] (seed 000 eq. 7).
    pub fn alpha(&self, bristle_m: f64, velocity_m_s: f64) -> f64 {
        if velocity_m_s == 0.0 || bristle_m == 0.0 || velocity_m_s.signum() != bristle_m.signum() {
            return 0.0;
        }
        self.alpha_along(bristle_m.abs()).0
    }

    /// Bristle deflection rate `z'`, m/s (seed 000 eq. 5, second line): the pure derivative
    /// `z' = x' (1 - alpha(z, x') sigma_0 z / f_ss(x'))`.
    pub fn derivative(&self, bristle_m: f64, velocity_m_s: f64) -> f64 {
        velocity_m_s * (1.0 - self.alpha(bristle_m, velocity_m_s) * self.sigma0_n_per_m * bristle_m / self.stribeck_force_n(velocity_m_s))
    }

    /// Friction force opposing the motion, N (seed 000 eq. 5, first line):
    /// `F = sigma_0 z + sigma_1 z' + sigma_2 x'`.
    pub fn friction_force_n(&self, bristle_m: f64, bristle_rate_m_s: f64, velocity_m_s: f64) -> f64 {
        self.sigma0_n_per_m * bristle_m + self.sigma1_n_s_per_m * bristle_rate_m_s + self.sigma2_n_s_per_m * velocity_m_s
    }

    /// Steady bristle deflection `w >= 0` (along the motion) for a steady-state force level
    /// `f` (N): the root of `alpha(w) sigma_0 w = f`, which is `f / sigma_0` when that lies at
    /// or beyond `z_ss`, and otherwise lies inside the transition band.
    pub fn steady_bristle_deflection_m(&self, f_n: f64) -> f64 {
        let target = f_n / self.sigma0_n_per_m;
        let (z_ba, z_ss) = (self.z_ba_m(), self.z_ss_m());
        if target >= z_ss {
            return target;
        }
        // h(w) = alpha(w) w rises monotonically from 0 at z_ba to z_ss at z_ss.
        let (mut lo, mut hi) = (z_ba, z_ss);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.alpha_along(mid).0 * mid < target {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-15 * z_ss {
                break;
            }
        }
        0.5 * (lo + hi)
    }

    /// Steady sliding friction force at constant velocity `x' != 0`, N:
    /// `sgn(x') sigma_0 w* + sigma_2 x'` with `alpha(w*) sigma_0 w* = f_ss(x')` (set `z' = 0`
    /// in eq. 5). Equals `f_ss(x') + sigma_2 x'` whenever `f_ss(x') >= sigma_0 z_ss`; with the
    /// seed's printed `z_ss` it tends to 22.03 N + `sigma_2 x'` for `|x'| >> v_s`.
    pub fn steady_sliding_force_n(&self, velocity_m_s: f64) -> f64 {
        let w = self.steady_bristle_deflection_m(self.stribeck_force_n(velocity_m_s));
        velocity_m_s.signum() * self.sigma0_n_per_m * w + self.sigma2_n_s_per_m * velocity_m_s
    }

    /// Quasi-static break-away force, N: the largest force the contact sustains as `x' -> 0+`,
    /// i.e. `sigma_0 w*` with `alpha(w*) sigma_0 w* = f_ba`. Equals `f_ba` = 30 N for the
    /// seed's parameters (because `f_ba >= sigma_0 z_ss`).
    pub fn breakaway_force_n(&self) -> f64 {
        self.sigma0_n_per_m * self.steady_bristle_deflection_m(self.breakaway_force_n)
    }
}

/// Bristle state of one drive's friction contact, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionState {
    /// Friction parameters.
    pub params: FrictionParams,
    /// Bristle deflection `z`, m.
    pub bristle_m: f64,
    /// Bristle rate `z'` over the last step, m/s.
    pub bristle_rate_m_s: f64,
    /// Friction force returned by the last step, N (opposes positive velocity when positive).
    pub force_n: f64,
}

impl FrictionState {
    /// Relaxed contact (`z = 0`).
    pub fn new(params: FrictionParams) -> Self {
        Self { params, bristle_m: 0.0, bristle_rate_m_s: 0.0, force_n: 0.0 }
    }

    /// Advances the bristle state over `dt_s` with the velocity `velocity_m_s` held constant,
    /// by an exact backward-Euler solve (see the module doc), and returns the friction force,
    /// N, at the end of the step. `dt_s <= 0` leaves z unchanged and evaluates the force with
    /// the instantaneous `z'` of eq. 5. No allocation.
    pub fn step(&mut self, velocity_m_s: f64, dt_s: f64) -> f64 {
        let p = &self.params;
        let z0 = self.bristle_m;
        let z1 = if dt_s > 0.0 && velocity_m_s != 0.0 {
            let s = velocity_m_s.signum();
            let u = velocity_m_s.abs();
            let w0 = s * z0;
            let w_trial = w0 + dt_s * u; // alpha = 0 branch
            let k = dt_s * u * p.sigma0_n_per_m / p.stribeck_force_n(velocity_m_s);
            let w1 = if w_trial <= p.z_ba_m() {
                w_trial
            } else {
                let w_slide = w_trial / (1.0 + k); // alpha = 1 branch
                if w_slide >= p.z_ss_m() {
                    w_slide
                } else {
                    // Root of G(w) = w - w_trial + k alpha(w) w in (z_ba, z_ss); G increasing.
                    let (mut lo, mut hi) = (p.z_ba_m(), p.z_ss_m());
                    let mut w = w_slide.clamp(lo, hi);
                    for _ in 0..100 {
                        let (a, da) = p.alpha_along(w);
                        let g = w - w_trial + k * a * w;
                        if g > 0.0 {
                            hi = w;
                        } else {
                            lo = w;
                        }
                        let dg = 1.0 + k * (a + w * da);
                        let mut next = w - g / dg;
                        if !(next > lo && next < hi) {
                            next = 0.5 * (lo + hi);
                        }
                        if (next - w).abs() <= 1e-15 * p.z_ss_m() {
                            w = next;
                            break;
                        }
                        w = next;
                    }
                    w
                }
            };
            s * w1
        } else {
            z0
        };
        let rate = if dt_s > 0.0 { (z1 - z0) / dt_s } else { p.derivative(z0, velocity_m_s) };
        self.bristle_m = z1;
        self.bristle_rate_m_s = rate;
        self.force_n = p.friction_force_n(z1, rate, velocity_m_s);
        self.force_n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Eq. 6 hand case: f_ss(0) = 30 N, f_ss(v_s) = 20 + 10/e = 23.6788 N, even in velocity.
    #[test]
    fn electric_friction_stribeck_eq6_hand_case() {
        let p = FrictionParams::default();
        assert_eq!(p.stribeck_force_n(0.0), 30.0);
        let e = 20.0 + 10.0 * (-1.0f64).exp();
        assert_relative_eq!(p.stribeck_force_n(0.05), e, max_relative = 1e-12);
        assert_relative_eq!(p.stribeck_force_n(-0.05), e, max_relative = 1e-12);
    }

    /// Eq. 7 hand case: z_ba = 0.28 um, z_ss = 0.48 um; alpha = 0 / 0.5 / 1 at z_ba / midpoint /
    /// z_ss; 0 for opposite signs.
    #[test]
    fn electric_friction_alpha_eq7_hand_case() {
        let p = FrictionParams::default();
        assert_relative_eq!(p.z_ba_m(), 2.8e-7, max_relative = 1e-12);
        assert_relative_eq!(p.z_ss_m(), 4.8e-7, max_relative = 1e-12);
        assert_eq!(p.alpha(2.8e-7, 1.0), 0.0);
        assert_relative_eq!(p.alpha(3.8e-7, 1.0), 0.5, epsilon = 1e-12);
        assert_relative_eq!(p.alpha(-3.8e-7, -1.0), 0.5, epsilon = 1e-12);
        assert_eq!(p.alpha(4.8e-7, 1.0), 1.0);
        assert_eq!(p.alpha(1e-6, 1.0), 1.0);
        assert_eq!(p.alpha(1e-6, -1.0), 0.0);
        assert_eq!(p.alpha(-1e-6, 1.0), 0.0);
    }

    /// Eq. 5 hand cases: z' = x' in the elastic band; z' = x' (1 - 50/30 ... ) beyond z_ss;
    /// F = 5e7 * 1e-7 + 3e3 * 1e-3 + 10 * 1e-3 = 8.01 N.
    #[test]
    fn electric_friction_eq5_hand_case() {
        let p = FrictionParams::default();
        assert_eq!(p.derivative(1e-7, 1e-3), 1e-3);
        // z = 6e-7 (alpha = 1), x' = 0 -> f_ss = 30: z' = x'(1 - 30/30) = 0 at v -> 0.
        let v = 1e-9;
        assert!(p.derivative(6e-7, v).abs() < 1e-15);
        // Opposite sign: alpha = 0, z' = x'.
        assert_eq!(p.derivative(6e-7, -1e-3), -1e-3);
        assert_relative_eq!(p.friction_force_n(1e-7, 1e-3, 1e-3), 8.01, max_relative = 1e-12);
    }

    /// Backward-Euler step, hand case in the elastic band: z_0 = 0, x' = 1e-4 m/s, dt = 1 ms
    /// -> z_1 = 1e-7 m, F = 5 + 0.3 + 0.001 = 5.301 N.
    #[test]
    fn electric_friction_step_elastic_hand_case() {
        let mut f = FrictionState::new(FrictionParams::default());
        let force = f.step(1e-4, 1e-3);
        assert_relative_eq!(f.bristle_m, 1e-7, max_relative = 1e-12);
        assert_relative_eq!(force, 5.301, max_relative = 1e-12);
    }

    /// The implicit update is stable and monotone even at 1000x the explicit stability limit,
    /// lands on the exact steady state, and that matches `steady_sliding_force_n`.
    #[test]
    fn electric_friction_step_is_stable_for_stiff_bristles() {
        let p = FrictionParams::default();
        for &(v, dt) in &[(0.5, 1e-3), (-0.5, 1e-3), (0.01, 1e-2), (3e-4, 1e-1), (0.04, 1e-6)] {
            let mut f = FrictionState::new(p);
            let mut prev = 0.0f64;
            for _ in 0..200_000 {
                f.step(v, dt);
                assert!(f.bristle_m.abs() >= prev.abs() - 1e-20, "monotone approach");
                let w_max = p.steady_bristle_deflection_m(p.stribeck_force_n(v));
                assert!(f.bristle_m.abs() <= w_max * (1.0 + 1e-12));
                if (f.bristle_m - prev).abs() < 1e-22 {
                    break;
                }
                prev = f.bristle_m;
            }
            let steady = p.steady_sliding_force_n(v);
            assert_relative_eq!(f.step(v, dt), steady, max_relative = 1e-6);
        }
    }

    /// Mass `m` pushed by `applied(t)` against friction, explicit coupling (friction from the
    /// previous velocity), semi-implicit Euler; calls `observe(t, F_applied, x, v)` each step.
    fn push_mass(
        params: FrictionParams,
        mass_kg: f64,
        dt_s: f64,
        t_end_s: f64,
        applied: impl Fn(f64) -> f64,
        mut observe: impl FnMut(f64, f64, f64, f64) -> bool,
    ) {
        let mut fr = FrictionState::new(params);
        let (mut x, mut v) = (0.0f64, 0.0f64);
        let steps = (t_end_s / dt_s).round() as usize;
        for k in 0..steps {
            let t = k as f64 * dt_s;
            let f_app = applied(t);
            let f_fr = fr.step(v, dt_s);
            v += dt_s * (f_app - f_fr) / mass_kg;
            x += dt_s * v;
            if !observe(t + dt_s, f_app, x, v) {
                break;
            }
        }
    }

    /// Acceptance (pre-sliding): a force slowly ramped to 0.8 f_ba and held keeps the mass in
    /// the pre-sliding range. Quasi-statically `dx = dF / (sigma_0 (1 - alpha F / f_ss))` with
    /// `alpha <= 1`, `f_ss ~ f_ba`, so `|x| <= (f_ba / sigma_0) ln(1 / (1 - F / f_ba))`
    /// = 0.97 um at F = 24 N (2 z_ss); we allow 10 % for ringing. Below `sigma_0 z_ba` = 14 N
    /// the contact is purely elastic (`x = F / sigma_0`, recovered on unloading).
    #[test]
    fn electric_friction_below_breakaway_displacement_stays_presliding() {
        let p = FrictionParams::default();
        let f_max = 0.8 * p.breakaway_force_n;
        let bound = p.breakaway_force_n / p.sigma0_n_per_m * (1.0 / (1.0 - 0.8f64)).ln();
        let (mut x_max, mut x_end, mut v_end) = (0.0f64, 0.0, 0.0);
        push_mass(
            p,
            20.0,
            1e-5,
            3.0,
            |t| (f_max * t / 2.0).min(f_max),
            |_, _, x, v| {
                x_max = x_max.max(x.abs());
                x_end = x;
                v_end = v;
                true
            },
        );
        println!("pre-sliding: |x|max = {x_max:.4e} m, bound = {bound:.4e} m, z_ss = {:.2e} m", p.z_ss_m());
        assert!(x_max < 1.1 * bound, "{x_max} vs {bound}");
        assert!(v_end.abs() < 1e-6, "stuck at the end: v = {v_end}");
        assert!(x_end > f_max / p.sigma0_n_per_m, "some plastic pre-sliding beyond elastic");

        // Purely elastic below sigma_0 z_ba: 10 N -> x = 0.2 um, fully recovered at 0 N.
        let mut x_last = 1.0;
        push_mass(
            p,
            20.0,
            1e-5,
            4.0,
            |t| {
                if t < 2.0 { 10.0 * t.min(1.0) } else { 10.0 * (3.0 - t).max(0.0) }
            },
            |t, _, x, _| {
                if (1.9..1.91).contains(&t) {
                    assert!((x - 10.0 / p.sigma0_n_per_m).abs() < 1e-9, "x = {x}");
                }
                x_last = x;
                true
            },
        );
        assert!(x_last.abs() < 1e-9, "elastic recovery: x = {x_last}");
    }

    /// Acceptance (break-away): a force ramped at 10 N/s on a 1 kg mass; sliding is detected
    /// when |x| exceeds 10 um (20x z_ss). The force then is within 5 % of f_ba = 30 N: the
    /// printed `z_ss = 1.2 f_c / sigma_0` (< f_ba / sigma_0) does not prevent break-away at f_ba
    /// (module doc); the quasi-static value is `breakaway_force_n()` = 30 N.
    #[test]
    fn electric_friction_breakaway_force_within_5_percent_of_f_ba() {
        let p = FrictionParams::default();
        assert_relative_eq!(p.breakaway_force_n(), 30.0, max_relative = 1e-12);
        let mut f_break = None;
        push_mass(
            p,
            1.0,
            1e-5,
            6.0,
            |t| 10.0 * t,
            |_, f, x, _| {
                if x.abs() > 1e-5 {
                    f_break = Some(f);
                    return false;
                }
                true
            },
        );
        let f_break = f_break.expect("the mass must break away");
        println!("break-away detected at {f_break:.3} N (f_ba = 30 N)");
        assert!((f_break - 30.0).abs() < 0.05 * 30.0, "{f_break}");
        // And a stiction-free check: at 0.9 f_ba the mass had not moved 10 um.
        assert!(f_break > 0.9 * p.breakaway_force_n);
    }

    /// Acceptance (steady sliding): at v >> v_s the force tends to f_c + sigma_2 v for a
    /// Dupont-consistent `z_ss_factor = 1` and to the documented 22.03 N + sigma_2 v with the
    /// printed `z_ss_factor = 1.2`; at low v it follows the Stribeck value f_ss(v) + sigma_2 v.
    #[test]
    fn electric_friction_steady_sliding_force() {
        let run = |p: FrictionParams, v: f64| {
            let mut f = FrictionState::new(p);
            let mut force = 0.0;
            // 1 s at 10 us, velocity held: the bristle relaxes in ~f_ss/(sigma_0 v) <= 2 ms.
            for _ in 0..100_000 {
                force = f.step(v, 1e-5);
            }
            force
        };
        let seed = FrictionParams::default();
        let consistent = FrictionParams { z_ss_factor: 1.0, ..seed };
        let v_fast = 0.5; // 10 v_s
        let f_fast = run(consistent, v_fast);
        assert_relative_eq!(f_fast, 20.0 + 10.0 * v_fast, max_relative = 1e-3);
        let f_fast_seed = run(seed, v_fast);
        let documented = 22.03 + 10.0 * v_fast;
        println!("steady sliding at 0.5 m/s: seed z_ss -> {f_fast_seed:.3} N, z_ss = f_c/sigma_0 -> {f_fast:.3} N");
        assert!((f_fast_seed - documented).abs() < 0.01, "{f_fast_seed}");
        assert_relative_eq!(f_fast_seed, seed.steady_sliding_force_n(v_fast), max_relative = 1e-9);
        assert_relative_eq!(run(seed, -v_fast), -f_fast_seed, max_relative = 1e-9);
        for &v in &[3e-4, 0.01, 0.03] {
            let expected = seed.stribeck_force_n(v) + 10.0 * v;
            assert_relative_eq!(run(seed, v), expected, max_relative = 1e-6);
        }
    }
}
