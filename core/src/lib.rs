//! `hexbench-core`: what every side of hexbench shares with a controller's firmware.
//!
//! `#![no_std]`, and nothing here allocates: fixed-size nalgebra types, `const` tables and
//! caller-owned byte buffers. Seed 000 runs its kinematics on an STM32F103 (Cortex-M3); this
//! crate builds for `thumbv7m-none-eabi` without its `std` feature.
//!
//! | module | what | seed |
//! |---|---|---|
//! | [`geometry`] | joint circles, pair spacing, neutral height, joint positions | 000 |
//! | [`rotation`] | Cardan angles, `A_IK`, the angular-velocity matrix `H` | 001 eq. 3 |
//! | [`kinematics`] | inverse kinematics, the Jacobian, Newton-Raphson forward kinematics | 001 eqs. 1-5, 000 eqs. 1-2 |
//! | [`layout`] | each bench's declared channels: name, unit, kind, resolution, index | |
//! | [`frame`] | the bench link's frame codec (docs/PROTOCOL.md) | |
//!
//! The `std` feature (on by default; the simulator, analysis and the service use it) makes the
//! math std's `f64` methods, so results are bit for bit those of the std build; without it,
//! `libm`'s ([`math`](crate::math) is private: the kinematics is the interface).
#![no_std]
#![deny(missing_docs)]

#[cfg(any(feature = "std", test))]
extern crate std;

pub mod frame;
pub mod geometry;
pub mod kinematics;
pub mod layout;
mod math;
pub mod rotation;

pub use geometry::{Geometry, GeometryError, GeometryProblem};
pub use kinematics::{FkError, FkOptions, Hexapod, JointAngles, LegState, Pose};
pub use layout::{BenchLayout, ChannelKind, ChannelSpec, Span};
