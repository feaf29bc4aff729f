//! Each validation rule rejects a bad configuration with a message naming field and value.

use nalgebra::{Matrix3, Vector3};
use pvfc::camera::{Features, Fov};
use pvfc::controller::{RequiredWeights, Theorem1Violation, Weights, theorem1_violations};
use pvfc::planner::{Gains, PlannerConfig};
use pvfc::se3::Pose;
use pvfc_sim::model::ModelParams;
use pvfc_sim::scenario::{NextGoal, TakeOver};
use pvfc_sim::validation::{ProblemConfig, ValidationError, ValidationWarning, validate};

fn check_theorem1(w: &Weights) -> Vec<Theorem1Violation> {
    theorem1_violations(w).collect()
}

/// The paper's Section 4 weights.
fn paper_weights() -> Weights {
    Weights::from(RequiredWeights {
        q_pc: 0.003,
        q_rc: 0.001,
        q_pe: 0.0003,
        q_re: 0.0001,
        r: [
            0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
        ],
        rho: 1.0,
    })
}

/// The paper model's weights of a configuration.
fn weights(c: &mut ProblemConfig) -> &mut Weights {
    match &mut c.parameters {
        ModelParams::visual_servo(w) => w,
        other => panic!("the paper's model expected, not {:?}", other.model()),
    }
}

/// The paper's simulation scenario (docs/notes/scenarios.md) with the lifted fourth point.
fn paper() -> ProblemConfig {
    let points = vec![
        [0.05, 0.05, 0.0],
        [-0.05, 0.05, 0.0],
        [-0.05, -0.05, 0.0],
        [0.05, -0.05, 0.05],
    ];
    let g_co0 = Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    ProblemConfig {
        points,
        intrinsics: [1000.0, 1000.0],
        fov: Fov {
            x_min: -240.0,
            x_max: 240.0,
            y_min: -320.0,
            y_max: 320.0,
        },
        parameters: ModelParams::visual_servo(paper_weights()),
        passivity_gain: None,
        planner: Some(PlannerConfig {
            gains: Gains::PerFeature(Features::repeat(4, 0.1)),
            ..PlannerConfig::paper_simulation()
        }),
        g_co0,
        g_bar0: g_co0,
        g_cd_f: Pose::from_rotation_vector(
            Vector3::new(-0.22, -0.31, -1.35),
            Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
        ),
        waypoints: Vec::new(),
        dt: 0.002,
        duration: 1.5,
    }
}

/// Validates, expects failure, returns the full message after checking it mentions each
/// fragment.
fn rejects(c: &ProblemConfig, fragments: &[&str]) -> Vec<ValidationError> {
    let err = validate(c).expect_err("configuration should be rejected");
    let msg = err.to_string();
    for f in fragments {
        assert!(msg.contains(f), "message {msg:?} lacks {f:?}");
    }
    err.0
}

#[test]
fn paper_configuration_is_accepted_in_both_modes() {
    assert_eq!(validate(&paper()), Ok(vec![]));
    // Constant target: theta_ec(0) is exactly pi/2, on the boundary Theorem 1 allows.
    let mut c = paper();
    c.planner = None;
    assert_eq!(validate(&c), Ok(vec![]));
}

#[test]
fn theorem1_reports_exactly_the_failing_pairs() {
    let mut c = paper();
    weights(&mut c).r[7] = 900.0; // 4 * 0.0003 * 900 = 1.08 > 1
    weights(&mut c).r[10] = 3000.0; // 4 * 0.0001 * 3000 = 1.2 > 1
    let v = check_theorem1(weights(&mut c));
    let pairs: Vec<_> = v.iter().map(|v| (v.q_name, v.r_index)).collect();
    assert_eq!(pairs, vec![("q_pe", 8), ("q_re", 11)]);
    rejects(
        &c,
        &["q_pe = 0.0003, r_8 = 900", "q_re = 0.0001, r_11 = 3000"],
    );
    // Exactly on the boundary passes: rho^2 = 4 q r.
    let mut c = paper();
    weights(&mut c).r[..3].copy_from_slice(&[0.5; 3]);
    weights(&mut c).q_pc = 0.5;
    assert!(check_theorem1(weights(&mut c)).is_empty());
}

#[test]
fn large_initial_rotation_is_a_warning() {
    let mut c = paper();
    c.planner = None;
    c.g_cd_f = Pose::from_rotation_vector(c.g_cd_f.p, Vector3::new(0.0, 0.0, 1.7));
    let w = validate(&c).unwrap();
    assert_eq!(w.len(), 1);
    assert!(
        matches!(w[0], ValidationWarning::LargeInitialRotation { field: "theta_ec(0)", theta } if (theta - 1.7).abs() < 1e-12)
    );
    assert!(w[0].to_string().contains("theta_ec(0) = 1.7"));
    let mut c = paper();
    c.g_bar0 = Pose::from_rotation_vector(c.g_co0.p, Vector3::new(1.6, 0.0, 0.0));
    c.planner = None;
    // The estimate's image is not checked without the planner; theta_ee(0) = 1.6 warns.
    let w = validate(&c).unwrap();
    assert!(w.iter().any(|w| matches!(
        w,
        ValidationWarning::LargeInitialRotation {
            field: "theta_ee(0)",
            ..
        }
    )));
}

#[test]
fn features_outside_the_fov_are_rejected() {
    let mut c = paper();
    c.g_co0.p[0] = 0.4; // |x| = 1000 * 0.45 / 1.35 = 333 px > 240 (negative depth flips the sign)
    rejects(
        &c,
        &[
            "initial.g_co: camera.points[0] projects to (-333.33",
            "outside the field of view",
        ],
    );
    let mut c = paper();
    c.g_cd_f.p[1] = -0.6;
    rejects(&c, &["target.g_cd: camera.points["]);
    let mut c = paper();
    c.g_bar0.p[1] = 0.6;
    rejects(&c, &["initial.g_bar: camera.points["]);
}

#[test]
fn depth_across_the_image_plane_is_rejected() {
    let mut c = paper();
    c.g_cd_f.p[2] = 1.35;
    let e = rejects(
        &c,
        &[
            "target.g_cd: camera.points[0] has depth 1.35 m there, on the other side of the image plane than camera.points[0] at the start (depth -1.35 m at initial.g_co)",
        ],
    );
    assert!(e.iter().all(|e| matches!(
        e,
        ValidationError::Depth { pose, .. } if pose == "target.g_cd"
    )));
    // One point behind the camera at the start, the others in front.
    let mut c = paper();
    c.points[1] = [0.0, 0.0, 10.0];
    let e = rejects(&c, &["initial.g_co: camera.points[1] has depth 8.65 m"]);
    assert!(e.iter().any(|e| matches!(
        e,
        ValidationError::Depth { pose, point: 1, .. } if pose == "initial.g_co"
    )));
}

#[test]
fn collinear_points_are_rejected() {
    let mut c = paper();
    for (i, p) in c.points.iter_mut().enumerate() {
        *p = [0.01 * i as f64, 0.02 * i as f64, 0.0];
    }
    rejects(&c, &["fewer than three non-collinear points"]);
    let mut c = paper();
    c.points.truncate(2);
    let e = rejects(
        &c,
        &[
            "camera.points has 2 entries; 3 to 16 are supported (3: the fewest that fix a pose; 16: the controller's capacity)",
        ],
    );
    assert!(
        e.iter()
            .any(|e| matches!(e, ValidationError::CollinearPoints { .. }))
    );
}

#[test]
fn non_positive_weights_and_gains_are_rejected() {
    let mut c = paper();
    weights(&mut c).r[2] = 0.0;
    weights(&mut c).rho = -1.0;
    weights(&mut c).q_rc = -0.5;
    c.intrinsics[1] = -1000.0;
    c.passivity_gain = Some([1.0; 12]);
    if let Some(k) = c.passivity_gain.as_mut() {
        k[4] = 0.0;
    }
    c.dt = 0.0;
    let p = c.planner.as_mut().unwrap();
    p.k_cd = 0.0;
    p.kappa = -2.0;
    if let Gains::PerFeature(k) = &mut p.gains {
        k[3] = -0.1;
    }
    rejects(
        &c,
        &[
            "weights.r[2] = 0: must be positive",
            "weights.rho = -1: must be positive",
            "weights.q_rc = -0.5: must not be negative",
            "camera.intrinsics[1] (ly) = -1000: must be positive",
            "controller.passivity_gain[4] = 0: must be positive",
            "time.dt = 0: must be positive",
            "planner.k_cd = 0: must be positive",
            "planner.kappa = -2: must be positive",
            "planner.ks[3] = -0.1: must be positive",
        ],
    );
    // One gain for every coordinate is named without an index.
    let mut c = paper();
    c.planner.as_mut().unwrap().gains = Gains::Uniform(f64::NAN);
    rejects(&c, &["planner.ks = NaN: not a finite number"]);
}

#[test]
fn point_and_gain_counts_are_checked_against_the_capacity_and_each_other() {
    let supported =
        "3 to 16 are supported (3: the fewest that fix a pose; 16: the controller's capacity)";
    let mut c = paper();
    c.points = (0..17)
        .map(|i| {
            let a = 0.4 * i as f64;
            [0.05 * a.cos(), 0.05 * a.sin(), 0.001 * i as f64]
        })
        .collect();
    c.planner.as_mut().unwrap().gains = Gains::Uniform(0.1);
    rejects(&c, &[&format!("camera.points has 17 entries; {supported}")]);
    c.points.truncate(16);
    assert!(validate(&c).is_ok(), "{:?}", validate(&c));
    // A count of one in words.
    let mut c = paper();
    c.points.truncate(1);
    rejects(&c, &[&format!("camera.points has 1 entry; {supported}")]);
    let mut c = paper();
    c.planner.as_mut().unwrap().gains = Gains::PerFeature(Features::repeat(3, 0.1));
    rejects(
        &c,
        &[
            "planner.ks has 6 entries, 8 required (two per point of camera.points; or one number for every coordinate)",
        ],
    );
}

#[test]
fn non_finite_numbers_are_rejected() {
    let mut c = paper();
    c.points[1][2] = f64::NAN;
    weights(&mut c).r[11] = f64::INFINITY;
    c.fov.y_max = f64::NEG_INFINITY;
    c.g_co0.p[2] = f64::NAN;
    rejects(
        &c,
        &[
            "camera.points[1][2] = NaN: not a finite number",
            "weights.r[11] = inf: not a finite number",
            "camera.fov.y_max = -inf: not a finite number",
            "initial.g_co.p[2] = NaN: not a finite number",
        ],
    );
}

#[test]
fn empty_fov_and_bad_rotations_are_rejected() {
    let mut c = paper();
    c.fov.x_min = 240.0;
    rejects(&c, &["camera.fov.x: minimum 240 is not below maximum 240"]);
    let mut c = paper();
    c.g_bar0.r = Matrix3::identity() * 1.01;
    rejects(
        &c,
        &["initial.g_bar: rotation part is not a rotation matrix"],
    );
}

/// A waypoint taken at time `t`.
fn at(t: f64, g_cd: Pose) -> NextGoal {
    NextGoal {
        take_over: TakeOver::At(t),
        g_cd,
    }
}

/// The paper's configuration with two waypoints: `g_2` at 1.5 s, the start again at 3 s, in
/// a run of 4.5 s.
fn tour() -> ProblemConfig {
    let mut c = paper();
    let g_2 = Pose::from_rotation_vector(
        Vector3::new(0.12, -0.08, -1.1),
        Vector3::new(0.1, -0.05, core::f64::consts::FRAC_PI_4),
    );
    c.waypoints = vec![at(1.5, g_2), at(3.0, c.g_co0)];
    c.duration = 4.5;
    c
}

#[test]
fn every_waypoint_gets_the_checks_of_the_target() {
    validate(&tour()).expect("the tour is valid");
    let mut c = tour();
    c.waypoints[1].g_cd.r = Matrix3::identity() * 1.01;
    let e = rejects(
        &c,
        &["target.waypoints[1].g_cd: rotation part is not a rotation matrix"],
    );
    assert_eq!(e.len(), 1, "{e:?}");
    assert_eq!(e[0].key(), "target.waypoints[1].g_cd");
    let mut c = tour();
    c.waypoints[0].g_cd.p[1] = f64::INFINITY;
    rejects(
        &c,
        &["target.waypoints[0].g_cd.p[1] = inf: not a finite number"],
    );
    let mut c = tour();
    c.waypoints[0].g_cd.p[1] = -0.6;
    let e = rejects(
        &c,
        &[
            "target.waypoints[0].g_cd: camera.points[",
            "outside the field of view",
        ],
    );
    assert!(e.iter().all(|e| matches!(
        e,
        ValidationError::OutsideFov { pose, .. } if pose == "target.waypoints[0].g_cd"
    )));
    let mut c = tour();
    c.waypoints[1].g_cd.p[2] = 1.35;
    rejects(
        &c,
        &["target.waypoints[1].g_cd: camera.points[0] has depth 1.35 m there, on the other side"],
    );
}

/// The tour with its waypoints at `times`, rejected with every fragment: its errors.
fn times_rejected(times: [f64; 2], fragments: &[&str]) -> Vec<ValidationError> {
    let mut c = tour();
    c.waypoints[0].take_over = TakeOver::At(times[0]);
    c.waypoints[1].take_over = TakeOver::At(times[1]);
    rejects(&c, fragments)
}

#[test]
fn waypoint_times_are_checked_against_the_run() {
    let e = times_rejected(
        [0.0, 4.5],
        &[
            "target.waypoints[0].at = 0: must be positive",
            "target.waypoints[1].at = 4.5: must be below time.duration = 4.5 s",
        ],
    );
    assert_eq!(e.len(), 2, "{e:?}");
    assert_eq!(e[1].key(), "target.waypoints[1].at");
    assert_eq!(
        e[1].value_and_reason(),
        Some((
            "4.5".to_string(),
            "must be below time.duration = 4.5 s: the goal would move after the run".to_string()
        ))
    );
    // Out of order and off a period: each reported, the order against the one before.
    let e = times_rejected(
        [3.001, 3.0],
        &[
            "target.waypoints[0].at = 3.001: is 1500.5 control periods",
            "target.waypoints[1].at = 3: must be after target.waypoints[0].at = 3.001 s",
        ],
    );
    assert_eq!(e.len(), 2, "{e:?}");
    // A non-finite time is refused by itself, and the next is compared with the last
    // finite one.
    let e = times_rejected(
        [f64::NAN, 3.0],
        &["target.waypoints[0].at = NaN: not a finite number"],
    );
    assert_eq!(e.len(), 1, "{e:?}");
    let mut c = tour();
    let g = c.g_co0;
    c.waypoints = vec![at(1.0, g), at(f64::NAN, g), at(0.5, g)];
    rejects(
        &c,
        &[
            "target.waypoints[1].at = NaN: not a finite number",
            "target.waypoints[2].at = 0.5: must be after target.waypoints[0].at = 1 s",
        ],
    );
}
