//! What the C interface adds to a control period: the paper's simulation (1.5 s in 2 ms
//! periods, the planner, the controller's default settings) run through `pvfc_loop_step`
//! and through the Rust library's `VisualFeedbackLoop::step`, each period timed, with the
//! same plant (`g_co <- exp(-V_wc dt) g_co`) and images (`CameraModel::project`) outside
//! the timed call. Both runs command the same velocities to the bit (checked here). The
//! setup is the C loop's tests' own (`tests/paper_loop`).
//!
//! cargo build --release -p pvfc-capi --example loop_period
//! target/release/examples/loop_period [ROUNDS] [c|rust]
//!
//! Without `c` or `rust`, each round runs both, alternately; with one, only that one (for
//! an instruction count: `valgrind --tool=callgrind target/release/examples/loop_period 1
//! c`). Prints each run's per-period minimum over the rounds, averaged over the periods,
//! and the sum of every period's minimum.
#![allow(unsafe_code)]

#[path = "../tests/paper_loop/mod.rs"]
mod paper_loop;

use std::mem::MaybeUninit;
use std::ptr;
use std::time::Instant;

use pvfc::camera::CameraModel;
use pvfc::se3::Twist;
use pvfc_capi::visual_loop::*;
use pvfc_capi::*;

use paper_loop::{DT, advance, c_camera, c_pose, goal, rust_camera, rust_loop, start};

const PERIODS: usize = 750;

/// One run through C: each period's time in ns and the velocities commanded.
fn run_c(camera: &CameraModel) -> (Vec<f64>, Vec<[f64; 6]>) {
    let weights = pvfc_tests::paper_weights("paper-simulation");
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
        let code = pvfc_controller_new(settings.as_ptr(), &weights, &mut ctrl);
        assert_eq!(code, PvfcStatus::Ok);
        let (g0, g1) = (c_pose(&start()), c_pose(&goal()));
        let code = pvfc_loop_new(&c_camera(), &g0, &g1, planner.as_ptr(), ctrl, &mut lp);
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
        g_co = advance(&g_co, &Twist::from(v));
        velocities.push(v);
    }
    // SAFETY: made above, freed once with its controller.
    unsafe { pvfc_loop_free(lp) };
    (times, velocities)
}

/// The same run through the Rust library's loop.
fn run_rust(camera: &CameraModel) -> (Vec<f64>, Vec<[f64; 6]>) {
    let mut lp = rust_loop(true);
    let (mut times, mut velocities) = (Vec::with_capacity(PERIODS), Vec::new());
    let mut g_co = start();
    for k in 0..PERIODS {
        let f = camera.project(&g_co);
        let t0 = Instant::now();
        let out = lp.step(k as f64 * DT, &f).unwrap();
        times.push(t0.elapsed().as_nanos() as f64);
        g_co = advance(&g_co, &out.v_wc);
        velocities.push(out.v_wc.into());
    }
    (times, velocities)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rounds: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(20);
    let only = args.get(1).map(String::as_str);
    let camera = rust_camera();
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
