//! Confirmation measurements through the service (issue 18 item 4): a weak part's finding
//! measured again by a narrow sweep in the same job, the phase in its progress events, and both
//! recordings stored and read back.

use std::path::Path;

use serde_json::{Value, json};

use super::start;

fn weak_part_job() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/threshold-30g.json");
    serde_json::from_str::<Value>(&std::fs::read_to_string(p).unwrap()).unwrap()["job"].clone()
}

#[test]
fn a_weak_part_is_confirmed_in_the_same_job_and_both_recordings_are_stored() {
    let s = start(&[], &[]);
    let job = s.submit(&weak_part_job());
    let id = job["id"].as_i64().unwrap();
    let events = s.follow(id);
    let (_, last) = events.last().unwrap();
    assert_eq!(last["state"], "succeeded", "{events:?}");
    // The phases in order: measure, analyse, then the confirmation.
    let phases: Vec<&str> = events.iter().filter_map(|(n, e)| (n == "progress").then(|| e["phase"].as_str()).flatten()).collect();
    let first = |p: &str| phases.iter().position(|q| *q == p).unwrap_or_else(|| panic!("no phase {p}: {phases:?}"));
    assert!(first("measure") < first("analyse") && first("analyse") < first("confirm 1/1"), "{phases:?}");
    let job = s.get_json(&format!("/api/jobs/{id}"));
    assert_eq!(job["verdict"], "loose_part");
    let run_id = job["run_id"].as_i64().unwrap();
    let run = s.get_json(&format!("/api/runs/{run_id}"));
    let f = &run["summary"]["verdict"]["findings"][0];
    let c = &f["confirmation"];
    assert_eq!((c["method"].as_str(), c["confirmed"].as_bool(), c["measured"].as_bool()), (Some("sweep"), Some(true), Some(true)), "{f}");
    let (hz, again) = (f["frequency_hz"].as_f64().unwrap(), c["frequency_hz"].as_f64().unwrap());
    assert!((hz - 11.0).abs() < 0.33 && (again - hz).abs() <= 0.02_f64.max(f["damping_ratio"].as_f64().unwrap()) * hz, "{f}");
    assert!(c["reasons"].as_array().unwrap().iter().any(|r| r.as_str().unwrap().starts_with("snr")), "{c}");
    assert!(run["summary"]["timing"]["confirm_s"].as_f64().unwrap() > 0.0, "{}", run["summary"]["timing"]);
    // The confirmation's job and recording.
    let list = s.get_json(&format!("/api/runs/{run_id}/confirmations"));
    let rows = list.as_array().unwrap();
    assert_eq!(rows.len(), 1, "{list}");
    let row = &rows[0];
    assert_eq!((row["idx"].as_i64(), row["measured"].as_bool(), row["confirmed"].as_bool()), (Some(0), Some(true), Some(true)));
    assert_eq!(row["confirmation"], *c);
    let ex = &row["spec"]["excitation"];
    let (lo, hi) = (ex["start_hz"].as_f64().unwrap(), ex["end_hz"].as_f64().unwrap());
    assert!(lo < hz && hz < hi && hi - lo < 0.7 * hz, "{ex}");
    assert_eq!((ex["law"].as_str(), row["spec"]["confirm"].as_str()), (Some("linear"), Some("off")));
    let samples = row["samples"].as_i64().unwrap();
    assert_eq!(samples, (ex["duration_s"].as_f64().unwrap() * 1000.0).round() as i64 + 1, "{row}");
    let csv = s.get(&format!("/api/runs/{run_id}/confirmations/0/signals?format=csv")).text().unwrap();
    let mut lines = csv.lines();
    let head = lines.next().unwrap();
    assert!(head.starts_with("time_s,") && head.contains("leg_1[m]") && head.contains("cmd_z[m]"), "{head}");
    assert_eq!(lines.count() as i64, samples);
    let sig = s.get_json(&format!("/api/runs/{run_id}/confirmations/0/signals"));
    assert_eq!(sig["channels"][0]["samples"].as_array().unwrap().len() as i64, samples);
    // The run's own recording is the first sweep's, unchanged.
    assert_eq!(run["samples"], 90001);
    for (path, status) in [
        (format!("/api/runs/{run_id}/confirmations/1/signals"), 404),
        (format!("/api/runs/{run_id}/confirmations/-1/signals"), 404),
        (format!("/api/runs/{run_id}/confirmations/0/signals?format=xml"), 400),
        (format!("/api/runs/{run_id}/confirmations/0/signals?decimate=2"), 400),
        ("/api/runs/99999/confirmations".to_owned(), 404),
    ] {
        let r = s.get(&path);
        assert_eq!(r.status().as_u16(), status, "{path}");
        let e: Value = r.json().unwrap();
        assert!(e["message"].is_string(), "{e}");
    }
    // `confirm: off`: the same job gives the first sweep's finding, with no confirmation stored.
    let mut off = weak_part_job();
    off["confirm"] = json!("off");
    let id = s.submit(&off)["id"].as_i64().unwrap();
    let job = s.wait(id, 120);
    let run_id = job["run_id"].as_i64().unwrap();
    let run = s.get_json(&format!("/api/runs/{run_id}"));
    let f0 = &run["summary"]["verdict"]["findings"][0];
    assert!(f0.get("confirmation").is_none() && run["summary"].get("confirmations").is_none(), "{f0}");
    assert_eq!(f0["frequency_hz"], f["frequency_hz"], "the first sweep's analysis is the same");
    assert_eq!(s.get_json(&format!("/api/runs/{run_id}/confirmations")), json!([]));
}
