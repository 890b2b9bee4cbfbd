//! Equations of motion of the platform with body P and the loose bodies B (seed 001).
//!
//! Minimal coordinates (seed 001, after eq. 12): the platform pose
//! `q_p = (x, y, z, alpha, beta, gamma)` of P, and per loose part the pose of B relative to
//! its mount on P, `q_k = (u, v, w, theta, rho, varphi)`: translation in K and Cardan angles
//! from K to B. The seed's 12-DOF system is one part; each further part adds six DOF.
//!
//! The equations are assembled by the projection equation (seed 001 eq. 6): for each body,
//! the Jacobian `J` of its centre-of-gravity velocity (in K) and angular velocity (in its own
//! frame) with respect to `q'` projects Newton-Euler into the minimal space,
//! `M(q) = sum J^T D J`, `g(q, q') = sum J^T (D J' q' + gyroscopic)`, giving eq. 13:
//! `M(q) q'' + g(q, q') = Q`, where `Q` holds gravity, the mount springs and Rayleigh damping
//! of B (eqs. 11-12) and the external generalized forces on the platform (legs, centre
//! spring; eqs. 7-10), passed in by the bench.
//!
//! The mass matrix has arrow structure (each part couples only to the platform), so it is
//! solved by block elimination ([`Mechanics::accelerations`]); the platform block
//! `J0^T D J0` is solved through its block-triangular factor `J0`; no heap allocation.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

use crate::kinematics::LegState;
use crate::payload::{MAX_LOOSE_PARTS, MassProperties};
use crate::rotation::{CardanTrig, angular_velocity_matrix, cardan_matrix};

/// Standard gravity, in m/s^2.
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

/// One loose part as the mechanics sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartModel {
    /// Mount point: B's centre of gravity with the mount unloaded, in K relative to P, in m.
    pub mount_m: Vector3<f64>,
    /// Mass of B, in kg.
    pub mass_kg: f64,
    /// Inertia of B about its centre of gravity in B's frame, in kg m^2.
    pub inertia_kg_m2: Matrix3<f64>,
    /// Mount stiffness per relative DOF (diagonal of `K_B`), N/m and N m/rad.
    pub stiffness: Vector6<f64>,
    /// Rayleigh damping per relative DOF (seed 001 eq. 11), N s/m and N m s/rad.
    pub damping: Vector6<f64>,
    /// Clearance of the translational DOFs, in m (0: linear mount).
    pub gap_m: f64,
}

impl PartModel {
    /// The part as a rigid body fixed at its mount (for merging into P).
    pub fn rigid_mass(&self) -> MassProperties {
        MassProperties { mass_kg: self.mass_kg, cog_m: self.mount_m, inertia_kg_m2: self.inertia_kg_m2 }
    }

    /// Generalized mount force on B's relative coordinates (seed 001 eqs. 10-12, with the
    /// optional clearance): `-K_B q - R_B'`, piecewise linear when a gap is set.
    pub fn mount_force(&self, q: &Vector6<f64>, qd: &Vector6<f64>) -> Vector6<f64> {
        let mut f = Vector6::zeros();
        for j in 0..6 {
            let (x, engaged) = self.engagement(j, q[j]);
            if engaged {
                f[j] = -self.stiffness[j] * x - self.damping[j] * qd[j];
            }
        }
        f
    }

    /// Potential energy stored in the mount, in J.
    pub fn mount_energy(&self, q: &Vector6<f64>) -> f64 {
        (0..6)
            .map(|j| {
                let (x, engaged) = self.engagement(j, q[j]);
                if engaged { 0.5 * self.stiffness[j] * x * x } else { 0.0 }
            })
            .sum()
    }

    /// Spring deflection of DOF `j` beyond the clearance, and whether the spring is engaged.
    fn engagement(&self, j: usize, x: f64) -> (f64, bool) {
        if j < 3 && self.gap_m > 0.0 {
            let e = x.abs() - self.gap_m;
            if e > 0.0 { (e * x.signum(), true) } else { (0.0, false) }
        } else {
            (x, true)
        }
    }

    /// Static deflection of the mount under gravity `g_k` (in K), solved per DOF.
    pub fn static_deflection(&self, gravity_k: &Vector3<f64>) -> Vector6<f64> {
        let mut q = Vector6::zeros();
        for j in 0..3 {
            let f = self.mass_kg * gravity_k[j];
            let x = f / self.stiffness[j];
            q[j] = if self.gap_m > 0.0 && f != 0.0 { x + self.gap_m * f.signum() } else { x };
        }
        q
    }
}

/// Position and velocity of one part's relative coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PartState {
    /// `(u, v, w, theta, rho, varphi)`, m and rad.
    pub q: Vector6<f64>,
    /// Their time derivatives.
    pub qd: Vector6<f64>,
}

/// The mechanical state: platform pose and rate, and every part's relative state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MechState {
    /// Platform pose `q_p` (m, rad).
    pub q: Vector6<f64>,
    /// Its time derivative.
    pub qd: Vector6<f64>,
    /// Loose parts (entries beyond the model's part count are unused).
    pub parts: [PartState; MAX_LOOSE_PARTS],
}

/// Accelerations from the equations of motion.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MechAccel {
    /// `q_p''`.
    pub qdd: Vector6<f64>,
    /// Every part's `q_k''` (zero for rigid parts).
    pub parts: [Vector6<f64>; MAX_LOOSE_PARTS],
}

/// The multibody model: platform with P, and up to [`MAX_LOOSE_PARTS`] parts.
#[derive(Debug, Clone, PartialEq)]
pub struct Mechanics {
    /// Plate plus body P, in K relative to P.
    carrier: MassProperties,
    parts: [PartModel; MAX_LOOSE_PARTS],
    n_parts: usize,
    loose: [bool; MAX_LOOSE_PARTS],
    /// The composite rigid body: carrier plus every part that is currently rigid.
    body0: MassProperties,
    /// Inverse of each part's inertia tensor (constant in its own frame).
    inertia_inv: [Matrix3<f64>; MAX_LOOSE_PARTS],
    /// Inverse of the composite's inertia tensor about its centre of gravity (in K).
    body0_inertia_inv: Matrix3<f64>,
    gravity: Vector3<f64>,
}

struct Kin {
    trig: CardanTrig,
    r_t: Matrix3<f64>,
    h: Matrix3<f64>,
    omega: Vector3<f64>,
    hdot_rates: Vector3<f64>,
    gravity_k: Vector3<f64>,
}

/// What the block elimination keeps of a loose part between its two passes:
/// `(J_Bp, D_B^-1 (net + w), H_B^-1)`.
type PartTerms = (Matrix6<f64>, Vector6<f64>, Matrix3<f64>);

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

fn blocks(a: &Matrix3<f64>, b: &Matrix3<f64>, c: &Matrix3<f64>, d: &Matrix3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(a);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(b);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(c);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(d);
    m
}

fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

impl Mechanics {
    /// A model of the carrier (plate plus P, relative to P in K) and the parts, all loose
    /// (use [`Mechanics::set_loose`] to hold some rigid). `gravity_m_s2` is in I.
    ///
    /// # Panics
    /// If more than [`MAX_LOOSE_PARTS`] parts are given (validated job specs never are).
    pub fn new(carrier: MassProperties, parts: &[PartModel], gravity_m_s2: Vector3<f64>) -> Self {
        assert!(parts.len() <= MAX_LOOSE_PARTS, "at most {MAX_LOOSE_PARTS} loose parts");
        let mut arr = [PartModel {
            mount_m: Vector3::zeros(),
            mass_kg: 0.0,
            inertia_kg_m2: Matrix3::zeros(),
            stiffness: Vector6::zeros(),
            damping: Vector6::zeros(),
            gap_m: 0.0,
        }; MAX_LOOSE_PARTS];
        arr[..parts.len()].copy_from_slice(parts);
        let inertia_inv = arr.map(|p| p.inertia_kg_m2.try_inverse().unwrap_or_else(Matrix3::zeros));
        let mut m = Self {
            carrier,
            parts: arr,
            n_parts: parts.len(),
            loose: [false; MAX_LOOSE_PARTS],
            body0: carrier,
            inertia_inv,
            body0_inertia_inv: Matrix3::zeros(),
            gravity: gravity_m_s2,
        };
        for k in 0..parts.len() {
            m.loose[k] = true;
        }
        m.rebuild();
        m
    }

    fn rebuild(&mut self) {
        let mut b = self.carrier;
        for k in 0..self.n_parts {
            if !self.loose[k] {
                b = b.merge(&self.parts[k].rigid_mass());
            }
        }
        self.body0 = b;
        self.body0_inertia_inv = b.inertia_kg_m2.try_inverse().unwrap_or_else(Matrix3::zeros);
    }

    /// Makes part `k` loose or rigid (merged into P exactly). A part made rigid should have
    /// its relative state at rest at zero; the caller owns the state.
    pub fn set_loose(&mut self, k: usize, loose: bool) {
        if self.loose[k] != loose {
            self.loose[k] = loose;
            self.rebuild();
        }
    }

    /// Whether part `k` is currently loose.
    pub fn is_loose(&self, k: usize) -> bool {
        self.loose[k]
    }

    /// Number of parts in the model.
    pub fn part_count(&self) -> usize {
        self.n_parts
    }

    /// Part `k`'s model.
    pub fn part(&self, k: usize) -> &PartModel {
        &self.parts[k]
    }

    /// The composite rigid body (carrier plus rigid parts).
    pub fn rigid_body(&self) -> &MassProperties {
        &self.body0
    }

    /// Total mass of everything the platform carries, in kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.carrier.mass_kg + self.parts[..self.n_parts].iter().map(|p| p.mass_kg).sum::<f64>()
    }

    /// Gravity in I, m/s^2.
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    fn kin(&self, q: &Vector6<f64>, qd: &Vector6<f64>) -> Kin {
        let trig = CardanTrig::new(&Vector3::new(q[3], q[4], q[5]));
        self.kin_from(&trig, &trig.matrix(), &trig.angular_velocity_matrix(), qd)
    }

    /// The platform's kinematic terms from the trigonometry, rotation `A_IK` and `H` of its
    /// Cardan angles (all at the same pose) and its rates.
    fn kin_from(&self, trig: &CardanTrig, rotation: &Matrix3<f64>, h: &Matrix3<f64>, qd: &Vector6<f64>) -> Kin {
        let rates = Vector3::new(qd[3], qd[4], qd[5]);
        let r_t = rotation.transpose();
        Kin { trig: *trig, r_t, h: *h, omega: h * rates, hdot_rates: trig.angular_velocity_bias(&rates), gravity_k: r_t * self.gravity }
    }

    /// The block `B = -[c]x H` of the rigid composite's Jacobian `J0 = [[R^T, B], [0, H]]`
    /// (centre-of-gravity velocity in K and angular velocity from `q'`).
    fn cog_block(&self, k: &Kin) -> Matrix3<f64> {
        -skew(&self.body0.cog_m) * k.h
    }

    /// Platform block of the rigid composite: mass matrix and `Q_gravity - g` (eq. 13 terms).
    fn rigid_terms(&self, k: &Kin) -> (Matrix6<f64>, Vector6<f64>) {
        let b = &self.body0;
        let (m, th) = (b.mass_kg, &b.inertia_kg_m2);
        // M = J0^T diag(m I, Theta) J0 by blocks.
        let bm = self.cog_block(k);
        let top_right = k.r_t.transpose() * bm * m;
        let mpp =
            blocks(&(Matrix3::identity() * m), &top_right, &top_right.transpose(), &(bm.transpose() * bm * m + k.h.transpose() * th * k.h));
        (mpp, self.rigid_force(k, &bm))
    }

    /// `Q_gravity - g` of the rigid composite (eq. 13 terms), given `B` ([`Mechanics::cog_block`]).
    fn rigid_force(&self, k: &Kin, bm: &Matrix3<f64>) -> Vector6<f64> {
        let b = &self.body0;
        let (m, c, th) = (b.mass_kg, b.cog_m, &b.inertia_kg_m2);
        let j0 = blocks(&k.r_t, bm, &Matrix3::zeros(), &k.h);
        let w = k.omega;
        let bias = stack(&(m * (w.cross(&w.cross(&c)) + k.hdot_rates.cross(&c))), &(th * k.hdot_rates + w.cross(&(th * w))));
        let grav = stack(&(m * k.gravity_k), &Vector3::zeros());
        j0.transpose() * (grav - bias)
    }

    /// Solves `M x = f` for the rigid composite's mass matrix of [`Mechanics::rigid_terms`]
    /// without forming it: `M = J0^T D J0` with `D = diag(m I, Theta)` and `J0` block upper
    /// triangular (`R^T` orthogonal, `H` inverted in closed form), so
    /// `x = J0^-1 D^-1 J0^-T f` by 3x3 blocks. The same linear system as a factorization of
    /// `M`, at a fraction of the cost.
    ///
    /// # Panics
    /// At gimbal lock of the platform's Cardan angles (`cos beta = 0`), where `M` is singular.
    fn solve_rigid_mass(&self, k: &Kin, bm: &Matrix3<f64>, f: &Vector6<f64>) -> Vector6<f64> {
        let h_inv = k.trig.angular_velocity_matrix_inverse().expect("platform Cardan angles away from gimbal lock");
        let (f_t, f_r) = (Vector3::new(f[0], f[1], f[2]), Vector3::new(f[3], f[4], f[5]));
        // J0^T y = f.
        let y_t = k.r_t * f_t;
        let y_r = h_inv.transpose() * (f_r - bm.transpose() * y_t);
        // D z = y.
        let z_t = y_t / self.body0.mass_kg;
        let z_r = self.body0_inertia_inv * y_r;
        // J0 x = z.
        let x_r = h_inv * z_r;
        let x_t = k.r_t.transpose() * (z_t - bm * x_r);
        stack(&x_t, &x_r)
    }

    /// The accelerations for a state and the external generalized force on the platform
    /// coordinates `q_ext` (legs, centre spring, ...).
    ///
    /// Block elimination of the arrow-structured eq. 13: a part's relative coordinates map
    /// one-to-one onto its twist (`J_Bk` is square and invertible), so its Schur complement
    /// `M_pk M_kk^-1 M_kp` equals its own contribution `J_Bp^T D_B J_Bp` to `M_pp` and the two
    /// cancel: the platform feels a loose part only through its mount,
    /// `Q_p = -J_Bp^T J_Bk^-T Q_k`, and the part's accelerations follow from Newton-Euler,
    /// `q_k'' = J_Bk^-1 (D_B^-1 (Q_gravity - g + J_Bk^-T Q_k) - J_Bp q_p'')`. This is the same
    /// linear system solved exactly, at a fraction of the cost.
    pub fn accelerations(&self, s: &MechState, q_ext: &Vector6<f64>) -> MechAccel {
        self.accelerations_from(self.kin(&s.q, &s.qd), s, q_ext)
    }

    /// [`Mechanics::accelerations`] for a caller that already holds the inverse kinematics of
    /// the platform pose `s.q` (its rotation, `H` and their trigonometry are reused).
    pub fn accelerations_with_legs(&self, s: &MechState, q_ext: &Vector6<f64>, legs: &LegState) -> MechAccel {
        self.accelerations_from(self.kin_from(&legs.trig, &legs.rotation, &legs.angular_velocity_matrix, &s.qd), s, q_ext)
    }

    fn accelerations_from(&self, k: Kin, s: &MechState, q_ext: &Vector6<f64>) -> MechAccel {
        let bm = self.cog_block(&k);
        let mut fp = self.rigid_force(&k, &bm) + q_ext;
        let mut out = MechAccel::default();
        // Per loose part; `None` slots are never written.
        let mut keep: [Option<PartTerms>; MAX_LOOSE_PARTS] = [None; MAX_LOOSE_PARTS];
        for p in 0..self.n_parts {
            if !self.loose[p] {
                continue;
            }
            let part = &self.parts[p];
            let ps = &s.parts[p];
            let rho = Vector3::new(ps.q[0], ps.q[1], ps.q[2]);
            let rhod = Vector3::new(ps.qd[0], ps.qd[1], ps.qd[2]);
            let psi = Vector3::new(ps.q[3], ps.q[4], ps.q[5]);
            let psid = Vector3::new(ps.qd[3], ps.qd[4], ps.qd[5]);
            let d = part.mount_m + rho;
            let trig = CardanTrig::new(&psi);
            let c_t = trig.matrix().transpose();
            let hb = trig.angular_velocity_matrix();
            let hb_inv = trig.angular_velocity_matrix_inverse().expect("relative Cardan angles away from gimbal lock");
            let big_omega = hb * psid;
            let w = k.omega;
            let cw = c_t * w;
            let wb = cw + big_omega;
            let th = &part.inertia_kg_m2;
            let m = part.mass_kg;
            let jbp = blocks(&k.r_t, &(-skew(&d) * k.h), &Matrix3::zeros(), &(c_t * k.h));
            let bias_t = m * (k.hdot_rates.cross(&d) + w.cross(&w.cross(&d)) + 2.0 * w.cross(&rhod));
            let bias_r = th * (c_t * k.hdot_rates - big_omega.cross(&cw) + trig.angular_velocity_bias(&psid)) + wb.cross(&(th * wb));
            let qk = part.mount_force(&ps.q, &ps.qd);
            // Mount wrench on B in twist coordinates: J_Bk^-T Q_k.
            let wt = Vector3::new(qk[0], qk[1], qk[2]);
            let wr = hb_inv.transpose() * Vector3::new(qk[3], qk[4], qk[5]);
            fp -= jbp.transpose() * stack(&wt, &wr);
            let th_inv = &self.inertia_inv[p];
            let acc_t = (m * k.gravity_k - bias_t + wt) / m;
            let acc_r = th_inv * (wr - bias_r);
            keep[p] = Some((jbp, stack(&acc_t, &acc_r), hb_inv));
        }
        out.qdd = self.solve_rigid_mass(&k, &bm, &fp);
        for p in 0..self.n_parts {
            if let Some((jbp, acc, hb_inv)) = &keep[p] {
                let rel = acc - jbp * out.qdd;
                let rot = hb_inv * Vector3::new(rel[3], rel[4], rel[5]);
                out.parts[p] = Vector6::new(rel[0], rel[1], rel[2], rot.x, rot.y, rot.z);
            }
        }
        out
    }

    /// Inverse dynamics of the rigid composite (eq. 13 solved for `Q`): the generalized
    /// force on the platform coordinates that moves it with `qdd`, gravity included.
    pub fn rigid_inverse_dynamics(&self, q: &Vector6<f64>, qd: &Vector6<f64>, qdd: &Vector6<f64>) -> Vector6<f64> {
        let k = self.kin(q, qd);
        let (mpp, f) = self.rigid_terms(&k);
        mpp * qdd - f
    }

    /// Mass matrix of the rigid composite (seed 001 eq. 13's `M(q)`) and the generalized
    /// force that moves it with `qdd` (its inverse dynamics), in one pass.
    pub fn rigid_mass_and_inverse_dynamics(&self, q: &Vector6<f64>, qd: &Vector6<f64>, qdd: &Vector6<f64>) -> (Matrix6<f64>, Vector6<f64>) {
        let (mpp, f) = self.rigid_terms(&self.kin(q, qd));
        (mpp, mpp * qdd - f)
    }

    /// [`Mechanics::rigid_mass_and_inverse_dynamics`] at the pose whose inverse kinematics
    /// `legs` the caller already holds.
    pub fn rigid_mass_and_inverse_dynamics_with_legs(
        &self,
        legs: &LegState,
        qd: &Vector6<f64>,
        qdd: &Vector6<f64>,
    ) -> (Matrix6<f64>, Vector6<f64>) {
        let (mpp, f) = self.rigid_terms(&self.kin_from(&legs.trig, &legs.rotation, &legs.angular_velocity_matrix, qd));
        (mpp, mpp * qdd - f)
    }

    /// Kinetic energy of all bodies, in J.
    pub fn kinetic_energy(&self, s: &MechState) -> f64 {
        let k = self.kin(&s.q, &s.qd);
        let b = &self.body0;
        let v = k.r_t * Vector3::new(s.qd[0], s.qd[1], s.qd[2]);
        let w = k.omega;
        let vc = v + w.cross(&b.cog_m);
        let mut e = 0.5 * b.mass_kg * vc.norm_squared() + 0.5 * w.dot(&(b.inertia_kg_m2 * w));
        for p in 0..self.n_parts {
            if !self.loose[p] {
                continue;
            }
            let part = &self.parts[p];
            let ps = &s.parts[p];
            let d = part.mount_m + Vector3::new(ps.q[0], ps.q[1], ps.q[2]);
            let vb = v + w.cross(&d) + Vector3::new(ps.qd[0], ps.qd[1], ps.qd[2]);
            let psi = Vector3::new(ps.q[3], ps.q[4], ps.q[5]);
            let wb = cardan_matrix(&psi).transpose() * w + angular_velocity_matrix(&psi) * Vector3::new(ps.qd[3], ps.qd[4], ps.qd[5]);
            e += 0.5 * part.mass_kg * vb.norm_squared() + 0.5 * wb.dot(&(part.inertia_kg_m2 * wb));
        }
        e
    }

    /// Potential energy of gravity and of the part mounts, in J.
    pub fn potential_energy(&self, s: &MechState) -> f64 {
        let r = Vector3::new(s.q[0], s.q[1], s.q[2]);
        let rot = cardan_matrix(&Vector3::new(s.q[3], s.q[4], s.q[5]));
        let b = &self.body0;
        let mut e = -b.mass_kg * self.gravity.dot(&(r + rot * b.cog_m));
        for p in 0..self.n_parts {
            if !self.loose[p] {
                continue;
            }
            let part = &self.parts[p];
            let ps = &s.parts[p];
            let d = part.mount_m + Vector3::new(ps.q[0], ps.q[1], ps.q[2]);
            e += -part.mass_kg * self.gravity.dot(&(r + rot * d)) + part.mount_energy(&ps.q);
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn part(freq_hz: f64, zeta: f64, mount: Vector3<f64>) -> PartModel {
        let m = 0.5;
        let i = 2e-4;
        let w = std::f64::consts::TAU * freq_hz;
        let k = Vector6::new(m * w * w, m * w * w, m * w * w, i * w * w, i * w * w, i * w * w);
        let mass = Vector6::new(m, m, m, i, i, i);
        PartModel {
            mount_m: mount,
            mass_kg: m,
            inertia_kg_m2: Matrix3::identity() * i,
            stiffness: k,
            damping: Vector6::from_fn(|j, _| 2.0 * zeta * (k[j] * mass[j]).sqrt()),
            gap_m: 0.0,
        }
    }

    fn carrier() -> MassProperties {
        MassProperties::new(25.0, Vector3::new(0.01, -0.02, 0.03), [0.4, 0.5, 0.7])
    }

    /// RK4 on the mechanics alone with an external force law.
    fn rk4(m: &Mechanics, s: &MechState, dt: f64, ext: &dyn Fn(&MechState) -> Vector6<f64>) -> MechState {
        let f = |s: &MechState| {
            let a = m.accelerations(s, &ext(s));
            let mut d = MechState { q: s.qd, qd: a.qdd, ..MechState::default() };
            for p in 0..m.part_count() {
                d.parts[p] = PartState { q: s.parts[p].qd, qd: a.parts[p] };
            }
            d
        };
        let add = |a: &MechState, b: &MechState, h: f64| {
            let mut o = *a;
            o.q += b.q * h;
            o.qd += b.qd * h;
            for p in 0..MAX_LOOSE_PARTS {
                o.parts[p].q += b.parts[p].q * h;
                o.parts[p].qd += b.parts[p].qd * h;
            }
            o
        };
        let k1 = f(s);
        let k2 = f(&add(s, &k1, dt / 2.0));
        let k3 = f(&add(s, &k2, dt / 2.0));
        let k4 = f(&add(s, &k3, dt));
        let mut o = add(s, &k1, dt / 6.0);
        o = add(&o, &k2, dt / 3.0);
        o = add(&o, &k3, dt / 3.0);
        add(&o, &k4, dt / 6.0)
    }

    #[test]
    fn rigid_body_at_rest_needs_its_weight() {
        let m = Mechanics::new(carrier(), &[], Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2));
        let q = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let f = m.rigid_inverse_dynamics(&q, &Vector6::zeros(), &Vector6::zeros());
        assert_relative_eq!(f[2], 25.0 * STANDARD_GRAVITY_M_S2, epsilon = 1e-9);
        // Moment of the weight about P: r x F with r = cog = (0.01, -0.02, 0.03), F = (0, 0, -W).
        // roll: y * (-W) reversed sign => Q_alpha = -(r x F)_x = -(-0.02 * -W) ...
        let w = 25.0 * STANDARD_GRAVITY_M_S2;
        assert_relative_eq!(f[3], -(-0.02 * -w), epsilon = 1e-9);
        assert_relative_eq!(f[4], -(-0.01 * -w), epsilon = 1e-9);
    }

    #[test]
    fn block_solve_inverts_the_mass_matrix() {
        let m = Mechanics::new(carrier(), &[], Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2));
        let q = Vector6::new(0.01, -0.02, 0.41, 0.1, -0.2, 0.3);
        let k = m.kin(&q, &Vector6::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6));
        let (mpp, _) = m.rigid_terms(&k);
        let f = Vector6::new(1.0, -2.0, 3.0, 0.5, -0.4, 0.3);
        let x = m.solve_rigid_mass(&k, &m.cog_block(&k), &f);
        assert_relative_eq!(mpp * x, f, epsilon = 1e-12);
        assert_relative_eq!(x, mpp.cholesky().unwrap().solve(&f), epsilon = 1e-12);
    }

    #[test]
    fn free_system_conserves_energy() {
        // No damping, gravity on, a part on springs at an offset, spinning and tumbling
        // platform: total energy must be conserved by the exact equations of motion.
        let p = part(11.0, 0.0, Vector3::new(0.15, 0.05, 0.08));
        let m = Mechanics::new(carrier(), &[p], Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2));
        let mut s = MechState {
            q: Vector6::new(0.0, 0.0, 0.4, 0.1, -0.05, 0.2),
            qd: Vector6::new(0.1, -0.2, 0.05, 0.3, 0.2, -0.4),
            ..MechState::default()
        };
        s.parts[0].q = Vector6::new(0.002, -0.001, 0.003, 0.01, -0.02, 0.015);
        s.parts[0].qd = Vector6::new(0.01, 0.02, -0.03, 0.1, 0.0, -0.1);
        let energy = |s: &MechState| m.kinetic_energy(s) + m.potential_energy(s);
        let e0 = energy(&s);
        let mut max_drift = 0.0f64;
        let dt = 1e-4;
        for _ in 0..(10.0 / dt) as usize {
            s = rk4(&m, &s, dt, &|_| Vector6::zeros());
            max_drift = max_drift.max(((energy(&s) - e0) / e0).abs());
        }
        assert!(max_drift < 1e-6, "relative energy drift {max_drift:e}");
    }

    #[test]
    fn part_on_a_clamped_platform_oscillates_at_its_frequency() {
        // Clamp the platform by a very stiff external spring and read B's z period.
        let p = part(11.0, 0.0, Vector3::new(0.0, 0.0, 0.05));
        let m = Mechanics::new(carrier(), &[p], Vector3::zeros());
        let q0 = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let mut s = MechState { q: q0, ..MechState::default() };
        s.parts[0].q[2] = 1e-3;
        let gains = Vector6::new(1e8, 1e8, 1e8, 1e6, 1e6, 1e6);
        let damp = Vector6::new(1e3, 1e3, 1e3, 10.0, 10.0, 10.0);
        let clamp = |s: &MechState| -(s.q - q0).component_mul(&gains) - s.qd.component_mul(&damp);
        let dt = 2e-5;
        let mut crossings = Vec::new();
        let mut prev = s.parts[0].q[2];
        for n in 0..(1.0 / dt) as usize {
            s = rk4(&m, &s, dt, &clamp);
            let z = s.parts[0].q[2];
            if prev > 0.0 && z <= 0.0 {
                crossings.push((n as f64 + prev / (prev - z)) * dt);
            }
            prev = z;
        }
        let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        assert_relative_eq!(1.0 / period, 11.0, max_relative = 0.005);
    }

    #[test]
    fn a_rigid_part_is_merged_exactly() {
        let p = part(11.0, 0.02, Vector3::new(0.15, 0.0, 0.05));
        let mut m = Mechanics::new(carrier(), &[p], Vector3::new(0.0, 0.0, -STANDARD_GRAVITY_M_S2));
        m.set_loose(0, false);
        assert_relative_eq!(m.rigid_body().mass_kg, 25.5);
        let q = Vector6::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0);
        let f = m.rigid_inverse_dynamics(&q, &Vector6::zeros(), &Vector6::zeros());
        // The weight of the part at x = 0.15 adds its pitch moment.
        let expect = -0.01 * 25.0 * STANDARD_GRAVITY_M_S2 - 0.15 * 0.5 * STANDARD_GRAVITY_M_S2;
        assert_relative_eq!(f[4], expect, epsilon = 1e-9);
    }
}
