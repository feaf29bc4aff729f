//! The `pvfc` binary end to end: the JSON of `simulate`, the files it writes, one-line
//! errors with non-zero exits, nothing written on failure, and `reproduce`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Name (`folder/name` below a folder) and contents of every file in a folder, sorted.
use pvfc_tests::folder_files as snapshot;

fn pvfc(args: &[&str]) -> Output {
    pvfc_tests::run(env!("CARGO_BIN_EXE_pvfc"), args)
}

use pvfc_tests::{scenario_file as scenario, stderr_text as stderr};

/// A run of 0.02 s of the paper's simulation into `out`, for the tests of the output folder.
fn short_run(out: &Path) -> Output {
    pvfc(&short_run_args(out).each_ref().map(String::as_str))
}

/// The arguments of [`short_run`].
fn short_run_args(out: &Path) -> [String; 6] {
    [
        "simulate".into(),
        scenario("paper-simulation.toml"),
        "--duration".into(),
        "0.02".into(),
        "--out".into(),
        out.to_str().unwrap().into(),
    ]
}

/// A fresh folder under the system temp dir for one test.
fn scratch(test: &str) -> PathBuf {
    pvfc_tests::scratch("cli", test)
}

#[test]
fn simulate_json_and_outputs() {
    let dir = scratch("simulate");
    let out = dir.join("out");
    let o = pvfc(&[
        "simulate",
        &scenario("paper-simulation.toml"),
        "--controller",
        "rhc",
        "--planner",
        "off",
        "--horizon",
        "0.4",
        "--duration",
        "0.2",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    for key in [
        "scenario",
        "controller",
        "planner",
        "horizon",
        "cost_planned",
        "cost_final",
        "max_abs_eta",
        "seconds_outside_fov",
        "final_position_error",
        "final_rotation_error_deg",
        "max_residual",
        "mean_update_us",
        "start_cost",
        "start_min_eigenvalue",
        "start_is_minimum",
        "planner_stalled",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["controller"], "rhc");
    assert_eq!(v["planner"], "off");
    assert_eq!(v["horizon"], 0.4);
    assert_eq!(v["start_is_minimum"], true);
    for f in [
        "timeseries.csv",
        "summary.json",
        "state_norm.svg",
        "image.svg",
        "pose_error.svg",
        "errors.svg",
        "poses.svg",
    ] {
        let p = out.join(f);
        assert!(p.is_file(), "{} missing", p.display());
    }
    // 0.2 s at 2 ms: a header and 100 rows.
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 101);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn expect_rejected(args: &[&str], code: i32, needles: &[&str], out: &Path) {
    let o = pvfc(args);
    refused_in_one_line(o.status, &stderr(&o), code, needles, out);
    assert!(o.stdout.is_empty());
}

/// A refusal as every command makes it: exit `code`, one line of stderr holding each of
/// `needles`, and nothing at `out`.
fn refused_in_one_line(
    status: std::process::ExitStatus,
    e: &str,
    code: i32,
    needles: &[&str],
    out: &Path,
) {
    assert_eq!(status.code(), Some(code), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    for n in needles {
        assert!(e.contains(n), "{n:?} not in {e}");
    }
    assert!(!out.exists(), "nothing may be written on failure");
}

#[test]
fn bad_files_and_failing_runs_exit_non_zero_and_write_nothing() {
    let dir = scratch("errors");
    let out = dir.join("out");
    let base = std::fs::read_to_string(scenario("paper-simulation.toml")).unwrap();
    let write = |name: &str, from: &str, to: &str| {
        assert!(base.contains(from));
        let p = dir.join(name);
        std::fs::write(&p, base.replacen(from, to, 1)).unwrap();
        p.display().to_string()
    };
    let o = out.to_str().unwrap();
    let unknown = write("unknown.toml", "kappa = 2.0", "kappa = 2.0\nkapa = 2.0");
    expect_rejected(
        &["simulate", &unknown, "--out", o],
        2,
        &["planner.kapa", "unknown field"],
        &out,
    );
    let bad = write("bad.toml", "k_cd = 6e6", "k_cd = -6e6");
    expect_rejected(
        &["simulate", &bad, "--out", o],
        2,
        &["planner.k_cd", "-6e6", "positive"],
        &out,
    );
    expect_rejected(
        &[
            "simulate",
            &scenario("paper-simulation.toml"),
            "--horizon",
            "-1",
            "--out",
            o,
        ],
        2,
        &["rhc.horizon", "-1"],
        &out,
    );
    // A failure in the first period (a planner that may not take the steps its first
    // advance needs): exit 1, nothing written, as no period came before it.
    let stuck = write(
        "stuck.toml",
        "max_steps_per_advance = 200000",
        "max_steps_per_advance = 3",
    );
    expect_rejected(
        &["simulate", &stuck, "--out", o, "--json"],
        1,
        &["3 steps within one advance"],
        &out,
    );
    // Nor are the folders created for an --out below folders that did not exist.
    let deep = dir.join("new/deep/out");
    expect_rejected(
        &["simulate", &stuck, "--out", deep.to_str().unwrap()],
        1,
        &["3 steps within one advance"],
        &deep,
    );
    assert!(
        !dir.join("new").exists(),
        "the folders made for it are removed"
    );
    let missing = dir.join("missing.toml").display().to_string();
    expect_rejected(
        &["simulate", &missing, "--out", o],
        2,
        &["cannot read"],
        &out,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn reproduce_writes_tables_and_figures() {
    let dir = scratch("reproduce");
    let out = dir.join("out");
    let o = pvfc(&["reproduce", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "table1.md",
        "table2.md",
        "summary.json",
        "fig4.svg",
        "fig5.svg",
        "fig6.svg",
        "fig8.svg",
        "fig9.svg",
        "fig10.svg",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let t1 = std::fs::read_to_string(out.join("table1.md")).unwrap();
    let t2 = std::fs::read_to_string(out.join("table2.md")).unwrap();
    // The tables checked in under docs/ are what reproduce writes, byte for byte.
    let docs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs");
    for (name, text) in [("table1.md", &t1), ("table2.md", &t2)] {
        let committed = std::fs::read_to_string(docs.join(name)).unwrap();
        assert!(text == &committed, "{name} differs from docs/{name}");
    }
    // The paper's numbers stand beside this project's, one row per scheme.
    for n in ["10.3159", "0.5826", "0.5813", "0.5799"] {
        assert!(t1.contains(n), "{n} not in table 1");
    }
    for n in ["13.7056", "11.4265", "10.1662", "7.9265", "5.254"] {
        assert!(t2.contains(n), "{n} not in table 2");
    }
    assert_eq!(t1.matches("| Receding horizon control").count(), 3);
    assert_eq!(t2.matches("| Receding horizon control").count(), 4);
    // 8 + 10 table runs, the coplanar stall and the coplanar hybrid plan, both under Table 1.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s.as_array().map(Vec::len), Some(20));
    assert!(t1.contains("`coplanar-square`, image planner): planner status `stalled`"));
    assert!(t1.contains("`coplanar-square-hybrid`, hybrid planner): planner status `converged`"));
    // No --scenarios and none in the current folder (the crate's): the build tree's, said
    // so in provenance.json, with a copy of each file read.
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("provenance.json")).unwrap())
            .unwrap();
    assert_eq!(p["scenarios_folder"]["chosen"], "build tree");
    let shipped = std::fs::canonicalize(scenario("")).unwrap();
    assert_eq!(
        p["scenarios_folder"]["resolved"],
        shipped.display().to_string()
    );
    assert_eq!(p["scenarios"].as_array().map(Vec::len), Some(4));
    for f in [
        "paper-simulation.toml",
        "paper-experiment.toml",
        "coplanar-square.toml",
        "coplanar-square-hybrid.toml",
    ] {
        let copy = std::fs::read(out.join("scenarios").join(f)).unwrap();
        assert!(copy == std::fs::read(shipped.join(f)).unwrap(), "{f}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn command_line_errors_are_one_line_with_exit_2() {
    let s = scenario("paper-simulation.toml");
    let dir = scratch("clap");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["simulate", &s, "--foo"], "--foo"),
        (vec!["simulate", &s, "--seed", "-1"], "-1"),
        (vec!["simulate", &s, "--seed", "x"], "--seed"),
        (
            vec!["simulate", &s, "--controller", "pid"],
            "passivity or rhc",
        ),
        (vec!["simulate", &s, "--seed", "1", "--seed", "2"], "--seed"),
        (vec!["simulate", &s, "--horizon"], "--horizon"),
        (vec!["simulate"], "SCENARIO"),
        (vec!["bogus"], "bogus"),
        (vec![], "subcommand"),
    ] {
        let mut a = args.clone();
        if a.first() == Some(&"simulate") {
            a.extend(["--out", o]);
        }
        expect_rejected(&a, 2, &[needle, "pvfc --help"], &out);
    }
    for flag in ["--help", "--version"] {
        let o = pvfc(&[flag]);
        assert_eq!(o.status.code(), Some(0), "{flag}");
        assert!(!o.stdout.is_empty(), "{flag}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A numeric option's bad value, negative ones included (which clap took for an unknown
/// flag), is one line that names the option, the value as given and what it must be.
#[test]
fn numeric_options_name_the_option_the_value_and_the_reason() {
    let s = scenario("paper-simulation.toml");
    let dir = scratch("numeric");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let seed = "must be a seed, a whole number from 0 to 18446744073709551615";
    let index = "must be a sample index, a whole number from 0 to 999999";
    let count = "must be a number of samples, a whole number from 1 to 1000000";
    let threads = "must be a number of worker threads, a whole number from 1 to 1024";
    let seconds = "must be a number of seconds";
    let sweep = |extra: &[&'static str]| {
        let mut a = vec!["sweep", s.as_str()];
        a.extend_from_slice(extra);
        a
    };
    let simulate = |extra: &[&'static str]| {
        let mut a = vec!["simulate", s.as_str()];
        a.extend_from_slice(extra);
        a
    };
    for (args, line) in [
        (
            sweep(&["--seed", "1", "--sample", "-1"]),
            format!("--sample -1: {index}"),
        ),
        (
            sweep(&["--seed", "1", "--sample", "2.5"]),
            format!("--sample 2.5: {index}"),
        ),
        (
            sweep(&["--seed", "1", "--sample", "1000000"]),
            format!("--sample 1000000: {index}"),
        ),
        (
            sweep(&["--seed", "1", "--samples", "-3"]),
            format!("--samples -3: {count}"),
        ),
        (
            sweep(&["--seed", "1", "--samples", "0"]),
            format!("--samples 0: {count}"),
        ),
        (
            sweep(&["--seed", "-1", "--samples", "2"]),
            format!("--seed -1: {seed}"),
        ),
        (
            sweep(&["--seed", "1.5", "--sample", "2"]),
            format!("--seed 1.5: {seed}"),
        ),
        (
            sweep(&["--seed", "1", "--samples", "2", "--threads", "-2"]),
            format!("--threads -2: {threads}"),
        ),
        (
            sweep(&["--seed", "1", "--samples", "2", "--duration", "soon"]),
            format!("--duration soon: {seconds}"),
        ),
        (simulate(&["--seed", "-7"]), format!("--seed -7: {seed}")),
        (simulate(&["--seed", "1e3"]), format!("--seed 1e3: {seed}")),
        (
            simulate(&["--horizon", "long"]),
            format!("--horizon long: {seconds}"),
        ),
        (
            vec!["assumptions", s.as_str(), "--threads", "0"],
            format!("--threads 0: {threads}"),
        ),
        // The choice options in the same form, with their choices in words.
        (
            simulate(&["--controller", "pid"]),
            "--controller pid: must be passivity or rhc".into(),
        ),
        (
            simulate(&["--planner", "OFF"]),
            "--planner OFF: must be on or off".into(),
        ),
        (
            simulate(&["--controller="]),
            "--controller needs a value: passivity or rhc".into(),
        ),
    ] {
        let mut a = args.clone();
        a.extend(["--out", o]);
        let head = format!("pvfc: error: {line}");
        expect_rejected(&a, 2, &[&head, "pvfc --help"], &out);
    }
    // Text beginning with `-` after a numeric option is an unknown flag to clap, whose tip
    // (`use '-- -x'`) would pass a positional value, not the option's: left out.
    let o2 = pvfc(&["sweep", &s, "--samples", "2", "--seed", "-x", "--out", o]);
    assert_eq!(o2.status.code(), Some(2));
    assert_eq!(
        stderr(&o2).trim_end(),
        "pvfc: error: unexpected argument '-x' found (see pvfc --help)"
    );
    assert!(!out.exists());
    // A negative number of seconds reaches the scenario's check, which names the key too.
    expect_rejected(
        &["simulate", &s, "--duration", "-1", "--out", o],
        2,
        &["time.duration (--duration) = -1: must be a finite number > 0"],
        &out,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn out_at_or_below_a_file_is_a_command_line_error() {
    let dir = scratch("outfile");
    let file = dir.join("f.txt");
    std::fs::write(&file, "mine").unwrap();
    let below = file.join("out");
    for (out, needle) in [(&file, "not a folder"), (&below, "f.txt is not a folder")] {
        let o = short_run(out);
        assert_eq!(o.status.code(), Some(2));
        let e = stderr(&o);
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        assert!(
            e.contains(needle) && e.contains(&out.display().to_string()),
            "{e}"
        );
        let o = pvfc(&["reproduce", "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sensor_limits_and_devices_are_scenario_errors_with_exit_2() {
    let dir = scratch("sensor");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let base = std::fs::read_to_string(scenario("paper-simulation.toml")).unwrap();
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let late = write(
        "late.toml",
        base.replacen("latency = 0.0 ", "latency = 201.0 ", 1),
    );
    expect_rejected(
        &["simulate", &late, "--out", o],
        2,
        &["sensor.latency = 201", "below time.duration = 1.5"],
        &out,
    );
    let fast = write(
        "fast.toml",
        base.replacen("# frame_rate omitted", "frame_rate = 1e12\n#", 1),
    );
    expect_rejected(
        &["simulate", &fast, "--out", o],
        2,
        &["sensor.frame_rate = 1e12", "1/time.dt = 500"],
        &out,
    );
    for device in ["/dev/zero", "/dev/urandom"] {
        expect_rejected(
            &["simulate", device, "--out", o],
            2,
            &[device, "not a regular file"],
            &out,
        );
    }
    expect_rejected(
        &[
            "simulate",
            &scenario("paper-simulation.toml"),
            "--duration",
            "0.003",
            "--out",
            o,
        ],
        2,
        &["time.duration (--duration) = 0.003", "whole number"],
        &out,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn simulate_judges_its_run_by_the_sweep_criteria() {
    let dir = scratch("verdict");
    let out = dir.join("out");
    let sim = scenario("paper-simulation.toml");
    let judge = |extra: &[&str]| {
        let mut args = vec!["simulate", &sim, "--json", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = pvfc(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
        let num = |k: &str| v[k].as_f64().unwrap();
        // The file's [sweep] tolerances: 2 mm and 0.5 degrees.
        let within = num("final_position_error") < 0.002 && num("final_rotation_error_deg") < 0.5;
        (
            v["outcome"].as_str().unwrap().to_string(),
            num("max_abs_eta"),
            within,
        )
    };
    // The paper's proposed scheme keeps every feature in view and ends at the target.
    let (outcome, eta, within) = judge(&[]);
    assert_eq!(
        (outcome.as_str(), eta < 1.0, within),
        ("success", true, true)
    );
    // Without the planner a feature leaves the view (Table 1's constant target).
    let (outcome, eta, _) = judge(&["--planner", "off"]);
    assert_eq!((outcome.as_str(), eta >= 1.0), ("fov_violation", true));
    // Stopped after 0.2 s the camera is in view but not yet at the target.
    let (outcome, eta, within) = judge(&["--duration", "0.2"]);
    assert_eq!(
        (outcome.as_str(), eta < 1.0, within),
        ("not_converged", true, false)
    );
    // The text says by which tolerances.
    let o = pvfc(&["simulate", &sim, "--out", out.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("outcome: success (in view throughout, no stall; final error against 0.002 m and 0.5 deg"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_folder_of_another_command_gets_a_warning() {
    let dir = scratch("mixed");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // What `pvfc reproduce` left there.
    std::fs::write(
        out.join("provenance.json"),
        r#"{"program": "pvfc", "command_line": ["/usr/bin/pvfc", "reproduce", "--out", "out"]}"#,
    )
    .unwrap();
    std::fs::write(out.join("table1.md"), "kept").unwrap();
    let o = short_run(&out);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    let warning = e
        .lines()
        .find(|l| l.contains("warning"))
        .unwrap_or_default();
    assert!(
        warning.contains("holds the output of `pvfc reproduce --out out` (its provenance.json)")
            && warning.contains("keeps its files of other names")
            && warning.contains("give another --out"),
        "{e}"
    );
    assert!(out.join("table1.md").is_file());
    // The folder is now simulate's: a second run into it is not warned.
    let o = short_run(&out);
    assert!(
        o.status.success() && !stderr(&o).contains("warning"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The warning of a folder of another kind of output compares what decides the files'
/// names, not the subcommand alone: a sweep's files and one sample's, two samples' (or two
/// seeds'), another scenario's copy. A command of the same kind replaces every file and is
/// not warned.
#[test]
fn the_warning_of_another_output_compares_what_names_the_files() {
    let dir = scratch("kinds");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let s = scenario("paper-simulation.toml");
    let run = |args: &[&str]| {
        let mut a = args.to_vec();
        a.extend(["--out", o]);
        let r = pvfc(&a);
        assert!(r.status.success(), "{args:?}: {}", stderr(&r));
        let warnings: Vec<String> = stderr(&r)
            .lines()
            .filter(|l| l.starts_with("pvfc: warning: --out"))
            .map(str::to_string)
            .collect();
        assert!(warnings.len() <= 1, "{warnings:?}");
        warnings.into_iter().next()
    };
    let sweep = [
        "sweep",
        &s,
        "--duration",
        "0.004",
        "--seed",
        "1",
        "--samples",
        "1",
    ];
    let sample = |i: &'static str, seed: &'static str| {
        vec![
            "sweep",
            s.as_str(),
            "--duration",
            "0.004",
            "--seed",
            seed,
            "--sample",
            i,
        ]
    };
    assert_eq!(run(&sweep), None, "a new folder");
    // One sample's files into a sweep's folder, then the reverse.
    let w = run(&sample("3", "1")).expect("a sample's files beside a sweep's");
    assert!(
        w.contains("holds the output of `pvfc sweep ") && w.contains("--samples 1 --out"),
        "{w}"
    );
    assert!(w.contains("keeps its files of other names"), "{w}");
    assert_eq!(run(&sample("3", "1")), None, "the same sample again");
    let w = run(&sample("4", "1")).expect("another sample's files");
    assert!(w.contains("--seed 1 --sample 3 --out"), "{w}");
    let w = run(&sample("4", "2")).expect("another seed's draw");
    assert!(w.contains("--seed 1 --sample 4 --out"), "{w}");
    assert!(run(&sweep).is_some(), "a sweep into a sample's folder");
    // Another sweep (its seed and count do not change the names) is not warned.
    let mut other = sweep.to_vec();
    other[5] = "9";
    assert_eq!(run(&other), None);
    // A simulate of another scenario file leaves the first file's copy.
    let copy = dir.join("copy.toml");
    std::fs::copy(&s, &copy).unwrap();
    let simulate = ["simulate", &s, "--duration", "0.002"];
    assert!(run(&simulate).is_some(), "simulate into a sweep's folder");
    assert_eq!(run(&simulate), None);
    let w = run(&["simulate", copy.to_str().unwrap(), "--duration", "0.002"])
        .expect("another scenario's copy");
    assert!(
        w.contains("paper-simulation.toml --duration 0.002 --out"),
        "{w}"
    );
    assert!(out.join("scenarios/paper-simulation.toml").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_project_folder_as_out_keeps_the_users_scenarios() {
    // `--out PROJECT` where PROJECT/scenarios holds the user's own files: the run's copy of
    // the file it read goes beside them, nothing of theirs is removed.
    let dir = scratch("project");
    let project = dir.join("proj");
    let own = project.join("scenarios");
    std::fs::create_dir_all(&own).unwrap();
    let text = std::fs::read_to_string(scenario("paper-simulation.toml")).unwrap();
    std::fs::write(own.join("paper-simulation.toml"), &text).unwrap();
    std::fs::write(own.join("mine.toml"), "# mine").unwrap();
    std::fs::write(own.join("NOTES.md"), "notes").unwrap();
    let o = pvfc(&[
        "simulate",
        own.join("paper-simulation.toml").to_str().unwrap(),
        "--duration",
        "0.01",
        "--out",
        project.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |f: &str| std::fs::read_to_string(own.join(f)).unwrap();
    assert_eq!(read("mine.toml"), "# mine");
    assert_eq!(read("NOTES.md"), "notes");
    assert_eq!(read("paper-simulation.toml"), text);
    assert!(project.join("summary.json").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A CSV's lines without its wall-time column `update_us`.
fn without_wall_time(text: &str) -> Vec<String> {
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|c| *c == "update_us").unwrap();
    text.lines()
        .map(|l| {
            let mut cells: Vec<&str> = l.split(',').collect();
            cells.remove(wall);
            cells.join(",")
        })
        .collect()
}

#[test]
fn a_run_that_fails_after_its_first_period_keeps_the_periods_before() {
    // The emulated experiment's residual first exceeds 0.19 at t = 0.87 s (its pixel noise
    // makes |F| jump), so with that divergence bound the solver fails at period 88 of 1500.
    let dir = scratch("partial");
    let base = std::fs::read_to_string(scenario("paper-experiment.toml")).unwrap();
    let file = dir.join("bound.toml");
    assert!(base.contains("divergence_bound = 1e6"));
    std::fs::write(
        &file,
        base.replacen("divergence_bound = 1e6", "divergence_bound = 0.19", 1),
    )
    .unwrap();
    let (partial, whole) = (dir.join("partial"), dir.join("whole"));
    let o = pvfc(&[
        "simulate",
        file.to_str().unwrap(),
        "--out",
        partial.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    let last = e.trim_end().lines().last().unwrap();
    for needle in ["diverged at t = 0.87", "the 87 periods before it are in"] {
        assert!(last.contains(needle), "{needle:?} not in {last}");
    }
    // The failure's time once, not also in front of the solver's own words.
    assert_eq!(last.matches("t = ").count(), 1, "{last}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("stopped after 87 of 1500 periods") && stdout.contains("solver_failure"),
        "{stdout}"
    );
    let first = stdout.lines().next().unwrap_or_default();
    assert_eq!(first.matches("t = ").count(), 1, "{first}");
    for f in [
        "image.svg",
        "errors.svg",
        "provenance.json",
        "scenarios/bound.toml",
    ] {
        assert!(partial.join(f).is_file(), "{f} missing");
    }
    let read = |out: &Path, f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    let summary = |out: &Path| -> serde_json::Value {
        serde_json::from_str(&read(out, "summary.json")).unwrap()
    };
    let s = summary(&partial);
    assert_eq!(s["outcome"], "solver_failure");
    assert_eq!(s["failure_time"], 0.87);
    assert!(s["failure"].as_str().unwrap().contains("diverged"), "{s}");
    assert_eq!(
        s["failure"].as_str().unwrap().matches("t = ").count(),
        1,
        "{s}"
    );
    // What it kept is what a run that ends at the failure's period computes by itself.
    let o = pvfc(&[
        "simulate",
        file.to_str().unwrap(),
        "--duration",
        "0.87",
        "--out",
        whole.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let w = summary(&whole);
    assert!(w["failure"].is_null() && w["failure_time"].is_null(), "{w}");
    // paper-experiment.toml has no [sweep] tolerances: a completed run in view is not judged.
    assert!(w["outcome"].is_null(), "{w}");
    // Every figure of the failed run says where it stopped; the whole run's do not.
    for f in [
        "state_norm.svg",
        "image.svg",
        "pose_error.svg",
        "errors.svg",
        "poses.svg",
    ] {
        let mark = "stopped at t = 0.87 s: solver_failure";
        assert!(read(&partial, f).contains(mark), "{f}: no mark");
        assert!(!read(&whole, f).contains("stopped at"), "{f}: a mark");
    }
    let kept = without_wall_time(&read(&partial, "timeseries.csv"));
    assert_eq!(kept.len(), 1 + 87, "header and 87 periods");
    assert_eq!(kept, without_wall_time(&read(&whole, "timeseries.csv")));
    // Every figure but the failure's and the wall times (the cost interval too: both are
    // clipped to the periods run).
    let differ = ["outcome", "failure", "failure_time"];
    let fields = s.as_object().unwrap();
    assert_eq!(fields.len(), w.as_object().unwrap().len());
    for (key, value) in fields {
        if !differ.contains(&key.as_str()) && !key.ends_with("_update_us") {
            assert_eq!(value, &w[key], "{key}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failed_run_leaves_the_old_folder_and_a_good_one_keeps_other_files() {
    let dir = scratch("integrity");
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("notes")).unwrap();
    std::fs::write(out.join("timeseries.csv"), "old").unwrap();
    std::fs::write(out.join("mine.txt"), "keep").unwrap();
    std::fs::write(out.join("notes/n.txt"), "keep too").unwrap();
    let before = snapshot(&out);
    let base = std::fs::read_to_string(scenario("paper-simulation.toml")).unwrap();
    let stuck = dir.join("stuck.toml");
    std::fs::write(
        &stuck,
        base.replacen(
            "max_steps_per_advance = 200000",
            "max_steps_per_advance = 3",
            1,
        ),
    )
    .unwrap();
    let o = out.to_str().unwrap();
    let r = pvfc(&["simulate", stuck.to_str().unwrap(), "--out", o]);
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    // (Compared without printing both folders' bytes on a failure.)
    assert!(
        snapshot(&out) == before,
        "a run that failed in its first period changes nothing"
    );
    // A folder where the summary goes is replaced with the rest of the set.
    std::fs::create_dir(out.join("summary.json")).unwrap();
    let r = short_run(&out);
    assert!(r.status.success(), "{}", stderr(&r));
    let after = snapshot(&out);
    let names: Vec<&str> = after.iter().map(|(n, _)| n.as_str()).collect();
    for f in [
        "timeseries.csv",
        "summary.json",
        "state_norm.svg",
        "mine.txt",
        "notes/n.txt",
    ] {
        assert!(names.contains(&f), "{f} missing from {names:?}");
    }
    assert_eq!(
        std::fs::read_to_string(out.join("mine.txt")).unwrap(),
        "keep"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    assert_eq!(csv.lines().count(), 11, "header and 10 periods");
    // Nothing is left beside the folder.
    let beside: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(beside.len(), 2, "{beside:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The folders of an output folder keep their modes through a run, at every level: a
/// user's private folder kept beside the outputs (and `scenarios/`, which the run writes
/// into) came back as 755, readable by everyone.
#[test]
fn a_run_keeps_the_modes_of_the_folders_it_carries_over() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = scratch("modes");
    let out = dir.join("out");
    let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o7777;
    let set = |p: &Path, m: u32| {
        std::fs::create_dir_all(p).unwrap();
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).unwrap();
    };
    set(&out.join("mine/deep"), 0o700);
    set(&out.join("mine"), 0o700);
    set(&out.join("scenarios"), 0o750);
    std::fs::write(out.join("mine/deep/notes.txt"), "mine").unwrap();
    let o = short_run(&out);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("summary.json").is_file());
    for (folder, m) in [("mine", 0o700), ("mine/deep", 0o700), ("scenarios", 0o750)] {
        assert_eq!(
            mode(&out.join(folder)),
            m,
            "{folder}: {:o}",
            mode(&out.join(folder))
        );
    }
    assert_eq!(
        std::fs::read_to_string(out.join("mine/deep/notes.txt")).unwrap(),
        "mine"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `pvfc args` run from folder `cwd`.
fn pvfc_in(cwd: &Path, args: &[&str]) -> Output {
    pvfc_tests::run_in(env!("CARGO_BIN_EXE_pvfc"), cwd, args)
}

/// Names of the entries of `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn reproduce_refuses_a_name_that_leaves_the_folder_or_is_used_twice() {
    let root = scratch("names");
    let work = root.join("a/b");
    let sc = work.join("sc");
    let out = work.join("out");
    reproduce_inputs(&sc, None, "coplanar-square.toml", |t| {
        t.replacen("\"coplanar-square\"", "\"../../evil\"", 1)
    });
    let o = pvfc_in(&work, &["reproduce", "--scenarios", "sc", "--out", "out"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    assert!(
        e.contains("coplanar-square.toml:7:8: name = \"../../evil\": "),
        "{e}"
    );
    assert_eq!(names(&root), ["a"], "nothing written outside --out");
    assert!(!out.exists());
    // Two files of one name: the runs and CSVs of one would replace the other's.
    reproduce_inputs(&sc, None, "coplanar-square.toml", |t| {
        t.replacen("\"coplanar-square\"", "\"paper-simulation\"", 1)
    });
    let o = pvfc_in(&work, &["reproduce", "--scenarios", "sc", "--out", "out"]);
    refused_in_one_line(
        o.status,
        &stderr(&o),
        2,
        &[
            "--scenarios sc",
            "paper-simulation.toml and coplanar-square.toml",
            "name = \"paper-simulation\"",
        ],
        &out,
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// A copy of the four scenario files of `reproduce` in `dir`, each shortened to `duration`
/// s (its cost interval too) when one is given, with `edit` applied to the file `edited`.
fn reproduce_inputs(
    dir: &Path,
    duration: Option<&str>,
    edited: &str,
    edit: impl Fn(String) -> String,
) {
    std::fs::create_dir_all(dir).unwrap();
    for f in pvfc_sim::reproduce::FILES {
        let text = std::fs::read_to_string(scenario(f)).unwrap();
        let mut text: String = match duration {
            None => text,
            Some(duration) => text
                .lines()
                .map(|l| match l.split_once(" = ") {
                    Some(("duration" | "cost_interval", _)) => {
                        format!("{} = {duration}\n", &l[..l.find(' ').unwrap()])
                    }
                    _ => format!("{l}\n"),
                })
                .collect(),
        };
        if f == edited {
            text = edit(text);
        }
        std::fs::write(dir.join(f), text).unwrap();
    }
}

/// `pvfc reproduce` names a CSV by the scenario's name and the horizon: a name at its longest
/// and a horizon with the longest text still give names that can be written (a horizon of
/// 1e-300 was written as 302 digits, which no file name holds, after every run).
#[test]
fn reproduce_writes_the_csvs_of_a_long_name_and_a_tiny_horizon() {
    let dir = scratch("long-names");
    let (sc, out) = (dir.join("sc"), dir.join("out"));
    let name = "n".repeat(200);
    reproduce_inputs(&sc, Some("0.02"), "paper-simulation.toml", |t| {
        t.replacen("\"paper-simulation\"", &format!("\"{name}\""), 1)
            .replacen(
                "horizons = [0.04, 0.4, 1.0]",
                "horizons = [2.2250738585072014e-308]",
                1,
            )
            .replacen(
                "paper_rhc_costs = [0.5826, 0.5813, 0.5799]",
                "paper_rhc_costs = [0.5]",
                1,
            )
    });
    let o = pvfc(&[
        "reproduce",
        "--scenarios",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = format!("{name}_rhc_T2.2250738585072014e-308_constant.csv");
    assert!(out.join(&csv).is_file(), "{csv} missing");
    let t1 = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(t1.contains("(T = 2.2250738585072014e-308 s)"), "{t1}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `pvfc args`, killed if it has not ended after `seconds` (a failure of the test): its
/// exit status and stderr.
fn pvfc_within(args: &[&str], seconds: u64) -> (std::process::ExitStatus, String) {
    pvfc_tests::run_within(Command::new(env!("CARGO_BIN_EXE_pvfc")).args(args), seconds)
        .unwrap_or_else(|| panic!("pvfc {args:?} still running after {seconds} s"))
}

/// The record of an earlier output in `--out` is read only when it is a small regular
/// file: a FIFO named provenance.json blocked the run before it began, for ever, and
/// SIGINT could not stop it; a link to /dev/zero filled the memory.
#[test]
fn an_earlier_record_that_is_no_file_does_not_stop_a_run() {
    let dir = scratch("record");
    for (name, make) in [("fifo", "mkfifo" as &str), ("zero", "ln")] {
        let out = dir.join(name);
        std::fs::create_dir_all(&out).unwrap();
        let record = out.join("provenance.json");
        let made = match make {
            "mkfifo" => Command::new("mkfifo").arg(&record).status().unwrap(),
            _ => Command::new("ln")
                .arg("-s")
                .arg("/dev/zero")
                .arg(&record)
                .status()
                .unwrap(),
        };
        assert!(made.success());
        let (status, e) = pvfc_within(&short_run_args(&out).each_ref().map(String::as_str), 60);
        assert!(status.success(), "{name}: {e}");
        assert!(
            std::fs::symlink_metadata(&record).unwrap().is_file(),
            "{name}"
        );
        assert!(out.join("summary.json").is_file(), "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `pvfc reproduce` keeps every period of its runs in memory: a file whose runs would keep
/// more than the bound is refused before anything runs (a 2000 s simulation, 1e6 periods
/// in each of its 8 runs, ran on to many gigabytes instead).
#[test]
fn reproduce_refuses_runs_it_cannot_keep_in_memory() {
    let dir = scratch("too-long");
    let (sc, out) = (dir.join("sc"), dir.join("out"));
    reproduce_inputs(&sc, Some("0.02"), "paper-simulation.toml", |t| {
        t.replacen("duration = 0.02\n", "duration = 2000\n", 1)
    });
    let (status, e) = pvfc_within(
        &[
            "reproduce",
            "--scenarios",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        60,
    );
    refused_in_one_line(
        status,
        &e,
        2,
        &[
            "pvfc: error: --scenarios ",
            "paper-simulation",
            "8 runs",
            "1000000 periods",
            "time.duration = 2000",
            "at most 500000",
        ],
        &out,
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Whether this process runs as root (its new files are owned by uid 0).
fn is_root(dir: &Path) -> bool {
    use std::os::unix::fs::MetadataExt as _;
    let probe = dir.join("uid-probe");
    std::fs::write(&probe, "").unwrap();
    let uid = std::fs::metadata(&probe).unwrap().uid();
    std::fs::remove_file(&probe).unwrap();
    uid == 0
}

#[test]
fn an_output_folder_that_cannot_be_replaced_is_left_unchanged() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = scratch("readonly");
    let out = dir.join("out");
    std::fs::create_dir_all(out.join("sub")).unwrap();
    std::fs::write(out.join("summary.json"), "old").unwrap();
    std::fs::write(out.join("sub/n.txt"), "keep").unwrap();
    // A folder whose entries this process may not remove: mode 555, or for root (who may
    // remove anything a mode forbids) an immutable folder inside it.
    let chattr = |flag: &str| {
        // Unlocked wherever it went (a failed commit may leave it in a folder beside).
        let subs: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path().join("sub"))
            .filter(|p| flag == "+i" || p.is_dir())
            .filter(|p| flag == "-i" || p.starts_with(&out))
            .collect();
        subs.iter().all(|sub| {
            Command::new("chattr")
                .arg(flag)
                .arg(sub)
                .status()
                .is_ok_and(|s| s.success())
        })
    };
    let mode = |m: u32| std::fs::set_permissions(&out, std::fs::Permissions::from_mode(m)).is_ok();
    let root = is_root(&dir);
    let before = snapshot(&out);
    if !(if root { chattr("+i") } else { mode(0o555) }) {
        eprintln!("skipped: as root, and chattr +i is not available here");
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    let mode_locked = std::fs::metadata(&out).unwrap().permissions().mode();
    let o = short_run(&out);
    let now = snapshot(&out);
    let mode_after = std::fs::metadata(&out).unwrap().permissions().mode();
    let beside = names(&dir);
    if root {
        chattr("-i");
    } else {
        mode(0o755);
    }
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    let errors: Vec<&str> = e.lines().filter(|l| l.contains("error")).collect();
    assert_eq!(errors.len(), 1, "{e}");
    assert!(errors[0].contains("left unchanged"), "{e}");
    let head = format!(
        "pvfc: error: --out {}: cannot replace the folder",
        out.display()
    );
    assert!(errors[0].starts_with(&head), "{e}");
    assert!(!errors[0].contains(".pvfc-"), "names the user's path: {e}");
    assert_eq!(now, before, "the old folder is unchanged");
    assert_eq!(mode_after, mode_locked, "and keeps its mode");
    assert_eq!(beside, ["out"], "nothing is left beside it");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn out_paths_that_are_links_the_current_folder_or_no_folder_name() {
    let dir = scratch("outpaths");
    let s = scenario("paper-simulation.toml");
    let run =
        |cwd: &Path, out: &str| pvfc_in(cwd, &["simulate", &s, "--duration", "0.02", "--out", out]);
    // A link to a folder is followed: the folder gets the output, the link stays.
    std::fs::create_dir(dir.join("real")).unwrap();
    std::fs::write(dir.join("real/mine.txt"), "keep").unwrap();
    std::os::unix::fs::symlink("real", dir.join("link")).unwrap();
    let o = run(&dir, "link");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::symlink_metadata(dir.join("link"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(dir.join("real/summary.json").is_file());
    assert_eq!(
        std::fs::read_to_string(dir.join("real/mine.txt")).unwrap(),
        "keep"
    );
    assert_eq!(names(&dir), ["link", "real"]);
    std::os::unix::fs::symlink("nowhere", dir.join("dangling")).unwrap();
    let sub = dir.join("sub");
    std::fs::create_dir(&sub).unwrap();
    for (cwd, out, needle) in [
        (&dir, "dangling", "symbolic link to nowhere"),
        (&dir, "/", "--out /: "),
        (&dir, "nothing/..", "--out nothing/..: ends in"),
        (&dir, ".", "--out .: is the current folder"),
        (&sub, "..", "--out ..: is the current folder or contains it"),
        (&sub, "../sub", "--out ../sub: is the current folder"),
    ] {
        let o = run(cwd, out);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{out}: {e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        assert!(e.contains(needle), "{needle:?} not in {e}");
    }
    assert_eq!(names(&dir), ["dangling", "link", "real", "sub"]);
    assert!(names(&sub).is_empty());
    // A place no folder can be made: the option and the user's path are named, not the
    // staging folder.
    for (out, reason) in [
        ("/proc/pvfc-test-out", "cannot create a folder beside it"),
        (
            "/proc/pvfc-test-out/deeper/out",
            "cannot create its folder /proc/pvfc-test-out/deeper: ",
        ),
    ] {
        let o = run(&dir, out);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert_eq!(e.trim_end().lines().count(), 1, "{e}");
        assert!(
            e.starts_with(&format!("pvfc: error: --out {out}: {reason}")),
            "{e}"
        );
        assert!(!e.contains(".pvfc-"), "{e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn stale_staging_folders_of_ended_runs_are_removed_and_reported() {
    let dir = scratch("stale");
    let out = dir.join("out");
    // Left by a killed run whose process is gone (no process has the largest id).
    let dead = dir.join(format!(".out.pvfc-{}.new", u32::MAX));
    std::fs::create_dir(&dead).unwrap();
    std::fs::write(dead.join("timeseries.csv"), "partial").unwrap();
    // Not this output's, not the exact pattern, or a running process's (this test's).
    let kept = [
        format!(".other.pvfc-{}.new", u32::MAX),
        format!(".out.pvfc-{}.new.bak", u32::MAX),
        ".out.pvfc-x1.new".to_string(),
        format!(".out.pvfc-{}.new", std::process::id()),
    ];
    for k in &kept {
        std::fs::create_dir(dir.join(k)).unwrap();
    }
    let o = short_run(&out);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    let notes: Vec<&str> = e.lines().filter(|l| l.contains("killed")).collect();
    assert_eq!(notes.len(), 1, "{e}");
    assert!(notes[0].contains(&dead.display().to_string()), "{e}");
    let mut expected: Vec<String> = kept.to_vec();
    expected.push("out".into());
    expected.sort();
    assert_eq!(names(&dir), expected);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn progress_is_plain_lines_when_stderr_is_not_a_terminal() {
    let dir = scratch("progress");
    let out = dir.join("out");
    let o = pvfc(&[
        "simulate",
        &scenario("paper-simulation.toml"),
        "--duration",
        "0.1",
        "--out",
        out.to_str().unwrap(),
    ]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    let lines: Vec<&str> = e.lines().collect();
    assert_eq!(lines.len(), 10, "one line per tenth: {e}");
    for (i, l) in lines.iter().enumerate() {
        let head = format!("pvfc: paper-simulation: {}%, ", 10 * (i + 1));
        assert!(l.starts_with(&head) && l.ends_with(" s"), "{l}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn small_command_line_mends() {
    let dir = scratch("mends");
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let s = scenario("paper-simulation.toml");
    // A horizon for a law without one.
    expect_rejected(
        &[
            "simulate",
            &s,
            "--controller",
            "passivity",
            "--horizon",
            "0.1",
            "--out",
            o,
        ],
        2,
        &[
            "--horizon 0.1",
            "passivity law has no horizon",
            "--controller passivity",
        ],
        &out,
    );
    // clap's list of missing arguments follows its colon.
    expect_rejected(&["simulate"], 2, &["were not provided: <SCENARIO>"], &out);
    let help = pvfc(&["simulate", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("ref. [13]") && !help.contains('\\'), "{help}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A reader of stdout and stderr that went away (`pvfc .. | head -1`) does not stop the run:
/// its progress and result lines are dropped, the output folder is written and the exit
/// is 0. The pipes are closed before the child writes anything, so every line it writes
/// meets a closed pipe (it had panicked on the first, exit 101, nothing written).
#[test]
fn closed_stdout_and_stderr_do_not_stop_a_run() {
    use std::process::Stdio;
    let dir = scratch("closed-pipes");
    let paper = scenario("paper-simulation.toml");
    for (command, written) in [("sweep", "sweep.md"), ("simulate", "summary.json")] {
        let out = dir.join(command);
        let mut args = vec![command, paper.as_str(), "--duration", "0.02"];
        if command == "sweep" {
            args.extend(["--samples", "4", "--seed", "1"]);
        } else {
            args.push("--json");
        }
        args.extend(["--out", out.to_str().unwrap()]);
        let mut child = Command::new(env!("CARGO_BIN_EXE_pvfc"))
            .args(&args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("pvfc runs");
        drop(child.stdout.take());
        drop(child.stderr.take());
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(0), "{command}: {status:?}");
        assert!(out.join(written).is_file(), "{command}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_shipped_scenario_named_from_another_folder_is_pointed_to() {
    // Run from a folder without scenarios/: the README's `pvfc simulate
    // scenarios/paper-simulation.toml` said only "No such file or directory".
    let dir = scratch("shipped-elsewhere");
    let shipped = Path::new(&scenario("paper-simulation.toml"))
        .canonicalize()
        .unwrap();
    let o = pvfc_in(
        &dir,
        &["simulate", "scenarios/paper-simulation.toml", "--out", "o"],
    );
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert_eq!(
        e.trim_end(),
        format!(
            "pvfc: error: scenarios/paper-simulation.toml: cannot read: No such file or \
             directory (os error 2); the shipped file is {}",
            shipped.display()
        )
    );
    assert_eq!(names(&dir), Vec::<String>::new(), "nothing written");
    // No hint for a name the build tree has no file of, or one outside its scenarios.
    for name in ["scenarios/nope.toml", "scenarios/../Cargo.toml"] {
        let o = pvfc_in(&dir, &["simulate", name, "--out", "o"]);
        assert_eq!(o.status.code(), Some(2));
        assert!(!stderr(&o).contains("shipped"), "{}", stderr(&o));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
