//! One control period of the library loop, `VisualFeedbackLoop::step`, against the number of
//! feature points: 4, 8 and 16 points on the same 5 cm circle (every other point lifted 3 cm)
//! at the default capacity of 16, with the passivity law and with RHC (the paper's T = 0.04
//! s, N = 10), the planner on (the paper's image mode and the hybrid one) and off.
//!
//! Each case is the paper's simulation move (diagonal across the image, a quarter turn) for
//! 1.5 s, 750 periods of 2 ms, with the camera moving as commanded (outside the timed
//! region); a round times every `step` of one run, and the figure is the minimum over rounds
//! of the mean period, so the planner's stiff start and its slow approach are both in it in
//! their proportion. The planner's adaptive steps per run are printed beside it: the
//! per-point work is linear in n, but the flow of another target may take another number of
//! steps.
//!
//! Run: `cargo bench -p pvfc --bench loop_points` (`-- ROUNDS N..` to change the 15 rounds
//! and the counts 4, 8, 16).

#[path = "../tests/paper/mod.rs"]
mod paper;

use std::hint::black_box;
use std::time::{Duration, Instant};

use pvfc::camera::CameraModel;
use pvfc::cgmres::Settings;
use pvfc::controller::{
    ControlLaw, PassivityController, RecedingHorizonController, Reference, VisualFeedbackLoop,
};
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Planner, PlannerConfig, PlannerMode};
use pvfc::se3;

use paper::{g_cd_f, g_co0};

const DT: f64 = 0.002;
const PERIODS: usize = 750;

/// One run: the summed wall time of every `step` and the planner's steps.
fn run<L: ControlLaw>(n: usize, planner: Option<PlannerMode>, law: L) -> (Duration, usize) {
    let camera = CameraModel::new(
        &paper::target_points(n, 0.03),
        1000.0,
        1000.0,
        paper::SIM_FOV,
    )
    .unwrap();
    let reference = match planner {
        Some(mode) => {
            let config = PlannerConfig {
                mode,
                ..PlannerConfig::paper_simulation()
            };
            Reference::Planned(Box::new(
                Planner::new(camera.clone(), g_co0(), g_cd_f(), config).unwrap(),
            ))
        }
        None => Reference::Constant(g_cd_f()),
    };
    let mut lp = VisualFeedbackLoop::new(
        camera.clone(),
        VisualMotionObserver::new(g_co0()),
        reference,
        law,
        DT,
    )
    .unwrap();
    let mut g_co = g_co0();
    let (mut total, mut steps) = (Duration::ZERO, 0);
    for k in 0..PERIODS {
        let f = camera.project(&g_co);
        let t0 = Instant::now();
        let out = lp.step(black_box(k as f64 * DT), black_box(&f)).unwrap();
        total += t0.elapsed();
        steps += out.planner.map_or(0, |r| r.steps);
        g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    }
    (total, steps)
}

fn main() {
    // `-- ROUNDS [N ..]`: the rounds, then the point counts (default 4 8 16).
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let rounds = args.first().copied().unwrap_or(15);
    let counts = if args.len() > 1 {
        args[1..].to_vec()
    } else {
        vec![4, 8, 16]
    };
    let weights = pvfc_tests::paper_weights("paper-simulation");
    let cases: [(&str, Option<PlannerMode>); 3] = [
        ("planner (image)", Some(PlannerMode::Image)),
        ("planner (hybrid)", Some(PlannerMode::Hybrid)),
        ("constant target", None),
    ];
    println!("VisualFeedbackLoop::step, mean of {PERIODS} periods, minimum over {rounds} rounds");
    println!("| law | reference | n | us / period | planner steps / run | ratio to n = 4 |");
    println!("|---|---|---|---|---|---|");
    for law_name in ["passivity", "rhc"] {
        for (reference, mode) in cases {
            let mut base = None;
            for &n in &counts {
                let mut best = Duration::MAX;
                let mut steps = 0;
                for _ in 0..rounds {
                    let (t, s) = match law_name {
                        "passivity" => run(
                            n,
                            mode,
                            PassivityController::from_weights(&weights).unwrap(),
                        ),
                        _ => run(
                            n,
                            mode,
                            RecedingHorizonController::new(Settings::new(0.04, DT), &weights)
                                .unwrap(),
                        ),
                    };
                    best = best.min(t);
                    steps = s;
                }
                let us = best.as_secs_f64() * 1e6 / PERIODS as f64;
                let ratio = us / *base.get_or_insert(us);
                println!("| {law_name} | {reference} | {n} | {us:.2} | {steps} | {ratio:.2} |");
            }
        }
    }
}
