//! Errors of the simulator, with structured fields.

use thiserror::Error;

/// Every way a simulator call can fail.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum SimError {
    /// Forward kinematics did not reach the tolerance within the iteration cap.
    #[error("forward kinematics did not converge after {iterations} iterations (leg residual {residual_m:e} m)")]
    NotConverged {
        /// Newton iterations tried.
        iterations: usize,
        /// Largest leg-length residual at the last iterate, in m.
        residual_m: f64,
    },
    /// The kinematic Jacobian is singular at an iterate: no pose is returned.
    #[error("singular configuration in forward kinematics after {iterations} iterations (leg residual {residual_m:e} m)")]
    Singular {
        /// Newton iterations done before the singular Jacobian was met.
        iterations: usize,
        /// Largest leg-length residual at that iterate, in m.
        residual_m: f64,
    },
    /// A sample of the trajectory violates a bench limit.
    #[error("at t = {time_s:.4} s leg {leg}: {quantity} = {value:.6e} exceeds the limit {limit:.6e}")]
    LimitViolation {
        /// Time of the first violating sample, in s.
        time_s: f64,
        /// 1-based leg number (0 when the limit is not per leg).
        leg: usize,
        /// Which limit: `length_min_m`, `length_max_m`, `velocity_m_s`, `acceleration_m_s2`,
        /// `base_joint_angle_rad`, `platform_joint_angle_rad`, `pressure_pa`, ...
        quantity: &'static str,
        /// The value reached.
        value: f64,
        /// The limit it crossed.
        limit: f64,
    },
    /// The job or a parameter is invalid; `field` is the JSON path of the offending value.
    #[error("{field}: {reason}")]
    Invalid {
        /// JSON path of the offending field, e.g. `payload.loose_parts[0].mass_kg`.
        field: String,
        /// Why it is invalid.
        reason: String,
    },
    /// The simulation diverged (a non-finite state), e.g. from parameters that make it unstable.
    #[error("simulation diverged at t = {time_s:.4} s: {what}")]
    Diverged {
        /// Simulated time of the failure, in s.
        time_s: f64,
        /// What became non-finite or left its physical range.
        what: String,
    },
    /// The run was cancelled by the caller.
    #[error("cancelled at t = {time_s:.4} s")]
    Cancelled {
        /// Simulated time reached, in s.
        time_s: f64,
    },
}

impl SimError {
    /// Shorthand for [`SimError::Invalid`].
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SimError::Invalid { field: field.into(), reason: reason.into() }
    }
}

impl From<hexbench_core::FkError> for SimError {
    fn from(e: hexbench_core::FkError) -> Self {
        match e {
            hexbench_core::FkError::NotConverged { iterations, residual_m } => SimError::NotConverged { iterations, residual_m },
            hexbench_core::FkError::Singular { iterations, residual_m } => SimError::Singular { iterations, residual_m },
        }
    }
}

/// An invalid geometry as [`SimError::Invalid`], its path `path.field`.
impl From<hexbench_core::GeometryError<'_>> for SimError {
    fn from(e: hexbench_core::GeometryError<'_>) -> Self {
        SimError::invalid(format!("{}.{}", e.path, e.field), e.problem.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn core_errors_read_as_before() {
        let fk = hexbench_core::FkError::Singular { iterations: 3, residual_m: 1.5e-3 };
        assert_eq!(SimError::from(fk).to_string(), fk.to_string());
        assert_eq!(
            SimError::from(fk).to_string(),
            "singular configuration in forward kinematics after 3 iterations (leg residual 1.5e-3 m)"
        );
        let g = hexbench_core::Geometry { neutral_height_m: 0.0, ..Default::default() };
        let e = g.validate("bench.params.geometry").unwrap_err();
        assert_eq!(
            SimError::from(e),
            SimError::invalid("bench.params.geometry.neutral_height_m", "must be a positive finite number, got 0")
        );
    }
}

/// A number as a message prints it: compactly (`1e300`, not 301 digits), exactly (the
/// shortest form that reads back to the same `f64`).
pub fn compact(v: f64) -> String {
    let plain = format!("{v}");
    let sci = format!("{v:e}");
    if plain.len() <= sci.len() + 2 { plain } else { sci }
}

#[cfg(test)]
mod compact_tests {
    use super::compact;

    #[test]
    fn numbers_print_compactly_and_exactly() {
        assert_eq!(compact(1e300), "1e300");
        assert_eq!(compact(-1.0), "-1");
        assert_eq!(compact(0.5), "0.5");
        assert_eq!(compact(1.5e-9), "1.5e-9");
        assert_eq!(compact(20000.0), "20000");
        for v in [1e300, 0.1, 123456.789, 1.5e-9, f64::MAX] {
            assert_eq!(compact(v).parse::<f64>().unwrap(), v);
        }
    }
}
