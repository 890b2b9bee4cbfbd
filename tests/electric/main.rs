//! The electric bench (seed 000, issue 6): the positioning case meets the specification, the
//! trajectory check refuses seed 001's sweep before it runs and accepts a feasible one.

use std::path::PathBuf;

use hexbench_sim::electric::{PositioningSource, PositioningTolerance, final_command_pose, positioning_report};
use hexbench_sim::{JobSpec, SimError};

fn case(name: &str) -> JobSpec {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("faults").join(format!("{name}.json"));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    serde_json::from_value(v["job"].clone()).unwrap()
}

#[test]
fn seed000_positioning_case_meets_0_01_mm_and_30_arcsec() {
    let job = case("seed000-positioning").validate().unwrap();
    let out = job.run_with(true, &mut |_| true).unwrap();
    let hex = job.bench().hexapod();
    let target = final_command_pose(&out, &hex.neutral_pose()).unwrap();
    let tol = PositioningTolerance::default();
    for source in [PositioningSource::Measured, PositioningSource::Truth] {
        let r = positioning_report(&out, hex, &target, &tol, source).unwrap();
        println!("{source:?}: {}", r.summary());
        assert!(r.within_tolerance, "{source:?}");
        assert!(r.settling_time_s.is_some_and(|t| t < 1.5));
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
