//! Proof that C/GMRES updates never touch the heap: a counting global allocator wraps the
//! system one, and the count over many updates (including the first, which runs the
//! initial Newton solve) must be exactly zero.
//!
//! Counted with the allocator in `alloc_counter`.

mod cgmres_common;

use cgmres_common::plant;
use pvfc::cgmres::{Cgmres, Settings, Shooting};
use pvfc::kernels::lq::Lq;
use pvfc::kernels::visual_servo::VisualServo;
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
    for shooting in [Shooting::Single, Shooting::Multiple] {
        let mut s = Settings::new(1.0, 0.01);
        s.shooting = shooting;
        s.n = 20;
        let lq = count_updates::<Lq, 2, 1, 5>(s, [1.0, 0.5, 0.1, 2.0, 1.0], [1.0, 0.0], 500);
        assert_eq!(lq, 0, "lq {shooting:?}");

        let mut s = Settings::new(0.04, 0.002);
        s.shooting = shooting;
        let p = [
            0.003, 0.001, 0.0003, 0.0001, 0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0,
            30.0, 30.0, 30.0, 300.0, 1.0,
        ];
        let c = core::f64::consts::FRAC_1_SQRT_2;
        let x0 = [
            0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
        ];
        let vs = count_updates::<VisualServo, 14, 12, 17>(s, p, x0, 500);
        assert_eq!(vs, 0, "visual servo {shooting:?}");
    }
}
