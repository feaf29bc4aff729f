//! The paper's simulation scenario (Section 4; docs/notes/scenarios.md), shared by the
//! integration tests that exercise the components on it.
#![allow(dead_code)] // each test crate uses a different subset

use nalgebra::Vector3;
use pvfc::camera::{CameraModel, Fov};
use pvfc::controller::Weights;
use pvfc::se3::Pose;

/// The paper's Section 4 weights (q_pc, q_rc, q_pe, q_re, R = diag(r), rho), from its
/// scenario file.
pub fn weights() -> Weights {
    pvfc_tests::paper_weights("paper-simulation")
}

/// Field of view of the simulation: x in [-240, 240], y in [-320, 320] px.
pub const SIM_FOV: Fov = Fov {
    x_min: -240.0,
    x_max: 240.0,
    y_min: -320.0,
    y_max: 320.0,
};

/// The 10 cm square target with its fourth point lifted `lift` out of the plane (0.05 m in
/// the paper scenario, 0 for the coplanar square whose plan stalls).
pub fn points(lift: f64) -> [[f64; 3]; 4] {
    [
        [0.05, 0.05, 0.0],
        [-0.05, 0.05, 0.0],
        [-0.05, -0.05, 0.0],
        [0.05, -0.05, lift],
    ]
}

/// `n` points on a 5 cm circle; `height` lifts every other point off its plane (0: a
/// planar target, for which the paper's image-space planner may stall and the hybrid one
/// is meant).
pub fn target_points(n: usize, height: f64) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| {
            let a = core::f64::consts::TAU * (i as f64 + 0.125) / n as f64;
            let z = if i % 2 == 1 { height } else { 0.0 };
            [0.05 * a.cos(), 0.05 * a.sin(), z]
        })
        .collect()
}

/// lx = ly = 1000 px (assumed; the paper does not give them) on `points(lift)`.
pub fn camera_with(lift: f64, fov: Fov) -> CameraModel {
    CameraModel::new(&points(lift), 1000.0, 1000.0, fov).unwrap()
}

/// The simulation's camera: lifted fourth point, simulation field of view.
pub fn camera() -> CameraModel {
    camera_with(0.05, SIM_FOV)
}

/// g_co(0): p = (0.2, 0.2, -1.35) m, R = I.
pub fn g_co0() -> Pose {
    Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros())
}

/// g_cd_f: p = (-0.22, -0.31, -1.35) m, a quarter turn about the optical axis.
pub fn g_cd_f() -> Pose {
    Pose::from_rotation_vector(
        Vector3::new(-0.22, -0.31, -1.35),
        Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
    )
}

/// The loop's reference on this scenario: the navigation-function plan from `g_co0` to
/// `g_cd_f` with the paper's planner settings, or the constant target `g_cd_f`.
pub fn reference(planned: bool) -> pvfc::controller::Reference {
    if planned {
        pvfc::controller::Reference::Planned(Box::new(
            pvfc::planner::Planner::new(
                camera(),
                g_co0(),
                g_cd_f(),
                pvfc::planner::PlannerConfig::paper_simulation(),
            )
            .unwrap(),
        ))
    } else {
        pvfc::controller::Reference::Constant(g_cd_f())
    }
}

/// Closes the loop on the simulation's camera (exact projection) for `steps` periods from
/// `g_co0` to the constant target `target`, with the law `law`: the plant executes the
/// commanded camera velocity plus `bias` (an offset the loop does not know: it commits
/// the commanded velocity), `g_co <- exp(-(V_wc + bias) dt) g_co`. `each` sees every
/// period's output and the image it was computed from. Returns the loop and the final true
/// pose `g_co`.
pub fn closed_loop<L: pvfc::controller::ControlLaw>(
    law: L,
    g_co0: Pose,
    target: Pose,
    steps: usize,
    bias: pvfc::se3::Twist,
    mut each: impl FnMut(&pvfc::controller::StepOutput, &pvfc::camera::Features),
) -> (pvfc::controller::VisualFeedbackLoop<L>, Pose) {
    let camera = camera();
    let dt = 0.002;
    let mut lp = pvfc::controller::VisualFeedbackLoop::new(
        camera.clone(),
        pvfc::observer::VisualMotionObserver::new(g_co0),
        pvfc::controller::Reference::Constant(target),
        law,
        dt,
    )
    .unwrap();
    let mut g_co = g_co0;
    for k in 0..steps {
        let f = camera.project(&g_co);
        let out = lp.step(k as f64 * dt, &f).unwrap();
        each(&out, &f);
        g_co = pvfc::se3::exp(&(-(out.v_wc + bias) * dt)).compose(&g_co);
    }
    (lp, g_co)
}
