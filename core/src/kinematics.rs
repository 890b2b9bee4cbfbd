//! Inverse kinematics, the Jacobian, forward kinematics and the leg joint angles.
//!
//! The pose `q = (x, y, z, alpha, beta, gamma)` is the position of the tool centre point P in
//! I (m) and the Cardan angles of K (rad, [`crate::rotation`]).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::geometry::Geometry;
use crate::math;
use crate::rotation::{CardanTrig, cardan_angles, cardan_matrix};

/// Why forward kinematics returned no pose.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum FkError {
    /// The tolerance was not reached within the iteration cap.
    #[error("forward kinematics did not converge after {iterations} iterations (leg residual {residual_m:e} m)")]
    NotConverged {
        /// Newton iterations tried.
        iterations: usize,
        /// Largest leg-length residual at the last iterate, in m.
        residual_m: f64,
    },
    /// The kinematic Jacobian is singular at an iterate.
    #[error("singular configuration in forward kinematics after {iterations} iterations (leg residual {residual_m:e} m)")]
    Singular {
        /// Newton iterations done before the singular Jacobian was met.
        iterations: usize,
        /// Largest leg-length residual at that iterate, in m.
        residual_m: f64,
    },
}

/// A pose `(x, y, z, alpha, beta, gamma)` in m and rad.
pub type Pose = Vector6<f64>;

/// Everything inverse kinematics gives for one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegState {
    /// Leg vectors `l_i` from base joint to platform joint, in I, in m.
    pub vectors: [Vector3<f64>; 6],
    /// Leg lengths `L_i = |l_i|`, in m.
    pub lengths_m: Vector6<f64>,
    /// Unit leg directions `l_i / |l_i|` (seed 001 eq. 8).
    pub units: [Vector3<f64>; 6],
    /// The platform's rotation `A_IK` at this pose.
    pub rotation: Matrix3<f64>,
    /// The platform's angular-velocity matrix `H` at this pose ([`crate::rotation`]).
    pub angular_velocity_matrix: Matrix3<f64>,
    /// Sines and cosines of the pose's Cardan angles, for callers that need more of the
    /// rotation's terms at this pose (e.g. the equations of motion).
    pub trig: CardanTrig,
}

/// Universal-joint angles and the axial rotation of one leg, in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointAngles {
    /// Base joint: rotation about the joint's first axis, then its second, in rad.
    pub base_rad: [f64; 2],
    /// Platform joint angles, in rad.
    pub platform_rad: [f64; 2],
    /// Deflection of the leg from the base joint's neutral axis, in rad.
    pub base_deflection_rad: f64,
    /// Deflection of the leg from the platform joint's neutral axis, in rad.
    pub platform_deflection_rad: f64,
    /// Axial rotation `gamma_i` of the leg (upper leg against lower leg), zero in the neutral
    /// pose, in rad.
    pub axial_rad: f64,
}

/// Options of the Newton-Raphson forward kinematics (seed 001 eqs. 4-5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FkOptions {
    /// Stop when the largest leg residual is below this, in m (default: `1e-11`).
    pub tolerance_m: f64,
    /// Iteration cap (default: `30`).
    pub max_iterations: usize,
    /// Reciprocal-condition floor of the Jacobian below which a configuration counts as
    /// singular (default: `1e-9`).
    pub singular_rcond: f64,
}

impl Default for FkOptions {
    fn default() -> Self {
        Self { tolerance_m: 1e-11, max_iterations: 30, singular_rcond: 1e-9 }
    }
}

/// The kinematic model of one hexapod: joint positions and their neutral joint axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Hexapod {
    geometry: Geometry,
    base: [Vector3<f64>; 6],
    /// Platform joints relative to P: `b_i - r_TP`, in K.
    platform: [Vector3<f64>; 6],
    /// Joint frames (columns: first axis, second axis, neutral leg axis) at base (in I) and
    /// platform (in K).
    base_frames: [Matrix3<f64>; 6],
    platform_frames: [Matrix3<f64>; 6],
    neutral: Pose,
    neutral_axial_rad: [f64; 6],
}

impl Hexapod {
    /// Builds the model of a geometry (assumed validated).
    pub fn new(geometry: Geometry) -> Self {
        let (base, plat) = geometry.joints();
        let tcp = Vector3::from(geometry.tcp_offset_m);
        let platform = plat.map(|b| b - tcp);
        let neutral = Pose::new(tcp.x, tcp.y, geometry.neutral_height_m + tcp.z, 0.0, 0.0, 0.0);
        let mut hex = Self {
            geometry,
            base,
            platform,
            base_frames: [Matrix3::identity(); 6],
            platform_frames: [Matrix3::identity(); 6],
            neutral,
            neutral_axial_rad: [0.0; 6],
        };
        let legs = hex.legs(&neutral);
        for i in 0..6 {
            // Joint frames: third column the neutral leg axis, first axis horizontal and
            // tangential to the joint circle, second completing a right-handed frame.
            let n = legs.units[i];
            let t = Vector3::z().cross(&n).normalize();
            let s = n.cross(&t);
            hex.base_frames[i] = Matrix3::from_columns(&[t, s, n]);
            hex.platform_frames[i] = Matrix3::from_columns(&[t, s, n]);
        }
        let angles = hex.joint_angles_raw(&neutral, &legs);
        hex.neutral_axial_rad = angles.map(|a| a.axial_rad);
        hex
    }

    /// The geometry this model was built from.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The neutral pose: platform level at the neutral height.
    pub fn neutral_pose(&self) -> Pose {
        self.neutral
    }

    /// Base joint centres `a_i` in I, in m.
    pub fn base_joints(&self) -> &[Vector3<f64>; 6] {
        &self.base
    }

    /// Platform joint centres relative to P (`b_i - r_TP`), in K, in m.
    pub fn platform_joints(&self) -> &[Vector3<f64>; 6] {
        &self.platform
    }

    /// Inverse kinematics (seed 001 eqs. 1-2, seed 000 eq. 1):
    /// `l_i = r_OP + A_IK (b_i - r_TP) - a_i`, `L_i = |l_i|`.
    #[inline(always)]
    pub fn legs(&self, q: &Pose) -> LegState {
        let r = Vector3::new(q[0], q[1], q[2]);
        let trig = CardanTrig::new(&Vector3::new(q[3], q[4], q[5]));
        let a = trig.matrix();
        let mut vectors = [Vector3::zeros(); 6];
        let mut units = [Vector3::zeros(); 6];
        let mut lengths = Vector6::zeros();
        for i in 0..6 {
            let l = r + a * self.platform[i] - self.base[i];
            let n = l.norm();
            vectors[i] = l;
            lengths[i] = n;
            units[i] = l / n;
        }
        LegState { vectors, lengths_m: lengths, units, rotation: a, angular_velocity_matrix: trig.angular_velocity_matrix(), trig }
    }

    /// Leg lengths only, in m.
    #[inline]
    pub fn leg_lengths(&self, q: &Pose) -> Vector6<f64> {
        self.legs(q).lengths_m
    }

    /// The Jacobian `dL/dq` (6x6; row i is `dL_i/dq`), from the legs of the same pose.
    ///
    /// With `delta l_i = delta r + delta theta_I x A_IK b_i'` and `delta theta_I = A_IK H delta
    /// q_rot` ([`angular_velocity_matrix`]), row i is `[n_i^T, (H^T (b_i' x A_IK^T n_i))^T]`.
    #[inline]
    pub fn jacobian_from(&self, _q: &Pose, legs: &LegState) -> Matrix6<f64> {
        let a = legs.rotation;
        let ht = legs.angular_velocity_matrix.transpose();
        let mut j = Matrix6::zeros();
        for i in 0..6 {
            let n = legs.units[i];
            let rot = ht * self.platform[i].cross(&(a.transpose() * n));
            j.fixed_view_mut::<1, 3>(i, 0).copy_from(&n.transpose());
            j.fixed_view_mut::<1, 3>(i, 3).copy_from(&rot.transpose());
        }
        j
    }

    /// The Jacobian `dL/dq` at a pose.
    #[inline]
    pub fn jacobian(&self, q: &Pose) -> Matrix6<f64> {
        self.jacobian_from(q, &self.legs(q))
    }

    /// Forward kinematics by Newton-Raphson (seed 001 eqs. 4-5): solves `L(q) = lengths`
    /// starting from `guess` (the previous sample's pose when warm-started).
    ///
    /// # Errors
    /// [`FkError::Singular`] when the Jacobian at an iterate is singular (reciprocal
    /// condition below [`FkOptions::singular_rcond`]), [`FkError::NotConverged`] when the
    /// tolerance is not reached within the cap (e.g. unreachable leg lengths). Never returns
    /// a pose that does not meet the tolerance.
    #[inline]
    pub fn forward(&self, lengths_m: &Vector6<f64>, guess: &Pose, opts: &FkOptions) -> Result<(Pose, usize), FkError> {
        self.forward_warm(lengths_m, guess, &mut self.legs(guess), opts)
    }

    /// [`Hexapod::forward`] for a caller that holds the inverse kinematics `legs` of `guess`
    /// (`self.legs(guess)`, e.g. the previous sample's result): on success `legs` holds that
    /// of the returned pose, so a warm-started sequence computes each once (on error, that of
    /// the last iterate).
    ///
    /// # Errors
    /// As [`Hexapod::forward`].
    #[inline]
    pub fn forward_warm(
        &self,
        lengths_m: &Vector6<f64>,
        guess: &Pose,
        legs: &mut LegState,
        opts: &FkOptions,
    ) -> Result<(Pose, usize), FkError> {
        let mut q = *guess;
        let mut residual_m = f64::INFINITY;
        for it in 0..=opts.max_iterations {
            if it > 0 {
                *legs = self.legs(&q);
            }
            let phi = legs.lengths_m - lengths_m;
            residual_m = phi.amax();
            if !residual_m.is_finite() {
                break;
            }
            if residual_m <= opts.tolerance_m {
                return Ok((q, it));
            }
            if it == opts.max_iterations {
                break;
            }
            let j = self.jacobian_from(&q, legs);
            let lu = j.lu();
            let u = lu.u();
            let (mut dmin, mut dmax) = (f64::INFINITY, 0.0f64);
            for k in 0..6 {
                let d = u[(k, k)].abs();
                dmin = dmin.min(d);
                dmax = dmax.max(d);
            }
            if dmin.is_nan() || dmin <= opts.singular_rcond * dmax {
                return Err(FkError::Singular { iterations: it, residual_m });
            }
            let Some(delta) = lu.solve(&phi) else {
                return Err(FkError::Singular { iterations: it, residual_m });
            };
            q -= delta;
        }
        Err(FkError::NotConverged { iterations: opts.max_iterations, residual_m })
    }

    /// Universal-joint angles, deflections and the axial leg rotation `gamma_i` at a pose.
    pub fn joint_angles(&self, q: &Pose) -> [JointAngles; 6] {
        let legs = self.legs(q);
        let mut out = self.joint_angles_raw(q, &legs);
        for (o, n) in out.iter_mut().zip(self.neutral_axial_rad) {
            o.axial_rad = wrap_pi(o.axial_rad - n);
        }
        out
    }

    fn joint_angles_raw(&self, q: &Pose, legs: &LegState) -> [JointAngles; 6] {
        let a = cardan_matrix(&Vector3::new(q[3], q[4], q[5]));
        let mut out = [JointAngles::default(); 6];
        for i in 0..6 {
            let n = legs.units[i];
            // Base joint: leg direction in the joint frame, decomposed as R_x(a1) R_y(a2) e_z.
            let fb = self.base_frames[i];
            let nb = fb.transpose() * n;
            let (b1, b2) = (math::atan2(-nb.y, nb.z), math::asin(nb.x.clamp(-1.0, 1.0)));
            let fp = a * self.platform_frames[i];
            let np = fp.transpose() * n;
            let (p1, p2) = (math::atan2(-np.y, np.z), math::asin(np.x.clamp(-1.0, 1.0)));
            // Lower leg frame = base frame R_x(b1) R_y(b2); upper leg frame = platform frame
            // R_x(p1) R_y(p2); both have n as third axis. The axial rotation is the angle
            // between their first axes about n.
            let lower = fb * cardan_matrix(&Vector3::new(b1, b2, 0.0));
            let upper = fp * cardan_matrix(&Vector3::new(p1, p2, 0.0));
            let (xl, xu) = (lower.column(0).into_owned(), upper.column(0).into_owned());
            let axial = math::atan2(xl.cross(&xu).dot(&n), xl.dot(&xu));
            out[i] = JointAngles {
                base_rad: [b1, b2],
                platform_rad: [p1, p2],
                base_deflection_rad: math::atan2(nb.xy().norm(), nb.z),
                platform_deflection_rad: math::atan2(np.xy().norm(), np.z),
                axial_rad: axial,
            };
        }
        out
    }

    /// Cardan angles of a rotation matrix, for callers that hold matrices.
    pub fn angles_of(r: &Matrix3<f64>) -> Vector3<f64> {
        cardan_angles(r)
    }
}

/// Screw-nut rotation of a leg (seed 000 eq. 2): `alpha_dr = 2 pi (L - L_0) / h - gamma`,
/// with the screw lead `h` (m per turn), the zero-position length `L_0` (m) and the leg's
/// axial rotation `gamma` (rad).
pub fn screw_nut_angle_rad(length_m: f64, zero_length_m: f64, lead_m: f64, axial_rad: f64) -> f64 {
    2.0 * core::f64::consts::PI * (length_m - zero_length_m) / lead_m - axial_rad
}

fn wrap_pi(x: f64) -> f64 {
    let t = core::f64::consts::TAU;
    x - t * math::floor((x + core::f64::consts::PI) / t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    fn hex() -> Hexapod {
        Hexapod::new(Geometry::default())
    }

    fn pose_in_workspace() -> impl Strategy<Value = Pose> {
        (-0.03f64..0.03, -0.03f64..0.03, -0.03f64..0.03, -0.08f64..0.08, -0.08f64..0.08, -0.15f64..0.15)
            .prop_map(|(x, y, z, a, b, g)| Pose::new(x, y, 0.4 + z, a, b, g))
    }

    #[test]
    fn neutral_leg_length_is_hand_checkable() {
        // Leg 0: platform joint at azimuth -d_p on r = 0.15, base joint at -60 deg + d_b on
        // r = 0.2, 0.4 m below.
        let g = Geometry::default();
        let dp = (0.025f64 / 0.15).asin();
        let db = (0.025f64 / 0.2).asin();
        let b = Vector3::new(0.15 * (-dp).cos(), 0.15 * (-dp).sin(), 0.4);
        let t = -core::f64::consts::FRAC_PI_3 + db;
        let a = Vector3::new(0.2 * t.cos(), 0.2 * t.sin(), 0.0);
        let l = hex().leg_lengths(&Hexapod::new(g).neutral_pose());
        for i in 0..6 {
            assert_relative_eq!(l[i], (b - a).norm(), epsilon = 1e-14);
        }
    }

    #[test]
    fn screw_angle_is_one_turn_per_lead() {
        assert_relative_eq!(screw_nut_angle_rad(0.405, 0.4, 0.005, 0.0), core::f64::consts::TAU, epsilon = 1e-12);
        assert_relative_eq!(screw_nut_angle_rad(0.4, 0.4, 0.005, 0.1), -0.1, epsilon = 1e-15);
    }

    #[test]
    fn fk_reports_a_singular_configuration() {
        // Platform in the base plane: every leg is horizontal, dL/dz = 0 for all legs.
        let h = hex();
        let flat = Pose::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let target = h.leg_lengths(&flat) + Vector6::repeat(1e-3);
        let err = h.forward(&target, &flat, &FkOptions::default()).unwrap_err();
        assert!(matches!(err, FkError::Singular { .. }), "{err:?}");
    }

    #[test]
    fn fk_reports_unreachable_lengths() {
        let h = hex();
        // Legs far shorter than the distance between the joint circles' radii: no pose.
        let target = Vector6::repeat(0.01);
        let err = h.forward(&target, &h.neutral_pose(), &FkOptions::default()).unwrap_err();
        assert!(matches!(err, FkError::NotConverged { .. } | FkError::Singular { .. }), "{err:?}");
    }

    #[test]
    fn neutral_joint_angles_are_zero() {
        let h = hex();
        for j in h.joint_angles(&h.neutral_pose()) {
            assert!(j.base_deflection_rad.abs() < 1e-12 && j.platform_deflection_rad.abs() < 1e-12);
            assert!(j.axial_rad.abs() < 1e-12);
        }
    }

    #[test]
    fn yawing_the_platform_twists_the_legs() {
        let h = hex();
        let q = Pose::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.1);
        let a = h.joint_angles(&q);
        assert!(a.iter().all(|j| j.axial_rad.abs() > 1e-4 && j.axial_rad.abs() < 0.2));
    }

    proptest! {
        #[test]
        fn ik_fk_round_trip(q in pose_in_workspace()) {
            let h = hex();
            let l = h.leg_lengths(&q);
            let (back, _) = h.forward(&l, &h.neutral_pose(), &FkOptions { tolerance_m: 1e-13, ..FkOptions::default() }).unwrap();
            prop_assert!((back.fixed_rows::<3>(0) - q.fixed_rows::<3>(0)).amax() < 1e-9);
            prop_assert!((back.fixed_rows::<3>(3) - q.fixed_rows::<3>(3)).amax() < 1e-9);
        }

        #[test]
        fn warm_start_converges_in_few_iterations(q in pose_in_workspace(), d in -1e-4f64..1e-4) {
            let h = hex();
            let mut q1 = q;
            q1[2] += d;
            q1[4] += d;
            let (_, it) = h.forward(&h.leg_lengths(&q1), &q, &FkOptions { tolerance_m: 1e-10, ..FkOptions::default() }).unwrap();
            prop_assert!(it <= 3, "{it} iterations");
        }

        #[test]
        fn jacobian_matches_finite_differences(q in pose_in_workspace()) {
            let h = hex();
            let j = h.jacobian(&q);
            let e = 1e-6;
            for k in 0..6 {
                let mut qp = q;
                let mut qm = q;
                qp[k] += e;
                qm[k] -= e;
                let col = (h.leg_lengths(&qp) - h.leg_lengths(&qm)) / (2.0 * e);
                prop_assert!((col - j.column(k)).amax() < 1e-8, "column {k}");
            }
        }
    }
}
