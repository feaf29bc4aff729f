//! Property test: the control loop never panics, whatever a camera, a robot or the calling
//! program hands it. On the paper's simulation (both laws, with the planner and with a
//! constant target) a seeded sequence of periods mixes good ones (the true plant's image,
//! the commanded velocity executed) with hostile ones: a feature replaced by NaN, an
//! infinity, a huge or a zero value; a time that is NaN or in the past; an executed velocity
//! with a non-finite component; `commit` without `command` and `command` twice; a new goal
//! (`set_goal`) that is a pose, or one with an entry replaced by such a number. Checked:
//! every error prints as one line; a refused call (bad features, time or velocity, calls out
//! of order) leaves the loop exactly as it was, so its next good period gives, to the bit,
//! the velocity of a twin loop that never saw the refused call; an accepted odd image gives
//! finite outputs; and a failed receding-horizon law answers a good period after its reset
//! without a panic. The planner alone likewise: hostile configurations (every value drawn
//! from the same numbers), start poses and periods `dt`; a refused period leaves it as it
//! was, and it never panics after a failure. 32 and 64 seeded cases by default;
//! `PVFC_HOSTILE_CASES=500 PVFC_HOSTILE_SEED=7` runs a longer hunt.

mod paper;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use pvfc::camera::Features;
use pvfc::cgmres::Settings;
use pvfc::controller::{
    ControlLaw, ControllerError, PassivityController, RecedingHorizonController, StepOutput,
    VisualFeedbackLoop,
};
use pvfc::observer::VisualMotionObserver;
use pvfc::planner::{Gains, Planner, PlannerConfig, PlannerError, PlannerMode};
use pvfc::se3::{self, Pose, Twist};

use paper::{camera, g_cd_f, g_co0, reference, weights};
use pvfc_tests::{Outcomes, one_line};

const DT: f64 = 0.002;

/// What the loop cases did: good periods, refused calls, accepted odd images, failures of
/// the law. The test asserts that each occurred, so the strategies reach every path.
static SEEN: Outcomes<4> = Outcomes::new();
const GOOD: usize = 0;
const REFUSED: usize = 1;
const ACCEPTED_ODD: usize = 2;
const FAILED: usize = 3;

/// Numbers a broken camera or robot driver may deliver.
fn number() -> impl Strategy<Value = f64> {
    prop::sample::select(vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        0.0,
        -0.0,
        1e-300,
        2000.0,
    ])
}

/// One period of the loop.
#[derive(Clone, Debug)]
enum Period {
    /// The true plant's image and the commanded velocity executed.
    Good,
    /// Feature `i` (modulo the count) replaced.
    Feature(usize, f64),
    /// The period's time replaced by one that is not a number, infinite or in the past (a
    /// time ahead is a valid call, after which every later period's own time is in the past).
    Time(f64),
    /// The executed velocity's component `i` replaced in a first `commit`.
    Velocity(usize, f64),
    /// `commit` before `command`.
    CommitFirst,
    /// `command` twice.
    CommandTwice,
    /// A new goal before the period: a pose the loop takes (`None`), or that pose with
    /// entry `i` (modulo 12: the rotation's nine, then the translation's three) replaced.
    Goal(Option<(usize, f64)>),
}

/// The goal `Period::Goal` moves to: 25 cm closer, back across the image, an eighth of a
/// turn and a tilt.
fn new_goal() -> Pose {
    Pose::from_rotation_vector(
        pvfc::nalgebra::Vector3::new(0.12, -0.08, -1.1),
        pvfc::nalgebra::Vector3::new(0.1, -0.05, core::f64::consts::FRAC_PI_4),
    )
}

fn period() -> impl Strategy<Value = Period> {
    prop_oneof![
        6 => Just(Period::Good),
        2 => (0..usize::MAX, number()).prop_map(|(i, v)| Period::Feature(i, v)),
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -1.0, -1e300, 0.0])
            .prop_map(Period::Time),
        1 => (0..6_usize, number()).prop_map(|(i, v)| Period::Velocity(i, v)),
        1 => Just(Period::CommitFirst),
        1 => Just(Period::CommandTwice),
        1 => prop::option::of((0..usize::MAX, number())).prop_map(Period::Goal),
    ]
}

/// Whether an error refused the call (nothing changed) rather than reporting a failure.
fn refused(e: &ControllerError) -> bool {
    matches!(
        e,
        ControllerError::Observer(_)
            | ControllerError::NonFiniteVelocity { .. }
            | ControllerError::TimeWentBackwards { .. }
            | ControllerError::OutOfOrder { .. }
            | ControllerError::InvalidPose { .. }
            | ControllerError::Depth { .. }
            | ControllerError::Planner(PlannerError::OutsideFov { .. })
    )
}

fn fail(e: ControllerError) -> TestCaseError {
    TestCaseError::fail(format!("a good call failed: {e}"))
}

fn finite(out: &StepOutput) -> bool {
    out.v_wc.iter().chain(out.u.iter()).all(|v| v.is_finite())
}

/// The loop of a case and its plant.
struct Case<L: ControlLaw> {
    lp: VisualFeedbackLoop<L>,
    g_co: Pose,
}

impl<L: ControlLaw + Clone> Case<L> {
    fn image(&self) -> Features {
        self.lp.camera().project(&self.g_co)
    }

    fn move_plant(&mut self, v_wc: &Twist) {
        self.g_co = se3::exp(&(-v_wc * DT)).compose(&self.g_co);
    }

    /// Whether the plant can still produce an image (an executed velocity of 1e300 m/s
    /// ends the case: every later image is refused, which teaches nothing more).
    fn plant_is_finite(&self) -> bool {
        self.g_co
            .p
            .iter()
            .chain(self.g_co.r.iter())
            .all(|v| v.is_finite())
    }
}

fn check<L: ControlLaw + Clone>(
    mut case: Case<L>,
    periods: &[Period],
) -> Result<(), TestCaseError> {
    let mut twin = case.lp.clone();
    for (k, period) in periods.iter().enumerate() {
        if !case.plant_is_finite() {
            break;
        }
        let t = k as f64 * DT;
        let f = case.image();
        let hostile = match period {
            Period::Good => None,
            Period::Feature(i, v) => {
                let mut bad = f;
                let n = bad.len();
                bad[i % n] = *v;
                Some(case.lp.step(t, &bad))
            }
            Period::Time(v) => Some(case.lp.step(*v, &f)),
            Period::Velocity(i, v) => match case.lp.command(t, &f) {
                Ok(out) => {
                    let mut bad = out.v_wc;
                    bad[*i] = *v;
                    // Commanded, not yet committed: what a refused commit must leave.
                    let before = case.lp.clone();
                    match case.lp.commit(&bad) {
                        Err(e) => {
                            one_line("commit", &e)?;
                            prop_assert!(refused(&e), "{e}");
                            SEEN.add(REFUSED);
                            twin = before;
                            twin.commit(&out.v_wc).map_err(fail)?;
                            case.lp.commit(&out.v_wc).map_err(fail)?;
                            case.move_plant(&out.v_wc);
                        }
                        Ok(()) => {
                            // A finite odd velocity: the robot executed it.
                            prop_assert!(v.is_finite());
                            SEEN.add(ACCEPTED_ODD);
                            twin = case.lp.clone();
                            case.move_plant(&bad);
                        }
                    }
                    continue;
                }
                Err(e) => Some(Err(e)),
            },
            Period::Goal(entry) => {
                let mut goal = new_goal();
                if let Some((i, v)) = entry {
                    match i % 12 {
                        j @ 0..9 => goal.r[(j / 3, j % 3)] = *v,
                        j => goal.p[j - 9] = *v,
                    }
                }
                match case.lp.set_goal(goal) {
                    Ok(()) => {
                        SEEN.add(ACCEPTED_ODD);
                        twin = case.lp.clone();
                        None
                    }
                    Err(e) => Some(Err(e)),
                }
            }
            Period::CommitFirst => match case.lp.commit(&Twist::zeros()) {
                Ok(()) => return Err(TestCaseError::fail("a commit before command was taken")),
                Err(e) => Some(Err(e)),
            },
            Period::CommandTwice => match case.lp.command(t, &f) {
                Ok(out) => {
                    let before = case.lp.clone();
                    let e = case.lp.command(t + DT, &f).err().ok_or_else(|| {
                        TestCaseError::fail("a second command before commit was taken")
                    })?;
                    one_line("command twice", &e)?;
                    prop_assert!(matches!(e, ControllerError::OutOfOrder { .. }), "{e}");
                    SEEN.add(REFUSED);
                    twin = before;
                    twin.commit(&out.v_wc).map_err(fail)?;
                    case.lp.commit(&out.v_wc).map_err(fail)?;
                    case.move_plant(&out.v_wc);
                    continue;
                }
                Err(e) => Some(Err(e)),
            },
        };
        if let Some(result) = hostile {
            match result {
                Ok(out) => {
                    // An odd but finite image (or a time ahead) was accepted.
                    prop_assert!(finite(&out), "{out:?}");
                    SEEN.add(ACCEPTED_ODD);
                    twin = case.lp.clone();
                    case.move_plant(&out.v_wc);
                    continue;
                }
                Err(e) => {
                    one_line("hostile period", &e)?;
                    if refused(&e) {
                        SEEN.add(REFUSED);
                    } else {
                        SEEN.add(FAILED);
                        case.lp.law_mut().reset();
                        let after = case.lp.step(t, &f);
                        if let Err(e) = &after {
                            one_line("after reset", e)?;
                        }
                        return Ok(());
                    }
                }
            }
        }
        let (a, b) = (case.lp.step(t, &f), twin.step(t, &f));
        match (&a, &b) {
            (Ok(a), Ok(b)) => {
                prop_assert!(finite(a), "{a:?}");
                prop_assert_eq!(
                    a.v_wc.map(f64::to_bits),
                    b.v_wc.map(f64::to_bits),
                    "a refused call changed the loop (period {})",
                    k
                );
                SEEN.add(GOOD);
                case.move_plant(&a.v_wc);
            }
            (Err(a), Err(b)) => {
                one_line("good period", a)?;
                prop_assert_eq!(a.to_string(), b.to_string());
                if refused(a) {
                    // A time ahead accepted earlier makes good times refused: that is all.
                    SEEN.add(REFUSED);
                    continue;
                }
                SEEN.add(FAILED);
                return Ok(());
            }
            _ => {
                return Err(TestCaseError::fail(format!(
                    "period {k}: {a:?} against {b:?} without the refused call"
                )));
            }
        }
    }
    Ok(())
}

fn new_case<L: ControlLaw>(law: L, planned: bool) -> Case<L> {
    let lp = VisualFeedbackLoop::new(
        camera(),
        VisualMotionObserver::new(g_co0()),
        reference(planned),
        law,
        DT,
    )
    .unwrap();
    Case { lp, g_co: g_co0() }
}

#[test]
fn hostile_images_times_velocities_and_call_orders_never_panic() {
    let mut runner = pvfc_tests::seeded_runner("PVFC_HOSTILE", 32, 22);
    let strategy = (
        any::<bool>(),
        any::<bool>(),
        prop::collection::vec(period(), 1..60),
    );
    let result = runner.run(&strategy, |(rhc, planned, periods)| {
        if rhc {
            let law = RecedingHorizonController::new(Settings::new(0.04, DT), &weights()).unwrap();
            check(new_case(law, planned), &periods)
        } else {
            let law = PassivityController::from_weights(&weights()).unwrap();
            check(new_case(law, planned), &periods)
        }
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    SEEN.assert_all_reached([
        "good periods",
        "refused calls",
        "accepted odd images",
        "failures",
    ]);
}

/// The paper's planner configuration with each value replaced at random.
fn planner_config() -> impl Strategy<Value = PlannerConfig> {
    let reals = prop::collection::vec(prop::option::weighted(0.08, number()), 10);
    let steps = prop::option::weighted(0.4, prop::sample::select(vec![0_usize, 1, 1, 2]));
    (reals, steps, any::<bool>()).prop_map(|(r, steps, hybrid)| {
        let mut c = PlannerConfig::paper_simulation();
        let real = |i: usize, d: f64| r[i].unwrap_or(d);
        c.k_cd = real(0, c.k_cd);
        c.kappa = real(1, c.kappa);
        c.gains = Gains::Uniform(real(2, 0.1));
        c.rtol = real(3, c.rtol);
        c.atol = real(4, c.atol);
        c.converged_phi = real(5, c.converged_phi);
        c.stall_rate = real(6, c.stall_rate);
        c.pose_weight = real(7, c.pose_weight);
        c.max_linear_speed = r[8];
        c.max_angular_speed = r[9];
        c.max_steps_per_advance = steps.unwrap_or(c.max_steps_per_advance);
        if hybrid {
            c.mode = PlannerMode::Hybrid;
        }
        c
    })
}

/// The paper's start pose with one position component replaced, or as it is.
fn start_pose() -> impl Strategy<Value = Pose> {
    prop::option::weighted(0.2, (0..3_usize, number())).prop_map(|change| {
        let mut g = g_co0();
        if let Some((i, v)) = change {
            g.p[i] = v;
        }
        g
    })
}

/// A period's `dt`: mostly the control period, sometimes a hostile value. Not a huge one: a
/// period of 1e300 s is refused only after `max_steps_per_advance` steps (about 1 s at the
/// default 200 000), which would make the test long without reaching another path.
fn planner_dt() -> impl Strategy<Value = f64> {
    let hostile = prop::sample::select(vec![
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        -1.0,
        -0.0,
        0.0,
        1e-300,
        0.5,
    ]);
    prop_oneof![4 => Just(DT), 1 => hostile]
}

/// What the planner cases did: planners built, advances that returned a report, periods
/// refused, failures.
static PLANNER_SEEN: Outcomes<4> = Outcomes::new();
const PLANNER_BUILT: usize = 0;
const REPORTED: usize = 1;
const PERIOD_REFUSED: usize = 2;
const PLANNER_FAILED: usize = 3;

fn planner_refused(e: &PlannerError) -> bool {
    matches!(e, PlannerError::Parameter { field: "dt", .. })
}

fn check_planner(config: PlannerConfig, start: Pose, dts: &[f64]) -> Result<(), TestCaseError> {
    let mut planner = match Planner::new(camera(), start, g_cd_f(), config) {
        Ok(planner) => planner,
        Err(e) => return one_line("Planner::new", &e),
    };
    PLANNER_SEEN.add(PLANNER_BUILT);
    let mut twin = planner.clone();
    let mut failed = false;
    for &dt in dts {
        match planner.advance(dt) {
            Ok(report) => {
                PLANNER_SEEN.add(REPORTED);
                prop_assert!(
                    report.phi.is_finite() && report.velocity.iter().all(|v| v.is_finite()),
                    "{report:?}"
                );
                if !failed {
                    // The twin, which saw no refused period, agrees to the bit.
                    let expected = twin.advance(dt).map_err(|e| {
                        TestCaseError::fail(format!(
                            "the twin failed where the planner did not: {e}"
                        ))
                    })?;
                    prop_assert_eq!(format!("{report:?}"), format!("{expected:?}"));
                }
            }
            Err(e) => {
                one_line("advance", &e)?;
                if planner_refused(&e) {
                    PLANNER_SEEN.add(PERIOD_REFUSED);
                } else {
                    // A failure: the planner may stay failed, but must not panic later.
                    PLANNER_SEEN.add(PLANNER_FAILED);
                    failed = true;
                }
            }
        }
    }
    Ok(())
}

#[test]
fn hostile_planner_configurations_poses_and_periods_never_panic() {
    let mut runner = pvfc_tests::seeded_runner("PVFC_HOSTILE", 64, 22);
    let strategy = (
        planner_config(),
        start_pose(),
        prop::collection::vec(planner_dt(), 1..40),
    );
    if let Err(e) = runner.run(&strategy, |(config, start, dts)| {
        check_planner(config, start, &dts)
    }) {
        panic!("{e}");
    }
    PLANNER_SEEN.assert_all_reached(["planners built", "reports", "periods refused", "failures"]);
}
