//! The test object on the platform: body P and its loose parts B.
//!
//! Seed 001's load model (Fig. 3): body P sits rigidly on the plate; a body B is coupled to P
//! by a stiffness `K_B` and Rayleigh damping (eqs. 11-12). A rigid part is merged into P exactly
//! (its mass and inertia added by the parallel-axis theorem), never modelled as a stiff spring.

use nalgebra::{Matrix3, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::{SimError, compact};

/// Most loose parts one payload may carry (each adds six DOF to the state).
pub const MAX_LOOSE_PARTS: usize = 4;

/// Heaviest body (P or a loose part) a job may carry, in kg: far above any hexapod's payload,
/// and low enough that the simulator's state stays in range.
pub const MAX_MASS_KG: f64 = 10_000.0;

/// Farthest a centre of gravity or a part's position may lie from the platform centre, per
/// axis, in m.
pub const MAX_OFFSET_M: f64 = 10.0;

/// Largest principal moment of inertia, in kg m^2.
pub const MAX_INERTIA_KG_M2: f64 = 10_000.0;

/// The test object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Mass of body P, in kg.
    pub mass_kg: f64,
    /// Centre of gravity of P in the platform frame K, relative to the centre of the platform
    /// joint circle, in m (default: `[0, 0, 0.03]`).
    #[serde(default = "default_cog")]
    pub cog_m: [f64; 3],
    /// Principal moments of inertia of P about its centre of gravity, axes along K, in kg m^2
    /// (default: a solid steel cube of the same mass).
    #[serde(default)]
    pub inertia_kg_m2: Option<[f64; 3]>,
    /// Parts that may be loose (default: none).
    #[serde(default)]
    pub loose_parts: Vec<LoosePart>,
}

fn default_cog() -> [f64; 3] {
    [0.0, 0.0, 0.03]
}

/// Natural frequencies of a loose part on its mount, per relative DOF, in Hz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DofFrequencies {
    /// Translation along K's x, in Hz.
    pub x: f64,
    /// Translation along y, in Hz.
    pub y: f64,
    /// Translation along z, in Hz.
    pub z: f64,
    /// Rotation about x, in Hz.
    pub roll: f64,
    /// Rotation about y, in Hz.
    pub pitch: f64,
    /// Rotation about z, in Hz.
    pub yaw: f64,
}

impl DofFrequencies {
    /// As an array in DOF order (x, y, z, roll, pitch, yaw).
    pub fn to_array(&self) -> [f64; 6] {
        [self.x, self.y, self.z, self.roll, self.pitch, self.yaw]
    }
}

/// A second body B on a spring: a part that has worked loose (seed 001's body B).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoosePart {
    /// Optional label.
    #[serde(default)]
    pub name: Option<String>,
    /// Mass of B, in kg.
    pub mass_kg: f64,
    /// Principal moments of inertia of B about its centre of gravity, in kg m^2 (default: a
    /// solid steel cube of the same mass).
    #[serde(default)]
    pub inertia_kg_m2: Option<[f64; 3]>,
    /// Where B's centre of gravity sits when its mount is unloaded, in K relative to the
    /// centre of the platform joint circle, in m.
    pub position_m: [f64; 3],
    /// Natural frequency of B on its mount per relative DOF (the stiffness is
    /// `k = m (2 pi f)^2`, rotational `k = J (2 pi f)^2`), in Hz.
    pub freq_hz: DofFrequencies,
    /// Damping ratio of every relative DOF (Rayleigh damping of seed 001 eq. 11,
    /// `d = 2 zeta sqrt(k m)`), dimensionless.
    pub damping_ratio: f64,
    /// Time at which the part works loose, in s; rigid before (default: loose from the start).
    #[serde(default)]
    pub onset_s: Option<f64>,
    /// Clearance of the translational mount, in m: the spring acts only beyond `|u| > gap`,
    /// so the part rattles between end stops (default: none, a linear mount).
    #[serde(default)]
    pub gap_m: Option<f64>,
    /// A rigid part: merged into P for the whole run (default: `false`).
    #[serde(default)]
    pub rigid: bool,
}

const STEEL_DENSITY_KG_M3: f64 = 7850.0;

/// Principal inertia of a solid steel cube of mass `m`: `m a^2 / 6`, `a = (m / rho)^(1/3)`.
pub fn steel_cube_inertia(mass_kg: f64) -> [f64; 3] {
    let a = (mass_kg / STEEL_DENSITY_KG_M3).cbrt();
    [mass_kg * a * a / 6.0; 3]
}

fn check_offset3(field: String, v: &[f64; 3]) -> Result<(), SimError> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= MAX_OFFSET_M) {
        Ok(())
    } else {
        Err(SimError::invalid(field, format!("must be finite numbers within +-{MAX_OFFSET_M} m")))
    }
}

fn check_mass(field: String, m: f64) -> Result<(), SimError> {
    if m.is_finite() && m > 0.0 && m <= MAX_MASS_KG {
        Ok(())
    } else {
        Err(SimError::invalid(field, format!("must be a positive mass up to {MAX_MASS_KG} kg, got {}", compact(m))))
    }
}

fn check_inertia(field: String, v: &[f64; 3]) -> Result<(), SimError> {
    if !v.iter().all(|x| x.is_finite() && *x > 0.0 && *x <= MAX_INERTIA_KG_M2) {
        return Err(SimError::invalid(field, format!("principal moments must be positive, up to {MAX_INERTIA_KG_M2} kg m^2")));
    }
    // Triangle inequality of principal moments of a real body.
    let [a, b, c] = *v;
    if a > b + c + 1e-12 || b > a + c + 1e-12 || c > a + b + 1e-12 {
        return Err(SimError::invalid(field, "principal moments violate the triangle inequality (no real body has them)"));
    }
    Ok(())
}

impl Payload {
    /// Checks every field; `field` is the JSON path prefix (e.g. `payload`).
    pub fn validate(&self, field: &str, duration_s: f64, nyquist_hz: f64) -> Result<(), SimError> {
        check_mass(format!("{field}.mass_kg"), self.mass_kg)?;
        check_offset3(format!("{field}.cog_m"), &self.cog_m)?;
        if let Some(i) = &self.inertia_kg_m2 {
            check_inertia(format!("{field}.inertia_kg_m2"), i)?;
        }
        if self.loose_parts.len() > MAX_LOOSE_PARTS {
            return Err(SimError::invalid(
                format!("{field}.loose_parts"),
                format!("at most {MAX_LOOSE_PARTS} parts, got {}", self.loose_parts.len()),
            ));
        }
        for (k, p) in self.loose_parts.iter().enumerate() {
            p.validate(&format!("{field}.loose_parts[{k}]"), duration_s, nyquist_hz)?;
        }
        Ok(())
    }

    /// Total mass of the test object, P plus every part, in kg.
    pub fn total_mass_kg(&self) -> f64 {
        self.mass_kg + self.loose_parts.iter().map(|p| p.mass_kg).sum::<f64>()
    }

    /// The same payload with every loose part made rigid: the rigid twin.
    pub fn rigid_twin(&self) -> Payload {
        let mut p = self.clone();
        for part in &mut p.loose_parts {
            part.rigid = true;
        }
        p
    }
}

impl LoosePart {
    fn validate(&self, field: &str, duration_s: f64, nyquist_hz: f64) -> Result<(), SimError> {
        check_mass(format!("{field}.mass_kg"), self.mass_kg)?;
        if let Some(i) = &self.inertia_kg_m2 {
            check_inertia(format!("{field}.inertia_kg_m2"), i)?;
        }
        check_offset3(format!("{field}.position_m"), &self.position_m)?;
        for (n, f) in hexbench_core::layout::DOF_NAMES.iter().zip(self.freq_hz.to_array()) {
            if !(f.is_finite() && f > 0.0) {
                return Err(SimError::invalid(format!("{field}.freq_hz.{n}"), format!("must be a positive frequency, got {}", compact(f))));
            }
            if f >= 0.25 * nyquist_hz {
                return Err(SimError::invalid(
                    format!("{field}.freq_hz.{n}"),
                    format!(
                        "{f} Hz is too close to the Nyquist frequency {nyquist_hz} Hz for the integrator (keep it below a quarter of it)"
                    ),
                ));
            }
        }
        if !(self.damping_ratio.is_finite() && self.damping_ratio >= 0.0 && self.damping_ratio < 1.0) {
            return Err(SimError::invalid(
                format!("{field}.damping_ratio"),
                format!("must be in [0, 1), got {}", compact(self.damping_ratio)),
            ));
        }
        if let Some(t) = self.onset_s
            && !(t.is_finite() && t >= 0.0 && t <= duration_s)
        {
            return Err(SimError::invalid(
                format!("{field}.onset_s"),
                format!("must lie within the run (0..{duration_s} s), got {}", compact(t)),
            ));
        }
        if let Some(g) = self.gap_m
            && !(g.is_finite() && g > 0.0 && g < 0.02)
        {
            return Err(SimError::invalid(format!("{field}.gap_m"), format!("must be in (0, 0.02) m, got {}", compact(g))));
        }
        Ok(())
    }

    /// Principal inertia used (given or the steel-cube default), in kg m^2.
    pub fn inertia(&self) -> [f64; 3] {
        self.inertia_kg_m2.unwrap_or_else(|| steel_cube_inertia(self.mass_kg))
    }

    /// Diagonal mount stiffness `K_B` (N/m, N m/rad) per relative DOF.
    pub fn stiffness(&self) -> Vector6<f64> {
        let i = self.inertia();
        let m = [self.mass_kg, self.mass_kg, self.mass_kg, i[0], i[1], i[2]];
        let f = self.freq_hz.to_array();
        Vector6::from_fn(|k, _| m[k] * (std::f64::consts::TAU * f[k]).powi(2))
    }

    /// Diagonal Rayleigh damping (seed 001 eq. 11): `d = 2 zeta sqrt(k m)` per relative DOF.
    pub fn damping(&self) -> Vector6<f64> {
        let i = self.inertia();
        let m = [self.mass_kg, self.mass_kg, self.mass_kg, i[0], i[1], i[2]];
        let k = self.stiffness();
        Vector6::from_fn(|j, _| 2.0 * self.damping_ratio * (k[j] * m[j]).sqrt())
    }
}

/// Mass properties of one rigid body: mass, centre of gravity and inertia about it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Mass, in kg.
    pub mass_kg: f64,
    /// Centre of gravity in the body's reference frame, in m.
    pub cog_m: Vector3<f64>,
    /// Inertia tensor about the centre of gravity, in kg m^2.
    pub inertia_kg_m2: Matrix3<f64>,
}

impl MassProperties {
    /// A body with principal inertia along the reference axes.
    pub fn new(mass_kg: f64, cog_m: Vector3<f64>, principal: [f64; 3]) -> Self {
        Self { mass_kg, cog_m, inertia_kg_m2: Matrix3::from_diagonal(&Vector3::from(principal)) }
    }

    /// Nothing: the neutral element of [`MassProperties::merge`].
    pub fn zero() -> Self {
        Self { mass_kg: 0.0, cog_m: Vector3::zeros(), inertia_kg_m2: Matrix3::zeros() }
    }

    /// The composite of two bodies fixed to each other (parallel-axis theorem).
    pub fn merge(&self, other: &MassProperties) -> MassProperties {
        let m = self.mass_kg + other.mass_kg;
        if m == 0.0 {
            return *self;
        }
        let c = (self.cog_m * self.mass_kg + other.cog_m * other.mass_kg) / m;
        let shift = |b: &MassProperties| {
            let d = b.cog_m - c;
            b.inertia_kg_m2 + b.mass_kg * (Matrix3::identity() * d.dot(&d) - d * d.transpose())
        };
        MassProperties { mass_kg: m, cog_m: c, inertia_kg_m2: shift(self) + shift(other) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn merging_two_point_masses_gives_the_dumbbell_inertia() {
        let a = MassProperties::new(1.0, Vector3::new(-0.5, 0.0, 0.0), [0.0; 3]);
        let b = MassProperties::new(1.0, Vector3::new(0.5, 0.0, 0.0), [0.0; 3]);
        let c = a.merge(&b);
        assert_relative_eq!(c.mass_kg, 2.0);
        assert_relative_eq!(c.cog_m.norm(), 0.0);
        // I_yy = I_zz = 2 * 1 * 0.5^2 = 0.5, I_xx = 0.
        assert_relative_eq!(c.inertia_kg_m2[(1, 1)], 0.5);
        assert_relative_eq!(c.inertia_kg_m2[(2, 2)], 0.5);
        assert_relative_eq!(c.inertia_kg_m2[(0, 0)], 0.0);
    }

    #[test]
    fn mount_stiffness_gives_the_configured_frequency() {
        let p = LoosePart {
            name: None,
            mass_kg: 0.5,
            inertia_kg_m2: None,
            position_m: [0.0; 3],
            freq_hz: DofFrequencies { x: 1.0, y: 1.0, z: 11.0, roll: 1.0, pitch: 1.0, yaw: 1.0 },
            damping_ratio: 0.02,
            onset_s: None,
            gap_m: None,
            rigid: false,
        };
        let k = p.stiffness()[2];
        assert_relative_eq!((k / 0.5).sqrt() / std::f64::consts::TAU, 11.0, epsilon = 1e-12);
        assert_relative_eq!(p.damping()[2], 2.0 * 0.02 * (k * 0.5).sqrt());
    }
}
