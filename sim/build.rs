//! Captures the source commit for `provenance.json` as `PVFC_COMMIT`: `git describe
//! --always --dirty` of the repository this crate sits in, else `git rev-parse HEAD`, else
//! `unknown` (no git, no repository: a build from a tarball). Never fails the build.
//!
//! Reruns when the repository's HEAD, the branch it points at or the packed refs change
//! (a commit, a checkout), and when this crate's sources change; the `-dirty` mark is as
//! of the last of those.

use std::path::Path;
use std::process::Command;

/// The trimmed stdout of `git ARGS` run in `dir`, when git ran, succeeded and printed
/// something.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8(out.stdout).ok()?;
    let text = text.trim();
    (!text.is_empty()).then(|| text.to_string())
}

fn main() {
    let dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| ".".into());
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src");
    // HEAD, the branch's ref and packed-refs, where they are (a worktree keeps its HEAD
    // apart from the shared refs; `--git-path` finds each).
    let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
    if let Some(branch) = git(&dir, &["symbolic-ref", "-q", "HEAD"]) {
        watched.push(branch);
    }
    for name in watched {
        // Printed relative to `dir` unless absolute (a worktree's shared refs).
        if let Some(path) = git(&dir, &["rev-parse", "--git-path", &name]).map(|p| dir.join(p))
            && path.exists()
        {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
    let commit = git(&dir, &["describe", "--always", "--dirty"])
        .or_else(|| git(&dir, &["rev-parse", "HEAD"]))
        .filter(|c| !c.contains(['\n', '\r']))
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=PVFC_COMMIT={commit}");
}
