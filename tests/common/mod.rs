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
