//! Runs one detection (with and without the bench model) for instruction-count profiling:
//! `valgrind --tool=callgrind --toggle-collect='hexbench_analysis::detect::Detector::detect' target/release/examples/profile_detect`
//! (a pattern like `*Detector*analyze*` also matches `analyze`'s closures, and each match
//! toggles collection, so the work inside them would be left out).
//! With more than one repetition it also prints the fastest and the median wall time per
//! detection to stderr (a quick check without criterion).
use hexbench_analysis::{BenchModel, DetectConfig, Detector};
use std::time::{Duration, Instant};

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let base = common::simulate(&[common::rigid_part()], &common::Sweep::default(), &common::Noise::default(), 1);
    let run = common::simulate(&[common::Part::loose(0.5, 11.0, 0.02)], &common::Sweep::default(), &common::Noise::default(), 2);
    let model = common::TestBench;
    let m: &dyn BenchModel = &model;
    let mut det = Detector::new(DetectConfig::default());
    // Arguments: repetitions (default 1), then "model", "pose", "model-prepared",
    // "pose-prepared", "both" (model and pose, the default) or "all".
    let reps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(1);
    let mode = std::env::args().nth(2).unwrap_or_else(|| "both".into());
    for (name, model, prepared) in
        [("model", Some(m), false), ("pose", None, false), ("model-prepared", Some(m), true), ("pose-prepared", None, true)]
    {
        if mode != "both" && mode != name && mode != "all" {
            continue;
        }
        if mode == "both" && prepared {
            continue;
        }
        let pb = [det.prepare_baseline(base.clone(), model).unwrap()];
        let mut times: Vec<Duration> = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t = Instant::now();
            let v = if prepared {
                det.analyze_prepared(&run, &pb, model).unwrap().verdict
            } else {
                det.detect(&run, std::slice::from_ref(&base), model).unwrap()
            };
            times.push(t.elapsed());
            if reps == 1 {
                println!("{}", serde_json::to_string(&v).unwrap());
            }
        }
        if reps > 1 {
            times.sort();
            eprintln!("{name}: min {:.2} ms, median {:.2} ms over {reps} detections", ms(times[0]), ms(times[reps / 2]));
        }
    }
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
