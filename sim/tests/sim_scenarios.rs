//! Shortened closed-loop runs of the three scenario files: the reported figures, the
//! field-of-view outcomes of the paper's Section 4 (docs/notes/scenarios.md), the planner
//! stall (docs/notes/planner.md), and determinism under a seed. Also the rejection of bad
//! scenario files (more in scenario_errors.rs).
//!
//! The scenario files describe four points. When the kernels are regenerated for another
//! count, the tests that run those files skip themselves (loading them is then an error,
//! which `point_count_mismatch_is_a_clear_error` checks for any count).

use std::path::PathBuf;

use pvfc_sim::{LawKind, Overrides, Scenario, ScenarioError, run};

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(path(name)).unwrap()
}

fn load(name: &str, o: Overrides) -> Scenario {
    Scenario::load(&path(name), &o).unwrap_or_else(|e| panic!("{e}"))
}

fn short(law: LawKind, planner: bool, duration: f64) -> Overrides {
    Overrides {
        law: Some(law),
        planner: Some(planner),
        duration: Some(duration),
        ..Overrides::default()
    }
}

#[test]
fn json_fields_present_and_finite() {
    const NUMBERS: [&str; 14] = [
        "max_planned_speed",
        "max_planned_angular_speed",
        "max_commanded_speed",
        "max_commanded_angular_speed",
        "cost_planned",
        "cost_final",
        "max_abs_eta",
        "seconds_outside_fov",
        "final_position_error",
        "final_rotation_error_deg",
        "max_residual",
        "mean_update_us",
        "cost_interval",
        "duration",
    ];
    for (file, duration) in [
        ("paper-simulation.toml", 0.2),
        ("paper-experiment.toml", 1.0),
        ("coplanar-square.toml", 0.2),
        ("coplanar-square-hybrid.toml", 0.2),
        ("planar-marker-8.toml", 0.2),
    ] {
        for law in [LawKind::Rhc, LawKind::Passivity] {
            let sc = load(file, short(law, true, duration));
            let r = run(&sc, &mut |_| {}).unwrap();
            let v = serde_json::to_value(&r.summary).unwrap();
            for key in NUMBERS {
                let x = v[key].as_f64();
                assert!(
                    x.is_some_and(f64::is_finite),
                    "{file} {law:?}: {key} = {}",
                    v[key]
                );
            }
            assert_eq!(v["scenario"].as_str(), Some(sc.name.as_str()));
            assert_eq!(v["controller"].as_str(), Some(law.name()));
            assert_eq!(v["planner"].as_str(), Some("on"));
            assert_eq!(
                v["planner_mode"].as_str(),
                Some(sc.planner_config.mode.name())
            );
            assert!(v["planner_stalled"].is_boolean());
            match law {
                LawKind::Rhc => {
                    assert_eq!(v["horizon"].as_f64(), Some(sc.rhc.tf));
                    // The solver ran and reported its residual every period.
                    assert!(r.samples.iter().all(|s| s.residual.is_finite()));
                }
                LawKind::Passivity => assert!(v["horizon"].is_null()),
            }
            // The run covers the requested time with one sample per period.
            assert_eq!(r.samples.len(), sc.steps());
            assert!((v["duration"].as_f64().unwrap() - duration).abs() < 1e-9);
        }
    }
}

#[test]
fn simulation_fov_planner_keeps_constant_target_leaves() {
    // The paper's Section 4: the constant target takes a feature to |eta| ~ 1.08 near t = 0.3 s,
    // so 0.6 s covers it; the planner keeps every feature inside (|eta| ~ 0.83). |eta| = 1 is
    // the FOV edge itself, so the thresholds are the definition, not fitted margins.
    for law in [LawKind::Passivity, LawKind::Rhc] {
        let planned = run(
            &load("paper-simulation.toml", short(law, true, 0.6)),
            &mut |_| {},
        )
        .unwrap()
        .summary;
        assert!(
            planned.max_abs_eta < 1.0,
            "{law:?}: {}",
            planned.max_abs_eta
        );
        assert_eq!(planned.seconds_outside_fov, 0.0);
        let constant = run(
            &load("paper-simulation.toml", short(law, false, 0.6)),
            &mut |_| {},
        )
        .unwrap()
        .summary;
        assert!(
            constant.max_abs_eta > 1.0,
            "{law:?}: {}",
            constant.max_abs_eta
        );
        assert!(constant.seconds_outside_fov > 0.0);
    }
}

#[test]
fn simulation_planner_tracks_the_plan_exactly() {
    // Exact initial estimate, no noise: e_c stays at rounding level, so the cost against the
    // plan is ~0 (docs/notes/scenarios.md, difference 1) while the cost against g_cd_f is not.
    let r = run(
        &load("paper-simulation.toml", short(LawKind::Rhc, true, 0.5)),
        &mut |_| {},
    )
    .unwrap();
    let max_x = r.samples.iter().map(|s| s.x_norm).fold(0.0, f64::max);
    assert!(max_x < 1e-9, "|x| reached {max_x:e}");
    assert!(r.summary.cost_planned < 1e-12, "{}", r.summary.cost_planned);
    assert!(r.summary.cost_final > 1e-5, "{}", r.summary.cost_final);
}

#[test]
fn experiment_planner_keeps_features_in_view() {
    // Noise, 30 frames/s hold, a planar base and speed limits: the camera cannot follow the
    // plan exactly, but the features must stay inside the FOV.
    let r = run(
        &load("paper-experiment.toml", short(LawKind::Rhc, true, 4.0)),
        &mut |_| {},
    )
    .unwrap();
    assert!(r.summary.max_abs_eta < 1.0, "{}", r.summary.max_abs_eta);
    assert_eq!(r.summary.seconds_outside_fov, 0.0);
    // The plan itself respects the base's limits (time scaling, [planner] keys = [plant]'s).
    let planned = (
        r.summary.max_planned_speed.unwrap(),
        r.summary.max_planned_angular_speed.unwrap(),
    );
    assert!(
        planned.0 <= 0.5 * (1.0 + 1e-12) && planned.1 <= 1.0 * (1.0 + 1e-12),
        "{planned:?}"
    );
    // The base executes only v_x, v_z and w_y.
    for s in &r.samples {
        assert_eq!([s.v_applied[1], s.v_applied[3], s.v_applied[5]], [0.0; 3]);
        let v = (s.v_applied[0].powi(2) + s.v_applied[2].powi(2)).sqrt();
        assert!(v <= 0.5 + 1e-12 && s.v_applied[4].abs() <= 1.0 + 1e-12);
    }
    // It does approach the plan: the error against g_cd_f shrinks.
    let first = r.samples.first().unwrap();
    let last = r.samples.last().unwrap();
    let pos = |e: &[f64; 6]| (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
    assert!(pos(&last.e_f) < 0.5 * pos(&first.e_f));
}

#[test]
fn coplanar_square_stalls_and_lifted_point_does_not() {
    // docs/notes/planner.md: the coplanar square's flow stops ~31 degrees from g_cd_f (detected
    // at ~1.75 s with the file's stall rate); with one point lifted it keeps converging.
    let o = short(LawKind::Passivity, true, 2.2);
    let stalled = run(&load("coplanar-square.toml", o), &mut |_| {})
        .unwrap()
        .summary;
    assert!(stalled.planner_stalled, "{}", stalled.planner_status);
    assert!(
        stalled.final_rotation_error_deg > 20.0,
        "{}",
        stalled.final_rotation_error_deg
    );
    let fine = run(&load("paper-simulation.toml", o), &mut |_| {})
        .unwrap()
        .summary;
    assert!(!fine.planner_stalled, "{}", fine.planner_status);
    assert!(fine.final_rotation_error_deg < 0.1);
}

#[test]
fn coplanar_square_converges_with_the_hybrid_planner() {
    // The file as it stands (receding horizon, 3 s): the hybrid potential has no critical
    // point where the paper's stalls, so the camera reaches g_cd_f (measured 1.1e-9 m and
    // 1.9e-8 degrees at 3 s) with every feature inside the view (max |eta| 0.833).
    let s = run(
        &load("coplanar-square-hybrid.toml", Overrides::default()),
        &mut |_| {},
    )
    .unwrap()
    .summary;
    assert_eq!(s.planner_mode.as_deref(), Some("hybrid"));
    assert!(!s.planner_stalled, "{}", s.planner_status);
    assert_eq!(s.planner_status, "converged");
    assert!(
        s.final_position_error < 1e-3,
        "{} m",
        s.final_position_error
    );
    assert!(
        s.final_rotation_error_deg < 0.1,
        "{} deg",
        s.final_rotation_error_deg
    );
    assert!(s.max_abs_eta < 1.0, "{}", s.max_abs_eta);
    assert_eq!(s.seconds_outside_fov, 0.0);
}

#[test]
fn eight_point_planar_marker_converges_with_the_hybrid_planner() {
    // The shipped 8-point file (RHC, 3 s): the same binary as the 4-point files runs it, the
    // hybrid plan converges with every feature inside the view, and the summary, the CSV and
    // the FOV statistics have eight points (measured: 3.8e-9 m at 3 s, max |eta| 0.834).
    let sc = load("planar-marker-8.toml", Overrides::default());
    assert_eq!(sc.camera.point_count(), 8);
    let r = run(&sc, &mut |_| {}).unwrap();
    let s = &r.summary;
    assert_eq!(s.planner_mode.as_deref(), Some("hybrid"));
    assert_eq!(s.planner_status, "converged");
    assert!(!s.planner_stalled);
    assert!(
        s.final_position_error < 1e-6,
        "{} m",
        s.final_position_error
    );
    assert!(
        s.final_rotation_error_deg < 1e-4,
        "{} deg",
        s.final_rotation_error_deg
    );
    assert!(s.max_abs_eta < 0.9, "{}", s.max_abs_eta);
    assert_eq!(s.seconds_outside_fov, 0.0);
    assert_eq!(s.points.len(), 8);
    assert!(
        s.points
            .iter()
            .all(|p| p.max_abs_eta < 0.9 && p.seconds_outside == 0.0)
    );
    assert_eq!(r.f_final.points(), 8);
    assert!(
        r.samples
            .iter()
            .all(|x| x.f.points() == 8 && x.f_meas.points() == 8)
    );
    let csv = pvfc_sim::record::to_csv(&r.samples[..2], 8);
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"f8_y") && header.contains(&"fmeas8_x"));
    assert!(!header.contains(&"f9_x"));
    assert!(csv.lines().all(|l| l.split(',').count() == header.len()));
}

#[test]
fn identical_seeds_give_identical_output() {
    let o = |seed| Overrides {
        seed: Some(seed),
        ..short(LawKind::Rhc, true, 1.0)
    };
    let sc = load("paper-experiment.toml", o(7));
    assert!(sc.sensor.noise_std > 0.0, "the experiment file has noise");
    let a = run(&sc, &mut |_| {}).unwrap();
    let b = run(&load("paper-experiment.toml", o(7)), &mut |_| {}).unwrap();
    let c = run(&load("paper-experiment.toml", o(8)), &mut |_| {}).unwrap();
    // Everything but the wall-clock update time must repeat bit for bit.
    let strip = |r: &pvfc_sim::RunResult| {
        let mut s = r.samples.clone();
        for x in &mut s {
            x.update_us = 0.0;
        }
        let mut m = r.summary.clone();
        m.mean_update_us = 0.0;
        m.median_update_us = 0.0;
        m.p99_update_us = 0.0;
        m.max_update_us = 0.0;
        (s, serde_json::to_string(&m).unwrap())
    };
    assert_eq!(strip(&a), strip(&b));
    assert_ne!(strip(&a).0, strip(&c).0, "another seed, other noise");
}

fn reject(modified: &str) -> String {
    match Scenario::from_toml(modified, "test.toml", &Overrides::default()) {
        Ok(_) => panic!("accepted:\n{modified}"),
        Err(e) => {
            let m = e.to_string();
            assert!(!m.contains('\n'), "one line: {m}");
            m
        }
    }
}

#[test]
fn bad_scenario_files_are_rejected_with_key_value_and_reason() {
    let base = text("paper-simulation.toml");
    let sub = |from: &str, to: &str| {
        assert!(base.contains(from), "{from}");
        base.replacen(from, to, 1)
    };
    // Unknown key: named, with its position.
    let m = reject(&sub("dt = 0.002", "dt = 0.002\ndtt = 1.0"));
    assert!(m.contains("dtt") && m.contains("test.toml:"), "{m}");
    // Unknown section.
    let m = reject(&format!("{base}\n[extra]\nx = 1\n"));
    assert!(m.contains("extra"), "{m}");
    // Wrong type: key and value.
    let m = reject(&sub("dt = 0.002", "dt = \"fast\""));
    assert!(m.contains("time.dt") && m.contains("fast"), "{m}");
    // Out of range: key, value, reason.
    let m = reject(&sub("dt = 0.002", "dt = -0.002"));
    assert!(
        m.contains("time.dt") && m.contains("-0.002") && m.contains("> 0"),
        "{m}"
    );
    let m = reject(&sub("kmax = 10", "kmax = 0"));
    assert!(m.contains("rhc.kmax") && m.contains("at least 1"), "{m}");
    let m = reject(&sub("noise_std = 0.0", "noise_std = -1.0"));
    assert!(m.contains("sensor.noise_std") && m.contains("-1"), "{m}");
    let m = reject(&sub("law = \"rhc\"", "law = \"pid\""));
    assert!(m.contains("controller.law") && m.contains("pid"), "{m}");
    let m = reject(&sub(
        "jacobian_at = \"current\"",
        "jacobian_at = \"midpoint\"",
    ));
    assert!(
        m.contains("rhc.jacobian_at") && m.contains("midpoint"),
        "{m}"
    );
    let m = reject(&sub("newton_line_search = true", "newton_line_search = 1"));
    assert!(m.contains("rhc.newton_line_search"), "{m}");
    // The planner's mode and its optional keys.
    let m = reject(&sub("mode = \"image\"", "mode = \"pose\""));
    assert!(m.contains("planner.mode") && m.contains("pose"), "{m}");
    let m = reject(&sub(
        "mode = \"image\"",
        "mode = \"hybrid\"\npose_weight = -0.1",
    ));
    assert!(
        m.contains("planner.pose_weight") && m.contains("-0.1"),
        "{m}"
    );
    let m = reject(&sub(
        "mode = \"image\"",
        "mode = \"image\"\nmax_linear_speed = 0",
    ));
    assert!(
        m.contains("planner.max_linear_speed") && m.contains("> 0"),
        "{m}"
    );
    // Sizes that would exhaust memory are refused before anything is allocated.
    let m = reject(&sub("n = 10 ", "n = 100000000 "));
    assert!(m.contains("rhc.n") && m.contains("100000000"), "{m}");
    // Each size within its bound, but together a Krylov basis of 10001 vectors of
    // 10000 x 12 values (9.6 GB) and its Hessenberg matrix (0.8 GB), and hours per control
    // period: refused, naming the key that sized it beside the other.
    let big = sub("n = 10 ", "n = 10000 ").replacen("kmax = 10 ", "kmax = 10000 ", 1);
    let m = reject(&big);
    for f in [
        "rhc.kmax = 10000",
        "rhc.n = 10000",
        "10.5 GB",
        "at most 200 MB",
    ] {
        assert!(m.contains(f), "{f:?} not in {m}");
    }
    let m = reject(&sub("n = 10 ", "n = 10000 ").replacen("init_kmax = 50", "init_kmax = 5000", 1));
    assert!(m.contains("rhc.init_kmax = 5000"), "{m}");
    // A Krylov basis of 4901 vectors of 417 x 12 values is 196 MB, but the whole workspace
    // (two such bases, the Hessenberg matrix, the curvature check's two 4900 x 4900
    // matrices) about 0.97 GB: refused (the Krylov basis alone was counted, and accepted).
    let m = reject(&sub("n = 10 ", "n = 417 ").replacen("init_kmax = 50", "init_kmax = 4900", 1));
    for f in ["rhc.init_kmax = 4900", "rhc.n = 417", "workspace is 1.0 GB"] {
        assert!(m.contains(f), "{f:?} not in {m}");
    }
    // The same horizon with the shipped Krylov dimensions is a workspace of 49 MB.
    let long = sub("n = 10 ", "n = 10000 ");
    assert!(Scenario::from_toml(&long, "test.toml", &Overrides::default()).is_ok());
    // A step budget of 2^63 - 1 let one control period's plan run on for minutes (k_cd =
    // 1e15), deaf to Ctrl-C, which is seen between periods.
    let m = reject(&sub(
        "max_steps_per_advance = 200000",
        "max_steps_per_advance = 9223372036854775807",
    ));
    for f in [
        "test.toml:",
        "planner.max_steps_per_advance = 9223372036854775807",
        "at most 1000000",
    ] {
        assert!(m.contains(f), "{f:?} not in {m}");
    }
    let most = sub(
        "max_steps_per_advance = 200000",
        "max_steps_per_advance = 1000000",
    );
    assert!(Scenario::from_toml(&most, "test.toml", &Overrides::default()).is_ok());
    let m = reject(&sub("duration = 1.5 ", "duration = 1e9 "));
    assert!(m.contains("time.duration"), "{m}");
    // Wrong array length.
    let m = reject(&sub("r = [0.105, 0.105, 15.0,", "r = [0.105, 15.0,"));
    assert!(m.contains("weights.r"), "{m}");
    // Theorem 1's condition, checked at load (validation.rs).
    // rho^2 is 0.010000000000000002 in floating point; the message shows 0.01.
    let m = reject(&sub("rho = 1.0", "rho = 0.1"));
    assert!(m.contains("Theorem 1"), "{m}");
    assert!(
        m.contains(" > rho^2 = 0.01;") && !m.contains("0.0100000"),
        "{m}"
    );
    // The cost interval cannot exceed the run.
    let m = reject(&sub("cost_interval = 1.5", "cost_interval = 2.5"));
    assert!(m.contains("time.cost_interval") && m.contains("2.5"), "{m}");
    // Not a TOML file at all.
    let m = reject("this is not toml");
    assert!(m.starts_with("test.toml:"), "{m}");
    // A missing file.
    let e = Scenario::load(&path("no-such-file.toml"), &Overrides::default()).unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }), "{e}");
}

#[test]
fn omitted_planner_keys_take_the_library_defaults() {
    // Without `mode`, `pose_weight` and the speed limits a file plans as the paper does,
    // unscaled; the hybrid file's keys reach the configuration.
    let base = text("paper-simulation.toml");
    let line = base
        .lines()
        .find(|l| l.starts_with("mode = "))
        .expect("the file sets planner.mode");
    let without = base.replacen(line, "", 1);
    let sc = Scenario::from_toml(&without, "test.toml", &Overrides::default()).unwrap();
    let defaults: pvfc::planner::PlannerConfig = Default::default();
    let c = sc.planner_config;
    assert_eq!(c.mode, pvfc::planner::PlannerMode::Image);
    assert_eq!(c.pose_weight, defaults.pose_weight);
    assert_eq!((c.max_linear_speed, c.max_angular_speed), (None, None));
    let hybrid = load("coplanar-square-hybrid.toml", Overrides::default()).planner_config;
    assert_eq!(hybrid.mode, pvfc::planner::PlannerMode::Hybrid);
    assert_eq!(hybrid.pose_weight, 0.01);
    let experiment = load("paper-experiment.toml", Overrides::default());
    assert_eq!(
        (
            experiment.planner_config.max_linear_speed,
            experiment.planner_config.max_angular_speed
        ),
        (
            Some(experiment.plant.max_linear_speed),
            Some(experiment.plant.max_angular_speed)
        ),
        "the experiment's plan is limited to what its base can do"
    );
}

/// `paper-simulation.toml` with `n` points on a tilted circle and `ks` as given.
fn with_points(n: usize, ks: &str) -> String {
    let base = text("paper-simulation.toml");
    let start = base.find("points = [").unwrap();
    let end = start + base[start..].find("]\n").unwrap() + 2;
    let pts: Vec<String> = (0..n)
        .map(|i| {
            let a = i as f64 * 0.7;
            format!(
                "[{:.3}, {:.3}, {:.3}]",
                0.05 * a.cos(),
                0.05 * a.sin(),
                0.01 * i as f64
            )
        })
        .collect();
    let modified = format!(
        "{}points = [{}]\n{}",
        &base[..start],
        pts.join(", "),
        &base[end..]
    );
    let ks_line = modified.lines().find(|l| l.starts_with("ks = ")).unwrap();
    modified.replacen(ks_line, &format!("ks = {ks}"), 1)
}

#[test]
fn point_counts_outside_the_supported_range_are_one_line_errors() {
    let supported =
        "3 to 16 are supported (3: the fewest that fix a pose; 16: the controller's capacity)";
    for n in [0, 2, 17, 40] {
        let m = reject(&with_points(n, "0.1"));
        assert!(
            m.contains(&format!("camera.points has {n} entries; {supported}")),
            "{n} points: {m}"
        );
    }
    // Per-feature gains: two per point.
    let m = reject(&with_points(5, "[0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]"));
    assert!(
        m.contains("planner.ks has 8 entries, 10 required (two per point of camera.points"),
        "{m}"
    );
    // More gains than the capacity holds: the parser names the key and the limit.
    let many = format!("[{}]", vec!["0.1"; 34].join(", "));
    let m = reject(&with_points(16, &many));
    assert!(m.contains("planner.ks") && m.contains("at most 32"), "{m}");
    // Every count in range loads, with one gain for all or two per point.
    for n in [3, 5, 8, 16] {
        let per_point = format!("[{}]", vec!["0.1"; 2 * n].join(", "));
        for ks in ["0.1", per_point.as_str()] {
            let sc = Scenario::from_toml(&with_points(n, ks), "test.toml", &Overrides::default())
                .unwrap_or_else(|e| panic!("{n} points, ks = {ks}: {e}"));
            assert_eq!(sc.camera.point_count(), n);
        }
    }
}

#[test]
fn overrides_reach_the_run() {
    let o = Overrides {
        law: Some(LawKind::Rhc),
        planner: Some(false),
        horizon: Some(0.4),
        duration: Some(0.1),
        seed: Some(3),
    };
    let sc = load("paper-simulation.toml", o);
    assert_eq!(sc.law, LawKind::Rhc);
    assert!(sc.planner.is_none());
    assert_eq!(sc.rhc.tf, 0.4);
    assert_eq!(sc.cost_interval, 0.1, "clipped to the shortened run");
    assert_eq!(sc.sensor.seed, 3);
    // A bad override is rejected like a bad file value.
    let bad = Overrides {
        horizon: Some(-1.0),
        ..o
    };
    let e = Scenario::load(&path("paper-simulation.toml"), &bad).unwrap_err();
    assert!(e.to_string().contains("rhc.horizon"), "{e}");
}

#[test]
fn a_start_with_a_point_behind_the_camera_is_refused_before_any_period() {
    // Start (bypassing the load-time checks, which refuse it too) with the camera 2 cm in
    // front of the target's plane, so the lifted point (5 cm out of it) is behind the
    // camera. The loop refuses the estimate: it does not show the whole target on one
    // side of the image plane (VisualFeedbackLoop::new). Until the loop checked this, the
    // run started and the sensor's depth watchdog stopped it once the law had pulled the
    // camera back and that point's depth changed sign; the watchdog itself is the sensor's
    // unit test depth_sign_change_is_an_error_naming_point_and_time.
    let mut sc = load(
        "paper-simulation.toml",
        short(LawKind::Passivity, false, 1.5),
    );
    let start = pvfc::se3::Pose::from_rotation_vector(
        nalgebra::Vector3::new(0.0, 0.0, -0.02),
        nalgebra::Vector3::zeros(),
    );
    sc.g_co0 = start;
    sc.g_bar0 = start;
    match run(&sc, &mut |_| {}) {
        Err(pvfc_sim::SimError::Controller {
            time,
            source:
                pvfc::controller::ControllerError::Depth {
                    which: "the observer's estimate g_bar",
                    error: pvfc::camera::DepthError::OtherSide { point, .. },
                },
        }) => assert_eq!((time, point), (0.0, 3)),
        other => panic!(
            "expected the loop's depth refusal, got {:?}",
            other.map(|r| r.summary)
        ),
    }
}

#[test]
fn cost_matches_an_independent_sum_over_the_recorded_signals() {
    // Rebuild (29) from the recorded true x and u alone: |p|^2 from the position parts and
    // phi = 1 - cos(theta) = 1 - sqrt(1 - |r|^2) from r = sin(theta) xi (|theta| <= pi/2
    // throughout: the run starts at exactly pi/2 and converges). The recorded sum is a left
    // rectangle rule; the simulator's trapezoid differs from it by (s(T) - s(0)) dt / 2,
    // ~1e-6 here against a cost of ~0.6, hence the 1e-4 relative tolerance.
    let sc = load(
        "paper-simulation.toml",
        short(LawKind::Passivity, false, 1.5),
    );
    let r = run(&sc, &mut |_| {}).unwrap();
    let w = &sc.weights();
    let phi = |r: &[f64]| 1.0 - (1.0 - (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).min(1.0)).sqrt();
    let sq = |p: &[f64]| p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    let mut cost = 0.0;
    for s in &r.samples {
        let x = &s.x;
        let mut l = w.q_pc * sq(&x[0..3])
            + w.q_rc * phi(&x[3..6])
            + w.q_pe * sq(&x[6..9])
            + w.q_re * phi(&x[9..12]);
        for (u, rr) in s.u.iter().zip(&w.r) {
            l += rr * u * u;
        }
        cost += l * sc.dt;
    }
    let rel = (cost - r.summary.cost_planned).abs() / r.summary.cost_planned;
    assert!(
        rel < 1e-4,
        "independent {cost} vs simulator {}",
        r.summary.cost_planned
    );
    // Constant target: both costs are the same integral.
    assert_eq!(r.summary.cost_planned, r.summary.cost_final);
}

/// The fixed 1 s horizon from t = 0 (alpha = 0) on the paper's simulation with the constant
/// target: the |F|-only Newton start ends at a saddle of the horizon cost, along which the
/// camera turns the wrong way (166 degrees from the target at 1.5 s); the default start
/// minimises the cost, reports the minimum, and the camera ends within 30 degrees.
#[test]
fn fixed_horizon_start_is_a_minimum_and_the_camera_turns_the_right_way() {
    let text = text("paper-simulation.toml").replace("alpha = 10.0", "alpha = 0.0");
    assert!(text.contains("alpha = 0.0"));
    let o = Overrides {
        law: Some(LawKind::Rhc),
        planner: Some(false),
        horizon: Some(1.0),
        ..Overrides::default()
    };
    let sc = Scenario::from_toml(&text, "alpha0.toml", &o).unwrap();
    let s = run(&sc, &mut |_| {}).unwrap().summary;
    assert_eq!(s.start_is_minimum, Some(true));
    assert!(s.start_min_eigenvalue.unwrap() > 0.0, "{s:?}");
    // The minimiser's cost J ~ 0.26, the saddle's 2.38 (measured).
    assert!(s.start_cost.unwrap() < 1.0, "{s:?}");
    assert!(
        s.final_rotation_error_deg < 30.0,
        "{}",
        s.final_rotation_error_deg
    );

    let newton = text.replace("start = \"minimize\"", "start = \"newton\"");
    let sc = Scenario::from_toml(&newton, "newton.toml", &o).unwrap();
    let e = run(&sc, &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("saddle"), "{e}");
    let accepted = newton.replace("accept_saddle = false", "accept_saddle = true");
    let sc = Scenario::from_toml(&accepted, "accepted.toml", &o).unwrap();
    let s = run(&sc, &mut |_| {}).unwrap().summary;
    assert_eq!(s.start_is_minimum, Some(false));
    assert!(s.start_min_eigenvalue.unwrap() < 0.0, "{s:?}");
    assert!(
        s.final_rotation_error_deg > 150.0,
        "{}",
        s.final_rotation_error_deg
    );
}

#[test]
fn the_rhc_table_of_the_scenario_notes_lists_every_key() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let file = std::fs::read_to_string(root.join("scenarios/paper-simulation.toml")).unwrap();
    let file: toml::Table = file.parse().unwrap();
    let notes = std::fs::read_to_string(root.join("docs/notes/scenarios.md")).unwrap();
    let start = notes.find("### `[rhc]`").expect("an [rhc] section");
    let section = &notes[start + 3..];
    let section = &section[..section.find("\n### ").unwrap_or(section.len())];
    let keys = file["rhc"].as_table().unwrap().keys();
    // Every key is required, so a reader of the notes must find each one.
    let missing: Vec<&String> = keys
        .filter(|k| !section.contains(&format!("`{k}`")))
        .collect();
    assert!(
        missing.is_empty(),
        "docs/notes/scenarios.md [rhc] lacks {missing:?}"
    );
}
