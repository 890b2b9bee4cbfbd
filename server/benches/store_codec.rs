//! The store's channel codec on the bench hexbench must reproduce: seed 001's config 1 (90 s at
//! 1 kHz; 12 sensor channels, 6 pose channels, 6 commands), simulated once before the
//! measurements. `encode_channels` is what every job spends after its run to store it
//! (every channel once, the pose as FK residuals); `decode` is what reading a run back costs.
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use hexbench_server::store::codec;
use hexbench_server::{bridge, store};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let (job, out) = common::config1();
    let steps = bridge::sensor_resolution(job.bench());
    let hex = job.bench().hexapod();
    let blobs = store::encode_channels(&out.recording, &steps, Some(hex));
    let bytes: usize = blobs.iter().map(|b| b.data.len()).sum();
    let raw: usize = out.recording.channels.iter().chain(&out.recording.commands).map(|c| c.samples.len() * 8).sum();
    eprintln!("stored {bytes} bytes of {raw} raw ({:.2} %)", 100.0 * bytes as f64 / raw as f64);
    c.bench_function("encode_channels_seed001_config1", |b| {
        b.iter(|| black_box(store::encode_channels(&out.recording, &steps, Some(hex))))
    });
    let legs: Vec<&[f64]> =
        hexbench_core::layout::LEG_NAMES.iter().map(|n| out.recording.channel(n).expect("leg").samples.as_slice()).collect();
    let legs: [&[f64]; 6] = legs.try_into().expect("six");
    let pose_blobs: Vec<&[u8]> = blobs.iter().filter(|b| codec::is_pose_residual(&b.data)).map(|b| b.data.as_slice()).collect();
    c.bench_function("decode_channels_seed001_config1", |b| {
        b.iter(|| {
            for blob in blobs.iter().filter(|b| !codec::is_pose_residual(&b.data)) {
                black_box(codec::decode(&blob.data).expect("decodes"));
            }
            if let Ok(p) = <[&[u8]; 6]>::try_from(pose_blobs.as_slice()) {
                black_box(codec::decode_pose(hex, &legs, &p).expect("decodes"));
            }
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
