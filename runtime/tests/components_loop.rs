//! Camera input (16) against the error system (9), and the assembled control loop
//! (docs/notes/observer.md, "one control period") on the paper's simulation scenario, with
//! the exact projection as the camera.

mod paper;

use pvfc::cgmres::Settings;
use pvfc::controller::{
    ControlLaw, ControllerError, PassivityController, RecedingHorizonController, Reference,
    VisualFeedbackLoop, camera_velocity, stage_cost,
};
use pvfc::observer::VisualMotionObserver;
use pvfc::se3::{self, Twist};

const DT: f64 = 0.002;

use paper::{camera, g_cd_f, g_co0, weights};
use pvfc_tests::Rng;

fn random_twist(rng: &mut Rng, scale: f64) -> Twist {
    Twist::from_fn(|_, _| scale * rng.normal())
}

#[test]
fn camera_input_16_drives_g_ec_as_the_error_system_9() {
    // g_ec = g_cd^-1 g_co with dg_co/dt = -V_wc^ g_co (static target) and
    // dg_cd/dt = g_cd V_cd^. With V_wc from (16), the body velocity of g_ec must be
    // -Ad_{g_ec^-1} u_c. Central differences of the exact flows with h = 1e-4: the
    // truncation error is ~h^2 |V|^3 / 6 ~ 1e-8 for |V| ~ 1, rounding ~1e-16 / h ~ 1e-12.
    let mut rng = Rng::new(2024);
    let h = 1e-4;
    for case in 0..50 {
        let g_co = se3::exp(&random_twist(&mut rng, 0.8));
        let g_cd = se3::exp(&random_twist(&mut rng, 0.8));
        let u_c = random_twist(&mut rng, 0.5);
        let v_cd = random_twist(&mut rng, 0.5);
        let v_wc = camera_velocity(&g_cd, &u_c, &v_cd);
        let g_ec_at = |s: f64| {
            let co = se3::exp(&(-v_wc * s)).compose(&g_co);
            let cd = g_cd.compose(&se3::exp(&(v_cd * s)));
            cd.inverse_compose(&co)
        };
        let g_ec = g_ec_at(0.0);
        let fwd = se3::log(&g_ec.inverse_compose(&g_ec_at(h)));
        let bwd = se3::log(&g_ec.inverse_compose(&g_ec_at(-h)));
        let body_velocity = (fwd - bwd) / (2.0 * h);
        let expected = -g_ec.adjoint_inv_apply(&u_c);
        let err = (body_velocity - expected).amax();
        assert!(err < 1e-7, "case {case}: {body_velocity} vs {expected}");
    }
}

struct Summary {
    cost_vs_plan: f64,
    max_eta: f64,
    max_e_c: f64,
    final_error: f64,
    max_optimality: f64,
}

/// Runs the loop with the true plant `g_co <- exp(-V_wc dt) g_co` for `t_end` seconds and
/// integrates the cost (29) with the true errors and the applied input.
fn simulate<L: ControlLaw>(
    law: L,
    planned: bool,
    t_end: f64,
    mut optimality: impl FnMut(&L) -> f64,
) -> Summary {
    let model = camera();
    let weights = weights();
    let reference = paper::reference(planned);
    let mut lp = VisualFeedbackLoop::new(
        model.clone(),
        VisualMotionObserver::new(g_co0()),
        reference,
        law,
        DT,
    )
    .unwrap();
    let mut g_co = g_co0();
    let mut s = Summary {
        cost_vs_plan: 0.0,
        max_eta: 0.0,
        max_e_c: 0.0,
        final_error: 0.0,
        max_optimality: 0.0,
    };
    let steps = (t_end / DT).round() as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let f = model.project(&g_co);
        s.max_eta = s.max_eta.max(model.fov().max_abs_eta(&f));
        let g_bar = *lp.observer().estimate();
        let out = lp.step(t, &f).unwrap();
        s.max_optimality = s.max_optimality.max(optimality(lp.law()));
        let g_ec = out.g_cd.inverse_compose(&g_co);
        let g_ee = g_bar.inverse_compose(&g_co);
        s.max_e_c = s.max_e_c.max(g_ec.error_vector().amax());
        let x = pvfc::se3::pack_state(&g_ec, &g_ee);
        s.cost_vs_plan += stage_cost(&weights, &x, &out.u) * DT;
        g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    }
    s.final_error = se3::log(&g_cd_f().inverse_compose(&g_co)).amax();
    s
}

fn passivity() -> PassivityController {
    PassivityController::from_weights(&weights()).unwrap()
}

#[test]
fn planner_mode_tracks_the_plan_and_keeps_features_visible() {
    // Exact initial estimate: e_c = 0, u = 0 and V_wc = -Ad_{g_cd} V_cd with the plan's mean
    // velocity, which under ZOH reproduces the plan exactly, so e_c stays at rounding level.
    let s = simulate(passivity(), true, 3.0, |_| 0.0);
    assert!(s.max_e_c < 1e-9, "e_c reached {:e}", s.max_e_c);
    assert!(s.max_eta < 0.9, "max |eta| {}", s.max_eta);
    assert!(s.final_error < 1e-6, "final error {:e}", s.final_error);
    assert!(s.cost_vs_plan < 1e-12, "cost {:e}", s.cost_vs_plan);
}

#[test]
fn constant_target_passivity_leaves_the_fov() {
    // Without the planner the features leave the FOV (|eta| ~ 1.08 near
    // t = 0.3 s). The camera model keeps projecting outside the FOV, so this is measurable.
    let s = simulate(passivity(), false, 0.6, |_| 0.0);
    assert!(s.max_eta > 1.0, "max |eta| {}", s.max_eta);
}

#[test]
fn receding_horizon_constant_target_runs_healthy() {
    // Constant target, I = 1.5 s; the prototype's cost at T = 0.04 s was
    // 0.545 and the paper's Table 1 gives ~0.58 for all three horizons. The band 0.4..0.7
    // allows for the solver's horizon growth (alpha = 10 /s by default), which the paper
    // does not state. The longer horizons are only checked for health here: their costs
    // depend on solver settings (N = 10 steps over the horizon) owned elsewhere.
    for tf in [0.04, 0.4, 1.0] {
        let law = RecedingHorizonController::new(Settings::new(tf, DT), &weights()).unwrap();
        let s = simulate(law, false, 1.5, |l| l.status().optimality);
        eprintln!(
            "RHC T={tf} constant target: cost {} max eta {} max |F| {:e} final {:e}",
            s.cost_vs_plan, s.max_eta, s.max_optimality, s.final_error
        );
        assert!(
            s.max_optimality < 1.0,
            "T = {tf}: |F| reached {}",
            s.max_optimality
        );
        // Every horizon must at least halve the initial pose error (pi/2 rad dominates it;
        // measured: 0.004 at T = 0.04, 0.12 at T = 0.4, 0.40 at T = 1 after 1.5 s).
        let initial = se3::log(&g_cd_f().inverse_compose(&g_co0())).amax();
        assert!(
            s.final_error < 0.5 * initial,
            "T = {tf}: final error {} from {initial}",
            s.final_error
        );
        if tf == 0.04 {
            assert!(
                (0.4..0.7).contains(&s.cost_vs_plan),
                "T = {tf}: cost {}",
                s.cost_vs_plan
            );
        }
        assert!(s.max_eta > 1.0, "T = {tf}: max |eta| {}", s.max_eta);
    }
}

#[test]
fn receding_horizon_planner_mode_keeps_features_visible() {
    let law = RecedingHorizonController::new(Settings::new(0.04, DT), &weights()).unwrap();
    let s = simulate(law, true, 1.5, |l| l.status().optimality);
    eprintln!(
        "RHC T=0.04 planner: cost {:e} max eta {} max |F| {:e} max e_c {:e}",
        s.cost_vs_plan, s.max_eta, s.max_optimality, s.max_e_c
    );
    assert!(s.max_eta < 0.9, "max |eta| {}", s.max_eta);
    assert!(s.max_e_c < 1e-6, "e_c reached {:e}", s.max_e_c);
}

/// The two halves of a period must alternate, and time must not run backwards: each misuse
/// is an error naming it, and the loop is usable again once the due call is made.
#[test]
fn command_and_commit_alternate_and_time_moves_forward() {
    let model = camera();
    let mut lp = VisualFeedbackLoop::new(
        model.clone(),
        VisualMotionObserver::new(g_co0()),
        Reference::Constant(g_cd_f()),
        passivity(),
        DT,
    )
    .unwrap();
    let f = model.project(&g_co0());
    assert!(matches!(
        lp.commit(&Twist::zeros()),
        Err(ControllerError::OutOfOrder {
            called: "commit",
            ..
        })
    ));
    let out = lp.command(0.1, &f).unwrap();
    assert!(matches!(
        lp.command(0.1 + DT, &f),
        Err(ControllerError::OutOfOrder {
            called: "command",
            ..
        })
    ));
    let mut bad = out.v_wc;
    bad[4] = f64::NAN;
    assert!(matches!(
        lp.commit(&bad),
        Err(ControllerError::NonFiniteVelocity { index: 4, .. })
    ));
    lp.commit(&out.v_wc).unwrap();
    let err = lp.command(0.05, &f).unwrap_err();
    assert_eq!(
        err,
        ControllerError::TimeWentBackwards {
            t: 0.05,
            previous: 0.1
        }
    );
    assert!(err.to_string().contains("t = 0.05 s"), "{err}");
    assert!(matches!(
        lp.command(f64::NAN, &f),
        Err(ControllerError::TimeWentBackwards { .. })
    ));
    lp.step(0.1 + DT, &f).unwrap();
    assert!(
        VisualFeedbackLoop::new(
            model,
            VisualMotionObserver::new(g_co0()),
            Reference::Constant(g_cd_f()),
            passivity(),
            0.0
        )
        .is_err()
    );
}

#[test]
fn the_loop_refuses_a_law_built_for_another_period() {
    // The receding-horizon law predicts on its settings' dt; a loop stepping another
    // period would run its continuation on the wrong clock without any error.
    let w = weights();
    let law = |dt| RecedingHorizonController::new(Settings::new(0.04, dt), &w).unwrap();
    let build = |law_dt, dt| {
        VisualFeedbackLoop::new(
            camera(),
            VisualMotionObserver::new(g_co0()),
            Reference::Constant(g_cd_f()),
            law(law_dt),
            dt,
        )
    };
    assert!(build(DT, DT).is_ok());
    let e = build(DT, 0.01).unwrap_err();
    assert_eq!(
        e,
        ControllerError::PeriodMismatch {
            dt: 0.01,
            law_dt: DT
        }
    );
    assert!(
        e.to_string().starts_with(
            "control loop: period dt = 0.01 s differs from the law's own period 0.002 s"
        ),
        "{e}"
    );
    // A static law has no period of its own.
    let static_law = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        Reference::Constant(g_cd_f()),
        passivity(),
        0.01,
    );
    assert!(static_law.is_ok());
}
