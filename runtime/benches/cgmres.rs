//! One C/GMRES update on the visual-servo model at the paper's setting (T = 0.04 s, N = 10,
//! kmax = 10, 2 ms period) and at T = 10 s, N = 200 (which the paper could not compute
//! within a period), for both shooting methods and both kinds of Jacobian products, with
//! every update taking all `kmax` directions (`gmres_rtol = 0`) and, for forward
//! differences, stopping at a relative GMRES residual (1e-10 at N = 10, 1e-6 at N = 200,
//! where the Krylov space fills more slowly; docs/notes/cgmres.md).
//!
//! Each measured update is part of a closed loop (the plant is advanced between updates,
//! outside the timed region), after a warm-up that grows the horizon to its final length,
//! so the timings are of representative iterates, not of a frozen or converged state.
//!
//! Run: `cargo bench -p pvfc --bench cgmres -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use pvfc::cgmres::{Cgmres, Products, Settings, Shooting};
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
use pvfc::kernels::{OcpModel, Parameters};

const DT: f64 = 0.002;

fn initial_state() -> [f64; NX] {
    let c = core::f64::consts::FRAC_1_SQRT_2;
    [
        0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]
}

/// Explicit Euler step of the plant under the held input (cheap; only keeps x moving).
fn plant(x: &mut [f64; NX], u: &[f64; NU], p: &[f64; NP]) {
    let mut dx = [0.0; NX];
    VisualServo::f(x, u, p, &mut dx);
    for (a, d) in x.iter_mut().zip(&dx) {
        *a += DT * d;
    }
}

fn bench_updates(c: &mut Criterion) {
    let cases = [
        ("T=0.04s N=10", 0.04, 10, 1e-10),
        ("T=10s N=200", 10.0, 200, 1e-6),
    ];
    let p = pvfc_tests::paper_weights("paper-simulation").to_array();
    let mut group = c.benchmark_group("cgmres_update");
    for (label, tf, n, rtol) in cases {
        for (shooting, products, gmres_rtol) in [
            (Shooting::Single, Products::ForwardDifference, 0.0),
            (Shooting::Multiple, Products::ForwardDifference, 0.0),
            (Shooting::Single, Products::Exact, 0.0),
            (Shooting::Multiple, Products::Exact, 0.0),
            (Shooting::Single, Products::ForwardDifference, rtol),
            (Shooting::Multiple, Products::ForwardDifference, rtol),
        ] {
            let mut s = Settings::new(tf, DT);
            s.n = n;
            s.kmax = 10;
            s.gmres_rtol = gmres_rtol;
            s.shooting = shooting;
            s.products = products;
            let mut solver = Cgmres::<VisualServo, NX, NU, NP>::new(s, p).unwrap();
            let mut x = initial_state();
            let mut t = 0.0;
            // Warm-up: 0.5 s of closed loop, the horizon reaches 99% of T_f.
            for _ in 0..250 {
                solver.update(t, &x).unwrap();
                plant(&mut x, solver.u0(), &p);
                t += DT;
            }
            // Measured updates cover 0.5 s .. 1.5 s of the scenario, then restart from the
            // warm snapshot: a longer run would converge into subnormal numbers, whose slow
            // arithmetic is not representative of a working controller.
            let snapshot = (solver.clone(), x, t);
            let mut since = 0;
            let mut name = match products {
                Products::ForwardDifference => format!("{label} {shooting:?}"),
                Products::Exact => format!("{label} {shooting:?} exact"),
            };
            if gmres_rtol > 0.0 {
                name += &format!(" gmres_rtol={gmres_rtol:e}");
            }
            group.bench_function(name, |b| {
                b.iter_custom(|iters| {
                    let mut total = Duration::ZERO;
                    for _ in 0..iters {
                        if since == 500 {
                            solver.clone_from(&snapshot.0);
                            (x, t, since) = (snapshot.1, snapshot.2, 0);
                        }
                        let start = Instant::now();
                        let status = solver.update(black_box(t), black_box(&x)).unwrap();
                        total += start.elapsed();
                        black_box(status);
                        plant(&mut x, solver.u0(), &p);
                        t += DT;
                        since += 1;
                    }
                    total
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_updates);
criterion_main!(benches);
