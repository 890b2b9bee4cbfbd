//! `hexbench run`'s files (issue 24 point 5): `--baseline CSV`, `--report FILE` and the `--out`
//! CSV export, read back; bad inputs exit 2 with the reason.

use std::collections::BTreeSet;
use std::path::Path;

use super::{faults, run, stderr, write};

/// Seed 001's config 1 (an 11 Hz part at the centre) on a 40 s sweep, to keep the test short.
fn short_config1(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(faults("seed001-config1.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["job"]["excitation"]["duration_s"] = 40.0.into();
    write(dir, "config1-40s.json", &serde_json::to_string_pretty(&v).unwrap())
}

fn json(bytes: &[u8]) -> serde_json::Value {
    serde_json::from_slice(bytes).unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(bytes)))
}

/// `--out` writes the run and its baseline as CSV; given back with `--baseline`, the exported
/// baseline gives the very verdict the rigid twin gave (the export is lossless), and the
/// summary says the baseline was that recording. `--report` writes the analysis: its keys, and
/// every rejected candidate with its frequency in the analysed band, its snr and a reason.
#[test]
fn run_baseline_report_and_csv_export_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let job = short_config1(dir.path());
    let out = dir.path().join("out");
    let report = dir.path().join("report.json");
    let o = run(&["run", job.to_str().unwrap(), "--out", out.to_str().unwrap(), "--report", report.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let twin = json(&o.stdout);
    assert_eq!(twin["verdict"], "loose_part", "{twin}");
    assert_eq!(twin["baseline"]["kind"], "rigid_twin", "{twin}");
    assert!(twin["baseline"]["seed"].is_u64(), "{twin}");

    // The report: the analysis, with the keys a reader relies on and nothing unannounced.
    let r = json(&std::fs::read(&report).unwrap());
    let keys: BTreeSet<&str> = r.as_object().unwrap().keys().map(String::as_str).collect();
    let want: BTreeSet<&str> = [
        "verdict",
        "rejected",
        "freq_hz",
        "channels",
        "delta_mass",
        "coherence",
        "coherence_df_hz",
        "decimation_factor",
        "sample_rate_hz",
        "band_hz",
        "reference",
        "driven_dofs",
    ]
    .into();
    assert_eq!(keys, want, "report keys");
    assert_eq!(r["verdict"]["verdict"], twin["verdict"]);
    assert_eq!(r["verdict"]["findings"], twin["findings"], "the report's verdict is the one printed");
    assert_eq!(r["reference"], "cmd_z");
    assert_eq!(r["driven_dofs"], serde_json::json!(["z"]));
    let band = [r["band_hz"][0].as_f64().unwrap(), r["band_hz"][1].as_f64().unwrap()];
    assert!(band[0] > 0.0 && band[0] < band[1] && band[1] <= 18.0, "{band:?}");
    let freq = r["freq_hz"].as_array().unwrap();
    assert!(freq.len() > 100, "{} grid bins", freq.len());
    for c in r["channels"].as_array().unwrap() {
        assert!(c["name"].is_string(), "{c}");
    }
    // The rejected list: each candidate with its fit and the rule that dropped it; none is the
    // reported part.
    let rejected = r["rejected"].as_array().unwrap();
    let found_hz = twin["findings"][0]["frequency_hz"].as_f64().unwrap();
    // `Rejection`'s rules (analysis/src/detect/report.rs), serialised by `rule`.
    let rules = ["below_min_snr", "not_in_driven_dof", "shadow", "tail", "misfit", "degenerate", "broad_trend", "below_min_mass"];
    for c in rejected {
        let hz = c["frequency_hz"].as_f64().unwrap();
        assert!(hz >= band[0] * 0.9 && hz <= band[1] * 1.1, "rejected at {hz} Hz, outside {band:?}: {c}");
        assert!(c["damping_ratio"].as_f64().unwrap() > 0.0, "{c}");
        assert!(c["snr"].as_f64().unwrap().is_finite(), "{c}");
        let rule = c["reason"]["rule"].as_str().unwrap_or_else(|| panic!("no reason rule: {c}"));
        assert!(rules.contains(&rule), "unknown rejection rule {rule:?}: {c}");
        assert!((hz - found_hz).abs() > 1e-9, "the reported part is also listed as rejected: {c}");
    }

    // The exported CSVs: a header and one row per sample, run and baseline alike.
    for name in ["recording.csv", "baseline.csv"] {
        let csv = std::fs::read_to_string(out.join(name)).unwrap();
        assert!(csv.starts_with("time_s,"), "{name}");
        assert_eq!(csv.lines().count(), 40_002, "{name}: a header and one row per sample (t = 0 to 40 s)");
    }

    // The exported baseline given back: the same verdict, bit for bit.
    let base = out.join("baseline.csv");
    let o = run(&["run", job.to_str().unwrap(), "--baseline", base.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let given = json(&o.stdout);
    assert_eq!(given["baseline"]["kind"], "recording", "{given}");
    assert_eq!(given["baseline"]["path"], base.to_str().unwrap(), "{given}");
    assert!(given["baseline"]["seed"].is_null(), "{given}");
    assert_eq!(given["verdict"], twin["verdict"]);
    assert_eq!(given["findings"], twin["findings"], "the exported twin as --baseline gives the twin's verdict");

    // The run's own recording as its baseline: nothing differs, so nothing is found.
    let o = run(&["run", job.to_str().unwrap(), "--baseline", out.join("recording.csv").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let same = json(&o.stdout);
    assert_eq!(same["verdict"], "pass", "{same}");
    assert_eq!(same["findings"], serde_json::json!([]), "{same}");
}

/// Bad `--baseline`, `--report` and `--out` paths and contents: exit 2, the reason (naming the
/// file or its line) on stderr, nothing on stdout.
#[test]
fn run_bad_files_exit_2_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let job = short_config1(dir.path());
    let job = job.to_str().unwrap();
    let missing = dir.path().join("missing.csv");
    let bad_cell = write(dir.path(), "bad.csv", "time_s,z[m],cmd_z[m]\n0,0.4,0\n0.001,oops,0\n");
    let too_short = write(dir.path(), "short.csv", "time_s,z[m],cmd_z[m]\n0,0.4,0\n0.001,0.4,0\n");
    let a_file = write(dir.path(), "a-file", "not a folder");
    let no_dir_report = dir.path().join("nowhere").join("report.json");
    let under_a_file = a_file.join("sub");
    let cases: Vec<(Vec<&str>, String)> = vec![
        (vec!["run", job, "--baseline", missing.to_str().unwrap()], "missing.csv".into()),
        (vec!["run", job, "--baseline", bad_cell.to_str().unwrap()], "line 3".into()),
        (vec!["run", job, "--baseline", too_short.to_str().unwrap()], "short.csv".into()),
        (vec!["run", job, "--report", no_dir_report.to_str().unwrap()], "report.json".into()),
        (vec!["run", job, "--out", under_a_file.to_str().unwrap()], "a-file".into()),
        (vec!["run", job, "--baseline"], "--baseline".into()),
    ];
    for (args, needle) in cases {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(&needle), "{args:?}: expected {needle:?} in {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{args:?}: nothing on stdout, got {}", String::from_utf8_lossy(&o.stdout));
    }
}
