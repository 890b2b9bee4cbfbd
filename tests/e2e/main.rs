//! End-to-end tests of the `hexbench` binary: each test starts the real `hexbench serve` on an
//! ephemeral port with a fresh SQLite file in a temp dir.
//!
//! The binary must be built first: `cargo build --bin hexbench && cargo test -p hexbench-tests --test e2e`
//! (or name another build with `HEXBENCH_BIN=path/to/hexbench`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use reqwest::blocking::{Client, Response};
use serde_json::{Value, json};

#[path = "../common/mod.rs"]
mod common;
mod confirm;
mod contract;
mod library;
mod lifecycle;
mod report;
mod studies;
mod workers;
use common::{bin, wait_listening};

struct Server {
    child: Child,
    base: String,
    db: PathBuf,
    _dir: Option<tempfile::TempDir>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn(db: &Path, args: &[&str], env: &[(&str, &str)]) -> (Child, String) {
    spawn_env(&common::store_arg(db), args, env)
}

/// `serve` on exactly this `--db` (a path or a URL).
fn spawn_on(db: &std::ffi::OsStr, args: &[&str]) -> (Child, String) {
    spawn_env(db, args, &[])
}

fn spawn_env(db: &std::ffi::OsStr, args: &[&str], env: &[(&str, &str)]) -> (Child, String) {
    let mut cmd = Command::new(bin());
    cmd.arg("serve").arg("--addr").arg("127.0.0.1:0").arg("--db").arg(db).args(args);
    cmd.env_remove("HEXBENCH_TOKEN").env_remove("HEXBENCH_CONFIG").env_remove("HEXBENCH_ADDR");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::null()).spawn().unwrap();
    let Some(base) = wait_listening(&mut child) else { panic!("server exited before listening: {:?}", child.wait()) };
    (child, base)
}

fn start(args: &[&str], env: &[(&str, &str)]) -> Server {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("hexbench.db");
    let (child, base) = spawn(&db, args, env);
    Server { child, base, db, _dir: Some(dir) }
}

impl Server {
    fn url(&self, p: &str) -> String {
        format!("{}{p}", self.base)
    }
    fn get(&self, p: &str) -> Response {
        client().get(self.url(p)).send().unwrap()
    }
    fn get_json(&self, p: &str) -> Value {
        let r = self.get(p);
        assert_eq!(r.status(), 200, "GET {p}");
        r.json().unwrap()
    }
    fn post(&self, p: &str, body: &Value) -> Response {
        client().post(self.url(p)).json(body).send().unwrap()
    }
    fn submit(&self, job: &Value) -> Value {
        let r = self.post("/api/jobs", &json!({ "job": job }));
        assert_eq!(r.status(), 201, "{:?}", r.text());
        r.json().unwrap()
    }
    /// Follows a job's SSE stream to its end; returns the events (name, data).
    fn follow(&self, id: i64) -> Vec<(String, Value)> {
        let r = Client::builder()
            .timeout(Duration::from_secs(300))
            .build()
            .unwrap()
            .get(self.url(&format!("/api/jobs/{id}/events")))
            .send()
            .unwrap();
        assert_eq!(r.status(), 200);
        assert!(r.headers()["content-type"].to_str().unwrap().starts_with("text/event-stream"));
        let mut events = Vec::new();
        let mut name = String::new();
        for line in BufReader::new(r).lines() {
            let line = line.unwrap();
            if let Some(n) = line.strip_prefix("event: ") {
                name = n.to_owned();
            } else if let Some(d) = line.strip_prefix("data: ") {
                events.push((name.clone(), serde_json::from_str(d).unwrap()));
            }
        }
        events
    }
    fn wait(&self, id: i64, timeout_s: u64) -> Value {
        let t = Instant::now();
        loop {
            let j = self.get_json(&format!("/api/jobs/{id}"));
            if ["succeeded", "failed", "cancelled"].contains(&j["state"].as_str().unwrap()) {
                return j;
            }
            assert!(t.elapsed().as_secs() < timeout_s, "job {id} not done: {j}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn client() -> Client {
    Client::builder().timeout(Duration::from_secs(120)).build().unwrap()
}

fn case(n: u32) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("faults/seed001-config{n}.json"));
    serde_json::from_str::<Value>(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Config 1 with a short sweep (for tests that need many jobs, not the verdict).
fn short_job(duration_s: f64) -> Value {
    let mut j = case(1)["job"].clone();
    j["excitation"]["start_hz"] = json!(4.0);
    j["excitation"]["duration_s"] = json!(duration_s);
    j["excitation"]["fade_in_s"] = json!(0.5);
    j["excitation"]["fade_out_s"] = json!(0.5);
    j
}

#[test]
fn config1_over_http_is_a_loose_part_at_11_hz() {
    let s = start(&[], &[]);
    let c = case(1);
    let job = s.submit(&c["job"]);
    let id = job["id"].as_i64().unwrap();
    assert_eq!(job["state"], "queued");
    let started = Instant::now();
    let events = s.follow(id);
    let (last_name, last) = events.last().unwrap();
    assert_eq!(last_name, "state");
    assert_eq!(last["state"], "succeeded", "{events:?}");
    assert!(events.iter().any(|(n, e)| n == "state" && e["state"] == "running"));
    // Progress (issue 24): in 0..=1, never going back, reaching 1; every progress event has an
    // ETA that is finite, not negative and no longer than the whole job could take.
    let progress: Vec<(f64, Option<f64>)> =
        events.iter().filter(|(n, _)| n == "progress").map(|(_, e)| (e["progress"].as_f64().unwrap(), e["eta_s"].as_f64())).collect();
    assert!(progress.len() >= 2, "{events:?}");
    assert!(progress.iter().all(|(p, _)| (0.0..=1.0).contains(p)), "{progress:?}");
    assert!(progress.windows(2).all(|w| w[1].0 >= w[0].0), "progress goes back: {progress:?}");
    assert!(progress.iter().any(|(p, _)| *p > 0.0));
    assert_eq!(last["progress"].as_f64(), Some(1.0), "the final state reaches 1: {last}");
    let elapsed_s = started.elapsed().as_secs_f64();
    for (p, eta) in &progress {
        if *p > 0.0 {
            let eta = eta.unwrap_or_else(|| panic!("no ETA at {p}: {progress:?}"));
            assert!(eta.is_finite() && eta >= 0.0 && eta <= 10.0 * elapsed_s + 10.0, "ETA {eta} s at {p} (job took {elapsed_s} s)");
        }
    }
    let job = s.get_json(&format!("/api/jobs/{id}"));
    assert_eq!(job["verdict"], "loose_part");
    let run_id = job["run_id"].as_i64().unwrap();
    let findings = s.get_json(&format!("/api/runs/{run_id}/findings"));
    let f = findings.as_array().unwrap();
    assert_eq!(f.len(), 1, "{findings}");
    let hz = f[0]["frequency_hz"].as_f64().unwrap();
    assert!((hz - 11.0).abs() <= 0.02 * 11.0, "{hz}");
    assert_eq!(f[0]["region"], "centre");
    let (m, se) = (f[0]["mass_kg"].as_f64().unwrap(), f[0]["mass_std_err_kg"].as_f64().unwrap());
    assert!((m - 0.5).abs() < 0.05 && se > 0.0 && se < 0.05, "{m} +- {se}");
    let run = s.get_json(&format!("/api/runs/{run_id}"));
    assert_eq!(run["completed"], true);
    assert_eq!(run["samples"], 90001);
    assert_eq!(run["seed"], "101");
    assert_eq!(run["verdict"], "loose_part");
    assert!(run["bench_params"]["sensors"]["leg_resolution_m"].is_number());
    let bytes = run["stored_bytes"].as_i64().unwrap();
    eprintln!("stored bytes per 90 s run: {bytes}");
    assert!(bytes <= 4_000_000, "{bytes}");
    // Signals: decimated JSON, full-rate CSV.
    let sig = s.get_json(&format!("/api/runs/{run_id}/signals?decimate=10&channels=z,leg_1,cmd_z"));
    assert_eq!(sig["channels"].as_array().unwrap().len(), 3);
    assert_eq!(sig["sample_rate_hz"], 100.0);
    let full = s.get_json(&format!("/api/runs/{run_id}/signals?channels=leg_1"));
    assert_eq!(full["channels"][0]["samples"].as_array().unwrap().len(), 90001);
    assert_eq!((full["method"].as_str(), full["t0_s"].as_f64()), (Some("none"), Some(0.0)));
    // Decimated: each block's mean (and with minmax its min and max) of the full-rate samples,
    // stamped at the block's centre; a trailing partial block is dropped.
    let x: Vec<f64> = full["channels"][0]["samples"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let m = 7;
    let dec = s.get_json(&format!("/api/runs/{run_id}/signals?decimate={m}&channels=leg_1&method=minmax"));
    assert_eq!(dec["method"], "minmax");
    assert!((dec["t0_s"].as_f64().unwrap() - 0.003).abs() < 1e-15, "{}", dec["t0_s"]);
    let c = &dec["channels"][0];
    let col = |k: &str| -> Vec<f64> { c[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect() };
    let (mean, lo, hi) = (col("samples"), col("min"), col("max"));
    assert_eq!(mean.len(), x.len() / m);
    for (k, b) in x.chunks_exact(m).enumerate() {
        let want = b.iter().sum::<f64>() / m as f64;
        assert!((mean[k] - want).abs() <= 1e-15 * want.abs(), "block {k}");
        assert_eq!(lo[k], b.iter().copied().fold(f64::INFINITY, f64::min));
        assert_eq!(hi[k], b.iter().copied().fold(f64::NEG_INFINITY, f64::max));
    }
    let dec_mean = s.get_json(&format!("/api/runs/{run_id}/signals?decimate={m}&channels=leg_1"));
    assert_eq!(dec_mean["method"], "mean");
    assert!(dec_mean["channels"][0]["min"].is_null());
    assert_eq!(dec_mean["channels"][0]["samples"], c["samples"]);
    let csv = s.get(&format!("/api/runs/{run_id}/signals?format=csv&decimate={m}&channels=leg_1&method=minmax")).text().unwrap();
    let mut rows = csv.lines();
    assert_eq!(rows.next(), Some("time_s,leg_1[m],leg_1_min[m],leg_1_max[m]"));
    let row1: Vec<f64> = rows.nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert!((row1[0] - (0.003 + 0.007)).abs() < 1e-12, "the second block's centre: {row1:?}");
    // (serde_json's default float parsing may miss the last bit; the CSV's is exact.)
    for (got, want) in row1[1..].iter().zip([mean[1], lo[1], hi[1]]) {
        assert!((got - want).abs() <= 1e-15 * want.abs(), "{row1:?}");
    }
    assert_eq!(s.get(&format!("/api/runs/{run_id}/signals?decimate=4&method=median")).status(), 400);
    let csv = s.get(&format!("/api/runs/{run_id}/signals?format=csv&decimate=100")).text().unwrap();
    assert!(csv.lines().count() > 800, "{}", csv.lines().count());
    // Spectra, exports, comparison.
    let spectra = s.get_json(&format!("/api/runs/{run_id}/spectra?channel=z"));
    assert!(spectra[0]["points"].as_array().unwrap().len() > 10, "{spectra}");
    assert_eq!(
        (spectra[0]["unit"].as_str(), spectra[0]["reference"].as_str(), spectra[0]["frf_unit"].as_str()),
        (Some("m"), Some("cmd_z"), Some("m/m"))
    );
    let p = &spectra[0]["points"][0];
    assert!(p["run_phase_rad"].is_number() && p["baseline_phase_rad"].is_number() && p["coherence"].is_number(), "{p}");
    let all_spectra = s.get_json(&format!("/api/runs/{run_id}/spectra"));
    let export = s.get_json(&format!("/api/runs/{run_id}/export?format=json"));
    assert_eq!(export["findings"].as_array().unwrap().len(), 1);
    let uff = s.get(&format!("/api/runs/{run_id}/export?format=uff58")).text().unwrap();
    assert!(uff.starts_with("    -1\n    58\n"));
    read_back_with_pyuff(&uff, &all_spectra);
    let cmp = s.get_json(&format!("/api/runs/{run_id}/compare/{run_id}"));
    assert_eq!(cmp["verdict"], "pass", "a run against itself");
    // The OpenAPI document and reference page.
    let doc = s.get_json("/api/openapi.json");
    assert!(doc["paths"]["/api/jobs"].is_object());
    assert!(s.get("/api/docs").text().unwrap().contains("openapi.json"));
}

/// An electric-bench run through the service: its signals (pose stored as residuals against the
/// electric bench's own kinematics) and the drive's I_q telemetry read back.
#[test]
fn an_electric_run_reads_back_its_signals() {
    let s = start(&[], &[]);
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/seed000-electric-rigid-3000kg.json");
    let mut job = serde_json::from_str::<Value>(&std::fs::read_to_string(p).unwrap()).unwrap()["job"].clone();
    job["excitation"]["duration_s"] = json!(10.0);
    job["excitation"]["start_hz"] = json!(4.0);
    job["excitation"]["fade_in_s"] = json!(0.5);
    job["excitation"]["fade_out_s"] = json!(0.5);
    let id = s.submit(&job)["id"].as_i64().unwrap();
    let j = s.wait(id, 300);
    assert_eq!(j["state"], "succeeded", "{j}");
    let run_id = j["run_id"].as_i64().unwrap();
    let sig = s.get_json(&format!("/api/runs/{run_id}/signals?decimate=10&channels=z,leg_1,current_q_1"));
    let chans = sig["channels"].as_array().unwrap();
    assert_eq!(chans.len(), 3, "{sig}");
    let z = chans.iter().find(|c| c["name"] == "z").unwrap_or_else(|| panic!("{sig}"));
    let z: Vec<f64> = z["samples"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(z.len(), 1000);
    assert!(z.iter().all(|v| (v - 0.4).abs() < 1e-4), "measured z stays near the neutral 0.4 m: {:?}", &z[..5]);
    let csv = s.get(&format!("/api/runs/{run_id}/signals?format=csv&decimate=100"));
    assert_eq!(csv.status(), 200);
    assert!(csv.text().unwrap().lines().next().unwrap().contains("current_q_6"));
}

/// Seed 000's positioning job through the service: no analysis, the positioning report against
/// +-0.01 mm and +-30 arcsec, verdict `pass`.
#[test]
fn a_positioning_job_reports_its_errors() {
    let s = start(&[], &[]);
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/seed000-positioning.json");
    let job = serde_json::from_str::<Value>(&std::fs::read_to_string(p).unwrap()).unwrap()["job"].clone();
    let id = s.submit(&job)["id"].as_i64().unwrap();
    let j = s.wait(id, 300);
    assert_eq!(j["state"], "succeeded", "{j}");
    assert_eq!(j["verdict"], "pass", "{j}");
    let run = s.get_json(&format!("/api/runs/{}", j["run_id"]));
    let pos = &run["summary"]["positioning"];
    assert_eq!(pos["within_tolerance"], true, "{run}");
    assert!(pos["steady_linear_error_m"].as_f64().unwrap() < 1e-5, "{pos}");
    assert!(pos["steady_angular_error_arcsec"].as_f64().unwrap() < 30.0, "{pos}");
    assert!(pos["settling_time_s"].as_f64().is_some_and(|t| t < 1.5), "{pos}");
}

/// Issue 20: against several stored baselines a run's spectra carry the baselines' band (mean
/// -+ k sigma, per point, on every channel), around their mean; against one baseline or the
/// rigid twin there is none.
#[test]
fn several_baselines_give_each_spectrum_their_band() {
    let s = start(&[], &[]);
    let sp: Value = s.post("/api/specimens", &json!({"name": "P+B rigid", "mass_kg": 20.5, "cog_m": [0, 0, 0.03]})).json().unwrap();
    let run_of = |job: Value, baseline: Value| {
        let r = s.post("/api/jobs", &json!({"job": job, "specimen_id": sp["id"], "baseline": baseline}));
        assert_eq!(r.status(), 201);
        let j = s.wait(r.json::<Value>().unwrap()["id"].as_i64().unwrap(), 120);
        assert_eq!(j["state"], "succeeded", "{j}");
        j["run_id"].as_i64().unwrap()
    };
    let twin = json!({"kind": "rigid_twin"});
    // Two rigid runs on other noise seeds: the specimen's baselines.
    let bases: Vec<i64> = [11u64, 12]
        .iter()
        .map(|seed| {
            let mut job = case(0)["job"].clone();
            job["seed"] = json!(seed);
            run_of(job, twin.clone())
        })
        .collect();
    for b in &bases {
        assert_eq!(s.post(&format!("/api/specimens/{}/baselines", sp["id"]), &json!({"run_id": b})).status(), 200);
    }
    let loose = run_of(case(1)["job"].clone(), json!({"kind": "specimen_baseline"}));
    assert_eq!(s.get_json(&format!("/api/runs/{loose}"))["baseline"]["run_ids"], json!(bases));
    let spectra = s.get_json(&format!("/api/runs/{loose}/spectra"));
    let channels = spectra.as_array().unwrap_or_else(|| panic!("{spectra}"));
    assert!(channels.len() >= 6, "{}", channels.len());
    for c in channels {
        let (name, points) = (c["channel"].as_str().unwrap(), c["points"].as_array().unwrap());
        let banded: Vec<&Value> = points.iter().filter(|p| p["baseline_band_lower"].is_number()).collect();
        assert!(banded.len() * 10 >= points.len() * 9, "{name}: {} of {} points have the band", banded.len(), points.len());
        // The band is of the baselines' magnitudes (mean |H| -+ k sigma); `baseline_magnitude`
        // is |mean H|, at most their mean |H|: below the band's top always, and inside the
        // band where the baselines agree in phase (the driven z).
        let mut inside = 0;
        for p in &banded {
            let (lo, mean, hi) = (
                p["baseline_band_lower"].as_f64().unwrap(),
                p["baseline_magnitude"].as_f64().unwrap(),
                p["baseline_band_upper"].as_f64().unwrap(),
            );
            assert!(lo < hi && mean <= hi * (1.0 + 1e-12), "{name}: {p}");
            inside += usize::from(lo <= mean);
        }
        if name == "z" {
            assert!(inside * 10 >= banded.len() * 9, "z: |mean H| inside the band at {inside} of {} points", banded.len());
        }
    }
    // One baseline (the run itself as the reference) and the rigid twin: no band.
    for run in [bases[0], loose] {
        let one = s.get_json(&format!("/api/runs/{run}/spectra"));
        let any_band =
            one.as_array().unwrap().iter().flat_map(|c| c["points"].as_array().unwrap()).any(|p| !p["baseline_band_lower"].is_null());
        assert_eq!(any_band, run == loose, "run {run}");
        // The printable report shades it too.
        let report = s.get(&format!("/api/runs/{run}/report")).text().unwrap();
        assert_eq!(report.contains("class=\"baseline-band\""), run == loose, "report of run {run}");
    }

    // Drift against the baselines (issue 20 point 4): the specimen 50 % heavier moves its z
    // FRF more than the baselines differ from their own mean, broadly (in the median more than
    // in the 95th percentile); the loose part shows in the 95th percentile more than in the
    // median. The default bench's tracking comes from the inverse-dynamics feed-forward of the
    // declared payload, so a declared heavier mass moves the FRF little (20 %: median 2.8x the
    // baselines', p95 1.6x).
    let mut heavy = case(0)["job"].clone();
    heavy["seed"] = json!(13);
    heavy["payload"]["mass_kg"] = json!(heavy["payload"]["mass_kg"].as_f64().unwrap() * 1.5);
    let heavy = run_of(heavy, twin.clone());
    let d = s.get_json(&format!("/api/specimens/{}/drift", sp["id"]));
    assert_eq!((d["channel"].as_str(), d["baseline_run_ids"].clone()), (Some("z"), json!(bases)), "{d}");
    let of = |run: i64| d["runs"].as_array().unwrap().iter().find(|r| r["run_id"] == run).cloned().unwrap_or_else(|| panic!("{run}: {d}"));
    let num = |r: &Value, k: &str| r[k].as_f64().unwrap_or_else(|| panic!("{k}: {r}"));
    for b in &bases {
        let r = of(*b);
        assert!(r["baseline"] == true && num(&r, "median_abs_db") < 0.5 && r["points"].as_u64().unwrap() > 100, "{r}");
    }
    // Measured: the baselines 0.024 dB median / 0.23 dB p95 from their mean, the heavier
    // specimen 0.117 / 0.503 (mean +0.026 dB), the loose part 0.181 / 1.196.
    let (h, l, b0) = (of(heavy), of(loose), of(bases[0]));
    assert!(num(&h, "median_abs_db") > 4.0 * num(&b0, "median_abs_db"), "{h}\n{d}");
    assert!(num(&h, "p95_abs_db") > 1.5 * num(&b0, "p95_abs_db") && num(&h, "mean_db") > 0.0, "{h}\n{d}");
    assert!(num(&l, "p95_abs_db") > 4.0 * num(&b0, "p95_abs_db") && num(&l, "p95_abs_db") > 3.0 * num(&l, "median_abs_db"), "{l}");
    assert_eq!(d["runs"].as_array().unwrap().len(), 4, "{d}");
    // Another channel; refusals that name what is wrong.
    assert_eq!(s.get_json(&format!("/api/specimens/{}/drift?channel=leg_1", sp["id"]))["channel"], "leg_1");
    for (path, status, field) in [
        (format!("/api/specimens/{}/drift?channel=nope", sp["id"]), 404, "channel"),
        (format!("/api/specimens/{}/drift?chanel=z", sp["id"]), 400, "chanel"),
        ("/api/specimens/999/drift".to_owned(), 404, ""),
    ] {
        let r = s.get(&path);
        assert_eq!(r.status(), status, "{path}");
        let body: Value = r.json().unwrap();
        assert!(body.to_string().contains(field), "{path}: {body}");
    }
    let bare: Value = s.post("/api/specimens", &json!({"name": "no baselines", "mass_kg": 20.0})).json().unwrap();
    let r = s.get(&format!("/api/specimens/{}/drift", bare["id"]));
    assert_eq!(r.status(), 409);
    assert!(r.text().unwrap().contains("no baselines"));
}

#[test]
fn config0_passes_and_listing_filters_and_paginates() {
    let s = start(&[], &[]);
    let sp = s.post("/api/specimens", &json!({"name": "P+B rigid", "mass_kg": 20.5, "cog_m": [0, 0, 0.03]}));
    assert_eq!(sp.status(), 201);
    let sp: Value = sp.json().unwrap();
    // A name of 100 characters (not bytes) is kept, trimmed, with the job and in the list.
    let name = format!("  config 0 {}  ", "é".repeat(91));
    let r = s.post("/api/jobs", &json!({"job": case(0)["job"], "specimen_id": sp["id"], "priority": 5, "name": name}));
    assert_eq!(r.status(), 201);
    let id = r.json::<Value>().unwrap()["id"].as_i64().unwrap();
    let job = s.wait(id, 120);
    assert_eq!(job["name"].as_str(), Some(name.trim()));
    let listed = s.get_json("/api/jobs?limit=10");
    assert!(listed["items"].as_array().unwrap().iter().any(|j| j["id"] == id && j["name"].as_str() == Some(name.trim())), "{listed}");
    assert_eq!(job["state"], "succeeded");
    assert_eq!(job["verdict"], "pass");
    let run_id = job["run_id"].as_i64().unwrap();
    assert_eq!(s.get_json(&format!("/api/runs/{run_id}/findings")).as_array().unwrap().len(), 0);
    // Baselines of the specimen.
    let b = s.post(&format!("/api/specimens/{}/baselines", sp["id"]), &json!({"run_id": run_id}));
    assert_eq!(b.status(), 200);
    assert_eq!(s.get_json(&format!("/api/specimens/{}/baselines", sp["id"]))["run_ids"], json!([run_id]));
    // Config 1 judged against the specimen's stored baseline, and compared by hand.
    let r = s.post("/api/jobs", &json!({"job": case(1)["job"], "specimen_id": sp["id"], "baseline": {"kind": "specimen_baseline"}}));
    assert_eq!(r.status(), 201);
    let loose = s.wait(r.json::<Value>().unwrap()["id"].as_i64().unwrap(), 120);
    assert_eq!((loose["state"].as_str(), loose["verdict"].as_str()), (Some("succeeded"), Some("loose_part")), "{loose}");
    let loose_run = loose["run_id"].as_i64().unwrap();
    assert_eq!(s.get_json(&format!("/api/runs/{loose_run}"))["baseline"]["run_ids"], json!([run_id]));
    let cmp = s.get_json(&format!("/api/runs/{loose_run}/compare/{run_id}"));
    assert_eq!(cmp["verdict"], "loose_part");
    let hz = cmp["findings"][0]["frequency_hz"].as_f64().unwrap();
    assert!((hz - 11.0).abs() < 0.22, "{hz}");
    // Listing.
    let page = s.get_json("/api/jobs?state=succeeded&limit=1&verdict=pass");
    assert_eq!(page["total"], 1);
    assert_eq!(page["items"][0]["id"], id);
    assert_eq!(s.get_json("/api/jobs?limit=1")["total"], 2);
    assert_eq!(s.get_json("/api/jobs?state=queued")["total"], 0);
    assert_eq!(s.get_json(&format!("/api/jobs?specimen_id={}&verdict=pass", sp["id"]))["total"], 1);
    assert_eq!(s.get_json("/api/jobs?offset=1")["items"].as_array().unwrap().len(), 1);
    assert_eq!(s.get_json("/api/jobs?offset=2")["items"].as_array().unwrap().len(), 0);
    assert!(s.get_json("/healthz")["status"] == "ok");
    let m = s.get("/metrics").text().unwrap();
    assert!(m.contains(r#"hexbench_jobs_finished_total{kind="simulation",outcome="succeeded"} 2"#), "{m}");
}

#[test]
fn invalid_inputs_get_their_status_and_field() {
    let s = start(&["--queue-capacity", "4"], &[]);
    let good = case(1)["job"].clone();
    let with = |path: &[&str], v: Value| {
        let mut j = good.clone();
        let mut at = &mut j;
        for p in &path[..path.len() - 1] {
            at = &mut at[*p];
        }
        at[path[path.len() - 1]] = v;
        json!({ "job": j })
    };
    let cases: Vec<(Value, u16, Option<&str>)> = vec![
        (with(&["payload", "mass_kg"], json!("heavy")), 400, Some("job.payload.mass_kg")),
        (with(&["bench", "model"], json!("hydraulic")), 400, Some("job.bench.model")),
        (with(&["payload", "mass_kg"], json!(-1.0)), 422, Some("job.payload.mass_kg")),
        (with(&["excitation", "end_hz"], json!(900.0)), 422, Some("job.excitation.end_hz")),
        (with(&["excitation", "amplitude", "displacement"], json!(0.05)), 422, Some("job.excitation")),
        (with(&["sample_rate_hz"], json!(20000.0)), 422, Some("job.excitation")),
        (with(&["version"], json!(2)), 422, Some("job.version")),
        (with(&["confirm"], json!("sometimes")), 400, Some("job.confirm")),
        (json!({"job": good, "priority": 1000}), 422, Some("priority")),
        (json!({"job": good, "name": ""}), 422, Some("name")),
        (json!({"job": good, "name": "   "}), 422, Some("name")),
        (json!({"job": good, "name": "é".repeat(101)}), 422, Some("name")),
        (json!({"job": good, "name": 7}), 400, Some("name")),
        (json!({"job": good, "specimen_id": 999}), 422, Some("specimen_id")),
        (json!({"job": good, "baseline": {"kind": "run", "run_id": 77}}), 422, Some("baseline.run_id")),
        (json!({"job": good, "baseline": {"kind": "magic"}}), 400, Some("baseline.kind")),
        (json!({"job": good, "baseline": {"kind": "specimen_baseline"}}), 422, Some("specimen_id")),
        (json!({"job": good, "colour": "red"}), 400, Some("colour")),
        (json!({}), 400, Some("job")),
        (json!([1, 2]), 400, Some("(body)")),
    ];
    for (body, status, field) in cases {
        let r = s.post("/api/jobs", &body);
        let code = r.status().as_u16();
        let e: Value = r.json().unwrap();
        assert_eq!(code, status, "{body}: {e}");
        assert_eq!(e["field"].as_str(), field, "{body}: {e}");
        assert!(e["error"].is_string() && e["message"].is_string(), "{e}");
    }
    // Malformed JSON, a body over the limit, unknown ids, bad query parameters.
    let r = client().post(s.url("/api/jobs")).header("content-type", "application/json").body("{\"job\": ").send().unwrap();
    assert_eq!(r.status(), 400);
    // A body that does not say it is JSON is refused as such, with a JSON error.
    let r = client().post(s.url("/api/jobs")).body("{}").send().unwrap();
    assert_eq!(r.status(), 415);
    assert!(r.json::<Value>().unwrap()["message"].is_string());
    let r = client().post(s.url("/api/jobs")).header("content-type", "application/json").body(vec![b' '; 2 << 20]).send().unwrap();
    assert_eq!(r.status(), 413);
    assert_eq!(r.json::<Value>().unwrap()["error"], "payload_too_large");
    for p in ["/api/jobs/12345", "/api/jobs/abc", "/api/runs/9", "/api/specimens/3", "/nope", "/../../etc/passwd", "/web/../Cargo.toml"] {
        let r = s.get(p);
        assert_eq!(r.status(), 404, "{p}");
        assert_eq!(r.json::<Value>().unwrap()["error"], "not_found");
    }
    for (p, field) in [
        ("/api/jobs?state=bogus", "state"),
        ("/api/jobs?limit=0", "limit"),
        ("/api/jobs?offset=-1", "offset"),
        ("/api/jobs?sort=x", "sort"),
    ] {
        let r = s.get(p);
        assert_eq!(r.status(), 400, "{p}");
        assert_eq!(r.json::<Value>().unwrap()["field"], field, "{p}");
    }
    let r = s.post("/api/specimens", &json!({"name": "", "mass_kg": 1}));
    assert_eq!((r.status().as_u16(), r.json::<Value>().unwrap()["field"].clone()), (422, json!("name")));
    let r = s.post("/api/specimens", &json!({"name": "x", "mass_kg": "1"}));
    assert_eq!((r.status().as_u16(), r.json::<Value>().unwrap()["field"].clone()), (400, json!("mass_kg")));
}

/// Issue 24: with a token, every write route of the OpenAPI document (and so every write the
/// dashboard makes, which goes through the same routes with `Authorization: Bearer`) refuses a
/// request without it or with a wrong one, also one that looks like the dashboard's own (its
/// Origin and Referer); with it, none is refused as unauthorised.
#[test]
fn every_write_route_needs_the_token() {
    let s = start(&["--sim-benches", "1"], &[("HEXBENCH_TOKEN", "s3cret")]);
    let doc = s.get_json("/api/openapi.json");
    let mut writes = Vec::new();
    for (path, ops) in doc["paths"].as_object().unwrap() {
        for method in ops.as_object().unwrap().keys() {
            if ["post", "put", "patch", "delete"].contains(&method.as_str()) {
                let concrete: String =
                    path.split('/').map(|seg| if seg.starts_with('{') { "1" } else { seg }).collect::<Vec<_>>().join("/");
                writes.push((method.to_uppercase(), concrete));
            }
        }
    }
    for want in ["POST /api/jobs", "POST /api/estop", "POST /api/regressions", "DELETE /api/signatures/1", "POST /api/specimens"] {
        assert!(writes.iter().any(|(m, p)| format!("{m} {p}") == want), "{want} not in {writes:?}");
    }
    let send = |method: &str, path: &str, auth: Option<&str>, dashboard: bool| {
        let mut r = client().request(method.parse().unwrap(), s.url(path)).json(&json!({}));
        if let Some(t) = auth {
            r = r.bearer_auth(t);
        }
        if dashboard {
            r = r.header("Origin", s.base.clone()).header("Referer", s.url("/#/jobs"));
        }
        r.send().unwrap().status().as_u16()
    };
    for (m, p) in &writes {
        assert_eq!(send(m, p, None, false), 401, "{m} {p} without a token");
        assert_eq!(send(m, p, None, true), 401, "{m} {p} from the dashboard's page without a token");
        assert_eq!(send(m, p, Some("s3cre"), true), 401, "{m} {p} with a wrong token");
        assert_ne!(send(m, p, Some("s3cret"), true), 401, "{m} {p} with the token");
    }
    // The dashboard's own paths take no writes at all.
    for p in ["/", "/web/js/app.js"] {
        let st = send("POST", p, Some("s3cret"), true);
        assert!(st == 401 || st == 405, "POST {p}: {st}");
    }
}

#[test]
fn auth_on_and_off() {
    let s = start(&["--sim-benches", "1"], &[("HEXBENCH_TOKEN", "s3cret")]);
    let body = json!({"name": "spec", "mass_kg": 2.0});
    let r = s.post("/api/specimens", &body);
    assert_eq!(r.status(), 401);
    assert_eq!(r.json::<Value>().unwrap()["error"], "unauthorized");
    let r = client().post(s.url("/api/specimens")).bearer_auth("wrong").json(&body).send().unwrap();
    assert_eq!(r.status(), 401);
    let r = client().post(s.url("/api/specimens")).bearer_auth("s3cret").json(&body).send().unwrap();
    assert_eq!(r.status(), 201);
    assert_eq!(s.get("/api/specimens").status(), 200, "reads need no token");
    drop(s);
    let s = start(&[], &[]);
    assert_eq!(s.post("/api/specimens", &body).status(), 201, "no token: writes are open (loopback only)");
    // Without a token, a non-loopback address is refused.
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin())
        .args(["serve", "--addr", "0.0.0.0:0", "--db"])
        .arg(dir.path().join("x.db"))
        .env_remove("HEXBENCH_TOKEN")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("HEXBENCH_TOKEN"));
    // An empty or blank token is refused at start-up, not taken as "no token" (or as a token
    // no client can send), on a loopback address too.
    for (token, addr) in [("", "127.0.0.1:0"), ("   ", "0.0.0.0:0"), ("a b", "0.0.0.0:0")] {
        let out = Command::new(bin())
            .args(["serve", "--addr", addr, "--db"])
            .arg(dir.path().join("y.db"))
            .env("HEXBENCH_TOKEN", token)
            .env_remove("HEXBENCH_CONFIG")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{token:?}: {err}");
        assert!(err.contains("HEXBENCH_TOKEN"), "{token:?}: {err}");
    }
}

#[test]
fn a_full_queue_answers_429_and_cancel_keeps_what_was_recorded() {
    let s = start(&["--sim-benches", "1", "--queue-capacity", "2"], &[]);
    // Config 1 swept over 400 s: long enough to be caught running (90 s simulate in about
    // 0.3 s, which a cancel 200 ms after `running` could miss).
    let mut long = case(1)["job"].clone();
    long["excitation"]["duration_s"] = json!(400.0);
    let mut ids = Vec::new();
    let mut refused = None;
    for _ in 0..6 {
        let r = s.post("/api/jobs", &json!({ "job": long }));
        if r.status() == 429 {
            refused = Some(r);
            break;
        }
        assert_eq!(r.status(), 201);
        ids.push(r.json::<Value>().unwrap()["id"].as_i64().unwrap());
    }
    let r = refused.expect("no 429 from a full queue");
    assert!(r.headers()["retry-after"].to_str().unwrap().parse::<u64>().unwrap() > 0);
    assert_eq!(r.json::<Value>().unwrap()["error"], "queue_full");
    // The last one is still queued: cancelled at once.
    let last = *ids.last().unwrap();
    let r = s.post(&format!("/api/jobs/{last}/cancel"), &json!({}));
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().unwrap()["state"], "cancelled");
    // The first one is running: stops, keeps an incomplete run.
    let first = ids[0];
    let t = Instant::now();
    while s.get_json(&format!("/api/jobs/{first}"))["state"] != "running" {
        assert!(t.elapsed().as_secs() < 30);
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(200));
    let r = s.post(&format!("/api/jobs/{first}/cancel"), &json!({}));
    assert_eq!(r.status(), 202);
    let j = s.wait(first, 30);
    assert_eq!(j["state"], "cancelled");
    let run = s.get_json(&format!("/api/runs/{}", j["run_id"]));
    assert_eq!(run["completed"], false);
    let n = run["samples"].as_i64().unwrap();
    assert!(n > 0 && n < 400_001, "{n}");
    // Finished jobs cannot be cancelled again.
    let r = s.post(&format!("/api/jobs/{first}/cancel"), &json!({}));
    assert_eq!(r.status(), 409);
    assert_eq!(r.json::<Value>().unwrap()["error"], "conflict");
    for id in &ids {
        let _ = s.post(&format!("/api/jobs/{id}/cancel"), &json!({}));
    }
}

#[test]
fn fifty_concurrent_submissions_all_finish() {
    let s = start(&["--queue-capacity", "100"], &[]);
    let job = short_job(6.0);
    let base = s.base.clone();
    let handles: Vec<_> = (0..50)
        .map(|i| {
            let (base, mut job) = (base.clone(), job.clone());
            job["seed"] = json!(1000 + i);
            std::thread::spawn(move || {
                let r = client().post(format!("{base}/api/jobs")).json(&json!({ "job": job })).send().unwrap();
                assert_eq!(r.status(), 201);
                r.json::<Value>().unwrap()["id"].as_i64().unwrap()
            })
        })
        .collect();
    let ids: Vec<i64> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    for id in ids {
        let j = s.wait(id, 600);
        assert_eq!(j["state"], "succeeded", "{j}");
        assert!(j["run_id"].is_number());
    }
    assert_eq!(s.get_json("/api/jobs?state=succeeded")["total"], 50);
}

#[test]
fn sigkill_while_running_then_restart() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("hexbench.db");
    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let mut s = Server { child, base, db: db.clone(), _dir: None };
    let done = s.submit(&short_job(6.0))["id"].as_i64().unwrap();
    let done_job = s.wait(done, 120);
    assert_eq!(done_job["state"], "succeeded");
    let done_run = s.get_json(&format!("/api/runs/{}", done_job["run_id"]));
    let done_sig = s.get(&format!("/api/runs/{}/signals?format=csv", done_job["run_id"])).text().unwrap();
    let running = s.submit(&case(1)["job"])["id"].as_i64().unwrap();
    let queued = s.submit(&case(0)["job"])["id"].as_i64().unwrap();
    let t = Instant::now();
    while s.get_json(&format!("/api/jobs/{running}"))["state"] != "running" {
        assert!(t.elapsed().as_secs() < 30);
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(100));
    s.child.kill().unwrap(); // SIGKILL
    s.child.wait().unwrap();

    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let s = Server { child, base, db, _dir: Some(dir) };
    assert_eq!(s.get_json("/healthz?integrity=1")["integrity_check"], "ok");
    // The finished run is intact.
    assert_eq!(s.get_json(&format!("/api/runs/{}", done_job["run_id"]))["summary"], done_run["summary"]);
    assert_eq!(s.get(&format!("/api/runs/{}/signals?format=csv", done_job["run_id"])).text().unwrap(), done_sig);
    // The interrupted job waits to resume (documented), runs once more and finishes; so does the queued one.
    let j = s.get_json(&format!("/api/jobs/{running}"));
    assert_eq!(j["interruptions"], 1, "{j}");
    assert!(j["state"] == "interrupted" || j["state"] == "running", "{j}");
    let j = s.wait(running, 120);
    assert_eq!((j["state"].as_str(), j["verdict"].as_str()), (Some("succeeded"), Some("loose_part")));
    assert_eq!(j["attempts"], 2);
    assert_eq!(s.wait(queued, 120)["state"], "succeeded");
    // Nothing half-visible: every succeeded job has its run and findings table rows.
    for j in s.get_json("/api/jobs?state=succeeded")["items"].as_array().unwrap() {
        let run = s.get_json(&format!("/api/runs/{}", j["run_id"]));
        assert_eq!(run["completed"], true);
        assert_eq!(run["job_id"], j["id"]);
    }
    let _ = &s.db;
}

/// Reads a UFF58 export back with the third-party reader pyuff (`pip install pyuff`; the
/// README's test command installs it) and checks every set against the API's JSON spectra:
/// the run's and the baseline's complex FRF (type 4) and the run's coherence (type 6) per
/// channel, each with the channel's node, direction and units. Without pyuff the check is
/// skipped with a message, unless `HEXBENCH_REQUIRE_PYUFF=1` (then it fails).
fn read_back_with_pyuff(uff: &str, spectra: &Value) {
    let has = Command::new("python3").args(["-c", "import pyuff"]).output().is_ok_and(|o| o.status.success());
    if !has {
        assert!(std::env::var("HEXBENCH_REQUIRE_PYUFF").is_err(), "pyuff is required but not installed");
        eprintln!("SKIPPED: the pyuff read-back (python3 with pyuff not found; pip install pyuff)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("run.uff");
    std::fs::write(&file, uff).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("e2e/read_uff.py");
    let out = Command::new("python3").arg(script).arg(&file).output().unwrap();
    assert!(out.status.success(), "pyuff: {}", String::from_utf8_lossy(&out.stderr));
    let sets: Value = serde_json::from_slice(&out.stdout).unwrap();
    let sets = sets.as_array().unwrap();
    let channels = spectra.as_array().unwrap();
    assert_eq!(sets.len(), 3 * channels.len(), "run FRF, baseline FRF and coherence per channel");
    // (node, direction, ordinate data type, length and force exponents) per channel.
    let expect = |c: &str| -> (i64, i64, i64, i64, i64) {
        let dofs = ["x", "y", "z", "roll", "pitch", "yaw"];
        if let Some(d) = dofs.iter().position(|n| *n == c) {
            return (1, d as i64 + 1, 8, if d < 3 { 1 } else { 0 }, 0);
        }
        if let Some(d) = dofs.iter().position(|n| c.strip_prefix("wrench_") == Some(n)) {
            return (1, d as i64 + 1, 9, if d < 3 { 0 } else { 1 }, 1);
        }
        let leg: i64 = c.strip_prefix("leg_").and_then(|k| k.parse().ok()).unwrap_or_else(|| panic!("channel {c}"));
        (10 + leg, 0, 8, 1, 0)
    };
    let mut summary = std::collections::BTreeMap::<String, usize>::new();
    for ch in channels {
        let name = ch["channel"].as_str().unwrap();
        let unit = ch["unit"].as_str().unwrap();
        let reference = ch["reference"].as_str().unwrap();
        let points = ch["points"].as_array().unwrap();
        let (node, dir, dtype, len_exp, force_exp) = expect(name);
        for (which, what) in [("run", "FRF"), ("baseline", "FRF"), ("run", "coherence")] {
            let id1 = format!("{which} {name}/{reference} {what}");
            let s = sets.iter().find(|s| s["id1"].as_str().unwrap().ends_with(&id1)).unwrap_or_else(|| panic!("no set {id1}"));
            assert_eq!(s["type"], 58);
            assert!(s["id1"].as_str().unwrap().starts_with("hexbench run"));
            assert_eq!((s["rsp_node"].as_i64(), s["rsp_dir"].as_i64()), (Some(node), Some(dir)), "{id1}");
            // Record 6's entity names are ten characters (`wrench_pit` for wrench_pitch).
            assert_eq!(s["rsp_ent_name"].as_str(), Some(&name[..name.len().min(10)]));
            assert_eq!(s["ref_ent_name"], reference, "{id1}");
            assert_eq!((s["abscissa_spec_data_type"].as_i64(), s["abscissa_axis_units_lab"].as_str()), (Some(18), Some("Hz")));
            assert_eq!(s["x"].as_array().unwrap().len(), points.len(), "{id1}");
            for (x, p) in s["x"].as_array().unwrap().iter().zip(points) {
                let f = p["freq_hz"].as_f64().unwrap();
                assert!((x.as_f64().unwrap() - f).abs() <= 1e-5 * f, "{id1}: {x} vs {f}");
            }
            if what == "FRF" {
                assert_eq!((s["func_type"].as_i64(), s["ord_data_type"].as_i64(), s["complex"].as_bool()), (Some(4), Some(6), Some(true)));
                assert_eq!(s["ordinate_spec_data_type"].as_i64(), Some(dtype), "{id1}");
                assert_eq!((s["ordinate_len_unit_exp"].as_i64(), s["ordinate_force_unit_exp"].as_i64()), (Some(len_exp), Some(force_exp)));
                assert_eq!(s["ordinate_axis_units_lab"], unit, "{id1}");
                assert_eq!(s["orddenom_spec_data_type"], 8, "{id1}: per unit of displacement");
                assert_eq!(s["orddenom_axis_units_lab"], ch["reference_unit"], "{id1}");
                let (mag, phase) =
                    if which == "run" { ("run_magnitude", "run_phase_rad") } else { ("baseline_magnitude", "baseline_phase_rad") };
                for ((re, im), p) in s["re"].as_array().unwrap().iter().zip(s["im"].as_array().unwrap()).zip(points) {
                    let (m, ph) = (p[mag].as_f64().unwrap(), p[phase].as_f64().unwrap());
                    let (re, im) = (re.as_f64().unwrap(), im.as_f64().unwrap());
                    let tol = 1e-10 * m.max(1e-300);
                    assert!((re - m * ph.cos()).abs() <= tol && (im - m * ph.sin()).abs() <= tol, "{id1}: ({re}, {im}) vs {m} at {ph} rad");
                }
            } else {
                assert_eq!((s["func_type"].as_i64(), s["ord_data_type"].as_i64(), s["complex"].as_bool()), (Some(6), Some(4), Some(false)));
                for (c, p) in s["re"].as_array().unwrap().iter().zip(points) {
                    let want = p["coherence"].as_f64().unwrap();
                    assert!((c.as_f64().unwrap() - want).abs() <= 1e-11, "{id1}: {c} vs {want}");
                    assert!((0.0..=1.0).contains(&want));
                }
            }
            *summary.entry(format!("type {} dir {dir} {}", s["func_type"], s["ordinate_axis_units_lab"])).or_default() += 1;
        }
    }
    eprintln!("pyuff read {} sets: {summary:?}", sets.len());
}

fn rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status.lines().find_map(|l| l.strip_prefix("VmRSS:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok()).unwrap_or(0)
}

/// Benchmark (run with `--ignored --nocapture`, release build recommended): submit config 1,
/// follow its events, and time submit-to-verdict-stored; idle RSS before and after.
#[test]
#[ignore = "benchmark"]
fn bench_submit_to_verdict_and_rss() {
    let s = start(&[], &[]);
    std::thread::sleep(Duration::from_millis(500));
    let idle = rss_kb(s.child.id());
    let job = case(1)["job"].clone();
    let mut times = Vec::new();
    for _ in 0..10 {
        let t = Instant::now();
        let id = s.submit(&job)["id"].as_i64().unwrap();
        let events = s.follow(id);
        assert_eq!(events.last().unwrap().1["state"], "succeeded");
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let after = rss_kb(s.child.id());
    eprintln!("submit-to-verdict config 1: p50 {:.3} s, max {:.3} s", times[times.len() / 2], times[times.len() - 1]);
    eprintln!("RSS idle at start: {} kB; after 10 jobs: {} kB", idle, after);
    let last = s.get_json("/api/jobs?limit=1")["items"][0].clone();
    let run = s.get_json(&format!("/api/runs/{}", last["run_id"]));
    eprintln!(
        "last job: {} ms from start to finish; stage timing {}",
        last["finished_at_ms"].as_i64().unwrap() - last["started_at_ms"].as_i64().unwrap(),
        run["summary"]["timing"]
    );
    eprintln!("summary URL for a load generator: {}/api/runs/1", s.base);
    if let Ok(secs) = std::env::var("HEXBENCH_BENCH_HOLD_S") {
        // Keep the server up for an external load generator (wrk, oha) on the printed URL.
        std::thread::sleep(Duration::from_secs(secs.parse().unwrap_or(30)));
    }
}

/// Every read and export of a run that holds no samples (or only a few: a job e-stopped right
/// after it started) answers 200 with an empty-but-valid body, or a 4xx that says why; the
/// job records why and when in the run it ended.
#[test]
fn an_estopped_run_answers_every_read_and_its_job_says_why() {
    let s = start(&["--sim-benches", "1"], &[]);
    let id = s.submit(&case(1)["job"])["id"].as_i64().unwrap();
    let t = Instant::now();
    while s.get_json(&format!("/api/jobs/{id}"))["state"] != "running" {
        assert!(t.elapsed().as_secs() < 30);
        std::thread::sleep(Duration::from_millis(2));
    }
    let r = s.post("/api/estop", &json!({}));
    assert_eq!(r.status(), 202);
    let j = s.wait(id, 60);
    assert_eq!(j["state"], "cancelled", "{j}");
    assert_eq!(j["end_reason"], "estop", "{j}");
    let run_id = j["run_id"].as_i64().unwrap();
    let run = s.get_json(&format!("/api/runs/{run_id}"));
    let n = run["samples"].as_i64().unwrap();
    let fs = run["sample_rate_hz"].as_f64().unwrap();
    eprintln!("e-stopped run: {n} samples");
    assert!(n < 90001 && run["completed"] == false, "{run}");
    assert_eq!(j["end_run_time_s"].as_f64().unwrap(), n as f64 / fs, "{j}");
    for p in [
        format!("/api/runs/{run_id}/signals"),
        format!("/api/runs/{run_id}/signals?decimate=10"),
        format!("/api/runs/{run_id}/signals?format=csv"),
        format!("/api/runs/{run_id}/signals?format=csv&decimate=7"),
        format!("/api/runs/{run_id}/spectra"),
        format!("/api/runs/{run_id}/findings"),
        format!("/api/runs/{run_id}/envelope"),
        format!("/api/runs/{run_id}/export?format=json"),
        format!("/api/runs/{run_id}/export?format=csv"),
        format!("/api/runs/{run_id}/export?format=uff58"),
        format!("/api/runs/{run_id}/spectrogram?channel=z"),
        format!("/api/runs/{run_id}/compare/{run_id}"),
    ] {
        let r = s.get(&p);
        let status = r.status().as_u16();
        let body = r.text().unwrap();
        assert!(status == 200 || (400..500).contains(&status), "GET {p}: {status} {body}");
        if status == 200 {
            if p.contains("csv") {
                let header = body.lines().next().unwrap_or_default();
                assert!(header.starts_with("time_s,") && header.contains("leg_1[m]"), "GET {p}: {body:.200}");
                assert!(body.lines().count() <= n as usize + 1, "GET {p}");
            } else {
                serde_json::from_str::<Value>(&body).unwrap_or_else(|e| panic!("GET {p}: {e}: {body:.200}"));
            }
        } else {
            let e: Value = serde_json::from_str(&body).unwrap();
            assert!(e["message"].as_str().is_some_and(|m| !m.is_empty()), "GET {p}: {body}");
            eprintln!("GET {p}: {status} {}", e["message"]);
        }
    }
    // The UFF58 export of a run without spectra says why.
    let r = s.get(&format!("/api/runs/{run_id}/export?format=uff58"));
    assert_eq!(r.status(), 409);
    assert!(r.json::<Value>().unwrap()["message"].as_str().unwrap().contains("estop"));
    // A cancel request and a finished job say so too.
    let id2 = s.submit(&short_job(4.0))["id"].as_i64().unwrap();
    let id3 = s.submit(&short_job(4.0))["id"].as_i64().unwrap();
    let r = s.post(&format!("/api/jobs/{id3}/cancel"), &json!({}));
    assert_eq!(r.status(), 200);
    let j3 = s.get_json(&format!("/api/jobs/{id3}"));
    assert_eq!((j3["end_reason"].as_str(), j3["end_run_time_s"].as_f64()), (Some("cancel"), None), "{j3}");
    let j2 = s.wait(id2, 120);
    assert_eq!((j2["state"].as_str(), j2["end_reason"].as_str()), (Some("succeeded"), Some("completed")), "{j2}");
    assert_eq!(j2["end_run_time_s"].as_f64().unwrap(), 4001.0 / 1000.0, "{j2}");
}
