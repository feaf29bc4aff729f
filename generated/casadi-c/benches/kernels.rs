//! Generated Rust kernels against CasADi's C code (cc, -O3) on identical inputs.
//!
//! cargo bench -p casadi-c-kernels --bench kernels
//! PVFC_NATIVE=1 RUSTFLAGS="-C target-cpu=native" cargo bench -p casadi-c-kernels --bench kernels
//!
//! Inputs are the first CasADi fixture of each function; outputs are compared once, before
//! timing, so a fast wrong kernel cannot win.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use casadi_c_kernels as c;
use pvfc_kernels as rust;
use pvfc_kernels::visual_servo::{NP, NU, NX};

fn fixture_inputs(model: &str, function: &str) -> Vec<Vec<f64>> {
    let path = pvfc_tests::workspace_root().join(format!("generated/export/{model}.json"));
    let export = codegen::Export::load(&path).unwrap();
    export.function(function).unwrap().fixtures[0]
        .inputs
        .iter()
        .map(|v| v.iter().map(|n| n.0).collect())
        .collect()
}

fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    v.try_into().unwrap()
}

fn same(a: &[f64], b: &[f64], what: &str) {
    assert!(
        pvfc_tests::relative_error(a, b, 1.0) <= 1e-12,
        "{what}: Rust and C differ"
    );
}

fn ocp_kernels(crit: &mut Criterion) {
    let i = fixture_inputs("visual_servo", "stage");
    let (x, u, l, p) = (
        arr::<NX>(&i[0]),
        arr::<NU>(&i[1]),
        arr::<NX>(&i[2]),
        arr::<NP>(&i[3]),
    );

    let (mut a, mut b) = ([0.0; NX], [0.0; NX]);
    rust::visual_servo::f(&x, &u, &p, &mut a);
    c::visual_servo::f(&x, &u, &p, &mut b);
    same(&a, &b, "f");
    let mut g = crit.benchmark_group("visual_servo/f");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::visual_servo::f(
                black_box(&x),
                black_box(&u),
                black_box(&p),
                black_box(&mut a),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::visual_servo::f(
                black_box(&x),
                black_box(&u),
                black_box(&p),
                black_box(&mut b),
            )
        })
    });
    g.finish();

    rust::visual_servo::hx(&x, &u, &l, &p, &mut a);
    c::visual_servo::hx(&x, &u, &l, &p, &mut b);
    same(&a, &b, "hx");
    let mut g = crit.benchmark_group("visual_servo/hx");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::visual_servo::hx(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut a),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::visual_servo::hx(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut b),
            )
        })
    });
    g.finish();

    let (mut ua, mut ub) = ([0.0; NU], [0.0; NU]);
    rust::visual_servo::hu(&x, &u, &l, &p, &mut ua);
    c::visual_servo::hu(&x, &u, &l, &p, &mut ub);
    same(&ua, &ub, "hu");
    let mut g = crit.benchmark_group("visual_servo/hu");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::visual_servo::hu(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut ua),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::visual_servo::hu(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut ub),
            )
        })
    });
    g.finish();

    rust::visual_servo::phix(&x, &p, &mut a);
    c::visual_servo::phix(&x, &p, &mut b);
    same(&a, &b, "phix");
    let mut g = crit.benchmark_group("visual_servo/phix");
    g.bench_function("rust", |bn| {
        bn.iter(|| rust::visual_servo::phix(black_box(&x), black_box(&p), black_box(&mut a)))
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| c::visual_servo::phix(black_box(&x), black_box(&p), black_box(&mut b)))
    });
    g.finish();

    rust::visual_servo::costate(&x, &u, &l, &p, &mut a, &mut ua);
    c::visual_servo::costate(&x, &u, &l, &p, &mut b, &mut ub);
    same(&a, &b, "costate");
    let mut g = crit.benchmark_group("visual_servo/costate");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::visual_servo::costate(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut a),
                black_box(&mut ua),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::visual_servo::costate(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut b),
                black_box(&mut ub),
            )
        })
    });
    g.finish();

    let (mut da, mut db, mut ha, mut hb) = ([0.0; NX], [0.0; NX], [0.0; NX], [0.0; NX]);
    rust::visual_servo::stage(&x, &u, &l, &p, &mut da, &mut ha, &mut ua);
    c::visual_servo::stage(&x, &u, &l, &p, &mut db, &mut hb, &mut ub);
    same(&ha, &hb, "stage");
    let mut g = crit.benchmark_group("visual_servo/stage");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::visual_servo::stage(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut da),
                black_box(&mut ha),
                black_box(&mut ua),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::visual_servo::stage(
                black_box(&x),
                black_box(&u),
                black_box(&l),
                black_box(&p),
                black_box(&mut db),
                black_box(&mut hb),
                black_box(&mut ub),
            )
        })
    });
    g.finish();
}

/// The per-point camera kernels: one point's projection and Jacobian rows, one coordinate's
/// navigation term (a control period calls each once per point or coordinate).
fn camera_kernels(crit: &mut Criterion) {
    let i = fixture_inputs("camera", "point_projection");
    let (r, t, pt, k) = (
        arr::<9>(&i[0]),
        arr::<3>(&i[1]),
        arr::<3>(&i[2]),
        arr::<2>(&i[3]),
    );

    let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
    rust::camera::point_projection(&r, &t, &pt, &k, &mut a);
    c::camera::point_projection(&r, &t, &pt, &k, &mut b);
    same(&a, &b, "point_projection");
    let mut g = crit.benchmark_group("camera/point_projection");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::camera::point_projection(
                black_box(&r),
                black_box(&t),
                black_box(&pt),
                black_box(&k),
                black_box(&mut a),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::camera::point_projection(
                black_box(&r),
                black_box(&t),
                black_box(&pt),
                black_box(&k),
                black_box(&mut b),
            )
        })
    });
    g.finish();

    let (mut ja, mut jb) = ([0.0; 12], [0.0; 12]);
    rust::camera::point_jacobian(&r, &t, &pt, &k, &mut ja);
    c::camera::point_jacobian(&r, &t, &pt, &k, &mut jb);
    same(&ja, &jb, "point_jacobian");
    let mut g = crit.benchmark_group("camera/point_jacobian");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            rust::camera::point_jacobian(
                black_box(&r),
                black_box(&t),
                black_box(&pt),
                black_box(&k),
                black_box(&mut ja),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            c::camera::point_jacobian(
                black_box(&r),
                black_box(&t),
                black_box(&pt),
                black_box(&k),
                black_box(&mut jb),
            )
        })
    });
    g.finish();

    let i = fixture_inputs("camera", "nav_term");
    let (f, ff, bounds, kap, gain) = (
        arr::<1>(&i[0]),
        arr::<1>(&i[1]),
        arr::<2>(&i[2]),
        arr::<1>(&i[3]),
        arr::<1>(&i[4]),
    );
    let (mut a, mut b) = ([[0.0; 1]; 3], [[0.0; 1]; 3]);
    {
        let [s, k, d] = &mut a;
        rust::camera::nav_term(&f, &ff, &bounds, &kap, &gain, s, k, d);
        let [s, k, d] = &mut b;
        c::camera::nav_term(&f, &ff, &bounds, &kap, &gain, s, k, d);
    }
    same(a.as_flattened(), b.as_flattened(), "nav_term");
    let mut g = crit.benchmark_group("camera/nav_term");
    g.bench_function("rust", |bn| {
        bn.iter(|| {
            let [s, k, d] = &mut a;
            rust::camera::nav_term(
                black_box(&f),
                black_box(&ff),
                black_box(&bounds),
                black_box(&kap),
                black_box(&gain),
                black_box(s),
                black_box(k),
                black_box(d),
            )
        })
    });
    g.bench_function("casadi_c", |bn| {
        bn.iter(|| {
            let [s, k, d] = &mut b;
            c::camera::nav_term(
                black_box(&f),
                black_box(&ff),
                black_box(&bounds),
                black_box(&kap),
                black_box(&gain),
                black_box(s),
                black_box(k),
                black_box(d),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, ocp_kernels, camera_kernels);
criterion_main!(benches);
