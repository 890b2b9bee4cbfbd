//! End-to-end tests of the bench link: `hexbench serve` drives `hexbench controller` (the
//! virtual real-time controller) over loopback TCP, and the fault cases of docs/PROTOCOL.md.
//!
//! Build the binary first: `cargo build --bin hexbench && cargo test -p hexbench-tests --test link`
//! (or name another build with `HEXBENCH_BIN`). Sweeps are short and the controller runs faster
//! than real time (`--speed`), so each test takes seconds.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use reqwest::blocking::Client;
use serde_json::{Value, json};

#[path = "../common/mod.rs"]
mod common;
use common::{bin, wait_listening};

/// A child process killed on drop; its first `listening on ADDR` line gives the address.
struct Proc {
    child: Child,
    addr: String,
    log: PathBuf,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Proc {
    fn spawn(args: &[&str], log: PathBuf) -> Proc {
        let err = std::fs::File::create(&log).unwrap();
        let mut cmd = Command::new(bin());
        cmd.args(args).env_remove("HEXBENCH_TOKEN").env_remove("HEXBENCH_CONFIG").env_remove("HEXBENCH_ADDR");
        let mut child = cmd.stdout(Stdio::piped()).stderr(err).spawn().unwrap();
        let Some(addr) = wait_listening(&mut child) else {
            panic!("{args:?} exited before listening: {:?}\n{}", child.wait(), std::fs::read_to_string(&log).unwrap_or_default())
        };
        Proc { child, addr, log }
    }

    fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits until the log holds `needle`.
    fn wait_log(&self, needle: &str, timeout_s: u64) -> String {
        let t = Instant::now();
        loop {
            let l = self.log_text();
            if l.contains(needle) {
                return l;
            }
            assert!(t.elapsed().as_secs() < timeout_s, "`{needle}` not in the log within {timeout_s} s:\n{l}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

struct Rig {
    dir: tempfile::TempDir,
    ctl: Proc,
    srv: Proc,
}

fn controller(dir: &Path, extra: &[&str]) -> Proc {
    let mut args = vec!["controller", "--listen", "127.0.0.1:0", "--window", "20000", "--heartbeat-timeout-ms", "1500"];
    args.extend_from_slice(extra);
    Proc::spawn(&args, dir.join(format!("controller-{}.log", std::process::id() as u64 * 1000 + rand_suffix())))
}

fn rand_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static N: AtomicU64 = AtomicU64::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

fn serve(dir: &Path, ctl_addr: &str) -> Proc {
    let db = dir.join("hexbench.db");
    let bench = format!("rig={ctl_addr}");
    Proc::spawn(
        &["serve", "--addr", "127.0.0.1:0", "--db", db.to_str().unwrap(), "--bench", &bench, "--sim-benches", "1"],
        dir.join(format!("serve-{}.log", rand_suffix())),
    )
}

fn rig(ctl_args: &[&str]) -> Rig {
    let dir = tempfile::tempdir().unwrap();
    let ctl = controller(dir.path(), ctl_args);
    let srv = serve(dir.path(), &ctl.addr);
    Rig { dir, ctl, srv }
}

fn client() -> Client {
    Client::builder().timeout(Duration::from_secs(60)).build().unwrap()
}

impl Rig {
    fn url(&self, p: &str) -> String {
        format!("{}{p}", self.srv.addr)
    }
    fn get(&self, p: &str) -> Value {
        let r = client().get(self.url(p)).send().unwrap();
        assert_eq!(r.status(), 200, "GET {p}");
        r.json().unwrap()
    }
    fn post(&self, p: &str, body: &Value) -> (u16, Value) {
        let r = client().post(self.url(p)).json(body).send().unwrap();
        (r.status().as_u16(), r.json().unwrap_or(Value::Null))
    }
    fn bench_id(&self, name: &str) -> i64 {
        self.get("/api/benches").as_array().unwrap().iter().find(|b| b["name"] == name).unwrap()["id"].as_i64().unwrap()
    }
    fn submit(&self, job: &Value, bench: Option<i64>) -> i64 {
        let (st, j) = self.post("/api/jobs", &json!({"job": job, "bench_id": bench}));
        assert_eq!(st, 201, "{j}");
        j["id"].as_i64().unwrap()
    }
    fn wait(&self, id: i64, timeout_s: u64) -> Value {
        let t = Instant::now();
        loop {
            let j = self.get(&format!("/api/jobs/{id}"));
            if ["succeeded", "failed", "cancelled"].contains(&j["state"].as_str().unwrap()) {
                return j;
            }
            assert!(t.elapsed().as_secs() < timeout_s, "job {id} not done: {j}\n{}", self.srv.log_text());
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    /// Waits until job `id` is running with at least `frac` of its bench run done (the
    /// reported progress averages the bench run and the rigid twin, which is quick).
    fn wait_progress(&self, id: i64, frac: f64) {
        let frac = 0.95 * 0.5 * (frac + 1.0);
        let t = Instant::now();
        loop {
            let j = self.get(&format!("/api/jobs/{id}"));
            assert_ne!(j["state"], "succeeded", "finished before the fault could be injected");
            if j["state"] == "running" && j["progress"].as_f64().unwrap() >= frac {
                return;
            }
            assert!(t.elapsed().as_secs() < 60, "job {id} never reached {frac}: {j}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Seed 001's config 1 with a shortened sweep (6..16 Hz over `duration_s`).
fn config1(duration_s: f64) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/seed001-config1.json");
    let mut j = serde_json::from_str::<Value>(&std::fs::read_to_string(p).unwrap()).unwrap()["job"].clone();
    j["excitation"]["start_hz"] = json!(6.0);
    j["excitation"]["end_hz"] = json!(16.0);
    j["excitation"]["duration_s"] = json!(duration_s);
    j["excitation"]["fade_in_s"] = json!(0.5);
    j["excitation"]["fade_out_s"] = json!(0.5);
    j
}

fn findings(r: &Rig, job: &Value) -> Vec<f64> {
    let run = job["run_id"].as_i64().unwrap();
    r.get(&format!("/api/runs/{run}/findings")).as_array().unwrap().iter().map(|f| f["frequency_hz"].as_f64().unwrap()).collect()
}

/// Asserts a failed job kept its partial samples, marked incomplete, and recorded why
/// (`end_reason`) and when in the run (`end_run_time_s`) it ended.
fn partial_run(r: &Rig, job: &Value, reason: &str) -> i64 {
    let run_id = job["run_id"].as_i64().unwrap_or_else(|| panic!("no partial run stored: {job}"));
    let run = r.get(&format!("/api/runs/{run_id}"));
    assert_eq!(job["end_reason"], reason, "{job}");
    let t = run["samples"].as_f64().unwrap() / run["sample_rate_hz"].as_f64().unwrap();
    assert_eq!(job["end_run_time_s"].as_f64(), Some(t), "{job}");
    assert_eq!(run["completed"], false, "{run}");
    assert_eq!(run["summary"]["failure"], job["error"], "the run carries the reason");
    assert_eq!(run["summary"]["driver"], "network");
    let n = run["samples"].as_i64().unwrap();
    assert!(n > 0, "{run}");
    n
}

#[test]
fn config1_over_the_link_matches_the_in_process_run() {
    let r = rig(&["--speed", "20"]);
    let net = r.bench_id("rig");
    let job = config1(12.0);
    let a = r.submit(&job, None);
    let b = r.submit(&job, Some(net));
    let (ja, jb) = (r.wait(a, 120), r.wait(b, 120));
    assert_eq!(ja["state"], "succeeded", "{ja}");
    assert_eq!(jb["state"], "succeeded", "{jb}\n{}", r.ctl.log_text());
    assert_eq!(jb["bench_driver"], "network");
    assert_eq!(ja["bench_driver"], "in_process");
    assert_eq!(ja["verdict"], "loose_part");
    assert_eq!(jb["verdict"], ja["verdict"]);
    let (fa, fb) = (findings(&r, &ja), findings(&r, &jb));
    assert_eq!(fa.len(), fb.len(), "{fa:?} vs {fb:?}");
    for (x, y) in fa.iter().zip(&fb) {
        assert!((x - y).abs() <= 0.01 * x, "in-process {x} Hz, over the link {y} Hz");
    }
    assert!((fb[0] - 11.0).abs() <= 0.02 * 11.0, "{fb:?}");
    let run = r.get(&format!("/api/runs/{}", jb["run_id"]));
    assert_eq!(run["completed"], true);
    assert_eq!(run["samples"], 12001);
    // The controller runs the same simulation with the job's seed: the samples that crossed
    // the link are the in-process ones, bit for bit.
    let sig = |j: &Value| r.get(&format!("/api/runs/{}/signals?channels=leg_1,pressure_3,z", j["run_id"]));
    let (sa, sb) = (sig(&ja), sig(&jb));
    for (ca, cb) in sa["channels"].as_array().unwrap().iter().zip(sb["channels"].as_array().unwrap()) {
        assert_eq!(ca["samples"].as_array().unwrap().len(), 12001);
        assert_eq!(ca["samples"], cb["samples"], "{}", ca["name"]);
    }
}

/// A confirmation measurement runs on the job's own bench: over the link, its narrow sweep
/// crosses to the controller after the first, and its samples are the in-process ones, bit for
/// bit (the same spec and seed).
#[test]
fn a_confirmation_sweep_runs_over_the_link_like_in_process() {
    let r = rig(&["--speed", "20"]);
    let net = r.bench_id("rig");
    let mut job = config1(12.0);
    job["confirm"] = json!("always");
    let a = r.submit(&job, None);
    let b = r.submit(&job, Some(net));
    let (ja, jb) = (r.wait(a, 120), r.wait(b, 120));
    assert_eq!(jb["state"], "succeeded", "{jb}\n{}", r.ctl.log_text());
    assert_eq!((ja["verdict"].as_str(), jb["verdict"].as_str()), (Some("loose_part"), Some("loose_part")));
    let confirmations = |j: &Value| r.get(&format!("/api/runs/{}/confirmations", j["run_id"]));
    let (ca, cb) = (confirmations(&ja), confirmations(&jb));
    assert_eq!(cb.as_array().unwrap().len(), 1, "{cb}");
    assert_eq!((cb[0]["measured"].as_bool(), cb[0]["confirmed"].as_bool()), (Some(true), Some(true)), "{cb}");
    assert_eq!(cb[0]["confirmation"]["reasons"], json!(["always"]));
    assert_eq!(ca[0]["spec"], cb[0]["spec"]);
    assert_eq!(ca[0]["confirmation"], cb[0]["confirmation"]);
    let sig = |j: &Value| r.get(&format!("/api/runs/{}/confirmations/0/signals", j["run_id"]));
    let (sa, sb) = (sig(&ja), sig(&jb));
    let n = cb[0]["samples"].as_u64().unwrap() as usize;
    assert!(n > 20_000, "{cb}");
    for (x, y) in sa["channels"].as_array().unwrap().iter().zip(sb["channels"].as_array().unwrap()) {
        assert_eq!(x["samples"].as_array().unwrap().len(), n);
        assert_eq!(x["samples"], y["samples"], "{}", x["name"]);
    }
    let run = r.get(&format!("/api/runs/{}", jb["run_id"]));
    assert_eq!((run["samples"].as_i64(), run["summary"]["driver"].as_str()), (Some(12001), Some("network")));
}

#[test]
fn a_killed_controller_fails_the_job_keeps_the_samples_and_the_service_serves_on() {
    let mut r = rig(&["--speed", "4"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    r.wait_progress(id, 0.2);
    r.ctl.child.kill().unwrap();
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "failed");
    let e = j["error"].as_str().unwrap();
    assert!(e.starts_with("bench link lost at t = ") && e.contains("closed the connection"), "{e}");
    partial_run(&r, &j, "link_loss");
    // Other jobs still run.
    let other = r.submit(&config1(4.0), None);
    assert_eq!(r.wait(other, 60)["state"], "succeeded");
}

#[test]
fn a_stalled_controller_times_out_and_goes_safe_by_itself() {
    let r = rig(&["--speed", "4", "--inject", "stall@3000"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "failed");
    let e = j["error"].as_str().unwrap();
    assert!(e.starts_with("bench link lost at t = ") && e.contains("heartbeat timeout"), "{e}");
    let n = partial_run(&r, &j, "link_loss");
    assert!((2000..=3001).contains(&n), "{n} samples");
    // The service closed the link: the controller ramps down and reports its safe state.
    r.ctl.wait_log("safe state", 20);
}

#[test]
fn a_garbage_frame_closes_the_link_with_a_logged_reason() {
    let r = rig(&["--speed", "4", "--inject", "garbage@2000"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "failed");
    let e = j["error"].as_str().unwrap();
    assert!(e.contains("malformed frame from the controller"), "{e}");
    partial_run(&r, &j, "link_loss");
    r.srv.wait_log("malformed frame", 5);
    r.ctl.wait_log("safe state", 20);
}

#[test]
fn a_wrong_protocol_version_is_refused_on_both_sides() {
    // The controller answers with version 2: the service refuses the bench.
    let r = rig(&["--inject", "version"]);
    let id = r.submit(&config1(4.0), Some(r.bench_id("rig")));
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "failed");
    assert!(j["error"].as_str().unwrap().contains("protocol version mismatch"), "{j}");
    assert!(j["run_id"].is_null(), "nothing ran, nothing stored: {j}");

    // A host speaking version 2 gets an ERROR frame (code 1) and a closed connection; the
    // controller logs why and serves the next host.
    let dir = tempfile::tempdir().unwrap();
    let ctl = controller(dir.path(), &[]);
    let mut s = TcpStream::connect(&ctl.addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let client = b"test";
    let mut hello = vec![b'H', b'B', 2, 0x01];
    hello.extend_from_slice(&((client.len() + 2) as u32).to_le_bytes());
    hello.extend_from_slice(&(client.len() as u16).to_le_bytes());
    hello.extend_from_slice(client);
    s.write_all(&hello).unwrap();
    let mut got = Vec::new();
    let _ = s.read_to_end(&mut got);
    assert!(got.len() >= 10, "{got:?}");
    assert_eq!(&got[..2], b"HB");
    assert_eq!(got[3], 0x7F, "an ERROR frame");
    assert_eq!(u16::from_le_bytes([got[8], got[9]]), 1, "code 1: version mismatch");
    ctl.wait_log("protocol version 2", 5);
    // Garbage instead of a handshake: closed, logged, no crash.
    let mut s = TcpStream::connect(&ctl.addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(b"GET / HTTP/1.1\r\n\r\n").unwrap();
    let mut got = Vec::new();
    let _ = s.read_to_end(&mut got);
    ctl.wait_log("bad magic", 5);
    // A host that says HELLO (version 1) and then goes silent with the socket open: the
    // controller's own watchdog ends the session after its heartbeat timeout (1.5 s here).
    let mut s = TcpStream::connect(&ctl.addr).unwrap();
    hello[2] = 1;
    s.write_all(&hello).unwrap();
    let t = Instant::now();
    ctl.wait_log("heartbeat timeout", 10);
    assert!(t.elapsed() >= Duration::from_millis(1400), "{:?}", t.elapsed());
    drop(s);
    // Still serving: a whole job runs on it.
    let srv = serve(dir.path(), &ctl.addr);
    let rr = Rig { dir, ctl, srv };
    let id = rr.submit(&config1(3.0), Some(rr.bench_id("rig")));
    assert_eq!(rr.wait(id, 60)["state"], "succeeded");
}

#[test]
fn a_service_restart_mid_run_requeues_the_job_and_the_controller_goes_safe() {
    let mut r = rig(&["--speed", "3"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    r.wait_progress(id, 0.15);
    r.srv.child.kill().unwrap();
    let _ = r.srv.child.wait();
    r.ctl.wait_log("safe state", 20);
    // Restart on the same database: the interrupted job is re-queued once and runs again.
    r.srv = serve(r.dir.path(), &r.ctl.addr);
    let j = r.wait(id, 60);
    assert_eq!(j["state"], "succeeded", "{j}");
    assert_eq!(j["attempts"], 2);
    assert_eq!(j["interruptions"], 1);
}

#[test]
fn emergency_stop_ramps_down_and_fails_the_job() {
    let r = rig(&["--speed", "3"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    r.wait_progress(id, 0.1);
    let (st, body) = r.post("/api/estop", &json!({}));
    assert_eq!(st, 202);
    assert_eq!(body["stopped_jobs"], json!([id]));
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "failed");
    assert!(j["error"].as_str().unwrap().contains("emergency stop"), "{j}");
    partial_run(&r, &j, "estop");
    r.ctl.wait_log("EmergencyStop", 5);
    let (st, body) = r.post("/api/estop", &json!({}));
    assert_eq!((st, body["stopped_jobs"].clone()), (202, json!([])));
    let doc = r.get("/api/openapi.json");
    for p in ["/api/estop", "/api/benches/{id}/estop"] {
        assert!(doc["paths"][p]["post"].is_object(), "{p} in the OpenAPI document");
    }
    assert!(doc["paths"]["/api/benches"]["post"].is_object());
}

#[test]
fn an_abort_limit_trips_in_the_controller_and_the_job_fails_with_the_reason() {
    let r = rig(&["--speed", "10"]);
    let (st, b) = r.post(
        "/api/benches",
        &json!({"name": "tight", "driver": "network", "addr": r.ctl.addr, "abort": {"tracking_error_m": 0.0001, "ramp_s": 0.5, "link_timeout_ms": 3000}}),
    );
    assert_eq!(st, 201, "{b}");
    assert_eq!(b["kind"], "physical");
    let (st, e) = r.post("/api/benches", &json!({"name": "x", "driver": "network", "addr": "nowhere"}));
    assert_eq!((st, e["field"].as_str()), (422, Some("addr")));
    let (st, e) = r.post("/api/benches", &json!({"name": "x", "driver": "network", "addr": "h:1", "abort": {"ramp_s": 0}}));
    assert_eq!((st, e["field"].as_str()), (422, Some("abort.ramp_s")));
    let id = r.submit(&config1(6.0), Some(b["id"].as_i64().unwrap()));
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "failed");
    let e = j["error"].as_str().unwrap();
    assert!(e.contains("tracking error"), "{e}");
    partial_run(&r, &j, "abort_limit");
}

#[test]
fn an_electric_bench_runs_over_the_link_like_in_process() {
    let r = rig(&["--speed", "20", "--bench", "electric"]);
    // The pneumatic `rig` from --bench refuses an electric job; a bench registered as electric takes it.
    let job: Value = serde_json::from_str(
        r#"{"bench": {"model": "electric"}, "payload": {"mass_kg": 5},
            "excitation": {"type": "sweep", "dofs": {"z": 1}, "law": "linear", "start_hz": 1, "end_hz": 10, "duration_s": 3,
                           "amplitude": {"displacement": 0.000002}, "fade_in_s": 0.2, "fade_out_s": 0.2}, "seed": 3}"#,
    )
    .unwrap();
    let (st, e) = r.post("/api/jobs", &json!({"job": job, "bench_id": r.bench_id("rig")}));
    assert_eq!((st, e["field"].as_str()), (422, Some("bench_id")), "{e}");
    let (st, b) = r.post("/api/benches", &json!({"name": "erig", "driver": "network", "addr": r.ctl.addr, "model": "electric"}));
    assert_eq!(st, 201, "{b}");
    let a = r.submit(&job, None);
    let n = r.submit(&job, Some(b["id"].as_i64().unwrap()));
    let (ja, jn) = (r.wait(a, 60), r.wait(n, 60));
    assert_eq!(ja["state"], "succeeded", "{ja}");
    assert_eq!(jn["state"], "succeeded", "{jn}\n{}", r.ctl.log_text());
    assert_eq!(jn["verdict"], ja["verdict"]);
    let run = r.get(&format!("/api/runs/{}", jn["run_id"]));
    assert_eq!((run["completed"].clone(), run["samples"].clone()), (json!(true), json!(3001)));
}

#[test]
fn cancelling_a_networked_job_stops_the_bench_and_keeps_the_samples() {
    let r = rig(&["--speed", "3"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    r.wait_progress(id, 0.1);
    let (st, _) = r.post(&format!("/api/jobs/{id}/cancel"), &json!({}));
    assert_eq!(st, 202);
    let j = r.wait(id, 30);
    assert_eq!(j["state"], "cancelled", "{j}");
    let run = r.get(&format!("/api/runs/{}", j["run_id"]));
    assert_eq!(run["completed"], false);
    assert!(run["samples"].as_i64().unwrap() > 0);
    r.ctl.wait_log("StopRequested", 5);
}

#[test]
fn bad_controller_flags_exit_2_with_the_reason() {
    for (args, needle) in [
        (vec!["controller", "--listen", "127.0.0.1:0", "--speed", "0"], "--speed"),
        (vec!["controller", "--listen", "not-an-address"], "--listen"),
        (vec!["controller", "--listen", "127.0.0.1:0", "--inject", "boom"], "--inject"),
    ] {
        let out = Command::new(bin()).args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A link lost at the first sample leaves a run of one sample (or none): the job says why and
/// when, and every read and export of the run answers 200 with a valid body or a 4xx that
/// says why, never a 5xx.
#[test]
fn a_link_lost_at_the_first_sample_leaves_a_run_that_answers_every_read() {
    let r = rig(&["--speed", "4", "--inject", "garbage@0"]);
    let id = r.submit(&config1(12.0), Some(r.bench_id("rig")));
    let j = r.wait(id, 30);
    assert_eq!((j["state"].as_str(), j["end_reason"].as_str()), (Some("failed"), Some("link_loss")), "{j}");
    let run_id = j["run_id"].as_i64().unwrap();
    let run = r.get(&format!("/api/runs/{run_id}"));
    let n = run["samples"].as_i64().unwrap();
    assert!(n <= 1, "{run}");
    assert_eq!(j["end_run_time_s"].as_f64(), Some(n as f64 / 1000.0), "{j}");
    for p in
        ["signals", "signals?decimate=10&method=minmax", "signals?format=csv", "spectra", "findings", "envelope", "spectrogram?channel=z"]
            .iter()
            .map(|p| format!("/api/runs/{run_id}/{p}"))
            .chain(["json", "csv", "uff58"].iter().map(|f| format!("/api/runs/{run_id}/export?format={f}")))
            .chain([format!("/api/runs/{run_id}/compare/{run_id}")])
    {
        let resp = client().get(r.url(&p)).send().unwrap();
        let status = resp.status().as_u16();
        let body = resp.text().unwrap();
        assert!(status < 500, "GET {p}: {status} {body}");
        if status >= 400 {
            let e: Value = serde_json::from_str(&body).unwrap();
            assert!(e["message"].as_str().is_some_and(|m| !m.is_empty()), "GET {p}: {body}");
        }
        eprintln!("GET {p}: {status} {}", &body[..body.len().min(120)]);
    }
}
