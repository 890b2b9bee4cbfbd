//! The `hexbench` binary's library: the glue between the simulator, the analysis, the files
//! and the REST service. `sim` and `analysis` stay pure; every side effect is here.

pub mod bridge;
pub mod cli;
pub mod config;
pub mod expect;
pub mod http;
pub mod jobfile;
pub mod link;
pub mod offline;
pub mod pipeline;
pub mod regress;
pub mod scheduler;
pub mod serve;
pub mod store;
pub mod uff;

/// The software version stored with every run.
pub const SOFTWARE_VERSION: &str = env!("CARGO_PKG_VERSION");
