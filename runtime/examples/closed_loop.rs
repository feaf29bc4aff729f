//! The visual feedback loop with the planner on a plant of your own: the program a user
//! of the library writes around `VisualFeedbackLoop`, with what a real robot and camera
//! add to the library's README example.
//!
//! cargo run --release -p pvfc --example closed_loop [NOISE_PX] [LAG_S]
//!
//! The plant is the application's: here a robot whose velocity follows the command with a
//! first-order lag (`LAG_S`, default 0.01 s) and a camera whose features carry uniform
//! noise of `NOISE_PX` pixels peak to peak (default 0.5), from the paper's simulation start
//! (Section 4) with an observer that starts 3 cm off. The period is split into
//! `command` and `commit`, so the observer advances with the velocity the robot executed,
//! not the one commanded. It prints the error, `|F|` and the planner's status every 0.5 s
//! and ends non-zero if the camera does not reach the goal within 1 cm or a feature leaves
//! the field of view.

use std::process::ExitCode;

use pvfc::nalgebra::Vector3;
use pvfc::prelude::*;
use pvfc::se3;

const DT: f64 = 0.002;
const PERIODS: usize = 1500;

/// Every error prints its one-line message (`Display`), not the `Debug` form that
/// `main` returning `Result` would print.
fn main() -> ExitCode {
    run().unwrap_or_else(|e| {
        eprintln!("closed_loop: error: {e}");
        ExitCode::from(2)
    })
}

fn run() -> Result<ExitCode, Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut arg = |default: f64| -> Result<f64, String> {
        args.next().map_or(Ok(default), |a| {
            a.parse().map_err(|_| format!("not a number: {a:?}"))
        })
    };
    let noise_px = arg(0.5)?;
    let lag = arg(0.01)?;
    if !(noise_px >= 0.0 && noise_px.is_finite() && lag > 0.0 && lag.is_finite()) {
        return Err(format!("NOISE_PX = {noise_px} must be >= 0 and LAG_S = {lag} > 0").into());
    }

    // The paper's weights and camera (Section 4).
    let weights = Weights::from(RequiredWeights {
        q_pc: 0.003,
        q_rc: 0.001,
        q_pe: 0.0003,
        q_re: 0.0001,
        r: [
            0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
        ],
        rho: 1.0,
    });
    let points = [
        [0.05, 0.05, 0.0],
        [-0.05, 0.05, 0.0],
        [-0.05, -0.05, 0.0],
        [0.05, -0.05, 0.05],
    ];
    let fov = Fov {
        x_min: -240.0,
        x_max: 240.0,
        y_min: -320.0,
        y_max: 320.0,
    };
    let camera = CameraModel::new(&points, 1000.0, 1000.0, fov)?;
    let quarter_turn = Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
    let mut g_co = Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
    let goal = Pose::from_rotation_vector(Vector3::new(-0.22, -0.31, -1.35), quarter_turn);

    // The observer's first estimate is off; the plan starts there, g_cd(0) = gbar(0).
    let g_bar0 = Pose::from_rotation_vector(Vector3::new(0.22, 0.18, -1.36), Vector3::zeros());
    let planner = Planner::new(
        camera.clone(),
        g_bar0,
        goal,
        PlannerConfig::paper_simulation(),
    )?;
    let law = RecedingHorizonController::new(Settings::new(0.04, DT), &weights)?;
    let mut lp = VisualFeedbackLoop::new(
        camera.clone(),
        VisualMotionObserver::new(g_bar0),
        Reference::Planned(Box::new(planner)),
        law,
        DT,
    )?;

    let mut v_robot = Twist::zeros();
    let mut rng = 0x2013_u64;
    let mut max_eta: f64 = 0.0;
    for k in 0..PERIODS {
        let t = k as f64 * DT;
        // The camera: the true image, checked for points crossing the image plane, and noise.
        let mut features = camera.project_checked(&g_co, t)?;
        for f in features.iter_mut() {
            rng = rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *f += noise_px * ((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
        }
        max_eta = max_eta.max(camera.fov().max_abs_eta(&features));

        let out = lp.command(t, &features)?;
        // The robot: its velocity lags the command; the observer is told what it executed.
        v_robot += (out.v_wc - v_robot) * (DT / lag).min(1.0);
        lp.commit(&v_robot)?;
        g_co = se3::exp(&(-v_robot * DT)).compose(&g_co);

        if k % 250 == 0 {
            println!(
                "t = {t:.1} s: |p_ec| = {:.2e} m, |F| = {:.1e}, planner {:?}",
                out.estimate.g_ec.p.norm(),
                lp.law().status().optimality,
                out.planner.map(|r| r.status),
            );
        }
    }
    let error = goal.inverse_compose(&g_co).p.norm();
    println!(
        "after {} s: position error {error:.2e} m, max |eta| {max_eta:.3}",
        PERIODS as f64 * DT
    );
    Ok(if error < 0.01 && max_eta < 1.0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
