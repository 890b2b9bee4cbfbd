//! Analysis speed on the bench hexbench must reproduce: seed 001's config 1 (a 0.5 kg part at
//! 11 Hz on the pneumatic muscle hexapod; 100 s at 1 kHz, 24 channels), analysed with the
//! pneumatic bench's own force model (eq. 15) and pose-dependent Jacobian, against its rigid
//! twin: from the recordings, and against the twin prepared once as a stored baseline is.
//! The run and the twin are simulated once, before the measurements.
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use hexbench_analysis::{BenchModel, DetectConfig, Detector};
use hexbench_server::bridge;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (job, out) = common::config1();
    let model = bridge::model_of(job.bench(), Some(&job.spec().payload));
    let m: Option<&dyn BenchModel> = Some(model.as_ref());
    let mut det = Detector::new(DetectConfig::default());
    c.bench_function("seed001_config1_pneumatic_model", |b| {
        b.iter(|| black_box(det.analyze_refs(&out.recording, &[out.baselines[0].as_ref()], m).unwrap()))
    });
    let prepared = [det.prepare_baseline(hexbench_analysis::Recording::clone(&out.baselines[0]), m).unwrap()];
    c.bench_function("seed001_config1_pneumatic_model_prepared_baseline", |b| {
        b.iter(|| black_box(det.analyze_prepared(&out.recording, &prepared, m).unwrap()))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
