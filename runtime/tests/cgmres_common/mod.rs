//! Helpers shared by the C/GMRES integration tests: a plant integrator driven by the model's
//! own `f`, an independent single-shooting sweep (cost and residual), the paper's
//! simulation weights and initial state for the visual-servo model, and the exact discrete
//! Riccati solution of the Euler-discretised LQ problem.
#![allow(dead_code)]

use pvfc::cgmres::{Cgmres, JacobianPoint, Products, Settings, Shooting};
use std::sync::LazyLock;

use pvfc::kernels::lq::Lq;
use pvfc::kernels::visual_servo::{NP, NX};
use pvfc::kernels::{OcpModel, Parameters};

/// Both shootings.
pub const BOTH: [Shooting; 2] = [Shooting::Single, Shooting::Multiple];

/// Every discretisation the solver offers: both shootings with their forward-difference
/// Jacobian products at either point, and both with exact products (which linearise at
/// the current point whatever `jacobian_at` says).
pub const SCHEMES: [(Shooting, JacobianPoint, Products); 6] = [
    (
        Shooting::Single,
        JacobianPoint::Current,
        Products::ForwardDifference,
    ),
    (
        Shooting::Single,
        JacobianPoint::Shifted,
        Products::ForwardDifference,
    ),
    (
        Shooting::Multiple,
        JacobianPoint::Current,
        Products::ForwardDifference,
    ),
    (
        Shooting::Multiple,
        JacobianPoint::Shifted,
        Products::ForwardDifference,
    ),
    (Shooting::Single, JacobianPoint::Current, Products::Exact),
    (Shooting::Multiple, JacobianPoint::Current, Products::Exact),
];

/// Integrates the model's own state equation over `dt` with the input held (zero-order hold),
/// by classical RK4 on `substeps` substeps: the plant the controller is closed around.
pub fn plant<M: OcpModel<NX, NU, NP>, const NX: usize, const NU: usize, const NP: usize>(
    x: &[f64; NX],
    u: &[f64; NU],
    p: &[f64; NP],
    dt: f64,
    substeps: usize,
) -> [f64; NX] {
    let h = dt / substeps as f64;
    let mut x = *x;
    let axpy = |a: &[f64; NX], s: f64, d: &[f64; NX]| {
        let mut o = *a;
        for (oi, di) in o.iter_mut().zip(d) {
            *oi += s * di;
        }
        o
    };
    for _ in 0..substeps {
        let (mut k1, mut k2, mut k3, mut k4) = ([0.0; NX], [0.0; NX], [0.0; NX], [0.0; NX]);
        M::f(&x, u, p, &mut k1);
        M::f(&axpy(&x, h / 2.0, &k1), u, p, &mut k2);
        M::f(&axpy(&x, h / 2.0, &k2), u, p, &mut k3);
        M::f(&axpy(&x, h, &k3), u, p, &mut k4);
        for i in 0..NX {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    x
}

/// Visual-servo weights of the paper's simulation (Section 4): q_pc, q_rc, q_pe, q_re,
/// r_1..r_12, rho.
pub static P_SIM: LazyLock<[f64; NP]> =
    LazyLock::new(|| pvfc_tests::paper_weights("paper-simulation").to_array());

/// The paper's Section 5 (experiment) weights, from its scenario file.
pub static P_EXP: LazyLock<[f64; NP]> =
    LazyLock::new(|| pvfc_tests::paper_weights("paper-experiment").to_array());

/// Visual-servo simulation start with `g_cd = g_cd_f` and an exact estimate (`g_ee = I`):
/// `p_co = (0.2, 0.2, -1.35)`, `R_co = I`, `p_cd = (-0.22, -0.31, -1.35)`,
/// `R_cd = rot_z(pi/2)`, so `p_ec = R_cd^T (p_co - p_cd) = (0.51, -0.42, 0)` and
/// `R_ec = R_cd^T R_co = rot_z(-pi/2)`.
pub fn sim_initial_state() -> [f64; NX] {
    let c = core::f64::consts::FRAC_1_SQRT_2;
    [
        0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]
}

/// The discretised cost `J = sum_i l(x_i, u_i) dtau + F(x_N)` and the optimality residual
/// `F_i = H_u(x_i, u_i, lambda_{i+1})` of the inputs `u` (`NU` per stage, flattened) by
/// single shooting, written here with plain loops and the model's kernels only, so that
/// tests can check the solver against it. The costate recursion is the adjoint of the
/// Euler map, so `dtau F` is the gradient of `J`.
pub fn single_shooting<
    M: OcpModel<NX, NU, NP>,
    const NX: usize,
    const NU: usize,
    const NP: usize,
>(
    p: &[f64; NP],
    x0: &[f64; NX],
    dtau: f64,
    u: &[f64],
) -> (f64, Vec<f64>) {
    let stages: Vec<[f64; NU]> = u
        .chunks_exact(NU)
        .map(|c| c.try_into().expect("NU inputs per stage"))
        .collect();
    let n = stages.len();
    let mut xs = vec![*x0];
    let mut cost = 0.0;
    for (i, ui) in stages.iter().enumerate() {
        let mut dx = [0.0; NX];
        M::f(&xs[i], ui, p, &mut dx);
        cost += dtau * M::l(&xs[i], ui, p);
        let mut next = xs[i];
        for (a, d) in next.iter_mut().zip(&dx) {
            *a += dtau * d;
        }
        xs.push(next);
    }
    cost += M::terminal(&xs[n], p);
    let mut lmd = [0.0; NX];
    M::phix(&xs[n], p, &mut lmd);
    let mut residual = vec![0.0; n * NU];
    for i in (0..n).rev() {
        let (mut hu, mut hx) = ([0.0; NU], [0.0; NX]);
        M::hu(&xs[i], &stages[i], &lmd, p, &mut hu);
        M::hx(&xs[i], &stages[i], &lmd, p, &mut hx);
        residual[i * NU..(i + 1) * NU].copy_from_slice(&hu);
        for (l, h) in lmd.iter_mut().zip(&hx) {
            *l += dtau * h;
        }
    }
    (cost, residual)
}

/// Rotation angle of a quaternion's rotation in degrees, `2 acos(|w| / |q|)` (in `[0, 180]`).
pub fn rotation_angle_deg(q: &[f64]) -> f64 {
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    (2.0 * (q[0].abs() / norm).min(1.0).acos()).to_degrees()
}

/// Weights `[q1, q2, r, s1, s2]` of the LQ test problem.
pub const LQ_P: [f64; 5] = [1.0, 0.5, 0.1, 2.0, 1.0];

/// Settings of the LQ tests: `shooting`, `n` stages over the horizon `tf` (grown with
/// `alpha`), period `dt`, the initial solve to 1e-12.
pub fn lq_settings(shooting: Shooting, n: usize, tf: f64, alpha: f64, dt: f64) -> Settings {
    let mut s = Settings::new(tf, dt);
    s.n = n;
    s.alpha = alpha;
    s.shooting = shooting;
    s.init_tol = 1e-12;
    s
}

/// The LQ closed loop from `x = (1, 0)`: 300 updates with settings `s` (period `s.dt`), the
/// plant the model's own `f` (RK4, 4 substeps); every update's inputs, concatenated.
pub fn lq_loop_inputs(s: Settings) -> Vec<f64> {
    let dt = s.dt;
    let mut solver = Cgmres::<Lq, 2, 1, 5>::new(s, LQ_P).unwrap();
    let mut x = [1.0, 0.0];
    let mut inputs = Vec::new();
    for k in 0..300 {
        solver.update(k as f64 * dt, &x).unwrap();
        inputs.extend_from_slice(solver.solution().as_flattened());
        x = plant::<Lq, 2, 1, 5>(&x, solver.u0(), &LQ_P, dt, 4);
    }
    inputs
}

/// Optimal inputs of the Euler-discretised double integrator
/// `x_{i+1} = x_i + (A x_i + B u_i) dtau`, cost `sum l(x_i, u_i) dtau + F(x_N)`, by the
/// backward Riccati recursion and a forward pass with the feedback gains.
pub fn lq_riccati(p: &[f64; 5], x0: &[f64; 2], dtau: f64, n: usize) -> Vec<f64> {
    type M2 = [[f64; 2]; 2];
    let ad: M2 = [[1.0, dtau], [0.0, 1.0]];
    let bd = [0.0, dtau];
    let q: M2 = [[p[0] * dtau, 0.0], [0.0, p[1] * dtau]];
    let r = p[2] * dtau;
    let mut pm: M2 = [[p[3], 0.0], [0.0, p[4]]];
    let mut gains = vec![[0.0; 2]; n];
    for i in (0..n).rev() {
        // pb = P B, pa = P A, g = R + B^T P B, k = g^-1 B^T P A.
        let pb = [
            pm[0][0] * bd[0] + pm[0][1] * bd[1],
            pm[1][0] * bd[0] + pm[1][1] * bd[1],
        ];
        let mut pa = [[0.0; 2]; 2];
        for a in 0..2 {
            for b in 0..2 {
                pa[a][b] = pm[a][0] * ad[0][b] + pm[a][1] * ad[1][b];
            }
        }
        let g = r + bd[0] * pb[0] + bd[1] * pb[1];
        let k = [
            (bd[0] * pa[0][0] + bd[1] * pa[1][0]) / g,
            (bd[0] * pa[0][1] + bd[1] * pa[1][1]) / g,
        ];
        // P <- Q + A^T P A - A^T P B k.
        let mut next = [[0.0; 2]; 2];
        for a in 0..2 {
            for b in 0..2 {
                let atpa = ad[0][a] * pa[0][b] + ad[1][a] * pa[1][b];
                let atpb = ad[0][a] * pb[0] + ad[1][a] * pb[1];
                next[a][b] = q[a][b] + atpa - atpb * k[b];
            }
        }
        pm = next;
        gains[i] = k;
    }
    let mut x = *x0;
    let mut u = Vec::with_capacity(n);
    for k in &gains {
        let ui = -(k[0] * x[0] + k[1] * x[1]);
        u.push(ui);
        x = [
            ad[0][0] * x[0] + ad[0][1] * x[1] + bd[0] * ui,
            ad[1][0] * x[0] + ad[1][1] * x[1] + bd[1] * ui,
        ];
    }
    u
}

/// Euclidean distance between two equally long sequences.
pub fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}
