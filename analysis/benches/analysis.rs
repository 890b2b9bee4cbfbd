//! Detection speed: 90 s, 1 kHz, 18-channel recording against one baseline.
use criterion::{Criterion, criterion_group, criterion_main};
use hexbench_analysis::{BenchModel, DetectConfig, Detector};
use std::hint::black_box;

#[path = "../tests/common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    let base = common::simulate(&[common::rigid_part()], &common::Sweep::default(), &common::Noise::default(), 1);
    let run = common::simulate(&[common::Part::loose(0.5, 11.0, 0.02)], &common::Sweep::default(), &common::Noise::default(), 2);
    let model = common::TestBench;
    let m: &dyn BenchModel = &model;
    let mut det = Detector::new(DetectConfig::default());
    c.bench_function("detect_90s_1khz_18ch_with_model", |b| {
        b.iter(|| black_box(det.detect(&run, std::slice::from_ref(&base), Some(m)).unwrap()))
    });
    let mut det = Detector::new(DetectConfig::default());
    c.bench_function("detect_90s_1khz_18ch_pose_only", |b| {
        b.iter(|| black_box(det.detect(&run, std::slice::from_ref(&base), None).unwrap()))
    });
    // A stored baseline (a known-good run, or the specimen's initial run) prepared once, as
    // for every later run against it.
    let mut det = Detector::new(DetectConfig::default());
    let prepared = [det.prepare_baseline(base.clone(), Some(m)).unwrap()];
    c.bench_function("detect_90s_1khz_18ch_with_model_prepared_baseline", |b| {
        b.iter(|| black_box(det.analyze_prepared(&run, &prepared, Some(m)).unwrap().verdict))
    });
    let prepared = [det.prepare_baseline(base.clone(), None).unwrap()];
    c.bench_function("detect_90s_1khz_18ch_pose_only_prepared_baseline", |b| {
        b.iter(|| black_box(det.analyze_prepared(&run, &prepared, None).unwrap().verdict))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
