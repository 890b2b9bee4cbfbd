//! The electric bench (seed 000, issue 6): the positioning case meets the specification, the
//! trajectory check refuses seed 001's sweep before it runs and accepts a feasible one.
//!
//! The positioning judgement is analysis's (from a recording); the simulator's truth is judged
//! by the same code through a recording of the true legs and pose.

use std::path::PathBuf;

use hexbench_analysis::{Channel, PositioningReport, PositioningTolerance, Recording, final_command_pose, positioning_report};
use hexbench_sim::{JobSpec, RunOutput, SimError, ValidJob};

fn case(name: &str) -> JobSpec {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("faults").join(format!("{name}.json"));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    serde_json::from_value(v["job"].clone()).unwrap()
}

/// The run's recording: its measured channels (`truth == false`), or the simulator's true
/// legs and pose under the measured channels' names (`true_leg_1` as `leg_1`, `true_x` as `x`).
fn recording(out: &RunOutput, truth: bool) -> Recording {
    let conv = |s: &hexbench_sim::Signal| Channel::new(s.name.clone(), s.unit.clone(), s.samples.clone());
    let channels = if truth {
        out.truth.iter().filter_map(|s| s.name.strip_prefix("true_").map(|n| Channel::new(n, s.unit.clone(), s.samples.clone()))).collect()
    } else {
        out.channels.iter().map(conv).collect()
    };
    Recording { sample_rate_hz: out.sample_rate_hz, channels, commands: out.commands.iter().map(conv).collect() }
}

/// The reports of a positioning job from the encoders and from simulator truth.
fn reports(job: &ValidJob) -> [PositioningReport; 2] {
    let out = job.run_with(true, &mut |_| true).unwrap();
    let hex = job.bench().hexapod();
    let tol = PositioningTolerance::default();
    [false, true].map(|truth| {
        let rec = recording(&out, truth);
        let target = final_command_pose(&rec, &hex.neutral_pose()).unwrap();
        positioning_report(&rec, hex, &target, &tol).unwrap()
    })
}

/// Acceptance: the seed's positioning case meets +-0.01 mm and +-30 arcsec in steady state
/// (measured by the encoders and in simulator truth).
#[test]
fn seed000_positioning_case_meets_0_01_mm_and_30_arcsec() {
    let job = case("seed000-positioning").validate().unwrap();
    for (source, r) in ["measured", "truth"].iter().zip(reports(&job)) {
        println!("{source}: {}", r.summary());
        assert!(r.within_tolerance, "{source}");
        assert!(r.settling_time_s.is_some_and(|t| t < 1.5));
    }
}

/// Friction-free vs seed friction vs friction scaled to 25 % of the rated force
/// (`friction_scale` = 0.25 K_w K_m I_rated / f_ba): all meet the specification in truth; the
/// numbers are printed (`--nocapture`).
#[test]
fn seed000_positioning_with_and_without_friction() {
    let d = hexbench_sim::electric::DriveParams::default();
    let scale_25 = 0.25 * d.rated_force_n() / d.friction.breakaway_force_n();
    for (label, scale) in [("friction-free", 0.0), ("seed friction", 1.0), ("friction 25 % rated", scale_25)] {
        let mut spec = case("seed000-positioning");
        match &mut spec.bench {
            hexbench_sim::BenchSpec::Electric { params } => params.friction_scale = scale,
            hexbench_sim::BenchSpec::Pneumatic { .. } => panic!("the positioning case runs on the electric bench"),
        }
        let [m, t] = reports(&spec.validate().unwrap());
        println!("{label} (scale {scale:.1}): measured: {}", m.summary());
        println!("{label}: truth: {}", t.summary());
        assert!(t.within_tolerance, "{label}");
    }
}

#[test]
fn seed001_sweep_is_refused_on_the_electric_bench_with_leg_time_and_limit() {
    let mut spec = case("seed001-config1");
    spec.bench = serde_json::from_str(r#"{"model": "electric"}"#).unwrap();
    match spec.validate() {
        Err(e @ SimError::LimitViolation { leg, time_s, quantity, value, limit }) => {
            println!("refused: {e}");
            assert!((1..=6).contains(&leg) && time_s > 0.0);
            assert!(quantity == "velocity_m_s" || quantity == "acceleration_m_s2", "{quantity}");
            assert!(value > limit);
            if quantity == "velocity_m_s" {
                assert!((limit - 0.9 * 30.0 / (0.5 * 1.57e5)).abs() < 1e-9, "{limit}");
            }
        }
        other => panic!("expected a limit violation, got {other:?}"),
    }
}

#[test]
fn a_feasible_low_amplitude_sweep_runs_on_the_electric_bench() {
    let mut spec = case("seed000-electric-rigid-3000kg");
    // Shortened to 6 s for the test (the case runs 60 s).
    if let hexbench_sim::excitation::Excitation::Sweep(s) = &mut spec.excitation {
        s.duration_s = Some(6.0);
        s.fade_in_s = 0.5;
        s.fade_out_s = 0.5;
    }
    let job = spec.validate().unwrap();
    println!("max leg speed {:.4e} m/s", job.profile_report().max_velocity_m_s);
    let out = job.run_with(true, &mut |_| true).unwrap();
    assert!(out.completed);
    let z = &out.channel("true_z").unwrap().samples;
    let cmd = &out.channel("cmd_z").unwrap().samples;
    let err = z.iter().zip(cmd).map(|(z, c)| (z - 0.4 - c).abs()).fold(0.0, f64::max);
    let amp = cmd.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    println!("z tracking: max |error| {err:.3e} m for amplitude {amp:.3e} m");
    assert!(amp > 2e-6 && err < 0.5 * amp);
}
