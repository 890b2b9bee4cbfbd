//! The runtime of an excitation: the commanded pose, velocity and acceleration at any time.

use nalgebra::{Vector3, Vector6};

use super::sweep::signal;
use super::valid::{Motion, ValidExcitation};
use crate::kinematics::Pose;
use crate::rotation::{angular_velocity_bias, angular_velocity_matrix, cardan_matrix};

/// The command at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Absolute commanded pose of P (neutral + motion), in m and rad.
    pub pose: Pose,
    /// Its time derivative `q'` (velocity of P in I, Cardan angle rates), in m/s and rad/s.
    pub velocity: Vector6<f64>,
    /// Its second time derivative `q''`, in m/s^2 and rad/s^2.
    pub acceleration: Vector6<f64>,
    /// The scalar signal: for a sweep or dwell `s(t) = a(f) e(t) sin(phi(t))` (the motion is
    /// the DOF weights times it), for a move the quintic fraction `0..1` of the way to the
    /// target.
    pub scalar: f64,
}

/// A validated excitation bound to a hexapod's neutral pose; evaluates the command at any
/// time without allocating.
///
/// Velocities and accelerations are analytic (chain rule through the signal, the envelope,
/// the amplitude law and the pivot transform), exact to rounding.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    valid: ValidExcitation,
    neutral: Pose,
    /// `A(theta_0) p`: the pivot offset in I at the neutral orientation, in m.
    pivot_neutral_m: Vector3<f64>,
}

impl Profile {
    /// Binds a validated excitation to the neutral pose (`Hexapod::neutral_pose`).
    pub fn new(valid: ValidExcitation, neutral: Pose) -> Self {
        let a0 = cardan_matrix(&neutral.fixed_rows::<3>(3).into_owned());
        let pivot_neutral_m = a0 * valid.pivot_m;
        Self { valid, neutral, pivot_neutral_m }
    }

    /// Total duration, in s.
    pub fn duration_s(&self) -> f64 {
        self.valid.duration_s
    }

    /// The sample rate the excitation was validated for, in Hz.
    pub fn sample_rate_hz(&self) -> f64 {
        self.valid.sample_rate_hz
    }

    /// The neutral pose the motion is added to.
    pub fn neutral(&self) -> Pose {
        self.neutral
    }

    /// The validated excitation.
    pub fn excitation(&self) -> &ValidExcitation {
        &self.valid
    }

    /// The instantaneous frequency `f(t) = phi'(t) / 2 pi` of the sinusoid, in Hz (a move: 0).
    /// Outside `[0, duration]` the law is extrapolated.
    pub fn instantaneous_freq_hz(&self, t_s: f64) -> f64 {
        match &self.valid.motion {
            Motion::Oscillation { freq, .. } => freq.freq_hz(t_s),
            Motion::Move { .. } => 0.0,
        }
    }

    /// The phase `phi(t)` of the sinusoid, in rad (a move: 0).
    pub fn phase_rad(&self, t_s: f64) -> f64 {
        match &self.valid.motion {
            Motion::Oscillation { freq, .. } => freq.phase_rad(t_s),
            Motion::Move { .. } => 0.0,
        }
    }

    /// The scalar signal and its first two time derivatives `(s, s', s'')`.
    fn scalar(&self, t_s: f64) -> (f64, f64, f64) {
        match &self.valid.motion {
            Motion::Oscillation { freq, amplitude, envelope, .. } => signal(freq, amplitude, envelope, t_s),
            Motion::Move { move_s, .. } => quintic(t_s / move_s, *move_s),
        }
    }

    fn direction(&self) -> Vector6<f64> {
        match &self.valid.motion {
            Motion::Oscillation { direction, .. } => *direction,
            Motion::Move { target, .. } => *target,
        }
    }

    /// The command at time `t_s` (s). Outside `[0, duration]` a sweep or dwell is at rest in the
    /// neutral pose; a move is at rest at the neutral pose before 0 and at the set pose after
    /// `move_s`.
    ///
    /// With the motion `m = w s(t)` split into a translation `d = m[0..3]` and rotation angles
    /// `theta = m[3..6]`, pivot `p` (K, relative to P) and the neutral pose `(r_P0, theta_0)`:
    /// `r_P = r_P0 + d + A(theta_0) p - A(theta_0 + theta) p`, angles `theta_0 + theta`, so the
    /// pivot point `r_P + A p` is at `r_P0 + A(theta_0) p + d`. Its derivatives use
    /// `(A p)' = A (omega x p)` and `(A p)'' = A (omega' x p + omega x (omega x p))` with the
    /// angular velocity in K `omega = H theta'` and `omega' = H theta'' + H' theta'`.
    pub fn command(&self, t_s: f64) -> Command {
        let (s, s1, s2) = self.scalar(t_s);
        let w = self.direction();
        let (m, m1, m2) = (w * s, w * s1, w * s2);
        let mut pose = self.neutral + m;
        let mut velocity = m1;
        let mut acceleration = m2;
        let p = &self.valid.pivot_m;
        if *p != Vector3::zeros() {
            let ang: Vector3<f64> = pose.fixed_rows::<3>(3).into_owned();
            let rate: Vector3<f64> = m1.fixed_rows::<3>(3).into_owned();
            let rate2: Vector3<f64> = m2.fixed_rows::<3>(3).into_owned();
            let a = cardan_matrix(&ang);
            let h = angular_velocity_matrix(&ang);
            let omega = h * rate;
            let omega1 = h * rate2 + angular_velocity_bias(&ang, &rate);
            let wp = omega.cross(p);
            let r = self.pivot_neutral_m - a * p;
            let v = -(a * wp);
            let acc = -(a * (omega1.cross(p) + omega.cross(&wp)));
            for k in 0..3 {
                pose[k] += r[k];
                velocity[k] += v[k];
                acceleration[k] += acc[k];
            }
        }
        Command { pose, velocity, acceleration, scalar: s }
    }
}

/// The quintic move `s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5` (zero velocity and acceleration at
/// both ends), `tau = t / T` clamped to `[0, 1]`; returns `(s, ds/dt, d^2s/dt^2)`.
fn quintic(tau: f64, move_s: f64) -> (f64, f64, f64) {
    if tau <= 0.0 {
        return (0.0, 0.0, 0.0);
    }
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau) / move_s,
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (move_s * move_s),
    )
}

impl crate::trajectory::Trajectory for Profile {
    fn setpoint(&self, t_s: f64) -> crate::trajectory::Setpoint {
        let c = self.command(t_s);
        crate::trajectory::Setpoint { pose: c.pose, velocity: c.velocity, acceleration: c.acceleration }
    }
    fn duration_s(&self) -> f64 {
        Profile::duration_s(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::excitation::Excitation;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::TAU;

    fn neutral() -> Pose {
        Pose::new(0.0, 0.0, 0.4, 0.0, 0.0, 0.0)
    }

    fn profile(json: &str) -> Profile {
        let e: Excitation = serde_json::from_str(json).unwrap();
        Profile::new(e.validate("excitation", 1000.0).unwrap(), neutral())
    }

    fn seed_001() -> Profile {
        profile(
            r#"{"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 0.0,
            "end_hz": 18.0, "duration_s": 90.0, "amplitude": {"displacement": 0.001}}"#,
        )
    }

    #[test]
    fn linear_sweep_zero_crossings_follow_the_frequency() {
        let p = seed_001();
        assert_relative_eq!(p.instantaneous_freq_hz(45.0), 9.0, epsilon = 1e-12);
        // Zero crossings of s near t = 45 s, found by bisection on sign changes at 0.1 ms.
        let mut crossings = Vec::new();
        let dt = 1e-4;
        let mut t = 44.8;
        while t < 45.2 {
            let (a, b) = (p.command(t).scalar, p.command(t + dt).scalar);
            if a == 0.0 || a.signum() != b.signum() {
                crossings.push(t + dt * a / (a - b));
            }
            t += dt;
        }
        assert!(crossings.len() >= 6, "{crossings:?}");
        for w in crossings.windows(2) {
            let mid = 0.5 * (w[0] + w[1]);
            let expect = 1.0 / (2.0 * p.instantaneous_freq_hz(mid));
            assert_relative_eq!(w[1] - w[0], expect, max_relative = 1e-3);
        }
        // Amplitude inside the fades is the full 1 mm.
        let peak = crossings.windows(2).map(|w| p.command(0.5 * (w[0] + w[1])).scalar.abs()).fold(0.0, f64::max);
        assert_relative_eq!(peak, 0.001, max_relative = 1e-3);
    }

    #[test]
    fn log_sweep_reaches_2_hz_after_a_minute() {
        let p = profile(
            r#"{"type": "sweep", "dofs": {"z": 1.0}, "law": "logarithmic", "start_hz": 1.0,
            "end_hz": 4.0, "rate_oct_per_min": 1.0, "amplitude": {"displacement": 0.001}}"#,
        );
        assert_relative_eq!(p.duration_s(), 120.0, epsilon = 1e-9);
        assert_relative_eq!(p.instantaneous_freq_hz(60.0), 2.0, epsilon = 1e-12);
        assert_relative_eq!(p.instantaneous_freq_hz(120.0), 4.0, epsilon = 1e-12);
    }

    #[test]
    fn down_sweep_runs_backwards() {
        let p = profile(
            r#"{"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 18.0,
            "end_hz": 0.0, "duration_s": 90.0, "amplitude": {"displacement": 0.001}}"#,
        );
        assert_relative_eq!(p.instantaneous_freq_hz(0.0), 18.0, epsilon = 1e-12);
        assert_relative_eq!(p.instantaneous_freq_hz(90.0), 0.0, epsilon = 1e-12);
    }

    #[test]
    fn fades_start_and_end_at_rest() {
        let p = profile(
            r#"{"type": "dwell", "dofs": {"z": 1.0}, "freq_hz": 10.25, "duration_s": 10.0,
            "amplitude": {"displacement": 0.001}, "fade_in_s": 2.0, "fade_out_s": 2.0}"#,
        );
        let c0 = p.command(0.0);
        assert_eq!(c0.pose, neutral());
        assert_eq!(c0.velocity, Vector6::zeros());
        // After the fade-in the envelope is 1: peaks of the 10.25 Hz sine reach 1 mm.
        // sin(2 pi 10.25 t) = 1 at t = (0.25 + n) / 10.25.
        let t_peak = (0.25 + 30.0) / 10.25;
        assert!(t_peak > 2.0);
        assert_relative_eq!(p.command(t_peak).scalar, 0.001, epsilon = 1e-12);
        assert!(p.command(10.0).scalar.abs() < 1e-18);
        assert_eq!(p.command(10.1).pose, neutral());
    }

    #[test]
    fn constant_acceleration_is_capped_by_the_displacement() {
        let p = profile(
            r#"{"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 0.5,
            "end_hz": 20.0, "duration_s": 60.0,
            "amplitude": {"acceleration": 5.0, "max_displacement": 0.002}}"#,
        );
        // Near the end (f ~ 19 Hz) the peak acceleration is A_acc = 5 m/s^2; the cap
        // (5 / (2 pi f)^2 = 2 mm at f = 7.96 Hz) holds the displacement at 2 mm below that.
        let peak = |t0: f64, t1: f64, f: &dyn Fn(&Command) -> f64| {
            let mut m = 0.0f64;
            let mut t = t0;
            while t < t1 {
                m = m.max(f(&p.command(t)).abs());
                t += 1e-4;
            }
            m
        };
        let acc = peak(56.0, 56.2, &|c| c.acceleration[2]);
        assert_relative_eq!(acc, 5.0, max_relative = 0.01);
        let disp = peak(5.0, 7.0, &|c| c.pose[2] - 0.4);
        assert_relative_eq!(disp, 0.002, max_relative = 1e-3);
        assert!(peak(56.0, 56.2, &|c| c.pose[2] - 0.4) < 0.0004);
    }

    #[test]
    fn move_is_quintic_then_holds() {
        let p = profile(
            r#"{"type": "move", "target": {"x": 0.0001, "yaw": 0.00061}, "move_s": 1.0,
            "hold_s": 1.0}"#,
        );
        assert_eq!(p.duration_s(), 2.0);
        let mid = p.command(0.5);
        assert_relative_eq!(mid.scalar, 0.5, epsilon = 1e-15);
        // Peak velocity of the quintic: 15/8 of the mean.
        assert_relative_eq!(mid.velocity[0], 1.875e-4, epsilon = 1e-15);
        let end = p.command(1.0);
        assert_eq!(end.velocity, Vector6::zeros());
        assert_relative_eq!(end.pose[0], 0.0001, epsilon = 1e-18);
        assert_relative_eq!(end.pose[5], 0.00061, epsilon = 1e-18);
        assert_eq!(p.command(1.7).pose, end.pose);
        assert_eq!(p.command(0.0).acceleration, Vector6::zeros());
    }

    fn tilted_profile() -> Profile {
        profile(
            r#"{"type": "sweep", "dofs": {"z": 0.5, "roll": 1.0, "pitch": -0.7, "yaw": 0.3},
            "law": "logarithmic", "start_hz": 0.5, "end_hz": 8.0, "duration_s": 20.0,
            "amplitude": {"acceleration": 3.0, "max_displacement": 0.05},
            "fade_in_s": 2.0, "fade_out_s": 3.0, "pivot_m": [0.05, -0.1, 0.3]}"#,
        )
    }

    proptest! {
        #[test]
        fn velocity_and_acceleration_match_finite_differences(t in 0.0f64..20.0) {
            let p = tilted_profile();
            let h = 1e-5;
            let c = p.command(t);
            let (cp, cm) = (p.command(t + h), p.command(t - h));
            let fv = (cp.pose - cm.pose) / (2.0 * h);
            let fa = (cp.velocity - cm.velocity) / (2.0 * h);
            prop_assert!((fv - c.velocity).amax() < 1e-6 * (1.0 + c.velocity.amax()), "{fv} {}", c.velocity);
            prop_assert!((fa - c.acceleration).amax() < 1e-4 * (1.0 + c.acceleration.amax()), "{fa} {}", c.acceleration);
        }

        #[test]
        fn the_pivot_stays_fixed_under_rotation(t in 0.0f64..20.0, px in -0.3f64..0.3, py in -0.3f64..0.3, pz in -0.3f64..0.3) {
            let json = format!(r#"{{"type": "sweep", "dofs": {{"roll": 1.0, "pitch": -0.7, "yaw": 0.3}},
                "law": "linear", "start_hz": 0.0, "end_hz": 5.0, "duration_s": 20.0,
                "amplitude": {{"displacement": 0.1}}, "pivot_m": [{px}, {py}, {pz}]}}"#);
            let p = profile(&json);
            let piv = Vector3::new(px, py, pz);
            let c = p.command(t);
            let a = cardan_matrix(&c.pose.fixed_rows::<3>(3).into_owned());
            let moved = c.pose.fixed_rows::<3>(0) + a * piv;
            let rest = neutral().fixed_rows::<3>(0) + piv;
            prop_assert!((moved - rest).amax() < 1e-14);
            // Its velocity is zero as well.
            let v = c.velocity.fixed_rows::<3>(0)
                + a * (angular_velocity_matrix(&c.pose.fixed_rows::<3>(3).into_owned())
                    * c.velocity.fixed_rows::<3>(3)).cross(&piv);
            prop_assert!(v.amax() < 1e-12);
        }
    }

    #[test]
    fn phase_of_a_dwell_is_linear() {
        let p = profile(
            r#"{"type": "dwell", "dofs": {"z": 1.0}, "freq_hz": 11.0, "duration_s": 10.0,
            "amplitude": {"displacement": 0.001}}"#,
        );
        assert_relative_eq!(p.phase_rad(2.0), TAU * 22.0, epsilon = 1e-12);
        assert_eq!(p.sample_rate_hz(), 1000.0);
    }
}
