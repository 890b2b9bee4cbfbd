//! Actuator forces, platform wrench, dynamic stiffness and apparent mass.
//!
//! The bench's force model comes in through [`BenchModel`]; this crate never knows a simulator.
//! The platform generalized force from the legs is `W = J^T F` (J = dL/dq, F axial leg forces).
//! Per DOF, the dynamic stiffness is `S(f) = W_dof(f) / Q_driven(f)` and the apparent mass
//! `M(f) = -S(f) / (2 pi f)^2`, up to a static spring term that cancels in
//! run-minus-baseline differences `Delta M = -(S_run - S_base) / (2 pi f)^2`. A loose part of
//! mass `m` adds `Delta M = m D(f)` ([`crate::resonance_shape`]): about `m Q` at its frequency,
//! 0 below, `-m` above.

pub use crate::channels::{LEG_CHANNELS, POSE_CHANNELS, WRENCH_CHANNELS};
use crate::error::{AnalysisError, Result};
use crate::recording::Recording;
use std::f64::consts::PI;

/// What analysis needs to know about the bench that made a recording.
pub trait BenchModel {
    /// Names of the actuator channels one sample of `leg_forces` needs (e.g. pressure_1..6, or current_a_1..current_b_6).
    fn actuator_channels(&self) -> Vec<String>;
    /// Axial leg forces in N, positive when the actuator pushes the platform away from the base
    /// (a pulling pneumatic muscle gives a negative value), from the six measured leg lengths and one sample of the actuator channels (in the order of `actuator_channels`).
    fn leg_forces_n(&self, legs_m: &[f64; 6], actuator: &[f64], out: &mut [f64; 6]);
    /// The 6x6 kinematic Jacobian dL/dq at a pose q = (x, y, z, roll, pitch, yaw) (m, rad): row i is dL_i/dq.
    fn jacobian(&self, pose: &[f64; 6]) -> nalgebra::Matrix6<f64>;
    /// Mass per leg, in kg, moved along the leg axis between the actuator reading and the
    /// platform: the actuator's force includes its inertial force `m L''`, which does not reach
    /// the platform. An electric screw drive's rotor has the reflected inertia `J K_w^2`; a
    /// pneumatic muscle has none (the default, zeros). Analysis removes it from the wrench in
    /// the frequency domain ([`remove_axial_inertia`]).
    fn axial_inertia_kg(&self) -> [f64; 6] {
        [0.0; 6]
    }
    /// Radius of the platform's top, in m: no part is placed beyond it (default: the core
    /// geometry's platform joint radius).
    fn platform_radius_m(&self) -> f64 {
        hexbench_core::Geometry::default().platform_radius_m
    }
    /// What acts on the platform besides the measured actuator wrench, if the bench knows it
    /// (default: nothing known).
    fn platform_reaction(&self) -> Option<PlatformReaction> {
        None
    }
}

/// What acts on the platform besides the measured actuator wrench, at its mean pose, in pose
/// coordinates: the platform's and its rigid payload's inertia, and the bench's unmeasured
/// dampers and springs. With it, the wrench the platform receives from what else rides on it
/// (a loose part) is `W_part = (-w^2 M + i w C + K) q - W_act`; as an apparent mass per unit
/// driven motion `q_d`, `A_part = A_act - Z(w) q / q_d` with [`PlatformReaction::apparent_mass`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformReaction {
    /// Generalized mass matrix (kg, kg m, kg m^2).
    pub mass: nalgebra::Matrix6<f64>,
    /// Viscous damping (N s/m, N m s/rad) that the actuator readings do not include.
    pub damping: nalgebra::Matrix6<f64>,
    /// Stiffness (N/m, N m/rad) that the actuator readings do not include.
    pub stiffness: nalgebra::Matrix6<f64>,
}

impl PlatformReaction {
    /// `Z(w) = M - K / w^2 - i C / w` at `w = 2 pi freq_hz`: the apparent mass of the platform's
    /// own reaction, so that its wrench is `-w^2 Z q`.
    pub fn apparent_mass(&self, freq_hz: f64) -> nalgebra::Matrix6<rustfft::num_complex::Complex64> {
        let w = 2.0 * PI * freq_hz;
        nalgebra::Matrix6::from_fn(|r, c| {
            rustfft::num_complex::Complex64::new(self.mass[(r, c)] - self.stiffness[(r, c)] / (w * w), -self.damping[(r, c)] / w)
        })
    }
}

/// Removes the actuators' own axial inertia from wrench spectra, in place.
///
/// The force reaching the platform is `F_p = F - m L''`; with `L''(w) = -w^2 L(w)` in the
/// frequency domain and the Jacobian `J0` of the (nearly fixed) mean pose, the wrench is
/// `W_p(w) = W(w) + w^2 J0^T diag(m) L(w)`. Doing this on spectra rather than on a
/// twice-differentiated encoder signal adds no differentiation noise. `wrench` and `legs` are
/// half spectra of series sampled at `sample_rate_hz` with `len` samples each.
pub fn remove_axial_inertia(
    wrench: &mut [Vec<rustfft::num_complex::Complex64>],
    legs: &[&[rustfft::num_complex::Complex64]; 6],
    j0: &nalgebra::Matrix6<f64>,
    inertia_kg: &[f64; 6],
    sample_rate_hz: f64,
    len: usize,
) {
    let df = sample_rate_hz / len as f64;
    for (d, w) in wrench.iter_mut().enumerate() {
        for (k, wk) in w.iter_mut().enumerate() {
            let om = 2.0 * PI * df * k as f64;
            let mut acc = rustfft::num_complex::Complex64::new(0.0, 0.0);
            for i in 0..6 {
                if let Some(l) = legs[i].get(k) {
                    acc += l * (j0[(i, d)] * inertia_kg[i]);
                }
            }
            *wk += acc * (om * om);
        }
    }
}

/// Platform wrench `J(q)^T F(L, a)` per sample of `rec` (usually a decimated recording), as six
/// series in DOF order (N, N, N, N m, N m, N m). Needs all pose, leg and actuator channels.
pub fn wrench_series(rec: &Recording, model: &dyn BenchModel) -> Result<[Vec<f64>; 6]> {
    let pose: Vec<&[f64]> = POSE_CHANNELS.iter().map(|n| rec.require(n)).collect::<Result<_>>()?;
    let legs: Vec<&[f64]> = LEG_CHANNELS.iter().map(|n| rec.require(n)).collect::<Result<_>>()?;
    let act_names = model.actuator_channels();
    let act: Vec<&[f64]> = act_names.iter().map(|n| rec.require(n)).collect::<Result<_>>()?;
    let n = rec.len();
    if pose.iter().chain(&legs).chain(&act).any(|c| c.len() != n) {
        return Err(AnalysisError::LengthMismatch { channel: "pose/legs/actuators".into(), len: 0, expected: n });
    }
    let mut out: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; n]);
    let mut a = vec![0.0; act.len()];
    let mut f = [0.0; 6];
    for i in 0..n {
        let q: [f64; 6] = std::array::from_fn(|k| pose[k][i]);
        let l: [f64; 6] = std::array::from_fn(|k| legs[k][i]);
        for (ak, ch) in a.iter_mut().zip(&act) {
            *ak = ch[i];
        }
        model.leg_forces_n(&l, &a, &mut f);
        let j = model.jacobian(&q);
        // W = J^T F: column k of J dotted with F, straight from the column-major storage.
        for (k, o) in out.iter_mut().enumerate() {
            let col = j.column(k);
            o[i] = (0..6).map(|r| col[r] * f[r]).sum();
        }
    }
    Ok(out)
}

/// Apparent-mass difference in kg from two dynamic stiffnesses at `freq_hz`:
/// `-(s_run - s_base) / (2 pi f)^2`.
pub fn apparent_mass_difference(
    s_run: rustfft::num_complex::Complex64,
    s_base: rustfft::num_complex::Complex64,
    freq_hz: f64,
) -> rustfft::num_complex::Complex64 {
    let w = 2.0 * PI * freq_hz;
    -(s_run - s_base) / (w * w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recording::Channel;
    use nalgebra::Matrix6;

    struct Identity;
    impl BenchModel for Identity {
        fn actuator_channels(&self) -> Vec<String> {
            (1..=6).map(|i| format!("p_{i}")).collect()
        }
        fn leg_forces_n(&self, _l: &[f64; 6], a: &[f64], out: &mut [f64; 6]) {
            out.copy_from_slice(&a[..6]);
        }
        fn jacobian(&self, _q: &[f64; 6]) -> Matrix6<f64> {
            Matrix6::identity() * 2.0
        }
    }

    #[test]
    fn wrench_is_jt_f_and_missing_channel_errors() {
        let mut ch: Vec<Channel> = POSE_CHANNELS.iter().chain(&LEG_CHANNELS).map(|n| Channel::new(*n, "m", vec![0.0; 4])).collect();
        for i in 1..=6 {
            ch.push(Channel::new(format!("p_{i}"), "N", vec![i as f64; 4]));
        }
        let rec = Recording { sample_rate_hz: 10.0, channels: ch, commands: vec![] };
        let w = wrench_series(&rec, &Identity).unwrap();
        assert_eq!(w[2][3], 6.0);
        let mut bad = rec;
        bad.channels.pop();
        assert!(matches!(wrench_series(&bad, &Identity), Err(AnalysisError::MissingChannel { .. })));
        let dm = apparent_mass_difference(
            rustfft::num_complex::Complex64::new(-100.0, 0.0),
            rustfft::num_complex::Complex64::new(0.0, 0.0),
            1.0 / (2.0 * PI),
        );
        assert_eq!(dm.re, 100.0);
    }

    #[test]
    fn the_platform_reaction_is_a_mass_a_spring_and_a_damper() {
        let z = nalgebra::Matrix6::<f64>::identity();
        let r = PlatformReaction { mass: z * 20.0, damping: z * 100.0, stiffness: z * 30000.0 };
        // At 1/(2 pi) Hz (w = 1): 20 - 30000, -i 100; at w = 10: 20 - 300, -i 10.
        let a = r.apparent_mass(1.0 / (2.0 * PI));
        assert!((a[(2, 2)].re + 29980.0).abs() < 1e-9 && (a[(2, 2)].im + 100.0).abs() < 1e-9, "{a}");
        let a = r.apparent_mass(10.0 / (2.0 * PI));
        assert!((a[(0, 0)].re + 280.0).abs() < 1e-9 && (a[(0, 0)].im + 10.0).abs() < 1e-9 && a[(0, 1)].norm() == 0.0);
    }

    #[test]
    fn axial_inertia_is_removed_from_the_wrench() {
        // A leg oscillating at bin k of a 100-sample series at 100 Hz (f = k Hz): its inertial
        // force is -m w^2 L, which the actuator reading includes; after removal the wrench of
        // a massless platform is zero. Leg 3 (index 2) drives DOF 2 through J0 = identity.
        let len = 100;
        let k = 7;
        let w = 2.0 * PI * k as f64;
        let m = 2.0;
        let l_k = rustfft::num_complex::Complex64::new(1e-3, -2e-3);
        let zero = vec![rustfft::num_complex::Complex64::new(0.0, 0.0); len / 2 + 1];
        let mut leg = zero.clone();
        leg[k] = l_k;
        let mut wrench: Vec<Vec<_>> = (0..6).map(|_| zero.clone()).collect();
        wrench[2][k] = -l_k * (m * w * w);
        let legs: [&[rustfft::num_complex::Complex64]; 6] = [&zero, &zero, &leg, &zero, &zero, &zero];
        remove_axial_inertia(&mut wrench, &legs, &Matrix6::identity(), &[m; 6], 100.0, len);
        for (d, ch) in wrench.iter().enumerate() {
            for (j, v) in ch.iter().enumerate() {
                assert!(v.norm() < 1e-12 * (m * w * w * l_k.norm()), "dof {d} bin {j}: {v}");
            }
        }
        // A model without axial inertia leaves the wrench alone (the default).
        assert_eq!(Identity.axial_inertia_kg(), [0.0; 6]);
    }
}
