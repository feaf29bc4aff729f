//! The drift check that `cargo xtask regen --check` relies on: after the checked-in
//! exports are turned into Rust, a hand edit of any generated file, a file that should not
//! exist, and a missing file are each reported by name.

use std::path::{Path, PathBuf};

use codegen::regen::{FileSet, generate, read_dir_files, stale_files};

fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The Rust the generator produces from the checked-in exports.
fn generated_from_exports() -> FileSet {
    let exports = read_dir_files(
        &workspace_root().join("generated/export"),
        "json",
        Path::new("generated/export"),
    )
    .unwrap();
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
