//! `provenance.json` and the scenario copies in the output folder of `simulate`, `sweep`,
//! `assumptions` and `reproduce`: the fields, the SHA-256 of the bytes read, copies equal to
//! the inputs, the scenarios folder `reproduce` chose and why, and a rerun from the copies
//! giving the same results.

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;
use sha2::{Digest as _, Sha256};

/// `pvfc args` run in folder `cwd`.
fn pvfc_in(cwd: &Path, args: &[&str]) -> Output {
    pvfc_tests::run_in(env!("CARGO_BIN_EXE_pvfc"), cwd, args)
}

/// A scenario file shipped in the workspace's `scenarios/`.
fn shipped(name: &str) -> PathBuf {
    pvfc_tests::workspace_root().join("scenarios").join(name)
}

fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pvfc-prov-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::canonicalize(d).unwrap()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A CSV's lines without its wall-time column `update_us` (the one part of a run that is
/// not repeated exactly).
fn without_wall_time(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|c| *c == "update_us");
    text.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            if let Some(i) = wall {
                cells.remove(i);
            }
            cells.join(",")
        })
        .collect()
}

fn provenance(out: &Path) -> Value {
    let text = std::fs::read_to_string(out.join("provenance.json")).expect("provenance.json");
    serde_json::from_str(&text).expect("provenance.json is JSON")
}

/// A shipped scenario with a comment appended (so its bytes are this test's own), in `dir`.
fn own_copy(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let text = std::fs::read_to_string(shipped(name)).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, edit(text) + "# written by sim_provenance\n").unwrap();
    path
}

/// Checks the program fields, the command line and, for each `(given, file)`, the
/// scenario's record and its copy in `out`.
fn check(out: &Path, args: &[&str], inputs: &[(String, PathBuf)]) -> Value {
    let v = provenance(out);
    assert_eq!(v["program"], "pvfc");
    assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
    let commit = v["commit"].as_str().expect("commit");
    assert!(!commit.is_empty() && !commit.contains('\n'), "{commit:?}");
    let line: Vec<&str> = v["command_line"]
        .as_array()
        .expect("command_line")
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(&line[1..], args, "the arguments after the program");
    let records = v["scenarios"].as_array().expect("scenarios");
    assert_eq!(records.len(), inputs.len());
    for (r, (given, file)) in records.iter().zip(inputs) {
        let bytes = std::fs::read(file).unwrap();
        assert_eq!(r["path"], given.as_str());
        assert_eq!(
            r["resolved"],
            std::fs::canonicalize(file).unwrap().display().to_string()
        );
        assert_eq!(r["sha256"], hex(&bytes));
        assert_eq!(r["bytes"], bytes.len());
        let name = file.file_name().unwrap().to_str().unwrap();
        assert_eq!(r["copy"], format!("scenarios/{name}"));
        let copy = std::fs::read(out.join("scenarios").join(name)).expect("the copy");
        assert!(copy == bytes, "scenarios/{name} is not the file read");
    }
    v
}

#[test]
fn sha256_of_fixed_bytes_is_the_known_digest() {
    // The test's own digest against FIPS 180-2's example, so that `check` compares with
    // an independent and correct SHA-256.
    assert_eq!(
        hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}

#[test]
fn simulate_records_its_scenario_and_reruns_from_the_copy() {
    let dir = scratch("simulate");
    let file = own_copy(&dir, "paper-simulation.toml", |t| t);
    let args = [
        "simulate",
        "paper-simulation.toml",
        "--duration",
        "0.02",
        "--out",
        "out",
    ];
    ok(&pvfc_in(&dir, &args));
    let out = dir.join("out");
    let v = check(
        &out,
        &args,
        &[("paper-simulation.toml".into(), file.clone())],
    );
    assert_eq!(v["current_folder"], dir.display().to_string());
    assert!(
        v.get("scenarios_folder").is_none(),
        "only reproduce has one"
    );
    // The summary stays free of provenance (it is compared with checked-in copies).
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(!summary.contains("sha256") && !summary.contains("commit"));
    // The same command on the copy alone gives the same time series.
    let again = [
        "simulate",
        "out/scenarios/paper-simulation.toml",
        "--duration",
        "0.02",
        "--out",
        "again",
    ];
    ok(&pvfc_in(&dir, &again));
    let csv = |d: &str| without_wall_time(&dir.join(d).join("timeseries.csv"));
    assert!(csv("out") == csv("again"), "a rerun from the copy differs");
    // The copy is the same bytes as the file first read.
    assert_eq!(
        std::fs::read(&file).unwrap(),
        std::fs::read(out.join("scenarios/paper-simulation.toml")).unwrap()
    );
    check(
        &dir.join("again"),
        &again,
        &[(
            "out/scenarios/paper-simulation.toml".into(),
            out.join("scenarios/paper-simulation.toml"),
        )],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sweep_and_assumptions_record_their_scenario() {
    let dir = scratch("sweep");
    let file = own_copy(&dir, "paper-simulation.toml", |t| t);
    let given = file.display().to_string();
    let out = dir.join("sw");
    let args = [
        "sweep",
        &given,
        "--samples",
        "2",
        "--seed",
        "3",
        "--duration",
        "0.05",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    ok(&pvfc_in(&dir, &args));
    check(&out, &args, &[(given.clone(), file.clone())]);
    for f in ["sweep.json", "sweep.csv", "sweep.md", "timing.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // assumptions: the file of its study, shortened (it has no --duration).
    let short_dir = dir.join("short");
    std::fs::create_dir(&short_dir).unwrap();
    let short = own_copy(&short_dir, "paper-simulation.toml", |t| {
        t.replacen("duration = 1.5 ", "duration = 0.1 ", 1)
            .replacen("cost_interval = 1.5 ", "cost_interval = 0.1 ", 1)
    });
    let args = [
        "assumptions",
        "short/paper-simulation.toml",
        "--threads",
        "2",
        "--out",
        "as",
    ];
    ok(&pvfc_in(&dir, &args));
    check(
        &dir.join("as"),
        &args,
        &[("short/paper-simulation.toml".into(), short)],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The four scenario files of `reproduce`, shortened to 0.1 s, in `dir`.
fn short_inputs(dir: &Path) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    [
        "paper-simulation.toml",
        "paper-experiment.toml",
        "coplanar-square.toml",
        "coplanar-square-hybrid.toml",
    ]
    .iter()
    .map(|f| {
        own_copy(dir, f, |t| {
            t.lines()
                .map(|l| {
                    if l.starts_with("duration = ") {
                        "duration = 0.1".to_string()
                    } else if l.starts_with("cost_interval = ") {
                        "cost_interval = 0.1".to_string()
                    } else {
                        l.to_string()
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
                + "\n"
        })
    })
    .collect()
}

/// `(given, file)` for each of `files` as named by `prefix/NAME` and found in `folder`.
fn given_as(folder: &Path, prefix: &str, files: &[PathBuf]) -> Vec<(String, PathBuf)> {
    files
        .iter()
        .map(|f| {
            let name = f.file_name().unwrap();
            (
                format!("{prefix}/{}", name.to_str().unwrap()),
                folder.join(name),
            )
        })
        .collect()
}

#[test]
fn reproduce_records_its_folder_and_why_and_reruns_from_the_copies() {
    let dir = scratch("reproduce");
    let files = short_inputs(&dir.join("sc"));
    let inputs = given_as(&dir.join("sc"), "sc", &files);
    let args = ["reproduce", "--scenarios", "sc", "--out", "out"];
    ok(&pvfc_in(&dir, &args));
    let out = dir.join("out");
    let v = check(&out, &args, &inputs);
    let folder = &v["scenarios_folder"];
    assert_eq!(folder["path"], "sc");
    assert_eq!(folder["resolved"], dir.join("sc").display().to_string());
    assert_eq!(folder["chosen"], "given");
    assert!(folder["reason"].as_str().unwrap().contains("--scenarios"));
    // From the output alone: its scenarios/ folder, found in the current folder this time.
    let args = ["reproduce", "--out", "../again"];
    ok(&pvfc_in(&out, &args));
    let again = dir.join("again");
    let inputs = given_as(&out.join("scenarios"), "scenarios", &files);
    let v = check(&again, &args, &inputs);
    assert_eq!(v["scenarios_folder"]["chosen"], "current folder");
    assert_eq!(v["scenarios_folder"]["path"], "scenarios");
    for f in ["table1.md", "table2.md"] {
        let read = |d: &Path| std::fs::read(d.join(f)).unwrap();
        assert!(read(&out) == read(&again), "{f} differs on the rerun");
    }
    let csv = "paper-simulation_rhc_T0.4_planner.csv";
    assert_eq!(
        without_wall_time(&out.join(csv)),
        without_wall_time(&again.join(csv)),
        "{csv} differs on the rerun"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
