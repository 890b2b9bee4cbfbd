//! Issue 8 over HTTP: regression runs as jobs, and the signature library with matching.

use super::*;

fn status_field(r: Response) -> (u16, Value) {
    let st = r.status().as_u16();
    let body: Value = r.json().unwrap();
    (st, body["field"].clone())
}

fn run_of(s: &Server, job: &Value) -> i64 {
    let id = s.submit(job)["id"].as_i64().unwrap();
    let j = s.wait(id, 300);
    assert_eq!(j["state"], "succeeded", "{j}");
    j["run_id"].as_i64().unwrap()
}

/// Issue 8 acceptance: config 1 confirmed as a signature; config 1 with another seed and
/// noise matches it; config 3 (the 6 Hz part) is reported as new.
#[test]
fn a_confirmed_finding_becomes_a_signature_that_later_runs_match() {
    let s = start(&["--sim-benches", "2"], &[]);
    // 1. Seed 001's config 1.
    let run1 = run_of(&s, &case(1)["job"]);
    let f1 = s.get_json(&format!("/api/runs/{run1}/findings"));
    assert_eq!(f1.as_array().unwrap().len(), 1, "{f1}");
    assert_eq!((f1[0]["novel"].as_bool(), f1[0]["signature"].is_null()), (Some(true), true), "{f1}");

    // Validation names the field.
    let post = |b: Value| s.post("/api/signatures", &b);
    assert_eq!(status_field(post(json!({"name": " ", "run_id": run1, "finding_index": 0}))), (422, json!("name")));
    assert_eq!(status_field(post(json!({"name": "a", "run_id": 9999, "finding_index": 0}))), (422, json!("run_id")));
    assert_eq!(status_field(post(json!({"name": "a", "run_id": run1, "finding_index": 3}))), (422, json!("finding_index")));
    assert_eq!(status_field(post(json!({"name": "a", "run_id": run1, "finding_id": 9999}))), (422, json!("finding_id")));
    assert_eq!(status_field(post(json!({"name": "a", "run_id": run1}))), (422, json!("finding_id")));
    let bad_band = json!({"name": "a", "run_id": run1, "finding_index": 0, "freq_band_hz": [12.0, 10.0]});
    assert_eq!(status_field(post(bad_band)), (422, json!("freq_band_hz[1]")));
    let bad_damping = json!({"name": "a", "run_id": run1, "finding_index": 0, "damping_range": [0.01, 1.5]});
    assert_eq!(status_field(post(bad_damping)), (422, json!("damping_range[1]")));
    assert_eq!(status_field(post(json!({"name": "a", "run_id": run1, "finding_index": 0, "colour": 1}))).0, 400);

    // 2. Confirm its finding as a signature: band and damping default from the finding.
    let r = post(json!({"name": "loose mass 11 Hz", "description": "bolt of the top plate", "run_id": run1,
                        "finding_id": f1[0]["id"]}));
    assert_eq!(r.status(), 201);
    let sig: Value = r.json().unwrap();
    let hz = f1[0]["frequency_hz"].as_f64().unwrap();
    let band = [sig["freq_band_hz"][0].as_f64().unwrap(), sig["freq_band_hz"][1].as_f64().unwrap()];
    assert!((band[0] - 0.97 * hz).abs() < 1e-9 && (band[1] - 1.03 * hz).abs() < 1e-9, "{sig}");
    assert_eq!(sig["dofs"], f1[0]["dofs"]);
    assert_eq!(sig["region"], "centre");
    assert_eq!(status_field(post(json!({"name": "loose mass 11 Hz", "run_id": run1, "finding_index": 0}))), (422, json!("name")));
    assert_eq!(s.get_json("/api/signatures")["items"].as_array().unwrap().len(), 1);

    // 3. Config 1 with another seed and more noise, and 5. config 3, run in parallel.
    let mut other = case(1)["job"].clone();
    other["seed"] = json!(20261213);
    other["noise"]["scale"] = json!(2.0);
    let (a, b) = (s.submit(&other)["id"].as_i64().unwrap(), s.submit(&case(3)["job"])["id"].as_i64().unwrap());
    let (ja, jb) = (s.wait(a, 300), s.wait(b, 300));
    let (run2, run3) = (ja["run_id"].as_i64().unwrap(), jb["run_id"].as_i64().unwrap());

    // 4. The match is reported, in the findings and in the run summary.
    let f2 = s.get_json(&format!("/api/runs/{run2}/findings"));
    assert_eq!(f2.as_array().unwrap().len(), 1, "{f2}");
    assert_eq!(f2[0]["novel"], false, "{f2}");
    assert_eq!(f2[0]["signature"]["name"], "loose mass 11 Hz");
    assert_eq!(f2[0]["signature"]["id"], sig["id"]);
    let c = f2[0]["signature"]["confidence"].as_f64().unwrap();
    assert!((0.5..=1.0).contains(&c), "{c}");
    eprintln!("config 1, other seed and 2x noise: {} Hz matches with confidence {c:.3}", f2[0]["frequency_hz"]);
    let summary = s.get_json(&format!("/api/runs/{run2}"));
    let sf = &summary["summary"]["verdict"]["findings"][0];
    assert_eq!((sf["signature"]["name"].as_str(), sf["novel"].as_bool()), (Some("loose mass 11 Hz"), Some(false)), "{sf}");
    assert_eq!(sf["finding_id"], f2[0]["id"]);

    // 5. Config 3's 6 Hz part is new.
    let f3 = s.get_json(&format!("/api/runs/{run3}/findings"));
    assert_eq!(f3.as_array().unwrap().len(), 1, "{f3}");
    assert!((f3[0]["frequency_hz"].as_f64().unwrap() - 6.0).abs() < 0.2, "{f3}");
    assert_eq!((f3[0]["novel"].as_bool(), f3[0]["signature"].is_null()), (Some(true), true), "{f3}");
    let summary = s.get_json(&format!("/api/runs/{run3}"));
    assert_eq!(summary["summary"]["verdict"]["findings"][0]["novel"], true);

    // Editing the library does not rewrite stored matches; `rematch` uses the library as it is.
    let url = s.url(&format!("/api/signatures/{}", sig["id"]));
    let r = client().patch(&url).json(&json!({"freq_band_hz": [5.8, 6.2], "dofs": ["z", "wobble"]})).send().unwrap();
    assert_eq!(status_field(r), (422, json!("dofs[1]")));
    let r = client().patch(&url).json(&json!({"freq_band_hz": [5.8, 6.2], "specimen_id": null})).send().unwrap();
    assert_eq!(r.status(), 200);
    let edited: Value = r.json().unwrap();
    assert_eq!((edited["freq_band_hz"][0].as_f64(), edited["name"].as_str()), (Some(5.8), Some("loose mass 11 Hz")));
    assert_eq!(s.get_json(&format!("/api/runs/{run2}/findings"))[0]["signature"]["name"], "loose mass 11 Hz");
    assert_eq!(s.get_json(&format!("/api/runs/{run2}/findings?rematch=true"))[0]["novel"], true);
    assert_eq!(s.get_json(&format!("/api/runs/{run3}/findings?rematch=true"))[0]["novel"], false);
    let put = |b: Value| client().put(&url).json(&b).send().unwrap();
    assert_eq!(
        status_field(put(json!({"name": "x", "freq_band_hz": [0.0, 6.0], "damping_range": [0.01, 0.1], "dofs": [], "region": "centre"}))),
        (422, json!("freq_band_hz[0]"))
    );
    assert_eq!(
        status_field(put(json!({"name": "x", "freq_band_hz": [5.0, 6.0], "damping_range": [0.01, 0.1], "dofs": [], "region": "edge"}))),
        (422, json!("region"))
    );
    assert_eq!(status_field(put(json!({"name": "x"}))).0, 400);
    assert_eq!(client().delete(&url).send().unwrap().status(), 204);
    assert_eq!(s.get(&format!("/api/signatures/{}", sig["id"])).status(), 404);
    assert_eq!(client().delete(&url).send().unwrap().status(), 404);
    // The stored match keeps the name of the deleted signature.
    let kept = s.get_json(&format!("/api/runs/{run2}/findings"));
    assert_eq!((kept[0]["signature"]["name"].as_str(), kept[0]["signature"]["id"].is_null()), (Some("loose mass 11 Hz"), true));
    let doc = s.get_json("/api/openapi.json");
    assert!(doc["paths"]["/api/signatures/{id}"]["patch"].is_object());
}

/// Issue 8 acceptance: running catalog cases as a service job stores a result per case,
/// readable over the API, with the software version; the job shows in /api/jobs. Issue 21: the
/// regression fans out into one case job per case (listed with `parent_job_id`, not among the
/// jobs of their own), and each case result names the job that ran it.
#[test]
fn a_regression_job_stores_a_result_per_case() {
    let s = start(&["--sim-benches", "2"], &[]);
    let catalog = s.get_json("/api/catalog");
    let items = catalog["items"].as_array().unwrap();
    let on_disk = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("faults")).unwrap().count();
    assert_eq!(items.len(), on_disk, "the embedded catalog is tests/faults");
    let one = items.iter().find(|c| c["name"] == "seed001-config1").unwrap();
    assert_eq!(one["expect"]["verdict"], "loose_part");
    assert!(one["why"].as_str().unwrap().len() > 5 && one["job"]["excitation"].is_object());

    let post = |b: Value| s.post("/api/regressions", &b);
    assert_eq!(status_field(post(json!({"cases": ["seed001-config0", "seed001-config1", "no-such-case"]}))), (422, json!("cases[2]")));
    assert_eq!(status_field(post(json!({"cases": ["seed001-config0", "seed001-config0"]}))), (422, json!("cases[1]")));
    assert_eq!(status_field(post(json!({"cases": []}))), (422, json!("cases")));
    assert_eq!(status_field(post(json!({"cases": ["seed001-config0"], "priority": 101}))), (422, json!("priority")));
    assert_eq!(status_field(post(json!({"cases": "seed001-config0"}))).0, 400);

    let r = post(json!({"cases": ["seed001-config0", "seed001-config3"], "priority": 5}));
    assert_eq!(r.status(), 201);
    let created: Value = r.json().unwrap();
    let (id, job_id) = (created["id"].as_i64().unwrap(), created["job_id"].as_i64().unwrap());
    let jobs = s.get_json("/api/jobs");
    let listed = jobs["items"].as_array().unwrap().iter().find(|j| j["id"] == job_id).unwrap().clone();
    assert_eq!((listed["kind"].as_str(), listed["priority"].as_i64()), (Some("regression"), Some(5)), "{listed}");
    let job = s.wait(job_id, 300);
    assert_eq!((job["state"].as_str(), job["progress"].as_f64()), (Some("succeeded"), Some(1.0)), "{job}");

    let reg = s.get_json(&format!("/api/regressions/{id}"));
    assert_eq!((reg["cases_total"].as_i64(), reg["cases_passed"].as_i64()), (Some(2), Some(2)), "{reg}");
    assert_eq!((reg["detection_rate"].as_f64(), reg["false_alarm_rate"].as_f64()), (Some(1.0), Some(0.0)), "{reg}");
    assert!(reg["median_freq_error"].as_f64().unwrap() < 0.02, "{reg}");
    let version = reg["software_version"].as_str().unwrap();
    assert!(version.starts_with(env!("CARGO_PKG_VERSION")) && version.contains('+'), "{version}");
    assert_eq!(s.get_json("/healthz")["version"], version);
    let cases = reg["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 2);
    assert_eq!((cases[0]["case"].as_str(), cases[0]["found_verdict"].as_str()), (Some("seed001-config0"), Some("pass")));
    assert_eq!(cases[0]["freq_error"], Value::Null);
    let c3 = &cases[1];
    assert_eq!(
        (c3["case"].as_str(), c3["pass"].as_bool(), c3["expected_verdict"].as_str()),
        (Some("seed001-config3"), Some(true), Some("loose_part"))
    );
    assert!((c3["found_freq_hz"][0].as_f64().unwrap() - 6.0).abs() < 0.1 && c3["time_s"].as_f64().unwrap() > 0.0, "{c3}");
    assert_eq!(c3["expected_freq_hz"], json!([6.0]));
    assert!(!c3["why"].as_str().unwrap().is_empty() && c3["message"] == "");
    // The case jobs: one per case, in order, each the job of its case's result.
    let kids = s.get_json(&format!("/api/jobs?parent_job_id={job_id}"));
    let mut kids: Vec<Value> = kids["items"].as_array().unwrap().clone();
    kids.reverse(); // newest first
    assert_eq!(kids.len(), 2);
    for (k, c) in kids.iter().zip(cases) {
        assert_eq!(
            (k["kind"].as_str(), k["parent_job_id"].as_i64(), k["state"].as_str()),
            (Some("regression"), Some(job_id), Some("succeeded")),
            "{k}"
        );
        assert_eq!((k["name"].as_str(), k["priority"].as_i64()), (c["case"].as_str(), Some(5)), "{k}");
        assert_eq!(k["verdict"], c["found_verdict"], "{k}");
        assert_eq!(c["job_id"], k["id"], "{c}");
        assert_eq!(k["spec"]["regression_id"], id);
    }
    let own = s.get_json("/api/jobs?limit=500");
    assert!(own["items"].as_array().unwrap().iter().all(|j| j["parent_job_id"].is_null()), "{own}");
    assert_eq!(status_field(s.get("/api/jobs?parent_job_id=x")), (400, json!("parent_job_id")));

    let list = s.get_json("/api/regressions");
    assert_eq!(list["items"][0]["id"], id);
    assert_eq!(list["items"][0]["cases_passed"], 2);
    let h = s.get_json("/api/regressions/cases/seed001-config3/history");
    assert_eq!(h["items"].as_array().unwrap().len(), 1);
    assert_eq!((h["items"][0]["regression_id"].as_i64(), h["items"][0]["pass"].as_bool()), (Some(id), Some(true)));
    assert_eq!(h["items"][0]["software_version"], version);
    assert_eq!(s.get_json("/api/regressions/cases/seed001-config1/history")["items"], json!([]));
    assert_eq!(s.get("/api/regressions/cases/no-such-case/history").status(), 404);
    assert_eq!(s.get("/api/regressions/999").status(), 404);
    // A cancelled regression keeps the cases it finished and ends cancelled.
    let r: Value = post(json!({"cases": ["seed001-config1", "seed001-config2", "seed001-config3"]})).json().unwrap();
    let jid = r["job_id"].as_i64().unwrap();
    let t = Instant::now();
    while s.get_json(&format!("/api/jobs/{jid}"))["state"] != "running" {
        assert!(t.elapsed().as_secs() < 60);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(s.post(&format!("/api/jobs/{jid}/cancel"), &json!({})).status(), 202);
    assert_eq!(s.wait(jid, 120)["state"], "cancelled");
    let reg = s.get_json(&format!("/api/regressions/{}", r["id"]));
    assert!(reg["cases"].as_array().unwrap().len() < 3, "{reg}");
}

/// A regression needs a place in the queue for each of its case jobs: more cases than the
/// queue holds is refused with the reason (422, field `cases`), and a queue without room for
/// them now answers 429; the queue then still takes a job of its own.
#[test]
fn a_regression_needs_queue_room_for_every_case() {
    let s = start(&["--queue-capacity", "3", "--sim-benches", "1"], &[]);
    let four = json!({"cases": ["seed001-config0", "seed001-config1", "seed001-config2", "seed001-config3"]});
    let r = s.post("/api/regressions", &four);
    assert_eq!(r.status(), 422);
    let body: Value = r.json().unwrap();
    assert_eq!(body["field"], "cases");
    assert!(body["message"].as_str().unwrap().contains("queue"), "{body}");
    // Three cases fill the queue (one runs, two wait); another regression of three does not fit.
    let three = json!({"cases": ["seed001-config0", "seed001-config1", "seed001-config2"]});
    let first: Value = s.post("/api/regressions", &three).json().unwrap();
    assert_eq!(s.post("/api/regressions", &three).status(), 429);
    assert_eq!(s.wait(first["job_id"].as_i64().unwrap(), 300)["state"], "succeeded");
    assert_eq!(s.post("/api/regressions", &three).status(), 201);
}

/// `--catalog-dir` replaces the embedded catalog.
#[test]
fn catalog_dir_overrides_the_embedded_catalog() {
    let dir = tempfile::tempdir().unwrap();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/seed001-config0.json");
    std::fs::copy(&src, dir.path().join("only-this.json")).unwrap();
    let s = start(&["--catalog-dir", dir.path().to_str().unwrap()], &[]);
    let c = s.get_json("/api/catalog");
    assert_eq!(c["items"].as_array().unwrap().len(), 1);
    assert_eq!(c["items"][0]["name"], "only-this");
    assert_eq!(status_field(s.post("/api/regressions", &json!({"cases": ["seed001-config1"]}))), (422, json!("cases[0]")));
    // An empty body is refused; `{"cases": "all"}` runs the whole (one-case) catalog.
    assert_eq!(client().post(s.url("/api/regressions")).send().unwrap().status(), 400);
    let r = s.post("/api/regressions", &json!({"cases": "all"}));
    assert_eq!(r.status(), 201);
    let id = r.json::<Value>().unwrap()["job_id"].as_i64().unwrap();
    assert_eq!(s.wait(id, 300)["state"], "succeeded");
    // A folder without cases refuses to start (exit code 2).
    let empty = tempfile::tempdir().unwrap();
    let out = Command::new(bin())
        .args(["serve", "--addr", "127.0.0.1:0", "--catalog-dir"])
        .arg(empty.path())
        .arg("--db")
        .arg(empty.path().join("x.db"))
        .env_remove("HEXBENCH_TOKEN")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A regression interrupted by SIGKILL resumes after the restart with the cases not yet stored.
#[test]
fn an_interrupted_regression_resumes_after_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("hexbench.db");
    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let mut s = Server { child, base, db: db.clone(), _dir: None };
    let names = ["seed001-config0", "seed001-config3", "seed001-config1"];
    let r: Value = s.post("/api/regressions", &json!({ "cases": names })).json().unwrap();
    let (id, job_id) = (r["id"].as_i64().unwrap(), r["job_id"].as_i64().unwrap());
    let t = Instant::now();
    while s.get_json(&format!("/api/regressions/{id}"))["cases"].as_array().unwrap().is_empty() {
        assert!(t.elapsed().as_secs() < 120, "no case finished");
        std::thread::sleep(Duration::from_millis(20));
    }
    s.child.kill().unwrap(); // SIGKILL, with cases left to run
    s.child.wait().unwrap();
    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let s = Server { child, base, db, _dir: Some(dir) };
    let j = s.wait(job_id, 300);
    assert_eq!(j["state"], "succeeded", "{j}");
    let reg = s.get_json(&format!("/api/regressions/{id}"));
    let got: Vec<&str> = reg["cases"].as_array().unwrap().iter().map(|c| c["case"].as_str().unwrap()).collect();
    assert_eq!(got, names, "each case once, in order");
    assert_eq!(reg["cases_passed"], 3);
    // The case job the kill interrupted (if one was running) ran again from its start; none
    // ran twice otherwise.
    let kids = s.get_json(&format!("/api/jobs?parent_job_id={job_id}"));
    let kids = kids["items"].as_array().unwrap();
    assert_eq!(kids.len(), 3);
    let interrupted: i64 = kids.iter().map(|k| k["interruptions"].as_i64().unwrap()).sum();
    assert!(interrupted <= 1, "{kids:?}");
    for k in kids {
        assert_eq!(k["state"], "succeeded", "{k}");
        assert_eq!(k["attempts"].as_i64().unwrap(), 1 + k["interruptions"].as_i64().unwrap(), "{k}");
    }
}
