//! Waypoints (`[[target.waypoints]]`) in runs: the tour of `waypoints-tour.toml` reaches
//! each of its three goals with every feature in view, the goal moves at its period
//! without a jump of the reference, and a move the loop refuses stops the run there (the
//! file's checks are in scenario_errors.rs and components_validation.rs).

use std::path::PathBuf;

use nalgebra::Vector3;
use pvfc::se3::Pose;
use pvfc_sim::simulator::{Recording, run_until_failure};
use pvfc_sim::{Overrides, Scenario, SimError, run};

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

fn tour() -> Scenario {
    Scenario::load(&path("waypoints-tour.toml"), &Overrides::default())
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The tour's goals as the file gives them, written out here: the paper's goal, the
/// tilted `g_2` from 1.5 s, the start pose from 3 s.
fn goals() -> [(f64, Pose); 3] {
    let pose = |p: [f64; 3], w: [f64; 3]| Pose::from_rotation_vector(p.into(), w.into());
    [
        (
            0.0,
            pose(
                [-0.22, -0.31, -1.35],
                [0.0, 0.0, core::f64::consts::FRAC_PI_2],
            ),
        ),
        (
            1.5,
            pose(
                [0.12, -0.08, -1.1],
                [0.1, -0.05, core::f64::consts::FRAC_PI_4],
            ),
        ),
        (3.0, pose([0.2, 0.2, -1.35], [0.0; 3])),
    ]
}

/// The pose a sample's `[p; xi theta]` columns describe.
fn pose6(v: &[f64; 6]) -> Pose {
    Pose::from_rotation_vector(
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    )
}

#[test]
fn the_tour_reaches_every_goal_with_every_feature_in_view() {
    let sc = tour();
    assert_eq!(sc.waypoints.len(), 2);
    let r = run(&sc, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let s = &r.summary;
    assert_eq!(s.duration, 4.5);
    assert_eq!(s.legs.len(), 3, "{:?}", s.legs);
    let ends = [1.5, 3.0, 4.5];
    for ((leg, (start, _)), end) in s.legs.iter().zip(goals()).zip(ends) {
        assert_eq!((leg.start, leg.end), (start, end), "{leg:?}");
        // Measured: 0.30 mm and 0.032 deg at 1.5 s (the paper's goal), 0.040 mm and
        // 0.0045 deg at 3 s, 0.049 mm and 0.0071 deg at 4.5 s.
        assert!(leg.position_error < 1e-3, "{leg:?}");
        assert!(leg.rotation_error_deg < 0.1, "{leg:?}");
    }
    // The final errors are the last leg's, against the start pose the tour returns to.
    let last = s.legs[2];
    assert_eq!(s.final_position_error, last.position_error);
    assert_eq!(s.final_rotation_error_deg, last.rotation_error_deg);
    let g_co = pose6(&r.samples.last().unwrap().g_co);
    assert!(g_co.p.metric_distance(&sc.g_co0.p) < 2e-3, "{:?}", g_co.p);
    // Measured max |eta| 0.834: every feature stays in view on all three legs.
    assert!(s.max_abs_eta < 1.0, "{}", s.max_abs_eta);
    assert_eq!(s.seconds_outside_fov, 0.0);
    // Each goal's image is the one the figures mark, the last one f_final.
    let images: Vec<f64> = r.goal_images.iter().map(|g| g.0).collect();
    assert_eq!(images, [0.0, 1.5, 3.0]);
    for ((_, f), (_, g)) in r.goal_images.iter().zip(goals()) {
        let expected = sc.camera.project(&g);
        let pairs = f.as_slice().iter().zip(expected.as_slice());
        assert!(
            pairs.into_iter().all(|(a, b)| (a - b).abs() < 1e-9),
            "{f:?} vs {expected:?}"
        );
    }
    assert_eq!(r.f_final, r.goal_images[2].1);
}

/// Period 750 is `t = 1.5 s`, where the first waypoint acts.
const SWITCH: usize = 750;

#[test]
fn the_goal_moves_at_its_period_and_the_reference_does_not_jump() {
    let sc = tour();
    let mut still = sc.clone();
    still.waypoints.clear();
    let short = |mut s: Scenario| {
        s.duration = 1.6;
        s.cost_interval = 1.6;
        run(&s, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"))
    };
    let (moved, held) = (short(sc.clone()), short(still));
    let (a, b) = (&moved.samples, &held.samples);
    assert!((a[SWITCH].t - 1.5).abs() < 1e-12, "{}", a[SWITCH].t);
    // Up to the switch the two runs are one.
    for k in 0..SWITCH {
        assert_eq!(a[k].g_cd, b[k].g_cd, "period {k}");
        assert_eq!(a[k].g_co, b[k].g_co, "period {k}");
        assert_eq!(a[k].e_f, b[k].e_f, "period {k}");
    }
    // The new plan starts where the old one was: the first sample against the new goal
    // has the old plan's g_cd, and the one after it moves elsewhere.
    assert_eq!(a[SWITCH].g_cd, b[SWITCH].g_cd);
    assert_eq!(a[SWITCH].g_co, b[SWITCH].g_co);
    assert_ne!(a[SWITCH + 1].g_cd, b[SWITCH + 1].g_cd);
    // The pose error e_f is against the goal in force: the paper's before the switch, g_2
    // from it on (the loop's goal is the waypoint).
    let [(_, g1), (_, g2), _] = goals();
    let e_f = |g: &Pose, k: usize| g.inverse_compose(&pose6(&a[k].g_co)).error_vector();
    let close = |x: &[f64; 6], g: &Pose, k: usize| {
        let d = (nalgebra::Vector6::from_row_slice(x) - e_f(g, k)).norm();
        assert!(
            d < 1e-9,
            "period {k}: e_f {x:?} is {d} from the expected one"
        );
    };
    close(&a[SWITCH - 1].e_f, &g1, SWITCH - 1);
    close(&a[SWITCH].e_f, &g2, SWITCH);
    close(&b[SWITCH].e_f, &g1, SWITCH);
    assert_ne!(a[SWITCH].e_f, b[SWITCH].e_f);
    // The legs split there: the paper's goal reached by 1.5 s, g_2 far at 1.6 s.
    let legs = &moved.summary.legs;
    assert_eq!(legs.len(), 2, "{legs:?}");
    assert_eq!((legs[0].end, legs[1].start, legs[1].end), (1.5, 1.5, 1.6));
    assert!(legs[0].position_error < 1e-3, "{legs:?}");
    assert!(legs[1].position_error > 0.1, "{legs:?}");
    // Without waypoints no legs are listed, and the JSON is as it was.
    assert!(held.summary.legs.is_empty());
    let json = serde_json::to_value(&held.summary).unwrap();
    assert!(json.get("legs").is_none(), "{json}");
    assert_eq!(held.goal_images.len(), 1);
}

#[test]
fn a_goal_the_loop_refuses_stops_the_run_at_its_time() {
    let mut sc = tour();
    sc.duration = 0.4;
    sc.cost_interval = 0.4;
    // Behind the camera: the loop refuses it (the file's checks would have, too).
    sc.waypoints = vec![(
        0.2,
        Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 1.2), Vector3::zeros()),
    )];
    let stop = || false;
    let r = run_until_failure(&sc, Recording::all(&stop), &mut |_| {}).unwrap();
    let failure = r.failure.expect("a refused goal stops the run");
    assert!(
        matches!(failure, SimError::Controller { time, .. } if (time - 0.2).abs() < 1e-12),
        "{failure:?}"
    );
    let message = failure.to_string();
    assert!(
        message.starts_with("at t = 0.2 s: ") && message.contains("the new goal g_cd_f"),
        "{message}"
    );
    let s = &r.result.summary;
    assert!(
        s.failure_time.is_some_and(|t| (t - 0.2).abs() < 1e-12),
        "{s:?}"
    );
    assert_eq!(r.result.samples.len(), 100);
    // The one leg is the first goal's, to the failure; f_final stays its image.
    assert_eq!(s.legs.len(), 1, "{:?}", s.legs);
    assert_eq!(s.legs[0].start, 0.0);
    assert!((s.legs[0].end - 0.2).abs() < 1e-12, "{:?}", s.legs);
    assert_eq!(r.result.goal_images.len(), 1);
    assert_eq!(r.result.f_final, sc.camera.project(&sc.g_cd_f));
}
