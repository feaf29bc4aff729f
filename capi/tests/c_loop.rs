//! The visual feedback loop through C (`pvfc_loop_*`), called from Rust exactly as C calls
//! it: on the paper's simulation it commands the same camera velocities as the Rust
//! library's loop to the bit, with the planner and with the constant target; it takes the
//! camera to the goal, with every feature in view when it plans; every refused call names what it refuses
//! and leaves the loop (or the controller it was to take over) as it was.
#![allow(unsafe_code)]

use std::ffi::c_void;
use std::mem::MaybeUninit;
use std::ptr;

use pvfc::camera::Features;
use pvfc::controller::VisualFeedbackLoop;
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::planner::{Gains, PlannerConfig};
use pvfc::se3::{Pose, PoseDistance, Twist};
use pvfc_capi::visual_loop::*;
use pvfc_capi::*;

mod common;
mod paper_loop;
use common::{message, settings};
use paper_loop::{
    DT, POINTS, advance, c_camera, c_pose, error_to_goal, goal, rust_camera, rust_loop,
    rust_loop_with, start,
};

fn rust_pose(g: &PvfcPose) -> Pose {
    Pose::new(
        Matrix3::from_fn(|i, j| g.rotation[i][j]),
        Vector3::from(g.position),
    )
}

fn planner_settings() -> PvfcPlannerSettings {
    let mut s = MaybeUninit::uninit();
    // SAFETY: valid for writes.
    assert_eq!(
        unsafe { pvfc_planner_settings_default(s.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    // SAFETY: written above.
    unsafe { s.assume_init() }
}

fn new_controller() -> *mut PvfcController {
    let weights = pvfc_tests::paper_weights("paper-simulation");
    let mut ctrl = ptr::null_mut();
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { pvfc_controller_new(&settings(), &weights, &mut ctrl) },
        PvfcStatus::Ok
    );
    ctrl
}

/// A C loop, freed at the end of the test.
struct Loop(*mut PvfcLoop);

impl Loop {
    fn new(planned: bool) -> Self {
        Self::with(planned.then(planner_settings))
    }

    /// A loop with these planner settings, or the constant target for `None`.
    fn with(planner: Option<PvfcPlannerSettings>) -> Self {
        let mut lp = ptr::null_mut();
        // SAFETY: valid pointers; the loop takes over the controller.
        let code = unsafe {
            pvfc_loop_new(
                &c_camera(),
                &c_pose(&start()),
                &c_pose(&goal()),
                planner.as_ref().map_or(ptr::null(), |p| p),
                new_controller(),
                &mut lp,
            )
        };
        assert_eq!(code, PvfcStatus::Ok, "{}", message());
        Self(lp)
    }

    /// One command at `t` with the image `f`: the status and the output.
    fn command(&self, t: f64, f: &[f64]) -> (PvfcStatus, PvfcLoopOutput) {
        let mut out = MaybeUninit::<PvfcLoopOutput>::uninit();
        // SAFETY: a live loop, `f.len()` values and an output to write.
        let code = unsafe { pvfc_loop_command(self.0, t, f.as_ptr(), f.len(), out.as_mut_ptr()) };
        // SAFETY: written on success and zero-filled on failure.
        (code, unsafe { out.assume_init() })
    }

    fn commit(&self, v: &[f64; 6]) -> PvfcStatus {
        // SAFETY: a live loop and 6 values.
        unsafe { pvfc_loop_commit(self.0, v.as_ptr()) }
    }

    fn step(&self, t: f64, f: &[f64]) -> PvfcLoopOutput {
        let mut out = MaybeUninit::<PvfcLoopOutput>::uninit();
        // SAFETY: as in `command`.
        let code = unsafe { pvfc_loop_step(self.0, t, f.as_ptr(), f.len(), out.as_mut_ptr()) };
        assert_eq!(code, PvfcStatus::Ok, "t = {t}: {}", message());
        // SAFETY: written on success.
        unsafe { out.assume_init() }
    }
}

impl Drop for Loop {
    fn drop(&mut self) {
        // SAFETY: made by `pvfc_loop_new`, freed once.
        unsafe { pvfc_loop_free(self.0) };
    }
}

/// The image of `g_co` through the C camera.
fn c_image(g_co: &Pose) -> Vec<f64> {
    let mut f = vec![f64::NAN; 2 * POINTS.len()];
    // SAFETY: valid pointers, `f.len()` values to write.
    let code = unsafe { pvfc_camera_project(&c_camera(), &c_pose(g_co), f.as_mut_ptr(), f.len()) };
    assert_eq!(code, PvfcStatus::Ok, "{}", message());
    f
}

#[test]
fn the_c_loop_commands_the_rust_loops_velocities_to_the_bit() {
    for planned in [true, false] {
        let c = Loop::new(planned);
        let mut rust = rust_loop(planned);
        let camera = rust_camera();
        let (mut g_c, mut g_rust) = (start(), start());
        for k in 0..150 {
            let t = k as f64 * DT;
            let out = c.step(t, &c_image(&g_c));
            let f = camera.project(&g_rust);
            let expected = rust.step(t, &f).unwrap();
            let v_rust: [f64; 6] = expected.v_wc.into();
            assert_eq!(out.v_wc, v_rust, "planned {planned}, period {k}");
            assert_eq!(out.state, expected.estimate.state, "period {k}");
            assert_eq!(rust_pose(&out.g_cd), expected.g_cd, "period {k}");
            assert_eq!(
                out.status.optimality,
                rust.law().status().optimality,
                "period {k}"
            );
            assert_eq!(out.plan == PvfcPlanStatus::None, !planned);
            g_c = advance(&g_c, &Twist::from(out.v_wc));
            g_rust = advance(&g_rust, &expected.v_wc);
        }
        assert_eq!(g_c, g_rust);
        // The poses the loop reports are the Rust loop's.
        let mut pose = MaybeUninit::uninit();
        // SAFETY: a live loop and a pose to write.
        assert_eq!(
            unsafe { pvfc_loop_estimate(c.0, pose.as_mut_ptr()) },
            PvfcStatus::Ok
        );
        // SAFETY: written above.
        assert_eq!(
            rust_pose(&unsafe { pose.assume_init() }),
            *rust.observer().estimate()
        );
        // SAFETY: as above.
        assert_eq!(
            unsafe { pvfc_loop_reference(c.0, pose.as_mut_ptr()) },
            PvfcStatus::Ok
        );
        // SAFETY: written above.
        assert_eq!(
            rust_pose(&unsafe { pose.assume_init() }),
            *rust.reference().pose()
        );
    }
}

#[test]
fn the_c_loop_takes_the_camera_to_the_goal_and_its_plan_keeps_every_feature_in_view() {
    // The paper's simulation through C alone: images from pvfc_camera_project, velocities
    // from pvfc_loop_command, executed and committed.
    for planned in [true, false] {
        let c = Loop::new(planned);
        let camera = rust_camera();
        let mut g_co = start();
        let (p0, theta0) = error_to_goal(&g_co);
        let mut min_margin = f64::INFINITY;
        let mut last = None;
        for k in 0..750 {
            let t = k as f64 * DT;
            let f = c_image(&g_co);
            min_margin = min_margin.min(
                camera
                    .fov()
                    .margin(&Features::<16>::from_slice(&f).unwrap()),
            );
            let (code, out) = c.command(t, &f);
            assert_eq!(code, PvfcStatus::Ok, "{}", message());
            g_co = advance(&g_co, &Twist::from(out.v_wc));
            assert_eq!(c.commit(&out.v_wc), PvfcStatus::Ok);
            last = Some(out);
        }
        let (p, theta) = error_to_goal(&g_co);
        // From 52 cm and a quarter turn to within 1 % of both in the paper's 1.5 s.
        assert!(p0 > 0.5 && theta0 > 1.5, "{p0} {theta0}");
        assert!(p < 0.01 * p0, "planned {planned}: {p} m from the goal");
        assert!(theta < 0.01 * theta0, "planned {planned}: {theta} rad");
        // The paper's point: the plan keeps every feature in view, the constant target
        // (ref. [13]) does not on this start.
        assert_eq!(
            min_margin > 0.0,
            planned,
            "planned {planned}: margin {min_margin} px"
        );
        if planned {
            let out = last.unwrap();
            // Within a millimetre of the goal the plan is still descending (phi ~ 3e-9,
            // above converged_phi = 1e-12), not stalled.
            assert_eq!(out.plan, PvfcPlanStatus::Moving, "{out:?}");
            assert!(out.plan_phi < 1e-8, "{out:?}");
            assert!(out.plan_fov_margin > 0.0);
        }
    }
}

/// `pvfc_loop_new` with one argument replaced: the status and the message.
fn refused_new(
    camera: &PvfcCamera,
    g_bar0: &PvfcPose,
    g_cd_final: &PvfcPose,
    planner: Option<&PvfcPlannerSettings>,
) -> (PvfcStatus, String) {
    let ctrl = new_controller();
    let mut lp = ptr::dangling_mut();
    // SAFETY: valid pointers.
    let code = unsafe {
        pvfc_loop_new(
            camera,
            g_bar0,
            g_cd_final,
            planner.map_or(ptr::null(), |p| p),
            ctrl,
            &mut lp,
        )
    };
    let text = message();
    assert!(lp.is_null(), "{text}");
    // The controller is still the caller's, and whole: it updates, and it is freed here.
    let x = pvfc::se3::pack_state(&Pose::identity(), &Pose::identity());
    let mut u = [f64::NAN; 12];
    // SAFETY: a live controller the loop did not take.
    unsafe {
        assert_eq!(
            pvfc_controller_update(ctrl, 0.0, x.as_ptr(), u.as_mut_ptr(), ptr::null_mut()),
            PvfcStatus::Ok
        );
        pvfc_controller_free(ctrl);
    }
    assert_eq!(u, [0.0; 12], "the controller at the equilibrium rests");
    (code, text)
}

#[test]
fn a_refused_loop_names_its_argument_and_leaves_the_controller_to_the_caller() {
    let (camera, g_bar0, g_cd) = (c_camera(), c_pose(&start()), c_pose(&goal()));
    let planner = planner_settings();
    let with_camera = |edit: &dyn Fn(&mut PvfcCamera)| {
        let mut c = camera;
        edit(&mut c);
        refused_new(&c, &g_bar0, &g_cd, None)
    };
    let cases: Vec<((PvfcStatus, String), PvfcStatus, &str)> = vec![
        (
            with_camera(&|c| c.point_count = 2),
            PvfcStatus::InvalidCamera,
            "pvfc_loop_new: camera: 2 points given; 3 to 16 are supported",
        ),
        (
            with_camera(&|c| c.point_count = 17),
            PvfcStatus::InvalidCamera,
            "pvfc_loop_new: camera: 17 points given; 3 to 16 are supported",
        ),
        (
            // Named once ("camera: camera: object point 1 ..." before).
            with_camera(&|c| c.points[1][2] = f64::NAN),
            PvfcStatus::InvalidCamera,
            "pvfc_loop_new: camera: object point 1 has coordinate z = NaN (not finite)",
        ),
        (
            with_camera(&|c| c.lx = 0.0),
            PvfcStatus::InvalidCamera,
            "pvfc_loop_new: camera: intrinsic `lx` = 0: must be finite and > 0",
        ),
        (
            with_camera(&|c| c.fov.x_max = -300.0),
            PvfcStatus::InvalidCamera,
            "pvfc_loop_new: camera: field of view along x has minimum -240 and maximum -300: \
             both must be finite with minimum < maximum",
        ),
        (
            with_camera(&|c| {
                c.point_count = 3;
                c.points[2] = [0.0, 0.05, 0.0];
            }),
            PvfcStatus::InvalidCamera,
            "pvfc_loop_new: camera: the object points are collinear or coincide",
        ),
        (
            refused_new(
                &camera,
                &PvfcPose {
                    rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.1]],
                    ..g_bar0
                },
                &g_cd,
                None,
            ),
            PvfcStatus::InvalidPose,
            "pvfc_loop_new: argument `g_bar0` has a rotation part that is not a rotation matrix",
        ),
        (
            refused_new(
                &camera,
                &g_bar0,
                &PvfcPose {
                    position: [0.0, f64::NAN, -1.0],
                    ..g_cd
                },
                None,
            ),
            PvfcStatus::InvalidPose,
            "pvfc_loop_new: argument `g_cd_final` has an entry that is not finite",
        ),
        (
            refused_new(
                &camera,
                &g_bar0,
                &PvfcPose {
                    position: [2.0, 0.0, -1.35],
                    ..g_cd
                },
                Some(&planner),
            ),
            PvfcStatus::InvalidPose,
            // The lifted point (0.05, -0.05, 0.05), turned a quarter about z and moved by
            // (2, 0, -1.35), is at (2.05, 0.05, -1.3): f_x = 1000 * 2.05 / -1.3 = -1576.923
            // px, 1336.923 px beyond the view's -240.
            "pvfc_loop_new: planner: the `g_cd_final` pose has a feature 1336.923 px outside \
             the field of view",
        ),
        (
            refused_new(
                &camera,
                &PvfcPose {
                    position: [-2.0, 0.0, -1.35],
                    ..g_bar0
                },
                &g_cd,
                Some(&planner),
            ),
            PvfcStatus::InvalidPose,
            "pvfc_loop_new: planner: the `g_bar0` pose has a feature",
        ),
        (
            refused_new(
                &camera,
                &g_bar0,
                &g_cd,
                Some(&PvfcPlannerSettings {
                    k_cd: -1.0,
                    ..planner
                }),
            ),
            PvfcStatus::InvalidPlannerSettings,
            "pvfc_loop_new: invalid planner setting `k_cd` = -1: must be finite and > 0",
        ),
        (
            refused_new(
                &camera,
                &g_bar0,
                &g_cd,
                Some(&PvfcPlannerSettings {
                    max_linear_speed: f64::NAN,
                    ..planner
                }),
            ),
            PvfcStatus::InvalidPlannerSettings,
            "pvfc_loop_new: invalid planner setting `max_linear_speed` = NaN: must be finite \
             and > 0",
        ),
    ];
    for ((code, text), expected, start) in cases {
        assert_eq!(code, expected, "{text}");
        assert!(text.contains(start), "{text:?} lacks {start:?}");
    }
    // A mode that is no variant is refused by name, read as an integer.
    let mut bad_mode = MaybeUninit::<PvfcPlannerSettings>::uninit();
    // SAFETY: a whole struct written, then its mode field overwritten with a u32.
    unsafe {
        bad_mode.as_mut_ptr().write(planner);
        (&raw mut (*bad_mode.as_mut_ptr()).mode)
            .cast::<u32>()
            .write(7);
    }
    let ctrl = new_controller();
    let mut lp = ptr::null_mut();
    // SAFETY: valid pointers; `bad_mode` is read field by field.
    let code = unsafe { pvfc_loop_new(&camera, &g_bar0, &g_cd, bad_mode.as_ptr(), ctrl, &mut lp) };
    // The planner settings' code, as every other field of the struct (the header's
    // `PVFC_STATUS_INVALID_PLANNER_SETTINGS`: 'or its `mode` holds no value of its enum'),
    // not the solver settings' INVALID_SETTINGS.
    assert_eq!(code, PvfcStatus::InvalidPlannerSettings, "{}", message());
    assert_eq!(
        message(),
        "pvfc_loop_new: invalid planner setting `mode` = 7: must be one of \
         PVFC_PLANNER_MODE_IMAGE (0), PVFC_PLANNER_MODE_HYBRID (1)"
    );
    // SAFETY: still the caller's.
    unsafe { pvfc_controller_free(ctrl) };
    // NULL arguments.
    for (i, name) in ["camera", "g_bar0", "g_cd_final", "ctrl", "out"]
        .iter()
        .enumerate()
    {
        let ctrl = if i == 3 {
            ptr::null_mut()
        } else {
            new_controller()
        };
        let mut lp = ptr::null_mut();
        // SAFETY: valid or NULL pointers.
        let code = unsafe {
            pvfc_loop_new(
                if i == 0 { ptr::null() } else { &camera },
                if i == 1 { ptr::null() } else { &g_bar0 },
                if i == 2 { ptr::null() } else { &g_cd },
                ptr::null(),
                ctrl,
                if i == 4 { ptr::null_mut() } else { &mut lp },
            )
        };
        assert_eq!(code, PvfcStatus::NullPointer);
        assert_eq!(
            message(),
            format!("pvfc_loop_new: argument `{name}` is NULL")
        );
        // SAFETY: the controller is still the caller's (NULL is ignored).
        unsafe { pvfc_controller_free(ctrl) };
    }
}

/// A call on the loop, with its code and what it wrote.
type Call<'a> = dyn Fn() -> (PvfcStatus, PvfcLoopOutput) + 'a;

#[test]
fn refused_periods_leave_the_loop_as_a_twin_that_never_saw_them() {
    let (lp, twin) = (Loop::new(true), Loop::new(true));
    let f0 = c_image(&start());
    let out = lp.step(0.0, &f0);
    assert_eq!(twin.step(0.0, &f0).v_wc, out.v_wc);
    let g1 = advance(&start(), &Twist::from(out.v_wc));
    let f1 = c_image(&g1);
    let mut nan = f1.clone();
    nan[3] = f64::NAN;
    let refusals: [(&Call, PvfcStatus, &str); 5] = [
        (
            &|| lp.command(DT, &f1[..6]),
            PvfcStatus::InvalidArgument,
            "pvfc_loop_command: argument `n` = 6: must be 8, two feature values per point of \
             the camera",
        ),
        (
            &|| lp.command(DT, &nan),
            PvfcStatus::InvalidArgument,
            "pvfc_loop_command: ",
        ),
        (
            &|| lp.command(-DT, &f1),
            PvfcStatus::TimeWentBackwards,
            "pvfc_loop_command: ",
        ),
        (
            &|| lp.command(f64::NAN, &f1),
            PvfcStatus::InvalidTime,
            "pvfc_loop_command: ",
        ),
        (
            &|| (lp.commit(&out.v_wc), out),
            PvfcStatus::OutOfOrder,
            "pvfc_loop_commit: ",
        ),
    ];
    for (call, expected, text) in refusals {
        let (code, written) = call();
        assert_eq!(code, expected, "{}", message());
        assert!(message().starts_with(text), "{}", message());
        if expected != PvfcStatus::OutOfOrder {
            assert_eq!(written.v_wc, [0.0; 6], "a refused command writes a stop");
        }
    }
    // A command awaiting its commit refuses a second command and a NaN velocity.
    let (code, pending) = lp.command(DT, &f1);
    assert_eq!(code, PvfcStatus::Ok);
    assert_eq!(lp.command(DT, &f1).0, PvfcStatus::OutOfOrder);
    assert_eq!(
        message(),
        "pvfc_loop_command: control loop: command() called where commit() was due (command and commit alternate)"
    );
    let mut v = pending.v_wc;
    v[4] = f64::INFINITY;
    assert_eq!(lp.commit(&v), PvfcStatus::InvalidArgument, "{}", message());
    assert_eq!(lp.commit(&pending.v_wc), PvfcStatus::Ok);
    // The twin, which saw none of it, commands the same from here on.
    assert_eq!(twin.step(DT, &f1).v_wc, pending.v_wc);
    let g2 = advance(&g1, &Twist::from(pending.v_wc));
    assert_eq!(
        lp.step(2.0 * DT, &c_image(&g2)),
        twin.step(2.0 * DT, &c_image(&g2))
    );
}

extern "C" fn always_stop(_data: *mut c_void) -> std::ffi::c_int {
    1
}

#[test]
fn the_loops_controller_is_reachable_and_its_stop_ends_the_first_command() {
    let lp = Loop::new(true);
    // SAFETY: a live loop.
    let ctrl = unsafe { pvfc_loop_controller(lp.0) };
    assert!(!ctrl.is_null());
    // SAFETY: the loop's controller, used between loop calls.
    unsafe { pvfc_controller_set_stop(ctrl, Some(always_stop), ptr::null_mut()) };
    let f0 = c_image(&start());
    let (code, out) = lp.command(0.0, &f0);
    assert_eq!(code, PvfcStatus::Stopped, "{}", message());
    assert_eq!(out.v_wc, [0.0; 6]);
    // SAFETY: as above.
    unsafe { pvfc_controller_set_stop(ctrl, None, ptr::null_mut()) };
    let out = lp.step(0.0, &f0);
    // The status the output carries is the controller's own.
    let mut status = PvfcSolverStatus::default();
    // SAFETY: as above.
    assert_eq!(
        unsafe { pvfc_controller_status(ctrl, &mut status) },
        PvfcStatus::Ok
    );
    assert_eq!(out.status, status);
    let mut u = [f64::NAN; 12];
    // SAFETY: as above.
    unsafe { pvfc_controller_input(ctrl, u.as_mut_ptr()) };
    assert_eq!(u, out.u);
    // SAFETY: NULL is answered with NULL.
    assert!(unsafe { pvfc_loop_controller(ptr::null_mut()) }.is_null());
}

#[test]
fn the_camera_projects_as_the_rust_camera_and_refuses_what_has_no_image() {
    let g = goal();
    let f = c_image(&g);
    assert_eq!(f, rust_camera().project(&g).to_vec());
    let mut out = [7.0; 8];
    let flat = Pose::from_rotation_vector(Vector3::new(0.0, 0.0, 0.0), Vector3::zeros());
    // SAFETY: valid pointers.
    let code =
        unsafe { pvfc_camera_project(&c_camera(), &c_pose(&flat), out.as_mut_ptr(), out.len()) };
    assert_eq!(code, PvfcStatus::InvalidPose);
    assert_eq!(
        message(),
        "pvfc_camera_project: argument `g_co` puts point 0 at depth 0: it has no image"
    );
    assert_eq!(out, [7.0; 8], "nothing written");
    // SAFETY: as above.
    let code = unsafe { pvfc_camera_project(&c_camera(), &c_pose(&g), out.as_mut_ptr(), 9) };
    assert_eq!(code, PvfcStatus::InvalidArgument);
    assert_eq!(out, [7.0; 8], "nothing written");
}

#[test]
fn per_feature_planner_gains_are_the_rust_planners() {
    // Twice the gain on the x coordinates: another plan than the uniform gain's, the same
    // as the Rust planner's with the same gains.
    let gains: Vec<f64> = (0..8).map(|j| if j % 2 == 0 { 0.2 } else { 0.1 }).collect();
    let mut settings = planner_settings();
    settings.ks_count = gains.len();
    settings.ks_per_feature[..gains.len()].copy_from_slice(&gains);
    let (c, uniform) = (Loop::with(Some(settings)), Loop::new(true));
    let config = PlannerConfig {
        gains: Gains::PerFeature(Features::from_slice(&gains).unwrap()),
        ..PlannerConfig::default()
    };
    let mut rust = rust_loop_with(Some(config));
    let f = c_image(&start());
    let mut differs = false;
    for k in 0..20 {
        let t = k as f64 * DT;
        let out = c.step(t, &f);
        let expected = rust.step(t, &Features::from_slice(&f).unwrap()).unwrap();
        assert_eq!(out.v_wc, <[f64; 6]>::from(expected.v_wc), "period {k}");
        differs |= uniform.step(t, &f).v_wc != out.v_wc;
    }
    assert!(differs, "the per-feature gains were not read");
    // A count that is not two per point, and a gain out of range, are refused by name.
    let mut lp = ptr::null_mut();
    for (count, value, expected) in [
        (
            6,
            0.1,
            "pvfc_loop_new: invalid planner setting `ks_count` = 6: must be 0 (`ks` for every \
             coordinate) or 8 (two gains per point of the camera)",
        ),
        (
            8,
            -1.0,
            "pvfc_loop_new: invalid planner setting `ks_per_feature[3]` = -1: must be finite \
             and > 0",
        ),
    ] {
        let mut bad = settings;
        bad.ks_count = count;
        bad.ks_per_feature[3] = value;
        let ctrl = new_controller();
        // SAFETY: valid pointers; the controller stays the caller's on failure.
        let code = unsafe {
            pvfc_loop_new(
                &c_camera(),
                &c_pose(&start()),
                &c_pose(&goal()),
                &bad,
                ctrl,
                &mut lp,
            )
        };
        assert_eq!(code, PvfcStatus::InvalidPlannerSettings, "{}", message());
        assert!(message().starts_with(expected), "{}", message());
        // SAFETY: still the caller's.
        unsafe { pvfc_controller_free(ctrl) };
    }
}

/// The target must lie on one side of the image plane at every pose of a loop: a goal
/// written at `z = +1.35` m for a target seen at `z = -1.35` m (the paper's convention
/// against the usual one) was accepted before, and the constant target's loop then drove
/// the camera towards the target's plane, through which it would have reached the goal. An
/// estimate with a point at depth zero was accepted too, and every command refused.
#[test]
fn a_pose_that_puts_the_target_behind_the_camera_is_refused() {
    let (camera, g_bar0, g_cd) = (c_camera(), c_pose(&start()), c_pose(&goal()));
    let planner = planner_settings();
    let at_z = |g: &PvfcPose, z: f64| PvfcPose {
        position: [g.position[0], g.position[1], z],
        ..*g
    };
    // The paper's points (POINTS): a square at z = 0 with point 3 lifted 5 cm, so at a
    // camera z of -0.025 points 0 to 2 are at depth -0.025 and point 3 at +0.025 (exactly).
    let straddling = at_z(&g_bar0, -0.025);
    for planned in [None, Some(&planner)] {
        let cases = [
            (
                refused_new(&camera, &g_bar0, &at_z(&g_cd, 1.35), planned),
                "pvfc_loop_new: argument `g_cd_final` puts point 0 at depth 1.35, on the other \
                 side of the image plane than `g_bar0` puts the target (depth sign -): a camera \
                 cannot see the whole target at both",
            ),
            (
                refused_new(&camera, &at_z(&g_bar0, 1.35), &g_cd, planned),
                "pvfc_loop_new: argument `g_cd_final` puts point 0 at depth -1.35, on the other \
                 side of the image plane than `g_bar0` puts the target (depth sign +)",
            ),
            (
                refused_new(&camera, &straddling, &g_cd, planned),
                "pvfc_loop_new: argument `g_bar0` puts point 3 at depth 0.025, on the other side \
                 of the image plane than its point 0 (depth sign -)",
            ),
            (
                refused_new(&camera, &at_z(&g_bar0, 0.0), &g_cd, planned),
                "pvfc_loop_new: argument `g_bar0` puts point 0 at depth 0: it has no image",
            ),
        ];
        for ((code, text), expected) in cases {
            assert_eq!(code, PvfcStatus::InvalidPose, "{text}");
            assert!(
                text.starts_with(expected),
                "{text:?} is not {expected:?}..."
            );
        }
    }
    // Either sign is accepted when the whole loop keeps it: the paper's run mirrored to
    // positive depth (points, estimate and goal turned half a turn about x).
    let half_turn_x = [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]];
    let flip = |g: &PvfcPose| PvfcPose {
        rotation: std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..3).map(|k| half_turn_x[i][k] * g.rotation[k][j]).sum())
        }),
        position: std::array::from_fn(|i| half_turn_x[i][i] * g.position[i]),
    };
    let (mirrored0, mirrored_goal) = (flip(&g_bar0), flip(&g_cd));
    assert!(mirrored0.position[2] > 0.0 && mirrored_goal.position[2] > 0.0);
    let mut lp = ptr::null_mut();
    // SAFETY: valid pointers; the loop takes over the controller.
    let code = unsafe {
        pvfc_loop_new(
            &camera,
            &mirrored0,
            &mirrored_goal,
            &planner,
            new_controller(),
            &mut lp,
        )
    };
    assert_eq!(code, PvfcStatus::Ok, "{}", message());
    let mirrored = Loop(lp);
    // A new estimate keeps the loop's sign, and the estimate is kept when it is refused.
    let lp = Loop::new(false);
    let mut before = MaybeUninit::<PvfcPose>::uninit();
    // SAFETY: a live loop and a pose to write.
    assert_eq!(
        unsafe { pvfc_loop_estimate(lp.0, before.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    for (g_bar, expected) in [
        (
            at_z(&g_bar0, 1.35),
            "pvfc_loop_set_estimate: argument `g_bar` puts point 0 at depth 1.35, on the other \
             side of the image plane than the loop's `g_bar0` and `g_cd_final` put the target \
             (depth sign -)",
        ),
        (
            straddling,
            "pvfc_loop_set_estimate: argument `g_bar` puts point 3 at depth 0.025, on the other \
             side of the image plane than the loop's",
        ),
        (
            at_z(&g_bar0, 0.0),
            "pvfc_loop_set_estimate: argument `g_bar` puts point 0 at depth 0: it has no image",
        ),
    ] {
        // SAFETY: a live loop and a pose.
        let code = unsafe { pvfc_loop_set_estimate(lp.0, &g_bar) };
        let text = message();
        assert_eq!(code, PvfcStatus::InvalidPose, "{text}");
        assert!(
            text.starts_with(expected),
            "{text:?} is not {expected:?}..."
        );
        let mut after = MaybeUninit::<PvfcPose>::uninit();
        // SAFETY: as above.
        assert_eq!(
            unsafe { pvfc_loop_estimate(lp.0, after.as_mut_ptr()) },
            PvfcStatus::Ok
        );
        // SAFETY: both written.
        let (before, after) = unsafe { (before.assume_init(), after.assume_init()) };
        assert_eq!(after, before);
    }
    // SAFETY: a live loop of positive depth and a pose on its side.
    assert_eq!(
        unsafe { pvfc_loop_set_estimate(mirrored.0, &mirrored_goal) },
        PvfcStatus::Ok,
        "{}",
        message()
    );
}

#[test]
fn a_lost_frame_is_dead_reckoned_as_the_rust_loop_does() {
    let (c, mut rust) = (Loop::new(true), rust_loop(true));
    let camera = rust_camera();
    let mut g = start();
    let mut v = [0.0; 6];
    for k in 0..10 {
        let out = c.step(k as f64 * DT, &c_image(&g));
        rust.step(k as f64 * DT, &camera.project(&g)).unwrap();
        v = out.v_wc;
        g = advance(&g, &Twist::from(v));
    }
    // Two frames lost while the robot keeps its velocity: the estimate is the Rust loop's
    // to the bit, and it follows the camera.
    for _ in 0..2 {
        g = advance(&g, &Twist::from(v));
        // SAFETY: a live loop and 6 values.
        assert_eq!(unsafe { pvfc_loop_skip(c.0, v.as_ptr()) }, PvfcStatus::Ok);
        rust.skip(&Twist::from(v)).unwrap();
    }
    let mut pose = MaybeUninit::uninit();
    // SAFETY: a live loop and a pose to write.
    assert_eq!(
        unsafe { pvfc_loop_estimate(c.0, pose.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    // SAFETY: written above.
    let estimate = rust_pose(&unsafe { pose.assume_init() });
    assert_eq!(estimate, *rust.observer().estimate());
    assert!((estimate.p - g.p).norm() < 1e-12, "{} {}", estimate.p, g.p);
    // The next period commands the Rust loop's velocity.
    let out = c.step(10.0 * DT, &c_image(&g));
    let expected = rust.step(10.0 * DT, &camera.project(&g)).unwrap();
    assert_eq!(out.v_wc, <[f64; 6]>::from(expected.v_wc));
    // Out of turn, of no velocity and of NULL, refused by name.
    let (code, _) = c.command(11.0 * DT, &c_image(&g));
    assert_eq!(code, PvfcStatus::Ok);
    // SAFETY: as above.
    assert_eq!(
        unsafe { pvfc_loop_skip(c.0, v.as_ptr()) },
        PvfcStatus::OutOfOrder
    );
    assert_eq!(
        message(),
        "pvfc_loop_skip: control loop: skip() called where commit() was due (command and \
         commit alternate)"
    );
    // SAFETY: NULL pointers are refused.
    assert_eq!(
        unsafe { pvfc_loop_skip(c.0, ptr::null()) },
        PvfcStatus::NullPointer
    );
    assert_eq!(message(), "pvfc_loop_skip: argument `v_wc` is NULL");
}

/// The loop's goal, by `pvfc_loop_goal`.
fn goal_of(c: &Loop) -> Pose {
    let mut pose = MaybeUninit::uninit();
    // SAFETY: a live loop and a pose to write.
    assert_eq!(
        unsafe { pvfc_loop_goal(c.0, pose.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    // SAFETY: written above.
    rust_pose(&unsafe { pose.assume_init() })
}

/// The loop's distance to its goal, by `pvfc_loop_goal_distance`, as the library's type.
fn goal_distance_of(c: &Loop) -> PoseDistance {
    let mut d = MaybeUninit::<PvfcPoseDistance>::uninit();
    // SAFETY: a live loop and a distance to write.
    assert_eq!(
        unsafe { pvfc_loop_goal_distance(c.0, d.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    // SAFETY: written above.
    let d = unsafe { d.assume_init() };
    PoseDistance {
        position: d.position,
        rotation: d.rotation,
    }
}

#[test]
fn the_goal_distance_is_the_estimates_distance_to_the_goal() {
    let c = Loop::new(true);
    // From the exact start estimate (0.2, 0.2, -1.35) to the goal (-0.22, -0.31, -1.35)
    // turned a quarter about the optical axis: |(-0.42, -0.51, 0)| and a quarter turn.
    let d = goal_distance_of(&c);
    assert!((d.position - 0.4365f64.sqrt()).abs() < 1e-15, "{d:?}");
    assert!(
        (d.rotation - std::f64::consts::FRAC_PI_2).abs() < 1e-15,
        "{d:?}"
    );
    // NULL pointers are refused by name, and nothing is written.
    let mut out = PvfcPoseDistance {
        position: -1.0,
        rotation: -1.0,
    };
    // SAFETY: NULL is refused.
    assert_eq!(
        unsafe { pvfc_loop_goal_distance(ptr::null(), &mut out) },
        PvfcStatus::NullPointer
    );
    assert_eq!(message(), "pvfc_loop_goal_distance: argument `lp` is NULL");
    assert_eq!(out.position, -1.0);
    // SAFETY: NULL is refused.
    assert_eq!(
        unsafe { pvfc_loop_goal_distance(c.0, ptr::null_mut()) },
        PvfcStatus::NullPointer
    );
    assert_eq!(message(), "pvfc_loop_goal_distance: argument `out` is NULL");
}

#[test]
fn a_new_goal_is_the_rust_loops_and_a_refused_one_is_named() {
    // A second waypoint: closer, back across the image, an eighth of a turn and a tilt.
    let g_2 = Pose::from_rotation_vector(
        Vector3::new(0.12, -0.08, -1.1),
        Vector3::new(0.1, -0.05, std::f64::consts::FRAC_PI_4),
    );
    let camera = rust_camera();
    // Periods `from..to` of the C loop and the Rust loop side by side: the same velocities.
    let run = |c: &Loop, rust: &mut VisualFeedbackLoop<_>, from: usize, to: usize, g: &mut Pose| {
        for k in from..to {
            let t = k as f64 * DT;
            let out = c.step(t, &c_image(g));
            let expected = rust.step(t, &camera.project(g)).unwrap();
            assert_eq!(out.v_wc, <[f64; 6]>::from(expected.v_wc), "period {k}");
            *g = advance(g, &Twist::from(out.v_wc));
        }
    };
    for planned in [true, false] {
        let (c, mut rust) = (Loop::new(planned), rust_loop(planned));
        let mut g = start();
        run(&c, &mut rust, 0, 100, &mut g);
        // SAFETY: a live loop and a pose to read.
        assert_eq!(
            unsafe { pvfc_loop_set_goal(c.0, &c_pose(&g_2)) },
            PvfcStatus::Ok,
            "{}",
            message()
        );
        rust.set_goal(g_2).unwrap();
        assert_eq!(goal_of(&c), g_2);
        assert_eq!(
            goal_distance_of(&c),
            rust.goal_distance(),
            "the new goal's distance"
        );
        run(&c, &mut rust, 100, 200, &mut g);
        assert_eq!(goal_distance_of(&c), rust.goal_distance());
        assert_eq!(
            rust.reference().planner().map(|p| *p.final_pose()),
            planned.then_some(g_2)
        );
    }
    let c = Loop::new(true);
    let set = |g: &PvfcPose| {
        // SAFETY: a live loop and a pose to read.
        let code = unsafe { pvfc_loop_set_goal(c.0, g) };
        (code, message())
    };
    let mut nan = c_pose(&g_2);
    nan.position[2] = f64::NAN;
    let (code, text) = set(&nan);
    assert_eq!(code, PvfcStatus::InvalidPose);
    assert!(
        text.starts_with("pvfc_loop_set_goal: argument `goal` "),
        "{text}"
    );
    let mut mirrored = c_pose(&g_2);
    mirrored.position[2] = 1.1;
    let (code, text) = set(&mirrored);
    assert_eq!(code, PvfcStatus::InvalidPose);
    assert!(
        text.starts_with("pvfc_loop_set_goal: argument `goal` "),
        "{text}"
    );
    assert!(text.contains("`g_bar0` and `g_cd_final`"), "{text}");
    let aside = Pose::from_rotation_vector(Vector3::new(0.6, 0.0, -1.35), Vector3::zeros());
    let (code, text) = set(&c_pose(&aside));
    assert_eq!(code, PvfcStatus::InvalidPose);
    // Named as the goal just given (point 3: 1000 * 0.65 / 1.30 = 500 px, 260 px past the
    // view's edge at 240 px), not as the planner's "final pose".
    assert_eq!(
        text,
        "pvfc_loop_set_goal: planner: the new goal pose has a feature 260.000 px outside the \
         field of view"
    );
    // SAFETY: NULL pointers are refused.
    assert_eq!(
        unsafe { pvfc_loop_set_goal(c.0, ptr::null()) },
        PvfcStatus::NullPointer
    );
    assert_eq!(message(), "pvfc_loop_set_goal: argument `goal` is NULL");
    let (code, out) = c.command(0.0, &c_image(&start()));
    assert_eq!(code, PvfcStatus::Ok);
    let (code, text) = set(&c_pose(&g_2));
    assert_eq!(code, PvfcStatus::OutOfOrder);
    assert_eq!(
        text,
        "pvfc_loop_set_goal: control loop: set_goal() called where commit() was due (command \
         and commit alternate)"
    );
    assert_eq!(c.commit(&out.v_wc), PvfcStatus::Ok);
    // After every refusal the loop is a twin that never saw them.
    assert_eq!(goal_of(&c), goal());
    let mut twin = rust_loop(true);
    let first = twin.step(0.0, &camera.project(&start())).unwrap();
    assert_eq!(out.v_wc, <[f64; 6]>::from(first.v_wc));
    let mut g = advance(&start(), &first.v_wc);
    run(&c, &mut twin, 1, 100, &mut g);
}
