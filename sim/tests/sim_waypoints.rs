//! Waypoints (`[[target.waypoints]]`) in runs: the tour of `waypoints-tour.toml` reaches
//! each of its three goals with every feature in view, the goal moves at its period
//! without a jump of the reference, and a move the loop refuses stops the run there; the
//! tour of `waypoints-reached.toml` takes each goal at the first period the loop's estimate
//! is within 1 mm and 0.1 deg of the one before, and a tolerance never met leaves the
//! later waypoints untaken, counted, and the run not converged (the file's checks are in
//! scenario_errors.rs and components_validation.rs).

use std::path::PathBuf;

use nalgebra::{Vector3, Vector6};
use pvfc::se3::{Pose, PoseDistance};
use pvfc_sim::scenario::{NextGoal, TakeOver};
use pvfc_sim::simulator::{Recording, run_until_failure};
use pvfc_sim::sweep::{Outcome, RunRecord, Tolerances};
use pvfc_sim::{Overrides, Scenario, SimError, run};

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

fn load(name: &str) -> Scenario {
    Scenario::load(&path(name), &Overrides::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn tour() -> Scenario {
    load("waypoints-tour.toml")
}

/// The tour whose goals are taken when reached.
fn reached() -> Scenario {
    load("waypoints-reached.toml")
}

/// The file's tolerance, 1 mm and 0.1 deg, written out here.
const WITHIN_M: f64 = 1e-3;
const WITHIN_DEG: f64 = 0.1;

/// `|p|` (m) and rotation angle (degrees) of `g^-1 h`, worked out here.
fn distance(g: &Pose, h: &Pose) -> (f64, f64) {
    let e = g.inverse_compose(h);
    let cos = ((e.r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    (e.p.norm(), cos.acos().to_degrees())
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
    sc.waypoints = vec![NextGoal {
        take_over: TakeOver::At(0.2),
        g_cd: Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 1.2), Vector3::zeros()),
    }];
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

/// The periods at which the reached tour moved its goal, from its legs (each a period).
fn switch_periods(sc: &Scenario, legs: &[pvfc_sim::simulator::Leg]) -> Vec<usize> {
    legs[1..]
        .iter()
        .map(|leg| {
            let k = (leg.start / sc.dt).round() as usize;
            assert!((k as f64 * sc.dt - leg.start).abs() < 1e-12, "{leg:?}");
            k
        })
        .collect()
}

#[test]
fn the_reached_tour_takes_each_goal_at_the_first_period_the_loop_is_there() {
    let sc = reached();
    assert_eq!(sc.waypoints.len(), 2);
    let r = run(&sc, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let s = &r.summary;
    assert_eq!(s.duration, 3.5);
    assert_eq!(s.waypoints_not_taken, 0);
    assert_eq!(s.legs.len(), 3, "{:?}", s.legs);
    let goals = goals();
    let switches = switch_periods(&sc, &s.legs);
    // Measured: periods 656 and 1174 (1.312 s and 2.348 s), where the timed tour waits
    // until 1.5 s and 3 s; the true camera then 0.997 mm and 0.091 deg, 0.746 mm and
    // 0.099 deg from the goal it left.
    eprintln!("switched at periods {switches:?}");
    let mut from = 0;
    for (j, &k) in switches.iter().enumerate() {
        let (before, after) = (&goals[j].1, &goals[j + 1].1);
        assert!(s.legs[j + 1].start < goals[j + 1].0, "{:?}", s.legs);
        assert_eq!(s.legs[j].end, s.legs[j + 1].start);
        // The estimate each period's check saw is the sample's (read before the command):
        // within the tolerance of the goal in force at the switch, and at no period of
        // the leg before it.
        let within = |g: &Pose, k: usize| {
            let (p, deg) = distance(g, &pose6(&r.samples[k].g_bar));
            p <= WITHIN_M && deg <= WITHIN_DEG
        };
        assert!(within(before, k), "period {k}");
        if let Some(early) = (from..k).find(|&i| within(before, i)) {
            panic!("goal {} was reached at period {early}, taken at {k}", j + 1);
        }
        // The true camera is as close then (exact images, an exact start).
        let (p, deg) = distance(before, &pose6(&r.samples[k].g_co));
        assert!(
            p < 1.01 * WITHIN_M && deg < 1.01 * WITHIN_DEG,
            "period {k}: {p} m, {deg} deg"
        );
        // The period of the switch is against the new goal, the one before against the
        // old one: the move came before that period's command.
        let e_f = |g: &Pose, k: usize| {
            let expected = g.inverse_compose(&pose6(&r.samples[k].g_co)).error_vector();
            (Vector6::from_row_slice(&r.samples[k].e_f) - expected).norm()
        };
        assert!(
            e_f(before, k - 1) < 1e-9 && e_f(after, k) < 1e-9,
            "period {k}"
        );
        from = k;
    }
    // Each goal's image is marked from the time it took over.
    let images: Vec<f64> = r.goal_images.iter().map(|g| g.0).collect();
    let starts: Vec<f64> = s.legs.iter().map(|l| l.start).collect();
    assert_eq!(images, starts);
    // Measured: 0.42 mm and 0.045 deg from the start pose at 3.5 s, max |eta| 0.834.
    let (p, deg) = distance(&sc.g_co0, &pose6(&r.samples.last().unwrap().g_co));
    assert!(p < 1e-3 && deg < 0.1, "{p} m, {deg} deg");
    assert!(s.final_position_error < 1e-3, "{}", s.final_position_error);
    assert!(
        s.final_rotation_error_deg < 0.1,
        "{}",
        s.final_rotation_error_deg
    );
    assert!(s.max_abs_eta < 1.0, "{}", s.max_abs_eta);
    assert_eq!(s.seconds_outside_fov, 0.0);
    // Every waypoint taken: nothing more in the JSON than a timed tour has.
    let json = serde_json::to_value(s).unwrap();
    assert!(json.get("waypoints_not_taken").is_none(), "{json}");
}

/// The `[sweep]` tolerances of `paper-simulation.toml`: 2 mm and 0.5 deg.
fn judged(mut sc: Scenario) -> Scenario {
    sc.sweep = load("paper-simulation.toml").sweep;
    sc
}

/// The reached tour asking the paper's goal for 1 nm: never met in 2 s.
fn never_reached() -> Scenario {
    let mut sc = judged(reached());
    sc.duration = 2.0;
    sc.cost_interval = 2.0;
    sc.waypoints[0].take_over = TakeOver::Reached(PoseDistance {
        position: 1e-9,
        rotation: WITHIN_DEG.to_radians(),
    });
    sc
}

#[test]
fn a_tolerance_never_met_leaves_the_later_waypoints_untaken_and_the_run_not_converged() {
    let sc = never_reached();
    let r = run(&sc, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let s = &r.summary;
    // At no period was the estimate within 1 nm of the paper's goal.
    let first = goals()[0].1;
    for (k, sample) in r.samples.iter().enumerate() {
        let (p, deg) = distance(&first, &pose6(&sample.g_bar));
        assert!(p > 1e-9 || deg > WITHIN_DEG, "period {k}: {p} m, {deg} deg");
    }
    assert_eq!(s.waypoints_not_taken, 2);
    assert_eq!(s.legs.len(), 1, "{:?}", s.legs);
    assert_eq!((s.legs[0].start, s.legs[0].end), (0.0, 2.0));
    // The camera is at the paper's goal well within the sweep's 2 mm and 0.5 deg (measured
    // 0.011 mm and 0.0016 deg), and in view: only the tour left undone judges it.
    let (p, deg) = distance(&first, &pose6(&r.samples.last().unwrap().g_co));
    assert!(p < 0.5e-3 && deg < 0.1, "{p} m, {deg} deg");
    assert!(s.final_position_error < 2e-3 && s.final_rotation_error_deg < 0.5);
    assert!(s.max_abs_eta < 1.0 && s.seconds_outside_fov == 0.0 && !s.planner_stalled);
    assert_eq!(s.outcome, Some(Outcome::NotConverged));
    let json = serde_json::to_value(s).unwrap();
    assert_eq!(json["waypoints_not_taken"], 2, "{json}");
    assert_eq!(json["outcome"], "not_converged", "{json}");
    // A sweep's record of the run says so too: not converged.
    let tolerances = Tolerances::of(sc.sweep.as_ref().unwrap());
    let record = RunRecord::new(&Ok(r.clone()), tolerances);
    assert_eq!(record.outcome, Outcome::NotConverged);
    assert!(!record.converged, "{record:?}");
    // Only the goal taken is marked, and it is the final one.
    assert_eq!(r.goal_images.len(), 1);
    assert_eq!(r.f_final, sc.camera.project(&first));
    // The same tour with its own tolerance, judged alike: a success.
    let done = run(&judged(reached()), &mut |_| {}).unwrap().summary;
    assert_eq!(done.waypoints_not_taken, 0);
    assert_eq!(done.outcome, Some(Outcome::Success));
    // Without [sweep] tolerances an untaken waypoint is still not converged.
    let mut unjudged = sc.clone();
    unjudged.sweep = None;
    let s = run(&unjudged, &mut |_| {}).unwrap().summary;
    assert_eq!(s.outcome, Some(Outcome::NotConverged));
}

#[test]
fn a_tolerance_met_at_the_start_takes_one_goal_a_period() {
    let mut sc = reached();
    sc.duration = 0.02;
    sc.cost_interval = 0.02;
    // Any pose is within 10 m and a half turn of the goal: each waypoint is taken as soon
    // as it is looked at, the first before the first command.
    let anywhere = TakeOver::Reached(PoseDistance {
        position: 10.0,
        rotation: core::f64::consts::PI,
    });
    for w in &mut sc.waypoints {
        w.take_over = anywhere;
    }
    let r = run(&sc, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    let s = &r.summary;
    assert_eq!(s.waypoints_not_taken, 0);
    let spans: Vec<(f64, f64)> = s.legs.iter().map(|l| (l.start, l.end)).collect();
    assert_eq!(spans, [(0.0, 0.0), (0.0, 0.002), (0.002, 0.02)]);
    assert_eq!(r.goal_images.len(), 3);
}

#[test]
fn simulate_names_the_waypoints_never_taken() {
    let dir = pvfc_tests::scratch("waypoints", "never-taken");
    let file = dir.join("never.toml");
    let text = std::fs::read_to_string(path("waypoints-reached.toml"))
        .unwrap()
        .replacen("position = 0.001,", "position = 1e-9,", 1);
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = pvfc_tests::run(
        env!("CARGO_BIN_EXE_pvfc"),
        &[
            "simulate",
            file.to_str().unwrap(),
            "--duration",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for line in [
        "  goal 1 from t = 0 s: ",
        "  goal 2 never taken (target.waypoints[0]): the estimate never came within 1e-9 m \
         and 0.1 deg of goal 1\n",
        "  goal 3 never taken (target.waypoints[1]): it comes after target.waypoints[0]\n",
        "  outcome: not_converged (in view throughout, no stall; 2 waypoints never taken)\n",
    ] {
        assert!(stdout.contains(line), "{stdout} lacks {line:?}");
    }
    assert!(!stdout.contains("  goal 2 from"), "{stdout}");
    // The image marks the one goal taken and names the others.
    let svg = std::fs::read_to_string(out.join("image.svg")).unwrap();
    assert!(svg.contains("goal 1 (t = 0 s)"), "a numbered goal 1");
    assert!(svg.contains("goals 2 and 3 never taken, not marked"));
    assert!(!svg.contains("goal 2 (t ="));
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"waypoints_not_taken\": 2"), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}
