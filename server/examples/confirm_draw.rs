//! The confirmation measurements of one draw of the default study, for diagnosis:
//! `target/release/examples/confirm_draw SEED INDEX`. Runs the draw's job as the study does,
//! then prints each confirmation (why it was needed, its sweep, its judgement) and the
//! candidates its own analysis found and rejected, with the rule.
use hexbench_analysis::DetectConfig;
use hexbench_analysis::detect::confirm::ConfirmConfig;
use hexbench_server::study::{self, StudySpec};
use hexbench_server::{bridge, pipeline};

fn main() {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().and_then(|s| s.parse().ok()).expect("usage: confirm_draw SEED INDEX");
    let index: usize = args.next().and_then(|s| s.parse().ok()).expect("usage: confirm_draw SEED INDEX");
    let spec = StudySpec::default();
    let d = study::draw(&spec, seed, index).expect("a feasible draw");
    println!("draw {index}: {} {} {} {}, noise {:.1}x, {:?}", d.bench, d.sweep_dof, d.law, d.amplitude, d.noise_scale, d.baseline);
    for p in &d.parts {
        println!("  part {:.3} kg at {:.2} Hz, zeta {:.3}, axes {:?}", p.mass_kg, p.freq_hz, p.damping_ratio, p.loose_axes);
    }
    let baseline = match &d.baseline_job {
        None => pipeline::Baseline::RigidTwin,
        Some(b) => pipeline::Baseline::Recordings(vec![bridge::recording_of(&b.run(&mut |_| true).expect("the baseline run"))]),
    };
    let detect = DetectConfig::default();
    let o = pipeline::run(&pipeline::InProcess, &d.job, baseline, &detect, &mut |_| true).expect("the run");
    let a = o.analysis.expect("an analysis");
    for f in a.verdict.findings.iter().chain(&a.verdict.unconfirmed) {
        println!(
            "finding {:.3} Hz zeta {:.4} snr {:.1} mass {:?}: {:?}",
            f.frequency_hz, f.damping_ratio, f.snr, f.mass_kg, f.confirmation
        );
    }
    let cfg = ConfirmConfig::default();
    for c in &o.confirmations {
        if c.recording.is_empty() {
            continue;
        }
        let valid = c.spec.validate().expect("the confirmation's job");
        let twin = c.spec.rigid_twin(c.twin_seed).validate().expect("its twin").run(&mut |_| true).expect("the twin run");
        let twin = std::sync::Arc::new(bridge::recording_of(&twin));
        let found = pipeline::analyze(&valid, &c.recording, &[twin], &pipeline::confirmation_detect(&detect, &cfg)).expect("its analysis");
        println!("confirmation of {:.3} Hz: band {:.2?}, {} findings", c.candidate_hz, found.band_hz, found.verdict.findings.len());
        for f in &found.verdict.findings {
            println!("  found {:.3} Hz zeta {:.4} snr {:.1}", f.frequency_hz, f.damping_ratio, f.snr);
        }
        for r in &found.rejected {
            println!("  rejected {:.3} Hz zeta {:.4} snr {:.1}: {:?}", r.frequency_hz, r.damping_ratio, r.snr, r.reason);
        }
    }
}
