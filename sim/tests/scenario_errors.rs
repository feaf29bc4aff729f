//! Every rejection of a scenario file names the full key path, the value as written and the
//! reason, on one line with the file position; numbers are compact and control characters
//! escaped. Each test changes the shipped `paper-simulation.toml` in one place (those of
//! `[[target.waypoints]]`, `waypoints-tour.toml` and `waypoints-reached.toml`).

use std::path::PathBuf;

use pvfc::se3::PoseDistance;
use pvfc_sim::scenario::TakeOver;
use pvfc_sim::{Overrides, Scenario, run};

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

/// The text of a shipped scenario file.
fn shipped(name: &str) -> String {
    std::fs::read_to_string(path(name)).unwrap()
}

fn base() -> String {
    shipped("paper-simulation.toml")
}

/// `text` with `from` replaced by `to` once.
fn replaced(text: String, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from:?} not in the file");
    text.replacen(from, to, 1)
}

/// The shipped file with `from` replaced by `to` once.
fn sub(from: &str, to: &str) -> String {
    replaced(base(), from, to)
}

/// The one-line message of a rejected text, checked to contain every fragment.
fn rejected(text: &str, overrides: &Overrides, fragments: &[&str]) -> String {
    match Scenario::from_toml(text, "test.toml", overrides) {
        Ok(_) => panic!("accepted; expected {fragments:?}"),
        Err(e) => {
            let m = e.to_string();
            assert!(!m.contains('\n'), "one line: {m}");
            for f in fragments {
                assert!(m.contains(f), "{f:?} not in {m:?}");
            }
            m
        }
    }
}

fn reject(text: &str, fragments: &[&str]) -> String {
    rejected(text, &Overrides::default(), fragments)
}

/// 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn keys_after_a_multi_line_array_are_named_by_their_table() {
    let t = sub("seed = 1\n", "seed = 1.5\n");
    let m = reject(
        &t,
        &["sensor.seed = 1.5: must be a whole number from 0 to 18446744073709551615"],
    );
    assert!(
        m.starts_with(&format!("test.toml:{}:", line_of(&t, "seed = 1.5"))),
        "{m}"
    );
    // A key right after the points array, inside [camera].
    let t = sub("]\n\n[sensor]", "]\nseed = 1.5\n\n[sensor]");
    reject(&t, &["camera.seed", "unknown field"]);
}

#[test]
fn a_missing_table_or_key_is_named_by_its_full_path() {
    let b = base();
    let start = b.find("[initial.g_bar]").unwrap();
    let end = start + b[start..].find("\n\n").unwrap();
    let t = format!("{}{}", &b[..start], &b[end..]);
    reject(&t, &["initial.g_bar: missing"]);
    // A parameter added to the model's derivation surfaces as a required key of [weights].
    reject(&sub("rho = 1.0\n", ""), &["weights.rho: missing"]);
    reject(&sub("kappa = 2.0\n", ""), &["planner.kappa: missing"]);
    reject(&sub("dt = 0.002 ", "# dt "), &["time.dt: missing"]);
}

#[test]
fn a_unicode_key_is_not_reported_as_its_neighbour() {
    let t = sub("dt = 0.002 ", "dté = 0.002 ");
    let m = reject(&t, &[&format!("test.toml:{}:", line_of(&t, "dté"))]);
    assert!(!m.contains("time.dt "), "{m}");
    // Quoted, it is a valid key and an unknown one.
    reject(
        &sub("dt = 0.002 ", "\"dté\" = 0.002\ndt = 0.002 "),
        &["time.dté", "unknown field"],
    );
}

#[test]
fn extra_array_elements_are_rejected_with_key_value_and_count() {
    let cases = [
        (
            "xi_theta = [0.0, 0.0, 0.0]\n",
            "xi_theta = [0.0, 0.0, 0.0, \"junk\", 7]\n",
            "initial.g_co.xi_theta",
            "5 elements where 3",
        ),
        (
            "p = [0.2, 0.2, -1.35]\n",
            "p = [0.2, 0.2, -1.35, 4.0]\n",
            "initial.g_co.p",
            "4 elements where 3",
        ),
        (
            "300.0, 30.0, 30.0, 30.0, 300.0]",
            "300.0, 30.0, 30.0, 30.0, 300.0, 1.0]",
            "weights.r",
            "13 elements where 12",
        ),
        (
            "intrinsics = [1000.0, 1000.0]",
            "intrinsics = [1000.0, 1000.0, 1000.0]",
            "camera.intrinsics",
            "3 elements where 2",
        ),
        (
            "actuated = [true, true, true, true, true, true]",
            "actuated = [true, true, true, true, true, true, true]",
            "plant.actuated",
            "7 elements where 6",
        ),
        (
            "[-0.05, 0.05, 0.0],",
            "[-0.05, 0.05, 0.0, 1.0],",
            "camera.points[1]",
            "4 elements where 3",
        ),
    ];
    for (from, to, key, reason) in cases {
        let t = sub(from, to);
        let m = reject(&t, &[&format!("{key} = ["), reason]);
        assert!(m.starts_with("test.toml:"), "{m}");
    }
    // planner.ks holds two gains per point up to the controller's capacity: more is the
    // parser's error at the key, a count that does not match the points a validation error.
    let ks = "ks = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]";
    let many = format!("ks = [{}]", vec!["0.1"; 34].join(", "));
    let m = reject(
        &sub(ks, &many),
        &["planner.ks = [", "at most 32 (16 points"],
    );
    assert!(m.starts_with("test.toml:"), "{m}");
    reject(
        &sub(
            ks,
            "ks = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
        ),
        &["planner.ks has 10 entries, 8 required (two per point of camera.points"],
    );
    reject(
        &sub(ks, "ks = [0.1, 0.1, 0.1]"),
        &["planner.ks = [", "an even number of values (two per point)"],
    );
    // The field of view is a table: an extra or a missing bound is a key error.
    reject(
        &sub("y_max = 320.0 }", "y_max = 320.0, z_max = 1.0 }"),
        &["camera.fov.z_max", "unknown field"],
    );
    reject(
        &sub("y_max = 320.0 }", "}").replace(", y_min = -320.0 }", " }"),
        &["camera.fov"],
    );
    // Too few is serde's own length error.
    reject(
        &sub("p = [0.2, 0.2, -1.35]\n", "p = [0.2, 0.2]\n"),
        &["initial.g_co.p", "invalid length 2"],
    );
}

#[test]
fn wrong_types_name_the_key_and_the_value() {
    reject(
        &sub("dt = 0.002", "dt = \"fast\""),
        &["time.dt = \"fast\": must be a number"],
    );
    reject(
        &sub("[-0.05, -0.05, 0.0],", "[-0.05, \"x\", 0.0],"),
        &["camera.points[2][1] = \"x\""],
    );
    reject(
        &sub("law = \"rhc\"", "law = \"pid\""),
        &["controller.law = \"pid\"", "unknown variant"],
    );
    reject(
        &sub("planner = true ", "planner = 1 "),
        &["controller.planner = 1: must be true or false"],
    );
}

#[test]
fn numbers_are_compact_and_control_characters_escaped() {
    let m = reject(
        &sub(
            "r = [0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0]",
            &format!("r = [{}]", ["1e300"; 12].join(", ")),
        ),
        &["1e300"],
    );
    assert!(m.len() < 1100, "{} bytes: {m}", m.len());
    let m = reject(&sub("k_cd = 6e6", "k_cd = -6e6"), &["planner.k_cd = -6e6"]);
    assert!(!m.contains("6000000"), "{m}");
    let m = reject(
        &sub("law = \"rhc\"", "law = \"\\u001b[2J\\r\""),
        &["controller.law", "\\u{1b}[2J"],
    );
    assert!(!m.chars().any(char::is_control), "{m:?}");
}

#[test]
fn frame_rate_is_bounded_by_the_control_rate() {
    let t = sub(
        "# frame_rate omitted",
        "frame_rate = 1e12\n# frame_rate omitted",
    );
    let m = reject(
        &t,
        &["sensor.frame_rate = 1e12", "1/time.dt = 500", "one frame"],
    );
    assert!(
        m.starts_with(&format!("test.toml:{}:", line_of(&t, "frame_rate = 1e12"))),
        "{m}"
    );
    // Exactly one frame per period is accepted.
    let ok = sub(
        "# frame_rate omitted",
        "frame_rate = 500.0\n# frame_rate omitted",
    );
    Scenario::from_toml(&ok, "ok.toml", &Overrides::default()).unwrap();
    reject(
        &sub(
            "# frame_rate omitted",
            "frame_rate = 0.0\n# frame_rate omitted",
        ),
        &["sensor.frame_rate = 0", "> 0"],
    );
}

#[test]
fn latency_must_be_below_the_duration() {
    reject(
        &sub("latency = 0.0 ", "latency = 10.0 "),
        &["sensor.latency = 10", "below time.duration = 1.5"],
    );
    reject(
        &sub("latency = 0.0 ", "latency = 1.5 "),
        &["sensor.latency = 1.5", "below time.duration"],
    );
    let shorter = Overrides {
        duration: Some(0.1),
        ..Overrides::default()
    };
    rejected(
        &sub("latency = 0.0 ", "latency = 0.2 "),
        &shorter,
        &["sensor.latency = 0.2", "below time.duration = 0.1"],
    );
    // A latency far beyond the frame buffer, in a long run.
    reject(
        &sub("latency = 0.0 ", "latency = 900.0 ").replace("duration = 1.5 ", "duration = 1000.0 "),
        &["sensor.latency = 900", "frames in flight"],
    );
}

/// The overrides of `--duration D`.
fn duration_flag(d: f64) -> Overrides {
    Overrides {
        duration: Some(d),
        ..Overrides::default()
    }
}

#[test]
fn duration_must_be_a_whole_number_of_periods() {
    let o = duration_flag(0.003);
    let m = rejected(
        &base(),
        &o,
        &[
            "time.duration (--duration) = 0.003",
            "1.5 control periods",
            "0.002 or 0.004",
        ],
    );
    assert!(m.starts_with("test.toml: "), "no file position: {m}");
    reject(
        &sub("duration = 1.5 ", "duration = 1.5005 "),
        &["time.duration = 1.5005", "not a whole number"],
    );
    // 0.0031 / 0.002 is 1.5499999999999998 in floating point: shown as the 1.55 it is.
    reject(
        &sub("duration = 1.5 ", "duration = 0.0031 "),
        &["time.duration = 0.0031: is 1.55 control periods of time.dt = 0.002 s"],
    );
    // Rounding of decimal numbers is not a fraction of a period.
    let o = Overrides {
        duration: Some(0.3),
        ..Overrides::default()
    };
    let sc = Scenario::from_toml(&base(), "ok.toml", &o).unwrap();
    assert_eq!(sc.steps(), 150);
}

#[test]
fn every_point_shares_the_depth_sign_at_every_pose() {
    // One point behind the camera while the others are in front.
    reject(
        &sub("[0.05, -0.05, 0.05],", "[0.0, 0.0, 10.0],"),
        &[
            "initial.g_co: camera.points[3] has depth 8.65 m",
            "(depth -1.35 m at initial.g_co)",
            "every point must stay on one side at every pose",
        ],
    );
    // The estimate on the other side of the target than the start.
    reject(
        &sub(
            "[initial.g_bar]                      # observer's initial estimate. ASSUMED: exact.\np = [0.2, 0.2, -1.35]",
            "[initial.g_bar]\np = [0.2, 0.2, 1.35]",
        ),
        &["initial.g_bar: camera.points[0] has depth 1.35 m"],
    );
    // A point on the image plane.
    reject(
        &sub("[0.05, -0.05, 0.05],", "[0.05, -0.05, 1.35],"),
        &["camera.points[3] has depth 0 m: on the image plane"],
    );
}

#[test]
fn a_target_at_positive_depth_everywhere_is_accepted_and_runs() {
    // The paper's simulation mirrored to positive depth: either sign works as long as it is
    // one sign (docs/notes/conventions.md).
    let t = base()
        .replace("p = [0.2, 0.2, -1.35]", "p = [0.2, 0.2, 1.35]")
        .replace("p = [-0.22, -0.31, -1.35]", "p = [-0.22, -0.31, 1.35]");
    let o = Overrides {
        duration: Some(1.0),
        ..Overrides::default()
    };
    let sc = Scenario::from_toml(&t, "positive.toml", &o).unwrap_or_else(|e| panic!("{e}"));
    let r = run(&sc, &mut |_| {}).unwrap();
    assert!(r.summary.max_abs_eta < 1.0, "{}", r.summary.max_abs_eta);
    assert!(
        r.summary.final_position_error < 0.05,
        "{}",
        r.summary.final_position_error
    );
}

#[test]
fn only_small_regular_files_are_read() {
    let load = |p: &str| {
        Scenario::load(std::path::Path::new(p), &Overrides::default())
            .unwrap_err()
            .to_string()
    };
    for device in ["/dev/zero", "/dev/urandom"] {
        if std::path::Path::new(device).exists() {
            let m = load(device);
            assert!(m.contains("not a regular file"), "{m}");
        }
    }
    let m = load(env!("CARGO_MANIFEST_DIR"));
    assert!(m.contains("not a regular file"), "{m}");
    let big = std::env::temp_dir().join(format!("pvfc-big-{}.toml", std::process::id()));
    std::fs::write(&big, vec![b'#'; (1 << 20) + 1]).unwrap();
    let m = load(big.to_str().unwrap());
    std::fs::remove_file(&big).unwrap();
    assert!(m.contains("1048577 bytes") && m.contains("1 MiB"), "{m}");
    let bin = std::env::temp_dir().join(format!("pvfc-bin-{}.toml", std::process::id()));
    std::fs::write(&bin, [0xff, 0xfe, 0x00]).unwrap();
    let m = load(bin.to_str().unwrap());
    std::fs::remove_file(&bin).unwrap();
    assert!(m.contains("not UTF-8"), "{m}");
}

#[test]
fn planner_and_solver_values_are_checked_by_the_library_under_the_file_keys() {
    // The planner's own PlannerConfig::validate and the solver's Settings::validate, each
    // reported at the key's line with the library's requirement.
    for (from, to, fragments) in [
        (
            "stall_rate = 1e-3 ",
            "stall_rate = 0.0 ",
            ["planner.stall_rate = 0", "> 0"],
        ),
        (
            "max_steps_per_advance = 200000",
            "max_steps_per_advance = 0",
            ["planner.max_steps_per_advance = 0", "at least 1"],
        ),
        (
            "gmres_rtol = 0.0 ",
            "gmres_rtol = 1.0 ",
            ["rhc.gmres_rtol = 1", "< 1"],
        ),
    ] {
        let t = sub(from, to);
        let m = reject(&t, &fragments);
        let key = to.split(" =").next().unwrap();
        assert!(
            m.starts_with(&format!("test.toml:{}:", line_of(&t, &format!("{key} =")))),
            "{m}"
        );
    }
}

#[test]
fn a_name_must_be_a_plain_file_name_stem() {
    let t = base();
    let line = line_of(&t, "name = \"paper-simulation\"");
    for (name, written, reason) in [
        (r#""../../evil""#, r#""../../evil""#, "no `/`"),
        (r#""a\\b""#, r#""a\\b""#, "no `/` or `\\`"),
        (r#""x..y""#, r#""x..y""#, "no `..`"),
        (r#""""#, r#""""#, "must not be empty"),
        (
            r#""a\u001b[31mb""#,
            r#""a\u{1b}[31mb""#,
            "control characters",
        ),
        (r#""nul\u0000""#, r#""nul\0""#, "NUL"),
    ] {
        let m = reject(
            &sub("name = \"paper-simulation\"", &format!("name = {name}")),
            &[&format!("name = {written}: "), reason],
        );
        assert!(m.starts_with(&format!("test.toml:{line}:8: ")), "{m}");
    }
    // A file name has at most 255 bytes, and reproduce adds up to 43 to the name.
    let long = "\u{e9}".repeat(101);
    let m = reject(
        &sub("name = \"paper-simulation\"", &format!("name = \"{long}\"")),
        &["name = ", "202 bytes", "at most 200"],
    );
    assert!(m.starts_with(&format!("test.toml:{line}:8: ")), "{m}");
    let t = sub(
        "name = \"paper-simulation\"",
        &format!("name = \"{}\"", "a".repeat(200)),
    );
    assert!(Scenario::from_toml(&t, "test.toml", &Overrides::default()).is_ok());
    // Spaces and dots inside a name are file-name characters.
    let t = sub("name = \"paper-simulation\"", "name = \"paper sim.v2\"");
    assert!(Scenario::from_toml(&t, "test.toml", &Overrides::default()).is_ok());
}

#[test]
fn a_seed_reads_the_flag_s_whole_range() {
    for seed in [i64::MAX as u64 + 1, u64::MAX] {
        let t = sub("seed = 1\n", &format!("seed = {seed}\n"));
        let s = Scenario::from_toml(&t, "test.toml", &Overrides::default()).unwrap();
        assert_eq!(s.sensor.seed, seed);
    }
    let t = sub("seed = 1\n", "seed = 18446744073709551616\n");
    let m = reject(&t, &["sensor.seed = 18446744073709551616"]);
    assert!(
        m.starts_with(&format!("test.toml:{}:8: ", line_of(&t, "seed = 1844"))),
        "{m}"
    );
}

#[test]
fn a_duplicate_key_or_table_is_named() {
    let t = sub("rho = 1.0\n", "rho = 1.0\nrho = 2.0\n");
    let m = reject(&t, &["rho: duplicate key"]);
    assert!(
        m.starts_with(&format!("test.toml:{}:1: ", line_of(&t, "rho = 2.0"))),
        "{m}"
    );
    let t = sub("[controller]\n", "[weights]\n[controller]\n");
    let m = reject(&t, &["weights: duplicate key"]);
    let second = t[..t.rfind("[weights]").unwrap()].matches('\n').count() + 1;
    assert!(m.starts_with(&format!("test.toml:{second}:2: ")), "{m}");
}

#[test]
fn every_camera_and_planner_problem_is_named_at_its_key() {
    // Several problems at once, all from the library's checks: each is reported, by its key,
    // at its value's line and column, in one message.
    let mut t = base();
    for (from, to) in [
        (
            "intrinsics = [1000.0, 1000.0]",
            "intrinsics = [-1000.0, nan]",
        ),
        ("x_min = -240.0", "x_min = 240.0"),
        ("y_max = 320.0", "y_max = inf"),
        ("    [-0.05, 0.05, 0.0],", "    [-0.05, nan, 0.0],"),
        ("k_cd = 6e6", "k_cd = 0.0"),
        (
            "ks = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
            "ks = [0.1, 0.1, -0.1, 0.1, 0.1, 0.1, 0.1, 0.1]",
        ),
        ("rtol = 1e-8 ", "rtol = -1e-8 "),
        (
            "max_steps_per_advance = 200000",
            "max_steps_per_advance = 0",
        ),
        ("stall_rate = 1e-3 ", "stall_rate = 0.0 "),
    ] {
        assert!(t.contains(from), "{from:?} not in the file");
        t = t.replacen(from, to, 1);
    }
    // (key, message, the text right before its value, after the key's table header)
    let expected = [
        (
            "camera.points[1][1]",
            "camera.points[1][1] = NaN: not a finite number",
            "    [-0.05, ",
        ),
        (
            "camera.intrinsics[0]",
            "camera.intrinsics[0] (lx) = -1000: must be positive",
            "intrinsics = [",
        ),
        (
            "camera.intrinsics[1]",
            "camera.intrinsics[1] = NaN: not a finite number",
            "intrinsics = [-1000.0, ",
        ),
        (
            "camera.fov.x_min",
            "camera.fov.x: minimum 240 is not below maximum 240",
            "x_min = ",
        ),
        (
            "camera.fov.y_max",
            "camera.fov.y_max = inf: not a finite number",
            "y_max = ",
        ),
        (
            "planner.k_cd",
            "planner.k_cd = 0: must be positive",
            "k_cd = ",
        ),
        (
            "planner.ks[2]",
            "planner.ks[2] = -0.1: must be positive",
            "ks = [0.1, 0.1, ",
        ),
        (
            "planner.rtol",
            "planner.rtol = -1e-8: must be finite and > 0",
            "rtol = ",
        ),
        (
            "planner.max_steps_per_advance",
            "planner.max_steps_per_advance = 0: must be at least 1",
            "max_steps_per_advance = ",
        ),
        (
            "planner.stall_rate",
            "planner.stall_rate = 0: must be finite and > 0",
            "stall_rate = ",
        ),
    ];
    let at = |before: &str, table: &str| {
        let start = t.find(table).unwrap();
        let offset = start + t[start..].find(before).unwrap() + before.len();
        let line = t[..offset].matches('\n').count() + 1;
        let column = offset - t[..offset].rfind('\n').map_or(0, |i| i + 1) + 1;
        (line, column)
    };
    let errors = match Scenario::from_toml(&t, "test.toml", &Overrides::default()) {
        Err(pvfc_sim::ScenarioError::Validation { errors, .. }) => errors,
        other => panic!("not a validation error: {other:?}"),
    };
    let keys: Vec<&str> = errors.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(keys, expected.map(|(key, _, _)| key), "{errors:#?}");
    for ((key, message, before), e) in expected.iter().zip(&errors) {
        assert_eq!(e.message, *message, "{key}");
        let table = if key.starts_with("planner") {
            "[planner]"
        } else {
            "[camera]"
        };
        assert_eq!(e.at, Some(at(before, table)), "{key}: {message}");
    }
    let m = reject(&t, &[]);
    assert!(m.starts_with("test.toml:"), "{m}");
    for (_, message, _) in expected {
        assert!(m.contains(message), "{message:?} not in {m}");
    }
}

/// A list whose every entry is a run (`reproduce.horizons`, the lists of
/// `[sweep.assumptions]`) has at most 100 entries: every run of `pvfc reproduce` and `pvfc
/// assumptions` held a copy of the scenario with its lists, so 150 000 entries of
/// `sweep.assumptions.alpha` (a 600 kB file) made `pvfc assumptions` allocate about 180 GB
/// and 60 000 horizons made `pvfc reproduce` abort out of memory before any run.
#[test]
fn lists_of_runs_have_at_most_a_hundred_entries() {
    let list = |v: &str, n: usize| format!("[{}]", vec![v; n].join(", "));
    let horizons = |n: usize| {
        sub(
            "horizons = [0.04, 0.4, 1.0]\npaper_rhc_costs = [0.5826, 0.5813, 0.5799]",
            &format!(
                "horizons = {}\npaper_rhc_costs = {}",
                list("0.04", n),
                list("0.5", n)
            ),
        )
    };
    let t = horizons(150_000);
    let m = reject(
        &t,
        &[
            "reproduce.horizons = [0.04, 0.04",
            "has 150000 entries; at most 100",
            "two runs of pvfc reproduce",
        ],
    );
    assert!(
        m.starts_with(&format!(
            "test.toml:{}:",
            line_of(&t, "horizons = [0.04, 0.04")
        )),
        "{m}"
    );
    Scenario::from_toml(&horizons(100), "ok.toml", &Overrides::default()).unwrap();
    let shipped = "alpha = [0.1, 0.3, 1.0, 3.0, 30.0, 100.0]";
    reject(
        &sub(shipped, &format!("alpha = {}", list("1.0", 150_000))),
        &[
            "sweep.assumptions.alpha = [1, 1",
            "has 150000 entries; at most 100",
            "a variant of pvfc assumptions",
        ],
    );
    let pose = "{ p = [0.0, 0.0, -1.35], xi_theta = [0.0, 0.0, 0.0] }";
    reject(
        &sub(
            "g_bar = [ ",
            &format!("g_bar = [{} ", vec![pose; 101].join(", ") + ","),
        ),
        &["sweep.assumptions.g_bar = [103 entries]", "has 103 entries"],
    );
    Scenario::from_toml(
        &sub(shipped, &format!("alpha = {}", list("1.0", 100))),
        "ok.toml",
        &Overrides::default(),
    )
    .unwrap();
}

/// `description` and `reproduce.table` are lines of the outputs, at most 1000 bytes: every
/// point of `pvfc study` holds a copy of the scenario, so a 1 MB description in a study of
/// 10 000 points asked for 10 GB (it ran out of a 4 GB limit while checking the points).
#[test]
fn a_description_or_table_name_has_at_most_a_thousand_bytes() {
    let long = "x".repeat(1_000_001);
    let t = sub("description = \"", &format!("description = \"{long}"));
    let m = reject(
        &t,
        &[
            "description = \"xxxxxxxx",
            "is 1000081 bytes; at most 1000",
            "every point of pvfc study",
        ],
    );
    assert!(m.starts_with("test.toml:7:"), "{m}");
    reject(
        &sub("table = \"Table 1\"", &format!("table = \"{long}\"")),
        &["reproduce.table = \"xxx", "is 1000001 bytes; at most 1000"],
    );
    let fits = format!("description = \"{}\"\n", "é".repeat(500));
    let text = base();
    let line = text
        .lines()
        .find(|l| l.starts_with("description = "))
        .unwrap();
    Scenario::from_toml(
        &text.replacen(line, fits.trim_end(), 1),
        "ok.toml",
        &Overrides::default(),
    )
    .unwrap();
}

/// The paper's costs in `[reproduce]` are printed beside the runs' and compared with them:
/// a NaN, an infinity or a negative cost was accepted (found by the Python review: a
/// scenario then even compared unequal to itself) and is now refused at its key.
#[test]
fn the_papers_costs_are_finite_and_not_negative() {
    for bad in ["nan", "inf", "-1.0"] {
        reject(
            &sub(
                "paper_passivity_cost = 10.3159",
                &format!("paper_passivity_cost = {bad}"),
            ),
            &[
                "reproduce.paper_passivity_cost",
                "must be a finite number >= 0",
            ],
        );
        reject(
            &sub(
                "paper_rhc_costs = [0.5826, 0.5813, 0.5799]",
                &format!("paper_rhc_costs = [0.5826, {bad}, 0.5799]"),
            ),
            &["reproduce.paper_rhc_costs", "must be a finite number >= 0"],
        );
    }
}

/// A value of another type than the table, list or string a key holds is told the shape
/// it must have, with the value as written: serde's account named a Rust type (`expected
/// struct PoseSpec`) and wrote `1e300` out as its 301 digits (found by the Python review).
#[test]
fn a_value_where_a_table_list_or_string_belongs_is_told_the_shape() {
    // The pose's table replaced by a number.
    let text = base();
    let start = text.find("[target.g_cd]").unwrap();
    let end = start + text[start..].find("\n[").unwrap();
    let table = &text[start..end];
    let m = reject(
        &sub(table, "[target]\ng_cd = 1e300\n"),
        &["target.g_cd = 1e300: must be a table"],
    );
    assert!(!m.contains("000000") && !m.contains("struct"), "{m}");
    let points = text.lines().find(|l| l.starts_with("points = ")).unwrap();
    reject(
        &sub(points, "points = 5\nunused_points = ["),
        &["camera.points = 5: must be a list"],
    );
    reject(
        &sub("name = \"paper-simulation\"", "name = 5"),
        &["name = 5: must be a string"],
    );
}

/// The shipped `waypoints-tour.toml`, for the checks of its `[[target.waypoints]]`.
fn tour_text() -> String {
    shipped("waypoints-tour.toml")
}

/// The tour's file with `from` replaced by `to` once.
fn tour_sub(from: &str, to: &str) -> String {
    replaced(tour_text(), from, to)
}

/// `LINE:COL` (1-based) of byte `i` of `text`.
fn position(text: &str, i: usize) -> String {
    let line = text[..i].matches('\n').count() + 1;
    let column = i - text[..i].rfind('\n').map_or(0, |n| n + 1) + 1;
    format!("{line}:{column}")
}

/// Where the value of the last `at = VALUE` line of `text` is, as an error names it
/// first: `test.toml:LINE:COL:`.
fn at_value(text: &str, value: &str) -> String {
    let i = text.rfind(&format!("at = {value}\n")).unwrap() + "at = ".len();
    format!("test.toml:{}:", position(text, i))
}

const FIRST_AT: &str = "at = 1.5\n";
const SECOND_AT: &str = "at = 3.0\n";
const G_2: &str = "g_cd = { p = [0.12, -0.08, -1.1], xi_theta = [0.1, -0.05, 0.7853981633974483] }";

#[test]
fn a_waypoint_time_must_be_after_the_start_and_before_the_end() {
    for (value, reason) in [
        ("0.0", "target.waypoints[0].at = 0: must be positive"),
        ("-1.5", "target.waypoints[0].at = -1.5: must be positive"),
        ("nan", "target.waypoints[0].at = NaN: not a finite number"),
        ("inf", "target.waypoints[0].at = inf: not a finite number"),
        (
            "4.5",
            "target.waypoints[0].at = 4.5: must be below time.duration = 4.5 s: the goal \
             would move after the run",
        ),
    ] {
        let t = tour_sub(FIRST_AT, &format!("at = {value}\n"));
        let m = reject(&t, &[reason]);
        // Located at the value, as the other checked keys are.
        assert!(m.starts_with(&at_value(&t, value)), "{m}");
    }
}

#[test]
fn a_waypoint_after_a_shortened_run_names_the_flag() {
    let m = rejected(
        &tour_text(),
        &duration_flag(1.0),
        &[
            "target.waypoints[0].at = 1.5: must be below time.duration (--duration) = 1 s",
            "target.waypoints[1].at = 3: must be below time.duration (--duration) = 1 s",
        ],
    );
    // The waypoints' times are the file's: at their values' places.
    assert!(m.starts_with(&at_value(&tour_text(), "1.5")), "{m}");
}

#[test]
fn a_waypoint_time_must_fall_on_a_control_period() {
    let t = tour_sub(FIRST_AT, "at = 1.501\n");
    let m = reject(
        &t,
        &[
            "target.waypoints[0].at = 1.501: is 750.5 control periods of time.dt = 0.002 s, \
           not a whole number; the goal moves at the start of a period (e.g. 1.5 or 1.502 s)",
        ],
    );
    assert!(m.starts_with(&at_value(&t, "1.501")), "{m}");
    // Within the rounding of two decimals it is a period (as for time.duration).
    let near = tour_sub(FIRST_AT, "at = 1.5000000001\n");
    let sc = Scenario::from_toml(&near, "test.toml", &Overrides::default()).unwrap();
    assert_eq!(sc.waypoints[0].take_over, TakeOver::At(1.5000000001));
}

#[test]
fn waypoint_times_must_increase_along_the_list() {
    for (second, shown) in [("1.5", "1.5"), ("1.0", "1")] {
        let t = tour_sub(SECOND_AT, &format!("at = {second}\n"));
        let m = reject(
            &t,
            &[&format!(
                "target.waypoints[1].at = {shown}: must be after target.waypoints[0].at = \
                 1.5 s: the waypoints are listed in the order the run reaches them"
            )],
        );
        assert!(m.starts_with(&at_value(&t, second)), "{m}");
    }
}

#[test]
fn every_waypoint_problem_is_listed_at_once() {
    // A time at the start and a pose with a non-finite coordinate: two problems, one line,
    // each with its own position.
    let t = tour_sub(FIRST_AT, "at = 0.0\n").replacen(
        G_2,
        "g_cd = { p = [nan, -0.08, -1.1], xi_theta = [0.1, -0.05, 0.7] }",
        1,
    );
    let m = reject(
        &t,
        &[
            "target.waypoints[0].at = 0: must be positive",
            "target.waypoints[0].g_cd.p[0] = NaN: not a finite number",
        ],
    );
    // Each problem with the line and column of its own value.
    let zero = at_value(&t, "0.0");
    let zero = &zero["test.toml:".len()..];
    assert!(m.contains(&format!("{zero} target.waypoints[0].at")), "{m}");
    let nan = position(&t, t.find("[nan").unwrap() + 1);
    assert!(
        m.contains(&format!("{nan}: target.waypoints[0].g_cd.p[0]")),
        "{m}"
    );
    // The poses are projected once every one is finite (as target.g_cd is): a goal out of
    // view and one behind the camera.
    let t = tour_sub(
        "g_cd = { p = [0.2, 0.2, -1.35], xi_theta = [0.0, 0.0, 0.0] }",
        "g_cd = { p = [0.2, 0.2, 1.35], xi_theta = [0.0, 0.0, 0.0] }",
    )
    .replacen(
        G_2,
        "g_cd = { p = [0.9, -0.08, -1.1], xi_theta = [0.1, -0.05, 0.7] }",
        1,
    );
    reject(
        &t,
        &[
            "target.waypoints[0].g_cd: camera.points[0] projects to (",
            "px, outside the field of view",
            "target.waypoints[1].g_cd: camera.points[0] has depth 1.35 m there, on the other \
             side of the image plane than camera.points[0] at the start (depth -1.35 m at \
             initial.g_co)",
        ],
    );
}

#[test]
fn a_waypoint_has_only_its_own_keys() {
    let t = tour_sub(FIRST_AT, "at = 1.5\nspeed = 1.0\n");
    reject(&t, &["target.waypoints[0].speed", "unknown field"]);
    let t = tour_sub(&format!("{FIRST_AT}{G_2}"), FIRST_AT);
    reject(&t, &["target.waypoints[0].g_cd: missing"]);
    let t = tour_sub(FIRST_AT, "at = \"1.5\"\n");
    reject(&t, &["target.waypoints[0].at = \"1.5\": must be a number"]);
}

#[test]
fn at_most_a_hundred_waypoints() {
    let t = tour_text();
    let one = "\n[[target.waypoints]]\nat = 3.0\ng_cd = { p = [0.2, 0.2, -1.35], xi_theta = [0.0, 0.0, 0.0] }\n";
    let start = t.find("\n[time]").unwrap();
    let many = format!("{}{}{}", &t[..start], one.repeat(100), &t[start..]);
    let m = reject(
        &many,
        &[
            "target.waypoints = [102 tables]: has 102 entries; at most 100 (each is a goal the \
           run moves to",
        ],
    );
    assert!(m.starts_with("test.toml:"), "{m}");
}

#[test]
fn a_file_with_waypoints_writes_and_reads_back_the_same() {
    let file = pvfc_sim::scenario::parse_file(&tour_text(), "t", &Overrides::default()).unwrap();
    let text = pvfc_sim::scenario::to_toml(&file).unwrap();
    assert_eq!(text.matches("[[target.waypoints]]").count(), 2, "{text}");
    let again = pvfc_sim::scenario::parse_file(&text, "t", &Overrides::default()).unwrap();
    assert_eq!(again.target.waypoints, file.target.waypoints);
    // A file without waypoints writes none.
    let file = pvfc_sim::scenario::parse_file(&base(), "p", &Overrides::default()).unwrap();
    assert!(file.target.waypoints.is_empty());
    assert!(
        !pvfc_sim::scenario::to_toml(&file)
            .unwrap()
            .contains("waypoints")
    );
}

/// The shipped `waypoints-reached.toml`, for the checks of `reached_within`.
fn reached_text() -> String {
    shipped("waypoints-reached.toml")
}

/// The reached tour's file with its `n`-th (0-based) `reached_within` line replaced by `to`.
fn reached_sub(n: usize, to: &str) -> String {
    let t = reached_text();
    let (i, _) = t
        .match_indices(REACHED)
        .nth(n)
        .expect("a reached_within line");
    format!("{}{to}{}", &t[..i], &t[i + REACHED.len()..])
}

const REACHED: &str = "reached_within = { position = 0.001, rotation_deg = 0.1 }";

/// `test.toml:LINE:COL:` of the `n`-th occurrence of `needle` in `text`, plus `offset` bytes.
fn at_nth(text: &str, needle: &str, n: usize, offset: usize) -> String {
    let (i, _) = text.match_indices(needle).nth(n).unwrap();
    format!("test.toml:{}:", position(text, i + offset))
}

#[test]
fn the_reached_tour_reads_as_two_goals_taken_when_reached() {
    let sc = Scenario::from_toml(&reached_text(), "test.toml", &Overrides::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let tolerance = TakeOver::Reached(PoseDistance {
        position: 0.001,
        rotation: 0.1f64.to_radians(),
    });
    let whens: Vec<TakeOver> = sc.waypoints.iter().map(|w| w.take_over).collect();
    assert_eq!(whens, [tolerance, tolerance]);
    // The goals are the timed tour's.
    let timed = Scenario::from_toml(&tour_text(), "t.toml", &Overrides::default()).unwrap();
    let goals = |s: &Scenario| s.waypoints.iter().map(|w| w.g_cd).collect::<Vec<_>>();
    assert_eq!(goals(&sc), goals(&timed));
    assert_eq!(sc.g_cd_f, timed.g_cd_f);
}

#[test]
fn a_waypoint_gives_either_a_time_or_a_tolerance() {
    // Both: the entry is named, at its table's header.
    let t = reached_sub(0, &format!("at = 1.5\n{REACHED}"));
    let m = reject(
        &t,
        &[
            "target.waypoints[0]: gives both at and reached_within; a waypoint is taken at its \
           time or once the goal before it is reached, so give one of them",
        ],
    );
    assert!(
        m.starts_with(&at_nth(&t, "[[target.waypoints]]", 0, 0)),
        "{m}"
    );
    // Neither.
    let t = reached_sub(1, "");
    let m = reject(
        &t,
        &[
            "target.waypoints[1]: gives neither at nor reached_within; give the time the goal \
           moves (at = S) or how near the goal before it the loop's estimate must come \
           (reached_within = { position = M, rotation_deg = DEG })",
        ],
    );
    assert_eq!(m.matches("target.waypoints").count(), 1, "{m}");
    assert!(
        m.starts_with(&at_nth(&t, "[[target.waypoints]]", 1, 0)),
        "{m}"
    );
}

#[test]
fn a_reached_tolerance_is_positive_and_at_most_a_half_turn() {
    for (to, reason) in [
        (
            "position = -1.0, rotation_deg = 0.1",
            "target.waypoints[1].reached_within.position = -1: must be positive",
        ),
        (
            "position = 0.0, rotation_deg = 0.1",
            "target.waypoints[1].reached_within.position = 0: must be positive",
        ),
        (
            "position = nan, rotation_deg = 0.1",
            "target.waypoints[1].reached_within.position = NaN: not a finite number",
        ),
        (
            "position = inf, rotation_deg = 0.1",
            "target.waypoints[1].reached_within.position = inf: not a finite number",
        ),
        (
            "position = 0.001, rotation_deg = 0.0",
            "target.waypoints[1].reached_within.rotation_deg = 0: must be positive",
        ),
        (
            "position = 0.001, rotation_deg = -inf",
            "target.waypoints[1].reached_within.rotation_deg = -inf: not a finite number",
        ),
        (
            "position = 0.001, rotation_deg = 180.5",
            "target.waypoints[1].reached_within.rotation_deg = 180.5: must be at most 180: no \
             rotation is farther than a half turn",
        ),
    ] {
        let t = reached_sub(1, &format!("reached_within = {{ {to} }}"));
        let m = reject(&t, &[reason]);
        // At the figure's own value.
        let key = if reason.contains(".position") {
            "position = "
        } else {
            "rotation_deg = "
        };
        let value = t.rfind(&format!("{{ {to}")).unwrap() + 2;
        let i = value + t[value..].find(key).unwrap() + key.len();
        assert!(
            m.starts_with(&format!("test.toml:{}:", position(&t, i))),
            "{m}"
        );
    }
    // A half turn is any rotation: accepted.
    let t = reached_sub(
        1,
        "reached_within = { position = 0.001, rotation_deg = 180.0 }",
    );
    Scenario::from_toml(&t, "test.toml", &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    // Its figures are its only keys, both required.
    let t = reached_sub(0, "reached_within = { position = 0.001, rotation = 0.1 }");
    reject(
        &t,
        &[
            "target.waypoints[0].reached_within.rotation",
            "unknown field",
        ],
    );
    let t = reached_sub(0, "reached_within = { position = 0.001 }");
    reject(
        &t,
        &["target.waypoints[0].reached_within.rotation_deg: missing"],
    );
}

#[test]
fn a_timed_waypoint_after_a_reached_one_is_refused() {
    // The timed tour's first waypoint taken when reached, its second still at 3 s.
    let t = tour_sub(FIRST_AT, &format!("{REACHED}\n"));
    let m = reject(
        &t,
        &[
            "target.waypoints[1].at = 3: comes after target.waypoints[0].reached_within, and \
           this time could come before that waypoint is taken: list the timed waypoints before \
           every reached_within one",
        ],
    );
    assert!(m.starts_with(&at_value(&t, "3.0")), "{m}");
    // The other way round, a timed goal and then one taken when reached, is a tour.
    let t = tour_sub(SECOND_AT, &format!("{REACHED}\n"));
    let sc = Scenario::from_toml(&t, "test.toml", &Overrides::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.waypoints[0].take_over, TakeOver::At(1.5));
    assert!(matches!(sc.waypoints[1].take_over, TakeOver::Reached(_)));
}

#[test]
fn every_reached_within_problem_is_listed_with_the_others() {
    // Neither key in the first entry, a negative tolerance in the second, and a pose out
    // of view: three problems, one line, each at its own place.
    let t = reached_sub(0, "")
        .replacen(
            REACHED,
            "reached_within = { position = -1.0, rotation_deg = 0.1 }",
            1,
        )
        .replacen(
            G_2,
            "g_cd = { p = [0.9, -0.08, -1.1], xi_theta = [0.1, -0.05, 0.7] }",
            1,
        );
    let m = reject(
        &t,
        &[
            "target.waypoints[0].g_cd: camera.points[0] projects to (",
            "target.waypoints[0]: gives neither at nor reached_within",
            "target.waypoints[1].reached_within.position = -1: must be positive",
        ],
    );
    let minus = position(&t, t.find("-1.0").unwrap());
    assert!(
        m.contains(&format!(
            "{minus}: target.waypoints[1].reached_within.position"
        )),
        "{m}"
    );
}

#[test]
fn a_file_with_reached_waypoints_writes_and_reads_back_the_same() {
    let read = |text: &str| pvfc_sim::scenario::parse_file(text, "t", &Overrides::default());
    // The reached tour, and a tour of one timed goal and one taken when reached.
    let mixed = tour_sub(SECOND_AT, &format!("{REACHED}\n"));
    for text in [reached_text(), mixed] {
        let file = read(&text).unwrap();
        let written = pvfc_sim::scenario::to_toml(&file).unwrap();
        let again = read(&written).unwrap_or_else(|e| panic!("{e}\n{written}"));
        assert_eq!(again.target.waypoints, file.target.waypoints);
        // The key a waypoint omits stays omitted: one at for each timed waypoint, one
        // reached_within for each of the others.
        let timed = file
            .target
            .waypoints
            .iter()
            .filter(|w| w.at.is_some())
            .count();
        let reached = file.target.waypoints.len() - timed;
        let at_lines = written.lines().filter(|l| l.starts_with("at = ")).count();
        assert_eq!(at_lines, timed, "{written}");
        assert_eq!(
            written.matches("reached_within").count(),
            reached,
            "{written}"
        );
        Scenario::from_toml(&written, "t", &Overrides::default()).unwrap();
    }
}
