//! The per-period update paths (observer, planner, passivity and receding-horizon laws, the
//! assembled loop step) do not allocate once constructed, for any point count. (The
//! simulator's sensor and whole loop are counted in the sim crate's `sim_alloc`.)
//!
//! Counted with the allocator in `alloc_counter`.

mod paper;

use pvfc::camera::CameraModel;
use pvfc::cgmres::Settings;
use pvfc::controller::{
    PassivityController, RecedingHorizonController, Reference, VisualFeedbackLoop,
};
use pvfc::kernels::Parameters;
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Planner, PlannerConfig, PlannerMode};
use pvfc::se3;

use paper::{camera, g_cd_f, g_co0, weights};
use pvfc_tests::alloc_counter::allocations;

const DT: f64 = 0.002;

/// Allocations of periods 1 to `steps - 1` of the loop from g_co(0), the camera moving as
/// commanded and `model` giving its images (period 0 warms up).
fn run_loop<L: pvfc::controller::ControlLaw>(
    mut lp: VisualFeedbackLoop<L>,
    model: &CameraModel,
    steps: usize,
) -> u64 {
    let mut g_co = g_co0();
    // The first period may allocate lazily (the solver's initial solve uses preallocated
    // buffers, but be generous): warm up, then count.
    let f = model.project(&g_co);
    let out = lp.step(0.0, &f).unwrap();
    g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    allocations(|| {
        for k in 1..steps {
            let t = k as f64 * DT;
            let f = model.project(&g_co);
            let out = lp.step(t, &f).unwrap();
            g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
        }
    })
}

fn planned_with(config: PlannerConfig) -> Reference {
    Reference::Planned(Box::new(
        Planner::new(camera(), g_co0(), g_cd_f(), config).unwrap(),
    ))
}

#[test]
fn loop_steps_do_not_allocate() {
    let w = weights();
    let passivity = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        paper::reference(true),
        PassivityController::from_weights(&w).unwrap(),
        DT,
    )
    .unwrap();
    assert_eq!(
        run_loop(passivity, &camera(), 200),
        0,
        "passivity + planner"
    );
    // The hybrid potential and the time scaling (limits that bind from the first period).
    let hybrid = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        planned_with(PlannerConfig {
            mode: PlannerMode::Hybrid,
            max_linear_speed: Some(0.5),
            max_angular_speed: Some(1.0),
            ..PlannerConfig::paper_simulation()
        }),
        PassivityController::from_weights(&w).unwrap(),
        DT,
    )
    .unwrap();
    assert_eq!(
        run_loop(hybrid, &camera(), 200),
        0,
        "passivity + hybrid, time-scaled planner"
    );
    let rhc = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        Reference::Constant(g_cd_f()),
        RecedingHorizonController::new(Settings::new(0.04, DT), &w).unwrap(),
        DT,
    )
    .unwrap();
    assert_eq!(
        run_loop(rhc, &camera(), 200),
        0,
        "receding horizon + constant target"
    );
    // A model chosen by name whose law keeps states the loop does not measure (the
    // integral-action model): advancing them allocates nothing either.
    let integral = pvfc_tests::integral_params(1500.0).to_array();
    let model = pvfc::loop_model::LoopModel::named("visual_servo_integral").unwrap();
    let augmented = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        Reference::Constant(g_cd_f()),
        RecedingHorizonController::on(model, Settings::new(0.04, DT), &integral).unwrap(),
        DT,
    )
    .unwrap();
    assert_eq!(
        run_loop(augmented, &camera(), 200),
        0,
        "receding horizon on visual_servo_integral + constant target"
    );
    // The counter works: a deliberate allocation is seen.
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 16]))), 1);
}

#[test]
fn loop_steps_do_not_allocate_for_any_point_count() {
    // The buffers hold the capacity's 16 points whatever the count: 3 and 16 points, the
    // hybrid planner, both laws.
    let w = weights();
    for n in [3, 16] {
        let model = CameraModel::new(
            &paper::target_points(n, 0.0),
            1000.0,
            1000.0,
            paper::SIM_FOV,
        )
        .unwrap();
        let planner = || {
            let config = PlannerConfig {
                mode: PlannerMode::Hybrid,
                ..PlannerConfig::paper_simulation()
            };
            Reference::Planned(Box::new(
                Planner::new(model.clone(), g_co0(), g_cd_f(), config).unwrap(),
            ))
        };
        let observer = VisualMotionObserver::new(g_co0());
        let passivity = PassivityController::from_weights(&w).unwrap();
        let lp = VisualFeedbackLoop::new(model.clone(), observer.clone(), planner(), passivity, DT);
        assert_eq!(
            run_loop(lp.unwrap(), &model, 20),
            0,
            "{n} points, passivity + hybrid planner"
        );
        let rhc = RecedingHorizonController::new(Settings::new(0.04, DT), &w).unwrap();
        let lp = VisualFeedbackLoop::new(model.clone(), observer, planner(), rhc, DT);
        assert_eq!(
            run_loop(lp.unwrap(), &model, 20),
            0,
            "{n} points, RHC + hybrid planner"
        );
    }
}
