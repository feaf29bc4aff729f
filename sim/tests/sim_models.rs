//! A scenario file chooses the generated model its receding-horizon law runs
//! (`controller.model`), with that model's parameters as `[weights]`: here the derivations'
//! `visual_servo_depth`, the paper's model with an extra weight `q_dz` on the depth of the
//! control error.

use std::path::PathBuf;

use pvfc_sim::{LawKind, Overrides, RunResult, Scenario, run};

fn base() -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-simulation.toml");
    std::fs::read_to_string(path).unwrap()
}

/// `text` with `from` replaced by `to` once.
fn sub(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "{from:?} not in the file");
    text.replacen(from, to, 1)
}

/// The paper's simulation, started 25 cm further from the target plane than the target
/// (so the control error has a depth to weigh), under the receding-horizon law with the
/// constant target; with `model` and `extra` (`[weights]` lines) when given.
fn deep_start(model: Option<&str>, extra: &str) -> String {
    let mut t = sub(&base(), "p = [0.2, 0.2, -1.35]", "p = [0.2, 0.2, -1.6]");
    t = sub(&t, "p = [0.2, 0.2, -1.35]", "p = [0.2, 0.2, -1.6]");
    t = sub(&t, "\nrho = ", &format!("\n{extra}\nrho = "));
    if let Some(m) = model {
        t = sub(
            &t,
            "law = \"rhc\"",
            &format!("model = \"{m}\"\nlaw = \"rhc\""),
        );
    }
    t
}

fn load(text: &str) -> Result<Scenario, String> {
    let constant = Overrides {
        law: Some(LawKind::Rhc),
        planner: Some(false),
        ..Overrides::default()
    };
    Scenario::from_toml(text, "test.toml", &constant).map_err(|e| e.to_string())
}

fn simulate(text: &str) -> RunResult {
    run(&load(text).unwrap(), &mut |_| {}).unwrap()
}

/// `integral |p_ec,z| dt` of a run: the depth of the true control error over time.
fn depth_error(r: &RunResult, dt: f64) -> f64 {
    r.samples.iter().map(|s| s.x[2].abs() * dt).sum()
}

#[test]
fn the_depth_model_runs_from_a_scenario_file_and_its_weight_acts() {
    let paper = simulate(&deep_start(None, ""));
    let off = simulate(&deep_start(Some("visual_servo_depth"), "q_dz = 0.0"));
    let on = simulate(&deep_start(Some("visual_servo_depth"), "q_dz = 100.0"));
    // With its weight at zero the model's cost is the paper's: the same run to rounding.
    for (a, b) in [
        (paper.summary.cost_final, off.summary.cost_final),
        (
            paper.summary.final_position_error,
            off.summary.final_position_error,
        ),
        (paper.summary.max_abs_eta, off.summary.max_abs_eta),
    ] {
        assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} against {b}");
    }
    // Weighted, the depth error shrinks faster: by 14 % over the 1.5 s.
    let dt = 0.002;
    let (without, with) = (depth_error(&off, dt), depth_error(&on, dt));
    assert!(with < 0.9 * without, "{with} against {without}");
    assert!(on.summary.final_position_error < off.summary.final_position_error);
    // The summary says which model ran.
    assert_eq!(paper.summary.model.as_deref(), Some("visual_servo"));
    assert_eq!(on.summary.model.as_deref(), Some("visual_servo_depth"));
    // It is the model's solver that ran: its initial solve already gives another input.
    assert_ne!(on.samples[0].u, off.samples[0].u);
}

/// A model that appends states to the paper's runs from a scenario file too: the
/// integral-action model, whose law keeps `z = int p_ec dt` itself. Its weight `q_iz` has a
/// default (0), at which the run is the paper's; the file may give it.
#[test]
fn the_integral_model_runs_from_a_scenario_file() {
    let paper = simulate(&deep_start(None, ""));
    let off = simulate(&deep_start(Some("visual_servo_integral"), ""));
    let on = simulate(&deep_start(Some("visual_servo_integral"), "q_iz = 1500.0"));
    for (a, b) in [
        (paper.summary.cost_final, off.summary.cost_final),
        (
            paper.summary.final_position_error,
            off.summary.final_position_error,
        ),
    ] {
        assert!((a - b).abs() <= 1e-12 * a.abs(), "{a} against {b}");
    }
    assert_eq!(on.summary.model.as_deref(), Some("visual_servo_integral"));
    // Weighted, the integral of the error acts on the inputs once the horizon has grown.
    let last = on.samples.len() - 1;
    assert_ne!(on.samples[last].u, off.samples[last].u);
    assert!(on.summary.max_abs_eta < 1.0);
}

/// `plant.velocity_offset`, a drift of the robot the controller does not know, leaves the
/// paper's law (with the planner, as the paper runs it, over 4 s) a steady position error
/// of millimetres; the integral-action model with a large `q_iz` removes most of it, with
/// every feature in view. The offset itself is what moves the paper's run: without it the
/// same run ends far closer.
#[test]
fn integral_action_removes_the_steady_error_of_a_velocity_offset() {
    let file = |model: &str, q_iz: &str, offset: &str| {
        let mut t = sub(&base(), "duration = 1.5", "duration = 4.0");
        t = sub(
            &t,
            "observer_velocity = \"applied\"",
            &format!("observer_velocity = \"applied\"\nvelocity_offset = {offset}"),
        );
        t = sub(&t, "\nrho = ", &format!("\n{q_iz}\nrho = "));
        t = sub(
            &t,
            "law = \"rhc\"",
            &format!("model = \"{model}\"\nlaw = \"rhc\""),
        );
        let sc = Scenario::from_toml(&t, "offset.toml", &Overrides::default()).unwrap();
        run(&sc, &mut |_| {}).unwrap().summary
    };
    let drift = "[0.01, -0.01, 0.0, 0.0, 0.0, 0.0]";
    let none = file("visual_servo", "", "[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]");
    let paper = file("visual_servo", "", drift);
    let integral = file("visual_servo_integral", "q_iz = 3000.0", drift);
    let (e0, e1, e2) = (
        none.final_position_error,
        paper.final_position_error,
        integral.final_position_error,
    );
    assert!(e1 > 2e-3 && e1 > 10.0 * e0, "offset {e1} m, none {e0} m");
    assert!(e2 < e1 / 5.0, "integral action {e2} m, paper's law {e1} m");
    assert!(integral.max_abs_eta < 1.0 && paper.max_abs_eta < 1.0);
    // A non-finite offset is refused by name.
    let bad = sub(
        &base(),
        "observer_velocity = \"applied\"",
        "observer_velocity = \"applied\"\nvelocity_offset = [0.0, nan, 0.0, 0.0, 0.0, 0.0]",
    );
    let e = Scenario::from_toml(&bad, "bad.toml", &Overrides::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("plant.velocity_offset = NaN: must be finite"),
        "{e}"
    );
}

#[test]
fn the_model_and_its_weights_are_checked_by_name() {
    let expect = |text: &str, fragments: &[&str]| {
        let e = load(text).expect_err("accepted");
        for f in fragments {
            assert!(e.contains(f), "{f:?} not in {e}");
        }
        assert!(!e.contains('\n'), "{e}");
    };
    // The paper's model has no q_dz.
    expect(
        &deep_start(None, "q_dz = 1.0"),
        &["weights.q_dz", "unknown field"],
    );
    // The depth model needs it.
    expect(
        &deep_start(Some("visual_servo_depth"), ""),
        &["weights.q_dz", "missing"],
    );
    expect(
        &deep_start(Some("visual_servo_depth"), "q_dz = -1.0"),
        &["weights.q_dz", "-1"],
    );
    // The names as the messages list them: every model the loop runs, the paper's first
    // (so a model added to the derivations needs no edit here).
    let quoted: Vec<String> = pvfc::loop_model::LoopModel::all()
        .iter()
        .map(|m| format!("`{}`", m.name))
        .collect();
    assert!(
        quoted.len() >= 3 && quoted[0] == "`visual_servo`",
        "{quoted:?}"
    );
    let one_of = format!("expected one of {}", quoted.join(", "));
    let (last, rest) = quoted.split_last().unwrap();
    let as_string = format!(
        "expected a model's name as a string: {} or {last}",
        rest.join(", ")
    );
    // A name the loop cannot run: an unknown model, or one of another layout.
    for name in ["visual_servo_deep", "lq"] {
        expect(
            &deep_start(Some(name), ""),
            &["controller.model", name, &one_of],
        );
    }
    // A name is a string: serde's table form of an enum's unit variant, or any other type,
    // is refused with the names, even where the table names a model that exists.
    for value in [
        "{ visual_servo = {} }",
        "{ visual_servo_depth = {} }",
        "3",
        "[\"visual_servo\"]",
    ] {
        let text = sub(
            &deep_start(None, ""),
            "law = \"rhc\"",
            &format!("model = {value}\nlaw = \"rhc\""),
        );
        expect(
            &text,
            &[
                &format!("controller.model = {value}: invalid type"),
                &as_string,
            ],
        );
    }
    // Theorem 1 is the paper cost's; for another model it is not claimed.
    let sc = load(&deep_start(Some("visual_servo_depth"), "q_dz = 1.0")).unwrap();
    assert!(
        sc.warnings
            .iter()
            .any(|w| w.contains("Theorem 1") && w.contains("visual_servo_depth")),
        "{:?}",
        sc.warnings
    );
    // The passivity law does not run the model: no warning for it.
    let passivity = Overrides {
        law: Some(LawKind::Passivity),
        ..Overrides::default()
    };
    let text = deep_start(Some("visual_servo_depth"), "q_dz = 1.0");
    let sc = Scenario::from_toml(&text, "test.toml", &passivity).unwrap();
    assert!(
        !sc.warnings.iter().any(|w| w.contains("not checked")),
        "{:?}",
        sc.warnings
    );
    assert!(
        !load(&deep_start(None, ""))
            .unwrap()
            .warnings
            .iter()
            .any(|w| w.contains("not checked")),
    );
}

#[test]
fn a_sweep_names_the_model_it_ran() {
    let text = deep_start(Some("visual_servo_depth"), "q_dz = 1.0");
    let short = Overrides {
        duration: Some(0.02),
        ..Overrides::default()
    };
    let sc = Scenario::from_toml(&text, "test.toml", &short).unwrap();
    let sw = pvfc_sim::sweep::sweep(&sc, 1, 1, &|| false, &|| {}).unwrap();
    let json: serde_json::Value = serde_json::from_str(&sw.json()).unwrap();
    assert_eq!(json["model"], "visual_servo_depth");
}

/// The paper's simulation file with the depth model: `controller.model` and its weight.
fn depth_file() -> String {
    let t = sub(
        &base(),
        "law = \"rhc\"",
        "model = \"visual_servo_depth\"\nlaw = \"rhc\"",
    );
    sub(&t, "\nrho = ", "\nq_dz = 1.0\nrho = ")
}

/// A scenario file's text as `reproduce` and `assumptions` read it, shortened.
fn short(text: &str) -> Scenario {
    let o = Overrides {
        duration: Some(0.02),
        ..Overrides::default()
    };
    Scenario::from_toml(text, "test.toml", &o).unwrap()
}

#[test]
fn the_assumption_study_names_the_model_it_ran() {
    let sc = short(&depth_file());
    let plan = pvfc_sim::assumptions::plan(&sc).unwrap();
    let study = plan.run(&|| false, &|| {}).unwrap();
    let table = study.table();
    let line = "Model of the receding-horizon rows: `visual_servo_depth` (controller.model; the \
                paper's is `visual_servo`)";
    assert!(table.contains(line), "{table}");
    let files: std::collections::BTreeMap<String, Vec<u8>> = study.files().into_iter().collect();
    let json: serde_json::Value = serde_json::from_slice(&files["assumptions.json"]).unwrap();
    assert_eq!(json["model"], "visual_servo_depth");
}

#[test]
fn reproduce_names_a_model_that_is_not_the_papers() {
    let read = |f: &str| {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(f);
        short(&std::fs::read_to_string(path).unwrap())
    };
    let coplanar = [
        read("coplanar-square.toml"),
        read("coplanar-square-hybrid.toml"),
    ];
    let rep = pvfc_sim::reproduce::reproduce(
        &short(&depth_file()),
        &read("paper-experiment.toml"),
        &coplanar,
        &|| false,
        &mut |_| {},
    )
    .unwrap();
    let head = rep.table1.lines().next().unwrap_or_default();
    assert!(
        head.ends_with("scenario `paper-simulation`, model `visual_servo_depth`"),
        "{head}"
    );
    assert!(
        rep.table1.contains(
            "The receding-horizon rows run the model `visual_servo_depth` (controller.model; \
             the paper's is `visual_servo`)."
        ),
        "{}",
        rep.table1
    );
    // The experiment runs the paper's model: its table says nothing of models.
    assert!(!rep.table2.contains("model"), "{}", rep.table2);
}
