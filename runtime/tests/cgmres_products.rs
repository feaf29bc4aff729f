//! The exact Jacobian products (`Products::Exact`: tangent sweeps through the generated
//! `f_jvp`, `costate_jvp` and `phix_jvp` kernels) against differences of the residual
//! they differentiate, for both shootings.
//!
//! * Linear-quadratic model: `F` is affine in `U` (for multiple shooting the condensed `F~`
//!   too, with the same Jacobian), so a central difference with step 1 is exact up to
//!   rounding and its products on the unit vectors are the constant matrix `F_U`. The exact
//!   product must equal `F_U W` to rounding, and `F_U` must be symmetric (it is `r I + G^T W
//!   G`, the Hessian of the discretised cost over `dtau`).
//! * Visual-servo model in a closed loop (nonlinear, and for multiple shooting with nonzero
//!   defects): on random directions, the exact product must agree with central differences
//!   to the accuracy they allow, i.e. within a small multiple of their own error estimate
//!   (the change between steps `h` and `h / 2`, which is `3/4` of the truncation error at
//!   `h`), and far better than the forward difference the update otherwise uses.
//! * Closed loops: exact and forward-difference products give the same inputs to the
//!   accuracy of the differences.

mod cgmres_common;

use cgmres_common::{
    BOTH, LQ_P, P_SIM, dist, lq_loop_inputs, lq_settings, plant, sim_initial_state,
};
use pvfc::cgmres::{Cgmres, Products, Settings, Shooting};
use pvfc::kernels::OcpModel;
use pvfc::kernels::lq::Lq;
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
use pvfc_tests::Rng;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|a| a * a).sum::<f64>().sqrt()
}

/// `F(U + s W)` of the solver's residual at `(t, x)`, `U` its current inputs (for `s = 0`
/// `U` itself).
fn residual_along<
    M: OcpModel<NX_, NU_, NP_>,
    const NX_: usize,
    const NU_: usize,
    const NP_: usize,
>(
    solver: &mut Cgmres<M, NX_, NU_, NP_>,
    t: f64,
    x: &[f64; NX_],
    w: &[[f64; NU_]],
    s: f64,
) -> Vec<[f64; NU_]> {
    let u: Vec<[f64; NU_]> = solver.solution().to_vec();
    let at: Vec<[f64; NU_]> = if s == 0.0 {
        u
    } else {
        u.iter()
            .zip(w)
            .map(|(a, d)| std::array::from_fn(|k| a[k] + s * d[k]))
            .collect()
    };
    let mut f = vec![[0.0; NU_]; at.len()];
    solver.residual_of(t, x, &at, &mut f).unwrap();
    f
}

/// `[F(U + h W) - F(U - h W)] / (2 h)` of the solver's residual at `(t, x)`.
fn central<M: OcpModel<NX_, NU_, NP_>, const NX_: usize, const NU_: usize, const NP_: usize>(
    solver: &mut Cgmres<M, NX_, NU_, NP_>,
    t: f64,
    x: &[f64; NX_],
    w: &[[f64; NU_]],
    h: f64,
) -> Vec<f64> {
    let fp = residual_along(solver, t, x, w, h);
    let fm = residual_along(solver, t, x, w, -h);
    fp.as_flattened()
        .iter()
        .zip(fm.as_flattened())
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect()
}

/// `[F(U + h W) - F(U)] / h` of the solver's residual at `(t, x)`.
fn forward<M: OcpModel<NX_, NU_, NP_>, const NX_: usize, const NU_: usize, const NP_: usize>(
    solver: &mut Cgmres<M, NX_, NU_, NP_>,
    t: f64,
    x: &[f64; NX_],
    w: &[[f64; NU_]],
    h: f64,
) -> Vec<f64> {
    let fp = residual_along(solver, t, x, w, h);
    let f0 = residual_along(solver, t, x, w, 0.0);
    fp.as_flattened()
        .iter()
        .zip(f0.as_flattened())
        .map(|(a, b)| (a - b) / h)
        .collect()
}

fn exact<M: OcpModel<NX_, NU_, NP_>, const NX_: usize, const NU_: usize, const NP_: usize>(
    solver: &mut Cgmres<M, NX_, NU_, NP_>,
    t: f64,
    x: &[f64; NX_],
    w: &[[f64; NU_]],
) -> Vec<f64> {
    let mut out = vec![[0.0; NU_]; w.len()];
    solver.jacobian_product(t, x, w, &mut out).unwrap();
    out.as_flattened().to_vec()
}

#[test]
fn lq_exact_product_is_the_constant_jacobian() {
    let n = 12;
    let dt = 0.01;
    for shooting in BOTH {
        let mut s = Settings::new(1.5, dt);
        s.n = n;
        s.shooting = shooting;
        let mut solver = Cgmres::<Lq, 2, 1, 5>::new(s, LQ_P).unwrap();
        // Some closed-loop updates, so the iterate (and for multiple shooting the
        // unknowns, with their defects) are not the start's.
        let mut x = [1.0, -0.5];
        let mut t = 0.0;
        for _ in 0..40 {
            solver.update(t, &x).unwrap();
            x = plant::<Lq, 2, 1, 5>(&x, solver.u0(), &LQ_P, dt, 4);
            t += dt;
        }
        // F_U column by column: F is affine in U, so the central difference with step 1
        // is exact up to rounding.
        let columns: Vec<Vec<f64>> = (0..n)
            .map(|j| {
                let mut e = vec![[0.0]; n];
                e[j] = [1.0];
                central(&mut solver, t, &x, &e, 1.0)
            })
            .collect();
        let scale = columns.iter().map(|c| norm(c)).fold(0.0, f64::max);
        // Symmetric, as the Hessian of the discretised cost over dtau must be.
        let asym = (0..n)
            .flat_map(|i| (0..n).map(move |j| (i, j)))
            .map(|(i, j)| (columns[j][i] - columns[i][j]).abs())
            .fold(0.0, f64::max);
        assert!(
            asym <= 1e-13 * scale,
            "{shooting:?}: F_U asymmetric by {asym:e}"
        );
        let mut rng = Rng::new(5);
        for k in 0..8 {
            let w: Vec<[f64; 1]> = (0..n).map(|_| [rng.normal()]).collect();
            let want: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| columns[j][i] * w[j][0]).sum())
                .collect();
            let got = exact(&mut solver, t, &x, &w);
            let err = dist(&got, &want);
            let bound = 1e-13 * scale * norm(w.as_flattened());
            assert!(
                err <= bound,
                "{shooting:?} direction {k}: |exact - F_U W| = {err:e} > {bound:e}"
            );
        }
    }
}

/// The visual-servo loop with the paper's weights on a 0.4 s horizon (the paper's middle
/// one; longer steps than 0.04 s make the products more nonlinear), run for 0.3 s so that
/// the horizon has grown and multiple shooting's defects are nonzero.
fn visual_servo_loop(shooting: Shooting) -> (Cgmres<VisualServo, NX, NU, NP>, f64, [f64; NX]) {
    let dt = 0.002;
    let mut s = Settings::new(0.4, dt);
    s.shooting = shooting;
    let mut solver = Cgmres::<VisualServo, NX, NU, NP>::new(s, *P_SIM).unwrap();
    let mut x = sim_initial_state();
    let mut t = 0.0;
    for _ in 0..150 {
        solver.update(t, &x).unwrap();
        x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, dt, 2);
        t += dt;
    }
    (solver, t, x)
}

#[test]
fn visual_servo_exact_product_agrees_with_central_differences() {
    for shooting in BOTH {
        let (mut solver, t, x) = visual_servo_loop(shooting);
        if shooting == Shooting::Multiple {
            assert!(
                solver.status().defect > 0.0,
                "the defects should be nonzero"
            );
        }
        let n = solver.settings().n;
        let mut rng = Rng::new(17);
        let (mut worst_ratio, mut worst_central, mut worst_forward) = (0.0_f64, 0.0_f64, 0.0_f64);
        for k in 0..6 {
            let mut w: Vec<[f64; NU]> = (0..n).map(|_| rng.normals(1.0)).collect();
            let len = norm(w.as_flattened());
            w.iter_mut().flatten().for_each(|a| *a /= len);
            let got = exact(&mut solver, t, &x, &w);
            let size = norm(&got);
            let h = 1e-3;
            let (c1, c2) = (
                central(&mut solver, t, &x, &w, h),
                central(&mut solver, t, &x, &w, h / 2.0),
            );
            // The truncation error of c2 is about |c1 - c2| / 3; rounding adds about
            // eps |F| / h with |F| of the order of the product's size times the inputs'.
            let estimate = dist(&c1, &c2) / 3.0 + 1e-16 * size / h;
            let err = dist(&got, &c2);
            let fd = forward(&mut solver, t, &x, &w, 1e-6);
            let err_forward = dist(&got, &fd);
            eprintln!(
                "{shooting:?} direction {k}: |F_U W| = {size:.3e}, |exact - central(h = 5e-4)| = {err:.2e} (central's estimated error {estimate:.2e}), |exact - forward(h = 1e-6)| = {err_forward:.2e}"
            );
            // Within the accuracy central differences allow, and wrong terms would show at
            // 1e-2 of the product or more.
            assert!(
                err <= 10.0 * estimate,
                "{shooting:?} direction {k}: |exact - central| = {err:e}, central's error about {estimate:e}"
            );
            assert!(err <= 1e-6 * size, "{shooting:?} direction {k}: {err:e}");
            worst_ratio = worst_ratio.max(err / size);
            worst_central = worst_central.max(estimate / size);
            worst_forward = worst_forward.max(err_forward / size);
        }
        eprintln!(
            "{shooting:?}: relative |exact - central| <= {worst_ratio:.1e} (central's own error <= {worst_central:.1e}), |exact - forward| <= {worst_forward:.1e}"
        );
        // The forward difference is far less accurate than the exact product's agreement
        // with central differences: the product errors this mode removes.
        assert!(worst_forward > 10.0 * worst_ratio);
    }
}

/// On the LQ problem with a fixed horizon the forward differences' only error is rounding
/// (F is affine, so the truncation term vanishes), `eps |F| / h ~ 2e-9` per product as in
/// `jacobian_points_agree_where_the_jacobian_is_constant` (cgmres_lq.rs), and the exact
/// products give the same closed loop to that accuracy (1e-6 over 300 updates, with the
/// same bound).
#[test]
fn exact_and_forward_difference_loops_agree_where_differences_are_exact() {
    let dt = 0.01;
    for shooting in BOTH {
        let run = |products| {
            let mut s = lq_settings(shooting, 20, 1.0, 0.0, dt);
            s.products = products;
            lq_loop_inputs(s)
        };
        let (fd, ex) = (run(Products::ForwardDifference), run(Products::Exact));
        let worst = fd
            .iter()
            .zip(&ex)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 1e-6,
            "{shooting:?}: largest input difference {worst:e}"
        );
        assert!(ex.iter().any(|u| u.abs() > 0.1));
    }
}

/// The paper's simulation loop in both modes: the same inputs to the accuracy of the
/// forward differences (their error `h |F_UU|` is about 1e-6 relative), and the exact
/// mode's residual no larger.
#[test]
fn exact_products_track_the_visual_servo_optimum() {
    let dt = 0.002;
    for shooting in BOTH {
        let run = |products| {
            let mut s = Settings::new(0.04, dt);
            s.shooting = shooting;
            s.products = products;
            let mut solver = Cgmres::<VisualServo, NX, NU, NP>::new(s, *P_SIM).unwrap();
            let mut x = sim_initial_state();
            let mut worst: f64 = 0.0;
            let mut u0s = Vec::new();
            for k in 0..500 {
                let st = solver.update(k as f64 * dt, &x).unwrap();
                worst = worst.max(st.optimality);
                u0s.extend_from_slice(solver.u0());
                x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, dt, 2);
            }
            (worst, u0s)
        };
        let ((fd_worst, fd), (ex_worst, ex)) =
            (run(Products::ForwardDifference), run(Products::Exact));
        let scale = fd.iter().fold(0.0_f64, |m, a| m.max(a.abs()));
        let gap = fd
            .iter()
            .zip(&ex)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{shooting:?}: max |F| forward difference {fd_worst:e}, exact {ex_worst:e}; largest u0 difference {gap:e} (inputs up to {scale:e})"
        );
        assert!(gap <= 1e-4 * scale, "{shooting:?}: {gap:e}");
        assert!(
            ex_worst <= 1.01 * fd_worst,
            "{shooting:?}: {ex_worst:e} vs {fd_worst:e}"
        );
    }
}

#[test]
fn probes_refuse_slices_of_another_horizon_by_name() {
    use pvfc::cgmres::SolverError;
    for shooting in BOTH {
        let mut s = Settings::new(1.5, 0.01);
        s.n = 12;
        s.shooting = shooting;
        let mut solver = Cgmres::<Lq, 2, 1, 5>::new(s, LQ_P).unwrap();
        let x = [1.0, -0.5];
        solver.update(0.0, &x).unwrap();
        let before = solver.solution().to_vec();
        let (good, short, long) = (vec![[0.1]; 12], vec![[0.1]; 11], vec![[0.0]; 13]);
        let mut out = vec![[0.0]; 12];
        let mut out_long = long.clone();
        let named = |r: Result<(), SolverError>| match r {
            Err(SolverError::InvalidArgument { name, value, .. }) => (name, value),
            other => panic!("{other:?}"),
        };
        assert_eq!(
            named(solver.residual_of(0.01, &x, &short, &mut out)),
            ("u", 11.0)
        );
        assert_eq!(
            named(solver.residual_of(0.01, &x, &good, &mut out_long)),
            ("out", 13.0)
        );
        assert_eq!(
            named(solver.jacobian_product(0.01, &x, &long, &mut out)),
            ("w", 13.0)
        );
        assert_eq!(
            named(solver.jacobian_product(0.01, &x, &good, &mut out_long[..0])),
            ("out", 0.0)
        );
        // Refused before anything ran: the iterate is as it was, and a good call works.
        assert_eq!(solver.solution(), &before[..]);
        solver.residual_of(0.01, &x, &good, &mut out).unwrap();
        solver.jacobian_product(0.01, &x, &good, &mut out).unwrap();
    }
}
