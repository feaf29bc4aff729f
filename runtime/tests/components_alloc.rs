//! The per-period update paths (camera measurement, observer, planner, passivity and
//! receding-horizon laws, the assembled loop step) do not allocate once constructed.
//!
//! Checked with a counting global allocator, which needs `unsafe` (implementing
//! `GlobalAlloc`); it only forwards to the system allocator and counts calls made on the
//! armed thread, so tests running in parallel do not disturb each other.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use runtime::camera::{Camera, CameraConfig, CameraModel, Fov};
use runtime::cgmres::Settings;
use runtime::controller::{
    PassivityController, RecedingHorizonController, Reference, VisualFeedbackLoop, Weights,
};
use runtime::observer::VisualMotionObserver;
use runtime::planner::{Planner, PlannerConfig};
use runtime::se3::{self, Pose};

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // try_with: the allocator may run during thread teardown, after the TLS is gone.
    let _ = ARMED.try_with(|a| {
        if a.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f` on this thread.
fn allocations(f: impl FnOnce()) -> u64 {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    COUNT.with(|c| c.get())
}

const DT: f64 = 0.002;

fn camera() -> CameraModel {
    CameraModel::new(
        &[
            [0.05, 0.05, 0.0],
            [-0.05, 0.05, 0.0],
            [-0.05, -0.05, 0.0],
            [0.05, -0.05, 0.05],
        ],
        1000.0,
        1000.0,
        Fov {
            x_min: -240.0,
            x_max: 240.0,
            y_min: -320.0,
            y_max: 320.0,
        },
    )
    .unwrap()
}

fn g_co0() -> Pose {
    Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros())
}

fn g_cd_f() -> Pose {
    Pose::from_rotation_vector(
        Vector3::new(-0.22, -0.31, -1.35),
        Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
    )
}

fn run_loop<L: runtime::controller::ControlLaw>(
    mut lp: VisualFeedbackLoop<L>,
    steps: usize,
) -> u64 {
    let cfg = CameraConfig {
        noise_std: 0.3,
        seed: 1,
        frame_period: Some(1.0 / 30.0),
        latency: 0.01,
    };
    let mut sensor = Camera::new(camera(), cfg, DT).unwrap();
    let mut g_co = g_co0();
    // The first period may allocate lazily (the solver's initial solve uses preallocated
    // buffers, but be generous): warm up, then count.
    let f = sensor.measure(0.0, &g_co).unwrap();
    let out = lp.step(0.0, &f, DT).unwrap();
    g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    allocations(|| {
        for k in 1..steps {
            let t = k as f64 * DT;
            let f = sensor.measure(t, &g_co).unwrap();
            let out = lp.step(t, &f, DT).unwrap();
            g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
        }
    })
}

fn planned() -> Reference {
    Reference::Planned(Box::new(
        Planner::new(
            camera(),
            g_co0(),
            g_cd_f(),
            PlannerConfig::paper_simulation(),
        )
        .unwrap(),
    ))
}

#[test]
fn loop_steps_do_not_allocate() {
    let w = Weights::paper_simulation();
    let passivity = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        planned(),
        PassivityController::from_weights(&w).unwrap(),
    );
    assert_eq!(run_loop(passivity, 200), 0, "passivity + planner");
    let rhc = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        Reference::Constant(g_cd_f()),
        RecedingHorizonController::new(Settings::new(0.04, DT), &w).unwrap(),
    );
    assert_eq!(run_loop(rhc, 200), 0, "receding horizon + constant target");
    // The counter works: a deliberate allocation is seen.
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 16]))), 1);
}
