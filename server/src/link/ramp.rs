//! The abort ramp: from wherever the platform is commanded, back to neutral without a step.
//!
//! A cubic Hermite fade of the commanded offset from neutral: at the start it matches the
//! offset and its velocity, at the end both are zero. Position and velocity stay continuous,
//! so the actuators see no jump (a vibration controller's "soft abort").

use hexbench_sim::Pose;
use hexbench_sim::trajectory::Setpoint;
use nalgebra::Vector6;

/// A fade to neutral starting at `t0_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    /// Start time, s.
    pub t0_s: f64,
    /// Duration, s.
    pub duration_s: f64,
    /// Commanded offset from neutral at the start.
    pub offset: Vector6<f64>,
    /// Its velocity at the start.
    pub velocity: Vector6<f64>,
    /// The neutral pose.
    pub neutral: Pose,
}

impl Ramp {
    /// A ramp from set point `from` at `t0_s`.
    pub fn new(from: &Setpoint, neutral: Pose, t0_s: f64, duration_s: f64) -> Self {
        Self { t0_s, duration_s: duration_s.max(1e-3), offset: from.pose - neutral, velocity: from.velocity, neutral }
    }

    /// Whether the ramp has reached neutral at `t_s`.
    pub fn done(&self, t_s: f64) -> bool {
        t_s >= self.t0_s + self.duration_s
    }

    /// The set point at `t_s`.
    pub fn setpoint(&self, t_s: f64) -> Setpoint {
        let tt = self.duration_s;
        let s = ((t_s - self.t0_s) / tt).clamp(0.0, 1.0);
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let d00 = 6.0 * s2 - 6.0 * s;
        let d10 = 3.0 * s2 - 4.0 * s + 1.0;
        let dd00 = 12.0 * s - 6.0;
        let dd10 = 6.0 * s - 4.0;
        let m = self.velocity * tt;
        if s >= 1.0 {
            return Setpoint { pose: self.neutral, velocity: Vector6::zeros(), acceleration: Vector6::zeros() };
        }
        Setpoint {
            pose: self.neutral + self.offset * h00 + m * h10,
            velocity: (self.offset * d00 + m * d10) / tt,
            acceleration: (self.offset * dd00 + m * dd10) / (tt * tt),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_where_the_command_was_and_ends_at_neutral_without_a_step() {
        let neutral = Pose::new(0.0, 0.0, 0.5, 0.0, 0.0, 0.0);
        let from = Setpoint {
            pose: neutral + Vector6::new(0.0, 0.0, 0.002, 0.0, 0.01, 0.0),
            velocity: Vector6::new(0.0, 0.0, 0.05, 0.0, 0.0, 0.0),
            acceleration: Vector6::zeros(),
        };
        let r = Ramp::new(&from, neutral, 2.0, 0.5);
        let a = r.setpoint(2.0);
        approx::assert_relative_eq!(a.pose, from.pose, epsilon = 1e-12);
        approx::assert_relative_eq!(a.velocity, from.velocity, epsilon = 1e-12);
        let e = r.setpoint(2.5);
        assert_eq!(e.pose, neutral);
        assert!(r.done(2.5) && !r.done(2.49));
        // Largest change between 1 ms samples stays small (no step).
        let mut prev = r.setpoint(2.0).pose;
        for k in 1..=500 {
            let p = r.setpoint(2.0 + k as f64 * 1e-3).pose;
            assert!((p - prev).amax() < 1e-4, "step at {k}");
            prev = p;
        }
    }
}
