//! `hexbench-sim`: the hexapod test-bench simulator.
//!
//! A pure library: typed configs in, typed results out; no I/O, no async, no database.
//!
//! | module | concept |
//! |---|---|
//! | [`job`] | the job spec, validated into a [`ValidJob`]; [`Bench`], either model |
//! | `run` | one run: [`RunOptions`], the payload models, the sample loop both benches share, RK4 |
//! | [`pneumatic`] | seed 001's muscle hexapod: muscles, valves, controllers, channels |
//! | [`electric`] | seed 000's stepper hexapod: drives, vector control, friction, channels |
//! | [`mechanics`], [`payload`], [`spring`] | platform and loose-part dynamics, payload, centre spring |
//! | [`geometry`], [`kinematics`], [`rotation`] | re-exported from `hexbench-core`: the hexapod's geometry, inverse and forward kinematics |
//! | [`excitation`], [`trajectory`] | sweeps, dwells and moves; set points over time |
//! | [`sensors`], [`output`] | sensor noise and quantisation; a run's recorded channels, [`CycleObserver`] |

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
mod run;
pub mod sensors;
pub mod spring;
pub mod trajectory;

pub use job::{Bench, BenchSpec, Confirm, JobSpec, NoiseSpec, ValidJob, overlay};
pub use output::{CycleObserver, RunOutput, Signal};
pub use payload::{LoosePart, Payload};
pub use run::RunOptions;
