//! The `hexbench` binary's offline commands, run as a user would: exit codes, messages and
//! the verdict JSON.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod run_io;

/// The `hexbench` binary built next to this test (the README's test command builds it
/// first); a missing binary fails the test loudly, it never skips.
fn hexbench() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe.parent().and_then(Path::parent).expect("target profile directory");
    let bin = dir.join(format!("hexbench{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: build it first with `cargo build --bin hexbench` (the README's test command does)",
        bin.display()
    );
    bin
}

fn faults(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("faults").join(name)
}

fn run(args: &[&str]) -> Output {
    Command::new(hexbench()).args(args).output().expect("spawn hexbench")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn config1_case_file_gives_loose_part_at_11_hz_and_writes_csv() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let o = run(&["run", faults("seed001-config1.json").to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o), "", "no progress bar (nor anything but errors) on stderr when it is not a terminal");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // `--version` is the version the run stores.
    let version = run(&["--version"]);
    assert_eq!(String::from_utf8_lossy(&version.stdout).trim(), format!("hexbench {}", v["software_version"].as_str().unwrap()));
    assert_eq!(v["verdict"], "loose_part");
    let f = &v["findings"][0];
    let hz = f["frequency_hz"].as_f64().unwrap();
    assert!((hz - 11.0).abs() < 0.22, "{hz}");
    for key in ["strength_db", "damping_ratio", "dofs", "location"] {
        assert!(!f[key].is_null(), "finding lacks {key}");
    }
    assert_eq!(f["location"]["region"], "centre");
    let csv = std::fs::read_to_string(out_dir.join("recording.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.starts_with("time_s"), "{header}");
    for col in ["leg_1[m]", "pressure_6[Pa]", "z[m]", "pitch[rad]", "cmd_z[m]"] {
        assert!(header.contains(col), "header lacks {col}: {header}");
    }
    assert_eq!(csv.lines().count(), 90_002, "a header and one row per sample");

    // The recording written to CSV and read back gives the same verdict (issue 3: nothing
    // about the loose part's truth reaches detection).
    let a = run(&[
        "analyze",
        out_dir.join("recording.csv").to_str().unwrap(),
        "--baseline",
        out_dir.join("baseline.csv").to_str().unwrap(),
        "--pneumatic-model",
    ]);
    assert!(a.status.success(), "{}", stderr(&a));
    let w: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    assert_eq!(w["verdict"], v["verdict"]);
    assert_eq!(w["findings"][0]["frequency_hz"], v["findings"][0]["frequency_hz"]);
    // Options before the positional, as the usage line shows them: the same verdict.
    let b = run(&[
        "analyze",
        "--pneumatic-model",
        "--baseline",
        out_dir.join("baseline.csv").to_str().unwrap(),
        out_dir.join("recording.csv").to_str().unwrap(),
    ]);
    assert!(b.status.success(), "{}", stderr(&b));
    assert_eq!(b.stdout, a.stdout);
}

#[test]
fn a_baseline_given_twice_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(dir.path(), "b.csv", "time_s,z[m],cmd_z[m]\n0,0.4,0\n0.001,0.4,0\n");
    let rec = write(dir.path(), "r.csv", "time_s,z[m],cmd_z[m]\n0,0.4,0\n0.001,0.4,0\n");
    let b = csv.to_str().unwrap();
    let other_path = dir.path().join(".").join("b.csv");
    for args in [
        vec!["analyze", rec.to_str().unwrap(), "--baseline", b, "--baseline", b],
        vec!["analyze", "--baseline", b, "--baseline", other_path.to_str().unwrap(), rec.to_str().unwrap()],
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("given twice"), "{}", stderr(&o));
        assert!(o.stdout.is_empty());
    }
}

#[test]
fn help_lists_every_environment_variable() {
    let vars = [
        "HEXBENCH_TOKEN",
        "HEXBENCH_LOG",
        "HEXBENCH_ADDR",
        "HEXBENCH_DB",
        "HEXBENCH_SIM_BENCHES",
        "HEXBENCH_QUEUE_CAPACITY",
        "HEXBENCH_CONFIG",
        "HEXBENCH_CATALOG_DIR",
        "HEXBENCH_SHUTDOWN_GRACE_S",
        "HEXBENCH_ROLE",
        "HEXBENCH_WORKER_ID",
        "HEXBENCH_LEASE_S",
    ];
    // Every variable the sources read is in the list.
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../server/src");
    let mut read = std::collections::BTreeSet::new();
    let mut stack = vec![src];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let text = std::fs::read_to_string(&p).unwrap();
                for (i, _) in text.match_indices("\"HEXBENCH_") {
                    let name: String = text[i + 1..].chars().take_while(|c| c.is_ascii_uppercase() || *c == '_').collect();
                    if name != "HEXBENCH_GIT_COMMIT" {
                        read.insert(name);
                    }
                }
            }
        }
    }
    for v in &read {
        assert!(vars.contains(&v.as_str()), "{v} is read but not listed");
    }
    for args in [vec!["--help"], vec!["serve", "--help"]] {
        let help = String::from_utf8_lossy(&run(&args).stdout).into_owned();
        for v in vars {
            assert!(help.contains(v), "{args:?} lacks {v}:\n{help}");
        }
    }
    let help = String::from_utf8_lossy(&run(&["controller", "--help"]).stdout).into_owned();
    assert!(help.contains("HEXBENCH_LOG"), "{help}");
}

#[test]
fn logs_to_a_file_carry_no_colour_codes() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("serve.log");
    let mut child = Command::new(hexbench())
        .args(["serve", "--addr", "127.0.0.1:0", "--db"])
        .arg(dir.path().join("h.db"))
        .env_remove("HEXBENCH_TOKEN")
        .env("HEXBENCH_LOG", "debug")
        .stdout(std::process::Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(child.stdout.take().unwrap()), &mut line).unwrap();
    assert!(line.starts_with("listening on"), "{line}");
    let _ = child.kill();
    let _ = child.wait();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("hexbench serve"), "{text}");
    assert!(!text.contains('\u{1b}'), "ANSI escape codes in a log file:\n{text}");
}

#[test]
fn catalog_show_prints_a_built_in_job_from_any_folder() {
    let elsewhere = tempfile::tempdir().unwrap();
    let o = Command::new(hexbench()).args(["catalog", "show", "seed001-config1"]).current_dir(elsewhere.path()).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let job: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let case: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(faults("seed001-config1.json")).unwrap()).unwrap();
    assert_eq!(job, case["job"]);
    let o = run(&["catalog", "show", "seed001-config1", "--case"]);
    assert_eq!(serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap(), case);
    let o = run(&["catalog", "show", "no-such-case"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no-such-case"), "{}", stderr(&o));
    let list = run(&["catalog", "list"]);
    let n = std::fs::read_dir(faults("")).unwrap().flatten().filter(|e| e.path().extension().is_some_and(|x| x == "json")).count();
    assert_eq!(String::from_utf8_lossy(&list.stdout).lines().count(), n);
}

/// A reader that closes the pipe before the output comes (`hexbench study --print-spec |
/// head -0`) ends the command quietly with exit code 0; `println!` had panicked ("failed
/// printing to stdout: Broken pipe").
#[test]
fn a_closed_stdout_ends_the_output_quietly() {
    use std::process::Stdio;
    for args in [&["study", "--print-spec"][..], &["catalog", "show", "seed001-config1"][..]] {
        let mut child = Command::new(hexbench()).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        drop(child.stdout.take());
        let o = child.wait_with_output().unwrap();
        let err = stderr(&o);
        assert!(o.status.success(), "{args:?}: {:?} {err}", o.status);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}
/// `regress` prints each case's line as the case finishes (here: an invalid case at once,
/// while a real one still runs), and without a folder runs the built-in catalog from any
/// folder.
#[test]
fn regress_prints_each_case_as_it_finishes_and_defaults_to_the_built_in_catalog() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "a-invalid.json", "{\"description\": \"bad\", \"job\": {}, \"expect\": {}}");
    let mut case: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(faults("seed001-config1.json")).unwrap()).unwrap();
    case["job"]["excitation"]["duration_s"] = serde_json::json!(30.0);
    write(dir.path(), "b-config1.json", &case.to_string());
    let mut child = Command::new(hexbench())
        .args(["regress", "--jobs", "1"])
        .arg(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    assert!(lines.next().unwrap().unwrap().starts_with("case"));
    let first = lines.next().unwrap().unwrap();
    assert!(first.starts_with("a-invalid") && first.contains("FAIL"), "{first}");
    assert!(child.try_wait().unwrap().is_none(), "the first line came before the run finished");
    let rest: Vec<String> = lines.map(Result::unwrap).collect();
    assert!(rest.iter().any(|l| l.starts_with("b-config1")), "{rest:?}");
    assert!(rest.iter().any(|l| l.contains(" passed, ") && l.contains(" failed")), "{rest:?}");
    assert_eq!(child.wait().unwrap().code(), Some(1));

    let elsewhere = tempfile::tempdir().unwrap();
    let mut child = Command::new(hexbench())
        .arg("regress")
        .current_dir(elsewhere.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    assert!(lines.next().unwrap().unwrap().starts_with("case"), "the built-in catalog runs outside the checkout");
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert!(child.try_wait().unwrap().is_none(), "still running the catalog");
    let _ = child.kill();
    let _ = child.wait();
}

/// `regress` itself (issue 24): exit 0 when all pass, 1 when one fails, 2 for a bad folder or
/// `--seeds 0`; the table (a line per case with its seeds passed / run, the reasons prefixed by
/// seed, the totals); JUnit XML with one test case per case and the reasons as the failure.
#[test]
fn regress_exit_code_table_and_junit() {
    let dir = tempfile::tempdir().unwrap();
    let short = |name: &str| {
        let mut c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(faults(name)).unwrap()).unwrap();
        c["job"]["excitation"]["start_hz"] = serde_json::json!(4.0);
        c["job"]["excitation"]["duration_s"] = serde_json::json!(30.0);
        c
    };
    // A rigid payload expected to pass, and the same expected to hold a loose part.
    let pass = short("seed001-config0.json");
    let mut fail = pass.clone();
    fail["expect"] = serde_json::json!({"verdict": "loose_part", "findings": [{"frequency_hz": 11.0}]});
    write(dir.path(), "a-pass.json", &pass.to_string());
    write(dir.path(), "b-fail.json", &fail.to_string());
    let junit = dir.path().join("out.xml");
    let o =
        Command::new(hexbench()).args(["regress", "--jobs", "2", "--seeds", "2", "--junit"]).arg(&junit).arg(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    let lines: Vec<&str> = table.lines().collect();
    assert!(lines[0].starts_with("case") && lines[0].contains("seeds") && lines[0].contains("time"), "{table}");
    let line = |name: &str| *lines.iter().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("no {name} line: {table}"));
    assert!(line("a-pass").contains(" pass ") && line("a-pass").contains(" 2/2 "), "{table}");
    assert!(line("b-fail").contains(" FAIL ") && line("b-fail").contains(" 0/2 "), "{table}");
    let seed = pass["job"]["seed"].as_u64().unwrap();
    assert!(table.contains(&format!("- seed {seed}: verdict Pass, expected LoosePart")), "{table}");
    assert_eq!(table.matches("verdict Pass, expected LoosePart").count(), 2, "{table}");
    assert!(table.contains("1 passed, 1 failed"), "{table}");
    assert!(table.contains("detection rate 0.0 %, false-alarm rate 0.0 %"), "{table}");
    assert!(stderr(&o).contains("1 of 2 cases failed"), "{}", stderr(&o));
    let xml = std::fs::read_to_string(&junit).unwrap();
    assert!(
        xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"hexbench-regress\" tests=\"2\" failures=\"1\""),
        "{xml}"
    );
    assert_eq!(xml.matches("<testcase ").count(), 2, "{xml}");
    assert!(xml.contains("<testcase classname=\"faults\" name=\"a-pass\""), "{xml}");
    assert_eq!(xml.matches("<failure message=\"").count(), 1, "{xml}");
    assert!(xml.contains(&format!("<failure message=\"seed {seed}: verdict Pass, expected LoosePart")), "{xml}");
    assert!(xml.trim_end().ends_with("</testsuite>"), "{xml}");
    // Read back by junitparser, the JUnit XML reader CI tools' Python plugins use: the suite's
    // counts, each case, and the failure's message as a reader sees them (issue 24).
    if let Some(read) = junitparser_read(&junit) {
        assert_eq!(read["suite"], "hexbench-regress", "{read}");
        assert_eq!((read["tests"].as_i64(), read["failures"].as_i64(), read["errors"].as_i64()), (Some(2), Some(1), Some(0)), "{read}");
        let cases = read["cases"].as_array().unwrap();
        let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
        assert_eq!(names, ["a-pass", "b-fail"], "{read}");
        assert_eq!(cases[0]["failures"], serde_json::json!([]), "{read}");
        let message = cases[1]["failures"][0].as_str().unwrap();
        assert!(message.starts_with(&format!("seed {seed}: verdict Pass, expected LoosePart")), "{read}");
        assert!(cases.iter().all(|c| c["classname"] == "faults" && c["time"].as_f64().is_some_and(|t| t > 0.0)), "{read}");
    }

    // All passing: exit 0.
    std::fs::remove_file(dir.path().join("b-fail.json")).unwrap();
    let o = Command::new(hexbench()).args(["regress", "--jobs", "1"]).arg(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(String::from_utf8_lossy(&o.stdout).contains("1 passed, 0 failed"));
    // A folder without cases, and --seeds 0: exit 2 with the reason.
    let empty = tempfile::tempdir().unwrap();
    let o = Command::new(hexbench()).arg("regress").arg(empty.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no case files"), "{}", stderr(&o));
    let o = Command::new(hexbench()).args(["regress", "--seeds", "0"]).arg(dir.path()).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--seeds: must be at least 1"), "{}", stderr(&o));
}

/// The JUnit file as junitparser (PyPI) reads it: `{suite, tests, failures, errors, cases:
/// [{name, classname, time, failures: [message]}]}`. Without python3 and junitparser the check
/// fails when `HEXBENCH_REQUIRE_JUNITPARSER` is set (scripts/test.sh sets it, after installing
/// it), and is skipped with a message otherwise.
fn junitparser_read(path: &std::path::Path) -> Option<serde_json::Value> {
    const READ: &str = r#"
import json, sys
from junitparser import JUnitXml, TestSuite, Failure
xml = JUnitXml.fromfile(sys.argv[1])
suites = [xml] if isinstance(xml, TestSuite) else list(xml)
s = suites[0]
print(json.dumps({"suite": s.name, "tests": s.tests, "failures": s.failures, "errors": s.errors,
    "cases": [{"name": c.name, "classname": c.classname, "time": c.time,
               "failures": [r.message for r in c.result if isinstance(r, Failure)]} for c in s]}))
"#;
    let has = Command::new("python3").args(["-c", "import junitparser"]).output().is_ok_and(|o| o.status.success());
    if !has {
        assert!(std::env::var_os("HEXBENCH_REQUIRE_JUNITPARSER").is_none(), "junitparser is required but python3 cannot import it");
        eprintln!("SKIPPED: the junitparser read-back (pip install junitparser, or run scripts/test.sh)");
        return None;
    }
    let o = Command::new("python3").args(["-c", READ]).arg(path).output().unwrap();
    assert!(o.status.success(), "junitparser cannot read {}: {}", path.display(), String::from_utf8_lossy(&o.stderr));
    Some(serde_json::from_slice(&o.stdout).unwrap())
}

#[test]
fn bad_files_exit_2_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let job = std::fs::read_to_string(faults("seed001-config1.json")).unwrap();
    let cases = [
        ("missing.json", None, "No such file"),
        ("syntax.json", Some("{\"job\": {,}}".to_owned()), "line 1"),
        ("negative_mass.json", Some(job.replacen("\"mass_kg\": 20.0", "\"mass_kg\": -20.0", 1)), "job.payload.mass_kg"),
        ("nyquist.json", Some(job.replace("\"end_hz\": 18.0", "\"end_hz\": 500.0")), "job.excitation.end_hz"),
        ("unknown_field.json", Some(job.replace("\"seed\": 101", "\"seed\": 101, \"colour\": 1")), "colour"),
        ("workspace.json", Some(job.replace("\"displacement\": 0.001", "\"displacement\": 0.05")), "leg"),
    ];
    for (name, text, needle) in cases {
        let path = match text {
            Some(t) => write(dir.path(), name, &t),
            None => dir.path().join(name),
        };
        let o = run(&["run", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{name}: expected {needle:?} in {}", stderr(&o));
        assert!(o.stdout.is_empty(), "{name}: nothing on stdout");
    }
}

#[test]
fn bad_csv_exits_2_with_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = write(dir.path(), "bad.csv", "time_s,z[m],cmd_z[m]\n0,0.4,0\n0.001,oops,0\n");
    let o = run(&["analyze", bad.to_str().unwrap(), "--baseline", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("line 3"), "{}", stderr(&o));
}

#[test]
fn usage_errors_exit_2() {
    let o = run(&["run"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["frobnicate"]);
    assert_eq!(o.status.code(), Some(2));
}
