//! The centre spring of the muscle hexapod (seed 001 eqs. 9-10).

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

/// Centre spring: potential `V = 1/2 d^T K d` (seed 001 eq. 9) about its unloaded pose
/// `q_free`, `d = q - q_free`, plus an optional stiffening term `1/4 k3 d^4` per DOF. The seed
/// calls the spring "highly nonlinear and not well specified": every number is configurable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CentreSpring {
    /// Diagonal of `K` for (x, y, z, roll, pitch, yaw), in N/m and N m/rad (default:
    /// `[5000, 5000, 10000, 3000, 3000, 100]`; the pneumatic `damped-servo` preset:
    /// `[5000, 5000, 30000, 300, 300, 100]`).
    pub stiffness: [f64; 6],
    /// Cubic stiffening `k3` per DOF, in N/m^3 and N m/rad^3 (default: all `0`, linear).
    pub cubic_stiffness: [f64; 6],
    /// Push of the spring along z in the neutral pose, in N (default: `2100`); it balances
    /// the muscles' pretension and the weight. Sets `q_free = neutral + preload / k_z`.
    pub preload_n: f64,
}

impl Default for CentreSpring {
    fn default() -> Self {
        Self { stiffness: [5000.0, 5000.0, 10000.0, 3000.0, 3000.0, 100.0], cubic_stiffness: [0.0; 6], preload_n: 2100.0 }
    }
}

impl CentreSpring {
    /// The unloaded pose for a neutral pose.
    pub fn free_pose(&self, neutral: &Vector6<f64>) -> Vector6<f64> {
        let mut q = *neutral;
        q[2] += self.preload_n / self.stiffness[2];
        q
    }

    /// Generalized force `Q = -(dV/dq)^T` (seed 001 eq. 10) at pose `q`.
    pub fn force(&self, q: &Vector6<f64>, q_free: &Vector6<f64>) -> Vector6<f64> {
        Vector6::from_fn(|i, _| {
            let d = q[i] - q_free[i];
            -self.stiffness[i] * d - self.cubic_stiffness[i] * d * d * d
        })
    }

    /// Potential energy, in J.
    pub fn energy(&self, q: &Vector6<f64>, q_free: &Vector6<f64>) -> f64 {
        (0..6)
            .map(|i| {
                let d = q[i] - q_free[i];
                0.5 * self.stiffness[i] * d * d + 0.25 * self.cubic_stiffness[i] * d.powi(4)
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn pushes_with_its_preload_at_neutral() {
        let s = CentreSpring::default();
        let n = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let f = s.force(&n, &s.free_pose(&n));
        assert_relative_eq!(f[2], 2100.0, epsilon = 1e-9);
    }

    #[test]
    fn force_is_minus_the_energy_gradient() {
        let s = CentreSpring { cubic_stiffness: [1e6, 0.0, 2e7, 5.0, 0.0, 1.0], ..CentreSpring::default() };
        let free = Vector6::new(0.0, 0.0, 0.47, 0.0, 0.0, 0.0);
        let q = Vector6::new(0.01, -0.02, 0.41, 0.05, -0.03, 0.1);
        let f = s.force(&q, &free);
        for i in 0..6 {
            let mut a = q;
            let mut b = q;
            a[i] += 1e-7;
            b[i] -= 1e-7;
            let g = (s.energy(&a, &free) - s.energy(&b, &free)) / 2e-7;
            assert_relative_eq!(f[i], -g, max_relative = 1e-5, epsilon = 1e-6);
        }
    }
}
