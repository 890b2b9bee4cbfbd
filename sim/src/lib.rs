//! `hexbench-sim`: the hexapod test-bench simulator.
//!
//! A pure library: typed configs in, typed results out; no I/O, no async, no database.

pub mod error;
pub mod excitation;
/// The hexapod's geometry, kinematics and rotations live in `hexbench-core` (no_std, shared
/// with analysis and a controller's firmware); re-exported here under their old paths.
pub use hexbench_core::{geometry, kinematics, rotation};

pub use error::SimError;
pub use geometry::Geometry;
pub use kinematics::{FkError, FkOptions, Hexapod, JointAngles, LegState, Pose};
pub mod electric;
pub mod job;
pub mod mechanics;
pub mod output;
pub mod payload;
pub mod pneumatic;
pub mod sensors;
pub mod spring;
pub mod trajectory;

pub use job::{Bench, BenchSpec, JobSpec, NoiseSpec, ValidJob};
pub use output::{CycleObserver, RunOutput, Signal};
pub use payload::{LoosePart, Payload};
