//! Planner alone on the paper's simulation scenario (SPEC section 8, lifted fourth point) and
//! on the coplanar square of SPEC section 5.

mod paper;

use nalgebra::Vector3;
use paper::{g_cd_f as target, g_co0 as start};
use pvfc::camera::{CameraModel, Fov};
use pvfc::planner::{Planner, PlannerConfig, PlannerStatus};
use pvfc::se3::{self, Pose};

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
    // The start is stiff: the first period needs several adaptive steps (SPEC: tens of
    // rad/s in the first milliseconds).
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
    // SPEC section 5: the spurious point is ~31 degrees of tilt from g_cd_f while the image
    // is close to the final one (phi ~ 2e-6 measured).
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
    // SPEC section 8, experiment: narrower FOV, k_cd = 1.4e5, K_s alternating 0.1 / 0.05.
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
        gains: core::array::from_fn(|j| if j % 2 == 0 { 0.1 } else { 0.05 }),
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
