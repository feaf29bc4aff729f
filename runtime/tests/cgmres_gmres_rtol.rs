//! `Settings::gmres_rtol`: an update stops adding GMRES directions once the residual of its
//! linear system has fallen by that factor. On the paper's setting the Krylov space is
//! nearly invariant after about six of the ten directions (docs/notes/cgmres.md), so a
//! tolerance far below the forward-difference products' own accuracy already halves the
//! directions. Checked here: that it does, in every scheme, and that the closed loop is the
//! one of all `kmax` directions (the semantics of the stop itself are unit-tested in
//! `gmres.rs`).

mod cgmres_common;

use cgmres_common::{P_SIM, SCHEMES, plant, sim_initial_state};
use pvfc::cgmres::{Cgmres, Settings};
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;

/// A closed loop over `updates` periods: the GMRES directions of each update, the state
/// after each period, and the largest `|F|` of the iterate at the next measured state.
fn closed_loop(s: Settings, updates: usize) -> (Vec<usize>, Vec<[f64; NX]>, f64) {
    let mut solver = VsSolver::new(s, *P_SIM).unwrap();
    let mut x = sim_initial_state();
    let (mut used, mut states, mut worst) = (Vec::new(), Vec::new(), 0.0_f64);
    for k in 0..updates {
        let t = k as f64 * s.dt;
        let status = solver.update(t, &x).unwrap();
        used.push(status.gmres_iterations);
        x = plant::<VisualServo, NX, NU, NP>(&x, solver.u0(), &P_SIM, s.dt, 1);
        states.push(x);
        worst = worst.max(solver.optimality_at(t + s.dt, &x).unwrap());
    }
    (used, states, worst)
}

/// The tolerances checked, with the most directions an update may take on average with each
/// (measured over the 1.5 s from the start, generic build: 5.3 with `1e-10` and 6.8 with
/// `1e-15`, a few units of the double-precision epsilon, where the linear system is solved
/// to rounding).
const TOLERANCES: [(f64, f64); 2] = [(1e-10, 6.0), (1e-15, 7.5)];

#[test]
fn a_relative_tolerance_halves_the_directions_and_keeps_the_closed_loop() {
    for (shooting, jacobian_at, products) in SCHEMES {
        let what = format!("{shooting:?} {jacobian_at:?} {products:?}");
        let mut s = Settings::new(0.04, 0.002);
        s.shooting = shooting;
        s.jacobian_at = jacobian_at;
        s.products = products;
        let (all, states_all, worst_all) = closed_loop(s, 750);
        let mean = |d: &[usize]| d.iter().sum::<usize>() as f64 / d.len() as f64;
        // Without a tolerance every update takes kmax = 10 directions (an exact product
        // breaks down at the converged end now and then).
        assert!(mean(&all) > 9.9, "{what}: {} directions", mean(&all));
        for (rtol, most) in TOLERANCES {
            s.gmres_rtol = rtol;
            let (few, states_few, worst_few) = closed_loop(s, 750);
            assert!(
                mean(&few) < most,
                "{what}: {} directions with gmres_rtol = {rtol:e}",
                mean(&few)
            );
            assert!(few.iter().all(|&d| d <= s.kmax), "{what}");
            // The same closed loop: the states of the 1.5 s agree to within 1e-10 (measured
            // 1e-15 to 8e-13 with either tolerance: the directions left out add nothing
            // above rounding and the forward-difference products' own error), and so does
            // the tracking error the loop leaves.
            let gap = states_all
                .iter()
                .zip(&states_few)
                .flat_map(|(a, b)| a.iter().zip(b).map(|(p, q)| (p - q).abs()))
                .fold(0.0, f64::max);
            assert!(
                gap < 1e-10,
                "{what}: states differ by {gap:e} with {rtol:e}"
            );
            assert!(
                (worst_few - worst_all).abs() <= 1e-6 * worst_all,
                "{what}: max |F| {worst_all:e} with all directions, {worst_few:e} with {rtol:e}"
            );
        }
    }
}
