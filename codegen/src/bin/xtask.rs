//! `cargo xtask regen [--check] [--skip-export]`
//!
//! Regenerates `generated/` from `derivations/`: runs the CasADi export (Python), then the
//! Rust generator. `--check` writes nothing and fails, naming each stale file, when the
//! checked-in files are not what the derivations and generator produce now.

use std::path::PathBuf;
use std::process::ExitCode;

use codegen::regen::{RegenOptions, regen};

const USAGE: &str = "usage: cargo xtask regen [--check] [--skip-export]

  --check        write nothing; fail naming every stale file
  --skip-export  do not run the Python export; generate Rust from generated/export/*.json";

fn parse(args: &[String]) -> Result<RegenOptions, String> {
    let mut options = RegenOptions::default();
    let mut it = args.iter();
    match it.next().map(String::as_str) {
        Some("regen") => {}
        Some(other) => return Err(format!("unknown command `{other}`")),
        None => return Err("missing command".to_string()),
    }
    for arg in it {
        match arg.as_str() {
            "--check" => options.check = true,
            "--skip-export" => options.skip_export = true,
            "-h" | "--help" => return Err(String::new()),
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(options)
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let options = match parse(&args) {
        Ok(o) => o,
        Err(message) => {
            if !message.is_empty() {
                eprintln!("error: {message}\n");
            }
            eprintln!("{USAGE}");
            return if message.is_empty() {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(2)
            };
        }
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("codegen/ has a parent")
        .to_path_buf();
    match regen(&root, &options) {
        Ok(summary) => {
            println!("{summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
