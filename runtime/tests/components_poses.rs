//! Poses and cameras the loop and the planner are given are checked where they are given,
//! and named there: a planner goal or start that is not a pose, a constant reference or an
//! observer estimate that is not one, and a planner built on another camera than the
//! loop's. Before, a NaN goal passed the planner's field-of-view check (a NaN image counted
//! as in view) and the planner then blamed the start; a NaN constant reference surfaced at
//! the first period as the solver's state `p_ec[0]`; a 3-point planner ran in a 4-point
//! loop (found by the Rust-user review). A new estimate handed to the loop later is checked
//! the same way.

mod paper;

use pvfc::camera::CameraModel;
use pvfc::controller::{ControllerError, PassivityController, Reference, VisualFeedbackLoop};
use pvfc::nalgebra::Matrix3;
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Planner, PlannerConfig, PlannerError};
use pvfc::se3::{Pose, PoseError};

use paper::{camera, g_cd_f, g_co0, weights};

const DT: f64 = 0.002;

fn nan_pose() -> Pose {
    let mut g = g_cd_f();
    g.p[1] = f64::NAN;
    g
}

/// `g_cd_f` with its rotation scaled by 1.001: finite, but no rotation.
fn scaled_pose() -> Pose {
    let g = g_cd_f();
    Pose::new(g.r * 1.001, g.p)
}

fn planner(start: Pose, goal: Pose) -> Result<Planner, PlannerError> {
    Planner::new(camera(), start, goal, PlannerConfig::paper_simulation())
}

fn build(
    camera: CameraModel,
    estimate: Pose,
    reference: Reference,
) -> Result<VisualFeedbackLoop<PassivityController>, ControllerError> {
    let law = PassivityController::from_weights(&weights()).unwrap();
    VisualFeedbackLoop::new(
        camera,
        VisualMotionObserver::new(estimate),
        reference,
        law,
        DT,
    )
}

#[test]
fn a_planner_goal_or_start_that_is_no_pose_is_named() {
    let e = planner(g_co0(), nan_pose()).unwrap_err();
    assert!(
        matches!(
            e,
            PlannerError::InvalidPose {
                which: "final",
                error: PoseError::NotFinite
            }
        ),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "planner: the final pose has an entry that is not finite"
    );
    let e = planner(nan_pose(), g_cd_f()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "planner: the start pose has an entry that is not finite"
    );
    let e = planner(g_co0(), scaled_pose()).unwrap_err();
    assert!(
        matches!(e, PlannerError::InvalidPose { which: "final", error: PoseError::NotARotation { defect } } if defect > 1e-3),
        "{e:?}"
    );
    assert!(
        e.to_string().starts_with(
            "planner: the final pose has a rotation part that is not a rotation matrix"
        ),
        "{e}"
    );
    // Good poses still plan.
    planner(g_co0(), g_cd_f()).unwrap();
}

#[test]
fn a_point_in_the_cameras_plane_is_told_as_such() {
    // The goal moved so that the first point lies in the camera's plane (depth 0): its
    // image is not a finite position.
    let camera = camera();
    let point = camera.points()[0];
    let mut goal = g_cd_f();
    // g_co maps object points into the camera frame: p_c = R x + p; zero its depth.
    let depth = (goal.r * pvfc::nalgebra::Vector3::from(point))[2] + goal.p[2];
    goal.p[2] -= depth;
    let e = planner(g_co0(), goal).unwrap_err();
    assert!(
        matches!(e, PlannerError::OutsideFov { which: "final", .. }),
        "{e:?}"
    );
    let m = e.to_string();
    assert!(!m.contains("inf px") && !m.contains("NaN px"), "{m}");
}

#[test]
fn the_loop_refuses_an_estimate_or_constant_reference_that_is_no_pose() {
    let e = build(camera(), g_co0(), Reference::Constant(nan_pose())).unwrap_err();
    assert_eq!(
        e.to_string(),
        "control loop: the constant reference g_cd has an entry that is not finite"
    );
    let e = build(camera(), g_co0(), Reference::Constant(scaled_pose())).unwrap_err();
    assert!(
        matches!(
            e,
            ControllerError::InvalidPose {
                error: PoseError::NotARotation { .. },
                ..
            }
        ),
        "{e:?}"
    );
    let mut reflected = g_co0();
    reflected.r = Matrix3::from_diagonal(&pvfc::nalgebra::Vector3::new(1.0, 1.0, -1.0));
    let e = build(camera(), reflected, Reference::Constant(g_cd_f())).unwrap_err();
    assert!(
        e.to_string().starts_with(
            "control loop: the observer's estimate g_bar has a rotation part that is not a \
             rotation matrix (|R^T R - I| + |det R - 1| = 2,"
        ),
        "{e}"
    );
    build(camera(), g_co0(), Reference::Constant(g_cd_f())).unwrap();
}

#[test]
fn the_loop_refuses_a_planner_built_on_another_camera() {
    let three = CameraModel::new(&camera().points()[..3], 1000.0, 1000.0, *camera().fov()).unwrap();
    let other = Planner::new(three, g_co0(), g_cd_f(), PlannerConfig::paper_simulation()).unwrap();
    let e = build(camera(), g_co0(), Reference::Planned(Box::new(other))).unwrap_err();
    assert!(matches!(e, ControllerError::PlannerCamera), "{e:?}");
    assert_eq!(
        e.to_string(),
        "control loop: the planner's camera model is not the loop's (points, intrinsics or \
         field of view differ): build the planner with the loop's camera"
    );
    let mut wide = *camera().fov();
    wide.x_max += 1.0;
    let fov = CameraModel::new(camera().points(), 1000.0, 1000.0, wide).unwrap();
    let other = Planner::new(fov, g_co0(), g_cd_f(), PlannerConfig::paper_simulation()).unwrap();
    assert!(build(camera(), g_co0(), Reference::Planned(Box::new(other))).is_err());
    let same = planner(g_co0(), g_cd_f()).unwrap();
    build(camera(), g_co0(), Reference::Planned(Box::new(same))).unwrap();
}

#[test]
fn a_new_estimate_is_checked_and_waits_for_the_commit() {
    let mut lp = build(camera(), g_co0(), Reference::Constant(g_cd_f())).unwrap();
    let e = lp.set_estimate(nan_pose()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "control loop: the observer's estimate g_bar has an entry that is not finite"
    );
    assert_eq!(*lp.observer().estimate(), g_co0(), "kept");
    let f = camera().project(&g_co0());
    let out = lp.command(0.0, &f).unwrap();
    let e = lp.set_estimate(g_cd_f()).unwrap_err();
    assert!(
        matches!(
            e,
            ControllerError::OutOfOrder {
                called: "set_estimate",
                expected: "commit"
            }
        ),
        "{e:?}"
    );
    assert_eq!(*lp.observer().estimate(), g_co0(), "kept");
    lp.commit(&out.v_wc).unwrap();
    // Set at the goal, the estimate is the goal, and the next period starts from it: a
    // camera measured at the goal then needs no motion.
    lp.set_estimate(g_cd_f()).unwrap();
    assert_eq!(*lp.observer().estimate(), g_cd_f());
    let at_goal = lp.command(DT, &camera().project(&g_cd_f())).unwrap();
    assert!(at_goal.v_wc.norm() < 1e-12, "{}", at_goal.v_wc);
}

/// `g` seen from the other side of the image plane: the target's depths negated.
fn mirrored(g: &Pose) -> Pose {
    let flip = Matrix3::from_diagonal(&pvfc::nalgebra::Vector3::new(-1.0, 1.0, -1.0));
    Pose::new(flip * g.r, flip * g.p)
}

#[test]
fn every_pose_of_a_loop_shows_the_target_on_one_side_of_the_image_plane() {
    // The paper's target is at negative depth; its goal mirrored to positive depth would
    // be approached through the target's plane (found by the C-user review).
    assert!(camera().depths(&g_co0()).all(|d| d < 0.0));
    let e = build(camera(), g_co0(), Reference::Constant(mirrored(&g_cd_f()))).unwrap_err();
    assert!(
        e.to_string().starts_with(
            "control loop: the constant reference g_cd puts point 0 at depth 1.35, on the \
             other side of the image plane than the observer's estimate (depth sign -)"
        ),
        "{e}"
    );
    let plan = Planner::new(
        camera(),
        mirrored(&g_co0()),
        mirrored(&g_cd_f()),
        PlannerConfig::paper_simulation(),
    )
    .unwrap();
    let e = build(camera(), g_co0(), Reference::Planned(Box::new(plan))).unwrap_err();
    assert!(matches!(
        e,
        ControllerError::Depth {
            which: "the planner's final pose",
            ..
        }
    ));
    // Mirrored as a whole, the run is one a camera can see.
    let mut lp = build(
        camera(),
        mirrored(&g_co0()),
        Reference::Constant(mirrored(&g_cd_f())),
    )
    .unwrap();
    assert_eq!(lp.depth_sign(), 1.0);
    // A new estimate keeps the side, and a point at depth zero has no image.
    let e = lp.set_estimate(g_co0()).unwrap_err();
    assert!(
        e.to_string()
            .contains("than the loop's initial estimate and goal (depth sign +)"),
        "{e}"
    );
    let mut flat = g_co0();
    flat.p[2] = 0.0;
    let e = lp.set_estimate(flat).unwrap_err();
    assert_eq!(
        e.to_string(),
        "control loop: the observer's estimate g_bar puts point 0 at depth 0: it has no image"
    );
    assert_eq!(*lp.observer().estimate(), mirrored(&g_co0()), "kept");
    lp.set_estimate(mirrored(&g_cd_f())).unwrap();
}
