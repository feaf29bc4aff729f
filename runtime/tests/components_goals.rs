//! A goal moved during a run (`VisualFeedbackLoop::set_goal`): a tour of waypoints. With the
//! planner the new plan starts where the reference stood, so the reference does not jump,
//! and the camera reaches each goal with every feature in view; a constant reference
//! becomes the new goal at once. Refusals leave the loop as it was.

mod paper;

use nalgebra::Vector3;
use pvfc::cgmres::Settings;
use pvfc::controller::{
    ControlLaw, ControllerError, RecedingHorizonController, VisualFeedbackLoop,
};
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::PlannerError;
use pvfc::se3::{self, Pose};

use paper::{camera, g_cd_f, g_co0, weights};

const DT: f64 = 0.002;

/// The second waypoint: 25 cm closer, shifted back across the image and turned back by an
/// eighth of a turn, with a small tilt, so that the second leg moves every coordinate.
fn g_2() -> Pose {
    Pose::from_rotation_vector(
        Vector3::new(0.12, -0.08, -1.1),
        Vector3::new(0.1, -0.05, core::f64::consts::FRAC_PI_4),
    )
}

/// A goal the constant target's law reaches within seconds: `g_2` at the first goal's depth
/// and without its tilt: the paper's weights (`r = 15` against `0.105`) make the law slow
/// along the optical axis and about the image axes, where the plan's feedforward moves the
/// camera at once.
fn g_2_level() -> Pose {
    Pose::from_rotation_vector(
        Vector3::new(0.12, -0.08, -1.35),
        Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_4),
    )
}

fn looped<L: ControlLaw>(law: L, planned: bool) -> VisualFeedbackLoop<L> {
    let observer = VisualMotionObserver::new(g_co0());
    VisualFeedbackLoop::new(camera(), observer, paper::reference(planned), law, DT).unwrap()
}

fn rhc() -> RecedingHorizonController {
    RecedingHorizonController::new(Settings::new(0.04, DT), &weights()).unwrap()
}

/// What a leg of the tour saw.
struct Leg {
    /// Largest `|eta|` of the measured image (below 1: in view).
    max_eta: f64,
    /// Largest optimality residual `|F|` of the law (0 for a law without one).
    max_residual: f64,
}

/// Runs `periods` periods from time `t0` on the exact camera, `g_co <- exp(-V_wc dt) g_co`.
fn run<L: ControlLaw>(
    lp: &mut VisualFeedbackLoop<L>,
    g_co: &mut Pose,
    t0: f64,
    periods: usize,
    residual: impl Fn(&L) -> f64,
) -> Leg {
    let mut leg = Leg {
        max_eta: 0.0,
        max_residual: 0.0,
    };
    for k in 0..periods {
        let f = camera().project(g_co);
        leg.max_eta = leg.max_eta.max(camera().fov().max_abs_eta(&f));
        let out = lp.step(t0 + k as f64 * DT, &f).unwrap();
        leg.max_residual = leg.max_residual.max(residual(lp.law()));
        *g_co = se3::exp(&(-out.v_wc * DT)).compose(g_co);
    }
    leg
}

/// `|log(goal^-1 g)|_inf`: position (m) and rotation (rad) error to the goal.
fn error_to(goal: &Pose, g: &Pose) -> f64 {
    se3::log(&goal.inverse_compose(g)).amax()
}

#[test]
fn a_planned_tour_reaches_each_goal_with_every_feature_in_view() {
    let mut lp = looped(rhc(), true);
    let mut g_co = g_co0();
    let residual = |l: &RecedingHorizonController| l.status().optimality;
    let first = run(&mut lp, &mut g_co, 0.0, 750, residual);
    assert!(error_to(&g_cd_f(), &g_co) < 1e-3, "first leg");
    // The new plan starts at the desired pose the old one had reached.
    let g_cd = *lp.reference().pose();
    lp.set_goal(g_2()).unwrap();
    let plan = lp.reference().planner().expect("still planned");
    assert_eq!(*plan.pose(), g_cd);
    assert_eq!(*plan.final_pose(), g_2());
    assert_eq!(plan.time(), 0.0);
    let before = error_to(&g_2(), &g_co);
    let second = run(&mut lp, &mut g_co, 1.5, 750, residual);
    let after = error_to(&g_2(), &g_co);
    eprintln!(
        "tour: to g_2 {before:.3} -> {after:e}; max |eta| {:.3} then {:.3}; max |F| {:e} then {:e}",
        first.max_eta, second.max_eta, first.max_residual, second.max_residual
    );
    assert!(before > 0.3, "the second leg moves: {before}");
    assert!(after < 1e-3, "the camera reached g_2: {after}");
    assert!(
        second.max_eta < 1.0,
        "in view: max |eta| {}",
        second.max_eta
    );
    // The switch is no disturbance to the law: its residual stays of the first leg's order.
    assert!(
        second.max_residual < 10.0 * first.max_residual.max(1e-6),
        "{} against {}",
        second.max_residual,
        first.max_residual
    );
}

#[test]
fn a_constant_goal_moves_at_once() {
    let mut lp = looped(rhc(), false);
    let mut g_co = g_co0();
    let residual = |l: &RecedingHorizonController| l.status().optimality;
    run(&mut lp, &mut g_co, 0.0, 1500, residual);
    assert!(error_to(&g_cd_f(), &g_co) < 1e-3, "first goal");
    lp.set_goal(g_2_level()).unwrap();
    assert_eq!(*lp.reference().pose(), g_2_level());
    let out = lp.command(3.0, &camera().project(&g_co)).unwrap();
    assert_eq!(out.g_cd, g_2_level());
    lp.commit(&out.v_wc).unwrap();
    g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    let before = error_to(&g_2_level(), &g_co);
    let second = run(&mut lp, &mut g_co, 3.0 + DT, 3000, residual);
    let after = error_to(&g_2_level(), &g_co);
    eprintln!(
        "constant: to g_2 {before:.3} -> {after:e}; max |eta| {:.3}; max |F| {:e}",
        second.max_eta, second.max_residual
    );
    assert!(after < 0.01 * before, "the camera reached g_2: {after}");
}

#[test]
fn the_goal_in_force_given_again_changes_nothing() {
    let mut lp = looped(rhc(), true);
    let mut g_co = g_co0();
    run(&mut lp, &mut g_co, 0.0, 100, |_| 0.0);
    let time = lp.reference().planner().unwrap().time();
    assert!(time > 0.1, "{time}");
    let mut twin = lp.clone();
    // A program that republishes its goal every period: the plan goes on (a new plan
    // would restart at time 0, with another step size and its figures afresh).
    for k in 100..200 {
        lp.set_goal(g_cd_f()).unwrap();
        let f = camera().project(&g_co);
        let a = lp.step(k as f64 * DT, &f).unwrap();
        assert_eq!(a, twin.step(k as f64 * DT, &f).unwrap(), "period {k}");
        g_co = se3::exp(&(-a.v_wc * DT)).compose(&g_co);
    }
    assert!(lp.reference().planner().unwrap().time() > time);
}

#[test]
fn a_refused_goal_changes_nothing() {
    let mut lp = looped(rhc(), true);
    let mut twin = lp.clone();
    let f = camera().project(&g_co0());
    // Between a command and its commit.
    let out = lp.command(0.0, &f).unwrap();
    let e = lp.set_goal(g_2()).unwrap_err();
    assert_eq!(
        e.to_string(),
        "control loop: set_goal() called where commit() was due (command and commit alternate)"
    );
    lp.commit(&out.v_wc).unwrap();
    twin.step(0.0, &f).unwrap();
    // Not a pose.
    let mut nan = g_2();
    nan.p[1] = f64::NAN;
    let e = lp.set_goal(nan).unwrap_err();
    assert!(
        matches!(
            e,
            ControllerError::InvalidPose {
                which: "the new goal g_cd_f",
                ..
            }
        ),
        "{e:?}"
    );
    // The usual camera frame's z = +1.1 m for this target's z = -1.1 m: through the target.
    let mut mirrored = g_2();
    mirrored.p[2] = 1.1;
    let e = lp.set_goal(mirrored).unwrap_err();
    assert!(matches!(e, ControllerError::Depth { .. }), "{e:?}");
    assert!(e.to_string().contains("the new goal g_cd_f"), "{e}");
    // An image outside the field of view, which the planner refuses.
    let aside = Pose::from_rotation_vector(Vector3::new(0.6, 0.0, -1.35), Vector3::zeros());
    let e = lp.set_goal(aside).unwrap_err();
    assert!(
        matches!(
            e,
            ControllerError::Planner(PlannerError::OutsideFov {
                which: "new goal",
                ..
            })
        ),
        "{e:?}"
    );
    // The message names the goal just given, not the planner's "final pose". The farthest
    // out is point 3, lifted 5 cm towards the camera: x = 0.65 m at depth 1.30 m, imaged at
    // 1000 * 0.65 / 1.30 = 500 px from the centre, 260 px past the view's edge at 240 px.
    assert_eq!(
        e.to_string(),
        "planner: the new goal pose has a feature 260.000 px outside the field of view"
    );
    // After every refusal, the loop is its twin that never saw them.
    assert_eq!(*lp.reference().pose(), *twin.reference().pose());
    assert_eq!(
        lp.reference().planner().unwrap().final_pose(),
        &g_cd_f(),
        "the goal kept"
    );
    let mut g_co = g_co0();
    g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    for k in 1..20 {
        let f = camera().project(&g_co);
        let a = lp.step(k as f64 * DT, &f).unwrap();
        let b = twin.step(k as f64 * DT, &f).unwrap();
        assert_eq!(a, b, "period {k}");
        g_co = se3::exp(&(-a.v_wc * DT)).compose(&g_co);
    }
}
