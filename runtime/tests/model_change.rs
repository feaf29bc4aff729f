//! The model-change path end to end: `visual_servo_depth` is the paper's model with one more
//! parameter block and cost term, defined in `derivations/pvfc/visual_servo_depth.py` and
//! regenerated like every model. It runs under the same solver, law and control loop with no
//! hand-written code: this file only names its parameters.
//!
//! Two checks that the new term really is in the kernels, and only it: with the new weight at
//! zero the closed loop is the paper model's to rounding; with it positive the depth error
//! decays faster than without.

mod paper;

use pvfc::cgmres::{Cgmres, Settings};
use pvfc::controller::RecedingHorizonController;
use pvfc::kernels::visual_servo::{NU, NX};
use pvfc::kernels::visual_servo_depth::{self, NP, VisualServoDepth};
use pvfc::kernels::{OcpModel, Parameters};
use pvfc::loop_model::LoopModel;
use pvfc::nalgebra::Vector3;
use pvfc::se3::{Pose, Twist};

const DT: f64 = 0.002;

/// A start 15 cm too far along the optical axis as well as off to the side.
fn g_co0() -> Pose {
    Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.5), Vector3::new(0.0, 0.0, 0.3))
}

fn target() -> Pose {
    Pose::from_rotation_vector(Vector3::new(-0.22, -0.31, -1.35), Vector3::zeros())
}

use pvfc_tests::depth_params;

/// Closed loop (exact projection, exact plant) for `steps` periods with the law `law`;
/// returns the inputs applied and the depth error of `g_cd_f^-1 g_co` at the end.
fn run<L: pvfc::controller::ControlLaw>(law: L, steps: usize) -> (Vec<[f64; 12]>, f64) {
    let mut inputs = Vec::with_capacity(steps);
    let (_, g_co) = paper::closed_loop(law, g_co0(), target(), steps, Twist::zeros(), |out, _| {
        inputs.push(out.u.into())
    });
    (inputs, target().inverse_compose(&g_co).p[2].abs())
}

fn depth_law(q_dz: f64) -> RecedingHorizonController<Cgmres<VisualServoDepth, NX, NU, NP>> {
    RecedingHorizonController::<Cgmres<VisualServoDepth, NX, NU, NP>>::for_model(
        Settings::new(0.04, DT),
        &depth_params(q_dz),
    )
    .unwrap()
}

#[test]
fn the_new_parameter_is_named_and_placed_by_the_derivation() {
    assert_eq!(VisualServoDepth::PARAMETER_NAMES[NP - 1], "q_dz");
    assert_eq!(
        VisualServoDepth::PARAMETER_NAMES[..NP - 1],
        pvfc::kernels::visual_servo::PARAMETER_NAMES
    );
    let p = depth_params(0.7).to_array();
    assert_eq!(p[NP - 1], 0.7);
    assert_eq!(
        visual_servo_depth::Params::from_array(&p),
        depth_params(0.7)
    );
}

#[test]
fn with_the_new_weight_at_zero_the_loop_is_the_paper_models() {
    let steps = 400;
    let paper_law =
        RecedingHorizonController::new(Settings::new(0.04, DT), &paper::weights()).unwrap();
    let (a, _) = run(paper_law, steps);
    let (b, _) = run(depth_law(0.0), steps);
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    // The two tapes differ only by a term that is exactly zero here, so the inputs agree to
    // the rounding of differently ordered sums, amplified a little by the continuation.
    assert!(
        diff <= 1e-9 * scale,
        "max |du| {diff:e} against |u| {scale:e}"
    );
}

#[test]
fn a_positive_new_weight_closes_the_depth_error_faster() {
    let steps = 250; // 0.5 s
    let (_, without) = run(depth_law(0.0), steps);
    let (_, with) = run(depth_law(50.0), steps);
    // The input weight on v_z (r_3 = 15) makes depth the slowest error to close; the new
    // term must speed it up markedly (measured: 4x the reduction in the first 0.5 s).
    let initial = target().inverse_compose(&g_co0()).p[2].abs();
    let (gain_with, gain_without) = (initial - with, initial - without);
    assert!(
        gain_without > 0.0 && gain_with > 2.0 * gain_without,
        "depth error {initial} -> {with:e} with q_dz = 50, -> {without:e} without"
    );
}

/// The model chosen by its name at run time (what a configuration file or a binding does)
/// is the same law as the model named by its type: the same inputs, bit for bit, with the
/// new weight on.
#[test]
fn the_model_chosen_by_name_is_the_model_chosen_by_type() {
    let steps = 300;
    let by_type = run(depth_law(50.0), steps);
    let model = LoopModel::named("visual_servo_depth").unwrap();
    let p = depth_params(50.0).to_array();
    let by_name = RecedingHorizonController::on(model, Settings::new(0.04, DT), &p).unwrap();
    assert_eq!(run(by_name, steps), by_type);
    // And not the paper's model: its law differs with this weight on.
    assert_ne!(run(depth_law(0.0), steps).0, by_type.0);
}
