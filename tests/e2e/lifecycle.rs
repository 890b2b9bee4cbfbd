//! Issue 19, point 8: faults that must leave no job stuck. A graceful shutdown (SIGTERM) gives
//! running jobs a bounded grace, then marks them `interrupted` to resume after the restart; a
//! full disk under the database fails the job with the reason instead of stranding it; a full
//! queue refuses before the job is validated.

use super::*;

fn sigterm(child: &Child) {
    let st = Command::new("kill").arg("-TERM").arg(child.id().to_string()).status().unwrap();
    assert!(st.success(), "kill -TERM failed");
}

/// Waits for the process to exit by itself; returns whether it did within `timeout_s`.
fn exits_within(child: &mut Child, timeout_s: f64) -> bool {
    let t = Instant::now();
    while t.elapsed().as_secs_f64() < timeout_s {
        if child.try_wait().unwrap().is_some() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

fn wait_state(s: &Server, id: i64, state: &str, timeout_s: u64) -> Value {
    let t = Instant::now();
    loop {
        let j = s.get_json(&format!("/api/jobs/{id}"));
        if j["state"] == state {
            return j;
        }
        assert!(t.elapsed().as_secs() < timeout_s, "job {id} never {state}: {j}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// SIGTERM with a grace long enough: the running job finishes and is stored, a submission
/// meanwhile gets 503 `shutting_down`, the queued job does not start and runs after the
/// restart.
#[test]
fn sigterm_lets_the_running_job_finish_and_keeps_the_queued_one() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("hexbench.db");
    let (child, base) = spawn(&db, &["--sim-benches", "1", "--shutdown-grace-s", "120"], &[]);
    let mut s = Server { child, base, db: db.clone(), _dir: None };
    let running = s.submit(&case(1)["job"])["id"].as_i64().unwrap();
    let queued = s.submit(&short_job(6.0))["id"].as_i64().unwrap();
    wait_state(&s, running, "running", 30);
    sigterm(&s.child);
    // Draining: health says so, and new jobs are refused with a reason and Retry-After.
    let t = Instant::now();
    while s.get_json("/healthz")["status"] != "draining" {
        assert!(t.elapsed().as_secs() < 10, "healthz never said draining");
        std::thread::sleep(Duration::from_millis(5));
    }
    let r = s.post("/api/jobs", &json!({ "job": short_job(6.0) }));
    assert_eq!(r.status(), 503);
    assert!(r.headers()["retry-after"].to_str().unwrap().parse::<u64>().unwrap() > 0);
    assert_eq!(r.json::<Value>().unwrap()["error"], "shutting_down");
    assert!(exits_within(&mut s.child, 120.0), "the server did not exit after its running job finished");

    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let s = Server { child, base, db, _dir: Some(dir) };
    let j = s.get_json(&format!("/api/jobs/{running}"));
    assert_eq!((j["state"].as_str(), j["interruptions"].as_i64()), (Some("succeeded"), Some(0)), "{j}");
    assert_eq!(j["verdict"], "loose_part");
    let q = s.wait(queued, 120);
    assert_eq!((q["state"].as_str(), q["attempts"].as_i64()), (Some("succeeded"), Some(1)), "{q}");
}

/// SIGTERM with no grace: the server exits at once, the running job is `interrupted` (visible
/// in the API after the restart until a slot takes it), then resumes and succeeds.
#[test]
fn sigterm_past_the_grace_interrupts_and_the_job_resumes_after_restart() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("hexbench.db");
    let (child, base) = spawn(&db, &["--sim-benches", "1", "--shutdown-grace-s", "0"], &[]);
    let mut s = Server { child, base, db: db.clone(), _dir: None };
    let mut long = case(1)["job"].clone();
    long["excitation"]["duration_s"] = json!(240.0); // long enough to be caught running
    let running = s.submit(&long)["id"].as_i64().unwrap();
    let other = s.submit(&short_job(6.0))["id"].as_i64().unwrap();
    wait_state(&s, running, "running", 30);
    std::thread::sleep(Duration::from_millis(100));
    sigterm(&s.child);
    assert!(exits_within(&mut s.child, 10.0), "the server did not exit within its grace");

    // Restarted with no free slot for a moment: the pool of 1 takes the interrupted job first
    // (oldest), the other waits queued.
    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let s = Server { child, base, db, _dir: Some(dir) };
    let j = s.get_json(&format!("/api/jobs/{running}"));
    assert_eq!(j["interruptions"], 1, "{j}");
    assert!(j["state"] == "interrupted" || j["state"] == "running", "{j}");
    assert!(j["run_id"].is_null(), "an interrupted job keeps no run: {j}");
    let listed = s.get_json("/api/jobs?state=interrupted");
    assert!(listed["total"].as_i64().unwrap() <= 1, "{listed}");
    let j = s.wait(running, 300);
    assert_eq!((j["state"].as_str(), j["attempts"].as_i64()), (Some("succeeded"), Some(2)), "{j}");
    assert_eq!(s.wait(other, 120)["state"], "succeeded");
}

/// A full queue answers 429 before the job is validated: a job the validation would refuse
/// (422) gets 429 while the queue is full, and 422 once there is room.
#[test]
fn a_full_queue_refuses_before_validating() {
    let s = start(&["--sim-benches", "1", "--queue-capacity", "1"], &[]);
    let mut long = case(1)["job"].clone();
    long["excitation"]["duration_s"] = json!(240.0);
    let first = s.submit(&long)["id"].as_i64().unwrap();
    wait_state(&s, first, "running", 30);
    let second = s.submit(&long)["id"].as_i64().unwrap(); // fills the queue
    let mut bad = case(1)["job"].clone();
    bad["excitation"]["amplitude"] = json!({ "displacement": 0.5 }); // 0.5 m: far beyond the legs' stroke
    let r = s.post("/api/jobs", &json!({ "job": bad }));
    assert_eq!(r.status(), 429, "{:?}", r.text());
    s.post(&format!("/api/jobs/{second}/cancel"), &json!({}));
    let r = s.post("/api/jobs", &json!({ "job": bad }));
    assert_eq!(r.status(), 422, "{:?}", r.text());
    s.post(&format!("/api/jobs/{first}/cancel"), &json!({}));
}

/// A tmpfs mounted for one test, unmounted when dropped. Needs root (or password-less sudo):
/// the README's test command runs as root in CI; elsewhere the test fails with the reason.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Self {
        std::fs::create_dir_all(dir).unwrap();
        let root = Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
        let mut cmd = if root { Command::new("mount") } else { Command::new("sudo") };
        if !root {
            cmd.args(["-n", "mount"]);
        }
        let out = cmd.args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(dir).output().unwrap();
        assert!(
            out.status.success(),
            "this test fills a small tmpfs and needs root or password-less sudo to mount one: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        Tmpfs(dir.to_owned())
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let root = Command::new("id").arg("-u").output().is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
        let mut cmd = if root { Command::new("umount") } else { Command::new("sudo") };
        if !root {
            cmd.args(["-n", "umount"]);
        }
        let _ = cmd.arg("-l").arg(&self.0).status();
    }
}

/// Fills the file system under `path` with one file until it refuses a byte; returns the file.
fn fill(path: &Path) -> PathBuf {
    use std::io::Write;
    let f = path.join("filler");
    let mut out = std::fs::File::create(&f).unwrap();
    for chunk in [1 << 20, 4096, 1] {
        let buf = vec![0u8; chunk];
        while out.write_all(&buf).is_ok() {}
    }
    let _ = out.flush();
    f
}

/// Issue 19: the database's disk fills while a job runs and is freed a few seconds later. The
/// job must end (failed, with the storage error as its reason), the one queued behind it must
/// run, a submission meanwhile gets 503 `storage_full` (not 500), and nothing is left running.
#[test]
fn a_full_disk_fails_the_job_with_its_reason_and_strands_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let mnt = dir.path().join("mnt");
    let tmpfs = Tmpfs::mount(&mnt, "64m");
    let db = mnt.join("hexbench.db");
    let (child, base) = spawn(&db, &["--sim-benches", "1"], &[]);
    let s = Server { child, base, db: db.clone(), _dir: None };
    let mut long = case(1)["job"].clone();
    long["excitation"]["duration_s"] = json!(120.0);
    let a = s.submit(&long)["id"].as_i64().unwrap();
    let b = s.submit(&short_job(6.0))["id"].as_i64().unwrap();
    wait_state(&s, a, "running", 30);
    let filler = fill(&mnt);
    // Submissions need the disk: refused with a reason, not a 500.
    let r = s.post("/api/jobs", &json!({ "job": short_job(6.0) }));
    assert_eq!(r.status(), 503, "{:?}", r.text());
    assert_eq!(r.json::<Value>().unwrap()["error"], "storage_full");
    // Job a finishes its simulation and cannot store its run; wait for that, then a while.
    let t = Instant::now();
    while s.get_json(&format!("/api/jobs/{a}"))["progress"].as_f64().unwrap_or(0.0) < 0.9 {
        assert!(t.elapsed().as_secs() < 300, "job {a} never got near the end of its simulation");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(5));
    assert_ne!(s.get_json(&format!("/api/jobs/{a}"))["state"], "succeeded");
    std::fs::remove_file(filler).unwrap();
    let ja = s.wait(a, 60);
    assert_eq!(ja["state"], "failed", "{ja}");
    let err = ja["error"].as_str().unwrap_or_default();
    assert!(err.contains("full"), "the reason names the full disk: {ja}");
    let jb = s.wait(b, 120);
    assert_eq!(jb["state"], "succeeded", "{jb}");
    let h = s.get_json("/healthz?integrity=1");
    assert_eq!((h["running"].as_i64(), h["queued"].as_i64()), (Some(0), Some(0)), "{h}");
    assert_eq!(h["integrity_check"], "ok");
    drop(s);
    drop(tmpfs);
}
