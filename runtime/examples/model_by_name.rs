//! A shipped model chosen by name at run time, in the visual feedback loop: what a program
//! that reads its model from a configuration file writes.
//!
//! cargo run --release -p pvfc --example model_by_name [MODEL] [NAME=VALUE ...]
//!
//! MODEL is one of `LoopModel::names()` (default `visual_servo_integral`); each parameter
//! is taken by the name `LoopModel::parameter_names` gives it (`q_pc`, `r[3]`, `q_dz`, ...),
//! from the paper's weights for the paper's names, `q_dz = 100` and `q_iz = 1500` for the
//! two variants' extra weights, or a `NAME=VALUE` argument. The plant adds a constant
//! velocity offset of 1 cm/s along the camera's x and -y axes to every command, which the
//! model does not know: it leaves a steady error of millimetres under the paper's law, which
//! `visual_servo_integral`'s integral action removes (`q_iz` must be large beside the
//! paper's state weights to act within seconds: the integral's gain on the input grows as
//! `q_iz T^2`). It prints the final error and the law's extra states, if any.

use std::process::ExitCode;

use pvfc::nalgebra::Vector3;
use pvfc::prelude::*;
use pvfc::se3;

const DT: f64 = 0.002;

/// The value of a parameter given by name, from the arguments or the defaults above.
fn value(name: &str, given: &[(String, f64)]) -> Option<f64> {
    const R: [f64; 12] = [
        0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
    ];
    if let Some((_, v)) = given.iter().find(|(n, _)| n == name) {
        return Some(*v);
    }
    let r_index = |n: &str| {
        n.strip_prefix("r[")?
            .strip_suffix(']')?
            .parse::<usize>()
            .ok()
    };
    match name {
        "q_pc" => Some(0.003),
        "q_rc" => Some(0.001),
        "q_pe" => Some(0.0003),
        "q_re" => Some(0.0001),
        "rho" => Some(1.0),
        "q_dz" => Some(100.0),
        "q_iz" => Some(1500.0),
        _ => R.get(r_index(name)?).copied(),
    }
}

/// Every error prints its one-line message (`Display`), not the `Debug` form that
/// `main` returning `Result` would print.
fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("model_by_name: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1).peekable();
    let name = match args.peek() {
        Some(a) if !a.contains('=') => args.next().unwrap_or_default(),
        _ => "visual_servo_integral".to_string(),
    };
    let given = args
        .map(|a| {
            let (n, v) = a.split_once('=').ok_or(format!("not NAME=VALUE: {a:?}"))?;
            let v: f64 = v.parse().map_err(|_| format!("{n}: not a number: {v:?}"))?;
            Ok((n.to_string(), v))
        })
        .collect::<Result<Vec<_>, String>>()?;

    let model = LoopModel::named(&name).ok_or_else(|| {
        format!(
            "unknown model {}: one of {}",
            LoopModel::shown_name(&name),
            LoopModel::names()
        )
    })?;
    for (n, _) in &given {
        if !model.parameter_names.contains(&n.as_str()) {
            return Err(format!("model {} has no parameter {n}", model.name).into());
        }
    }
    let params = model
        .parameter_names
        .iter()
        .map(|n| value(n, &given).ok_or(format!("no value for the parameter {n}")))
        .collect::<Result<Vec<f64>, String>>()?;

    // The law by name: a value out of its domain or a slice of another length is refused here.
    let law: DynRecedingHorizonController =
        RecedingHorizonController::on(model, Settings::new(0.04, DT), &params)?;
    let points = [
        [0.05, 0.05, 0.0],
        [-0.05, 0.05, 0.0],
        [-0.05, -0.05, 0.0],
        [0.05, -0.05, 0.05],
    ];
    let fov = Fov {
        x_min: -240.0,
        x_max: 240.0,
        y_min: -320.0,
        y_max: 320.0,
    };
    let camera = CameraModel::new(&points, 1000.0, 1000.0, fov)?;
    let mut g_co = Pose::from_rotation_vector(Vector3::new(0.05, 0.05, -1.35), Vector3::zeros());
    let goal = Pose::from_rotation_vector(Vector3::new(-0.05, -0.05, -1.35), Vector3::zeros());
    let mut lp: VisualFeedbackLoop<DynRecedingHorizonController> = VisualFeedbackLoop::new(
        camera.clone(),
        VisualMotionObserver::new(g_co),
        Reference::Constant(goal),
        law,
        DT,
    )?;
    let offset = Twist::new(0.01, -0.01, 0.0, 0.0, 0.0, 0.0);
    for k in 0..2500 {
        let out = lp.step(
            k as f64 * DT,
            &camera.project_checked(&g_co, k as f64 * DT)?,
        )?;
        g_co = se3::exp(&(-(out.v_wc + offset) * DT)).compose(&g_co);
    }
    let solver = lp.law().solver();
    println!(
        "{}: position error after 5 s {:.2e} m; extra states {:?} = {:?}",
        solver.model_name(),
        goal.inverse_compose(&g_co).p.norm(),
        model.extra_state_names,
        solver.extra_state(),
    );
    Ok(())
}
