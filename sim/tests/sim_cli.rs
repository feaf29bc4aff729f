//! The `pvfc` binary end to end: the JSON of `simulate`, the files it writes, one-line
//! errors with non-zero exits, nothing written on failure, and `reproduce`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pvfc::camera::N_POINTS;

fn pvfc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pvfc"))
        .args(args)
        .output()
        .expect("pvfc runs")
}

fn scenario(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
        .display()
        .to_string()
}

/// A fresh folder under the system temp dir for one test.
fn scratch(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pvfc-cli-{test}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn four_points(test: &str) -> bool {
    if N_POINTS != 4 {
        eprintln!("{test}: skipped, the kernels are generated for {N_POINTS} points, not 4");
        return false;
    }
    true
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn simulate_json_and_outputs() {
    if !four_points("simulate_json_and_outputs") {
        return;
    }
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
        "planner_stalled",
    ] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["controller"], "rhc");
    assert_eq!(v["planner"], "off");
    assert_eq!(v["horizon"], 0.4);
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
    assert_eq!(o.status.code(), Some(code), "{}", stderr(&o));
    let e = stderr(&o);
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
    for n in needles {
        assert!(e.contains(n), "{n:?} not in {e}");
    }
    assert!(!out.exists(), "nothing may be written on failure");
    assert!(o.stdout.is_empty());
}

#[test]
fn bad_files_and_failing_runs_exit_non_zero_and_write_nothing() {
    if !four_points("bad_files_and_failing_runs_exit_non_zero_and_write_nothing") {
        return;
    }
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
        &["planner.k_cd", "-6000000", "positive"],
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
    // A solver failure mid-run (an impossible divergence bound): exit 1, nothing written.
    let diverge = write(
        "diverge.toml",
        "divergence_bound = 1e6",
        "divergence_bound = 1e-30",
    );
    expect_rejected(
        &["simulate", &diverge, "--out", o, "--json"],
        1,
        &["diverged"],
        &out,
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
    if !four_points("reproduce_writes_tables_and_figures") {
        return;
    }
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
    std::fs::remove_dir_all(&dir).unwrap();
}
