//! Analysis time of a catalog case on its own bench model (the pneumatic or electric bench's
//! force model and pose-dependent Jacobian), for profiling:
//! `target/release/examples/profile_case tests/faults/seed001-config1.json 40`.
//! Simulates the case's run and rigid twin once, then analyses them `reps` times (raw and
//! against a prepared baseline) and prints the fastest and the median wall time to stderr.
use hexbench_analysis::{DetectConfig, Detector};
use hexbench_server::{bridge, jobfile, pipeline};
use std::time::{Duration, Instant};

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("usage: profile_case CASE.json [REPS]");
    let reps: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(20);
    let text = std::fs::read_to_string(&path).expect("read the case file");
    let (_doc, job) = jobfile::parse_and_validate(&text).expect("a valid job");
    let out =
        pipeline::run(&pipeline::InProcess, &job, pipeline::Baseline::RigidTwin, &DetectConfig::default(), &mut |_| true).expect("the run");
    let model = bridge::model_of(job.bench(), Some(&job.spec().payload));
    let m = Some(model.as_ref() as &dyn hexbench_analysis::BenchModel);
    let mut det = Detector::new(DetectConfig::default());
    let prepared = [det.prepare_baseline(hexbench_analysis::Recording::clone(&out.baselines[0]), m).expect("prepared baseline")];
    for name in ["raw", "prepared"] {
        let mut times: Vec<Duration> = Vec::with_capacity(reps);
        for _ in 0..reps {
            let t = Instant::now();
            let a = if name == "raw" {
                det.analyze_refs(&out.recording, &[out.baselines[0].as_ref()], m)
            } else {
                det.analyze_prepared(&out.recording, &prepared, m)
            };
            std::hint::black_box(a.expect("analysis"));
            times.push(t.elapsed());
        }
        times.sort();
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        eprintln!("{name}: min {:.2} ms, median {:.2} ms over {reps} analyses", ms(times[0]), ms(times[reps / 2]));
    }
}
