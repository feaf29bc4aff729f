//! `pvfc`: run a scenario, or reproduce the paper's tables and figures.
//!
//! ```text
//! pvfc simulate SCENARIO [--controller passivity|rhc] [--planner on|off] [--horizon T]
//!               [--duration S] [--seed N] [--out DIR] [--json]
//! pvfc reproduce [--out DIR] [--scenarios DIR]
//! ```
//!
//! Errors (bad file, bad value, a point crossing the image plane, a solver failure) are one
//! line on stderr and a non-zero exit: 2 for a rejected scenario or command line, 1 for a run
//! or write failure. Outputs are written only after the runs have completed.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use pvfc_sim::output::{Files, write_all};
use pvfc_sim::record::to_csv;
use pvfc_sim::reproduce::{Progress, reproduce};
use pvfc_sim::{LawKind, Overrides, RunResult, Scenario, figures, run};

#[derive(Parser)]
#[command(
    name = "pvfc",
    version,
    about = "Stabilizing predictive visual feedback control: closed-loop simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Controller {
    Passivity,
    Rhc,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario file; write its time series (CSV) and figures (SVG).
    Simulate {
        /// Scenario file (TOML), e.g. scenarios/paper-simulation.toml.
        scenario: PathBuf,
        /// Control law (default: the file's).
        #[arg(long, value_enum)]
        controller: Option<Controller>,
        /// Navigation-function planner on (proposed) or off (constant target, ref. \[13\]).
        #[arg(long, value_enum)]
        planner: Option<OnOff>,
        /// Receding-horizon final horizon T in seconds (default: the file's).
        #[arg(long, allow_negative_numbers = true)]
        horizon: Option<f64>,
        /// Simulated time in seconds (default: the file's; the cost interval is clipped to it).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Pixel-noise seed (default: the file's).
        #[arg(long)]
        seed: Option<u64>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Print the run's figures as one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Run every comparison of the paper's Sections 4 and 5; write Tables 1 and 2, the CSVs
    /// and Figures 4, 5, 6, 8, 9, 10.
    Reproduce {
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Folder with paper-simulation.toml, paper-experiment.toml, coplanar-square.toml and
        /// coplanar-square-hybrid.toml (default: ./scenarios, else the workspace's).
        #[arg(long)]
        scenarios: Option<PathBuf>,
    },
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    message: String,
}

fn fail(code: u8, message: impl ToString) -> Failure {
    Failure {
        code,
        message: message.to_string(),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate {
            scenario,
            controller,
            planner,
            horizon,
            duration,
            seed,
            out,
            json,
        } => simulate(
            &scenario,
            Overrides {
                law: controller.map(|c| match c {
                    Controller::Passivity => LawKind::Passivity,
                    Controller::Rhc => LawKind::Rhc,
                }),
                planner: planner.map(|p| matches!(p, OnOff::On)),
                horizon,
                duration,
                seed,
            },
            &out,
            json,
        ),
        Command::Reproduce { out, scenarios } => reproduce_all(&out, scenarios.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("pvfc: error: {}", f.message.replace('\n', " "));
            ExitCode::from(f.code)
        }
    }
}

fn bar(len: u64) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

fn simulate(path: &Path, overrides: Overrides, out: &Path, json: bool) -> Result<(), Failure> {
    let scenario = Scenario::load(path, &overrides).map_err(|e| fail(2, e))?;
    for w in &scenario.warnings {
        eprintln!("pvfc: warning: {w}");
    }
    let pb = bar(1000);
    pb.set_message(scenario.name.clone());
    let result = run(&scenario, &mut |f| pb.set_position((1000.0 * f) as u64));
    pb.finish_and_clear();
    let r = result.map_err(|e| fail(1, format!("{}: {e}", scenario.name)))?;
    let files = simulate_files(&scenario, &r);
    let written = write_all(out, &files).map_err(|e| fail(1, e))?;
    let s = &r.summary;
    if json {
        let text = serde_json::to_string(s).map_err(|e| fail(1, e))?;
        println!("{text}");
    } else {
        println!(
            "{}: {} law, planner {}{}",
            s.scenario,
            s.controller,
            s.planner,
            s.horizon.map_or(String::new(), |h| format!(", T = {h} s"))
        );
        println!(
            "  cost (29) over {} s: {:.4e} vs g_cd(t), {:.4e} vs g_cd_f",
            s.cost_interval, s.cost_planned, s.cost_final
        );
        println!(
            "  max |eta| {:.4}, {:.3} s with a feature outside the FOV",
            s.max_abs_eta, s.seconds_outside_fov
        );
        println!(
            "  final error {:.3} mm, {:.4} deg; max |F| {:.3e}; {:.1} us per update; planner {}",
            1e3 * s.final_position_error,
            s.final_rotation_error_deg,
            s.max_residual,
            s.mean_update_us,
            s.planner_status
        );
        println!("  wrote {} files to {}", written.len(), out.display());
    }
    Ok(())
}

fn simulate_files(sc: &Scenario, r: &RunResult) -> Files {
    let mut files: Files = Vec::new();
    let tag = format!(
        "{} ({} law, planner {})",
        sc.name, r.summary.controller, r.summary.planner
    );
    files.push(("timeseries.csv".into(), to_csv(&r.samples).into_bytes()));
    let json = serde_json::to_string_pretty(&r.summary).unwrap_or_else(|_| "{}".into());
    files.push(("summary.json".into(), (json + "\n").into_bytes()));
    let figs = [
        (
            "state_norm.svg",
            figures::fig4(&format!("Norm of the state: {tag}"), &[("run", r)]),
        ),
        (
            "image.svg",
            figures::image(&format!("Image trajectories: {tag}"), sc.camera.fov(), r),
        ),
        (
            "pose_error.svg",
            figures::fig6(&format!("Pose error against g_cd_f: {tag}"), r),
        ),
        (
            "errors.svg",
            figures::fig8(&format!("Pose control and estimation errors: {tag}"), r),
        ),
        (
            "poses.svg",
            figures::fig9(&format!("Estimated and desired pose: {tag}"), r),
        ),
    ];
    for (name, svg) in figs {
        files.push((name.into(), svg.into_bytes()));
    }
    files
}

fn scenario_dir(given: Option<&Path>) -> PathBuf {
    if let Some(d) = given {
        return d.to_path_buf();
    }
    let local = PathBuf::from("scenarios");
    if local.join("paper-simulation.toml").is_file() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios")
}

fn reproduce_all(out: &Path, scenarios: Option<&Path>) -> Result<(), Failure> {
    let dir = scenario_dir(scenarios);
    let load =
        |name: &str| Scenario::load(&dir.join(name), &Overrides::default()).map_err(|e| fail(2, e));
    let sim = load("paper-simulation.toml")?;
    let exp = load("paper-experiment.toml")?;
    let cop = [
        load("coplanar-square.toml")?,
        load("coplanar-square-hybrid.toml")?,
    ];
    for w in sim
        .warnings
        .iter()
        .chain(&exp.warnings)
        .chain(cop.iter().flat_map(|c| &c.warnings))
    {
        eprintln!("pvfc: warning: {w}");
    }
    let started = std::time::Instant::now();
    let pb = bar(1000);
    let hidden = pb.is_hidden();
    let mut last_run = usize::MAX;
    let result = reproduce(&sim, &exp, &cop, &mut |p: Progress<'_>| {
        let pos = (1000.0 * (p.run as f64 + p.fraction) / p.total as f64) as u64;
        pb.set_position(pos);
        if p.run != last_run {
            last_run = p.run;
            pb.set_message(format!("[{}/{}] {}", p.run + 1, p.total, p.label));
            if hidden {
                eprintln!("pvfc: [{}/{}] {}", p.run + 1, p.total, p.label);
            }
        }
    });
    pb.finish_and_clear();
    let rep = result.map_err(|e| fail(1, e))?;
    let written = write_all(out, &rep.files).map_err(|e| fail(1, e))?;
    println!("{}", rep.table1);
    println!("{}", rep.table2);
    println!(
        "pvfc: {} runs in {:.1} s; wrote {} files to {}",
        rep.summaries.len(),
        started.elapsed().as_secs_f64(),
        written.len(),
        out.display()
    );
    Ok(())
}
