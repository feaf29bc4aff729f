//! `cargo xtask regen`: run the Python export, generate the Rust and the C interface's
//! header, and either write them into `generated/` and `capi/include/` or (with `--check`)
//! compare them with what is checked in. Everything is produced in memory and compared
//! first, and the files are staged before any is replaced, so a failure at any step leaves
//! the checked-in files untouched.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use crate::c_bindings::bindings_source;
use crate::c_header::{HEADER_DIR, c_header};
use crate::emit::model_source;
use crate::error::{CodegenError, Result};
use crate::export::Export;
use crate::root::{GEN_DIR, models_module};

/// What `regen` is asked to do.
#[derive(Debug, Clone, Default)]
pub struct RegenOptions {
    /// Compare instead of writing.
    pub check: bool,
    /// Skip the Python export and generate Rust from the checked-in JSON only.
    pub skip_export: bool,
}

/// Files `regen` would write, relative to the workspace root, with their contents.
pub type FileSet = BTreeMap<PathBuf, String>;

const EXPORT_DIR: &str = "generated/export";
/// CasADi's stacked camera functions for several point counts, fixtures only: the export
/// writes them, nothing is generated from them, the tests read them.
const REFERENCE_DIR: &str = "generated/export/reference";
const SRC_DIR: &str = GEN_DIR;
const C_DIR: &str = "generated/casadi-c/c";
const C_SRC_DIR: &str = "generated/casadi-c/src";

/// The directories `regen` owns, with the file extension it manages in each. Derivation
/// outputs first, then generator outputs (the kernels, the CasADi bindings, the C header).
const EXPORT_OUTPUTS: [(&str, &str); 3] =
    [(EXPORT_DIR, "json"), (REFERENCE_DIR, "json"), (C_DIR, "c")];
/// The generator's outputs, likewise.
const GENERATOR_OUTPUTS: [(&str, &str); 3] =
    [(SRC_DIR, "rs"), (C_SRC_DIR, "rs"), (HEADER_DIR, "h")];

/// The Python interpreter: `$PVFC_PYTHON`, else the workspace's `.venv`, else `python3`.
pub fn python(root: &Path) -> PathBuf {
    if let Some(p) = std::env::var_os("PVFC_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = root.join(".venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

/// Runs `derivations/export.py` into a fresh temporary directory and returns the JSON tapes,
/// the reference fixtures and CasADi's C code.
pub fn run_export(root: &Path) -> Result<FileSet> {
    let out = std::env::temp_dir().join(format!("pvfc-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let python = python(root);
    let script = root.join("derivations/export.py");
    let status = Command::new(&python)
        .arg(&script)
        .arg("--out")
        .arg(&out)
        .arg("--c-out")
        .arg(out.join("c"))
        .status()
        .map_err(|e| {
            CodegenError::io(
                format!("running {} (install the derivations' requirements: python3 -m venv .venv && .venv/bin/pip install -r derivations/requirements.txt, or set PVFC_PYTHON)", python.display()),
                e,
            )
        })?;
    if !status.success() {
        return Err(CodegenError::Step(format!(
            "{} {} failed ({status})",
            python.display(),
            script.display()
        )));
    }
    let mut files = read_dir_files(&out, "json", Path::new(EXPORT_DIR))?;
    if files.is_empty() {
        return Err(CodegenError::Step(format!(
            "{} wrote no .json files",
            script.display()
        )));
    }
    files.extend(read_dir_files(
        &out.join("reference"),
        "json",
        Path::new(REFERENCE_DIR),
    )?);
    files.extend(read_dir_files(&out.join("c"), "c", Path::new(C_DIR))?);
    let _ = std::fs::remove_dir_all(&out);
    Ok(files)
}

/// Every `*.ext` file in `dir`, keyed by `label_dir/<file name>`.
pub fn read_dir_files(dir: &Path, ext: &str, label_dir: &Path) -> Result<FileSet> {
    let mut files = FileSet::new();
    if !dir.exists() {
        return Ok(files);
    }
    let entries = std::fs::read_dir(dir)
        .map_err(|e| CodegenError::io(format!("listing {}", dir.display()), e))?;
    for entry in entries {
        let path = entry
            .map_err(|e| CodegenError::io(format!("listing {}", dir.display()), e))?
            .path();
        if path.extension().and_then(|e| e.to_str()) == Some(ext) {
            let text = std::fs::read_to_string(&path)
                .map_err(|e| CodegenError::io(format!("reading {}", path.display()), e))?;
            let name = path.file_name().expect("listed file has a name");
            files.insert(label_dir.join(name), text);
        }
    }
    Ok(files)
}

/// Where a set of exports comes from, which decides how the generator's errors name them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    /// The files in `generated/export/`: errors name the file (and its model and derivation).
    CheckedIn,
    /// What `derivations/export.py` has just written to a scratch directory: errors name the
    /// model and its derivation file, since the export file is not written.
    Fresh,
}

/// Generates `generated/src/*.rs` and the CasADi C bindings from the checked-in export files
/// (keyed by their workspace-relative path; only the `.json` tapes directly in
/// `generated/export/` are read, so the reference fixtures and the C code are ignored).
pub fn generate(exports: &FileSet) -> Result<FileSet> {
    generate_as(exports, Origin::CheckedIn)
}

/// [`generate`] for exports of the given origin.
pub fn generate_as(exports: &FileSet, origin: Origin) -> Result<FileSet> {
    let mut parsed = Vec::new();
    let mut out = FileSet::new();
    for (path, text) in exports.iter().filter(|(p, _)| {
        p.extension().and_then(|e| e.to_str()) == Some("json")
            && p.parent() == Some(Path::new(EXPORT_DIR))
    }) {
        let label = path.display().to_string();
        let export = match origin {
            Origin::CheckedIn => Export::parse(text, &label)?,
            Origin::Fresh => Export::parse_fresh(text, &label)?,
        };
        out.insert(
            Path::new(SRC_DIR).join(format!("{}.rs", export.model)),
            model_source(&export, &label)?,
        );
        parsed.push(export);
    }
    out.insert(Path::new(SRC_DIR).join("mod.rs"), models_module(&parsed)?);
    out.insert(
        Path::new(C_SRC_DIR).join("lib.rs"),
        bindings_source(&parsed)?,
    );
    Ok(out)
}

/// Everything the generator writes: [`generate_as`]'s Rust and the C interface's header
/// (which also reads the interface's hand-written source and cbindgen configuration under
/// `root`).
pub fn generate_all(root: &Path, exports: &FileSet, origin: Origin) -> Result<FileSet> {
    let mut sources = generate_as(exports, origin)?;
    let header = c_header(root, &sources)?;
    sources.extend(header);
    Ok(sources)
}

/// Files in `dir` that differ between `expected` (entries of other directories are ignored)
/// and what is on disk under `root`, including files on disk (same directory, same extension)
/// that would not be generated at all.
pub fn stale_files(root: &Path, expected: &FileSet, dir: &str, ext: &str) -> Result<Vec<PathBuf>> {
    let expected: FileSet = expected
        .iter()
        .filter(|(p, _)| p.parent() == Some(Path::new(dir)))
        .map(|(p, t)| (p.clone(), t.clone()))
        .collect();
    let expected = &expected;
    let on_disk = read_dir_files(&root.join(dir), ext, Path::new(dir))?;
    let mut stale: Vec<PathBuf> = expected
        .iter()
        .filter(|(p, text)| on_disk.get(*p) != Some(text))
        .map(|(p, _)| p.clone())
        .collect();
    stale.extend(
        on_disk
            .keys()
            .filter(|p| !expected.contains_key(*p))
            .cloned(),
    );
    stale.sort();
    Ok(stale)
}

/// Each stale file of `dir` (`ext`) with its new text, `None` for a file to remove.
fn changes<'a>(
    root: &Path,
    files: &'a FileSet,
    dir: &str,
    ext: &str,
) -> Result<Vec<(PathBuf, Option<&'a String>)>> {
    Ok(stale_files(root, files, dir, ext)?
        .into_iter()
        .map(|path| {
            let text = files.get(&path);
            (path, text)
        })
        .collect())
}

/// The scratch file a new text is staged in beside `full`: hidden, and with an extension no
/// directory of `regen` manages, so a left-over one is never read as generated.
fn staged_path(full: &Path) -> PathBuf {
    let name = full.file_name().expect("a generated file has a name");
    full.with_file_name(format!(".{}.regen-tmp", name.to_string_lossy()))
}

/// Writes and removes `changes` under `root` so that a failure leaves every file as it was:
/// every new text is first written to a scratch file beside its target (all removed again
/// when one fails), and only then are they renamed over their targets and the files to
/// remove removed.
fn apply(root: &Path, changes: &[(PathBuf, Option<&String>)]) -> Result<()> {
    let mut staged: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut stage = || -> Result<()> {
        for (path, text) in changes {
            let Some(text) = text else { continue };
            let full = root.join(path);
            let dir = full.parent().expect("a generated file is in a directory");
            std::fs::create_dir_all(dir)
                .map_err(|e| CodegenError::io(format!("creating {}", dir.display()), e))?;
            let scratch = staged_path(&full);
            std::fs::write(&scratch, text)
                .map_err(|e| CodegenError::io(format!("writing {}", scratch.display()), e))?;
            staged.push((scratch, full));
        }
        Ok(())
    };
    if let Err(e) = stage() {
        for (scratch, _) in &staged {
            let _ = std::fs::remove_file(scratch);
        }
        return Err(e);
    }
    for (scratch, full) in &staged {
        std::fs::rename(scratch, full).map_err(|e| {
            CodegenError::io(
                format!("renaming {} to {}", scratch.display(), full.display()),
                e,
            )
        })?;
    }
    for (path, text) in changes {
        if text.is_none() {
            let full = root.join(path);
            std::fs::remove_file(&full)
                .map_err(|e| CodegenError::io(format!("removing {}", full.display()), e))?;
        }
    }
    Ok(())
}

/// Runs the regeneration; returns a human-readable summary.
pub fn regen(root: &Path, options: &RegenOptions) -> Result<String> {
    let mut checked_in_exports = FileSet::new();
    for (dir, ext) in EXPORT_OUTPUTS {
        checked_in_exports.extend(read_dir_files(&root.join(dir), ext, Path::new(dir))?);
    }
    let fresh_exports = if options.skip_export {
        checked_in_exports.clone()
    } else {
        run_export(root)?
    };
    if options.check {
        let mut stale = Vec::new();
        if !options.skip_export {
            for (dir, ext) in EXPORT_OUTPUTS {
                stale.extend(stale_files(root, &fresh_exports, dir, ext)?);
            }
        }
        // The Rust level is checked against the checked-in exports, so a hand edit of a
        // generated .rs file is reported as such even when the derivations are current.
        let sources = generate_all(root, &checked_in_exports, Origin::CheckedIn)?;
        for (dir, ext) in GENERATOR_OUTPUTS {
            stale.extend(stale_files(root, &sources, dir, ext)?);
        }
        if stale.is_empty() {
            return Ok(format!("generated/ and {HEADER_DIR}/ are current"));
        }
        let list: Vec<String> = stale.iter().map(|p| format!("  {}", p.display())).collect();
        return Err(CodegenError::Step(format!(
            "stale generated files (not what the derivations and the generator produce now):\n{}\nrun `cargo xtask regen` and commit the result",
            list.join("\n")
        )));
    }
    let origin = if options.skip_export {
        Origin::CheckedIn
    } else {
        Origin::Fresh
    };
    let sources = generate_all(root, &fresh_exports, origin)?;
    // Every directory is compared before any file is written, so that a failure to read
    // one leaves all of them as they were.
    let mut all = Vec::new();
    for (dir, ext) in EXPORT_OUTPUTS {
        all.extend(changes(root, &fresh_exports, dir, ext)?);
    }
    for (dir, ext) in GENERATOR_OUTPUTS {
        all.extend(changes(root, &sources, dir, ext)?);
    }
    apply(root, &all)?;
    Ok(format!(
        "regenerated generated/ and {HEADER_DIR}/: {} files changed",
        all.len()
    ))
}
