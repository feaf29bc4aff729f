//! What the C interface adds to a control period: the paper's simulation (1.5 s in 2 ms
//! periods, the planner, the controller's default settings) run through `pvfc_loop_step`
//! and through the Rust library's `VisualFeedbackLoop::step`, each period timed, with the
//! same plant (`g_co <- exp(-V_wc dt) g_co`) and images (`CameraModel::project`) outside
//! the timed call. Both runs command the same velocities to the bit (checked here).
//!
//! cargo build --release -p pvfc-capi --example loop_period
//! target/release/examples/loop_period [ROUNDS] [c|rust]
//!
//! Without `c` or `rust`, each round runs both, alternately; with one, only that one (for
//! an instruction count: `valgrind --tool=callgrind target/release/examples/loop_period 1
//! c`). Prints each run's per-period minimum over the rounds, averaged over the periods,
//! and the sum of every period's minimum.
#![allow(unsafe_code)]

use std::mem::MaybeUninit;
use std::ptr;
use std::time::Instant;

use pvfc::camera::{CameraModel, Fov};
use pvfc::cgmres::Settings;
use pvfc::controller::{RecedingHorizonController, Reference, VisualFeedbackLoop};
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Planner, PlannerConfig};
use pvfc::se3::{self, Pose, Twist};
use pvfc_capi::visual_loop::*;
use pvfc_capi::*;

const DT: f64 = 0.002;
const PERIODS: usize = 750;
const POINTS: [[f64; 3]; 4] = [
    [0.05, 0.05, 0.0],
    [-0.05, 0.05, 0.0],
    [-0.05, -0.05, 0.0],
    [0.05, -0.05, 0.05],
];
const FOV: Fov = Fov {
    x_min: -240.0,
    x_max: 240.0,
    y_min: -320.0,
    y_max: 320.0,
};

fn start() -> Pose {
    Pose::new(Matrix3::identity(), Vector3::new(0.2, 0.2, -1.35))
}

fn goal() -> Pose {
    let r = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
    Pose::new(r, Vector3::new(-0.22, -0.31, -1.35))
}

fn c_pose(g: &Pose) -> PvfcPose {
    PvfcPose {
        rotation: std::array::from_fn(|i| std::array::from_fn(|j| g.r[(i, j)])),
        position: [g.p[0], g.p[1], g.p[2]],
    }
}

fn weights() -> pvfc::kernels::visual_servo::Params {
    pvfc::kernels::visual_servo::RequiredParams {
        q_pc: 0.003,
        q_rc: 0.001,
        q_pe: 0.0003,
        q_re: 0.0001,
        r: [
            0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
        ],
        rho: 1.0,
    }
    .into()
}

/// One run through C: each period's time in ns and the velocities commanded.
fn run_c(camera: &CameraModel) -> (Vec<f64>, Vec<[f64; 6]>) {
    let mut points = [[0.0; 3]; PVFC_MAX_POINTS];
    points[..4].copy_from_slice(&POINTS);
    let c_camera = PvfcCamera {
        point_count: 4,
        points,
        lx: 1000.0,
        ly: 1000.0,
        fov: PvfcFov {
            x_min: FOV.x_min,
            x_max: FOV.x_max,
            y_min: FOV.y_min,
            y_max: FOV.y_max,
        },
    };
    let mut settings = MaybeUninit::uninit();
    let mut planner = MaybeUninit::uninit();
    let (mut ctrl, mut lp) = (ptr::null_mut(), ptr::null_mut());
    // SAFETY: valid pointers; the loop takes over the controller and is freed below.
    unsafe {
        assert_eq!(
            pvfc_settings_default(0.04, DT, settings.as_mut_ptr()),
            PvfcStatus::Ok
        );
        assert_eq!(
            pvfc_planner_settings_default(planner.as_mut_ptr()),
            PvfcStatus::Ok
        );
        let code = pvfc_controller_new(settings.as_ptr(), &weights(), &mut ctrl);
        assert_eq!(code, PvfcStatus::Ok);
        let (g0, g1) = (c_pose(&start()), c_pose(&goal()));
        let code = pvfc_loop_new(&c_camera, &g0, &g1, planner.as_ptr(), ctrl, &mut lp);
        assert_eq!(code, PvfcStatus::Ok);
    }
    let (mut times, mut velocities) = (Vec::with_capacity(PERIODS), Vec::new());
    let mut g_co = start();
    let mut out = MaybeUninit::<PvfcLoopOutput>::uninit();
    for k in 0..PERIODS {
        let f = camera.project(&g_co);
        let t0 = Instant::now();
        // SAFETY: a live loop, the image's values and an output to write.
        let code =
            unsafe { pvfc_loop_step(lp, k as f64 * DT, f.as_ptr(), f.len(), out.as_mut_ptr()) };
        times.push(t0.elapsed().as_nanos() as f64);
        assert_eq!(code, PvfcStatus::Ok);
        // SAFETY: written on success.
        let v = unsafe { out.assume_init_ref() }.v_wc;
        g_co = se3::exp(&(-Twist::from(v) * DT)).compose(&g_co);
        velocities.push(v);
    }
    // SAFETY: made above, freed once with its controller.
    unsafe { pvfc_loop_free(lp) };
    (times, velocities)
}

/// The same run through the Rust library's loop.
fn run_rust(camera: &CameraModel) -> (Vec<f64>, Vec<[f64; 6]>) {
    let plan = Planner::new(camera.clone(), start(), goal(), PlannerConfig::default()).unwrap();
    let law = RecedingHorizonController::new(Settings::new(0.04, DT), &weights()).unwrap();
    let observer = VisualMotionObserver::new(start());
    let reference = Reference::Planned(Box::new(plan));
    let mut lp = VisualFeedbackLoop::new(camera.clone(), observer, reference, law, DT).unwrap();
    let (mut times, mut velocities) = (Vec::with_capacity(PERIODS), Vec::new());
    let mut g_co = start();
    for k in 0..PERIODS {
        let f = camera.project(&g_co);
        let t0 = Instant::now();
        let out = lp.step(k as f64 * DT, &f).unwrap();
        times.push(t0.elapsed().as_nanos() as f64);
        g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
        velocities.push(out.v_wc.into());
    }
    (times, velocities)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rounds: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(20);
    let only = args.get(1).map(String::as_str);
    let camera = CameraModel::new(&POINTS, 1000.0, 1000.0, FOV).unwrap();
    let mut best: [Option<Vec<f64>>; 2] = [None, None];
    let mut commanded: [Option<Vec<[f64; 6]>>; 2] = [None, None];
    for _ in 0..rounds {
        for (i, name) in ["c", "rust"].iter().enumerate() {
            if only.is_some_and(|o| o != *name) {
                continue;
            }
            let (times, velocities) = if i == 0 {
                run_c(&camera)
            } else {
                run_rust(&camera)
            };
            let b = best[i].get_or_insert_with(|| times.clone());
            b.iter_mut().zip(&times).for_each(|(m, t)| *m = m.min(*t));
            commanded[i] = Some(velocities);
        }
    }
    if let [Some(c), Some(r)] = &commanded {
        assert_eq!(c, r, "the C and Rust loops commanded different velocities");
    }
    for (i, name) in ["C (pvfc_loop_step)", "Rust (VisualFeedbackLoop::step)"]
        .iter()
        .enumerate()
    {
        if let Some(b) = &best[i] {
            let mean = b.iter().sum::<f64>() / b.len() as f64 / 1e3;
            let later = b[1..].iter().sum::<f64>() / (b.len() - 1) as f64 / 1e3;
            println!(
                "{name}: {mean:.3} us per period (per-period minimum over {rounds} rounds), \
                 {later:.3} us after the first, first {:.1} us",
                b[0] / 1e3
            );
        }
    }
}
