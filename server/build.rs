//! Build script: the software version's git commit, and the fault catalog embedded in the binary.
//!
//! - `HEXBENCH_GIT_COMMIT`: `git rev-parse --short HEAD`, or `unknown` when git or the
//!   repository is absent (a build from a tarball must not fail).
//! - `$OUT_DIR/catalog.rs`: `CATALOG: &[(&str, &str)]`, the (name, text) of every
//!   `tests/faults/*.json`, sorted by name, included with `include_str!` (empty, with a
//!   warning, when the folder is missing).

use std::path::{Path, PathBuf};
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_owned();
    (!s.is_empty()).then_some(s)
}

fn main() {
    let commit = git(&["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=HEXBENCH_GIT_COMMIT={commit}");
    // Rebuild when HEAD moves (a checkout or a commit on the current branch).
    for p in [
        git(&["rev-parse", "--git-path", "HEAD"]),
        git(&["rev-parse", "--symbolic-full-name", "HEAD"]).and_then(|r| git(&["rev-parse", "--git-path", &r])),
    ]
    .into_iter()
    .flatten()
    {
        let p = PathBuf::from(p);
        if p.exists() {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
    if let Some(p) = git(&["rev-parse", "--git-path", "packed-refs"]).map(PathBuf::from).filter(|p| p.exists()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }

    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let dir = manifest.join("..").join("tests").join("faults");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut cases: Vec<(String, PathBuf)> = Vec::new();
    match std::fs::read_dir(&dir) {
        Ok(entries) => {
            for e in entries.flatten() {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "json")
                    && let Some(stem) = p.file_stem().and_then(|s| s.to_str())
                {
                    println!("cargo:rerun-if-changed={}", p.display());
                    cases.push((stem.to_owned(), p.canonicalize().unwrap_or(p.clone())));
                }
            }
        }
        Err(e) => println!("cargo:warning=no fault catalog embedded ({}: {e})", dir.display()),
    }
    cases.sort();
    let mut src = String::from(
        "/// The embedded fault catalog: (case name, case file text), sorted by name.\npub static CATALOG: &[(&str, &str)] = &[\n",
    );
    for (name, path) in &cases {
        src.push_str(&format!("    ({name:?}, include_str!({:?})),\n", path.display().to_string()));
    }
    src.push_str("];\n");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default()).join("catalog.rs");
    if let Err(e) = std::fs::write(&out, src) {
        panic!("writing {}: {e}", Path::new(&out).display());
    }
}
