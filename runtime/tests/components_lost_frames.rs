//! A period without an image (`VisualFeedbackLoop::skip`): the observer dead-reckons the
//! velocity the robot executed, so that the estimate follows a camera that moved while its
//! frame was lost, and the reference and the law wait. Refused while a command awaits its
//! commit, and for a velocity that is not finite, each leaving the loop as it was (found by
//! the C-user review: a lost frame while the robot moved could not be told to the loop).

mod paper;

use pvfc::controller::{ControllerError, PassivityController, Reference, VisualFeedbackLoop};
use pvfc::observer::VisualMotionObserver;
use pvfc::se3::{self, Pose, Twist};

use paper::{camera, g_cd_f, g_co0, weights};

const DT: f64 = 0.002;

fn paper_loop() -> VisualFeedbackLoop<PassivityController> {
    let law = PassivityController::from_weights(&weights()).unwrap();
    let observer = VisualMotionObserver::new(g_co0());
    VisualFeedbackLoop::new(camera(), observer, Reference::Constant(g_cd_f()), law, DT).unwrap()
}

/// The camera after executing `v` for a period: `g_co <- exp(-V dt) g_co`.
fn moved(g: &Pose, v: &Twist) -> Pose {
    se3::exp(&(-v * DT)).compose(g)
}

fn distance(a: &Pose, b: &Pose) -> f64 {
    (a.p - b.p).norm() + (a.r - b.r).norm()
}

#[test]
fn a_lost_frame_is_dead_reckoned_with_the_executed_velocity() {
    let mut lp = paper_loop();
    let mut g = g_co0();
    let mut v = Twist::zeros();
    for k in 0..10 {
        let out = lp.step(k as f64 * DT, &camera().project(&g)).unwrap();
        g = moved(&g, &out.v_wc);
        v = out.v_wc;
    }
    // Three frames lost while the robot keeps its last velocity.
    let before = *lp.observer().estimate();
    for _ in 0..3 {
        g = moved(&g, &v);
        lp.skip(&v).unwrap();
    }
    // The estimate followed the camera (an exact observer, an exact plant: to rounding),
    // where keeping it would have left it three periods' motion behind.
    let followed = distance(lp.observer().estimate(), &g);
    let left = distance(&before, &g);
    assert!(left > 1e-3, "the camera moved {left}");
    assert!(followed < 1e-12, "{followed} against {left}");
    // The next image finds no estimation error, and the reference did not move.
    let out = lp.command(10.0 * DT, &camera().project(&g)).unwrap();
    assert!(out.estimate.e_e.norm() < 1e-9, "{}", out.estimate.e_e);
    assert_eq!(out.g_cd, g_cd_f());
    lp.commit(&out.v_wc).unwrap();
    // A robot that stopped for a lost frame passes zero: nothing changes.
    let at = *lp.observer().estimate();
    lp.skip(&Twist::zeros()).unwrap();
    assert_eq!(*lp.observer().estimate(), at);
}

#[test]
fn a_skip_out_of_turn_or_of_no_velocity_is_refused_and_changes_nothing() {
    let mut lp = paper_loop();
    let out = lp.command(0.0, &camera().project(&g_co0())).unwrap();
    let e = lp.skip(&out.v_wc).unwrap_err();
    assert_eq!(
        e.to_string(),
        "control loop: skip() called where commit() was due (command and commit alternate)"
    );
    lp.commit(&out.v_wc).unwrap();
    let at = *lp.observer().estimate();
    let mut v = out.v_wc;
    v[4] = f64::NAN;
    let e = lp.skip(&v).unwrap_err();
    assert!(
        matches!(e, ControllerError::NonFiniteVelocity { index: 4, .. }),
        "{e:?}"
    );
    assert_eq!(*lp.observer().estimate(), at);
}
