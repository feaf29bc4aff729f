//! Planner alone on the paper's simulation scenario (lifted fourth point) and on the coplanar
//! square: the paper's image-space potential stalls on the square, the hybrid one converges;
//! time scaling to speed limits keeps the planned path; a seeded study of random coplanar
//! start/goal pairs.

mod paper;

use nalgebra::Vector3;
use paper::{g_cd_f as target, g_co0 as start};
use pvfc::camera::{CameraModel, Features, Fov};
use pvfc::planner::{Gains, Planner, PlannerConfig, PlannerError, PlannerMode, PlannerStatus};
use pvfc::se3::{self, Pose};
use pvfc_tests::Rng;

const DT: f64 = 0.002;

fn camera(lift: f64) -> CameraModel {
    paper::camera_with(lift, paper::SIM_FOV)
}

#[test]
fn paper_scenario_stays_in_fov_and_reaches_target() {
    let mut planner = Planner::new(
        camera(0.05),
        start(),
        target(),
        PlannerConfig::paper_simulation(),
    )
    .unwrap();
    let mut first = None;
    // 3 s: phi decays at ~13 /s near the goal (measured), so the pose error (~sqrt(phi))
    // falls below 1e-7 by then; the FOV is checked at every 2 ms sample.
    for _ in 0..1500 {
        let r = planner.advance(DT).unwrap();
        first.get_or_insert(r);
        assert!(r.fov_margin > 0.0, "left the FOV at t = {}", r.time);
        assert!(
            r.max_abs_eta < 0.9,
            "max |eta| {} at t = {}",
            r.max_abs_eta,
            r.time
        );
        assert!(
            !matches!(r.status, PlannerStatus::Stalled { .. }),
            "false stall at t = {}: {:?}",
            r.time,
            r.status
        );
    }
    // The start is stiff: the first period needs several adaptive steps (tens of rad/s in
    // the first milliseconds, docs/notes/planner.md).
    let first = first.unwrap();
    assert!(first.steps > 3, "{} steps in the first period", first.steps);
    assert!(first.velocity.norm() > 10.0);
    let r = planner.report();
    assert_eq!(r.status, PlannerStatus::Converged, "{r:?}");
    assert!(r.max_abs_eta_seen < 0.9 && r.min_fov_margin > 0.0);
    let err = se3::log(&target().inverse_compose(planner.pose()));
    assert!(err.amax() < 1e-6, "pose error {err}");
}

#[test]
fn integration_is_converged_in_the_tolerance() {
    // Halving the tolerance by 1e3 must not move the plan by more than ~1e-7 at 0.4 s, where
    // the motion is fastest after the start: the default tolerances resolve the flow itself.
    let run = |rtol: f64, atol: f64| {
        let cfg = PlannerConfig {
            rtol,
            atol,
            ..PlannerConfig::paper_simulation()
        };
        let mut p = Planner::new(camera(0.05), start(), target(), cfg).unwrap();
        for _ in 0..200 {
            p.advance(DT).unwrap();
        }
        *p.pose()
    };
    let a = run(1e-8, 1e-10);
    let b = run(1e-11, 1e-13);
    let d = se3::log(&a.inverse_compose(&b));
    assert!(d.amax() < 1e-7, "{d}");
}

#[test]
fn period_ends_do_not_cut_the_steps() {
    // Period ends inside a step are served from the step's continuous extension, so the
    // integrator's steps do not depend on the periods: advancing in 2 ms periods takes the
    // 220 steps of one advance over the whole 1.5 s (780 when every step was cut at a period
    // end) and lands where the long advance does, but for the rounding of the two poses'
    // renormalisation (measured 2.5e-18).
    let new = || {
        Planner::new(
            camera(0.05),
            start(),
            target(),
            PlannerConfig::paper_simulation(),
        )
        .unwrap()
    };
    let mut periods = new();
    let mut steps = 0;
    for _ in 0..750 {
        steps += periods.advance(DT).unwrap().steps;
    }
    let mut whole = new();
    let once = whole.advance(1.5).unwrap().steps;
    assert_eq!(steps, once, "steps in 750 periods against one advance");
    let d = se3::log(&whole.pose().inverse_compose(periods.pose()));
    assert!(d.amax() < 1e-15, "{d}");
}

#[test]
fn mean_velocity_reproduces_the_planned_displacement() {
    let mut p = Planner::new(
        camera(0.05),
        start(),
        target(),
        PlannerConfig::paper_simulation(),
    )
    .unwrap();
    for _ in 0..3 {
        let g0 = *p.pose();
        let r = p.advance(DT).unwrap();
        let g1 = g0.compose(&se3::exp(&(r.mean_velocity * DT)));
        assert!((g1.r - p.pose().r).amax() < 1e-12 && (g1.p - p.pose().p).amax() < 1e-12);
    }
}

#[test]
fn coplanar_square_stall_is_detected() {
    let mut planner = Planner::new(
        camera(0.0),
        start(),
        target(),
        PlannerConfig::paper_simulation(),
    )
    .unwrap();
    let mut status = PlannerStatus::Moving;
    for _ in 0..1500 {
        status = planner.advance(DT).unwrap().status;
        if matches!(status, PlannerStatus::Stalled { .. }) {
            break;
        }
    }
    let PlannerStatus::Stalled {
        phi, gradient_norm, ..
    } = status
    else {
        panic!("no stall detected: {:?}", planner.report());
    };
    // The coplanar-square finding (docs/notes/planner.md): the spurious point is ~31 degrees
    // of tilt from g_cd_f while the image is close to the final one (phi ~ 2e-6 measured).
    let tilt = planner
        .pose()
        .inverse_compose(&target())
        .rotation_angle()
        .to_degrees();
    assert!(tilt > 20.0, "stalled only {tilt} degrees from the target");
    // On the converging (lifted) run |J^T grad phi| / sqrt(phi) stays ~1.5 (measured); at the
    // stall it is ~0.01 and falling, and phi itself stays far above the convergence level.
    assert!(phi > 1e-8, "phi {phi}");
    assert!(
        gradient_norm < 0.05 * phi.sqrt(),
        "{gradient_norm} vs phi {phi}"
    );
    assert!(planner.report().decay_rate < planner.config().stall_rate);
    let f = planner.features();
    let ff = planner.final_features();
    assert!(
        (f - ff).amax() < 3.0,
        "image {} px from the final",
        (f - ff).amax()
    );
}

#[test]
fn paper_experiment_scenario_converges_inside_its_fov() {
    // The experiment's values (docs/notes/scenarios.md): narrower FOV, k_cd = 1.4e5, K_s
    // alternating 0.1 / 0.05.
    let fov = Fov {
        x_min: -350.0,
        x_max: 350.0,
        y_min: -200.0,
        y_max: 200.0,
    };
    let cam = paper::camera_with(0.05, fov);
    let start = Pose::from_rotation_vector(
        Vector3::new(0.2, 0.0, -1.3),
        Vector3::new(0.0, core::f64::consts::PI / 12.0, 0.0),
    );
    let target = Pose::from_rotation_vector(Vector3::new(0.03, 0.0, -0.6), Vector3::zeros());
    let cfg = PlannerConfig {
        k_cd: 1.4e5,
        gains: Gains::PerFeature(
            Features::from_slice(&[0.1, 0.05, 0.1, 0.05, 0.1, 0.05, 0.1, 0.05]).unwrap(),
        ),
        ..PlannerConfig::paper_simulation()
    };
    let mut p = Planner::new(cam, start, target, cfg).unwrap();
    // Measured: with k_cd = 1.4e5 (43x below the simulation's) and the assumed lx = ly =
    // 1000 px the plan decays at a nearly constant -phi'/phi ~ 0.23 /s, so over the
    // experiment's I = 15 s phi falls ~35x (it converges, slowly: phi ~ 2e-8 at 60 s).
    let phi0 = p.report().phi;
    let mut last_phi = phi0;
    for _ in 0..1500 {
        let r = p.advance(0.01).unwrap();
        assert!(r.fov_margin > 0.0, "left the FOV at t = {}", r.time);
        assert!(r.phi <= last_phi, "phi increased at t = {}", r.time);
        assert!(
            r.decay_rate > 0.1,
            "rate {} at t = {}",
            r.decay_rate,
            r.time
        );
        assert_eq!(r.status, PlannerStatus::Moving);
        last_phi = r.phi;
    }
    assert!(last_phi < 0.05 * phi0, "phi {phi0} -> {last_phi} in 15 s");
}

/// The paper's simulation gains with the hybrid potential at its default weight.
fn hybrid() -> PlannerConfig {
    PlannerConfig {
        mode: PlannerMode::Hybrid,
        ..PlannerConfig::paper_simulation()
    }
}

#[test]
fn hybrid_mode_converges_on_the_coplanar_square() {
    let mut planner = Planner::new(camera(0.0), start(), target(), hybrid()).unwrap();
    // 3 s as the scenario file: measured, the plan is within 1 mm and 0.1 degrees of g_cd_f
    // at 1.1 s and converged (phi' < 1e-12) at 2.03 s.
    for _ in 0..1500 {
        let r = planner.advance(DT).unwrap();
        assert!(r.fov_margin > 0.0, "left the FOV at t = {}", r.time);
        assert!(
            !matches!(r.status, PlannerStatus::Stalled { .. }),
            "stalled at t = {}: {:?}",
            r.time,
            r.status
        );
    }
    let r = planner.report();
    assert_eq!(r.status, PlannerStatus::Converged, "{r:?}");
    // max |eta| 0.833 measured, the paper's planner on the lifted target reaches 0.834.
    assert!(r.max_abs_eta_seen < 0.9, "max |eta| {}", r.max_abs_eta_seen);
    // phi' < 1e-12 bounds the pose energy by 1e-10 / beta: |p| < 1.5e-4 m, theta < 0.01
    // degrees at beta = 0.01; the decay goes on to ~1e-9 m by 3 s (measured).
    let err = target().inverse_compose(planner.pose());
    assert!(err.p.norm() < 1e-6, "position error {} m", err.p.norm());
    assert!(
        err.rotation_angle().to_degrees() < 1e-4,
        "rotation error {} deg",
        err.rotation_angle().to_degrees()
    );
}

#[test]
fn image_mode_ignores_the_hybrid_weight_and_limits_that_do_not_bind() {
    // The paper's plan on the lifted target must not move: in the image mode the pose weight
    // is unused, and speed limits above the plan's peak (57.6 m/s and 34.3 rad/s measured)
    // give sigma = 1 exactly, hence the same poses to the bit.
    let other = PlannerConfig {
        pose_weight: 5.0,
        max_linear_speed: Some(1e3),
        max_angular_speed: Some(1e3),
        ..PlannerConfig::paper_simulation()
    };
    let mut a = Planner::new(
        camera(0.05),
        start(),
        target(),
        PlannerConfig::paper_simulation(),
    )
    .unwrap();
    let mut b = Planner::new(camera(0.05), start(), target(), other).unwrap();
    for _ in 0..300 {
        let (ra, rb) = (a.advance(DT).unwrap(), b.advance(DT).unwrap());
        assert_eq!(ra.phi, rb.phi);
        assert_eq!(rb.time_scale, 1.0);
    }
    assert_eq!(a.pose(), b.pose());
    assert!(a.report().max_linear_speed_seen > 10.0, "{:?}", a.report());
}

#[test]
fn every_bad_configuration_value_is_named_by_validate_and_by_new() {
    let good = PlannerConfig::paper_simulation();
    assert_eq!(good.validate(), Ok(()));
    let cases: Vec<(&str, PlannerConfig, f64)> = vec![
        ("k_cd", PlannerConfig { k_cd: 0.0, ..good }, 0.0),
        (
            "kappa",
            PlannerConfig {
                kappa: f64::INFINITY,
                ..good
            },
            f64::INFINITY,
        ),
        (
            "ks",
            PlannerConfig {
                gains: Gains::Uniform(-0.1),
                ..good
            },
            -0.1,
        ),
        (
            "rtol",
            PlannerConfig {
                rtol: -1e-8,
                ..good
            },
            -1e-8,
        ),
        ("atol", PlannerConfig { atol: 0.0, ..good }, 0.0),
        (
            "max_steps_per_advance",
            PlannerConfig {
                max_steps_per_advance: 0,
                ..good
            },
            0.0,
        ),
        (
            "converged_phi",
            PlannerConfig {
                converged_phi: 0.0,
                ..good
            },
            0.0,
        ),
        (
            "stall_rate",
            PlannerConfig {
                stall_rate: -1.0,
                ..good
            },
            -1.0,
        ),
        // In either mode, so that switching the mode cannot meet a bad weight.
        (
            "pose_weight",
            PlannerConfig {
                pose_weight: 0.0,
                ..good
            },
            0.0,
        ),
        (
            "max_linear_speed",
            PlannerConfig {
                max_linear_speed: Some(0.0),
                ..good
            },
            0.0,
        ),
        (
            "max_angular_speed",
            PlannerConfig {
                max_angular_speed: Some(-1.0),
                ..good
            },
            -1.0,
        ),
    ];
    for (field, config, value) in cases {
        let e = config.validate().unwrap_err();
        match e {
            PlannerError::Parameter {
                field: f,
                value: v,
                requirement,
            } => {
                assert_eq!((f, v), (field, value));
                let msg = e.to_string();
                assert!(msg.contains(field) && msg.contains(requirement), "{msg}");
            }
            other => panic!("{field}: {other:?}"),
        }
        let built = Planner::new(camera(0.05), start(), target(), config);
        assert_eq!(built.err(), Some(e), "{field}");
    }
}

/// The pose where `phi` first drops below `threshold`: advance by periods, then bisect the
/// period that crosses (the flow never increases `phi`, so the crossing is unique) on clones
/// of the planner, to within 1e-15 s or so of planner time.
fn crossing(mut planner: Planner, threshold: f64) -> (Pose, f64) {
    loop {
        let before = planner.clone();
        if planner.advance(DT).unwrap().phi >= threshold {
            continue;
        }
        let (mut lo, mut hi) = (0.0, DT);
        for _ in 0..50 {
            let mid = 0.5 * (lo + hi);
            let mut q = before.clone();
            if q.advance(mid).unwrap().phi < threshold {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let mut q = before;
        q.advance(hi).unwrap();
        return (*q.pose(), q.time());
    }
}

#[test]
fn time_scaling_keeps_the_path_and_bounds_the_planned_speed() {
    // The experiment base's limits on the simulation's plan, whose unscaled start reaches
    // 57.6 m/s and 34.3 rad/s (measured): the field is scaled by a positive sigma, which only
    // reparametrises time, so the poses at equal phi agree to the integrator's tolerance
    // (~1e-11 measured with rtol 1e-8) while the limited plan arrives much later. A
    // direction change (clipping components, scaling v and w apart) would move them by mm.
    let (v_max, w_max) = (0.5, 1.0);
    for (lift, base) in [(0.05, PlannerConfig::paper_simulation()), (0.0, hybrid())] {
        let limited = PlannerConfig {
            max_linear_speed: Some(v_max),
            max_angular_speed: Some(w_max),
            ..base
        };
        for threshold in [1e-1, 1e-2, 1e-4] {
            let free = Planner::new(camera(lift), start(), target(), base).unwrap();
            let slow = Planner::new(camera(lift), start(), target(), limited).unwrap();
            let (g_free, t_free) = crossing(free, threshold);
            let (g_slow, t_slow) = crossing(slow, threshold);
            let d = se3::log(&g_free.inverse_compose(&g_slow)).amax();
            assert!(
                d < 1e-8,
                "lift {lift}, phi = {threshold}: poses differ by {d}"
            );
            assert!(t_slow > 3.0 * t_free, "{t_slow} s vs {t_free} s");
        }
        let mut p = Planner::new(camera(lift), start(), target(), limited).unwrap();
        let mut q = Planner::new(camera(lift), start(), target(), base).unwrap();
        for _ in 0..500 {
            let r = p.advance(DT).unwrap();
            q.advance(DT).unwrap();
            assert!(r.time_scale > 0.0 && r.time_scale <= 1.0);
        }
        let (r, free) = (p.report(), q.report());
        assert!(r.max_linear_speed_seen <= v_max * (1.0 + 1e-12), "{r:?}");
        assert!(r.max_angular_speed_seen <= w_max * (1.0 + 1e-12), "{r:?}");
        // The limits did bind: the unscaled plan is far faster.
        assert!(free.max_linear_speed_seen > 10.0 * v_max, "{free:?}");
        assert!(free.max_angular_speed_seen > 10.0 * w_max, "{free:?}");
    }
}

/// A random pose of the coplanar square in front of the simulation camera: 1 to 1.6 m away,
/// up to 0.3 m off axis, tilted up to ~0.5 rad about x and y and turned freely about the
/// optical axis, with every feature at |eta| < 0.8.
fn random_visible_pose(rng: &mut Rng, cam: &CameraModel) -> Pose {
    loop {
        let p = Vector3::new(
            rng.range(-0.3, 0.3),
            rng.range(-0.3, 0.3),
            -rng.range(1.0, 1.6),
        );
        let w = Vector3::new(
            rng.range(-0.5, 0.5),
            rng.range(-0.5, 0.5),
            rng.range(-core::f64::consts::PI, core::f64::consts::PI),
        );
        let g = Pose::from_rotation_vector(p, w);
        if cam.fov().max_abs_eta(&cam.project(&g)) < 0.8 {
            return g;
        }
    }
}

/// Runs a plan until it converges or stalls, at most 10 s of planner time (the slowest
/// hybrid plan of the study converges at 2.2 s); the planner's report has the outcome.
fn run_until_settled(cam: &CameraModel, a: Pose, b: Pose, cfg: PlannerConfig) -> Planner {
    let mut p = Planner::new(cam.clone(), a, b, cfg).unwrap();
    for _ in 0..1000 {
        let r = p.advance(0.01).unwrap();
        if !matches!(r.status, PlannerStatus::Moving) {
            break;
        }
    }
    p
}

#[test]
fn seeded_coplanar_pairs_converge_with_the_hybrid_planner() {
    // 20 seeded start/goal pairs of the 10 cm coplanar square, the simulation's camera and
    // planner gains. Measured: the paper's planner stalls on 7 (21 to 43 degrees from the
    // goal; 44 of 100 pairs with this generator), the hybrid one converges on all 20 (and on
    // all 100, for every beta from 3e-4 to 0.3), never above |eta| 0.79 (0.80 over the 100).
    let cam = camera(0.0);
    let mut rng = Rng::new(2013);
    let mut stalls = 0;
    for k in 0..20 {
        let (a, b) = (
            random_visible_pose(&mut rng, &cam),
            random_visible_pose(&mut rng, &cam),
        );
        let paper = run_until_settled(&cam, a, b, PlannerConfig::paper_simulation());
        if matches!(paper.report().status, PlannerStatus::Stalled { .. }) {
            stalls += 1;
        }
        let h = run_until_settled(&cam, a, b, hybrid());
        let r = h.report();
        assert_eq!(r.status, PlannerStatus::Converged, "pair {k}: {r:?}");
        assert!(
            r.max_abs_eta_seen < 1.0 && r.min_fov_margin > 0.0,
            "pair {k}: {r:?}"
        );
        let err = b.inverse_compose(h.pose());
        assert!(
            err.p.norm() < 1e-4 && err.rotation_angle().to_degrees() < 0.01,
            "pair {k}: {} m, {} deg",
            err.p.norm(),
            err.rotation_angle().to_degrees()
        );
    }
    // The study is only a test of the hybrid mode if the paper's planner fails on some pairs.
    assert!(
        stalls >= 3,
        "the paper's planner stalled on only {stalls} of 20"
    );
}
