//! Detection studies as service jobs (issues 18 and 21): `POST /api/studies` fans out into one
//! draw job per draw, and the report the service computes from the stored draws is the very
//! document `hexbench study --json` writes for the same spec and seed.

use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use super::{bin, client, start};

fn status_field(r: reqwest::blocking::Response) -> (u16, Value) {
    let st = r.status().as_u16();
    let body: Value = r.json().unwrap();
    (st, body["field"].clone())
}

/// The report without what depends on the machine and the moment: the wall time, and each
/// draw's time.
fn timeless(mut report: Value) -> Value {
    report.as_object_mut().unwrap().remove("wall_time_s");
    for r in report["runs"].as_array_mut().unwrap() {
        r.as_object_mut().unwrap().remove("time_s");
    }
    report
}

#[test]
fn a_study_job_reports_what_the_cli_reports_for_its_spec_and_seed() {
    let s = start(&["--sim-benches", "2", "--queue-capacity", "20"], &[]);
    let post = |b: Value| s.post("/api/studies", &b);
    assert_eq!(status_field(post(json!({"draws": 0}))), (422, json!("draws")));
    assert_eq!(status_field(post(json!({"draws": 21}))), (422, json!("draws")), "more draws than the queue holds");
    assert_eq!(status_field(post(json!({"draws": "six"}))).0, 400);
    assert_eq!(status_field(post(json!({"draws": 2, "seed": -1}))).0, 400);
    assert_eq!(status_field(post(json!({"draws": 2, "seed": 9_007_199_254_740_992u64}))), (422, json!("seed")));
    assert_eq!(status_field(post(json!({"draws": 2, "priority": 101}))), (422, json!("priority")));
    assert_eq!(status_field(post(json!({"draws": 2, "nope": 1}))).0, 400);
    let (st, field) = status_field(post(json!({"draws": 2, "spec": {"rigid_fraction": 2.0}})));
    assert_eq!((st, field.as_str()), (422, Some("spec.rigid_fraction")));
    assert_eq!(status_field(post(json!({"draws": 2, "spec": {"no_such_field": 1}}))).0, 422);
    assert_eq!(client().post(s.url("/api/studies")).send().unwrap().status(), 400);

    let spec = json!({"rigid_fraction": 0.3});
    let r = post(json!({"draws": 6, "seed": 3, "spec": spec}));
    assert_eq!(r.status(), 201);
    let created: Value = r.json().unwrap();
    let (id, job_id) = (created["id"].as_i64().unwrap(), created["job_id"].as_i64().unwrap());
    let job = s.wait(job_id, 300);
    assert_eq!(
        (job["kind"].as_str(), job["state"].as_str(), job["progress"].as_f64()),
        (Some("study"), Some("succeeded"), Some(1.0)),
        "{job}"
    );
    let st = s.get_json(&format!("/api/studies/{id}"));
    assert_eq!((st["draws_total"].as_i64(), st["draws_done"].as_i64(), st["seed"].as_i64()), (Some(6), Some(6), Some(3)), "{st}");
    assert_eq!(st["spec"]["rigid_fraction"], 0.3);
    assert!(st["table"].as_str().unwrap().starts_with("study: seed 3, 6 draws"), "{}", st["table"]);
    // The draw jobs: one per draw, listed under the study's job.
    let kids = s.get_json(&format!("/api/jobs?parent_job_id={job_id}"));
    let kids = kids["items"].as_array().unwrap();
    assert_eq!(kids.len(), 6);
    assert!(kids.iter().all(|k| k["kind"] == "study" && k["state"] == "succeeded" && k["parent_job_id"] == job_id), "{kids:?}");
    let list = s.get_json("/api/studies");
    assert_eq!((list["items"][0]["id"].as_i64(), list["items"][0]["draws_done"].as_i64()), (Some(id), Some(6)));
    assert_eq!(s.get("/api/studies/999").status(), 404);

    // The CLI, on the same spec and seed: the same report, number for number.
    let dir = tempfile::tempdir().unwrap();
    let spec_file = dir.path().join("spec.json");
    std::fs::write(&spec_file, spec.to_string()).unwrap();
    let json_file = dir.path().join("study.json");
    let out = Command::new(bin())
        .args(["study", "--draws", "6", "--seed", "3", "--jobs", "2", "--spec"])
        .arg(&spec_file)
        .arg("--json")
        .arg(&json_file)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cli: Value = serde_json::from_str(&std::fs::read_to_string(&json_file).unwrap()).unwrap();
    assert_eq!(timeless(st["report"].clone()), timeless(cli), "the service's study report differs from the CLI's");

    // A cancel stops the draws left; the draws stored stay.
    let r: Value = post(json!({"draws": 12, "seed": 4})).json().unwrap();
    let jid = r["job_id"].as_i64().unwrap();
    let t = Instant::now();
    while s.get_json(&format!("/api/jobs/{jid}"))["state"] != "running" {
        assert!(t.elapsed().as_secs() < 60);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(s.post(&format!("/api/jobs/{jid}/cancel"), &json!({})).status(), 202);
    assert_eq!(s.wait(jid, 120)["state"], "cancelled");
    let st = s.get_json(&format!("/api/studies/{}", r["id"]));
    assert!(st["draws_done"].as_i64().unwrap() < 12, "{}", st["draws_done"]);
    assert_eq!(st["report"]["draws"].as_i64(), st["draws_done"].as_i64());
}
