//! Kernel proof (valid for any model: a failure here means a generated derivative is wrong,
//! not that a model changed). Every derivative the code generator emits agrees with central
//! finite differences of the function it differentiates, and with the paper's closed forms
//! written out by hand.
//!
//! Central differences with step h have truncation error h^2 |f'''| / 6 and rounding error
//! about eps |f| / h. With h = 1e-5 on O(1)-scaled quantities both stay below 1e-9, so a
//! norm-wise relative tolerance of 1e-6 keeps three orders of margin while a wrong term (a
//! sign, a factor 2, a missing product) shows up at 1e-2 or more.

use nalgebra::{Matrix3, SMatrix, Vector3};
use pvfc_kernels::OcpModel;
use pvfc_kernels::camera;
use pvfc_kernels::visual_servo::{NU as VS_NU, NX as VS_NX};
use pvfc_tests::{Rng, col_major, hat, relative_error, rotation_of, se3_exp};

const H: f64 = 1e-5;
const FD_TOLERANCE: f64 = 1e-6;
const SAMPLES: usize = 25;

/// Central difference of a scalar function of an array along each coordinate.
fn gradient_fd<const N: usize>(
    x: &[f64; N],
    h: f64,
    mut g: impl FnMut(&[f64; N]) -> f64,
) -> [f64; N] {
    std::array::from_fn(|i| {
        let (mut xp, mut xm) = (*x, *x);
        xp[i] += h;
        xm[i] -= h;
        (g(&xp) - g(&xm)) / (2.0 * h)
    })
}

struct Point<const NX: usize, const NU: usize, const NP: usize> {
    x: [f64; NX],
    u: [f64; NU],
    lmd: [f64; NX],
    p: [f64; NP],
}

/// Central difference of an array-valued function along the line `s -> g(s)` at `s = 0`.
fn directional_fd<const N: usize>(h: f64, mut g: impl FnMut(f64) -> [f64; N]) -> [f64; N] {
    let (plus, minus) = (g(h), g(-h));
    std::array::from_fn(|i| (plus[i] - minus[i]) / (2.0 * h))
}

/// `a + s d` element by element.
fn along<const N: usize>(a: &[f64; N], d: &[f64; N], s: f64) -> [f64; N] {
    std::array::from_fn(|i| a[i] + s * d[i])
}

/// `(H_x, H_u)` at `(x, u, lmd) + s (dx, du, dlmd)`.
fn costate_along<M: OcpModel<NX, NU, NP>, const NX: usize, const NU: usize, const NP: usize>(
    x: &[f64; NX],
    u: &[f64; NU],
    lmd: &[f64; NX],
    p: &[f64; NP],
    (dx, du, dlmd): (&[f64; NX], &[f64; NU], &[f64; NX]),
    s: f64,
) -> ([f64; NX], [f64; NU]) {
    let (mut hx, mut hu) = ([0.0; NX], [0.0; NU]);
    let (xs, us, ls) = (along(x, dx, s), along(u, du, s), along(lmd, dlmd, s));
    M::costate(&xs, &us, &ls, p, &mut hx, &mut hu);
    (hx, hu)
}

/// The tangent (jvp) kernels against central differences of the functions they
/// differentiate, along random directions of unit scale in every argument at once.
fn check_tangents<M: OcpModel<NX, NU, NP>, const NX: usize, const NU: usize, const NP: usize>(
    k: usize,
    Point { x, u, lmd, p }: &Point<NX, NU, NP>,
) {
    let name = M::NAME;
    // Directions from a stream of their own, so the points the other checks use stay put.
    let mut rng = Rng::new(1000 + k as u64);
    let (dx, du, dlmd): ([f64; NX], [f64; NU], [f64; NX]) =
        (rng.normals(1.0), rng.normals(1.0), rng.normals(1.0));

    let mut df = [0.0; NX];
    M::f_jvp(x, u, p, &dx, &du, &mut df);
    let fd = directional_fd(H, |s| {
        let mut out = [0.0; NX];
        M::f(&along(x, &dx, s), &along(u, &du, s), p, &mut out);
        out
    });
    assert!(
        relative_error(&df, &fd, 1.0) < FD_TOLERANCE,
        "{name} f_jvp at point {k}: {df:?} vs {fd:?}"
    );

    let (mut dhx, mut dhu) = ([0.0; NX], [0.0; NU]);
    M::costate_jvp(x, u, lmd, p, &dx, &du, &dlmd, &mut dhx, &mut dhu);
    let costate_at = |s: f64| costate_along::<M, NX, NU, NP>(x, u, lmd, p, (&dx, &du, &dlmd), s);
    let fd_hx = directional_fd(H, |s| costate_at(s).0);
    let fd_hu = directional_fd(H, |s| costate_at(s).1);
    assert!(
        relative_error(&dhx, &fd_hx, 1.0) < FD_TOLERANCE,
        "{name} costate_jvp H_x at point {k}: {dhx:?} vs {fd_hx:?}"
    );
    assert!(
        relative_error(&dhu, &fd_hu, 1.0) < FD_TOLERANCE,
        "{name} costate_jvp H_u at point {k}: {dhu:?} vs {fd_hu:?}"
    );

    // The stored-Hessian form of the same tangent, from the point's own Hessian: equal to
    // rounding (two tapes of the same derivative).
    let mut hzz = vec![0.0; M::NH];
    M::hessian(x, u, lmd, p, &mut hzz);
    let (mut thx, mut thu) = ([0.0; NX], [0.0; NU]);
    M::costate_tangent(x, u, p, &hzz, &dx, &du, &dlmd, &mut thx, &mut thu);
    for (stored, direct, what) in [(&thx[..], &dhx[..], "H_x"), (&thu[..], &dhu[..], "H_u")] {
        assert!(
            relative_error(stored, direct, 1.0) < 1e-13,
            "{name} costate_tangent {what} differs from costate_jvp at point {k}"
        );
    }
    // And hessian is the Hessian: its lower triangle against central differences of H_x
    // and H_u along each coordinate of z = (x, u), read back through costate_tangent on the
    // unit vectors (with dlmd = 0 it is H_zz times the direction).
    for j in 0..NX + NU {
        let (mut ex, mut eu) = ([0.0; NX], [0.0; NU]);
        if j < NX {
            ex[j] = 1.0;
        } else {
            eu[j - NX] = 1.0;
        }
        let (mut col_x, mut col_u) = ([0.0; NX], [0.0; NU]);
        M::costate_tangent(x, u, p, &hzz, &ex, &eu, &[0.0; NX], &mut col_x, &mut col_u);
        let column_at =
            |s: f64| costate_along::<M, NX, NU, NP>(x, u, lmd, p, (&ex, &eu, &[0.0; NX]), s);
        let fd_x = directional_fd(H, |s| column_at(s).0);
        let fd_u = directional_fd(H, |s| column_at(s).1);
        assert!(
            relative_error(&col_x, &fd_x, 1.0) < FD_TOLERANCE
                && relative_error(&col_u, &fd_u, 1.0) < FD_TOLERANCE,
            "{name} hessian column {j} at point {k}"
        );
    }

    let mut dphix = [0.0; NX];
    M::phix_jvp(x, p, &dx, &mut dphix);
    let fd = directional_fd(H, |s| {
        let mut out = [0.0; NX];
        M::phix(&along(x, &dx, s), p, &mut out);
        out
    });
    assert!(
        relative_error(&dphix, &fd, 1.0) < FD_TOLERANCE,
        "{name} phix_jvp at point {k}: {dphix:?} vs {fd:?}"
    );
}

fn check_ocp<M: OcpModel<NX, NU, NP>, const NX: usize, const NU: usize, const NP: usize>(
    points: &[Point<NX, NU, NP>],
) {
    for (k, point) in points.iter().enumerate() {
        check_tangents::<M, NX, NU, NP>(k, point);
    }
    for (k, Point { x, u, lmd, p }) in points.iter().enumerate() {
        let name = M::NAME;
        let ham = |x: &[f64; NX], u: &[f64; NU], l: &[f64; NX]| M::hamiltonian(x, u, l, p);

        let mut hx = [0.0; NX];
        M::hx(x, u, lmd, p, &mut hx);
        let fd = gradient_fd(x, H, |xx| ham(xx, u, lmd));
        assert!(
            relative_error(&hx, &fd, 1.0) < FD_TOLERANCE,
            "{name} H_x at point {k}: {hx:?} vs {fd:?}"
        );

        let mut hu = [0.0; NU];
        M::hu(x, u, lmd, p, &mut hu);
        let fd = gradient_fd(u, H, |uu| ham(x, uu, lmd));
        assert!(
            relative_error(&hu, &fd, 1.0) < FD_TOLERANCE,
            "{name} H_u at point {k}: {hu:?} vs {fd:?}"
        );

        // H is linear in lmd with slope f: the difference is exact up to rounding.
        let mut dx = [0.0; NX];
        M::f(x, u, p, &mut dx);
        let fd = gradient_fd(lmd, H, |ll| ham(x, u, ll));
        assert!(
            relative_error(&dx, &fd, 1.0) < FD_TOLERANCE,
            "{name} f vs H_lmd at point {k}"
        );

        let mut phix = [0.0; NX];
        M::phix(x, p, &mut phix);
        let fd = gradient_fd(x, H, |xx| M::terminal(xx, p));
        assert!(
            relative_error(&phix, &fd, 1.0) < FD_TOLERANCE,
            "{name} F_x at point {k}: {phix:?} vs {fd:?}"
        );

        // H = l + lmd^T f, from three separately generated kernels.
        let h = M::hamiltonian(x, u, lmd, p);
        let sum = M::l(x, u, p) + lmd.iter().zip(&dx).map(|(a, b)| a * b).sum::<f64>();
        assert!(
            (h - sum).abs() <= 1e-12 * (1.0 + h.abs()),
            "{name} H != l + lmd^T f at point {k}"
        );

        // The fused stage kernel is a separate tape; it must agree with the single ones.
        let (mut sdx, mut shx, mut shu) = ([0.0; NX], [0.0; NX], [0.0; NU]);
        M::stage(x, u, lmd, p, &mut sdx, &mut shx, &mut shu);
        for (fused, single, what) in [
            (&sdx[..], &dx[..], "f"),
            (&shx[..], &hx[..], "H_x"),
            (&shu[..], &hu[..], "H_u"),
        ] {
            assert!(
                relative_error(fused, single, 1.0) < 1e-13,
                "{name} fused stage {what} differs at point {k}"
            );
        }
        // So is the fused costate kernel of the backward sweep.
        let (mut chx, mut chu) = ([0.0; NX], [0.0; NU]);
        M::costate(x, u, lmd, p, &mut chx, &mut chu);
        for (fused, single, what) in [(&chx[..], &hx[..], "H_x"), (&chu[..], &hu[..], "H_u")] {
            assert!(
                relative_error(fused, single, 1.0) < 1e-13,
                "{name} fused costate {what} differs at point {k}"
            );
        }
    }
}

/// Random points of the visual-servo state layout (every visual-servo model's state begins
/// with it; any states after its 14 are drawn at the scale of the positions), with `NP`
/// random positive parameters.
fn visual_servo_points<const NX: usize, const NP: usize>(seed: u64) -> Vec<Point<NX, VS_NU, NP>> {
    let mut rng = Rng::new(seed);
    (0..SAMPLES)
        .map(|_| {
            let mut x = [0.0; NX];
            x[0..3].copy_from_slice(&rng.normals::<3>(0.3));
            // Non-unit quaternions too: the kernels are exact for any q != 0.
            let s1 = rng.range(0.7, 1.3);
            x[3..7].copy_from_slice(&rng.unit_quaternion().map(|c| c * s1));
            x[7..10].copy_from_slice(&rng.normals::<3>(0.3));
            let s2 = rng.range(0.7, 1.3);
            x[10..14].copy_from_slice(&rng.unit_quaternion().map(|c| c * s2));
            for v in &mut x[VS_NX..] {
                *v = rng.normals::<1>(0.3)[0];
            }
            Point {
                x,
                u: rng.normals(1.0),
                lmd: rng.normals(1.0),
                p: std::array::from_fn(|_| rng.range(0.01, 2.0)),
            }
        })
        .collect()
}

#[test]
fn visual_servo_derivatives_match_finite_differences() {
    use pvfc_kernels::visual_servo::{NP, VisualServo};
    check_ocp::<VisualServo, VS_NX, VS_NU, NP>(&visual_servo_points::<VS_NX, NP>(7));
}

#[test]
fn visual_servo_depth_derivatives_match_finite_differences() {
    // The model-change example: one more parameter and cost term, the same checks.
    use pvfc_kernels::visual_servo_depth::{NP, VisualServoDepth};
    check_ocp::<VisualServoDepth, VS_NX, VS_NU, NP>(&visual_servo_points::<VS_NX, NP>(11));
}

#[test]
fn visual_servo_integral_derivatives_match_finite_differences() {
    // The example of a model that appends states: the integral z of p_ec after the paper's
    // 14, one more parameter and cost term, the same checks on the whole state.
    use pvfc_kernels::visual_servo::{self, VisualServo};
    use pvfc_kernels::visual_servo_integral::{NP, NX, VisualServoIntegral};
    let points = visual_servo_points::<NX, NP>(13);
    check_ocp::<VisualServoIntegral, NX, VS_NU, NP>(&points);
    // And the model is the derivation's: the paper's on its states, dz/dt = p_ec, and the
    // stage cost the paper's plus q_iz |z|^2 (q_iz the last parameter), the terminal cost
    // the paper's.
    for (k, Point { x, u, p, .. }) in points.iter().enumerate() {
        let x14: [f64; VS_NX] = x[..VS_NX].try_into().unwrap();
        let p_paper: [f64; visual_servo::NP] = p[..visual_servo::NP].try_into().unwrap();
        let (mut dx, mut dx14) = ([0.0; NX], [0.0; VS_NX]);
        VisualServoIntegral::f(x, u, p, &mut dx);
        VisualServo::f(&x14, u, &p_paper, &mut dx14);
        assert!(relative_error(&dx[..VS_NX], &dx14, 1.0) < 1e-14, "f at {k}");
        assert_eq!(dx[VS_NX..], x[..3], "dz/dt = p_ec at {k}");
        let z2: f64 = x[VS_NX..].iter().map(|z| z * z).sum();
        let l = VisualServo::l(&x14, u, &p_paper) + p[NP - 1] * z2;
        let li = VisualServoIntegral::l(x, u, p);
        assert!(
            (li - l).abs() <= 1e-13 * (1.0 + l.abs()),
            "l at {k}: {li} vs {l}"
        );
        let (ti, t) = (
            VisualServoIntegral::terminal(x, p),
            VisualServo::terminal(&x14, &p_paper),
        );
        assert!(
            (ti - t).abs() <= 1e-13 * (1.0 + t.abs()),
            "F at {k}: {ti} vs {t}"
        );
    }
}

#[test]
fn lq_derivatives_match_finite_differences() {
    let mut rng = Rng::new(11);
    let points: Vec<Point<2, 1, 5>> = (0..SAMPLES)
        .map(|_| Point {
            x: rng.normals(1.0),
            u: rng.normals(1.0),
            lmd: rng.normals(1.0),
            p: std::array::from_fn(|_| rng.range(0.1, 2.0)),
        })
        .collect();
    check_ocp::<pvfc_kernels::lq::Lq, 2, 1, 5>(&points);
}

/// The `ocp` models the tests above check, by name.
const CHECKED_OCP_MODELS: [&str; 4] = [
    "lq",
    "visual_servo",
    "visual_servo_depth",
    "visual_servo_integral",
];

/// Every `ocp` model the generator emits has its test above: a model added to the
/// derivations fails here, by name, until it gets one (each test is one call of
/// `check_ocp` with the model's type, which a table of models cannot give).
#[test]
fn every_ocp_model_has_a_finite_difference_proof() {
    let mut generated: Vec<&str> = pvfc_kernels::MODELS
        .iter()
        .filter(|m| m.kind == "ocp")
        .map(|m| m.name)
        .collect();
    generated.sort_unstable();
    assert_eq!(
        generated, CHECKED_OCP_MODELS,
        "the generated ocp models against those with a finite-difference test in \
         tests/kernel_proof_finite_differences.rs: add one like \
         visual_servo_depth_derivatives_match_finite_differences for each new model"
    );
}

/// A pose with its point at depth 1..1.6 m of either sign, and random intrinsics.
struct CameraPoint {
    rotation: Matrix3<f64>,
    position: Vector3<f64>,
    point: [f64; 3],
    intrinsics: [f64; 2],
}

fn camera_points(seed: u64) -> Vec<CameraPoint> {
    let mut rng = Rng::new(seed);
    (0..SAMPLES)
        .map(|_| {
            let depth = if rng.uniform() < 0.5 { -1.3 } else { 1.3 };
            CameraPoint {
                rotation: rotation_of(&rng.unit_quaternion()),
                position: Vector3::new(rng.range(-0.2, 0.2), rng.range(-0.2, 0.2), depth),
                point: std::array::from_fn(|_| rng.range(-0.1, 0.1)),
                intrinsics: [rng.range(800.0, 1200.0), rng.range(800.0, 1200.0)],
            }
        })
        .collect()
}

fn project(rotation: &Matrix3<f64>, position: &Vector3<f64>, c: &CameraPoint) -> [f64; 2] {
    let mut f = [0.0; 2];
    camera::point_projection(
        &col_major(rotation),
        &(*position).into(),
        &c.point,
        &c.intrinsics,
        &mut f,
    );
    f
}

/// One point's rows of J_L in eq. (23), written out:
/// [[lx/z, 0, -lx x/z^2], [0, ly/z, -ly y/z^2]] R [I, -hat(p_oi)].
fn jacobian_eq23(c: &CameraPoint) -> SMatrix<f64, 2, 6> {
    let po = Vector3::from(c.point);
    let pc = c.rotation * po + c.position;
    let (lx, ly) = (c.intrinsics[0], c.intrinsics[1]);
    let proj = SMatrix::<f64, 2, 3>::new(
        lx / pc.z,
        0.0,
        -lx * pc.x / (pc.z * pc.z),
        0.0,
        ly / pc.z,
        -ly * pc.y / (pc.z * pc.z),
    );
    let mut lift = SMatrix::<f64, 3, 6>::zeros();
    lift.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    lift.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hat(&po)));
    proj * c.rotation * lift
}

#[test]
fn point_jacobian_is_the_body_frame_derivative_of_the_projection() {
    for (k, c) in camera_points(3).iter().enumerate() {
        let mut jac = [0.0; 12];
        camera::point_jacobian(
            &col_major(&c.rotation),
            &c.position.into(),
            &c.point,
            &c.intrinsics,
            &mut jac,
        );
        let generated = SMatrix::<f64, 2, 6>::from_column_slice(&jac);

        // d/d(eps) f(g exp(eps^)) by central differences with the exact exponential.
        let mut fd = SMatrix::<f64, 2, 6>::zeros();
        for j in 0..6 {
            let mut e = [0.0; 6];
            let side = |sign: f64, e: &mut [f64; 6]| {
                e[j] = sign * H;
                let (r, t) = se3_exp(e);
                project(&(c.rotation * r), &(c.position + c.rotation * t), c)
            };
            let (fp, fm) = (side(1.0, &mut e), side(-1.0, &mut e));
            for i in 0..2 {
                fd[(i, j)] = (fp[i] - fm[i]) / (2.0 * H);
            }
        }
        let err = relative_error(generated.as_slice(), fd.as_slice(), 1.0);
        assert!(
            err < FD_TOLERANCE,
            "point {k}: J_i vs finite differences, relative error {err:e}"
        );

        let closed = jacobian_eq23(c);
        let err = relative_error(generated.as_slice(), closed.as_slice(), 1.0);
        assert!(
            err < 1e-13,
            "point {k}: J_i vs eq. (23), relative error {err:e}"
        );
    }
}

/// One image coordinate with its final value strictly inside random bounds.
struct TermPoint {
    feature: f64,
    final_feature: f64,
    bounds: [f64; 2],
    kappa: f64,
    gain: f64,
}

fn term_points(seed: u64) -> Vec<TermPoint> {
    let mut rng = Rng::new(seed);
    (0..4 * SAMPLES)
        .map(|k| {
            let lo = rng.range(-400.0, 0.0);
            let hi = lo + rng.range(100.0, 800.0);
            let inside = |rng: &mut Rng| lo + (hi - lo) * rng.range(0.02, 0.98);
            TermPoint {
                feature: inside(&mut rng),
                final_feature: inside(&mut rng),
                bounds: [lo, hi],
                // Integer kappa (the paper's 2) and non-integer ones.
                kappa: if k % 2 == 0 { 2.0 } else { rng.range(1.0, 3.0) },
                gain: rng.range(0.05, 0.2),
            }
        })
        .collect()
}

/// `(s, k s, ds/df)` of the coordinate at `feature`.
fn term(t: &TermPoint, feature: f64) -> [f64; 3] {
    let (mut s, mut ks, mut slope) = ([0.0], [0.0], [0.0]);
    camera::nav_term(
        &[feature],
        &[t.final_feature],
        &t.bounds,
        &[t.kappa],
        &[t.gain],
        &mut s,
        &mut ks,
        &mut slope,
    );
    [s[0], ks[0], slope[0]]
}

/// `s` of eq. (31) and `ds/df`, eq. (35)'s factor, written out with eta^(2 kappa - 1) as
/// eta (eta^2)^(kappa - 1).
fn term_eq31_35(t: &TermPoint) -> (f64, f64) {
    let [lo, hi] = t.bounds;
    let eta = |v: f64| 2.0 * v / (hi - lo) - (hi + lo) / (hi - lo);
    let (e, ef, k) = (eta(t.feature), eta(t.final_feature), t.kappa);
    let e2k = (e * e).powf(k);
    let s = (e - ef) / (1.0 - e2k).powf(1.0 / (2.0 * k));
    let ds = 2.0 / (hi - lo) * (1.0 - e * (e * e).powf(k - 1.0) * ef)
        / (1.0 - e2k).powf((2.0 * k + 1.0) / (2.0 * k));
    (s, ds)
}

#[test]
fn navigation_term_and_its_slope_match_eqs_31_and_35_and_finite_differences() {
    for (k, t) in term_points(5).iter().enumerate() {
        let [s, ks, slope] = term(t, t.feature);
        let (s_eq, ds_eq) = term_eq31_35(t);
        let err = relative_error(&[s, slope], &[s_eq, ds_eq], 1e-3);
        assert!(
            err < 1e-12,
            "point {k}: s, ds/df vs eqs. (31), (35): {err:e}"
        );
        assert_eq!(ks, t.gain * s, "point {k}: k s");
        // ds/df by central differences of s: h = 1e-3 px keeps the truncation (h^2 times the
        // third derivative) and the rounding (1e-16 / h) far below the slope's ~1e-3 / px.
        let fd = gradient_fd(&[t.feature], 1e-3, |f| term(t, f[0])[0])[0];
        let err = relative_error(&[slope], &[fd], 1e-3);
        assert!(
            err < FD_TOLERANCE,
            "point {k}: ds/df vs finite differences, relative error {err:e}"
        );
    }
}

#[test]
fn navigation_term_is_zero_exactly_at_the_goal() {
    for t in term_points(9) {
        let [s, ks, slope] = term(&t, t.final_feature);
        assert_eq!((s, ks), (0.0, 0.0));
        // The gradient (k s) ds/df vanishes with it; the slope itself does not.
        assert!(slope.is_finite() && slope != 0.0);
    }
}

#[test]
fn navigation_map_and_its_derivative_match_the_closed_forms() {
    let mut rng = Rng::new(21);
    for k in 0..SAMPLES {
        let phibar = if k == 0 { 0.0 } else { rng.range(0.0, 4.0) };
        let (mut phi, mut phi_phibar) = ([0.0], [0.0]);
        camera::nav_map(&[phibar], &mut phi, &mut phi_phibar);
        assert!((phi[0] - phibar / (1.0 + phibar)).abs() < 1e-15, "{k}: phi");
        assert!(
            (phi_phibar[0] - 1.0 / ((1.0 + phibar) * (1.0 + phibar))).abs() < 1e-15,
            "{k}: d phi / d phibar"
        );
        let fd = gradient_fd(&[phibar], H, |x| {
            let mut phi = [0.0];
            camera::nav_map(&[x[0]], &mut phi, &mut [0.0]);
            phi[0]
        });
        let err = relative_error(&phi_phibar, &fd, 1e-3);
        assert!(
            err < FD_TOLERANCE,
            "{k}: nav_map vs finite differences {err:e}"
        );
    }
}

/// A pose and a final pose for the pose energy of the hybrid navigation function.
struct PosePair {
    rotation: Matrix3<f64>,
    position: Vector3<f64>,
    final_rotation: Matrix3<f64>,
    final_position: Vector3<f64>,
}

fn pose_pairs(seed: u64) -> Vec<PosePair> {
    let mut rng = Rng::new(seed);
    (0..SAMPLES)
        .map(|_| PosePair {
            rotation: rotation_of(&rng.unit_quaternion()),
            position: Vector3::from(rng.normals::<3>(0.5)),
            final_rotation: rotation_of(&rng.unit_quaternion()),
            final_position: Vector3::from(rng.normals::<3>(0.5)),
        })
        .collect()
}

fn pose_energy(p: &PosePair, rotation: &Matrix3<f64>, position: &Vector3<f64>) -> (f64, [f64; 6]) {
    let (mut e, mut g) = ([0.0], [0.0; 6]);
    camera::pose_energy(
        &col_major(rotation),
        &(*position).into(),
        &col_major(&p.final_rotation),
        &p.final_position.into(),
        &mut e,
        &mut g,
    );
    (e[0], g)
}

#[test]
fn pose_energy_gradient_is_the_body_frame_derivative_of_the_energy() {
    // E = |p_e|^2 / 2 + (3 - tr R_e) / 2 for g_e = g_f^-1 g = (R_e, p_e), whose body-frame
    // gradient is [R_e^T p_e; sk(R_e)^vee].
    for (k, p) in pose_pairs(17).iter().enumerate() {
        let (energy, grad) = pose_energy(p, &p.rotation, &p.position);
        let r_e = p.final_rotation.transpose() * p.rotation;
        let p_e = p.final_rotation.transpose() * (p.position - p.final_position);
        let by_hand = 0.5 * p_e.norm_squared() + 0.5 * (3.0 - r_e.trace());
        assert!(
            (energy - by_hand).abs() < 1e-13 * (1.0 + by_hand),
            "point {k}: E"
        );
        let fd: [f64; 6] = gradient_fd(&[0.0; 6], H, |e| {
            let (r, t) = se3_exp(e);
            pose_energy(p, &(p.rotation * r), &(p.position + p.rotation * t)).0
        });
        let err = relative_error(&grad, &fd, 1.0);
        assert!(
            err < FD_TOLERANCE,
            "point {k}: grad E vs finite differences, relative error {err:e}"
        );
        let lin = r_e.transpose() * p_e;
        let sk = (r_e - r_e.transpose()) * 0.5;
        let closed = [lin.x, lin.y, lin.z, sk[(2, 1)], sk[(0, 2)], sk[(1, 0)]];
        let err = relative_error(&grad, &closed, 1.0);
        assert!(err < 1e-13, "point {k}: grad E vs closed form {err:e}");
    }
}
