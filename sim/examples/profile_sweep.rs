//! Runs the seed 001 config-1 90 s sweep once, for instruction-count profiling of the step loop:
//! `valgrind --tool=callgrind --toggle-collect='hexbench_sim::job::ValidJob::run' target/release/examples/profile_sweep`
//! (the run itself: the loop of `sim/src/run.rs` with the pneumatic bench; no parsing or validation).
//! An optional argument repeats the run.
use hexbench_sim::JobSpec;

fn main() {
    let text = include_str!("../../tests/faults/seed001-config1.json");
    let v: serde_json::Value = serde_json::from_str(text).expect("case file");
    let spec: JobSpec = serde_json::from_value(v["job"].clone()).expect("job spec");
    let job = spec.validate().expect("valid job");
    let reps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    for _ in 0..reps {
        let out = job.run(&mut |_| true).expect("run");
        // A checksum of every recorded sample, to compare builds bit for bit.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for s in out.channels.iter().chain(out.commands.iter()) {
            for x in &s.samples {
                h = (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3);
            }
        }
        println!("samples {} checksum {h:016x} max_fk_iterations {}", out.channels[0].samples.len(), out.stats.max_fk_iterations);
    }
}
