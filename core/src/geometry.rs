//! The hexapod's geometry: joint circles, pair spacing, neutral height and joint positions.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::math;

/// What is wrong with a geometry field.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryProblem {
    /// A length or angle that is zero, negative or not finite (the value).
    #[error("must be a positive finite number, got {0}")]
    NotPositive(f64),
    /// The joints of a pair are so far apart that they reach the next pair.
    #[error("must be smaller than the distance between pairs")]
    PairsOverlap,
    /// A component of the TCP offset is not finite.
    #[error("must be finite")]
    NotFinite,
}

/// An invalid geometry: the field's JSON path (`path.field`) and what is wrong with it.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("{path}.{field}: {problem}")]
pub struct GeometryError<'a> {
    /// JSON path of the geometry, as given to [`Geometry::validate`].
    pub path: &'a str,
    /// The offending field of the geometry, e.g. `neutral_height_m`.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: GeometryProblem,
}

/// Geometry of a 6-6 Stewart platform with paired joints.
///
/// The platform's joint pairs sit at azimuths 0, 120 and 240 degrees (so the platform has a
/// corner on +x), the base pairs at 60, 180 and 300 degrees. Leg `2k` (0-based) runs from the
/// platform joint at `120 k - d_p` to the base joint at `120 k - 60 + d_b`, leg `2k + 1` from
/// `120 k + d_p` to `120 k + 60 - d_b`, where `d` is the half-angle of a pair on its circle.
/// Defaults: seed 000's bench (base diameter 0.4 m, platform diameter 0.3 m, 0.05 m between
/// the joints of a pair, neutral height 0.4 m); seed 001 gives no dimensions, so its
/// pneumatic bench uses the same.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Geometry {
    /// Radius of the base joint circle, in m (default: `0.2`).
    pub base_radius_m: f64,
    /// Radius of the platform joint circle, in m (default: `0.15`).
    pub platform_radius_m: f64,
    /// Distance between the two joints of a base pair, in m (default: `0.05`).
    pub base_pair_spacing_m: f64,
    /// Distance between the two joints of a platform pair, in m (default: `0.05`).
    pub platform_pair_spacing_m: f64,
    /// Height of the platform joint plane over the base joint plane in the neutral pose,
    /// in m (default: `0.4`).
    pub neutral_height_m: f64,
    /// Offset `r_TP` of the tool centre point P from the platform frame's origin (the centre
    /// of the platform joint circle), in K, in m (default: `[0, 0, 0]`). The pose `q` is the
    /// pose of P.
    pub tcp_offset_m: [f64; 3],
    /// Largest angle between a leg and its universal joint's neutral axis (the leg direction
    /// in the neutral pose), at the base and at the platform, in rad (default: `0.6`, about
    /// 34 degrees).
    pub max_joint_angle_rad: f64,
}

impl Default for Geometry {
    fn default() -> Self {
        Self {
            base_radius_m: 0.2,
            platform_radius_m: 0.15,
            base_pair_spacing_m: 0.05,
            platform_pair_spacing_m: 0.05,
            neutral_height_m: 0.4,
            tcp_offset_m: [0.0; 3],
            max_joint_angle_rad: 0.6,
        }
    }
}

impl Geometry {
    /// Checks that the geometry is physically meaningful; `field` (the JSON path of the
    /// geometry, e.g. `bench.params.geometry`) prefixes the error's path.
    ///
    /// # Errors
    /// The first field that is not positive and finite, a pair spacing that does not leave
    /// room between the pairs, or a non-finite TCP offset.
    pub fn validate<'a>(&self, field: &'a str) -> Result<(), GeometryError<'a>> {
        let err = |name, problem| Err(GeometryError { path: field, field: name, problem });
        let positive = [
            ("base_radius_m", self.base_radius_m),
            ("platform_radius_m", self.platform_radius_m),
            ("base_pair_spacing_m", self.base_pair_spacing_m),
            ("platform_pair_spacing_m", self.platform_pair_spacing_m),
            ("neutral_height_m", self.neutral_height_m),
            ("max_joint_angle_rad", self.max_joint_angle_rad),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return err(name, GeometryProblem::NotPositive(v));
            }
        }
        if self.base_pair_spacing_m >= 2.0 * self.base_radius_m * math::sin(core::f64::consts::PI / 3.0) {
            return err("base_pair_spacing_m", GeometryProblem::PairsOverlap);
        }
        if self.platform_pair_spacing_m >= 2.0 * self.platform_radius_m * math::sin(core::f64::consts::PI / 3.0) {
            return err("platform_pair_spacing_m", GeometryProblem::PairsOverlap);
        }
        if self.tcp_offset_m.iter().any(|v| !v.is_finite()) {
            return err("tcp_offset_m", GeometryProblem::NotFinite);
        }
        Ok(())
    }

    /// Azimuths (rad) of the base joints `a_i` and platform joints `b_i`, leg by leg.
    pub fn joint_azimuths_rad(&self) -> ([f64; 6], [f64; 6]) {
        let d_b = math::asin(0.5 * self.base_pair_spacing_m / self.base_radius_m);
        let d_p = math::asin(0.5 * self.platform_pair_spacing_m / self.platform_radius_m);
        let deg = core::f64::consts::PI / 180.0;
        let mut base = [0.0; 6];
        let mut plat = [0.0; 6];
        for k in 0..3 {
            let c = 120.0 * k as f64 * deg;
            plat[2 * k] = c - d_p;
            plat[2 * k + 1] = c + d_p;
            base[2 * k] = c - 60.0 * deg + d_b;
            base[2 * k + 1] = c + 60.0 * deg - d_b;
        }
        (base, plat)
    }

    /// Base joint centres `a_i` in I and platform joint centres `b_i` in K, in m.
    pub fn joints(&self) -> ([Vector3<f64>; 6], [Vector3<f64>; 6]) {
        let (ab, ap) = self.joint_azimuths_rad();
        let base = ab.map(|t| Vector3::new(self.base_radius_m * math::cos(t), self.base_radius_m * math::sin(t), 0.0));
        let plat = ap.map(|t| Vector3::new(self.platform_radius_m * math::cos(t), self.platform_radius_m * math::sin(t), 0.0));
        (base, plat)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn pairs_are_spaced_as_configured() {
        let g = Geometry::default();
        let (a, b) = g.joints();
        for k in 0..3 {
            assert_relative_eq!((a[2 * k] - a[(2 * k + 5) % 6]).norm(), 0.05, epsilon = 1e-12);
            assert_relative_eq!((b[2 * k] - b[2 * k + 1]).norm(), 0.05, epsilon = 1e-12);
        }
        for v in a.iter() {
            assert_relative_eq!(v.norm(), 0.2, epsilon = 1e-12);
        }
    }

    #[test]
    fn platform_has_a_corner_on_plus_x() {
        let (_, b) = Geometry::default().joints();
        assert_relative_eq!((b[0] + b[1]).y, 0.0, epsilon = 1e-12);
        assert!((b[0] + b[1]).x > 0.29);
    }

    #[test]
    fn bad_geometry_names_the_field() {
        let g = Geometry { neutral_height_m: -1.0, ..Geometry::default() };
        let e = g.validate("bench.geometry").unwrap_err();
        assert_eq!(e.field, "neutral_height_m");
        assert_eq!(e.problem, GeometryProblem::NotPositive(-1.0));
        assert_eq!(std::format!("{e}"), "bench.geometry.neutral_height_m: must be a positive finite number, got -1");
        let g = Geometry { base_pair_spacing_m: 0.35, ..Geometry::default() };
        assert_eq!(g.validate("g").unwrap_err().problem, GeometryProblem::PairsOverlap);
    }
}
