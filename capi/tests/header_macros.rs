//! Every object-like macro `pvfc.h` defines is a C constant a program can use: each one is
//! compiled as the initializer of a constant (an array for a braced value) by gcc and by
//! g++. cbindgen exports every public `const` of the modules it reads, and a Rust value
//! that is not a C one would otherwise reach the header: the generated model's
//! `PARAMETER_DEFAULTS`, an array of `Option<f64>`, came out as
//! `#define PARAMETER_DEFAULTS { None, None, ... }`, which names nothing in C.

use std::path::{Path, PathBuf};
use std::process::Command;

fn header() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("include/pvfc.h")
}

/// `(name, value)` of every `#define NAME VALUE` of the header (the include guard has no
/// value).
fn macros(text: &str) -> Vec<(String, String)> {
    text.lines()
        .filter_map(|line| line.strip_prefix("#define "))
        .filter_map(|rest| {
            let (name, value) = rest.split_once(' ')?;
            Some((name.to_owned(), value.trim().to_owned()))
        })
        .collect()
}

/// A program that uses every macro as a constant's initializer.
fn program(macros: &[(String, String)]) -> String {
    let mut c = String::from("#include \"pvfc.h\"\n");
    for (i, (name, value)) in macros.iter().enumerate() {
        let brackets = if value.starts_with('{') { "[]" } else { "" };
        c.push_str(&format!("extern const double use_{i}{brackets};\n"));
        c.push_str(&format!("const double use_{i}{brackets} = {name};\n"));
    }
    c
}

#[test]
fn every_macro_of_the_header_is_a_c_constant() {
    let text = std::fs::read_to_string(header()).unwrap();
    let macros = macros(&text);
    assert!(
        macros.iter().any(|(name, _)| name == "PVFC_NX"),
        "the header's constants were not found: {macros:?}"
    );
    let dir = std::env::temp_dir().join(format!("pvfc-header-macros-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (compiler, file, std) in [("gcc", "m.c", "-std=c99"), ("g++", "m.cpp", "-std=c++17")] {
        let source = dir.join(file);
        std::fs::write(&source, program(&macros)).unwrap();
        let output = Command::new(compiler)
            .args([
                std,
                "-Wall",
                "-Wextra",
                "-pedantic",
                "-Werror",
                "-fsyntax-only",
                "-I",
            ])
            .arg(header().parent().unwrap())
            .arg(&source)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {compiler}: {e}"));
        assert!(
            output.status.success(),
            "{compiler}: a macro of pvfc.h is no C constant:\n{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
