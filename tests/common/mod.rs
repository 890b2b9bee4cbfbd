//! Helpers shared by the test binaries that run the real `hexbench` binary (e2e, link,
//! browser); each includes this file with `#[path = "../common/mod.rs"] mod common;`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Child;

/// The `hexbench` binary: `HEXBENCH_BIN`, or the one beside this test binary's `deps/` folder
/// (`cargo build --bin hexbench` must have run first).
pub fn bin() -> PathBuf {
    if let Some(b) = std::env::var_os("HEXBENCH_BIN") {
        return PathBuf::from(b);
    }
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let bin = dir.join(format!("hexbench{}", std::env::consts::EXE_SUFFIX));
    assert!(bin.exists(), "{} is missing: run `cargo build --bin hexbench` before these tests", bin.display());
    bin
}

/// Reads a child's piped stdout up to its `listening on ADDR` line and returns `ADDR` (`None`
/// when the child ends first); the rest of its stdout is drained on a thread.
pub fn wait_listening(child: &mut Child) -> Option<String> {
    let mut lines = BufReader::new(child.stdout.take()?).lines();
    let addr = loop {
        match lines.next() {
            Some(Ok(l)) => {
                if let Some(a) = l.strip_prefix("listening on ") {
                    break a.trim().to_owned();
                }
            }
            _ => return None,
        }
    };
    std::thread::spawn(move || for _ in lines {});
    Some(addr)
}

/// The store the e2e tests run the service on: SQLite files (the default), or PostgreSQL when
/// `HEXBENCH_TEST_STORE=postgres` (scripts/test.sh's second pass), on the server
/// `HEXBENCH_TEST_PG` names (a superuser URL; scripts/pg-cluster.sh starts one).
#[allow(dead_code)]
pub fn on_postgres() -> bool {
    match std::env::var("HEXBENCH_TEST_STORE").as_deref() {
        Ok("postgres") => true,
        Ok("sqlite") | Err(_) => false,
        Ok(other) => panic!("HEXBENCH_TEST_STORE must be `sqlite` or `postgres`, got `{other}`"),
    }
}

/// The PostgreSQL server's URL. Without one a PostgreSQL test fails with the reason (it never
/// skips silently).
#[allow(dead_code)]
pub fn pg_url() -> String {
    std::env::var("HEXBENCH_TEST_PG").unwrap_or_else(|_| {
        panic!("HEXBENCH_TEST_PG is not set: this test needs a PostgreSQL server (scripts/test.sh starts one with scripts/pg-cluster.sh)")
    })
}

/// A fresh, empty PostgreSQL database (`CREATE DATABASE`, through `psql`) on the test server;
/// returns its URL.
#[allow(dead_code)]
pub fn fresh_pg_database() -> String {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let admin = pg_url();
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
    let name = format!("hb_{}_{}_{nanos}", std::process::id(), N.fetch_add(1, Ordering::Relaxed));
    let psql = std::env::var("HEXBENCH_TEST_PSQL").unwrap_or_else(|_| "psql".into());
    let out = std::process::Command::new(&psql)
        .args(["-X", "-q", "-v", "ON_ERROR_STOP=1", "-d", &admin, "-c", &format!("CREATE DATABASE {name}")])
        .output()
        .unwrap_or_else(|e| panic!("{psql} (the PostgreSQL client, for CREATE DATABASE): {e}"));
    assert!(out.status.success(), "CREATE DATABASE {name}: {}", String::from_utf8_lossy(&out.stderr));
    let (base, _) = admin.rsplit_once('/').expect("HEXBENCH_TEST_PG ends in /DATABASE");
    format!("{base}/{name}")
}

/// What `--db` gets for a test's SQLite file `path`: the path itself, or on PostgreSQL a fresh
/// database made the first time a path is seen (so that a restart on the same path finds the
/// same database).
#[allow(dead_code)]
pub fn store_arg(path: &Path) -> std::ffi::OsString {
    use std::collections::HashMap;
    use std::sync::Mutex;
    static DATABASES: Mutex<Option<HashMap<PathBuf, String>>> = Mutex::new(None);
    if !on_postgres() {
        return path.as_os_str().to_owned();
    }
    let mut map = DATABASES.lock().unwrap_or_else(|e| e.into_inner());
    map.get_or_insert_with(HashMap::new).entry(path.to_owned()).or_insert_with(fresh_pg_database).clone().into()
}
