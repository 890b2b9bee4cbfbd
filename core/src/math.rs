//! The few transcendental functions the kinematics needs, from one place.
//!
//! With the `std` feature (the service, the simulator, analysis) they are std's `f64` methods,
//! so every result is bit for bit what the code gave before it moved here; without it (a
//! controller's firmware) they are `libm`'s, which may differ from std's in the last bit.
//! nalgebra's own square roots (`norm`, `normalize`) follow the same switch: simba uses std's
//! `f64` methods when its `std` feature is on and libm only otherwise (square roots are
//! correctly rounded either way).

#[cfg(feature = "std")]
mod imp {
    #[inline]
    pub fn sin(x: f64) -> f64 {
        x.sin()
    }
    #[inline]
    pub fn cos(x: f64) -> f64 {
        x.cos()
    }
    #[inline]
    pub fn sin_cos(x: f64) -> (f64, f64) {
        x.sin_cos()
    }
    #[inline]
    pub fn asin(x: f64) -> f64 {
        x.asin()
    }
    #[inline]
    pub fn atan2(y: f64, x: f64) -> f64 {
        y.atan2(x)
    }
    #[inline]
    pub fn floor(x: f64) -> f64 {
        x.floor()
    }
}

#[cfg(not(feature = "std"))]
mod imp {
    #[inline]
    pub fn sin(x: f64) -> f64 {
        libm::sin(x)
    }
    #[inline]
    pub fn cos(x: f64) -> f64 {
        libm::cos(x)
    }
    #[inline]
    pub fn sin_cos(x: f64) -> (f64, f64) {
        // As std's `sin_cos`: the sine and the cosine, each on its own.
        (libm::sin(x), libm::cos(x))
    }
    #[inline]
    pub fn asin(x: f64) -> f64 {
        libm::asin(x)
    }
    #[inline]
    pub fn atan2(y: f64, x: f64) -> f64 {
        libm::atan2(y, x)
    }
    #[inline]
    pub fn floor(x: f64) -> f64 {
        libm::floor(x)
    }
}

pub(crate) use imp::{asin, atan2, cos, floor, sin, sin_cos};

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_6};

    #[test]
    fn hand_checkable_values() {
        assert!((sin(FRAC_PI_6) - 0.5).abs() < 1e-15);
        assert!((cos(0.0) - 1.0).abs() == 0.0);
        let (s, c) = sin_cos(FRAC_PI_2);
        assert!((s - 1.0).abs() < 1e-15 && c.abs() < 1e-15);
        assert!((asin(1.0) - FRAC_PI_2).abs() < 1e-15);
        assert!((atan2(1.0, 0.0) - FRAC_PI_2).abs() < 1e-15);
        assert_eq!(floor(-0.5), -1.0);
    }
}
