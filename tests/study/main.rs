//! `hexbench study`, run as a user would: a small randomized study (CI's share of issue 18's
//! 1000-draw study) whose rates must stay within loose bounds, and the exit codes of bad specs.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

/// The `hexbench` binary built next to this test; a missing binary fails loudly.
fn hexbench() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target profile directory");
    let bin = dir.join(format!("hexbench{}", std::env::consts::EXE_SUFFIX));
    assert!(bin.exists(), "{} is missing: build it first with `cargo build --bin hexbench`", bin.display());
    bin
}

fn run(args: &[&str]) -> Output {
    Command::new(hexbench()).args(args).output().expect("spawn hexbench")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn num(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} missing or not a number: {}", v[key]))
}

/// The small study: 60 draws of the default spec. Its bounds are looser than the issue's
/// targets (60 draws give wide intervals) and are set from the measured figures with margin:
/// a change that makes the detector worse on the drawn conditions fails here.
#[test]
fn a_small_study_keeps_its_rates() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("study.json");
    let svg = dir.path().join("pod.svg");
    let t0 = Instant::now();
    let o =
        run(&["study", "--draws", "60", "--seed", "1", "--jobs", "2", "--json", json.to_str().unwrap(), "--plot", svg.to_str().unwrap()]);
    let wall = t0.elapsed().as_secs_f64();
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    println!("{table}\nwall time {wall:.0} s");
    assert!(!stderr(&o).contains("study ["), "progress lines only on a terminal (stderr is a pipe here): {}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    for key in [
        "draws",
        "rigid_runs",
        "false_alarms",
        "fpr",
        "fpr_upper95",
        "loose_parts",
        "found",
        "tpr",
        "tpr_above_a90_95",
        "a90_95_kg",
        "extra_findings_per_run",
        "median_freq_err_rel",
        "p95_freq_err_rel",
        "location_right",
        "location_wrong",
        "location_unknown",
        "mass_within_20pct",
        "onset_right",
        "false_onset",
        "strata",
    ] {
        assert!(v.get(key).is_some(), "the report lacks {key}");
    }
    assert_eq!(num(&v, "draws") + num(&v, "infeasible_draws"), 60.0);
    assert_eq!(num(&v, "failed_draws"), 0.0, "{}", v["failures"]);
    assert!(num(&v, "rigid_runs") >= 15.0 && num(&v, "loose_parts") >= 15.0, "{table}");
    for dim in ["sweep_dof", "freq_band", "noise", "baseline", "bench"] {
        assert!(v["strata"][dim].as_object().is_some_and(|m| !m.is_empty()), "stratum {dim} missing");
    }
    // POD per sweep axis (issue 22): a fit per axis the pneumatic draws swept, over the same
    // parts as that axis's stratum, and in the printed table.
    let per_axis = v["pod_by_sweep_dof"].as_object().expect("pod_by_sweep_dof");
    assert!(per_axis.contains_key("pneumatic z sweeps"), "{per_axis:?}");
    let parts: f64 = per_axis.values().map(|p| num(p, "parts")).sum();
    let pneumatic_parts: f64 = v["runs"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["bench"] == "pneumatic" && !d["verdict"].is_null())
        .map(|d| d["parts"].as_array().unwrap().len() as f64)
        .sum();
    assert_eq!(parts, pneumatic_parts, "every pneumatic part in one axis's fit");
    assert!(table.contains("| pneumatic z sweeps |"), "{table}");
    // Measured on seed 1 (issue 18's detector before its point 3 and 4 work): 3 false alarms
    // in 23 rigid runs, 28 of 46 parts found, 0.07 extra findings per run, frequency error
    // median 0.07 %, p95 0.9 %. Since the noise estimate's ends follow the noise's trend along
    // frequency (the false alarms just above the band's bottom), 2 false alarms in 23, the rest
    // unchanged. Location, scored against the reported 95 % intervals with `unknown` counted
    // apart (issue 22): right 5, wrong 1, unknown 22 of 28 found parts (with the old scoring,
    // region and 45 deg with unknown counted as wrong, 4 of 28 were right). The bounds leave
    // room for noise in the figures, not for a broken detector: a detector that places parts
    // outside its own intervals fails `location_wrong`, one that stops placing them fails
    // `location_right`.
    let rate = |key: &str| num(&v[key], "rate");
    assert!(num(&v, "fpr") <= 0.2, "false-alarm rate {}\n{table}", num(&v, "fpr"));
    assert!(num(&v, "tpr") >= 0.45, "detection rate {}\n{table}", num(&v, "tpr"));
    assert!(num(&v, "extra_findings_per_run") <= 0.3, "{table}");
    assert!(num(&v, "median_freq_err_rel") <= 0.01, "{table}");
    assert!(num(&v, "p95_freq_err_rel") <= 0.03, "{table}");
    assert!(rate("location_right") >= 0.1, "{table}");
    assert!(rate("location_wrong") <= 0.15, "{table}");
    let placed = num(&v["location_right"], "k") + num(&v["location_wrong"], "k") + num(&v["location_unknown"], "k");
    assert_eq!(placed, num(&v, "found"), "every found part is scored right, wrong or unknown");
    assert!(rate("mass_within_20pct") >= 0.3, "{table}");
    // 1 of 20 found parts loose from the start here, 18 of 292 on the 1000 draws of seed 1
    // (issue 24).
    assert!(num(&v["false_onset"], "n") >= 10.0 && rate("false_onset") <= 0.25, "{table}");
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.starts_with("<svg") && svg_text.contains("POD, pneumatic bench"), "{}", &svg_text[..svg_text.len().min(200)]);
    // Deterministic for a seed, whatever the number of threads: the same draws on one thread.
    let one = run(&["study", "--draws", "3", "--seed", "1", "--jobs", "1", "--json", dir.path().join("one.json").to_str().unwrap()]);
    assert!(one.status.success(), "{}", stderr(&one));
    let w: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("one.json")).unwrap()).unwrap();
    for i in 0..3 {
        for key in ["seed", "bench", "sweep_dof", "verdict", "findings_hz", "parts"] {
            assert_eq!(w["runs"][i][key], v["runs"][i][key], "draw {i}: {key}");
        }
    }
}

#[test]
fn bad_specs_exit_2_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (r#"{"benches": {"pneumatic": {"part_mass": {"min": 1, "max": 2}}}}"#, "spec.benches.pneumatic"),
        (r#"{"benches": {"pneumatic": {"part_mass_kg": {"min": 2, "max": 1}}}}"#, "spec.benches.pneumatic.part_mass_kg: empty range"),
        (r#"{"max_redraws": -3}"#, "spec.max_redraws"),
        (r#"{"noise": {"scale": {"min": 5, "max": 1}}}"#, "spec.noise.scale: empty range"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let p = dir.path().join(format!("bad{i}.json"));
        std::fs::write(&p, text).unwrap();
        let o = run(&["study", "--spec", p.to_str().unwrap(), "--draws", "1"]);
        assert_eq!(o.status.code(), Some(2), "{text}: {}", stderr(&o));
        assert!(stderr(&o).contains(want), "{text}: {}", stderr(&o));
    }
    let o = run(&["study", "--draws", "-1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(&["study", "--jobs", "0", "--draws", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // --print-spec prints the default, which reads back as a spec; an override shows in it.
    let p = dir.path().join("over.json");
    std::fs::write(&p, r#"{"rigid_fraction": 0.25}"#).unwrap();
    let o = run(&["study", "--print-spec", "--spec", p.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["rigid_fraction"], 0.25);
    assert_eq!(v["benches"]["pneumatic"]["payload_mass_kg"]["min"], 8.0);
}
