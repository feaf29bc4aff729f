//! C/GMRES on the visual-servo prediction model (`pvfc::kernels::visual_servo::VisualServo`,
//! docs/notes/model.md) from the paper's initial states, closed around a plant
//! that integrates the model's own `f` with the applied `u_0`.
//!
//! "The residual stays small" is checked three ways that do not depend on tuned numbers:
//! the residual is a small fraction of the residual of doing nothing (`U = 0`), it shrinks
//! like `dt^2` when the period is halved (the order of the zero-order-hold error the
//! continuation leaves), and a Newton re-solve started from the continuation's `U` converges
//! to rounding level in a few undamped steps, i.e. the iterate sits in the quadratic
//! convergence basin of the true optimum.

mod cgmres_common;

use cgmres_common::{BOTH, P_EXP, P_SIM, SCHEMES, plant, sim_initial_state, single_shooting};
use pvfc::cgmres::{Cgmres, Settings, SolverError, StartMethod};
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;

/// Experiment start: `p_co = (0.2, 0, -1.3)`, `R_co = rot_y(pi/12)`, `p_cd = (0.03, 0, -0.6)`,
/// `R_cd = I`, so `p_ec = (0.17, 0, -0.7)` and `q_ec = (cos(pi/24), 0, sin(pi/24), 0)`.
fn exp_initial_state() -> [f64; NX] {
    let a = core::f64::consts::PI / 24.0;
    [
        0.17,
        0.0,
        -0.7,
        a.cos(),
        0.0,
        a.sin(),
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        0.0,
    ]
}

/// `|F(0, x, t)|`, the optimality residual of applying no input, by the tests' own
/// single-shooting sweep: the natural scale of `F` (at the optimum its two terms `2 R u` and
/// `f_u^T lambda` cancel, each being about this large).
fn zero_input_residual(p: &[f64; NP], x: &[f64; NX], dtau: f64, n: usize) -> f64 {
    let (_, f) = single_shooting::<VisualServo, NX, NU, NP>(p, x, dtau, &vec![0.0; n * 12]);
    f.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// Newton from a copy of the continuation's iterate must reach rounding level in at most
/// three full (undamped) steps. Rounding level: `F` is a sum over ~`N` stages of terms of
/// size `scale`, evaluated in `N * NU` components, so its floor is a modest multiple of
/// `eps * scale * sqrt(N * NU)`; 64 covers the per-component operation count.
fn assert_newton_confirms(solver: &VsSolver, t: f64, x: &[f64; NX], scale: f64, what: &str) {
    let n = solver.settings().n;
    let tol = 64.0 * f64::EPSILON * scale * ((n * 12) as f64).sqrt();
    let mut copy = solver.clone();
    let before = copy.optimality_at(t, x).unwrap();
    let report = copy
        .refine(t, x, tol, 3)
        .unwrap_or_else(|e| panic!("{what}: {e} (|F| before {before:e})"));
    assert!(report.residual <= tol, "{what}: {report:?}");
    assert_eq!(report.damped_steps, 0, "{what}: {report:?}");
}

#[test]
fn closed_loop_from_paper_initial_state_tracks_the_optimum() {
    let dt = 0.002;
    for (shooting, jacobian_at, products) in SCHEMES {
        let mut s = Settings::new(0.04, dt);
        s.shooting = shooting;
        s.jacobian_at = jacobian_at;
        s.products = products;
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        let mut x = sim_initial_state();
        for k in 0..1000 {
            let t = k as f64 * dt;
            solver.update(t, &x).unwrap();
            x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, dt, 1);
            let t1 = t + dt;
            let f = solver.optimality_at(t1, &x).unwrap();
            let scale = zero_input_residual(&P_SIM, &x, solver.horizon(t1) / 10.0, 10);
            assert!(
                f < scale,
                "{shooting:?} {jacobian_at:?} {products:?} t {t1}: |F| {f:e} >= |F(U=0)| {scale:e}"
            );
            if [1, 50, 250, 500, 1000].contains(&(k + 1)) {
                let what = format!("{shooting:?} {jacobian_at:?} {products:?} t {t1}");
                assert_newton_confirms(&solver, t1, &x, scale, &what);
            }
        }
        // The loop converged (the paper's Fig. 4): the error state fell by orders.
        assert!(x[..3].iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-3);
    }
}

/// The residual left by the continuation is the zero-order-hold error of one period,
/// `O(dt^2)`: halving `dt` must divide the peak residual by about 4 (3 separates second
/// from first order). Checked on the shortest and the longest simulation horizon.
#[test]
fn closed_loop_residual_is_second_order_in_the_period() {
    for tf in [0.04, 1.0] {
        let mut peaks = [0.0; 2];
        for (peak, dt) in peaks.iter_mut().zip([0.002, 0.001]) {
            let mut solver = VsSolver::new(Settings::new(tf, dt), *P_SIM).unwrap();
            let mut x = sim_initial_state();
            for k in 0..(0.6 / dt) as usize {
                let t = k as f64 * dt;
                solver.update(t, &x).unwrap();
                x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, dt, 1);
                *peak = f64::max(*peak, solver.optimality_at(t + dt, &x).unwrap());
            }
        }
        let ratio = peaks[0] / peaks[1];
        assert!(ratio > 3.0, "tf {tf}: peaks {peaks:?} ratio {ratio}");
    }
}

/// Every horizon of the paper, with a growing horizon and with a fixed horizon from t = 0
/// (where an undamped Newton start diverges and a damped one can end at a saddle), in both
/// shooting variants, with the default start: it is a minimum, each run completes, the
/// residual stays below that of doing nothing and a Newton re-solve at the end confirms the
/// iterate tracks the optimum.
#[test]
fn all_paper_horizons_run_with_bounded_residual() {
    let sim = (*P_SIM, sim_initial_state(), 0.002, &[0.04, 0.4, 1.0][..]);
    let exp = (
        *P_EXP,
        exp_initial_state(),
        0.01,
        &[0.01, 0.05, 0.5, 1.0][..],
    );
    for (p, x0, dt, horizons) in [sim, exp] {
        for &tf in horizons {
            for alpha in [0.0, 10.0] {
                for shooting in BOTH {
                    let what = format!("dt {dt} T {tf} alpha {alpha} {shooting:?}");
                    let mut s = Settings::new(tf, dt);
                    s.alpha = alpha;
                    s.shooting = shooting;
                    let mut solver = VsSolver::new(s, p).unwrap();
                    let init = solver.initialize(0.0, &x0).unwrap();
                    assert!(init.residual <= s.init_tol, "{what}: {init:?}");
                    assert!(init.is_minimum, "{what}: {init:?}");
                    let mut x = x0;
                    let steps = (1.5 / dt) as usize;
                    let mut scale = 0.0;
                    for k in 0..steps {
                        let t = k as f64 * dt;
                        solver
                            .update(t, &x)
                            .unwrap_or_else(|e| panic!("{what}: {e}"));
                        x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &p, dt, 1);
                        let t1 = t + dt;
                        let f = solver.optimality_at(t1, &x).unwrap();
                        scale = zero_input_residual(&p, &x, solver.horizon(t1) / 10.0, 10);
                        assert!(f < scale, "{what} t {t1}: |F| {f:e} >= {scale:e}");
                    }
                    let t_end = steps as f64 * dt;
                    assert_newton_confirms(&solver, t_end, &x, scale, &what);
                }
            }
        }
    }
}

/// A solver with the damped Newton start (the old default) whose saddles are accepted:
/// reported in the start report, not turned into errors.
fn newton_start_solver(s: Settings) -> VsSolver {
    let mut solver = VsSolver::new(s, *P_SIM).unwrap();
    solver.set_start(StartMethod::Newton, true);
    solver
}

/// The long fixed horizon (T = 1 s, N = 10, from U = 0 at t = 0) with the damped Newton
/// start. Proves two things about that method: the full Newton step overshoots, so the line
/// search has to shorten at least one step, after which the iteration converges in `|F|`;
/// and `|F|` is all its line search tests, so what it converges to here is a saddle of the
/// horizon cost, which the curvature check reports. (The default start minimises the cost
/// instead: `cgmres_start.rs`.)
#[test]
fn fixed_one_second_horizon_newton_start_is_damped_and_ends_at_a_saddle() {
    let mut s = Settings::new(1.0, 0.002);
    s.alpha = 0.0;
    let mut solver = newton_start_solver(s);
    let report = solver.initialize(0.0, &sim_initial_state()).unwrap();
    assert_eq!(report.method, StartMethod::Newton);
    assert!(report.residual <= s.init_tol, "{report:?}");
    assert!(report.damped_steps >= 1, "{report:?}");
    assert!(!report.is_minimum, "{report:?}");
}

/// The same Newton start with the line search switched off, every step taken in full: the
/// first step overshoots, raising `|F|` from order one to millions (a prototype of this
/// controller, undamped, ended its start at |F| ~ 8e3 and the loop then diverged), and ten
/// full steps are still far from the stationary point that six damped ones reach. (Here the
/// undamped iteration does find its way back, after 56 steps; the test does not depend on
/// that.) It is about Newton's convergence in `|F|` only, so the saddle it converges to is
/// accepted.
#[test]
fn fixed_one_second_horizon_start_overshoots_without_damping() {
    let mut s = Settings::new(1.0, 0.002);
    s.alpha = 0.0;
    s.newton_line_search = false;
    let x0 = sim_initial_state();
    let mut first = s;
    first.init_max_iter = 1;
    let mut solver = newton_start_solver(first);
    let r0 = solver.optimality_at(0.0, &x0).unwrap();
    let Err(SolverError::InitialSolveFailed { residual: r1, .. }) = solver.initialize(0.0, &x0)
    else {
        panic!("one Newton step cannot reach 1e-10 from U = 0");
    };
    assert!(r1 > 1e3 * r0, "|F| {r0:e} -> {r1:e} after one full step");

    s.init_max_iter = 10;
    let undamped = newton_start_solver(s).initialize(0.0, &x0);
    assert!(
        matches!(undamped, Err(SolverError::InitialSolveFailed { residual, stalled: false, .. }) if residual > 1.0),
        "{undamped:?}"
    );
    s.newton_line_search = true;
    let damped = newton_start_solver(s).initialize(0.0, &x0).unwrap();
    assert!(damped.residual <= s.init_tol, "{damped:?}");
}

/// At the goal (identity poses) the costates, the residual and the right-hand side are all
/// exactly zero; the input must be exactly zero, with no 0/0 anywhere.
#[test]
fn exact_equilibrium_gives_exactly_zero_input() {
    let goal = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ];
    for shooting in BOTH {
        let mut s = Settings::new(0.04, 0.002);
        s.shooting = shooting;
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        for k in 0..200 {
            let st = solver.update(k as f64 * 0.002, &goal).unwrap();
            assert_eq!(st.optimality, 0.0);
            assert_eq!(st.gmres_iterations, 0);
            assert_eq!(solver.u0(), &[0.0; NU]);
        }
    }
}

/// Minutes of closed loop: the error decays exponentially through the whole double range
/// into subnormal numbers, where Krylov vectors lose precision and GMRES breaks down early
/// (a mature C++ implementation turned this into NaN after about 90 s). Every update must
/// stay finite, and the run must really have reached that regime.
#[test]
fn long_closed_loop_stays_finite_through_convergence() {
    let dt = 0.002;
    for shooting in BOTH {
        let mut s = Settings::new(0.04, dt);
        s.shooting = shooting;
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        let mut x = sim_initial_state();
        let mut early_stops = 0;
        let steps = (200.0 / dt) as usize;
        for k in 0..steps {
            let t = k as f64 * dt;
            let st = solver
                .update(t, &x)
                .unwrap_or_else(|e| panic!("{shooting:?}: {e}"));
            if st.gmres_iterations < s.kmax {
                early_stops += 1;
            }
            assert!(solver.u0().iter().all(|u| u.is_finite()));
            x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, dt, 1);
        }
        let err = x[..3]
            .iter()
            .chain(&x[4..7])
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        assert!(
            err < f64::MIN_POSITIVE,
            "{shooting:?}: not subnormal yet, {err:e}"
        );
        assert!(
            early_stops > 0,
            "{shooting:?}: the breakdown path was not exercised"
        );
    }
}

/// The state check of the generated model: a zero, huge or non-finite quaternion is refused by
/// name before any kernel sees it, and the solver is left as it was.
#[test]
fn degenerate_quaternions_are_named_errors() {
    use pvfc::kernels::StateError;
    let mut solver = VsSolver::new(Settings::new(0.04, 0.002), *P_SIM).unwrap();
    let mut x = sim_initial_state();
    x[10..14].copy_from_slice(&[0.0; 4]);
    let e = solver.update(0.0, &x).unwrap_err();
    assert_eq!(
        e,
        SolverError::InvalidState(StateError::QuaternionNorm {
            block: "q_ee",
            norm: 0.0
        })
    );
    assert!(e.to_string().contains("q_ee"), "{e}");
    // A quaternion so large that the kernels' powers of its norm overflow is refused as
    // well, with its norm computed without overflow, and the solver is unchanged.
    let mut x = sim_initial_state();
    x[3..7].copy_from_slice(&[1e200, 0.0, 0.0, -1e200]);
    match solver.update(0.0, &x).unwrap_err() {
        SolverError::InvalidState(StateError::QuaternionNorm { block, norm }) => {
            assert_eq!(block, "q_ec");
            assert!((norm / (1e200 * 2f64.sqrt()) - 1.0).abs() < 1e-15, "{norm}");
        }
        other => panic!("{other:?}"),
    }
    assert!(!solver.is_initialized());
    let mut x = sim_initial_state();
    x[5] = f64::INFINITY;
    let e = solver.update(0.0, &x).unwrap_err();
    assert!(e.to_string().contains("q_ec[2] = inf"), "{e}");
    assert!(!solver.is_initialized());
    solver.update(0.0, &sim_initial_state()).unwrap();
}
