//! Issue 2: no heap allocation inside the step loop of the pneumatic bench.
//!
//! A counting global allocator wraps the system allocator. Everything a run allocates
//! (the recorded channels, sized for the whole run up front) is allocated before its first
//! step, so the number of allocations must not grow with the number of steps: a run of 6 s
//! (6000 steps more) allocates exactly as often as a run of 1 s.
//!
//! This file holds a single test so that no other test thread allocates while it counts.

use std::alloc::System;

use hexbench_sim::JobSpec;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// Seed 001's config 1 (one loose part, a z sweep) shortened to `duration_s`.
fn config1(duration_s: f64) -> hexbench_sim::ValidJob {
    let text = include_str!("../../tests/faults/seed001-config1.json");
    let mut v: serde_json::Value = serde_json::from_str(text).expect("case file");
    v["job"]["excitation"]["duration_s"] = duration_s.into();
    v["job"]["excitation"]["fade_in_s"] = 0.2.into();
    v["job"]["excitation"]["fade_out_s"] = 0.2.into();
    let spec: JobSpec = serde_json::from_value(v["job"].clone()).expect("job spec");
    spec.validate().expect("valid job")
}

/// Heap allocations and reallocations made by one run of `job`.
fn allocations_of_run(job: &hexbench_sim::ValidJob) -> (usize, usize) {
    let region = Region::new(GLOBAL);
    let out = job.run(&mut |_| true).expect("run");
    let stats = region.change();
    assert!(out.completed);
    (stats.allocations, stats.reallocations)
}

#[test]
fn issue_2_the_step_loop_does_not_allocate() {
    let (short, long) = (config1(1.0), config1(7.0));
    // Warm-up: one-time allocations of the process (e.g. thread-local state) are not counted.
    allocations_of_run(&short);
    let a = allocations_of_run(&short);
    let b = allocations_of_run(&long);
    assert!(a.0 > 0, "the counter sees the run's own allocations");
    assert!(long.sample_count() > short.sample_count() + 5000);
    assert_eq!(a, b, "allocations (count, reallocations) of a 1 s run {a:?} and of a 7 s run {b:?} differ");
}
