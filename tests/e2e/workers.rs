//! Several instances on one PostgreSQL database (issue 21): jobs are claimed in the database
//! with a lease, so no job runs twice, a SIGKILLed worker's job is resumed by another once its
//! lease runs out, and the jobs spread over the workers.
//!
//! Needs the PostgreSQL server `HEXBENCH_TEST_PG` names (scripts/test.sh starts one). Without
//! it the test fails with the reason under CI (`CI` or `HEXBENCH_REQUIRE_PG` set); elsewhere it
//! says SKIPPED.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::{Server, bin, case, short_job, wait_listening};

fn pg_or_skip() -> bool {
    if std::env::var_os("HEXBENCH_TEST_PG").is_some() {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none() && std::env::var_os("HEXBENCH_REQUIRE_PG").is_none(),
        "HEXBENCH_TEST_PG is not set: the multi-worker test needs a PostgreSQL server (scripts/test.sh starts one)"
    );
    eprintln!("SKIPPED: HEXBENCH_TEST_PG is not set (scripts/test.sh starts a PostgreSQL cluster)");
    false
}

fn instance(db: &str, worker: &str) -> Server {
    instance_with(db, worker, &[])
}

fn instance_with(db: &str, worker: &str, extra: &[&str]) -> Server {
    let mut child: Child = Command::new(bin())
        .args(["serve", "--addr", "127.0.0.1:0", "--db", db, "--sim-benches", "1", "--worker-id", worker, "--lease-s", "2"])
        .args(extra)
        .env_remove("HEXBENCH_TOKEN")
        .env_remove("HEXBENCH_CONFIG")
        .env_remove("HEXBENCH_ADDR")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let Some(base) = wait_listening(&mut child) else { panic!("{worker} exited before listening: {:?}", child.wait()) };
    Server { child, base, db: Default::default(), _dir: None }
}

#[test]
fn three_workers_share_one_database_and_a_killed_workers_job_finishes_elsewhere() {
    if !pg_or_skip() {
        return;
    }
    let db = super::common::fresh_pg_database();
    let mut w = vec![instance(&db, "w1"), instance(&db, "w2"), instance(&db, "w3")];
    let job = case(1)["job"].clone();
    let n = 9;
    // Submitted through the first instance; any worker claims them.
    let ids: Vec<i64> = (0..n).map(|_| w[0].submit(&job)["id"].as_i64().unwrap()).collect();
    // SIGKILL w1 while it runs a job.
    let t = Instant::now();
    let killed = loop {
        let items = w[1].get_json("/api/jobs?state=running&limit=100");
        if let Some(j) = items["items"].as_array().unwrap().iter().find(|j| j["worker_id"] == "w1") {
            break j["id"].as_i64().unwrap();
        }
        assert!(t.elapsed().as_secs() < 120, "w1 never ran a job");
        std::thread::sleep(Duration::from_millis(20));
    };
    w[0].child.kill().unwrap();
    w[0].child.wait().unwrap();
    let t = Instant::now();
    let done: Vec<Value> = ids
        .iter()
        .map(|id| {
            loop {
                let j = w[1].get_json(&format!("/api/jobs/{id}"));
                if ["succeeded", "failed", "cancelled"].contains(&j["state"].as_str().unwrap()) {
                    break j;
                }
                assert!(t.elapsed().as_secs() < 600, "job {id} not done: {j}");
                std::thread::sleep(Duration::from_millis(100));
            }
        })
        .collect();
    for j in &done {
        assert_eq!(j["state"], "succeeded", "{j}");
        if j["id"] == killed {
            // Its lease ran out and another worker ran it again from the start.
            assert_eq!((j["attempts"].as_i64(), j["interruptions"].as_i64()), (Some(2), Some(1)), "{j}");
            assert_ne!(j["worker_id"], "w1", "{j}");
        } else {
            assert_eq!((j["attempts"].as_i64(), j["interruptions"].as_i64()), (Some(1), Some(0)), "ran once: {j}");
        }
    }
    // One run per job, of that job.
    let mut runs: Vec<i64> = done.iter().map(|j| j["run_id"].as_i64().unwrap()).collect();
    for j in &done {
        assert_eq!(w[2].get_json(&format!("/api/runs/{}", j["run_id"]))["job_id"], j["id"]);
    }
    runs.sort_unstable();
    runs.dedup();
    assert_eq!(runs.len(), n);
    // Spread: the two survivors each finished jobs, and w1 had claimed one before it died.
    let by = |name: &str| done.iter().filter(|j| j["worker_id"] == name).count();
    eprintln!("jobs finished by w1 {}, w2 {}, w3 {}", by("w1"), by("w2"), by("w3"));
    assert!(by("w2") >= 1 && by("w3") >= 1, "{done:?}");
    // Every instance serves the same jobs.
    assert_eq!(w[2].get_json("/api/jobs?state=succeeded")["total"], n as i64);
    w.clear();
}

/// A regression fans out into case jobs (issue 21): submitted through one instance, its cases
/// are claimed by all three workers, each case runs once and its result names the job and the
/// worker that ran it, the regression's own job (run by no worker) ends with its last case on
/// whichever worker that was, and a cancel through any instance stops the cases left.
#[test]
fn a_regressions_cases_spread_over_three_workers() {
    if !pg_or_skip() {
        return;
    }
    let db = super::common::fresh_pg_database();
    let w = [instance(&db, "w1"), instance(&db, "w2"), instance(&db, "w3")];
    let names = [
        "seed001-config0",
        "seed001-config1",
        "seed001-config2",
        "seed001-config3",
        "rigid-light",
        "rigid-heavy",
        "freq-09hz",
        "freq-13hz",
        "mass-1000g",
    ];
    let r: Value = w[0].post("/api/regressions", &serde_json::json!({ "cases": names })).json().unwrap();
    let (id, job_id) = (r["id"].as_i64().unwrap(), r["job_id"].as_i64().unwrap());
    let parent = w[2].wait(job_id, 600);
    assert_eq!((parent["state"].as_str(), parent["progress"].as_f64()), (Some("succeeded"), Some(1.0)), "{parent}");
    assert!(parent["worker_id"].is_null(), "run by no worker: {parent}");
    let reg = w[1].get_json(&format!("/api/regressions/{id}"));
    let cases = reg["cases"].as_array().unwrap();
    let got: Vec<&str> = cases.iter().map(|c| c["case"].as_str().unwrap()).collect();
    assert_eq!(got, names, "each case once, in order: {reg}");
    assert_eq!(reg["cases_passed"].as_i64(), Some(names.len() as i64), "{reg}");
    let kids = w[1].get_json(&format!("/api/jobs?parent_job_id={job_id}&limit=100"));
    let kids = kids["items"].as_array().unwrap();
    assert_eq!(kids.len(), names.len());
    for c in cases {
        let k = kids.iter().find(|k| k["id"] == c["job_id"]).unwrap_or_else(|| panic!("no case job for {c}"));
        assert_eq!((k["state"].as_str(), k["attempts"].as_i64()), (Some("succeeded"), Some(1)), "ran once: {k}");
        assert_eq!(c["worker_id"], k["worker_id"], "{c}");
    }
    let by = |name: &str| kids.iter().filter(|k| k["worker_id"] == name).count();
    eprintln!("cases run by w1 {}, w2 {}, w3 {}", by("w1"), by("w2"), by("w3"));
    assert!(["w1", "w2", "w3"].iter().all(|n| by(n) >= 1), "{kids:?}");

    // A cancel through another instance than the ones running its cases.
    let r: Value = w[0].post("/api/regressions", &serde_json::json!({ "cases": names })).json().unwrap();
    let job_id = r["job_id"].as_i64().unwrap();
    wait_for("the regression runs", 120, || w[2].get_json(&format!("/api/jobs/{job_id}"))["state"] == "running");
    assert_eq!(w[2].post(&format!("/api/jobs/{job_id}/cancel"), &serde_json::json!({})).status(), 202);
    let j = w[1].wait(job_id, 120);
    assert_eq!((j["state"].as_str(), j["end_reason"].as_str()), (Some("cancelled"), Some("cancel")), "{j}");
    let kids = w[1].get_json(&format!("/api/jobs?parent_job_id={job_id}&limit=100"));
    let kids = kids["items"].as_array().unwrap();
    assert!(kids.iter().all(|k| ["succeeded", "cancelled"].contains(&k["state"].as_str().unwrap())), "{kids:?}");
    assert!(kids.iter().filter(|k| k["state"] == "cancelled").count() >= names.len() - 3, "{kids:?}");
    // No case job is left to any worker.
    wait_for("the workers idle", 30, || w.iter().all(|s| s.get_json("/healthz")["running"] == 0));
}

/// A study fans out into draw jobs (issues 18 and 21): submitted through one instance, its
/// draws spread over all three workers, each runs once, and the report any instance serves
/// counts every draw.
#[test]
fn a_studys_draws_spread_over_three_workers() {
    if !pg_or_skip() {
        return;
    }
    let db = super::common::fresh_pg_database();
    let w = [instance(&db, "w1"), instance(&db, "w2"), instance(&db, "w3")];
    let r: Value = w[0].post("/api/studies", &serde_json::json!({"draws": 12, "seed": 5})).json().unwrap();
    let (id, job_id) = (r["id"].as_i64().unwrap(), r["job_id"].as_i64().unwrap());
    let job = w[2].wait(job_id, 600);
    assert_eq!(job["state"], "succeeded", "{job}");
    let st = w[1].get_json(&format!("/api/studies/{id}"));
    assert_eq!(st["draws_done"], 12, "{st}");
    assert_eq!(st["report"]["draws"].as_i64().unwrap() + st["report"]["infeasible_draws"].as_i64().unwrap(), 12);
    let kids = w[1].get_json(&format!("/api/jobs?parent_job_id={job_id}&limit=100"));
    let kids = kids["items"].as_array().unwrap();
    assert_eq!(kids.len(), 12);
    assert!(kids.iter().all(|k| k["state"] == "succeeded" && k["attempts"] == 1), "ran once each: {kids:?}");
    let by = |name: &str| kids.iter().filter(|k| k["worker_id"] == name).count();
    eprintln!("draws run by w1 {}, w2 {}, w3 {}", by("w1"), by("w2"), by("w3"));
    assert!(["w1", "w2", "w3"].iter().all(|n| by(n) >= 1), "{kids:?}");
}

/// `hexbench store copy` moves a SQLite file's runs into PostgreSQL: the run, its channels
/// (full-rate CSV), spectra and findings read back the same from a service on the copy, and
/// new jobs there get fresh ids.
#[test]
fn store_copy_moves_a_sqlite_files_runs_into_postgres() {
    if !pg_or_skip() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("hexbench.db");
    let (child, base) = super::spawn_on(file.as_os_str(), &["--sim-benches", "1"]);
    let mut s = Server { child, base, db: file.clone(), _dir: None };
    let id = s.submit(&case(1)["job"])["id"].as_i64().unwrap();
    let job = s.wait(id, 300);
    assert_eq!(job["state"], "succeeded", "{job}");
    let run = job["run_id"].as_i64().unwrap();
    let paths =
        [format!("/api/runs/{run}"), format!("/api/runs/{run}/spectra"), format!("/api/runs/{run}/findings"), format!("/api/jobs/{id}")];
    let before: Vec<Value> = paths.iter().map(|p| s.get_json(p)).collect();
    let csv = s.get(&format!("/api/runs/{run}/signals?format=csv")).text().unwrap();
    s.child.kill().unwrap();
    s.child.wait().unwrap();

    let db = super::common::fresh_pg_database();
    let out = Command::new(bin()).args(["store", "copy", "--from", &format!("sqlite://{}", file.display()), "--to", &db]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.lines().any(|l| l == "runs\t1") && report.lines().any(|l| l.starts_with("channels\t")), "{report}");
    // Into a store that holds runs already: refused, exit code 1, nothing changed.
    let again =
        Command::new(bin()).args(["store", "copy", "--from", &format!("sqlite://{}", file.display()), "--to", &db]).output().unwrap();
    assert_eq!(again.status.code(), Some(1), "{}", String::from_utf8_lossy(&again.stderr));
    assert!(String::from_utf8_lossy(&again.stderr).contains("not empty"));
    // A bad URL names the option: exit code 2.
    let bad = Command::new(bin()).args(["store", "copy", "--from", "mysql://x/y", "--to", &db]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--from"));

    let (child, base) = super::spawn_on(std::ffi::OsStr::new(&db), &["--sim-benches", "1"]);
    let p = Server { child, base, db: Default::default(), _dir: None };
    let after: Vec<Value> = paths.iter().map(|q| p.get_json(q)).collect();
    for ((path, a), b) in paths.iter().zip(&after).zip(&before) {
        assert_eq!(a, b, "{path}");
    }
    assert_eq!(p.get(&format!("/api/runs/{run}/signals?format=csv")).text().unwrap(), csv);
    let next = p.submit(&super::short_job(4.0))["id"].as_i64().unwrap();
    assert!(next > id, "{next} after {id}");
    assert_eq!(p.wait(next, 300)["state"], "succeeded");
}

/// SQL through `psql` on the test database `db` (what another worker's writes would do);
/// returns its unaligned output.
fn psql(db: &str, sql: &str) -> String {
    let psql = std::env::var("HEXBENCH_TEST_PSQL").unwrap_or_else(|_| "psql".into());
    let out = Command::new(&psql).args(["-X", "-q", "-A", "-t", "-v", "ON_ERROR_STOP=1", "-d", db, "-c", sql]).output().unwrap();
    assert!(out.status.success(), "{sql}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).trim().to_owned()
}

fn wait_for(what: &str, secs: u64, mut done: impl FnMut() -> bool) {
    let t = Instant::now();
    while !done() {
        assert!(t.elapsed().as_secs() < secs, "{what}: not within {secs} s");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The lease guard and the cancel across instances (issue 21). A worker whose job is taken
/// from it (its lease lost: here another worker's claim written over it) stops the run and
/// stores nothing for it; once that claim's lease runs out the job is recovered and resumed;
/// and a cancel sent to an API-only instance, which runs no job, stops the run on the worker
/// that holds it, which keeps what it recorded.
#[test]
fn a_lost_lease_stores_nothing_and_a_cancel_reaches_the_worker_through_another_instance() {
    if !pg_or_skip() {
        return;
    }
    let db = super::common::fresh_pg_database();
    let worker = instance(&db, "w1");
    let api = instance_with(&db, "api1", &["--role", "api"]);
    // Long (1100 s of bench time: seconds of simulation), so that it is still running when
    // it is taken away, and again when it is cancelled.
    let id = api.submit(&short_job(1100.0))["id"].as_i64().unwrap();
    let job = |s: &Server| s.get_json(&format!("/api/jobs/{id}"));
    wait_for("w1 runs the job", 120, || job(&api)["state"] == "running" && worker.get_json("/healthz")["running"] == 1);
    assert_eq!(job(&api)["worker_id"], "w1");
    // Taken away: another worker's claim, with a lease that holds.
    psql(&db, &format!("UPDATE jobs SET worker_id = 'thief', lease_until_ms = 9000000000000 WHERE id = {id}"));
    wait_for("w1 stops the run it no longer holds", 30, || worker.get_json("/healthz")["running"] == 0);
    let j = job(&api);
    assert_eq!((j["state"].as_str(), j["worker_id"].as_str(), j["run_id"].as_i64()), (Some("running"), Some("thief"), None), "{j}");
    assert_eq!(psql(&db, &format!("SELECT count(*) FROM runs WHERE job_id = {id}")), "0", "the lost run was stored");
    // The thief's lease runs out: the job is recovered and resumed (on w1, the only worker).
    psql(&db, &format!("UPDATE jobs SET lease_until_ms = 0 WHERE id = {id}"));
    wait_for("the job resumes on w1", 60, || {
        let j = job(&api);
        j["state"] == "running" && j["worker_id"] == "w1" && j["interruptions"] == 1
    });
    wait_for("w1 runs it", 30, || worker.get_json("/healthz")["running"] == 1);
    // Under way (its live progress, which the worker serves), so that it has recorded samples.
    wait_for("the run records", 60, || job(&worker)["progress"].as_f64().is_some_and(|p| p > 0.01));
    assert_eq!(api.get_json("/healthz")["running"], 0, "the API-only instance runs nothing");
    // Cancelled through the API-only instance: 202, and the worker stops the run.
    let r = api.post(&format!("/api/jobs/{id}/cancel"), &serde_json::json!({}));
    assert_eq!(r.status(), 202, "{}", r.text().unwrap_or_default());
    let j = api.wait(id, 60);
    assert_eq!((j["state"].as_str(), j["end_reason"].as_str()), (Some("cancelled"), Some("cancel")), "{j}");
    assert_eq!((j["attempts"].as_i64(), j["interruptions"].as_i64()), (Some(2), Some(1)), "{j}");
    let run = api.get_json(&format!("/api/runs/{}", j["run_id"]));
    assert_eq!(run["completed"], false, "{run}");
    let n = run["samples"].as_i64().unwrap();
    assert!(n > 0 && n < 1_100_000, "{n} samples");
    // One run for the job: the cancelled attempt's, not the lost one's.
    assert_eq!(psql(&db, &format!("SELECT count(*) FROM runs WHERE job_id = {id}")), "1");
    // A finished job: 409 from any instance.
    assert_eq!(api.post(&format!("/api/jobs/{id}/cancel"), &serde_json::json!({})).status(), 409);
    assert_eq!(worker.post(&format!("/api/jobs/{id}/cancel"), &serde_json::json!({})).status(), 409);
}

/// The events of a job across instances (`LISTEN`/`NOTIFY`, issue 21): an API-only instance,
/// which runs no job, streams the progress and the end of a job that a worker runs, in order.
#[test]
fn an_api_only_instance_streams_the_events_of_a_job_a_worker_runs() {
    if !pg_or_skip() {
        return;
    }
    let db = super::common::fresh_pg_database();
    let api = instance_with(&db, "api1", &["--role", "api"]);
    // Queued before any worker is up, and the stream open before it runs: every event of the
    // run reaches the stream through the database.
    let id = api.submit(&short_job(300.0))["id"].as_i64().unwrap();
    let url = format!("{}/api/jobs/{id}/events", api.base);
    let stream = std::thread::spawn(move || {
        let client = reqwest::blocking::Client::builder().timeout(Duration::from_secs(120)).build().unwrap();
        client.get(url).send().unwrap().text().unwrap()
    });
    std::thread::sleep(Duration::from_millis(300));
    let _worker = instance(&db, "w1");
    let body = stream.join().unwrap();
    let events: Vec<(String, Value)> = body
        .split("\n\n")
        .filter_map(|block| {
            let field = |name: &str| block.lines().find_map(|l| l.strip_prefix(name)).map(str::trim);
            Some((field("event:")?.to_owned(), serde_json::from_str(field("data:")?).unwrap()))
        })
        .collect();
    let kinds: Vec<&str> = events.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(events.first().map(|(_, e)| e["state"].clone()), Some("queued".into()), "{body}");
    let progress: Vec<f64> = events.iter().filter(|(k, _)| k == "progress").map(|(_, e)| e["progress"].as_f64().unwrap()).collect();
    assert!(progress.len() >= 3, "progress relayed from the worker: {kinds:?}");
    assert!(progress.windows(2).all(|w| w[0] <= w[1]), "in order: {progress:?}");
    assert!(events.iter().any(|(k, e)| k == "state" && e["state"] == "running"), "{kinds:?}");
    let (kind, last) = events.last().unwrap();
    let job = api.get_json(&format!("/api/jobs/{id}"));
    assert_eq!((kind.as_str(), last["state"].as_str()), ("state", Some("succeeded")), "{body}");
    assert_eq!(last["run_id"], job["run_id"], "{last}");
    assert_eq!(job["worker_id"], "w1");
}
