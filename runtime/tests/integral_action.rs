//! A model that adds states runs in the control loop: `visual_servo_integral` is the paper's
//! model with the states `z`, `dz/dt = p_ec` (the integral of the camera's position error),
//! after the paper's 14, and the cost term `q_iz |z|^2`, defined in
//! `derivations/pvfc/visual_servo_integral.py` and regenerated like every model. The loop
//! measures the paper's states; the law keeps `z` itself ([`pvfc::loop_model::Augmented`]).
//! This file names the model and its parameters only: the plant, the integral the law
//! should keep and the expected behaviour are written here from the model's equations.
//!
//! * with `q_iz = 0`, `z` cannot reach the inputs: the law is the paper's;
//! * the `z` the law keeps is the Euler integral of the position error it was given;
//! * the point of integral action: under a constant velocity offset the model does not
//!   know, the paper's law settles off the target and the integral law on it;
//! * refused calls (a backwards time, a NaN state, extra states of the wrong length)
//!   change nothing, and a reset returns `z` to zero.

mod paper;

use pvfc::camera::CameraModel;
use pvfc::cgmres::{Settings, SolverError};
use pvfc::controller::{ControlLaw, ControllerError, RecedingHorizonController};
use pvfc::kernels::Parameters;
use pvfc::loop_model::{LoopModel, LoopSolver};
use pvfc::nalgebra::Vector3;
use pvfc::observer::VisualMotionObserver;
use pvfc::se3::{Pose, Twist};
use pvfc_tests::integral_params;

const DT: f64 = 0.002;
const HORIZON: f64 = 0.04;

/// A start 10 cm off the target sideways, the target straight ahead.
fn g_co0() -> Pose {
    Pose::from_rotation_vector(Vector3::new(0.05, 0.05, -1.35), Vector3::new(0.0, 0.0, 0.1))
}

fn target() -> Pose {
    Pose::from_rotation_vector(Vector3::new(-0.05, -0.05, -1.35), Vector3::zeros())
}

/// The law on a model chosen by name, as a configuration file or a binding chooses it.
fn law(name: &str, params: &[f64]) -> RecedingHorizonController<dyn LoopSolver> {
    let model = LoopModel::named(name).unwrap();
    RecedingHorizonController::on(model, Settings::new(HORIZON, DT), params).unwrap()
}

fn integral_law(q_iz: f64) -> RecedingHorizonController<dyn LoopSolver> {
    law("visual_servo_integral", &integral_params(q_iz).to_array())
}

fn paper_law() -> RecedingHorizonController<dyn LoopSolver> {
    law("visual_servo", &paper::weights().to_array())
}

/// What a closed loop did, period by period.
struct Run {
    /// The inputs `u` applied.
    inputs: Vec<[f64; 12]>,
    /// The position error `p_ec` the law was given (the packed state's first block).
    p_ec: Vec<[f64; 3]>,
    /// The law's extra states after the last period.
    extra: Vec<f64>,
    /// The true pose error `g_cd_f^-1 g_co` at the end.
    final_error: Pose,
    /// `max |eta|` of the true image over the run (1 on the edge of the field of view).
    max_eta: f64,
}

/// Closed loop (exact projection) for `steps` periods; the plant executes the commanded
/// camera velocity plus `bias` (an actuator offset that neither the model nor the
/// observer knows: the loop commits the commanded velocity).
fn run(law: RecedingHorizonController<dyn LoopSolver>, steps: usize, bias: Twist) -> Run {
    let fov = *paper::camera().fov();
    let (mut inputs, mut p_ec, mut max_eta) = (Vec::new(), Vec::new(), 0.0f64);
    let (lp, g_co) = paper::closed_loop(law, g_co0(), target(), steps, bias, |out, f| {
        max_eta = max_eta.max(fov.max_abs_eta(f));
        inputs.push(out.u.into());
        p_ec.push([
            out.estimate.state[0],
            out.estimate.state[1],
            out.estimate.state[2],
        ]);
    });
    Run {
        inputs,
        p_ec,
        extra: lp.law().solver().extra_state().to_vec(),
        final_error: target().inverse_compose(&g_co),
        max_eta,
    }
}

fn max_abs_difference(a: &[[f64; 12]], b: &[[f64; 12]]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

#[test]
fn the_model_is_listed_with_its_extra_states() {
    let model = LoopModel::named("visual_servo_integral").unwrap();
    assert_eq!(model.extra_state_names, ["z[0]", "z[1]", "z[2]"]);
    assert_eq!(model.parameter_names.last(), Some(&"q_iz"));
    let law = integral_law(1.0);
    assert_eq!(law.solver().extra_state(), [0.0; 3]);
    assert_eq!(law.solver().model_name(), "visual_servo_integral");
    // The new weight has a default: the paper's law.
    let defaults = pvfc::kernels::visual_servo_integral::Params::from(
        pvfc::kernels::visual_servo_integral::RequiredParams {
            q_pc: 1.0,
            q_rc: 1.0,
            q_pe: 1.0,
            q_re: 1.0,
            r: [1.0; 12],
            rho: 1.0,
        },
    );
    assert_eq!(defaults.q_iz, 0.0);
}

#[test]
fn with_the_integral_weight_at_zero_the_law_is_the_papers() {
    let steps = 300;
    let a = run(paper_law(), steps, Twist::zeros());
    let b = run(integral_law(0.0), steps, Twist::zeros());
    let diff = max_abs_difference(&a.inputs, &b.inputs);
    assert!(diff <= 1e-12, "max |du| {diff:e}");
    // And the integral was kept all the same (it is what a positive weight would act on).
    assert!(b.extra.iter().any(|z| z.abs() > 1e-3), "{:?}", b.extra);
}

#[test]
fn the_extra_states_are_the_euler_integral_of_the_position_error() {
    let steps = 200;
    let r = run(integral_law(Q_IZ), steps, Twist::zeros());
    // dz/dt = p_ec, the input held over each period: z at the last update is the sum of
    // p_ec dt over the periods before it.
    let mut z = [0.0f64; 3];
    for p in &r.p_ec[..steps - 1] {
        for (zi, pi) in z.iter_mut().zip(p) {
            *zi += DT * pi;
        }
    }
    for (i, (kept, integrated)) in r.extra.iter().zip(&z).enumerate() {
        assert!(
            (kept - integrated).abs() <= 1e-12,
            "z[{i}] = {kept} kept, {integrated} integrated here"
        );
    }
    assert!(z[0].hypot(z[1]) > 1e-3, "a run that moves: z = {z:?}");
}

/// The point of integral action. A constant offset of the camera's velocity that the model
/// does not know: the paper's law (proportional in effect) settles where its correction
/// cancels the offset, off the target; the integral law drives the error out.
#[test]
fn integral_action_removes_the_steady_error_of_a_velocity_offset() {
    let steps = 2000; // 4 s
    let bias = Twist::new(0.01, -0.01, 0.0, 0.0, 0.0, 0.0);
    let without = run(paper_law(), steps, bias);
    let with = run(integral_law(Q_IZ), steps, bias);
    let (e0, e1) = (without.final_error.p.norm(), with.final_error.p.norm());
    eprintln!(
        "final |p| {e0:e} m without, {e1:e} m with q_iz = {Q_IZ}; rotation {:e} / {:e} rad; \
         max |eta| {} / {}",
        without.final_error.rotation_angle(),
        with.final_error.rotation_angle(),
        without.max_eta,
        with.max_eta
    );
    // The offset's steady error under the paper's law: about |b| / K, K = rho / (2 r_1).
    assert!(
        e0 > 1e-3,
        "the offset must leave an error without: {e0:e} m"
    );
    assert!(e1 * 5.0 < e0, "{e1:e} m with against {e0:e} m without");
    assert!(e1 < 1e-4, "the camera ends at the target: {e1:e} m");
    assert!(with.final_error.rotation_angle() < 1e-3);
    assert!(with.max_eta < 1.0 && without.max_eta < 1.0);
}

/// The integral weight of the tests. With the horizon `T` short, the integral's gain on the
/// input is of the order of `q_iz T^2 / (2 r)` (the costate of `z` grows over the horizon
/// and feeds that of `p_ec`), against the position gain `rho / (2 r)`, so the weight must be
/// large beside the paper's state weights to act within seconds. Measured on the offset run
/// below: `q_iz = 300` leaves 1.5 mm after 6 s, `1500` 17 um after 4 s, `3000` overshoots
/// first.
const Q_IZ: f64 = 1500.0;

/// Refused calls change nothing: the law after them is a twin's that never saw them, bit
/// for bit; a reset returns the extra states to zero.
#[test]
fn refused_calls_change_nothing_and_reset_clears_the_extra_states() {
    let camera: CameraModel = paper::camera();
    let observer = VisualMotionObserver::new(g_co0());
    let g_cd = target();
    let estimate = |g_co: &Pose| {
        observer
            .estimate_errors(&camera, &camera.project(g_co), &g_cd)
            .unwrap()
            .0
    };
    let mut a = integral_law(Q_IZ);
    let mut b = integral_law(Q_IZ);
    let e = estimate(&g_co0());
    for k in 0..20 {
        let t = k as f64 * DT;
        assert_eq!(a.input(t, &e).unwrap(), b.input(t, &e).unwrap());
    }
    let before = a.solver().extra_state().to_vec();
    // A time before the last update's.
    let err = a.input(5.0 * DT, &e).unwrap_err();
    assert!(
        matches!(
            err,
            ControllerError::Solver(SolverError::TimeWentBackwards { .. })
        ),
        "{err:?}"
    );
    // A NaN time, and a NaN in the measured state.
    assert!(a.input(f64::NAN, &e).is_err());
    let mut bad = e;
    bad.state[1] = f64::NAN;
    let err = a.input(20.0 * DT, &bad).unwrap_err();
    assert!(
        matches!(err, ControllerError::Solver(SolverError::InvalidState(_))),
        "{err:?}"
    );
    // Extra states of the wrong length, or not finite.
    let s = a.solver_mut();
    assert!(matches!(
        s.set_extra_state(&[1.0; 2]),
        Err(SolverError::InvalidArgument { .. })
    ));
    assert!(matches!(
        s.set_extra_state(&[0.0, f64::INFINITY, 0.0]),
        Err(SolverError::NonFiniteInput { index: 1, .. })
    ));
    assert_eq!(a.solver().extra_state(), before);
    for k in 20..40 {
        let t = k as f64 * DT;
        let (ua, ub) = (a.input(t, &e).unwrap(), b.input(t, &e).unwrap());
        assert_eq!(ua, ub, "period {k}");
        assert_eq!(a.solver().extra_state(), b.solver().extra_state());
    }
    // A time so far ahead that the integral is astronomical: an error (the solver's
    // residual overflows), which a reset clears, the extra states with it.
    assert!(a.input(f64::MAX, &e).is_err());
    assert!(matches!(
        a.input(f64::MAX, &e),
        Err(ControllerError::Solver(SolverError::NeedsReset))
    ));
    a.reset();
    assert_eq!(a.solver().extra_state(), [0.0; 3]);
    assert!(!a.solver().is_initialized());
    // After the reset the law is a new one's.
    let mut fresh = integral_law(Q_IZ);
    for k in 0..5 {
        let t = 1.0 + k as f64 * DT;
        assert_eq!(a.input(t, &e).unwrap(), fresh.input(t, &e).unwrap());
    }
}

/// The extra states start from what the caller set: the initial solve takes them as they
/// are, and the law acts on them (with a positive weight, a nonzero integral changes the
/// input).
#[test]
fn set_extra_states_are_where_the_law_starts() {
    let camera: CameraModel = paper::camera();
    let observer = VisualMotionObserver::new(target());
    let estimate = observer
        .estimate_errors(&camera, &camera.project(&target()), &target())
        .unwrap()
        .0;
    let mut zero = integral_law(Q_IZ);
    let mut set = integral_law(Q_IZ);
    let z = [0.01, -0.02, 0.005];
    set.solver_mut().set_extra_state(&z).unwrap();
    set.solver_mut().initialize(0.0, &estimate.state).unwrap();
    assert_eq!(set.solver().extra_state(), z);
    // Half a second on, when the horizon has grown to nearly its final length (at t = 0 it
    // is zero, and no state can act on the input).
    let t = 0.5;
    zero.solver_mut().initialize(0.0, &estimate.state).unwrap();
    let u_zero = zero.input(t, &estimate).unwrap();
    let u_set = set.input(t, &estimate).unwrap();
    assert!(u_zero.norm() < 1e-9, "at the target with z = 0, no input");
    assert!(u_set.norm() > 1e-4, "the integral alone moves the camera");
    // At the target p_ec is zero to rounding, so z holds over a period.
    set.input(t + DT, &estimate).unwrap();
    for (kept, given) in set.solver().extra_state().iter().zip(z) {
        assert!((kept - given).abs() < 1e-15, "{kept} against {given}");
    }
}

/// The first input of the law at the target with `z` set, against the same problem written
/// out here: linearised at the target, the lateral channel is the double integrator `dz/dt
/// = p`, `dp/dt = -u` (the model's `dp_ec/dt = -u_v + p_ec x u_w` at rest) over ten Euler
/// stages of `dtau = T / 10`, with the stage cost `(q_iz z^2 + q_pc p^2 + r_1 u^2) dtau`
/// and the terminal cost `rho p_N^2 / 2`: a quadratic in the ten inputs, minimised by one
/// linear solve. Its first input is `K_z z_0 + K_p p_0`, both gains positive (a positive
/// `u` lowers `p`). The law applies the first input of its sequence after the continuation step at the same
/// time (docs/notes/cgmres.md, "Which input a period applies"), which the solver predicts
/// from the state one period on, `p = -dt u`: so `u = K_z z (1 - dt K_p)` to first order.
#[test]
fn the_integral_reaches_the_input_with_the_gain_of_its_linear_problem() {
    use pvfc::nalgebra::{SMatrix, SVector};
    const N: usize = 10;
    let q_iz = 1000.0;
    let params = integral_params(q_iz);
    let (q_pc, r, rho) = (params.q_pc, params.r[0], params.rho);
    let dtau = HORIZON / N as f64;
    // The first optimal input from (z0, p0): the states are affine in the inputs,
    // p_i = p0 + a_p[i] . u and z_i = z0 + i dtau p0 + a_z[i] . u.
    let first_input = |z0: f64, p0: f64| -> f64 {
        let mut a_p = [[0.0; N]; N + 1];
        let mut a_z = [[0.0; N]; N + 1];
        for i in 0..N {
            a_p[i + 1] = a_p[i];
            a_p[i + 1][i] -= dtau;
            for k in 0..N {
                a_z[i + 1][k] = a_z[i][k] + dtau * a_p[i][k];
            }
        }
        let mut h = SMatrix::<f64, N, N>::identity() * (2.0 * dtau * r);
        let mut g = SVector::<f64, N>::zeros();
        for i in 0..N {
            let (z_c, p_c) = (z0 + i as f64 * dtau * p0, p0);
            for k in 0..N {
                g[k] += 2.0 * dtau * (q_iz * z_c * a_z[i][k] + q_pc * p_c * a_p[i][k]);
                for l in 0..N {
                    h[(k, l)] +=
                        2.0 * dtau * (q_iz * a_z[i][k] * a_z[i][l] + q_pc * a_p[i][k] * a_p[i][l]);
                }
            }
        }
        for k in 0..N {
            g[k] += rho * p0 * a_p[N][k];
            for l in 0..N {
                h[(k, l)] += rho * a_p[N][k] * a_p[N][l];
            }
        }
        -h.lu().solve(&g).unwrap()[0]
    };
    let (k_z, k_p) = (first_input(1.0, 0.0), first_input(0.0, 1.0));
    assert!(k_z > 0.0 && k_p > 0.0, "{k_z} {k_p}");
    let expected = k_z * (1.0 - DT * k_p);

    // The law at the target, its horizon fixed at T, with z = (z0, 0, 0).
    let model = LoopModel::named("visual_servo_integral").unwrap();
    let settings = Settings {
        alpha: 0.0,
        ..Settings::new(HORIZON, DT)
    };
    let mut solver = model.solver(settings, &params.to_array()).unwrap();
    let z0 = 1e-6;
    solver.set_extra_state(&[z0, 0.0, 0.0]).unwrap();
    let mut at_target = [0.0; 14];
    at_target[3] = 1.0;
    at_target[10] = 1.0;
    solver.update(0.0, &at_target).unwrap();
    let u = solver.u0();
    let gain = u[0] / z0;
    assert!(
        (gain / expected - 1.0).abs() < 1e-3,
        "gain {gain} against {expected} (K_z {k_z}, K_p {k_p})"
    );
    // Only the lateral channel of the camera moves, to first order.
    for (i, ui) in u.iter().enumerate().skip(1) {
        assert!(
            ui.abs() < 1e-9 * u[0].abs().max(1e-300) + 1e-15,
            "u[{i}] = {ui}"
        );
    }
}
