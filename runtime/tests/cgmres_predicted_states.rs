//! The predicted trajectory (`Cgmres::predicted_states`, `LoopSolver::predicted_states`):
//! the states the current input sequence takes the model through over the horizon, equal
//! to an Euler rollout of the model's own `f` written here, and heading where the plan
//! goes (the camera's position error shrinks along it); refused arguments change nothing.

mod cgmres_common;

use cgmres_common::{BOTH, P_SIM, sim_initial_state};
use pvfc::cgmres::{Cgmres, Settings, SolverError};
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
use pvfc::kernels::{OcpModel, Parameters};
use pvfc::loop_model::{LoopModel, LoopSolver};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;

/// The paper's model over a fixed 1 s horizon: a plan long enough to move the camera.
fn settings(shooting: pvfc::cgmres::Shooting) -> Settings {
    let mut s = Settings::new(1.0, 0.002);
    s.n = 20;
    s.alpha = 0.0;
    s.shooting = shooting;
    s
}

/// `x_{i+1} = x_i + f(x_i, u_i) dtau` from `x0`, with plain loops and the model's `f`.
fn rollout(x0: &[f64; NX], u: &[[f64; NU]], dtau: f64) -> Vec<[f64; NX]> {
    let mut xs = vec![*x0];
    for ui in u {
        let mut dx = [0.0; NX];
        VisualServo::f(xs.last().unwrap(), ui, &P_SIM, &mut dx);
        let x: [f64; NX] = core::array::from_fn(|k| xs.last().unwrap()[k] + dtau * dx[k]);
        xs.push(x);
    }
    xs
}

fn position_error(x: &[f64; NX]) -> f64 {
    x[..3].iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn the_prediction_is_the_models_rollout_of_the_plan_and_heads_to_the_target() {
    let x = sim_initial_state();
    for shooting in BOTH {
        let s = settings(shooting);
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        solver.update(0.0, &x).unwrap();
        let t = 0.002;
        let expected = rollout(&x, solver.solution(), solver.horizon(t) / s.n as f64);
        let predicted = solver.predicted_states(t, &x).unwrap().to_vec();
        assert_eq!(predicted.len(), s.n + 1);
        assert_eq!(predicted[0], x, "{shooting:?}");
        for (i, (p, e)) in predicted.iter().zip(&expected).enumerate() {
            for k in 0..NX {
                assert!(
                    (p[k] - e[k]).abs() <= 1e-14 * (1.0 + e[k].abs()),
                    "{shooting:?} state {i}[{k}]: {} against {}",
                    p[k],
                    e[k]
                );
            }
        }
        // The plan moves the camera towards the target over the 1 s horizon.
        let (start, end) = (
            position_error(&predicted[0]),
            position_error(&predicted[s.n]),
        );
        assert!(end < 0.7 * start, "{shooting:?}: |p_ec| {start} -> {end}");
        // Reading it changes nothing: the next update is a fresh solver's.
        let named = pvfc::kernels::visual_servo::Params::from_array(&P_SIM);
        let mut twin = VsSolver::with_params(s, &named).unwrap();
        twin.update(0.0, &x).unwrap();
        assert_eq!(solver.update(t, &x).unwrap(), twin.update(t, &x).unwrap());
        assert_eq!(solver.solution(), twin.solution());
    }
}

#[test]
fn a_prediction_through_the_loop_interface_is_the_solvers_and_refuses_a_wrong_length() {
    let x = sim_initial_state();
    let s = settings(pvfc::cgmres::Shooting::Single);
    let mut direct = VsSolver::new(s, *P_SIM).unwrap();
    direct.update(0.0, &x).unwrap();
    let mut boxed: Box<dyn LoopSolver> = LoopModel::paper().solver(s, &P_SIM[..]).unwrap();
    boxed.update(0.0, &x).unwrap();
    let mut out = vec![[f64::NAN; NX]; s.n + 1];
    boxed.predicted_states(0.002, &x, &mut out).unwrap();
    assert_eq!(&out[..], direct.predicted_states(0.002, &x).unwrap());

    let mut short = vec![[0.0; NX]; s.n];
    let e = boxed.predicted_states(0.002, &x, &mut short).unwrap_err();
    assert_eq!(
        e.to_string(),
        "C/GMRES argument `out (its states)` = 20: must hold N + 1 states, one per point of \
         the horizon (Settings::n + 1)"
    );
    assert!(short.iter().all(|s| *s == [0.0; NX]));
    let e = boxed.predicted_states(f64::NAN, &x, &mut out).unwrap_err();
    assert!(
        matches!(e, SolverError::NonFiniteInput { what: "t", .. }),
        "{e:?}"
    );
    let mut zero_quaternion = x;
    zero_quaternion[3..7].fill(0.0);
    let e = boxed
        .predicted_states(0.002, &zero_quaternion, &mut out)
        .unwrap_err();
    assert!(matches!(e, SolverError::InvalidState(_)), "{e:?}");
}

#[test]
fn a_model_with_extra_states_predicts_the_loops_states_from_its_advanced_extra_states() {
    let integral = LoopModel::named("visual_servo_integral").unwrap();
    let x = sim_initial_state();
    let mut s = Settings::new(1.0, 0.002);
    s.n = 10;
    s.alpha = 0.0;
    let p: Vec<f64> = (0..integral.parameter_names.len())
        .map(|i| P_SIM.get(i).copied().unwrap_or(0.0))
        .collect();
    let mut solver = integral.solver(s, &p).unwrap();
    solver.update(0.0, &x).unwrap();
    let mut out = vec![[f64::NAN; NX]; s.n + 1];
    solver.predicted_states(0.002, &x, &mut out).unwrap();
    assert_eq!(out[0], x);
    assert!(out.iter().flatten().all(|v| v.is_finite()));
    assert!(position_error(&out[s.n]) < position_error(&out[0]));
}
