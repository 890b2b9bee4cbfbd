//! The `hexbench` binary's library: the glue between the simulator, the analysis, the files
//! and the REST service. `sim` and `analysis` stay pure; every side effect is here.

pub mod bridge;
pub mod catalog;
pub mod cli;
pub mod config;
pub mod expect;
pub mod http;
pub mod job;
pub mod jobfile;
pub mod link;
pub mod metrics;
pub mod offline;
pub mod pipeline;
pub mod regress;
pub mod report;
pub mod scheduler;
pub mod signatures;
pub mod store;
pub mod study;
pub mod summary;
pub mod twin_cache;
pub mod uff;

/// The software version stored with every run and regression: the crate version and the git
/// commit it was built from (`0.1.0+1a2b3c4`; `+unknown` when built outside a git checkout).
pub const SOFTWARE_VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), "+", env!("HEXBENCH_GIT_COMMIT"));
