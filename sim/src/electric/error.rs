//! The electric-drive models' error.

/// Errors of the electric-drive models.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ElectricError {
    /// A parameter is out of its physical range (non-finite, negative, zero, or misordered).
    #[error("invalid electric-drive parameter `{name}` = {value}")]
    InvalidParameter {
        /// Field name.
        name: &'static str,
        /// Offending value.
        value: f64,
    },
}
