//! Cardan angles and the rotation of the platform frame K relative to the base frame I.
//!
//! Seed 001 eq. 3: `A_IK = A_KI^T = (A_gamma A_beta A_alpha)^T`, with the elementary
//! (passive) rotations `A_alpha`, `A_beta`, `A_gamma` about x, y and z. Written with active
//! rotation matrices this is `A_IK = R_x(alpha) R_y(beta) R_z(gamma)`: the x-y'-z'' Cardan
//! sequence. The same convention serves the relative orientation of a loose body B to K.

use nalgebra::{Matrix3, Vector3};

use crate::math;

/// Sines and cosines of a set of Cardan angles, computed once and shared by the rotation
/// matrix, the angular-velocity matrix and its derivative term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CardanTrig {
    sa: f64,
    ca: f64,
    sb: f64,
    cb: f64,
    sg: f64,
    cg: f64,
}

impl CardanTrig {
    /// The trigonometry of angles `(alpha, beta, gamma)` in radians.
    #[inline]
    pub fn new(angles_rad: &Vector3<f64>) -> Self {
        let (sa, ca) = math::sin_cos(angles_rad.x);
        let (sb, cb) = math::sin_cos(angles_rad.y);
        let (sg, cg) = math::sin_cos(angles_rad.z);
        Self { sa, ca, sb, cb, sg, cg }
    }

    /// The rotation matrix `A_IK` (K to I) (seed 001 eq. 3).
    #[inline]
    pub fn matrix(&self) -> Matrix3<f64> {
        let CardanTrig { sa, ca, sb, cb, sg, cg } = *self;
        // R_x(a) R_y(b) R_z(g), multiplied out.
        Matrix3::new(
            cb * cg,
            -cb * sg,
            sb,
            ca * sg + sa * sb * cg,
            ca * cg - sa * sb * sg,
            -sa * cb,
            sa * sg - ca * sb * cg,
            sa * cg + ca * sb * sg,
            ca * cb,
        )
    }

    /// `H` with `omega_K = H angles'` (the derivative of eq. 3).
    #[inline]
    pub fn angular_velocity_matrix(&self) -> Matrix3<f64> {
        let CardanTrig { sb, cb, sg, cg, .. } = *self;
        Matrix3::new(cb * cg, sg, 0.0, -cb * sg, cg, 0.0, sb, 0.0, 1.0)
    }

    /// `H^-1` in closed form (`det H = cos beta`), or `None` at gimbal lock (`cos beta = 0`).
    #[inline]
    pub fn angular_velocity_matrix_inverse(&self) -> Option<Matrix3<f64>> {
        let CardanTrig { sb, cb, sg, cg, .. } = *self;
        if cb.abs() < 1e-12 {
            return None;
        }
        let ic = 1.0 / cb;
        Some(Matrix3::new(cg * ic, -sg * ic, 0.0, sg, cg, 0.0, -sb * cg * ic, sb * sg * ic, 1.0))
    }

    /// `H' angles'` for the given rates.
    #[inline]
    pub fn angular_velocity_bias(&self, rates: &Vector3<f64>) -> Vector3<f64> {
        let CardanTrig { sb, cb, sg, cg, .. } = *self;
        let (da, db, dg) = (rates.x, rates.y, rates.z);
        Vector3::new(-sb * cg * db * da + dg * (-cb * sg * da + cg * db), sb * sg * db * da + dg * (-cb * cg * da - sg * db), cb * db * da)
    }
}

/// The rotation matrix `A_IK` (K to I) for Cardan angles `(alpha, beta, gamma)` in radians
/// (seed 001 eq. 3).
#[inline]
pub fn cardan_matrix(angles_rad: &Vector3<f64>) -> Matrix3<f64> {
    CardanTrig::new(angles_rad).matrix()
}

/// The matrix `H` with `omega_K = H(angles) * angles'`: the angular velocity of K expressed in
/// K from the Cardan angle rates (follows from eq. 3 by differentiation).
#[inline]
pub fn angular_velocity_matrix(angles_rad: &Vector3<f64>) -> Matrix3<f64> {
    CardanTrig::new(angles_rad).angular_velocity_matrix()
}

/// `H'(angles) * rates`: the part of the angular acceleration in K that comes from the
/// changing `H` (the velocity-product term needed by the equations of motion).
#[inline]
pub fn angular_velocity_bias(angles_rad: &Vector3<f64>, rates: &Vector3<f64>) -> Vector3<f64> {
    CardanTrig::new(angles_rad).angular_velocity_bias(rates)
}

/// Cardan angles `(alpha, beta, gamma)` of a rotation matrix `A_IK`; the inverse of
/// [`cardan_matrix`] for `|beta| < pi/2`.
#[inline]
pub fn cardan_angles(r: &Matrix3<f64>) -> Vector3<f64> {
    let beta = math::asin(r[(0, 2)].clamp(-1.0, 1.0));
    let alpha = math::atan2(-r[(1, 2)], r[(2, 2)]);
    let gamma = math::atan2(-r[(0, 1)], r[(0, 0)]);
    Vector3::new(alpha, beta, gamma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    #[test]
    fn quarter_turn_about_z_maps_x_to_y() {
        let r = cardan_matrix(&Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2));
        assert_relative_eq!(r * Vector3::x(), Vector3::y(), epsilon = 1e-15);
    }

    proptest! {
        #[test]
        fn matrix_is_the_x_y_z_product(a in -1.5f64..1.5, b in -1.5f64..1.5, g in -3.0f64..3.0) {
            let expect = Rotation3::from_axis_angle(&Vector3::x_axis(), a)
                * Rotation3::from_axis_angle(&Vector3::y_axis(), b)
                * Rotation3::from_axis_angle(&Vector3::z_axis(), g);
            let r = cardan_matrix(&Vector3::new(a, b, g));
            prop_assert!((r - expect.matrix()).abs().max() < 1e-14);
        }

        #[test]
        fn angles_round_trip(a in -3.0f64..3.0, b in -1.5f64..1.5, g in -3.0f64..3.0) {
            let q = Vector3::new(a, b, g);
            let back = cardan_angles(&cardan_matrix(&q));
            prop_assert!((back - q).abs().max() < 1e-9);
        }

        #[test]
        fn h_matches_finite_difference_angular_velocity(
            a in -1.0f64..1.0, b in -1.0f64..1.0, g in -1.0f64..1.0,
            da in -1.0f64..1.0, db in -1.0f64..1.0, dg in -1.0f64..1.0,
        ) {
            let q = Vector3::new(a, b, g);
            let dq = Vector3::new(da, db, dg);
            let h = 1e-6;
            let r0 = cardan_matrix(&(q - dq * h));
            let r1 = cardan_matrix(&(q + dq * h));
            let rdot = (r1 - r0) / (2.0 * h);
            // R^T R' = [omega_K]x
            let w = cardan_matrix(&q).transpose() * rdot;
            let omega = Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            prop_assert!((omega - angular_velocity_matrix(&q) * dq).abs().max() < 1e-8);
        }

        #[test]
        fn closed_form_inverse_of_h(a in -3.0f64..3.0, b in -1.5f64..1.5, g in -3.0f64..3.0) {
            let trig = CardanTrig::new(&Vector3::new(a, b, g));
            let inv = trig.angular_velocity_matrix_inverse().unwrap();
            let expect = trig.angular_velocity_matrix().try_inverse().unwrap();
            prop_assert!((inv - expect).abs().max() < 1e-9 * (1.0 + expect.abs().max()));
        }

        #[test]
        fn bias_is_the_derivative_of_h_times_rates(
            a in -1.0f64..1.0, b in -1.0f64..1.0, g in -1.0f64..1.0,
            da in -1.0f64..1.0, db in -1.0f64..1.0, dg in -1.0f64..1.0,
        ) {
            let q = Vector3::new(a, b, g);
            let dq = Vector3::new(da, db, dg);
            let h = 1e-6;
            let hd = (angular_velocity_matrix(&(q + dq * h)) - angular_velocity_matrix(&(q - dq * h))) / (2.0 * h);
            prop_assert!((hd * dq - angular_velocity_bias(&q, &dq)).abs().max() < 1e-8);
        }
    }
}
