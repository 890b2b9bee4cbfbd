//! What the server's benches start from: seed 001's config 1 from the catalog (the bench
//! hexbench must reproduce), run once through the pipeline, with its rigid twin, before the
//! measurements.
use hexbench_analysis::DetectConfig;
use hexbench_server::{jobfile, pipeline};
use hexbench_sim::ValidJob;

/// The validated job of `tests/faults/seed001-config1.json` and its outcome.
pub fn config1() -> (ValidJob, pipeline::Outcome) {
    let case = concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/faults/seed001-config1.json");
    let text = std::fs::read_to_string(case).expect("the catalog case");
    let (_doc, job) = jobfile::parse_and_validate(&text).expect("a valid job");
    let out =
        pipeline::run(&pipeline::InProcess, &job, pipeline::Baseline::RigidTwin, &DetectConfig::default(), &mut |_| true).expect("the run");
    (job, out)
}
