//! Every bench records exactly the channels its declared layout lists (hexbench-core's
//! `layout`), in that order and with those units, and the commands `cmd_x .. cmd_yaw`; the
//! observer's rows are the layout's rows.

use hexbench_core::layout::COMMANDS;
use hexbench_sim::{CycleObserver, JobSpec, RunOutput, ValidJob};

fn short_job(model: &str) -> ValidJob {
    let job = serde_json::json!({
        "version": 1,
        "bench": {"model": model},
        "payload": {"mass_kg": 20.0, "cog_m": [0.0, 0.0, 0.05]},
        "excitation": {"type": "move", "target": {"z": 1e-5}, "move_s": 0.1, "hold_s": 0.05},
        "sample_rate_hz": 1000.0,
        "seed": 3
    });
    let spec: JobSpec = serde_json::from_value(job).unwrap();
    spec.validate().unwrap()
}

/// Keeps the rows the loop hands out.
struct Rows(Vec<Vec<f64>>);

impl CycleObserver for Rows {
    fn cycle(&mut self, _step: usize, measured: &[f64]) -> bool {
        self.0.push(measured.to_vec());
        true
    }
}

fn check(job: &ValidJob, out: &RunOutput, rows: &Rows) {
    let layout = job.bench().layout();
    assert_eq!(out.channels.len(), layout.len(), "{}", layout.model);
    for (s, c) in out.channels.iter().zip(layout.channels) {
        assert_eq!((s.name.as_str(), s.unit.as_str()), (c.name, c.unit), "{} channel {}", layout.model, c.index);
        if let Some(step) = c.resolution {
            // At the default sensor parameters, readings sit on the declared lattice.
            assert!(s.samples.iter().all(|v| ((v / step).round() * step - v).abs() <= 1e-9 * v.abs().max(step)), "{}", c.name);
        }
    }
    assert!(out.commands.iter().map(|s| (s.name.as_str(), s.unit.as_str())).eq(COMMANDS.iter().map(|c| (c.name, c.unit))));
    assert_eq!(rows.0.len(), out.len());
    for (k, row) in rows.0.iter().enumerate() {
        assert_eq!(row.len(), layout.len());
        for (c, v) in row.iter().enumerate() {
            assert_eq!(v.to_bits(), out.channels[c].samples[k].to_bits(), "{} row {k} channel {c}", layout.model);
        }
    }
}

#[test]
fn each_bench_records_its_declared_layout() {
    for model in ["pneumatic", "electric"] {
        let job = short_job(model);
        let mut rows = Rows(Vec::new());
        let opts = hexbench_sim::RunOptions { sample_rate_hz: 1000.0, noise_scale: 1.0, seed: 3, record_truth: false };
        let out = job.bench().run_observed(&job.spec().payload, job.profile(), &opts, &mut |_| true, &mut rows).unwrap();
        assert!(out.completed);
        check(&job, &out, &rows);
    }
}
