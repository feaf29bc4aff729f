//! The paper's simulation as the Rust library's visual feedback loop runs it, and its
//! camera and poses as C gives them, for the tests of the loop through C (`c_loop`,
//! `c_example`) and the `loop_period` example. Apart from `common`, whose users include a
//! test with its own global allocator: this module links the support library, which has one.
#![allow(dead_code)]

use pvfc::camera::{CameraModel, Fov};
use pvfc::cgmres::Settings;
use pvfc::controller::{RecedingHorizonController, Reference, VisualFeedbackLoop};
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Planner, PlannerConfig};
use pvfc::se3::{self, Pose, Twist};
use pvfc_capi::visual_loop::{PVFC_MAX_POINTS, PvfcCamera, PvfcFov, PvfcPose};

/// The paper's control period, s.
pub const DT: f64 = 0.002;

/// The paper's simulation's target: a 10 cm square with one corner lifted 5 cm, seen with
/// `lx = ly = 1000` px through a 480 x 640 px view.
pub const POINTS: [[f64; 3]; 4] = [
    [0.05, 0.05, 0.0],
    [-0.05, 0.05, 0.0],
    [-0.05, -0.05, 0.0],
    [0.05, -0.05, 0.05],
];
/// The paper's field of view `[x_min, x_max, y_min, y_max]`, px.
pub const FOV: [f64; 4] = [-240.0, 240.0, -320.0, 320.0];

/// The paper's camera as the Rust library builds it.
pub fn rust_camera() -> CameraModel {
    let [x_min, x_max, y_min, y_max] = FOV;
    let fov = Fov {
        x_min,
        x_max,
        y_min,
        y_max,
    };
    CameraModel::new(&POINTS, 1000.0, 1000.0, fov).unwrap()
}

/// The start `g_co(0) = gbar(0)` of the paper's simulation.
pub fn start() -> Pose {
    Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros())
}

/// The goal `g_cd_f`: the target 1.35 m ahead, a quarter turn about the optical axis.
/// Its rotation written exactly, as a C program writes it (the rotation vector's
/// `cos(pi/2)` is 6e-17, not 0).
pub fn goal() -> Pose {
    let r = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    Pose::new(r, Vector3::new(-0.22, -0.31, -1.35))
}

/// The plant: a camera that executes `v_wc` exactly for a period, `g_co <- exp(-V dt) g_co`.
pub fn advance(g_co: &Pose, v_wc: &Twist) -> Pose {
    se3::exp(&(-v_wc * DT)).compose(g_co)
}

/// The Rust library's loop of the paper's simulation: its camera, start and goal, the
/// planner's default settings or the constant target, the controller's default settings.
pub fn rust_loop(planned: bool) -> VisualFeedbackLoop<RecedingHorizonController> {
    rust_loop_with(planned.then(PlannerConfig::default))
}

/// [`rust_loop`] with these planner settings, or the constant target for `None`.
pub fn rust_loop_with(
    planner: Option<PlannerConfig>,
) -> VisualFeedbackLoop<RecedingHorizonController> {
    let camera = rust_camera();
    let reference = if let Some(config) = planner {
        let plan = Planner::new(camera.clone(), start(), goal(), config);
        Reference::Planned(Box::new(plan.unwrap()))
    } else {
        Reference::Constant(goal())
    };
    let weights = pvfc_tests::paper_weights("paper-simulation");
    let law = RecedingHorizonController::new(Settings::new(0.04, DT), &weights).unwrap();
    let observer = VisualMotionObserver::new(start());
    VisualFeedbackLoop::new(camera, observer, reference, law, DT).unwrap()
}

/// The position error in m and the rotation angle in rad of `g_co` against `g_cd_f`.
pub fn error_to_goal(g_co: &Pose) -> (f64, f64) {
    let e = goal().inverse_compose(g_co);
    (e.p.norm(), e.rotation_angle())
}

/// The paper's camera as C gives it.
pub fn c_camera() -> PvfcCamera {
    let mut points = [[0.0; 3]; PVFC_MAX_POINTS];
    points[..POINTS.len()].copy_from_slice(&POINTS);
    PvfcCamera {
        point_count: POINTS.len(),
        points,
        lx: 1000.0,
        ly: 1000.0,
        fov: PvfcFov {
            x_min: FOV[0],
            x_max: FOV[1],
            y_min: FOV[2],
            y_max: FOV[3],
        },
    }
}

/// A pose as C gives it.
pub fn c_pose(g: &Pose) -> PvfcPose {
    PvfcPose {
        rotation: std::array::from_fn(|i| std::array::from_fn(|j| g.r[(i, j)])),
        position: [g.p[0], g.p[1], g.p[2]],
    }
}
