//! The C interface's update allocates nothing, also when it fails: a counting global
//! allocator (`pvfc_tests::alloc_counter`) sees no allocation over a closed-loop run through
//! `pvfc_controller_update` (whose first call is the initial solve), nor in refused updates
//! and solver failures with their messages, the readers, a reset and the model's `f`.
#![allow(unsafe_code)]

use std::ffi::CStr;
use std::mem::MaybeUninit;
use std::ptr;

use pvfc::kernels::visual_servo::{NU, NX};
use pvfc_capi::*;
use pvfc_tests::alloc_counter::allocations;

#[test]
fn counter_sees_allocations() {
    let counted = allocations(|| drop(std::hint::black_box(vec![1.0_f64; 16])));
    assert!(counted > 0);
}

#[test]
fn updates_and_their_failures_do_not_allocate() {
    let weights = pvfc_tests::paper_weights("paper-simulation");
    let mut settings = MaybeUninit::uninit();
    let mut ctrl = ptr::null_mut();
    // SAFETY: valid pointers throughout; the controller is freed at the end.
    unsafe {
        assert_eq!(
            pvfc_settings_default(0.04, 0.002, settings.as_mut_ptr()),
            PvfcStatus::Ok
        );
        let mut settings = settings.assume_init();
        // A bound the run keeps, so that a jump of the state diverges (see c_interface.rs).
        settings.divergence_bound = 0.01;
        assert_eq!(
            pvfc_controller_new(&settings, &weights, &mut ctrl),
            PvfcStatus::Ok
        );
    }
    let c = std::f64::consts::FRAC_1_SQRT_2;
    let x0 = [
        0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ];
    let mut x = x0;
    let mut u = [0.0; NU];
    let mut dx = [0.0; NX];
    let mut status = PvfcSolverStatus::default();
    let mut report = MaybeUninit::<PvfcStartReport>::uninit();
    let mut codes = Vec::with_capacity(16);
    let mut message_len = 0;
    // SAFETY: as above.
    let count = allocations(|| unsafe {
        for k in 0..500 {
            let t = k as f64 * 0.002;
            assert_eq!(
                pvfc_controller_update(ctrl, t, x.as_ptr(), u.as_mut_ptr(), &mut status),
                PvfcStatus::Ok
            );
            assert_eq!(
                pvfc_model_f(&weights, x.as_ptr(), u.as_ptr(), dx.as_mut_ptr()),
                PvfcStatus::Ok
            );
            x.iter_mut().zip(&dx).for_each(|(xi, di)| *xi += 0.002 * di);
        }
        let t = 1.0;
        let mut bad = x;
        bad[3..7].fill(0.0);
        codes.push(pvfc_controller_update(
            ctrl,
            t,
            bad.as_ptr(),
            u.as_mut_ptr(),
            &mut status,
        ));
        codes.push(pvfc_controller_update(
            ctrl,
            0.0,
            x.as_ptr(),
            u.as_mut_ptr(),
            &mut status,
        ));
        codes.push(pvfc_controller_update(
            ctrl,
            t,
            x.as_ptr(),
            ptr::null_mut(),
            &mut status,
        ));
        codes.push(pvfc_controller_input(ctrl, u.as_mut_ptr()));
        codes.push(pvfc_controller_status(ctrl, &mut status));
        codes.push(pvfc_controller_start_report(ctrl, report.as_mut_ptr()));
        let mut jump = x;
        jump[0..3].copy_from_slice(&[-0.8, 0.9, 0.4]);
        codes.push(pvfc_controller_update(
            ctrl,
            t,
            jump.as_ptr(),
            u.as_mut_ptr(),
            &mut status,
        ));
        codes.push(pvfc_controller_update(
            ctrl,
            t,
            x.as_ptr(),
            u.as_mut_ptr(),
            &mut status,
        ));
        message_len = CStr::from_ptr(pvfc_last_error_message()).to_bytes().len();
        codes.push(pvfc_controller_reset(ctrl));
        codes.push(pvfc_controller_update(
            ctrl,
            0.0,
            x0.as_ptr(),
            u.as_mut_ptr(),
            &mut status,
        ));
    });
    assert_eq!(count, 0, "allocations");
    use PvfcStatus::*;
    assert_eq!(
        codes,
        [
            InvalidState,
            TimeWentBackwards,
            NullPointer,
            Ok,
            Ok,
            Ok,
            Diverged,
            NeedsReset,
            Ok,
            Ok
        ]
    );
    assert!(message_len > 0);
    // SAFETY: created above, freed once.
    unsafe { pvfc_controller_free(ctrl) };
}

#[test]
fn the_loops_periods_and_their_refusals_do_not_allocate() {
    use pvfc_capi::visual_loop::*;
    let weights = pvfc_tests::paper_weights("paper-simulation");
    let mut settings = MaybeUninit::uninit();
    let mut planner = MaybeUninit::uninit();
    let (mut ctrl, mut lp) = (ptr::null_mut(), ptr::null_mut());
    let mut points = [[0.0; 3]; PVFC_MAX_POINTS];
    points[..4].copy_from_slice(&[
        [0.05, 0.05, 0.0],
        [-0.05, 0.05, 0.0],
        [-0.05, -0.05, 0.0],
        [0.05, -0.05, 0.05],
    ]);
    let camera = PvfcCamera {
        point_count: 4,
        points,
        lx: 1000.0,
        ly: 1000.0,
        fov: PvfcFov {
            x_min: -240.0,
            x_max: 240.0,
            y_min: -320.0,
            y_max: 320.0,
        },
    };
    let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let g_co = PvfcPose {
        rotation: identity,
        position: [0.2, 0.2, -1.35],
    };
    let goal = PvfcPose {
        rotation: [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
        position: [-0.22, -0.31, -1.35],
    };
    // SAFETY: valid pointers; the loop takes over the controller and is freed at the end.
    unsafe {
        pvfc_settings_default(0.04, 0.002, settings.as_mut_ptr());
        pvfc_planner_settings_default(planner.as_mut_ptr());
        assert_eq!(
            pvfc_controller_new(settings.as_ptr(), &weights, &mut ctrl),
            PvfcStatus::Ok
        );
        assert_eq!(
            pvfc_loop_new(&camera, &g_co, &goal, planner.as_ptr(), ctrl, &mut lp),
            PvfcStatus::Ok
        );
    }
    // The camera stays still: its image is the same at every period.
    let mut f = [0.0; 8];
    let mut out = MaybeUninit::<PvfcLoopOutput>::uninit();
    let mut codes = Vec::with_capacity(16);
    // SAFETY: as above.
    let count = allocations(|| unsafe {
        pvfc_camera_project(&camera, &g_co, f.as_mut_ptr(), f.len());
        for k in 0..200 {
            let t = k as f64 * 0.002;
            assert_eq!(
                pvfc_loop_command(lp, t, f.as_ptr(), f.len(), out.as_mut_ptr()),
                PvfcStatus::Ok
            );
            assert_eq!(pvfc_loop_commit(lp, [0.0; 6].as_ptr()), PvfcStatus::Ok);
        }
        codes.push(pvfc_loop_commit(lp, [0.0; 6].as_ptr()));
        codes.push(pvfc_loop_command(lp, 1.0, f.as_ptr(), 6, out.as_mut_ptr()));
        codes.push(pvfc_loop_step(lp, 0.0, f.as_ptr(), 8, out.as_mut_ptr()));
        codes.push(pvfc_loop_step(lp, 1.0, f.as_ptr(), 8, out.as_mut_ptr()));
        codes.push(pvfc_loop_skip(lp, [0.0; 6].as_ptr()));
        // A new goal (a new plan, in the old plan's place) and a refused one.
        codes.push(pvfc_loop_set_goal(lp, &g_co));
        let nowhere = PvfcPose {
            position: [f64::NAN; 3],
            ..g_co
        };
        codes.push(pvfc_loop_set_goal(lp, &nowhere));
        codes.push(pvfc_loop_step(lp, 2.0, f.as_ptr(), 8, out.as_mut_ptr()));
        // The figure a tour moves on by.
        let mut distance = MaybeUninit::uninit();
        codes.push(pvfc_loop_goal_distance(lp, distance.as_mut_ptr()));
    });
    assert_eq!(count, 0, "allocations");
    use PvfcStatus::*;
    assert_eq!(
        codes,
        [
            OutOfOrder,
            InvalidArgument,
            TimeWentBackwards,
            Ok,
            Ok,
            Ok,
            InvalidPose,
            Ok,
            Ok
        ]
    );
    // SAFETY: created above, freed once (with its controller).
    unsafe { pvfc_loop_free(lp) };
}
