//! `hexbench-sim`: the hexapod test-bench simulator.
//!
//! A pure library: typed configs in, typed results out; no I/O, no async, no database.

pub mod error;
pub mod excitation;
pub mod geometry;
pub mod kinematics;
pub mod rotation;

pub use error::SimError;
pub use geometry::Geometry;
pub use kinematics::{FkOptions, Hexapod, JointAngles, LegState, Pose};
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
