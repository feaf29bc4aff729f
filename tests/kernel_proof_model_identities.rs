//! Kernel proof of the paper model's structure (a failure means the derived visual-servo
//! model no longer has the structure the paper's theory rests on). The structural
//! identities of the visual motion error system (docs/notes/model.md), checked on the
//! generated kernels at random states.
//!
//! With V = E(g_ec) + E(g_ee) = F / rho, dV/dt along f is F_x(x, rho = 1) . f(x, u). Both
//! identities are exact for unit quaternions, so they hold to rounding: the products summed
//! are O(1), and 1e-12 allows for the roughly 100 roundings per evaluation.

use pvfc_kernels::visual_servo::{NP, NU, NX, Params, VisualServo};
use pvfc_kernels::{OcpModel, Parameters};
use pvfc_tests::Rng;

type State = [f64; NX];
type Input = [f64; NU];

/// The model's parameter vector with these weights by name (any parameter a derivation adds
/// is left at zero, so these identities of the paper's cost keep their meaning).
fn params(q: [f64; 4], r: [f64; 12], rho: f64) -> [f64; NP] {
    let mut w = Params::from_array(&[0.0; NP]);
    (w.q_pc, w.q_rc, w.q_pe, w.q_re) = (q[0], q[1], q[2], q[3]);
    w.r = r;
    w.rho = rho;
    w.to_array()
}

/// dV/dt along the model's own f, with V read from the generated terminal-cost gradient.
fn lyapunov_rate(x: &State, u: &Input) -> f64 {
    let p = params([1.0; 4], [1.0; 12], 1.0);
    let (mut grad, mut dx) = ([0.0; NX], [0.0; NX]);
    VisualServo::phix(x, &p, &mut grad);
    VisualServo::f(x, u, &p, &mut dx);
    grad.iter().zip(&dx).map(|(a, b)| a * b).sum()
}

/// The passive output x = [p_ec; 2 w_ec q_ec,v; p_ee; 2 w_ee q_ee,v] (= [e_c; e_e]).
fn error_vector(x: &State) -> [f64; 12] {
    let mut e = [0.0; 12];
    for (block, (pos, quat)) in [(0, 3), (7, 10)].into_iter().enumerate() {
        e[6 * block..6 * block + 3].copy_from_slice(&x[pos..pos + 3]);
        for i in 0..3 {
            e[6 * block + 3 + i] = 2.0 * x[quat] * x[quat + 1 + i];
        }
    }
    e
}

/// A state whose rotations have |theta| <= max_angle (unit quaternions).
fn random_state(rng: &mut Rng, max_angle: f64) -> State {
    let mut x = [0.0; NX];
    for (pos, quat) in [(0, 3), (7, 10)] {
        x[pos..pos + 3].copy_from_slice(&rng.normals::<3>(0.3));
        let axis: [f64; 3] = rng.normals(1.0);
        let n = axis.iter().map(|a| a * a).sum::<f64>().sqrt();
        let theta = rng.range(-max_angle, max_angle);
        x[quat] = (theta / 2.0).cos();
        for i in 0..3 {
            x[quat + 1 + i] = (theta / 2.0).sin() * axis[i] / n;
        }
    }
    x
}

#[test]
fn error_system_is_passive_from_u_to_x() {
    let mut rng = Rng::new(42);
    for k in 0..200 {
        let x = random_state(&mut rng, std::f64::consts::PI);
        let u: Input = rng.normals(1.0);
        let e = error_vector(&x);
        let supplied: f64 = -e.iter().zip(&u).map(|(a, b)| a * b).sum::<f64>();
        let rate = lyapunov_rate(&x, &u);
        assert!(
            (rate - supplied).abs() <= 1e-12 * (1.0 + supplied.abs()),
            "sample {k}: dV/dt = {rate}, -x^T u = {supplied}"
        );
    }
}

/// Weights with rho^2 >= 4 q_k r_j on every block (Theorem 1's condition), some exactly at the bound.
fn stabilising_weights(rng: &mut Rng, rho: f64) -> ([f64; 4], [f64; 12]) {
    let r: [f64; 12] = std::array::from_fn(|_| rng.range(0.05, 3.0));
    let q: [f64; 4] = std::array::from_fn(|block| {
        let rmax = r[3 * block..3 * block + 3]
            .iter()
            .copied()
            .fold(0.0, f64::max);
        let bound = rho * rho / (4.0 * rmax);
        if rng.uniform() < 0.3 {
            bound
        } else {
            bound * rng.range(0.0, 1.0)
        }
    });
    (q, r)
}

fn clf_decrease(x: &State, q: [f64; 4], r: [f64; 12], rho: f64) -> f64 {
    let p = params(q, r, rho);
    let e = error_vector(x);
    let u: Input = std::array::from_fn(|j| rho / 2.0 * e[j] / r[j]);
    VisualServo::l(x, &u, &p) + rho * lyapunov_rate(x, &u)
}

#[test]
fn terminal_cost_is_a_control_lyapunov_function_under_theorem_1() {
    let mut rng = Rng::new(7);
    for k in 0..500 {
        let rho = rng.range(0.2, 3.0);
        let (q, r) = stabilising_weights(&mut rng, rho);
        let x = random_state(&mut rng, std::f64::consts::FRAC_PI_2);
        let value = clf_decrease(&x, q, r, rho);
        assert!(
            value <= 1e-12,
            "sample {k}: l + dF/dt = {value:e} > 0 with q = {q:?}, r = {r:?}, rho = {rho}"
        );
    }
}

#[test]
fn theorem_1_inequality_fails_when_its_assumptions_do() {
    // Without this the test above could pass for a kernel that made everything negative.
    let mut rng = Rng::new(9);
    let (q, r) = ([4.0; 4], [1.0; 12]); // rho^2 = 1 < 4 q r = 16
    let violated = (0..100)
        .filter(|_| clf_decrease(&random_state(&mut rng, 1.0), q, r, 1.0) > 0.0)
        .count();
    assert!(
        violated > 50,
        "only {violated} of 100 states violate the inequality"
    );
    // And with the gains fine but |theta| near pi (phi ~ 2 while sin(theta) ~ 0).
    let (q, r) = ([0.25, 0.25, 0.25, 0.25], [1.0; 12]);
    let mut x = random_state(&mut rng, 0.1);
    x[0..3].fill(0.0);
    x[7..10].fill(0.0);
    x[10..14].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    x[3..7].copy_from_slice(&[(3.0f64 / 2.0).cos(), (3.0f64 / 2.0).sin(), 0.0, 0.0]); // theta = 3 rad
    assert!(clf_decrease(&x, q, r, 1.0) > 0.0);
}

/// The generated `error_vector` kernel (the output the passivity law and the simulator's
/// records use) is the passive output written out above, for unit quaternions, and is
/// unchanged by scaling a quaternion (it encodes the rotation of any non-zero q).
#[test]
fn generated_error_vector_is_the_passive_output() {
    let mut rng = Rng::new(13);
    for k in 0..200 {
        let x = random_state(&mut rng, std::f64::consts::PI);
        let mut e = [0.0; 12];
        pvfc_kernels::visual_servo::error_vector(&x, &mut e);
        let expected = error_vector(&x);
        let mut scaled = x;
        scaled[3..7].iter_mut().for_each(|c| *c *= 2.5);
        scaled[10..14].iter_mut().for_each(|c| *c *= 0.4);
        let mut e_scaled = [0.0; 12];
        pvfc_kernels::visual_servo::error_vector(&scaled, &mut e_scaled);
        for j in 0..12 {
            assert!((e[j] - expected[j]).abs() < 1e-15, "sample {k}, e[{j}]");
            assert!(
                (e_scaled[j] - expected[j]).abs() < 1e-15,
                "sample {k}, scaled e[{j}]"
            );
        }
    }
}
