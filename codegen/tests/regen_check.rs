//! The drift check that `cargo xtask regen --check` relies on: after the checked-in
//! exports are turned into Rust (and the C interface's header), a hand edit of any generated
//! file, a file that should not exist, and a missing file are each reported by name.

use std::path::{Path, PathBuf};

use codegen::c_header::c_header;
use codegen::regen::{
    FileSet, Origin, RegenOptions, generate, generate_all, read_dir_files, regen, stale_files,
};

fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The checked-in exports, by their paths relative to the workspace root.
/// The value of `pub const NAME: usize = VALUE;` in a generated model module.
fn constant(module: &str, name: &str) -> String {
    let prefix = format!("pub const {name}: usize = ");
    let line = module
        .lines()
        .find_map(|l| l.trim().strip_prefix(prefix.as_str()))
        .unwrap_or_else(|| panic!("no `{prefix}` in the generated module"));
    line.trim_end_matches(';').to_string()
}

/// The fields of the generated `Params` in order: each name with its array length, `None`
/// for a scalar.
fn weight_fields(module: &str) -> Vec<(String, Option<String>)> {
    let body = module
        .split("pub struct Params {")
        .nth(1)
        .and_then(|rest| rest.split("\n}").next())
        .expect("a Params struct in the generated module");
    body.lines()
        .filter_map(|l| l.trim().strip_prefix("pub "))
        .map(|l| {
            let (name, ty) = l.split_once(": ").expect("a field `name: type,`");
            let size = ty
                .strip_prefix("[f64; ")
                .map(|n| n.trim_end_matches("],").to_string());
            (name.to_string(), size)
        })
        .collect()
}

fn checked_in_exports() -> FileSet {
    read_dir_files(
        &workspace_root().join("generated/export"),
        "json",
        Path::new("generated/export"),
    )
    .unwrap()
}

/// The Rust the generator produces from the checked-in exports.
fn generated_from_exports() -> FileSet {
    let exports = checked_in_exports();
    assert!(exports.len() >= 3, "checked-in exports missing");
    generate(&exports).unwrap()
}

/// A scratch copy of `generated/src/gen` as the generator produces it from the checked-in exports.
fn scratch_tree(name: &str) -> (PathBuf, FileSet) {
    let root = std::env::temp_dir().join(format!("pvfc-regen-check-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let sources = generated_from_exports();
    for (path, text) in &sources {
        let full = root.join(path);
        std::fs::create_dir_all(full.parent().unwrap()).unwrap();
        std::fs::write(full, text).unwrap();
    }
    (root, sources)
}

#[test]
fn checked_in_sources_are_what_the_generator_produces() {
    let sources = generated_from_exports();
    let stale = stale_files(&workspace_root(), &sources, "generated/src/gen", "rs").unwrap();
    assert!(
        stale.is_empty(),
        "stale: {stale:?}; run `cargo xtask regen`"
    );
}

#[test]
fn hand_edits_extra_and_missing_files_are_named() {
    let (root, sources) = scratch_tree("edits");
    assert!(
        stale_files(&root, &sources, "generated/src/gen", "rs")
            .unwrap()
            .is_empty()
    );

    let edited = root.join("generated/src/gen/lq.rs");
    let text = std::fs::read_to_string(&edited).unwrap();
    std::fs::write(&edited, text.replacen("t0", "t0 ", 1)).unwrap();
    std::fs::write(
        root.join("generated/src/gen/extra.rs"),
        "// not generated\n",
    )
    .unwrap();
    std::fs::remove_file(root.join("generated/src/gen/camera.rs")).unwrap();

    let stale = stale_files(&root, &sources, "generated/src/gen", "rs").unwrap();
    let names: Vec<String> = stale.iter().map(|p| p.display().to_string()).collect();
    assert_eq!(
        names,
        [
            "generated/src/gen/camera.rs",
            "generated/src/gen/extra.rs",
            "generated/src/gen/lq.rs"
        ]
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// The C interface's header as `regen` produces it from the checked-in exports.
fn generated_with_header() -> FileSet {
    generate_all(&workspace_root(), &checked_in_exports(), Origin::CheckedIn).unwrap()
}

#[test]
fn checked_in_c_header_is_what_cbindgen_produces() {
    let sources = generated_with_header();
    let stale = stale_files(&workspace_root(), &sources, "capi/include", "h").unwrap();
    assert!(
        stale.is_empty(),
        "stale: {stale:?}; run `cargo xtask regen`"
    );
    let header = &sources[Path::new("capi/include/pvfc.h")];
    // The weights struct and the dimensions come from the generated model module, whatever
    // the model's sizes are now.
    let model = &sources[Path::new("generated/src/gen/visual_servo.rs")];
    let mut lines: Vec<String> = ["NX", "NU", "NP"]
        .iter()
        .map(|name| format!("#define PVFC_{name} {}", constant(model, name)))
        .collect();
    lines.extend(weight_fields(model).iter().map(|(name, size)| match size {
        Some(n) => format!("  double {name}[{n}];"),
        None => format!("  double {name};"),
    }));
    lines.push("typedef struct PvfcWeights {".into());
    lines.push("enum PvfcStatus pvfc_controller_update(struct PvfcController *ctrl,".into());
    for line in &lines {
        assert!(
            header.lines().any(|l| l == line),
            "no `{line}` in the header"
        );
    }
    // Only the dimensions and the weights of the model module belong in C.
    for absent in ["STATE_NAMES", "KERNELS", "VisualServo"] {
        assert!(!header.contains(absent), "{absent} in the header");
    }
}

/// A parameter added to the derivation appears in the generated `Params`, and so in the
/// header's weights struct, with no edit of the C interface.
#[test]
fn the_header_follows_the_generated_weights_struct() {
    let mut sources = generated_from_exports();
    let model = sources
        .get_mut(Path::new("generated/src/gen/visual_servo.rs"))
        .unwrap();
    // After the struct's last field, whichever the model has now.
    let (last, size) = weight_fields(model).pop().expect("Params has fields");
    let field = match &size {
        Some(n) => format!("    pub {last}: [f64; {n}],\n"),
        None => format!("    pub {last}: f64,\n"),
    };
    assert!(model.contains(&field));
    *model = model.replacen(
        &field,
        &format!("{field}    /// a weight added to the derivation\n    pub q_new: [f64; 3],\n"),
        1,
    );
    let header = c_header(&workspace_root(), &sources).unwrap();
    let text = &header[Path::new("capi/include/pvfc.h")];
    let c_last = match size {
        Some(n) => format!("  double {last}[{n}];"),
        None => format!("  double {last};"),
    };
    let expected = format!(
        "{c_last}\n  /**\n   * a weight added to the derivation\n   */\n  double q_new[3];\n}} PvfcWeights;"
    );
    let end = text.find("} PvfcWeights;").map_or(0, |at| at + 14);
    let start = text[..end].rfind("typedef struct PvfcWeights").unwrap_or(0);
    assert!(
        text.contains(&expected),
        "the header's weights struct does not end with the added field:\n{}",
        &text[start..end]
    );
}

/// `regen --check` names a stale header (a hand edit, and an extra header in the directory
/// it owns) like any other generated file, in a scratch copy of the files it reads.
#[test]
fn regen_check_names_a_stale_header() {
    let root = std::env::temp_dir().join(format!("pvfc-regen-check-header-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let ws = workspace_root();
    let mut files = checked_in_exports();
    files.extend(generated_with_header());
    for rel in [
        "capi/src/lib.rs",
        "capi/src/visual_loop.rs",
        "capi/cbindgen.toml",
    ] {
        files.insert(
            PathBuf::from(rel),
            std::fs::read_to_string(ws.join(rel)).unwrap(),
        );
    }
    for (path, text) in &files {
        let full = root.join(path);
        std::fs::create_dir_all(full.parent().unwrap()).unwrap();
        std::fs::write(full, text).unwrap();
    }
    let check = RegenOptions {
        check: true,
        skip_export: true,
    };
    let summary = regen(&root, &check).unwrap();
    assert!(summary.contains("current"), "{summary}");

    let header = root.join("capi/include/pvfc.h");
    let text = std::fs::read_to_string(&header).unwrap();
    std::fs::write(
        &header,
        text.replacen("double rho;", "double rho; /* edited */", 1),
    )
    .unwrap();
    std::fs::write(root.join("capi/include/extra.h"), "/* not generated */\n").unwrap();
    let error = regen(&root, &check).unwrap_err().to_string();
    assert!(
        error.contains("  capi/include/extra.h\n  capi/include/pvfc.h\n"),
        "{error}"
    );
    // A change of the interface's source makes the checked-in header stale too.
    std::fs::write(&header, text).unwrap();
    std::fs::remove_file(root.join("capi/include/extra.h")).unwrap();
    let lib = root.join("capi/src/lib.rs");
    let source = std::fs::read_to_string(&lib).unwrap();
    std::fs::write(
        &lib,
        source.replacen(
            "pub extern \"C\" fn pvfc_status_name",
            "pub extern \"C\" fn pvfc_status_label",
            1,
        ),
    )
    .unwrap();
    let error = regen(&root, &check).unwrap_err().to_string();
    assert!(error.contains("  capi/include/pvfc.h\n"), "{error}");
    std::fs::remove_dir_all(&root).unwrap();
}

/// A scratch copy of everything `regen --skip-export` reads and writes.
fn scratch_workspace(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("pvfc-regen-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let ws = workspace_root();
    let mut files = checked_in_exports();
    files.extend(generated_with_header());
    for rel in [
        "capi/src/lib.rs",
        "capi/src/visual_loop.rs",
        "capi/cbindgen.toml",
    ] {
        files.insert(
            PathBuf::from(rel),
            std::fs::read_to_string(ws.join(rel)).unwrap(),
        );
    }
    for (path, text) in &files {
        let full = root.join(path);
        std::fs::create_dir_all(full.parent().unwrap()).unwrap();
        std::fs::write(full, text).unwrap();
    }
    root
}

/// The files under `dir` whose name ends in `.regen-tmp`.
fn scratch_files_left(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with(".regen-tmp"))
        .collect()
}

/// A regen that fails after generating leaves every file as it was: before, it wrote the
/// stale files of each directory in turn, so a directory it could not read (here one named
/// like a header) failed it with the kernels of the directories before it already rewritten.
#[test]
fn a_failed_regen_leaves_the_files_as_they_were() {
    let root = scratch_workspace("atomic");
    let write = RegenOptions {
        check: false,
        skip_export: true,
    };
    let summary = regen(&root, &write).unwrap();
    assert!(summary.contains(": 0 files changed"), "{summary}");

    let gen_dir = root.join("generated/src/gen");
    let edited = |name: &str| {
        let path = gen_dir.join(name);
        let text = std::fs::read_to_string(&path).unwrap() + "// hand edit\n";
        std::fs::write(&path, &text).unwrap();
        (path, text)
    };
    let (camera, camera_text) = edited("camera.rs");
    let (lq, lq_text) = edited("lq.rs");

    // A directory the generator cannot read as a file: reading the header directory fails,
    // after the kernels' directory has been compared.
    let blocker = root.join("capi/include/broken.h");
    std::fs::create_dir(&blocker).unwrap();
    let error = regen(&root, &write).unwrap_err().to_string();
    assert!(error.starts_with("reading "), "{error}");
    let unchanged = |path: &Path, text: &str| std::fs::read_to_string(path).unwrap() == text;
    assert!(unchanged(&camera, &camera_text), "camera.rs was rewritten");
    assert!(unchanged(&lq, &lq_text), "lq.rs was rewritten");
    std::fs::remove_dir(&blocker).unwrap();

    // A file that cannot be written (its scratch file's name taken by a directory) after
    // another was staged: neither target changes, and no scratch file is left.
    let taken = gen_dir.join(".lq.rs.regen-tmp");
    std::fs::create_dir(&taken).unwrap();
    let error = regen(&root, &write).unwrap_err().to_string();
    assert!(error.starts_with("writing "), "{error}");
    assert!(unchanged(&camera, &camera_text), "camera.rs was rewritten");
    assert!(unchanged(&lq, &lq_text), "lq.rs was rewritten");
    std::fs::remove_dir(&taken).unwrap();
    assert_eq!(scratch_files_left(&gen_dir), Vec::<PathBuf>::new());

    // With nothing in the way the same regen mends both.
    let summary = regen(&root, &write).unwrap();
    assert!(summary.contains(": 2 files changed"), "{summary}");
    assert!(
        !std::fs::read_to_string(&camera)
            .unwrap()
            .contains("hand edit")
    );
    assert_eq!(scratch_files_left(&gen_dir), Vec::<PathBuf>::new());
    std::fs::remove_dir_all(&root).unwrap();
}
