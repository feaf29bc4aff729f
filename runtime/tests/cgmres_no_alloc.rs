//! Proof that C/GMRES updates never touch the heap: a counting global allocator wraps the
//! system one, and the count over many updates (including the first, which runs the
//! initial solve) must be exactly zero, for either start method and every path of the
//! start (trust region, Newton, curvature check, saddle escape, saddle error).
//!
//! Counted with the allocator in `alloc_counter`.

mod cgmres_common;

use cgmres_common::{LQ_P, P_SIM, plant, sim_initial_state};
use pvfc::cgmres::{Cgmres, Products, Settings, Shooting, SolverError, StartMethod};
use pvfc::kernels::lq::Lq;
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
use pvfc_tests::alloc_counter::allocations;

/// Runs `steps` closed-loop updates and returns the allocations they made.
fn count_updates<M, const NX: usize, const NU: usize, const NP: usize>(
    settings: Settings,
    p: [f64; NP],
    x0: [f64; NX],
    steps: usize,
) -> u64
where
    M: pvfc::kernels::OcpModel<NX, NU, NP>,
{
    let mut solver = Cgmres::<M, NX, NU, NP>::new(settings, p).unwrap();
    let mut x = x0;
    let dt = settings.dt;
    allocations(|| {
        for k in 0..steps {
            let t = k as f64 * dt;
            let st = solver.update(t, &x).unwrap();
            assert!(st.optimality.is_finite());
            x = plant::<M, NX, NU, NP>(&x, solver.u0(), &p, dt, 1);
        }
        // Also the non-hot-path entry points: reset and an explicit re-initialisation.
        solver.reset();
        solver.initialize(0.0, &x0).unwrap();
        solver.update(0.0, &x0).unwrap();
    })
}

#[test]
fn counter_sees_allocations() {
    // Guards against a counter that never counts (which would make the test below vacuous).
    let counted = allocations(|| drop(std::hint::black_box(vec![1.0_f64; 16])));
    assert!(counted > 0);
}

#[test]
fn updates_do_not_allocate() {
    for products in [Products::ForwardDifference, Products::Exact] {
        for shooting in [Shooting::Single, Shooting::Multiple] {
            let mut s = Settings::new(1.0, 0.01);
            s.shooting = shooting;
            s.products = products;
            s.n = 20;
            let lq = count_updates::<Lq, 2, 1, 5>(s, LQ_P, [1.0, 0.0], 500);
            assert_eq!(lq, 0, "lq {shooting:?} {products:?}");

            let mut s = Settings::new(0.04, 0.002);
            s.shooting = shooting;
            s.products = products;
            let vs = count_updates::<VisualServo, NX, NU, NP>(s, *P_SIM, sim_initial_state(), 500);
            assert_eq!(vs, 0, "visual servo {shooting:?} {products:?}");
        }
    }
}

/// The diagnostics that evaluate residuals and exact products outside an update use the
/// solver's workspace too.
#[test]
fn product_diagnostics_do_not_allocate() {
    for shooting in [Shooting::Single, Shooting::Multiple] {
        let mut s = Settings::new(0.04, 0.002);
        s.shooting = shooting;
        let x = sim_initial_state();
        let mut solver = Cgmres::<VisualServo, NX, NU, NP>::new(s, *P_SIM).unwrap();
        solver.update(0.0, &x).unwrap();
        let w = vec![[0.5; NU]; s.n];
        let mut out = vec![[0.0; NU]; s.n];
        let count = allocations(|| {
            solver.jacobian_product(0.002, &x, &w, &mut out).unwrap();
            solver.residual_of(0.002, &x, &w, &mut out).unwrap();
        });
        assert_eq!(count, 0, "{shooting:?}");
    }
}

/// The long fixed horizon, where the Newton start ends at a saddle: the minimising start
/// from `U = 0`, the Newton start with its saddle error and with the saddle accepted, and
/// the minimising start from that saddle (which escapes it) all run without allocating.
#[test]
fn initial_solves_do_not_allocate() {
    let mut s = Settings::new(1.0, 0.002);
    s.alpha = 0.0;
    let x0 = sim_initial_state();
    let mut solver = Cgmres::<VisualServo, NX, NU, NP>::new(s, *P_SIM).unwrap();
    let newton = |accept_saddle| (StartMethod::Newton, accept_saddle);
    let mut escapes = 0;
    let count = allocations(|| {
        let minimum = solver.initialize(0.0, &x0).unwrap();
        assert!(minimum.is_minimum);
        solver.reset();
        {
            let (method, accept) = newton(false);
            solver.set_start(method, accept);
        };
        let e = solver.update(0.0, &x0).unwrap_err();
        assert!(matches!(e, SolverError::SaddleStart { .. }));
        solver.reset();
        {
            let (method, accept) = newton(true);
            solver.set_start(method, accept);
        };
        solver.update(0.0, &x0).unwrap();
        solver.reset();
        solver.initialize(0.0, &x0).unwrap();
        solver.set_start(StartMethod::Minimize, false);
        escapes = solver.initialize(0.0, &x0).unwrap().saddle_escapes;
        solver.update(0.0, &x0).unwrap();
    });
    assert_eq!(count, 0);
    assert!(escapes >= 1, "the escape path was not exercised");
}
