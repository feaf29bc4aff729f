//! C/GMRES on the linear-quadratic model exported through the kernel pipeline
//! (`pvfc::kernels::lq::Lq`), checked against the exact discrete Riccati solution of the same
//! Euler-discretised problem, plus the solver's settings, error and breakdown handling.
//!
//! Why the Riccati comparison has an exact error bound: for this problem `F(U)` is
//! `(1/dtau)` times the gradient of the discretised cost (the single-shooting costate
//! recursion is exactly the adjoint of the Euler map), so `F` is affine in `U` with the
//! symmetric Jacobian `F_U = r I + G^T W G`, `W >= 0`. Hence `F_U >= r I` and
//! `|U - U*| <= |F(U)| / r` for any `U`, with `U*` the Riccati optimum.

mod cgmres_common;

use cgmres_common::{
    BOTH, LQ_P, SCHEMES, dist, lq_loop_inputs, lq_riccati, lq_settings as settings, plant,
};
use pvfc::cgmres::{Cgmres, JacobianPoint, SettingValue, Settings, Shooting, SolverError};
use pvfc::kernels::lq::Lq;
use pvfc::kernels::{Domain, Num, ParameterError, StateError};

type LqSolver = Cgmres<Lq, 2, 1, 5>;

/// Rounding allowance of the residual and Riccati evaluations: terms of size <= 10 over at
/// most 40 stages in double precision give errors of a few 1e-15; 1e-13 leaves a margin.
const ROUNDING: f64 = 1e-13;

#[test]
fn newton_solution_matches_discrete_riccati() {
    let x0 = [1.0, -0.5];
    for shooting in BOTH {
        for n in [1, 10, 40] {
            let tf = 1.5;
            let mut solver = LqSolver::new(settings(shooting, n, tf, 0.0, 0.01), LQ_P).unwrap();
            let report = solver.initialize(0.0, &x0).unwrap();
            assert!(report.residual <= 1e-12, "{report:?}");
            let ustar = lq_riccati(&LQ_P, &x0, tf / n as f64, n);
            let err = dist(solver.solution().as_flattened(), &ustar);
            let bound = (report.residual + ROUNDING) / LQ_P[2];
            assert!(err <= bound, "n = {n}: |U - U*| = {err:e} > {bound:e}");
            // The optimum is far from zero, so the comparison is not vacuous.
            assert!(ustar[0].abs() > 0.1);
        }
    }
}

/// Closed loop (plant = the model's own `f`, RK4): after every update, the predicted
/// iterate at the next sampling instant is within `|F| / r` of the exact optimum there.
#[test]
fn continuation_stays_within_the_riccati_bound() {
    let n = 20;
    let dt = 0.01;
    for (shooting, jacobian_at, products) in SCHEMES {
        for alpha in [0.0, 2.0] {
            let mut s = settings(shooting, n, 1.0, alpha, dt);
            s.jacobian_at = jacobian_at;
            s.products = products;
            let mut solver = LqSolver::new(s, LQ_P).unwrap();
            let mut x = [1.0, 0.0];
            for k in 0..300 {
                let t = k as f64 * dt;
                solver.update(t, &x).unwrap();
                x = plant::<Lq, 2, 1, 5>(&x, solver.u0(), &LQ_P, dt, 4);
                let f = solver.optimality_at(t + dt, &x).unwrap();
                let ustar = lq_riccati(&LQ_P, &x, solver.horizon(t + dt) / n as f64, n);
                let err = dist(solver.solution().as_flattened(), &ustar);
                let bound = (f + ROUNDING) / LQ_P[2];
                assert!(
                    err <= bound,
                    "{shooting:?} {jacobian_at:?} {products:?} alpha {alpha} t {t}: {err:e} > {bound:e}"
                );
            }
        }
    }
}

/// The two places for single shooting's Jacobian products differ only where `F_U` depends
/// on the state or time. For this problem with a fixed horizon it depends on neither (`F`
/// is affine in `U`, and the horizon, hence `dtau`, is constant), so both schemes compute
/// the same update and may differ only by rounding: each forward difference carries about
/// `eps |F| / h` ~ 2e-16 * 10 / 1e-6 = 2e-9 of it, which GMRES scales by at most
/// `1 / r = 10` (`F_U >= r I`) into `dU`, and `U` moves by `dt dU`. Over 300 updates that
/// is at most 300 * 0.01 * 2e-8 = 6e-8 even without the loop's contraction; 1e-6 is the
/// bound. (With a growing horizon the schemes differ at first order in `h`.)
#[test]
fn jacobian_points_agree_where_the_jacobian_is_constant() {
    let dt = 0.01;
    let run = |jacobian_at| {
        let mut s = settings(Shooting::Single, 20, 1.0, 0.0, dt);
        s.jacobian_at = jacobian_at;
        lq_loop_inputs(s)
    };
    let (current, shifted) = (run(JacobianPoint::Current), run(JacobianPoint::Shifted));
    let worst = current
        .iter()
        .zip(&shifted)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-6, "largest input difference {worst:e}");
    // The inputs are of order one, so the comparison is not vacuous.
    assert!(current.iter().any(|u| u.abs() > 0.1));
}

/// With `zeta = 1/dt` the continuation removes the residual within a period, and what is
/// left after the plant moves is the zero-order-hold error of the period, `O(dt^2)`.
/// Halving `dt` must divide the largest residual by about 4; a first-order (or broken)
/// scheme would give 2 or less. The threshold 3 sits between the two orders.
#[test]
fn continuation_error_is_second_order_in_the_period() {
    for shooting in BOTH {
        let mut peaks = [0.0; 2];
        for (peak, dt) in peaks.iter_mut().zip([0.01, 0.005]) {
            let mut solver = LqSolver::new(settings(shooting, 20, 1.0, 2.0, dt), LQ_P).unwrap();
            let mut x = [1.0, 0.0];
            for k in 0..(2.0 / dt) as usize {
                let t = k as f64 * dt;
                solver.update(t, &x).unwrap();
                x = plant::<Lq, 2, 1, 5>(&x, solver.u0(), &LQ_P, dt, 4);
                let f = solver.optimality_at(t + dt, &x).unwrap();
                *peak = f64::max(*peak, f);
            }
        }
        let ratio = peaks[0] / peaks[1];
        assert!(ratio > 3.0, "{shooting:?}: peaks {peaks:?}, ratio {ratio}");
    }
}

/// Changing weights between updates: the continuation moves to the new optimum. Run A uses
/// the new weights throughout; run B switches to them at 0.5 s. After the switch B's
/// residual must come back within the range A shows over its whole run (A's own start-up
/// transient included): with `zeta dt = 1` a residual jump is cancelled within a period or
/// two, leaving only the `O(dt^2)` hold error both runs share.
#[test]
fn parameter_change_is_tracked() {
    let dt = 0.01;
    let new_p = [4.0, 1.0, 0.05, 1.0, 1.0];
    for shooting in BOTH {
        let run = |switch_at: Option<usize>| {
            let p0 = if switch_at.is_some() { LQ_P } else { new_p };
            let mut solver = LqSolver::new(settings(shooting, 10, 1.0, 0.0, dt), p0).unwrap();
            let mut x = [1.0, 0.0];
            let mut residuals = Vec::new();
            for k in 0..100 {
                if Some(k) == switch_at {
                    solver.set_params(&new_p).unwrap();
                }
                let t = k as f64 * dt;
                solver.update(t, &x).unwrap();
                x = plant::<Lq, 2, 1, 5>(&x, solver.u0(), &new_p, dt, 4);
                residuals.push(solver.optimality_at(t + dt, &x).unwrap());
            }
            (solver, x, residuals)
        };
        let (_, _, res_a) = run(None);
        let (mut solver, x, res_b) = run(Some(50));
        let worst_a = res_a.iter().copied().fold(0.0, f64::max);
        let late_b = res_b[75..].iter().copied().fold(0.0, f64::max);
        assert!(late_b <= worst_a, "{late_b:e} > {worst_a:e}");
        // And B's iterate is within the exact bound of the new optimum.
        let f = solver.optimality_at(1.0, &x).unwrap();
        let ustar = lq_riccati(&new_p, &x, 0.1, 10);
        let err = dist(solver.solution().as_flattened(), &ustar);
        assert!(err <= (f + ROUNDING) / new_p[2], "{err:e}, |F| = {f:e}");
        assert!(solver.set_params(&[f64::NAN; 5]).is_err());
        assert_eq!(solver.params(), &new_p);
    }
}

/// At the exact equilibrium the residual, the right-hand side and every Krylov vector are
/// exactly zero: the update must return exactly zero input, not 0/0.
#[test]
fn exact_equilibrium_gives_exactly_zero_input() {
    for shooting in BOTH {
        let mut solver = LqSolver::new(settings(shooting, 10, 1.0, 1.0, 0.01), LQ_P).unwrap();
        for k in 0..100 {
            let st = solver.update(k as f64 * 0.01, &[0.0, 0.0]).unwrap();
            assert_eq!(st.optimality, 0.0);
            assert_eq!(st.gmres_iterations, 0);
            assert_eq!(solver.u0(), &[0.0]);
        }
    }
}

#[test]
fn settings_are_validated_with_field_and_value() {
    let good = Settings::new(1.0, 0.01);
    assert!(good.validate().is_ok());
    let cases: Vec<(&str, Settings, f64)> = vec![
        ("n", Settings { n: 0, ..good }, 0.0),
        ("tf", Settings { tf: 0.0, ..good }, 0.0),
        (
            "tf",
            Settings {
                tf: f64::INFINITY,
                ..good
            },
            f64::INFINITY,
        ),
        (
            "alpha",
            Settings {
                alpha: -1.0,
                ..good
            },
            -1.0,
        ),
        ("dt", Settings { dt: -0.5, ..good }, -0.5),
        ("zeta", Settings { zeta: 0.0, ..good }, 0.0),
        ("h", Settings { h: 0.0, ..good }, 0.0),
        ("kmax", Settings { kmax: 0, ..good }, 0.0),
        (
            "gmres_rtol",
            Settings {
                gmres_rtol: 1.0,
                ..good
            },
            1.0,
        ),
        (
            "gmres_rtol",
            Settings {
                gmres_rtol: -1e-9,
                ..good
            },
            -1e-9,
        ),
        (
            "init_tol",
            Settings {
                init_tol: -1e-3,
                ..good
            },
            -1e-3,
        ),
        (
            "init_max_iter",
            Settings {
                init_max_iter: 0,
                ..good
            },
            0.0,
        ),
        (
            "init_kmax",
            Settings {
                init_kmax: 0,
                ..good
            },
            0.0,
        ),
        (
            "divergence_bound",
            Settings {
                divergence_bound: 0.0,
                ..good
            },
            0.0,
        ),
    ];
    for (field, s, value) in cases {
        let e = s.validate().unwrap_err();
        assert_eq!(e.field, field);
        // Counts as counts, shown to the unit; reals as the library prints numbers.
        let (expected, shown) = match field {
            "n" | "kmax" | "init_max_iter" | "init_kmax" => (
                SettingValue::Count(value as usize),
                (value as usize).to_string(),
            ),
            _ => (SettingValue::Real(value), Num(value).to_string()),
        };
        assert_eq!(e.value, expected);
        let msg = e.to_string();
        assert!(msg.contains(field) && msg.contains(&shown), "{msg}");
        match LqSolver::new(s, LQ_P) {
            Err(SolverError::InvalidSettings(e2)) => assert_eq!(e2, e),
            other => panic!("{field}: {other:?}"),
        }
    }
    // A horizon whose workspace cannot be counted is an error, not a panic.
    let huge = Settings {
        n: usize::MAX / 2,
        ..good
    };
    match LqSolver::new(huge, LQ_P) {
        Err(SolverError::Workspace { n, bytes: None, .. }) => assert_eq!(n, usize::MAX / 2),
        other => panic!("{:?}", other.map(|_| ())),
    }
    let nan = Settings {
        h: f64::NAN,
        ..good
    }
    .validate()
    .unwrap_err();
    assert_eq!(nan.field, "h");
    assert!(matches!(nan.value, SettingValue::Real(v) if v.is_nan()));
    // A bad parameter is named by the model: the LQ model's p[1] is its weight `q2`.
    let e = LqSolver::new(good, [1.0, f64::NAN, 1.0, 1.0, 1.0])
        .err()
        .unwrap();
    assert!(matches!(
        e,
        SolverError::InvalidParameter(ParameterError {
            name: "q2",
            index: 1,
            domain: Domain::NonNegative,
            ..
        })
    ));
    assert_eq!(
        e.to_string(),
        "C/GMRES parameter `q2` (p[1]) = NaN: must be finite and >= 0"
    );
    // The derivation's domains: the state weights may be zero, the input weight not, and
    // neither may be negative; a refused change leaves the solver's weights as they were.
    let mut solver = LqSolver::new(good, [0.0, 0.0, 1.0, 0.0, 0.0]).unwrap();
    for (p, name) in [
        ([-1.0, 1.0, 1.0, 1.0, 1.0], "q1"),
        ([1.0, 1.0, 0.0, 1.0, 1.0], "r"),
        ([1.0, 1.0, -1e-300, 1.0, 1.0], "r"),
        ([1.0, 1.0, 1.0, 1.0, -2.0], "s2"),
    ] {
        match LqSolver::new(good, p) {
            Err(SolverError::InvalidParameter(e)) => assert_eq!(e.name, name, "{p:?}"),
            other => panic!("{p:?}: {:?}", other.map(|_| ())),
        }
        let e = solver.set_params(&p).unwrap_err();
        assert!(e.to_string().contains(&format!("`{name}`")), "{e}");
        assert_eq!(solver.params(), &[0.0, 0.0, 1.0, 0.0, 0.0]);
    }
    assert_eq!(
        LqSolver::new(good, [1.0, 1.0, 0.0, 1.0, 1.0])
            .err()
            .unwrap()
            .to_string(),
        "C/GMRES parameter `r` (p[2]) = 0: must be finite and > 0"
    );
}

/// A disturbance that throws the residual past the bound is reported as divergence, the
/// solver then refuses to continue, and `reset` brings back a clean, working solver.
#[test]
fn divergence_is_detected_and_reset_recovers() {
    for shooting in BOTH {
        let mut s = settings(shooting, 10, 1.0, 0.0, 0.01);
        s.divergence_bound = 1.0;
        let mut solver = LqSolver::new(s, LQ_P).unwrap();
        solver.update(0.0, &[0.1, 0.0]).unwrap();
        // |F| here is about p3 * x1 = 2e3, far past the bound of 1.
        match solver.update(0.01, &[1e3, 0.0]) {
            Err(SolverError::Diverged {
                residual, bound, ..
            }) => {
                assert!(residual > bound && bound == 1.0, "{residual}");
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(
            solver.update(0.02, &[0.1, 0.0]),
            Err(SolverError::NeedsReset)
        );
        solver.reset();
        assert!(!solver.is_initialized());
        assert_eq!(solver.solution(), &[[0.0]; 10][..]);
        // After reset the solver behaves exactly like a new one.
        let mut fresh = LqSolver::new(s, LQ_P).unwrap();
        for k in 0..5 {
            let t = 0.02 + k as f64 * 0.01;
            let a = solver.update(t, &[0.1, 0.0]).unwrap();
            let b = fresh.update(t, &[0.1, 0.0]).unwrap();
            assert_eq!(a, b);
            assert_eq!(solver.u0(), fresh.u0());
        }
    }
}

#[test]
fn non_finite_values_are_errors() {
    for shooting in BOTH {
        let mut solver = LqSolver::new(settings(shooting, 10, 1.0, 0.0, 0.01), LQ_P).unwrap();
        solver.update(0.0, &[1.0, 0.0]).unwrap();
        let u_before = solver.solution().to_vec();
        // Bad caller data: rejected without touching the solver.
        let e = solver.update(0.01, &[1.0, f64::NAN]).unwrap_err();
        assert!(
            matches!(
                e,
                SolverError::InvalidState(StateError::NonFinite {
                    component: "velocity",
                    ..
                })
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("velocity = NaN"), "{e}");
        assert!(matches!(
            solver.update(f64::INFINITY, &[1.0, 0.0]),
            Err(SolverError::NonFiniteInput { what: "t", .. })
        ));
        assert_eq!(solver.solution(), &u_before[..]);
        solver.update(0.01, &[1.0, 0.0]).unwrap();
        // A finite state whose prediction overflows: the iteration itself goes non-finite.
        let mut s = settings(shooting, 10, 1.0, 0.0, 0.01);
        s.divergence_bound = f64::INFINITY;
        let mut solver = LqSolver::new(s, LQ_P).unwrap();
        solver.update(0.0, &[1.0, 0.0]).unwrap();
        let e = solver.update(0.01, &[f64::MAX, f64::MAX]).unwrap_err();
        assert!(matches!(e, SolverError::NonFinite { .. }), "{e:?}");
        assert!(solver.u0().iter().all(|u| u.is_finite()));
        assert_eq!(
            solver.update(0.02, &[1.0, 0.0]),
            Err(SolverError::NeedsReset)
        );
    }
}

#[test]
fn failed_initial_solve_names_iterations_and_residual() {
    let mut s = settings(Shooting::Single, 10, 1.0, 0.0, 0.01);
    s.init_tol = 1e-300; // below the rounding floor: unreachable
    s.init_max_iter = 3;
    let mut solver = LqSolver::new(s, LQ_P).unwrap();
    let e = solver.update(0.0, &[1.0, 0.0]).unwrap_err();
    match e {
        SolverError::InitialSolveFailed {
            iterations,
            residual,
            tolerance,
            ..
        } => {
            assert!((1..=3).contains(&iterations));
            assert!(residual > tolerance);
            let msg = e.to_string();
            assert!(msg.contains(&format!("{iterations} iterations")), "{msg}");
            assert!(msg.contains(&format!("{residual:e}")), "{msg}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        solver.update(0.0, &[1.0, 0.0]),
        Err(SolverError::NeedsReset)
    );
}

/// Multiple shooting keeps states and costates as unknowns; changing the weights makes the
/// costate defects jump (the old costates no longer satisfy the new adjoint equations).
/// The defects obey `dE/dt = -zeta E` with `zeta dt = 1`, so the jump is cancelled within a
/// period up to the `O(dt^2)` hold error: five periods later it must be down by far more
/// than the factor 10 asserted (a wrong sign or a missing injection would leave it or grow).
#[test]
fn multiple_shooting_defects_decay_after_a_jump() {
    let dt = 0.01;
    let mut solver = LqSolver::new(settings(Shooting::Multiple, 10, 1.0, 0.0, dt), LQ_P).unwrap();
    let mut x = [1.0, 0.0];
    let mut defects = Vec::new();
    for k in 0..60 {
        if k == 50 {
            solver.set_params(&[4.0, 1.0, 0.05, 5.0, 3.0]).unwrap();
        }
        let st = solver.update(k as f64 * dt, &x).unwrap();
        defects.push(st.defect);
        x = plant::<Lq, 2, 1, 5>(&x, solver.u0(), &LQ_P, dt, 4);
    }
    let (before, jump, after) = (defects[49], defects[50], defects[55]);
    assert!(jump > 10.0 * before, "no jump: {before:e} -> {jump:e}");
    assert!(after < 0.1 * jump, "no decay: {jump:e} -> {after:e}");
}

/// Time must not run backwards; the rejected update leaves the solver as it was, and the
/// next update at a later time continues exactly as if the bad call had not been made.
#[test]
fn an_update_before_the_previous_one_is_rejected() {
    for shooting in BOTH {
        let mut solver = LqSolver::new(settings(shooting, 10, 1.0, 0.0, 0.01), LQ_P).unwrap();
        let mut twin = solver.clone();
        for s in [&mut solver, &mut twin] {
            s.update(0.0, &[1.0, 0.0]).unwrap();
            s.update(0.01, &[1.0, 0.0]).unwrap();
        }
        let e = solver.update(0.005, &[1.0, 0.0]).unwrap_err();
        assert_eq!(
            e,
            SolverError::TimeWentBackwards {
                t: 0.005,
                previous: 0.01
            }
        );
        assert!(e.to_string().contains("t = 0.005 s"), "{e}");
        assert_eq!(
            solver.update(0.02, &[1.0, 0.0]),
            twin.update(0.02, &[1.0, 0.0])
        );
        assert_eq!(solver.u0(), twin.u0());
        // After a reset any time starts afresh.
        solver.reset();
        solver.update(-1.0, &[1.0, 0.0]).unwrap();
    }
}

/// A horizon far too long is refused by its sizes before anything is allocated, not an
/// aborted process (50 million steps: the Krylov basis alone would be 51 x 5e7 doubles, 20
/// GB, and the visual-servo model's 12 inputs make it 245 GB).
#[test]
fn a_workspace_far_too_large_is_refused_before_allocating() {
    use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
    let mut s = Settings::new(1.0, 0.01);
    s.n = 50_000_000;
    let e = Cgmres::<VisualServo, NX, NU, NP>::new(s, [1.0; NP]).unwrap_err();
    match e {
        SolverError::Workspace {
            n: 50_000_000,
            bytes: Some(bytes),
            ..
        } => assert!(bytes > 100_000_000_000, "{bytes}"),
        other => panic!("{other:?}"),
    }
}

/// `refine`'s own arguments are checked before anything runs: a negative or NaN tolerance
/// and zero iterations are refused by name, and the solver goes on as if not asked (zero
/// iterations had reported a failed convergence that never ran and needed a reset).
#[test]
fn refine_refuses_arguments_out_of_range_and_leaves_the_solver_running() {
    let mut solver = LqSolver::new(settings(Shooting::Single, 10, 1.0, 0.0, 0.01), LQ_P).unwrap();
    let x = [0.1, 0.0];
    solver.update(0.0, &x).unwrap();
    let before = solver.clone();
    for (tol, max_iter, name) in [
        (-1.0, 3, "tol"),
        (f64::NAN, 3, "tol"),
        (1e-12, 0, "max_iter"),
    ] {
        match solver.refine(0.0, &x, tol, max_iter) {
            Err(e @ SolverError::InvalidArgument { name: got, .. }) => {
                assert_eq!(got, name);
                assert!(
                    e.to_string()
                        .starts_with(&format!("C/GMRES argument `{name}` = ")),
                    "{e}"
                );
            }
            other => panic!("{tol} {max_iter}: {other:?}"),
        }
        assert_eq!(solver.solution(), before.solution());
        assert!(solver.is_initialized());
    }
    assert!(solver.refine(0.0, &x, 1e-12, 3).is_ok());
    solver.update(0.01, &x).unwrap();
}
