//! `hostile.c`, a C program that misuses the interface and its loop (NULLs, zeroed and
//! garbage structs, enum codes out of range, NaN, infinities and huge values in every
//! numeric field, counts that lie, calls after a failed update or out of turn, a reset then
//! an earlier update, sizes past the workspace cap), compiled with gcc against this build's static library under the
//! address and undefined-behaviour sanitizers and run: it checks every code and message
//! itself and must print `ok N`. Without the sanitizers' runtime (a gcc without libasan or
//! libubsan) it is compiled and run without them, and says so.

use std::path::{Path, PathBuf};
use std::process::Command;

/// `libpvfc_capi.a` of this build, beside the test executable (see c_example.rs).
fn static_library() -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its executable");
    let lib = exe.with_file_name("libpvfc_capi.a");
    assert!(lib.is_file(), "{} is missing", lib.display());
    lib
}

fn compile(exe: &Path, sanitizers: &[&str]) -> Result<(), String> {
    let capi = Path::new(env!("CARGO_MANIFEST_DIR"));
    let output = Command::new("gcc")
        .args([
            "-std=c99",
            "-O1",
            "-g",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
        ])
        .args(sanitizers)
        .arg("-I")
        .arg(capi.join("include"))
        .arg(capi.join("tests/hostile.c"))
        .arg(static_library())
        .args(["-lm", "-lpthread", "-ldl", "-o"])
        .arg(exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run gcc (the C interface's tests need it): {e}"));
    if output.status.success() {
        Ok(())
    } else {
        Err(String::from_utf8_lossy(&output.stderr).into_owned())
    }
}

#[test]
fn a_hostile_c_program_gets_a_code_and_a_named_message_for_every_misuse() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("capi-hostile");
    std::fs::create_dir_all(&dir).unwrap();
    let exe = dir.join("hostile");
    let sanitizers = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all"];
    if let Err(e) = compile(&exe, &sanitizers) {
        eprintln!("compiled without sanitizers: gcc refused them:\n{e}");
        compile(&exe, &[]).unwrap_or_else(|e| panic!("gcc hostile.c failed:\n{e}"));
    }
    let output = Command::new(&exe)
        // The Rust standard library's allocations at exit are not leaks of the program.
        .env("ASAN_OPTIONS", "detect_leaks=0")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success() && stdout.starts_with("ok "),
        "hostile.c failed ({}):\n{stdout}\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
}
