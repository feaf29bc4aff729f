//! The initial solution must be a minimum of the discretised horizon cost
//! `J(U) = sum_i l(x_i, u_i) dtau + F(x_N)`, not merely a zero of its gradient `F`: the
//! continuation tracks whichever stationary point it starts from. On the paper's long fixed
//! horizon (T = 1 s, N = 10, from t = 0) the damped Newton start converges to a saddle, and
//! the closed loop then turns the camera the wrong way with a healthy residual.
//!
//! The solver is checked against this file's own evidence: the cost, gradient and dense
//! Hessian come from the tests' single-shooting sweep (`cgmres_common::single_shooting`,
//! the model's kernels and plain loops), the local descents are a BFGS written here, never
//! the solver's own Hessian products.

mod cgmres_common;

use cgmres_common::{LQ_P, P_SIM, plant, rotation_angle_deg, sim_initial_state, single_shooting};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use pvfc::cgmres::{Cgmres, Settings, Shooting, SolverError, StartMethod, StartReport};
use pvfc::kernels::OcpModel;
use pvfc::kernels::lq::Lq;
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;

/// The paper's simulation horizons.
const PAPER_HORIZONS: [f64; 3] = [0.04, 0.4, 1.0];

/// A fixed horizon `tf` from t = 0 (`alpha = 0`), N = 10, 2 ms period.
fn fixed_horizon(tf: f64) -> Settings {
    let mut s = Settings::new(tf, 0.002);
    s.alpha = 0.0;
    s
}

/// A visual-servo solver with the given start, initialised at t = 0 from the paper's state.
fn started(
    s: Settings,
    method: StartMethod,
    accept_saddle: bool,
) -> (VsSolver, Result<StartReport, SolverError>) {
    let mut solver = VsSolver::new(s, *P_SIM).unwrap();
    solver.set_start(method, accept_saddle);
    let report = solver.initialize(0.0, &sim_initial_state());
    (solver, report)
}

/// `J(U)` and its gradient `dtau F(U)` by the tests' sweep.
fn cost_and_gradient(dtau: f64, u: &[f64]) -> (f64, DVector<f64>) {
    let x0 = sim_initial_state();
    let (j, f) = single_shooting::<VisualServo, NX, NU, NP>(&P_SIM, &x0, dtau, u);
    (j, DVector::from_vec(f) * dtau)
}

/// Difference step of the dense Hessian: inputs are of order one (velocities in m/s and
/// rad/s), and `1e-5` balances the central differences' truncation (`h^2 ~ 1e-10`
/// relative) against rounding (`eps / h ~ 2e-11` relative to the gradient's terms).
const HESSIAN_STEP: f64 = 1e-5;

/// Dense Hessian of `J` at `u`, column by column from central differences of the gradient.
fn dense_hessian(dtau: f64, u: &[f64]) -> DMatrix<f64> {
    let h = HESSIAN_STEP;
    let n = u.len();
    let mut hess = DMatrix::zeros(n, n);
    for j in 0..n {
        let (mut up, mut um) = (u.to_vec(), u.to_vec());
        up[j] += h;
        um[j] -= h;
        let col = (cost_and_gradient(dtau, &up).1 - cost_and_gradient(dtau, &um).1) / (2.0 * h);
        hess.set_column(j, &col);
    }
    hess
}

/// Smallest eigenvalue of the symmetric part of the dense Hessian, with the tolerance that
/// separates "positive" from "zero within the differencing error".
///
/// Error bound: each entry carries truncation ~ `h^2` and rounding ~ `eps / h` relative to
/// the Hessian's scale `max |H_ij|` (the dynamics are of low polynomial degree in `u` over a
/// horizon of at most 1 s, so third derivatives are of the size of the second), about
/// `1e-10 max |H_ij|` at `h = 1e-5`. By Weyl's inequality the smallest eigenvalue moves by
/// at most the error's spectral norm, which is below its Frobenius norm, at most `n` times
/// the largest entry error: `120 * 1e-10 ~ 1e-8` of the scale. The tolerance `1e-6 max
/// |H_ij|` keeps a factor 100 over that. The exact Hessian is symmetric, so the
/// antisymmetric part of the difference Hessian is pure error; it is checked against the
/// per-entry bound (with the same factor 100), which confirms the error model.
fn hessian_min_eigenvalue(hess: &DMatrix<f64>) -> (f64, f64) {
    let scale = hess.amax();
    let asym = (hess - hess.transpose()).amax();
    assert!(
        asym <= 1e-8 * scale,
        "difference Hessian asymmetry {asym:e} exceeds its error model (scale {scale:e})"
    );
    let sym = (hess + hess.transpose()) * 0.5;
    let min = SymmetricEigen::new(sym).eigenvalues.min();
    (min, 1e-6 * scale)
}

/// On the convex LQ problem the minimising start changes nothing (`cgmres_lq.rs` still
/// matches the exact Riccati optimum with it) and the curvature check must see a minimum:
/// `F_U = r I + G^T W G >= r I` exactly, so every Ritz value is at least `r` (up to the
/// central differences' rounding, `eps |F| / h ~ 2e-9` per product for an affine `F`).
#[test]
fn lq_start_is_a_minimum_with_the_exact_curvature_bound() {
    let r = LQ_P[2];
    for shooting in [Shooting::Single, Shooting::Multiple] {
        for n in [1, 10, 40] {
            for alpha in [0.0, 2.0] {
                let mut s = Settings::new(1.5, 0.01);
                s.n = n;
                s.alpha = alpha;
                s.shooting = shooting;
                let mut solver = Cgmres::<Lq, 2, 1, 5>::new(s, LQ_P).unwrap();
                let rep = solver.initialize(0.0, &[1.0, -0.5]).unwrap();
                let what = format!("{shooting:?} n {n} alpha {alpha}: {rep:?}");
                assert_eq!(rep.method, StartMethod::Minimize, "{what}");
                assert!(rep.is_minimum, "{what}");
                assert!(rep.min_eigenvalue > 0.0, "{what}");
                assert!(rep.min_eigenvalue >= r - 1e-7, "{what}");
                assert!(rep.residual <= s.init_tol, "{what}");
                assert_eq!(rep.saddle_escapes, 0, "{what}");
            }
        }
    }
}

/// At every paper horizon with `alpha = 0` the default start is a strict local minimum of
/// `J`: the dense difference Hessian (built here) is positive definite beyond its error
/// bound. The solver's report agrees with this evidence: the same `J`, and its curvature
/// estimate (of `F_U = Hess J / dtau`) matches the dense one. For contrast, the Newton
/// start at T = 1 s is shown to be a saddle by the same check, so the check can fail.
#[test]
fn start_has_a_positive_definite_hessian_at_every_paper_horizon() {
    for tf in PAPER_HORIZONS {
        let dtau = tf / 10.0;
        let (solver, rep) = started(fixed_horizon(tf), StartMethod::Minimize, false);
        let rep = rep.unwrap_or_else(|e| panic!("T {tf}: {e}"));
        let u = solver.solution().as_flattened();
        let (min, tol) = hessian_min_eigenvalue(&dense_hessian(dtau, u));
        assert!(
            min > tol,
            "T {tf}: Hessian eigenvalue {min:e} <= {tol:e}; {rep:?}"
        );
        assert!(rep.is_minimum, "T {tf}: {rep:?}");
        let (j, _) = cost_and_gradient(dtau, u);
        assert!(
            (rep.cost - j).abs() <= 1e-14 * j,
            "T {tf}: J {j} vs {rep:?}"
        );
        let dense = min / dtau;
        assert!(
            (rep.min_eigenvalue - dense).abs() <= 1e-3 * dense.abs(),
            "T {tf}: dense {dense:e} vs {rep:?}"
        );
    }
    let (solver, rep) = started(fixed_horizon(1.0), StartMethod::Newton, true);
    let rep = rep.unwrap();
    let (min, tol) = hessian_min_eigenvalue(&dense_hessian(0.1, solver.solution().as_flattened()));
    assert!(min < -tol, "Newton start: Hessian eigenvalue {min:e}");
    assert!(!rep.is_minimum, "{rep:?}");
    let dense = min / 0.1;
    assert!(
        (rep.min_eigenvalue - dense).abs() <= 1e-3 * dense.abs(),
        "dense {dense:e} vs {rep:?}"
    );
}

/// BFGS with a backtracking (Armijo) line search on `J`, from `u` until `|F| <= tol_f`:
/// returns the final `J` and `|F|`. Written here so that the comparison does not rest on
/// the solver's own method.
fn bfgs(dtau: f64, u: Vec<f64>, tol_f: f64, max_iter: usize) -> (f64, f64) {
    let n = u.len();
    let mut u = DVector::from_vec(u);
    let (mut j, mut g) = cost_and_gradient(dtau, u.as_slice());
    let mut hinv = DMatrix::<f64>::identity(n, n);
    let mut scaled = false;
    for _ in 0..max_iter {
        if g.norm() / dtau <= tol_f {
            break;
        }
        let mut d = -(&hinv * &g);
        if d.dot(&g) >= 0.0 {
            hinv.fill_with_identity();
            d = -g.clone();
        }
        let slope = d.dot(&g);
        let mut a = 1.0;
        let (u_new, j_new, g_new) = loop {
            let trial = &u + a * &d;
            let (jt, gt) = cost_and_gradient(dtau, trial.as_slice());
            if jt <= j + 1e-4 * a * slope || a < 1e-12 {
                break (trial, jt, gt);
            }
            a *= 0.5;
        };
        let s = &u_new - &u;
        let y = &g_new - &g;
        let sy = s.dot(&y);
        if sy > 0.0 {
            if !scaled {
                // The usual first scaling, H0 = (s.y / y.y) I.
                hinv *= sy / y.dot(&y);
                scaled = true;
            }
            let rho = 1.0 / sy;
            let hy = &hinv * &y;
            let yhy = y.dot(&hy);
            hinv += (&s * s.transpose()) * (rho * rho * yhy + rho)
                - (&hy * s.transpose() + &s * hy.transpose()) * rho;
        }
        (u, j, g) = (u_new, j_new, g_new);
    }
    (j, g.norm() / dtau)
}

/// Seeded uniform inputs in `(-amp, amp)` (a 64-bit linear congruential generator).
fn random_inputs(seed: u64, n: usize, amp: f64) -> Vec<f64> {
    let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
    (0..n)
        .map(|_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            amp * (2.0 * ((state >> 11) as f64 / (1u64 << 53) as f64) - 1.0)
        })
        .collect()
}

/// The start's `J` is no larger than what local descents from random inputs reach: it is
/// not a worse local minimum (or a saddle) than the ones around. Descents stop at `|F| <=
/// 1e-6`, where `J` is within `dtau |F|^2 / (2 lambda_min) ~ 3e-13` above its local minimum
/// (`lambda_min ~ 0.19` for `F_U`); the tolerance `1e-12` covers that and rounding, and is
/// ten orders below the gap to the saddle (2.38 against 0.26 at T = 1 s).
#[test]
fn start_is_no_worse_than_local_descents_from_random_inputs() {
    for tf in PAPER_HORIZONS {
        let dtau = tf / 10.0;
        let (_, rep) = started(fixed_horizon(tf), StartMethod::Minimize, false);
        let rep = rep.unwrap();
        for seed in 1..=3 {
            for amp in [0.3, 3.0] {
                let (j, f) = bfgs(dtau, random_inputs(seed, 120, amp), 1e-6, 3000);
                assert!(
                    f <= 1e-6,
                    "T {tf} seed {seed} amp {amp}: descent stuck at |F| {f:e}"
                );
                assert!(
                    rep.cost <= j + 1e-12,
                    "T {tf} seed {seed} amp {amp}: start J {} > descent J {j}",
                    rep.cost
                );
            }
        }
    }
}

/// The closed loop of the failing run: T = 1 s fixed from t = 0, N = 10, constant target,
/// the model's own plant from the paper's state (90 degrees of rotation error), 1.5 s at
/// 2 ms. From the minimising start the camera turns towards the target (about 26 degrees
/// left); from the Newton start's saddle it turns the other way (about 166 degrees), with a
/// residual that looks healthy throughout.
#[test]
fn closed_loop_of_the_long_fixed_horizon_turns_towards_the_target() {
    let dt = 0.002;
    let run = |method, shooting| {
        let mut s = fixed_horizon(1.0);
        s.shooting = shooting;
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        solver.set_start(method, true);
        let mut x = sim_initial_state();
        for k in 0..750 {
            let st = solver.update(k as f64 * dt, &x).unwrap();
            assert!(st.optimality < 1e-3, "{method:?} {shooting:?}: {st:?}");
            x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, dt, 1);
        }
        rotation_angle_deg(&x[3..7])
    };
    for shooting in [Shooting::Single, Shooting::Multiple] {
        let minimum = run(StartMethod::Minimize, shooting);
        let saddle = run(StartMethod::Newton, shooting);
        assert!(
            minimum < 30.0,
            "{shooting:?}: minimising start ends {minimum} deg off"
        );
        assert!(
            saddle > 90.0,
            "{shooting:?}: Newton start ends {saddle} deg off"
        );
    }
}

/// With the old method the saddle is reached and now reported: an error naming `J`, `|F|`,
/// the curvature and the iterations, after which the solver needs a reset; opted out, the
/// run proceeds and the report still says it is not a minimum.
#[test]
fn newton_start_at_the_saddle_is_an_error_unless_accepted() {
    let s = fixed_horizon(1.0);
    let x0 = sim_initial_state();
    let mut solver = VsSolver::new(s, *P_SIM).unwrap();
    solver.set_start(StartMethod::Newton, false);
    let e = solver.update(0.0, &x0).unwrap_err();
    let SolverError::SaddleStart {
        method,
        cost,
        residual,
        min_eigenvalue,
        iterations,
    } = e
    else {
        panic!("{e:?}");
    };
    let rep = *solver
        .start_report()
        .expect("the rejected start is reported");
    assert_eq!(method, StartMethod::Newton);
    assert_eq!(
        (cost, residual, min_eigenvalue, iterations),
        (rep.cost, rep.residual, rep.min_eigenvalue, rep.iterations)
    );
    assert!(
        !rep.is_minimum && min_eigenvalue < -rep.curvature_tolerance,
        "{rep:?}"
    );
    assert!(
        residual <= s.init_tol,
        "a converged stationary point: {rep:?}"
    );
    // Not even a descent from doing nothing leads there: J(0) is lower.
    let (j_zero, _) = cost_and_gradient(0.1, &[0.0; 120]);
    assert!(cost > j_zero, "saddle J {cost} vs J(0) {j_zero}");
    let msg = e.to_string();
    for part in [
        format!("J = {cost:e}"),
        format!("|F| = {residual:e}"),
        format!("{min_eigenvalue:e}"),
        format!("{iterations} iterations"),
    ] {
        assert!(msg.contains(&part), "{msg} lacks {part}");
    }
    assert_eq!(solver.update(0.002, &x0), Err(SolverError::NeedsReset));

    solver.reset();
    assert!(solver.start_report().is_none());
    solver.set_start(StartMethod::Newton, true);
    let mut x = x0;
    for k in 0..10 {
        solver.update(k as f64 * s.dt, &x).unwrap();
        x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, s.dt, 1);
    }
    let rep = solver.start_report().unwrap();
    assert!(!rep.is_minimum, "{rep:?}");
    assert_eq!(rep.cost, cost);
}

/// Started on the saddle itself (where `|F|` is already below the tolerance, so a plain
/// minimisation would stop at once), the minimising start steps along the negative
/// curvature the check found and minimises again, reaching the same minimum as from
/// `U = 0`.
#[test]
fn minimising_start_escapes_a_saddle_it_starts_on() {
    let (mut solver, saddle) = started(fixed_horizon(1.0), StartMethod::Newton, true);
    let saddle = saddle.unwrap();
    assert!(!saddle.is_minimum);
    solver.set_start(StartMethod::Minimize, false);
    let rep = solver.initialize(0.0, &sim_initial_state()).unwrap();
    assert!(rep.is_minimum && rep.saddle_escapes >= 1, "{rep:?}");
    let (_, from_zero) = started(fixed_horizon(1.0), StartMethod::Minimize, false);
    let from_zero = from_zero.unwrap();
    assert!(
        (rep.cost - from_zero.cost).abs() <= 1e-12,
        "{rep:?} vs {from_zero:?}"
    );
}

/// With a growing horizon the initial problem has a zero horizon, and the merit is the sum
/// of the stage Hamiltonians at the initial state: each is minimised, and their Hessian in
/// `u` is exactly `2 diag(r)` (the model is linear in the input), so the smallest
/// eigenvalue is `2 r_min = 0.21`. The cost is then just the terminal cost of `x0`.
#[test]
fn zero_horizon_start_minimises_every_stage_hamiltonian() {
    let (_, rep) = started(Settings::new(1.0, 0.002), StartMethod::Minimize, false);
    let rep = rep.unwrap();
    assert_eq!(rep.horizon, 0.0);
    assert!(rep.is_minimum, "{rep:?}");
    assert!((rep.min_eigenvalue - 0.21).abs() <= 1e-6, "{rep:?}");
    assert_eq!(
        rep.cost,
        VisualServo::terminal(&sim_initial_state(), &P_SIM)
    );
}
