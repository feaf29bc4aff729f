//! The C and C++ examples (`capi/examples/paper_start.{c,cpp}`) compiled with gcc and g++
//! against the static library and run: 1,000 updates of the paper's simulation start, every
//! input equal to the bit to the Rust controller's on the same closed loop, computed here
//! with the controller library directly. The same for `model_choice.c`, a controller on a
//! model chosen by name with its parameters filled by name. `visual_servo.c` runs the whole
//! visual feedback loop through C with its own camera plant, and a tour of two goals with
//! `pvfc_loop_set_goal`, compared with the Rust loop.
//!
//! Where the static library comes from: the package's library has the crate types
//! `staticlib`, `cdylib` and `rlib`, so the one rustc invocation that writes the rlib this
//! test links writes `libpvfc_capi.a` too, and `cargo test` always builds it. Because the
//! package has a `cdylib`, cargo gives the library's files no hash suffix: they sit in the
//! `deps/` directory beside this test's own executable, whatever the target directory,
//! profile or `--target`. Cargo keeps one fingerprint for those unhashed files, so a build
//! of the library under another profile in between makes it rebuild them for this run.
//! The archive next to the executable is therefore the library of this build; the
//! bit-for-bit comparison below would also catch any other.
//!
//! Bits, not a tolerance: the C side only calls the library and takes the Euler step
//! `x += dt * dx`, which gcc is told not to fuse (`-ffp-contract=off`), exactly as Rust
//! computes it; everything else is the same Rust code in both runs.

use std::f64::consts::FRAC_1_SQRT_2;
use std::path::{Path, PathBuf};
use std::process::Command;

use pvfc::cgmres::Settings;
use pvfc::kernels::visual_servo::{NU, NX, Params, RequiredParams, VisualServo};
use pvfc::kernels::{OcpModel, Parameters};
use pvfc::loop_model::{LoopModel, LoopSolver};
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::planner::PlannerStatus;
use pvfc::se3::{Pose, PoseDistance};

mod paper_loop;

const STEPS: usize = 1000;
const DT: f64 = 0.002;

fn capi_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `libpvfc_capi.a` of this build (see the module documentation).
fn static_library() -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its executable");
    let deps = exe.parent().expect("the executable is in a directory");
    let lib = deps.join("libpvfc_capi.a");
    assert!(
        lib.is_file(),
        "{} is missing: cargo builds the static library beside the test executables \
         because the package's library is also an rlib and a cdylib; has Cargo.toml's \
         crate-type changed?",
        lib.display()
    );
    lib
}

/// The libraries Rust's standard library needs when linked statically on Linux (what
/// `rustc --print native-static-libs` lists; gcc adds libgcc_s and libc itself).
const SYSTEM_LIBS: [&str; 3] = ["-lm", "-lpthread", "-ldl"];

/// Compiles `example` with `compiler` (`gcc` or `g++`) into the test's scratch directory
/// as `name` (unique per test: the tests run in parallel), linked against `library` (a
/// path, so that the archive is used, never a shared library of the same name); returns the
/// executable.
fn compile(
    name: &str,
    compiler: &str,
    standard: &str,
    example: &str,
    library: &Path,
    extra: &[&str],
) -> PathBuf {
    let out_dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("capi-examples");
    std::fs::create_dir_all(&out_dir).unwrap();
    let exe = out_dir.join(name);
    let source = capi_dir().join("examples").join(example);
    let output = Command::new(compiler)
        .arg(standard)
        .args([
            "-O2",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
            "-ffp-contract=off",
        ])
        .arg("-I")
        .arg(capi_dir().join("include"))
        .arg(&source)
        .arg(library)
        .args(SYSTEM_LIBS)
        .args(extra)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| {
            panic!("cannot run {compiler} (the C interface's tests need gcc and g++): {e}")
        });
    assert!(
        output.status.success(),
        "{compiler} {} failed:\n{}",
        source.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    exe
}

/// Runs an example and returns what it printed.
fn run(exe: &Path) -> String {
    let output = Command::new(exe).output().unwrap();
    assert!(
        output.status.success(),
        "{} failed ({}):\n{}",
        exe.display(),
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).unwrap()
}

/// The paper's weights as the examples write them, checked against the paper scenario.
fn paper_weights() -> Params {
    let weights = Params::from(RequiredParams {
        q_pc: 0.003,
        q_rc: 0.001,
        q_pe: 0.0003,
        q_re: 0.0001,
        r: [
            0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
        ],
        rho: 1.0,
    });
    assert_eq!(weights, pvfc_tests::paper_weights("paper-simulation"));
    weights
}

/// One update as printed: time, optimality and input.
#[derive(Debug, PartialEq)]
struct Update {
    t: f64,
    optimality: f64,
    u: [f64; NU],
}

/// A run: every update, the state after the last, the start's cost and residual.
#[derive(Debug)]
struct Run {
    updates: Vec<Update>,
    x: [f64; NX],
    start: [f64; 2],
}

/// The paper example's loop in Rust, on the controller library itself.
fn rust_run() -> Run {
    let p = paper_weights().to_array();
    let solver = LoopModel::paper()
        .solver(Settings::new(0.04, DT), &p)
        .unwrap();
    rust_loop(solver, 0.0, STEPS)
}

/// The examples' loop in Rust from the paper's start with the depth `z` added to `p_ec`,
/// for `steps` updates.
fn rust_loop(mut solver: Box<dyn LoopSolver>, z: f64, steps: usize) -> Run {
    // The state equation reads no parameter: the examples pass zeros.
    let p = [0.0; pvfc::kernels::visual_servo::NP];
    let c = (0.5_f64).sqrt();
    let mut x = [
        0.51, -0.42, z, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ];
    let mut updates = Vec::new();
    for k in 0..steps {
        let t = k as f64 * DT;
        let status = solver.update(t, &x).unwrap();
        let u = *solver.u0();
        updates.push(Update {
            t,
            optimality: status.optimality,
            u,
        });
        let mut dx = [0.0; NX];
        VisualServo::f(&x, &u, &p, &mut dx);
        x.iter_mut().zip(&dx).for_each(|(xi, di)| *xi += DT * di);
    }
    let report = solver.start_report().unwrap();
    Run {
        updates,
        x,
        start: [report.cost, report.residual],
    }
}

fn numbers(fields: &[&str]) -> Vec<f64> {
    fields
        .iter()
        .map(|f| f.parse().unwrap_or_else(|_| panic!("not a number: {f}")))
        .collect()
}

/// Reads an example's output back (the numbers were printed with `%.17g`, which parses to
/// the same doubles).
fn parse(text: &str) -> (Run, String) {
    let (run, error, _) = parse_with_models(text);
    (run, error)
}

/// [`parse`], and the names of the `model NAME` lines.
fn parse_with_models(text: &str) -> (Run, String, Vec<String>) {
    let mut models = Vec::new();
    let mut updates = Vec::new();
    let mut x = None;
    let mut start = None;
    let mut error = None;
    for line in text.lines() {
        let fields: Vec<&str> = line.split(' ').collect();
        match fields[0] {
            "u" => {
                assert_eq!(fields[1], updates.len().to_string(), "{line}");
                let v = numbers(&fields[2..]);
                assert_eq!(v.len(), 2 + NU, "{line}");
                updates.push(Update {
                    t: v[0],
                    optimality: v[1],
                    u: v[2..].try_into().unwrap(),
                });
            }
            "x" => x = Some(numbers(&fields[1..]).try_into().unwrap()),
            "start" => {
                assert_eq!(
                    (fields[1], fields[3], fields[5]),
                    ("cost", "residual", "minimum")
                );
                assert_eq!(fields[6], "1", "the start is a minimum");
                start = Some([numbers(&fields[2..3])[0], numbers(&fields[4..5])[0]]);
            }
            "error" => error = Some(fields[1..].join(" ")),
            "model" => models.push(fields[1..].join(" ")),
            other => panic!("unexpected line `{other} ...`"),
        }
    }
    let run = Run {
        updates,
        x: x.expect("the state line"),
        start: start.expect("the start line"),
    };
    (run, error.expect("the error line"), models)
}

fn bits_equal(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn c_example_gives_the_rust_controllers_inputs_to_the_bit() {
    let exe = compile(
        "c-static",
        "gcc",
        "-std=c99",
        "paper_start.c",
        &static_library(),
        &[],
    );
    let (c, error) = parse(&run(&exe));
    let rust = rust_run();
    assert_eq!(c.updates.len(), STEPS);
    let (first_mismatch, max_diff) = first_difference(&c.updates, &rust.updates);
    assert_eq!(
        first_mismatch, None,
        "C and Rust differ from update {first_mismatch:?} on (largest input difference {max_diff:e})"
    );
    assert!(
        bits_equal(&c.x, &rust.x),
        "final states {:?} and {:?}",
        c.x,
        rust.x
    );
    assert!(bits_equal(&c.start, &rust.start));
    // The loop closed (the example checks it too), and the refused state was named.
    assert!(c.x[0].abs() < 1e-3 && c.x[1].abs() < 1e-3);
    assert!(
        error.starts_with("PVFC_STATUS_INVALID_STATE pvfc_controller_update: ")
            && error.contains("q_ec"),
        "{error}"
    );
}

/// The first update that differs between two runs in time, optimality or input, bit for
/// bit, and the largest input difference.
fn first_difference(a: &[Update], b: &[Update]) -> (Option<usize>, f64) {
    let mut max_diff = 0.0_f64;
    let mut first = None;
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let same = bits_equal(&x.u, &y.u)
            && x.t.to_bits() == y.t.to_bits()
            && x.optimality.to_bits() == y.optimality.to_bits();
        if !same && first.is_none() {
            first = Some(k);
        }
        for (p, q) in x.u.iter().zip(&y.u) {
            max_diff = max_diff.max((p - q).abs());
        }
    }
    (first, max_diff)
}

#[test]
fn model_choice_example_runs_the_chosen_model_to_the_bit() {
    const STEPS_DEPTH: usize = 300;
    let exe = compile(
        "c-model-choice",
        "gcc",
        "-std=c99",
        "model_choice.c",
        &static_library(),
        &[],
    );
    let (c, error, models) = parse_with_models(&run(&exe));
    let names: Vec<&str> = LoopModel::all().iter().map(|m| m.name).collect();
    assert_eq!(models, names);
    // The Rust side builds the depth model's parameters from its named struct, so the C
    // example's fill by name is checked against the derivation's order.
    let w = paper_weights();
    let p = pvfc_tests::depth_params(50.0).to_array();
    let model = LoopModel::named("visual_servo_depth").unwrap();
    let settings = Settings::new(0.04, DT);
    let rust = rust_loop(model.solver(settings, &p).unwrap(), 0.25, STEPS_DEPTH);
    assert_eq!(c.updates.len(), STEPS_DEPTH);
    let (first, max_diff) = first_difference(&c.updates, &rust.updates);
    assert_eq!(
        first, None,
        "C and Rust differ from update {first:?} on (largest input difference {max_diff:e})"
    );
    assert!(bits_equal(&c.x, &rust.x));
    assert!(bits_equal(&c.start, &rust.start));
    // The depth model's law, not the paper's: on the paper's model the same loop differs.
    let paper = rust_loop(
        LoopModel::paper().solver(settings, &w.to_array()).unwrap(),
        0.25,
        STEPS_DEPTH,
    );
    assert!(first_difference(&c.updates, &paper.updates).0.is_some());
    assert!(
        c.x[2].abs() < paper.x[2].abs() - 0.01,
        "the depth weight closes the depth error faster (by more than 1 cm in 0.6 s): {} \
         against {}",
        c.x[2],
        paper.x[2]
    );
    assert!(
        error.starts_with("PVFC_STATUS_INVALID_ARGUMENT pvfc_controller_set_weights: ")
            && error.contains("visual_servo_depth")
            && error.contains("pvfc_controller_set_params"),
        "{error}"
    );
}

#[test]
fn cpp_example_prints_what_the_c_example_prints() {
    let lib = static_library();
    let c = run(&compile(
        "c-for-cpp",
        "gcc",
        "-std=c99",
        "paper_start.c",
        &lib,
        &[],
    ));
    let cpp = run(&compile(
        "cpp-static",
        "g++",
        "-std=c++17",
        "paper_start.cpp",
        &lib,
        &[],
    ));
    assert_eq!(c.lines().count(), STEPS + 3);
    assert!(
        c == cpp,
        "the C++ example's output differs from the C example's"
    );
}

#[test]
fn shared_library_gives_the_same_run() {
    let so = static_library().with_file_name("libpvfc_capi.so");
    assert!(so.is_file(), "{} is missing", so.display());
    let rpath = format!("-Wl,-rpath,{}", so.parent().unwrap().display());
    let from_archive = run(&compile(
        "c-for-shared",
        "gcc",
        "-std=c99",
        "paper_start.c",
        &static_library(),
        &[],
    ));
    let from_shared = run(&compile(
        "c-shared",
        "gcc",
        "-std=c99",
        "paper_start.c",
        &so,
        &[&rpath],
    ));
    assert!(from_archive == from_shared);
}

/// The shared library names itself (`DT_SONAME`), so that a program linked against it
/// records `libpvfc_capi.so` and the loader looks for that name on the rpath or
/// `LD_LIBRARY_PATH`. Linux only (the build script sets it there); skipped without readelf.
#[cfg(target_os = "linux")]
#[test]
fn shared_library_has_a_soname() {
    let so = static_library().with_file_name("libpvfc_capi.so");
    let output = match Command::new("readelf").arg("-d").arg(&so).output() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("skipped: cannot run readelf ({e})");
            return;
        }
    };
    assert!(
        output.status.success(),
        "readelf -d {} failed",
        so.display()
    );
    let dynamic = String::from_utf8_lossy(&output.stdout);
    let soname: Vec<&str> = dynamic.lines().filter(|l| l.contains("(SONAME)")).collect();
    assert_eq!(soname.len(), 1, "no SONAME in {}:\n{dynamic}", so.display());
    assert!(
        soname[0].contains("[libpvfc_capi.so]"),
        "unexpected SONAME: {}",
        soname[0]
    );
}

/// `visual_servo.c` run with its argument (`constant` for the constant target, `tour` for
/// a second goal once the first is reached, none for the paper's run): its output.
fn visual_servo_output(exe: &Path, mode: Option<&str>) -> String {
    let mut command = Command::new(exe);
    command.args(mode);
    let output = command.output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).unwrap()
}

/// The numbers of the line of `text` that starts with `tag`.
fn tagged(text: &str, tag: &str) -> Vec<f64> {
    let line = text.lines().find(|l| l.starts_with(tag)).expect(tag);
    numbers(&line.split(' ').skip(1).collect::<Vec<_>>())
}

/// `visual_servo.c` run as [`visual_servo_output`]: its first velocity and its last line's
/// numbers (distance and angle to the last goal, smallest margin, plan status).
fn visual_servo_run(exe: &Path, mode: Option<&str>) -> ([f64; 6], [f64; 4]) {
    let text = visual_servo_output(exe, mode);
    (
        tagged(&text, "v0 ").try_into().unwrap(),
        tagged(&text, "final ").try_into().unwrap(),
    )
}

#[test]
fn visual_servo_example_servos_the_camera_as_the_rust_loop_does() {
    use paper_loop::{advance, error_to_goal, rust_camera, rust_loop, start};
    let exe = compile(
        "c-visual-servo",
        "gcc",
        "-std=c99",
        "visual_servo.c",
        &static_library(),
        &[],
    );
    for planned in [true, false] {
        let (v0, [p, theta, margin, plan]) =
            visual_servo_run(&exe, (!planned).then_some("constant"));
        // The same loop in Rust, with the library's SE(3) exponential as the plant.
        let mut lp = rust_loop(planned);
        let camera = rust_camera();
        let mut g_co = start();
        let mut min_margin = f64::INFINITY;
        let mut first = None;
        for k in 0..750 {
            let f = camera.project(&g_co);
            min_margin = min_margin.min(camera.fov().margin(&f));
            let out = lp.step(k as f64 * DT, &f).unwrap();
            first.get_or_insert(out.v_wc);
            g_co = advance(&g_co, &out.v_wc);
        }
        // Before the plants differ, the bits agree; after 750 periods, the C plant's
        // exponential (written in the example) leaves rounding-level differences.
        let v_rust: [f64; 6] = first.unwrap().into();
        assert!(bits_equal(&v0, &v_rust), "{v0:?} {v_rust:?}");
        let (p_rust, theta_rust) = error_to_goal(&g_co);
        assert!((p - p_rust).abs() < 1e-9, "{p} {p_rust}");
        assert!((theta - theta_rust).abs() < 1e-9, "{theta} {theta_rust}");
        assert!((margin - min_margin).abs() < 1e-6, "{margin} {min_margin}");
        assert_eq!(plan, if planned { 1.0 } else { 0.0 }, "moving, or no plan");
        // And it servoed: within 1 % of the start's 52 cm, the plan keeping every feature
        // in view where the constant target lets one leave.
        assert!(p < 5e-3, "{p}");
        assert_eq!(margin > 0.0, planned, "{margin}");
    }
}

#[test]
fn visual_servo_example_tours_two_goals_as_the_rust_loop_does() {
    use paper_loop::{advance, rust_camera, rust_loop, start};
    let exe = compile(
        "c-visual-servo-tour",
        "gcc",
        "-std=c99",
        "visual_servo.c",
        &static_library(),
        &[],
    );
    let text = visual_servo_output(&exe, Some("tour"));
    let [p, theta, margin, plan] = tagged(&text, "final ").try_into().unwrap();
    let switched = tagged(&text, "switch ");
    // The example's second goal, entry for entry (its 0.70710678118654752 reads as this
    // double).
    let (c, s) = (FRAC_1_SQRT_2, FRAC_1_SQRT_2);
    let second = Pose::new(
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
        Vector3::new(0.12, -0.08, -1.1),
    );
    let mut lp = rust_loop(true);
    let camera = rust_camera();
    let mut g_co = start();
    let mut min_margin = f64::INFINITY;
    // The example's tolerance, 1 mm and 0.1 degree, on the loop's own distance.
    let reached = PoseDistance {
        position: 1e-3,
        rotation: 0.1f64.to_radians(),
    };
    let (mut switch, mut before) = (None, f64::NAN);
    for k in 0..1500 {
        if switch.is_none() && lp.goal_distance().within(&reached) {
            before = second.inverse_compose(&g_co).p.norm();
            lp.set_goal(second).unwrap();
            switch = Some(k);
        }
        let f = camera.project(&g_co);
        min_margin = min_margin.min(camera.fov().margin(&f));
        let out = lp.step(k as f64 * DT, &f).unwrap();
        g_co = advance(&g_co, &out.v_wc);
    }
    let e = second.inverse_compose(&g_co);
    assert!((p - e.p.norm()).abs() < 1e-9, "{p} {}", e.p.norm());
    assert!((theta - e.rotation_angle()).abs() < 1e-9, "{theta}");
    assert!((margin - min_margin).abs() < 1e-6, "{margin} {min_margin}");
    let status = lp.reference().planner().unwrap().report().status;
    let expected = match status {
        PlannerStatus::Moving => 1.0,
        PlannerStatus::Converged => 2.0,
        PlannerStatus::Stalled { .. } => 3.0,
    };
    assert_eq!(plan, expected, "{status:?}");
    // It moved on at the Rust loop's period, before the 1.5 s of the first leg's timed run.
    let switch = switch.expect("the Rust loop reached the first goal");
    assert_eq!(switched, [switch as f64]);
    assert!(switch < 750, "{switch}");
    // It went there: from 48 cm off at the switch to 0.04 mm (measured), every feature in
    // view (40 px from the edge at the closest, measured).
    assert!(before > 0.3 && p < 1e-3, "{before} -> {p}");
    assert!(margin > 0.0, "{margin}");
}
