//! The per-period update paths (camera measurement, observer, planner, passivity and
//! receding-horizon laws, the assembled loop step) do not allocate once constructed.
//!
//! Counted with the allocator in `alloc_counter`.

mod alloc_counter;
mod paper;

use runtime::camera::{Camera, CameraConfig};
use runtime::cgmres::Settings;
use runtime::controller::{
    PassivityController, RecedingHorizonController, Reference, VisualFeedbackLoop, Weights,
};
use runtime::observer::VisualMotionObserver;
use runtime::planner::{Planner, PlannerConfig};
use runtime::se3;

use alloc_counter::allocations;
use paper::{camera, g_cd_f, g_co0};

const DT: f64 = 0.002;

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
