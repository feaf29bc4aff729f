//! Helpers shared by the C/GMRES integration tests: a plant integrator driven by the model's
//! own `f`, and the exact discrete Riccati solution of the Euler-discretised LQ problem.
#![allow(dead_code)]

use pvfc::cgmres::{JacobianPoint, Shooting};
use pvfc::kernels::OcpModel;

/// Every discretisation the solver offers: single shooting with its Jacobian products at
/// either point, and multiple shooting (which always takes them at the shifted point).
pub const SCHEMES: [(Shooting, JacobianPoint); 3] = [
    (Shooting::Single, JacobianPoint::Current),
    (Shooting::Single, JacobianPoint::Shifted),
    (Shooting::Multiple, JacobianPoint::Shifted),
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

/// Weights `[q1, q2, r, s1, s2]` of the LQ test problem.
pub const LQ_P: [f64; 5] = [1.0, 0.5, 0.1, 2.0, 1.0];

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
