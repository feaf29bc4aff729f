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
use pvfc::se3::{self, Pose, PoseDistance};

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

/// The loop's distance to its goal is the estimate's: before any period, from the paper's
/// exact initial estimate `(0.2, 0.2, -1.35)` to the goal `(-0.22, -0.31, -1.35)` turned a
/// quarter about the optical axis, `|(-0.42, -0.51, 0)|` = 0.6607 m and a quarter turn.
#[test]
fn the_goal_distance_is_the_estimates_distance_to_the_goal() {
    let mut lp = looped(rhc(), true);
    let d = lp.goal_distance();
    assert!((d.position - 0.4365f64.sqrt()).abs() < 1e-15, "{d:?}");
    assert!(
        (d.rotation - core::f64::consts::FRAC_PI_2).abs() < 1e-15,
        "{d:?}"
    );
    // A wrong estimate moves it; the true pose does not enter.
    let estimate = Pose::from_rotation_vector(
        Vector3::new(-0.22, -0.31, -1.3),
        Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
    );
    lp.set_estimate(estimate).unwrap();
    let d = lp.goal_distance();
    assert!(
        (d.position - 0.05).abs() < 1e-15 && d.rotation < 1e-15,
        "{d:?}"
    );
    // A new goal: measured against it.
    lp.set_goal(g_2()).unwrap();
    let far = lp.goal_distance();
    assert!((far.position - g_2().inverse_compose(&estimate).p.norm()).abs() < 1e-15);
}

/// A tour that moves on when the camera is there by the loop's estimate: the switch comes
/// as soon as the distance is within the tolerance, when the true camera is as close (the
/// image is exact, so the estimate converges on the pose), and well before the 1.5 s a
/// timed tour gives the first leg.
#[test]
fn a_tour_moves_on_when_the_loop_reaches_each_goal() {
    let tolerance = PoseDistance {
        position: 1e-3,
        rotation: 0.1f64.to_radians(),
    };
    let mut lp = looped(rhc(), true);
    let mut g_co = g_co0();
    let goals = [g_2(), g_cd_f()];
    let mut switches = Vec::new();
    for k in 0..3000 {
        if switches.len() < goals.len() && lp.goal_distance().within(&tolerance) {
            let true_distance = PoseDistance::between(lp.reference().goal(), &g_co);
            assert!(
                true_distance.within(&PoseDistance {
                    position: 1.01e-3,
                    rotation: tolerance.rotation * 1.01
                }),
                "period {k}: {true_distance:?}"
            );
            lp.set_goal(goals[switches.len()]).unwrap();
            switches.push(k);
        }
        let f = camera().project(&g_co);
        assert!(camera().fov().max_abs_eta(&f) < 1.0, "period {k} in view");
        let out = lp.step(k as f64 * DT, &f).unwrap();
        g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    }
    eprintln!("switched at periods {switches:?}");
    assert_eq!(switches.len(), 2, "both goals taken: {switches:?}");
    assert!(switches[0] > 100 && switches[0] < 750, "{switches:?}");
    assert!(error_to(&g_cd_f(), &g_co) < 1e-3, "back at the first goal");
}
