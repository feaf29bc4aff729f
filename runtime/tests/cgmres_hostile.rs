//! Property test: the solver never panics, whatever its settings, parameters, states and
//! times. Every field of `Settings` is drawn from values that break naive code (zero, signs,
//! subnormals, the ends of the range, NaN and the infinities) beside ordinary ones, as are
//! some of the model's parameters, the measured states (a component or a quaternion block at
//! once) and the update times (NaN, going back). Checked: `Cgmres::new` either refuses the
//! settings with a one-line message or builds a solver; an update either returns an error
//! with a one-line message or a status whose figures and inputs are finite; a refused input
//! changes nothing (the next update with good inputs gives the same inputs as a solver that
//! never saw it); and after `reset` a solver that failed answers a good state without a
//! panic (a finite status, or an error with a message where the settings or parameters
//! make the initial solve fail again).
//! 48 seeded cases by default; `PVFC_HOSTILE_CASES=2000 PVFC_HOSTILE_SEED=7` runs a longer
//! hunt.

mod cgmres_common;

use cgmres_common::{P_SIM, sim_initial_state};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use pvfc::cgmres::{Cgmres, JacobianPoint, Products, Settings, Shooting, SolverError, StartMethod};
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
use pvfc_tests::{HOSTILE_NUMBERS, Outcomes, one_line};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;

/// What the cases did: settings refused, solvers built, updates that returned a status,
/// inputs refused, failures (then reset). The test asserts that each occurred, so the
/// strategies reach every path.
static SEEN: Outcomes<5> = Outcomes::new();
const REFUSED_SETTINGS: usize = 0;
const BUILT: usize = 1;
const UPDATED: usize = 2;
const REFUSED_INPUT: usize = 3;
const FAILED: usize = 4;

/// Numbers that break naive code, beside a few ordinary ones.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => prop::sample::select(HOSTILE_NUMBERS.to_vec()),
        2 => prop::sample::select(vec![1e-12, 1e-6, 0.002, 0.04, 0.5, 1.0, 10.0, 500.0]),
    ]
}

/// A count: zero, small, ordinary or far beyond the horizon's dimension.
fn count() -> impl Strategy<Value = usize> {
    prop::sample::select(vec![0, 1, 2, 3, 10, 100])
}

/// Settings with every field either its default or a drawn value.
fn settings() -> impl Strategy<Value = Settings> {
    let reals = prop::collection::vec(prop::option::weighted(0.1, number()), 8);
    let counts = prop::collection::vec(prop::option::weighted(0.1, count()), 4);
    let choices = prop::collection::vec(any::<bool>(), 6);
    (reals, counts, choices).prop_map(|(r, c, b)| {
        let mut s = Settings::new(0.04, 0.002);
        let real = |i: usize, d: f64| r[i].unwrap_or(d);
        s.tf = real(0, s.tf);
        s.dt = real(1, s.dt);
        s.alpha = real(2, s.alpha);
        s.zeta = real(3, s.zeta);
        s.h = real(4, s.h);
        s.gmres_rtol = real(5, s.gmres_rtol);
        s.init_tol = real(6, s.init_tol);
        s.divergence_bound = real(7, s.divergence_bound);
        // At most 20 stages, so that a case stays short in a debug build.
        s.n = c[0].map_or(s.n, |n| n.min(20));
        s.kmax = c[1].unwrap_or(s.kmax);
        s.init_max_iter = c[2].unwrap_or(s.init_max_iter);
        s.init_kmax = c[3].unwrap_or(s.init_kmax);
        s.shooting = if b[0] {
            Shooting::Multiple
        } else {
            Shooting::Single
        };
        s.jacobian_at = if b[1] {
            JacobianPoint::Shifted
        } else {
            JacobianPoint::Current
        };
        s.products = if b[2] {
            Products::Exact
        } else {
            Products::ForwardDifference
        };
        s.start = if b[3] {
            StartMethod::Newton
        } else {
            StartMethod::Minimize
        };
        s.newton_line_search = b[4];
        s.accept_saddle = b[5];
        s
    })
}

/// The paper's weights with up to two of them replaced.
fn parameters() -> impl Strategy<Value = [f64; NP]> {
    prop::collection::vec((0..NP, number()), 0..=2).prop_map(|changes| {
        let mut p = *P_SIM;
        for (i, v) in changes {
            p[i] = v;
        }
        p
    })
}

/// A hostile change of a measured state.
#[derive(Clone, Debug)]
enum StateChange {
    /// One component replaced.
    Component(usize, f64),
    /// A quaternion block (1: q_ec, 2: q_ee) scaled.
    Quaternion(usize, f64),
}

/// One period of the closed loop: the state's change (if any) and the time's.
#[derive(Clone, Debug)]
struct Period {
    state: Option<StateChange>,
    /// `Some(t)` replaces the period's time.
    time: Option<f64>,
}

fn period() -> impl Strategy<Value = Period> {
    let state = prop_oneof![
        (0..NX, number()).prop_map(|(i, v)| StateChange::Component(i, v)),
        (1..=2_usize, number()).prop_map(|(b, s)| StateChange::Quaternion(b, s)),
    ];
    (
        prop::option::weighted(0.1, state),
        prop::option::weighted(0.05, number()),
    )
        .prop_map(|(state, time)| Period { state, time })
}

fn apply(x: &[f64; NX], change: &StateChange) -> [f64; NX] {
    let mut y = *x;
    match *change {
        StateChange::Component(i, v) => y[i] = v,
        StateChange::Quaternion(b, s) => {
            let at = if b == 1 { 3 } else { 10 };
            y[at..at + 4].iter_mut().for_each(|q| *q *= s);
        }
    }
    y
}

/// One Euler step of the plant over `dt` with the model's own `f`.
fn plant(x: &[f64; NX], u: &[f64; NU], dt: f64) -> [f64; NX] {
    let mut dx = [0.0; NX];
    pvfc::kernels::visual_servo::f(x, u, &P_SIM, &mut dx);
    core::array::from_fn(|i| x[i] + dt * dx[i])
}

/// Whether an update refused its inputs (which leaves the solver as it was) rather than
/// failing (which leaves it asking for a reset).
fn refused(e: &SolverError) -> bool {
    matches!(
        e,
        SolverError::NonFiniteInput { .. }
            | SolverError::TimeWentBackwards { .. }
            | SolverError::InvalidState(_)
    )
}

fn finite_inputs(solver: &VsSolver) -> Result<(), TestCaseError> {
    prop_assert!(
        solver.u0().iter().all(|v| v.is_finite()),
        "{:?}",
        solver.u0()
    );
    Ok(())
}

fn check(s: Settings, p: [f64; NP], periods: &[Period]) -> Result<(), TestCaseError> {
    let mut solver = match VsSolver::new(s, p) {
        Ok(solver) => solver,
        Err(e) => {
            SEEN.add(REFUSED_SETTINGS);
            return one_line("Cgmres::new", &e);
        }
    };
    SEEN.add(BUILT);
    // A twin that sees only the inputs the solver accepted: a refused input must leave the
    // solver exactly as it was.
    let mut twin = solver.clone();
    let mut x = sim_initial_state();
    let mut failed = false;
    for (k, period) in periods.iter().enumerate() {
        let t = k as f64 * s.dt;
        if period.state.is_some() || period.time.is_some() {
            let xh = period.state.as_ref().map_or(x, |c| apply(&x, c));
            let th = period.time.unwrap_or(t);
            match solver.update(th, &xh) {
                Ok(status) => {
                    SEEN.add(UPDATED);
                    // Accepted after all (finite and in range): the twin takes it too.
                    prop_assert!(status.optimality.is_finite(), "{status:?}");
                    finite_inputs(&solver)?;
                    twin = solver.clone();
                    x = plant(&xh, solver.u0(), s.dt);
                    if !x.iter().all(|v| v.is_finite()) {
                        break;
                    }
                    continue;
                }
                Err(e) => {
                    one_line("update (hostile input)", &e)?;
                    SEEN.add(if refused(&e) { REFUSED_INPUT } else { FAILED });
                    if !refused(&e) {
                        // A failure on inputs it accepted: the twin fails alike.
                        twin = solver.clone();
                    }
                }
            }
        }
        let result = solver.update(t, &x);
        let expected = twin.update(t, &x);
        match (&result, &expected) {
            (Ok(a), Ok(b)) => {
                SEEN.add(UPDATED);
                prop_assert!(a.optimality.is_finite(), "{a:?}");
                finite_inputs(&solver)?;
                prop_assert_eq!(
                    solver.u0().map(f64::to_bits),
                    twin.u0().map(f64::to_bits),
                    "a refused input changed the solver (period {})",
                    k
                );
                prop_assert_eq!(format!("{a:?}"), format!("{b:?}"));
            }
            (Err(a), Err(b)) => {
                one_line("update", a)?;
                prop_assert_eq!(a.to_string(), b.to_string());
                SEEN.add(if refused(a) { REFUSED_INPUT } else { FAILED });
                if !refused(a) {
                    failed = true;
                    break;
                }
                continue;
            }
            _ => {
                return Err(TestCaseError::fail(format!(
                    "period {k}: {result:?} against {expected:?} without the refused input"
                )));
            }
        }
        x = plant(&x, solver.u0(), s.dt);
        if !x.iter().all(|v| v.is_finite()) {
            break;
        }
    }
    if failed {
        // After a failure and a reset the solver starts again from a good state: an error
        // with a message or a finite status, never a panic.
        solver.reset();
        match solver.update(0.0, &sim_initial_state()) {
            Ok(status) => {
                prop_assert!(status.optimality.is_finite(), "{status:?}");
                finite_inputs(&solver)?;
            }
            Err(e) => one_line("update after reset", &e)?,
        }
    }
    Ok(())
}

#[test]
fn hostile_settings_parameters_states_and_times_never_panic() {
    let mut runner = pvfc_tests::seeded_runner("PVFC_HOSTILE", 48, 22);
    let strategy = (
        settings(),
        parameters(),
        prop::collection::vec(period(), 1..40),
    );
    if let Err(e) = runner.run(&strategy, |(s, p, periods)| check(s, p, &periods)) {
        panic!("{e}");
    }
    SEEN.assert_all_reached([
        "settings refused",
        "solvers built",
        "statuses",
        "inputs refused",
        "failures",
    ]);
}

/// Krylov sizes beyond the number of unknowns (`N NU` = 120 here) are capped there, as
/// their documentation says, in every start and in the updates: `usize::MAX` runs exactly
/// the solver of the cap, bit for bit. (The minimising start's conjugate-gradient budget,
/// 20 times `init_kmax`, overflowed and panicked in debug builds before the cap.)
#[test]
fn krylov_sizes_beyond_the_unknowns_are_capped_there() {
    let run = |kmax: usize, start: StartMethod| -> Vec<u64> {
        let mut s = Settings::new(0.04, 0.002);
        s.start = start;
        (s.kmax, s.init_kmax) = (kmax, kmax);
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        let mut x = sim_initial_state();
        let mut bits = Vec::new();
        for k in 0..20 {
            solver.update(k as f64 * 0.002, &x).unwrap();
            let u = *solver.u0();
            bits.extend(u.iter().map(|v| v.to_bits()));
            x = plant(&x, &u, 0.002);
        }
        bits
    };
    for start in [StartMethod::Minimize, StartMethod::Newton] {
        assert_eq!(run(usize::MAX, start), run(10 * NU, start), "{start:?}");
    }
}

/// `u0` is the input of the last successful update, zero before the first: a first update
/// whose initial solve converges but whose step then fails (here every residual is above
/// `divergence_bound`) leaves it zero, not the initial solve's input, in both shootings,
/// where the same first update under the usual bound gives a nonzero input.
#[test]
fn a_first_update_that_fails_after_its_initial_solve_leaves_u0_zero() {
    for shooting in [Shooting::Single, Shooting::Multiple] {
        let mut s = Settings::new(0.04, 0.002);
        s.shooting = shooting;
        s.divergence_bound = 1e-300;
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        let x = sim_initial_state();
        let e = solver.update(0.0, &x).unwrap_err();
        assert!(matches!(e, SolverError::Diverged { .. }), "{e}");
        let start = solver
            .start_report()
            .expect("the initial solve itself converged");
        assert!(start.is_minimum, "{shooting:?}");
        assert_eq!(solver.u0(), &[0.0; NU], "{shooting:?}");

        s.divergence_bound = 1e6;
        let mut good = VsSolver::new(s, *P_SIM).unwrap();
        good.update(0.0, &x).unwrap();
        assert!(good.u0().iter().any(|v| *v != 0.0), "{shooting:?}");
    }
}

/// Settings whose workspace is above `MAX_WORKSPACE_BYTES` (1 GiB) are refused by the
/// constructor, naming the sizes and the bytes, where `n = 100000` used to zero-fill some
/// 1.3 GB; a count past what a `usize` holds is refused the same way; the paper's sizes
/// are far inside.
#[test]
fn a_workspace_above_the_limit_is_refused_by_its_sizes() {
    use pvfc::cgmres::MAX_WORKSPACE_BYTES;
    let mut s = Settings::new(0.04, 0.002);
    let paper = s.workspace_bytes(
        NX,
        NU,
        <VisualServo as pvfc::kernels::OcpModel<NX, NU, NP>>::NH,
    );
    assert!(paper.is_some_and(|b| b < 256 * 1024), "{paper:?}");
    s.n = 100_000;
    let e = VsSolver::new(s, *P_SIM).unwrap_err();
    let SolverError::Workspace {
        bytes: Some(bytes), ..
    } = e
    else {
        panic!("{e}");
    };
    assert!(
        bytes > MAX_WORKSPACE_BYTES && bytes < 2 * MAX_WORKSPACE_BYTES,
        "{bytes}"
    );
    assert_eq!(
        e.to_string(),
        format!(
            "invalid C/GMRES settings `n` = 100000, `kmax` = 10, `init_kmax` = 50: the \
             workspace would take {bytes} bytes, above the limit of 1073741824 bytes (1 GiB, \
             MAX_WORKSPACE_BYTES): reduce n, or kmax and init_kmax"
        )
    );
    (s.n, s.kmax) = (usize::MAX / 12, usize::MAX);
    let e = VsSolver::new(s, *P_SIM).unwrap_err();
    assert!(
        matches!(e, SolverError::Workspace { bytes: None, .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains("more bytes than a usize counts"),
        "{e}"
    );
}

/// A finite state far outside the model's range passes the state check and fails in the
/// solve: the failure's message names the state's largest component, so that a sensor's
/// glitch (a position of 1e20 m, a jump to 1e5 m) is seen as the cause. Measured with the
/// paper's settings: the first update at 1e20 m fails its initial solve, a later update at
/// 1e5 m exceeds the divergence bound, one at 1e200 m overflows.
#[test]
fn a_failure_at_a_state_far_outside_the_models_range_names_its_largest_component() {
    let s = Settings::new(0.04, 0.002);
    let x = sim_initial_state();
    let at = |v: f64| {
        let mut y = x;
        y[0] = -v;
        y
    };
    let mut first = VsSolver::new(s, *P_SIM).unwrap();
    let e = first.update(0.0, &at(1e20)).unwrap_err();
    assert!(matches!(e, SolverError::InitialSolveFailed { .. }), "{e}");
    assert!(
        e.to_string()
            .ends_with("; the state's largest component is p_ec[0] = -1e20"),
        "{e}"
    );
    for (v, shown) in [(1e5, "-100000"), (1e200, "-1e200")] {
        let mut later = VsSolver::new(s, *P_SIM).unwrap();
        later.update(0.0, &x).unwrap();
        let e = later.update(0.002, &at(v)).unwrap_err();
        assert!(
            matches!(
                e,
                SolverError::Diverged { .. } | SolverError::NonFinite { .. }
            ),
            "{e}"
        );
        let tail = format!("; the state's largest component is p_ec[0] = {shown}");
        assert!(e.to_string().ends_with(&tail), "{e}");
    }
}
