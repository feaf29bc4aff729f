//! The visual motion observer converges from a perturbed initial estimate, with the camera
//! static and moving (docs/notes/observer.md).

mod paper;

use nalgebra::Vector3;
use paper::camera;
use pvfc::observer::VisualMotionObserver;
use pvfc::se3::{self, Pose, Twist};

fn g_co0() -> Pose {
    Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::new(0.05, -0.1, 0.3))
}

/// 3 cm / 5 cm of position and ~8 degrees of rotation off.
fn perturbation() -> Twist {
    Twist::new(0.03, -0.02, 0.05, 0.05, -0.08, 0.1)
}

/// Observer gain (u_e = K_E e_e) and period: K_E dt = 0.1 keeps the discrete error dynamics
/// e <- (1 - K_E dt) e well inside the stable range, and 3 s give a factor e^-30 ~ 1e-13.
const K_E: f64 = 10.0;
const DT: f64 = 0.01;
const STEPS: usize = 300;

/// Runs plant and observer; returns the estimation error `|log(gbar^-1 g_co)|` per step.
fn run(mut v_wc: impl FnMut(f64) -> Twist, noise_std: f64, steps: usize) -> Vec<f64> {
    let model = camera();
    let mut rng = pvfc_tests::Rng::new(42);
    let mut g_co = g_co0();
    let mut obs = VisualMotionObserver::new(g_co.compose(&se3::exp(&perturbation())));
    let mut errs = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * DT;
        let mut f = model.project(&g_co);
        f.iter_mut().for_each(|v| *v += noise_std * rng.normal());
        let (e_e, _) = obs.estimation_error(&model, &f).unwrap();
        let v = v_wc(t);
        obs.propagate(&v, &(e_e * K_E), DT).unwrap();
        g_co = se3::exp(&(-v * DT)).compose(&g_co);
        errs.push(se3::log(&obs.estimate().inverse_compose(&g_co)).norm());
    }
    errs
}

fn check_convergence(errs: &[f64], label: &str) {
    let e0 = se3::log(&se3::exp(&perturbation())).norm();
    // The energy argument makes the error decay every step; allow rounding at the floor.
    for w in errs.windows(2) {
        assert!(
            w[1] <= w[0] * 0.99 || w[1] < 1e-12,
            "{label}: error grew {} -> {}",
            w[0],
            w[1]
        );
    }
    let last = *errs.last().unwrap();
    assert!(last < 1e-10 * e0.max(1.0), "{label}: final error {last:e}");
    // Rate: after 1 s the linearised factor is 0.9^100 ~ 3e-5.
    assert!(errs[99] < 1e-3 * e0, "{label}: error {:e} at 1 s", errs[99]);
}

#[test]
fn converges_with_static_camera() {
    let errs = run(|_| Twist::zeros(), 0.0, STEPS);
    check_convergence(&errs, "static");
}

#[test]
fn converges_with_moving_camera() {
    let errs = run(
        |t| {
            Twist::new(
                0.05 * (2.0 * t).sin(),
                0.04 * (3.0 * t).cos(),
                0.02 * t.sin(),
                0.1 * (1.5 * t).sin(),
                -0.1 * (2.0 * t).cos(),
                0.2 * t.sin(),
            )
        },
        0.0,
        STEPS,
    );
    check_convergence(&errs, "moving");
}

#[test]
fn pixel_noise_gives_the_predicted_error_spread() {
    // Linearised, the error obeys e <- (1 - a) e + a J^+ n with a = K_E dt and white pixel
    // noise n of std sigma, so its stationary covariance is a/(2 - a) sigma^2 (J^T J)^-1 and
    // E|e|^2 = a/(2 - a) sigma^2 tr((J^T J)^-1). The tail of 2000 samples with a correlation
    // time of ~10 steps averages ~200 independent values: the RMS is within ~10% of the
    // prediction; 0.7..1.4 leaves room for the linearisation.
    let sigma = 0.5;
    let errs = run(|_| Twist::zeros(), sigma, 2300);
    let tail = &errs[300..];
    let rms = (tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64).sqrt();
    let j = camera().jacobian(&g_co0());
    let cov = j.gram().try_inverse().unwrap();
    let a = K_E * DT;
    let predicted = (a / (2.0 - a) * sigma * sigma * cov.trace()).sqrt();
    let ratio = rms / predicted;
    assert!(
        (0.7..1.4).contains(&ratio),
        "rms {rms:e}, predicted {predicted:e}"
    );
}
