//! The library's combination of the per-point camera kernels for n = 3, 4, 5, 8 and 16
//! points: against CasADi's own derivation of the stacked functions for that n (the
//! reference fixtures in `generated/export/reference/camera_n<n>.json`), against finite
//! differences, and in closed loop (observer, planner in both modes, passivity and
//! receding-horizon laws), the features kept in view.

mod paper;

use codegen::Reference;
use nalgebra::{Matrix3, Vector3};
use paper::target_points;
use pvfc::camera::{CameraModel, Features, Fov};
use pvfc::cgmres::Settings;
use pvfc::controller::{
    ControlLaw, PassivityController, RecedingHorizonController, Reference as Target,
    VisualFeedbackLoop,
};
use pvfc::navigation::{HybridNavigation, NavigationFunction};
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Planner, PlannerConfig, PlannerMode, PlannerStatus};
use pvfc::se3::{self, Pose, Twist};
use pvfc_tests::{relative_error, workspace_root};

const COUNTS: [usize; 5] = [3, 4, 5, 8, 16];

fn reference(n: usize) -> Reference {
    let path = workspace_root().join(format!("generated/export/reference/camera_n{n}.json"));
    let r = Reference::load(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.points, n, "{}", path.display());
    assert!(
        r.fixtures.len() >= 8,
        "{}: too few fixtures",
        path.display()
    );
    r
}

/// A pose from a column-major `R` and `p`.
fn pose(rotation: &[f64], position: &[f64]) -> Pose {
    Pose::new(
        Matrix3::from_column_slice(rotation),
        Vector3::from_column_slice(position),
    )
}

/// Everything of fixture `k` of a reference, as the library takes it.
struct Case {
    camera: CameraModel,
    g: Pose,
    g_final: Pose,
    kappa: f64,
    gains: Features,
    pose_weight: f64,
}

fn case(r: &Reference, k: usize) -> Case {
    let points: Vec<[f64; 3]> = r
        .input(k, "points")
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let fov = r.input(k, "fov");
    let fov = Fov {
        x_min: fov[0],
        x_max: fov[1],
        y_min: fov[2],
        y_max: fov[3],
    };
    let intrinsics = r.input(k, "intrinsics");
    Case {
        camera: CameraModel::new(&points, intrinsics[0], intrinsics[1], fov).unwrap(),
        g: pose(&r.input(k, "rotation"), &r.input(k, "position")),
        g_final: pose(&r.input(k, "final_rotation"), &r.input(k, "final_position")),
        kappa: r.input(k, "kappa")[0],
        gains: Features::from_slice(&r.input(k, "gains")).unwrap(),
        pose_weight: r.input(k, "pose_weight")[0],
    }
}

/// The library evaluates the tape of the per-point kernels where CasADi evaluated the
/// stacked expression, in another order of operations: the results agree to rounding, which
/// the conditioning of a sum of 2n terms amplifies by at most a few hundred, so 1e-12 of the
/// norm (floored where an output is near zero) leaves that room and misses any wrong term.
const TOLERANCE: f64 = 1e-12;

#[test]
fn combination_matches_casadi_stacked_derivation_for_every_count() {
    for n in COUNTS {
        let r = reference(n);
        for k in 0..r.fixtures.len() {
            let c = case(&r, k);
            let check = |got: &[f64], name: &str, floor: f64| {
                let want = r.output(k, name);
                let err = relative_error(got, &want, floor);
                assert!(
                    err <= TOLERANCE,
                    "n = {n}, fixture {k}, `{name}`: relative error {err:e}\n got  {got:?}\n want {want:?}"
                );
            };
            let f = c.camera.project(&c.g);
            check(&f, "features", 1.0);
            let j = c.camera.jacobian(&c.g);
            check(
                &j.view().iter().copied().collect::<Vec<_>>(),
                "jacobian",
                1.0,
            );
            let f_final = c.camera.project(&c.g_final);
            check(&f_final, "final_features", 1.0);

            let nav = NavigationFunction::new(*c.camera.fov(), c.kappa, c.gains, f_final).unwrap();
            let (phi, grad) = nav.potential_and_gradient(&f);
            check(&[phi], "phi", 1e-3);
            check(&grad, "gradient", 1e-6);

            let hybrid =
                HybridNavigation::towards(&c.camera, &c.g_final, c.kappa, c.gains, c.pose_weight)
                    .unwrap();
            let (phi, grad) = hybrid.potential_and_gradient(&c.g, &f, &j);
            check(&[phi], "hybrid_phi", 1e-3);
            check(grad.as_slice(), "hybrid_gradient", 1e-6);
        }
    }
}

/// Fourth-order central differences along body twists `g exp(e^)` with the exact
/// exponential: truncation `h^4 |f^(5)| / 30`, so the barrier's steep derivatives near the
/// FOV edge (the fixtures' features are 5 to 100 px inside it) do not dominate.
fn twist_fd(h: f64, mut value: impl FnMut(&Pose) -> f64, g: &Pose) -> Twist {
    Twist::from_fn(|i, _| {
        let mut at = |s: f64| {
            let mut e = Twist::zeros();
            e[i] = s * h;
            value(&g.compose(&se3::exp(&e)))
        };
        (8.0 * (at(1.0) - at(-1.0)) - (at(2.0) - at(-2.0))) / (12.0 * h)
    })
}

#[test]
fn combined_derivatives_match_finite_differences_for_every_count() {
    // Steps as in tests/kernel_proof_finite_differences.rs. Truncation h^4 |f^(5)| for the
    // twist derivatives (`twist_fd` is fourth order), h^2 |f'''| for the central differences
    // of grad phi; rounding eps |f| / h. All far below the 1e-6 tolerance for the scales here.
    for n in COUNTS {
        let r = reference(n);
        for k in 0..r.fixtures.len() {
            let c = case(&r, k);
            let j = c.camera.jacobian(&c.g);
            for row in 0..2 * n {
                let fd = twist_fd(1e-5, |g| c.camera.project(g)[row], &c.g);
                let got = Twist::from_fn(|i, _| j.view()[(row, i)]);
                let err = relative_error(got.as_slice(), fd.as_slice(), 1.0);
                assert!(err < 1e-6, "n = {n}, fixture {k}: J row {row}: {err:e}");
            }

            let nav = NavigationFunction::towards(&c.camera, &c.g_final, c.kappa, c.gains).unwrap();
            let f = c.camera.project(&c.g);
            let (_, grad) = nav.potential_and_gradient(&f);
            let fd: Vec<f64> = (0..2 * n)
                .map(|i| {
                    let (mut fp, mut fm) = (f, f);
                    fp[i] += 1e-3;
                    fm[i] -= 1e-3;
                    (nav.potential(&fp) - nav.potential(&fm)) / 2e-3
                })
                .collect();
            let err = relative_error(&grad, &fd, 1e-3);
            assert!(err < 1e-6, "n = {n}, fixture {k}: grad phi: {err:e}");
            // The planner's image-mode field: J^T grad phi is the twist derivative of phi(f(g)).
            let fd = twist_fd(1e-5, |g| nav.potential(&c.camera.project(g)), &c.g);
            let err = relative_error(j.tr_mul(&grad).as_slice(), fd.as_slice(), 1e-3);
            assert!(err < 1e-6, "n = {n}, fixture {k}: J^T grad phi: {err:e}");

            let hybrid =
                HybridNavigation::towards(&c.camera, &c.g_final, c.kappa, c.gains, c.pose_weight)
                    .unwrap();
            let value = |g: &Pose| {
                hybrid
                    .potential_and_gradient(g, &c.camera.project(g), &c.camera.jacobian(g))
                    .0
            };
            let (_, grad) = hybrid.potential_and_gradient(&c.g, &f, &j);
            let fd = twist_fd(1e-5, value, &c.g);
            let err = relative_error(grad.as_slice(), fd.as_slice(), 1e-3);
            assert!(err < 1e-6, "n = {n}, fixture {k}: grad phi': {err:e}");
        }
    }
}

struct Run {
    max_eta: f64,
    final_position_error: f64,
    final_rotation_error: f64,
    status: PlannerStatus,
}

const DT: f64 = 0.002;

/// A move from `g_co0` to `g_cd_f` with an exact initial estimate (as the paper's
/// simulation), planned from the estimate, for `t_end` s.
fn closed_loop<L: ControlLaw>(
    points: &[[f64; 3]],
    (g_co0, g_cd_f): (Pose, Pose),
    mode: PlannerMode,
    law: L,
    t_end: f64,
) -> Run {
    let camera = CameraModel::new(points, 1000.0, 1000.0, paper::SIM_FOV).unwrap();
    let config = PlannerConfig {
        mode,
        ..PlannerConfig::paper_simulation()
    };
    let planner = Planner::new(camera.clone(), g_co0, g_cd_f, config).unwrap();
    let mut lp = VisualFeedbackLoop::new(
        camera.clone(),
        VisualMotionObserver::new(g_co0),
        Target::Planned(Box::new(planner)),
        law,
        DT,
    )
    .unwrap();
    let mut g_co = g_co0;
    let mut max_eta = 0.0f64;
    for k in 0..(t_end / DT).round() as usize {
        let f = camera.project(&g_co);
        assert!(
            camera.fov().margin(&f) > 0.0,
            "{} points, {mode:?}: a feature left the FOV at t = {}",
            points.len(),
            k as f64 * DT
        );
        max_eta = max_eta.max(camera.fov().max_abs_eta(&f));
        let out = lp
            .step(k as f64 * DT, &f)
            .unwrap_or_else(|e| panic!("{} points, {mode:?}: {e}", points.len()));
        assert_eq!(out.f_bar.points(), points.len());
        g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    }
    let err = g_cd_f.inverse_compose(&g_co);
    Run {
        max_eta,
        final_position_error: err.p.norm(),
        final_rotation_error: err.rotation_angle(),
        status: lp.reference().planner().unwrap().report().status,
    }
}

/// The paper's simulation move: diagonal across the image and a quarter turn. The camera
/// centre passes within 3 cm of the target's axis on the way.
fn paper_move() -> (Pose, Pose) {
    (paper::g_co0(), paper::g_cd_f())
}

/// A move that keeps the camera centre 20 cm or more from the target's axis: three points
/// have a singular `J^T J` where the centre is on the cylinder through them perpendicular
/// to their plane (radius 5 cm here), which the paper's move crosses.
fn side_move() -> (Pose, Pose) {
    (
        paper::g_co0(),
        Pose::from_rotation_vector(Vector3::new(0.05, 0.3, -1.2), Vector3::new(0.0, 0.0, 0.5)),
    )
}

fn passivity() -> PassivityController {
    PassivityController::from_weights(&paper::weights()).unwrap()
}

fn check(run: &Run, label: &str) {
    assert_eq!(run.status, PlannerStatus::Converged, "{label}");
    assert!(run.max_eta < 0.95, "{label}: max |eta| {}", run.max_eta);
    assert!(
        run.final_position_error < 1e-5 && run.final_rotation_error < 1e-4,
        "{label}: final error {:e} m, {:e} rad",
        run.final_position_error,
        run.final_rotation_error
    );
}

#[test]
fn closed_loop_converges_with_the_features_in_view_for_every_count() {
    // Planar targets with the hybrid planner, lifted ones with the paper's and the hybrid:
    // every plan converges and the camera follows it to the goal. Three points are always
    // planar, and take the move that avoids their singular cylinder.
    for n in COUNTS {
        let mut cases = vec![(0.0, PlannerMode::Hybrid)];
        if n >= 4 {
            cases.push((0.03, PlannerMode::Image));
            cases.push((0.03, PlannerMode::Hybrid));
        }
        let task = if n == 3 { side_move() } else { paper_move() };
        for (height, mode) in cases {
            let run = closed_loop(&target_points(n, height), task, mode, passivity(), 3.0);
            let label = format!("{n} points, height {height}, {mode:?}");
            eprintln!(
                "{label}: max |eta| {:.3}, final {:.2e} m, {:.2e} rad",
                run.max_eta, run.final_position_error, run.final_rotation_error
            );
            check(&run, &label);
        }
    }
}

#[test]
fn receding_horizon_loop_runs_at_the_capacity() {
    // The solver does not depend on the point count: 16 points, RHC with the paper's
    // horizon, the hybrid planner on a planar target.
    let law = RecedingHorizonController::new(Settings::new(0.04, DT), &paper::weights()).unwrap();
    let run = closed_loop(
        &target_points(16, 0.0),
        paper_move(),
        PlannerMode::Hybrid,
        law,
        3.0,
    );
    check(&run, "16 points, RHC");
}

#[test]
fn observer_converges_for_every_count() {
    // Static camera, u_e = K_E e_e with K_E dt = 0.1 (as tests/components_observer.rs): the
    // estimation error decays by ~0.9 per period from 3 cm and 8 degrees off.
    for n in COUNTS {
        for height in [0.0, 0.03] {
            let camera =
                CameraModel::new(&target_points(n, height), 1000.0, 1000.0, paper::SIM_FOV)
                    .unwrap();
            let g_co = paper::g_co0();
            let mut obs = VisualMotionObserver::new(
                g_co.compose(&se3::exp(&Twist::new(0.03, -0.02, 0.05, 0.05, -0.08, 0.1))),
            );
            for _ in 0..300 {
                let (e_e, _) = obs
                    .estimation_error(&camera, &camera.project(&g_co))
                    .unwrap();
                obs.propagate(&Twist::zeros(), &(e_e * 10.0), 0.01).unwrap();
            }
            let err = se3::log(&obs.estimate().inverse_compose(&g_co)).norm();
            assert!(err < 1e-10, "{n} points, height {height}: error {err:e}");
        }
    }
}

#[test]
fn the_loop_rejects_an_image_of_another_point_count() {
    let camera = CameraModel::new(&target_points(5, 0.03), 1000.0, 1000.0, paper::SIM_FOV).unwrap();
    let mut lp = VisualFeedbackLoop::new(
        camera.clone(),
        VisualMotionObserver::new(paper::g_co0()),
        Target::Constant(paper::g_cd_f()),
        passivity(),
        DT,
    )
    .unwrap();
    let f = CameraModel::new(&target_points(4, 0.03), 1000.0, 1000.0, paper::SIM_FOV)
        .unwrap()
        .project(&paper::g_co0());
    let e = lp.step(0.0, &f).unwrap_err();
    assert_eq!(
        e.to_string(),
        "observer: 8 measured feature values, 10 expected (two per point)"
    );
    assert!(lp.step(0.0, &camera.project(&paper::g_co0())).is_ok());
}
