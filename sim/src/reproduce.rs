//! Every comparison of the paper's Sections 4 and 5: each law (passivity, RHC at every
//! horizon of Tables 1 and 2) with and without the planner, plus the coplanar-square runs
//! (the paper's planner's stall and the hybrid planner's convergence);
//! then Tables 1 and 2 beside the paper's numbers, the CSVs and Figures 4, 5, 6, 8, 9, 10.
//!
//! Everything is produced in memory and returned as [`Files`]; the caller writes it only
//! once all runs have succeeded.

use core::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::figures;
use crate::output::Files;
use crate::provenance::FolderChoice;
use crate::record::to_csv;
use crate::scenario::{LawKind, Scenario};
use crate::simulator::{Recording, RunResult, SimError, Summary, run_recorded};
use crate::text;

/// Where `pvfc reproduce` stands, for a progress display.
#[derive(Clone, Copy, Debug)]
pub struct Progress<'a> {
    /// Index of the current run (0-based).
    pub run: usize,
    /// Number of runs.
    pub total: usize,
    /// What is running.
    pub label: &'a str,
    /// Fraction of the current run done.
    pub fraction: f64,
}

/// One planned run.
#[derive(Clone, Debug)]
struct Job {
    scenario: Scenario,
    label: String,
    file: String,
}

fn job(base: &Scenario, law: LawKind, planner: bool, horizon: Option<f64>) -> Job {
    let scenario = base.variant(law, planner, horizon);
    let t = match law {
        LawKind::Passivity => String::new(),
        LawKind::Rhc => format!("_T{}", text::num(scenario.rhc.tf)),
    };
    let p = if planner { "planner" } else { "constant" };
    Job {
        label: format!("{} {}{} {}", base.name, law.name(), t.replace('_', " "), p),
        file: format!("{}_{}{}_{}.csv", base.name, law.name(), t, p),
        scenario,
    }
}

/// The table's jobs for one scenario: passivity, then RHC at each horizon; each with the
/// planner and with the constant target.
fn table_jobs(base: &Scenario) -> Vec<Job> {
    let mut horizons: Vec<f64> = base
        .paper
        .as_ref()
        .map(|p| p.horizons.clone())
        .unwrap_or_default();
    // The figures use the file's own horizon; run it even if the table does not list it.
    if !horizons.contains(&base.rhc.tf) {
        horizons.push(base.rhc.tf);
    }
    let mut jobs = Vec::new();
    for planner in [true, false] {
        jobs.push(job(base, LawKind::Passivity, planner, None));
        for &h in &horizons {
            jobs.push(job(base, LawKind::Rhc, planner, Some(h)));
        }
    }
    jobs
}

/// Why a reproduction stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum ReproduceError {
    /// A run failed.
    Run {
        /// Which run.
        label: String,
        /// Its failure.
        source: SimError,
    },
    /// A run a figure needs was not planned (cannot happen with the jobs built here; kept
    /// as an error so that a future change cannot turn it into a panic).
    MissingRun(String),
}

impl core::fmt::Display for ReproduceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReproduceError::Run { label, source } => write!(f, "run `{label}` failed: {source}"),
            ReproduceError::MissingRun(w) => write!(f, "internal: no run for {w}"),
        }
    }
}

impl std::error::Error for ReproduceError {}

/// All results of a reproduction.
#[derive(Clone, Debug)]
pub struct Reproduction {
    /// Output files (tables, figures, CSVs, `summary.json`).
    pub files: Files,
    /// `table1.md`.
    pub table1: String,
    /// `table2.md`.
    pub table2: String,
    /// Every run's summary, in run order.
    pub summaries: Vec<Summary>,
}

fn find<'a>(
    results: &'a [(Job, RunResult)],
    name: &str,
    law: LawKind,
    planner: bool,
    horizon: Option<f64>,
) -> Option<&'a RunResult> {
    results
        .iter()
        .find(|(j, _)| {
            j.scenario.name == name
                && j.scenario.law == law
                && j.scenario.planner.is_some() == planner
                && (law == LawKind::Passivity || horizon.is_none_or(|h| j.scenario.rhc.tf == h))
        })
        .map(|(_, r)| r)
}

/// A table number: four decimals in the middle range, exponent form outside.
fn g(v: f64) -> String {
    text::table_num(v, 2, None)
}

fn table(base: &Scenario, results: &[(Job, RunResult)]) -> String {
    let mut t = String::new();
    let paper = base.paper.as_ref();
    let name = paper.map_or("Table", |p| p.table.as_str());
    let model = base.parameters.model();
    let _ = writeln!(
        t,
        "# {name}: integral cost (29) over I = {} s, scenario `{}`{}\n",
        base.cost_interval,
        base.name,
        if model.is_papers() {
            String::new()
        } else {
            format!(", model `{}`", model.name())
        }
    );
    let _ = writeln!(t, "{}\n", base.description);
    t.push_str(
        "| Control scheme | Paper | This project, constant target (ref. [13]) | This project, planner: cost vs g_cd(t) | planner: cost vs g_cd_f | max abs(eta), planner / constant | time outside FOV [s], planner / constant | final error [mm, deg], planner / constant | max abs(F), planner / constant |\n",
    );
    t.push_str("|---|---|---|---|---|---|---|---|---|\n");
    let mut rows: Vec<(String, Option<f64>, LawKind, Option<f64>)> = vec![(
        "Passivity-based control".into(),
        paper.map(|p| p.paper_passivity_cost),
        LawKind::Passivity,
        None,
    )];
    for (h, c) in paper.into_iter().flat_map(|p| p.rhc()) {
        rows.push((
            format!("Receding horizon control (T = {} s)", text::num(h)),
            Some(c),
            LawKind::Rhc,
            Some(h),
        ));
    }
    for (label, paper_cost, law, h) in rows {
        let on = find(results, &base.name, law, true, h);
        let off = find(results, &base.name, law, false, h);
        let (Some(on), Some(off)) = (on, off) else {
            continue;
        };
        let (a, b) = (&on.summary, &off.summary);
        let res = |s: &Summary| {
            if s.controller == "passivity" {
                "-".to_string()
            } else {
                g(s.max_residual)
            }
        };
        let _ = writeln!(
            t,
            "| {label} | {} | {} | {} | {} | {:.3} / {:.3} | {:.3} / {:.3} | {:.1}, {:.2} / {:.1}, {:.2} | {} / {} |",
            paper_cost.map_or("-".into(), |c| format!("{c:.4}")),
            g(b.cost_planned),
            g(a.cost_planned),
            g(a.cost_final),
            a.max_abs_eta,
            b.max_abs_eta,
            a.seconds_outside_fov,
            b.seconds_outside_fov,
            1e3 * a.final_position_error,
            a.final_rotation_error_deg,
            1e3 * b.final_position_error,
            b.final_rotation_error_deg,
            res(a),
            res(b),
        );
    }
    let _ = writeln!(
        t,
        "\nCost (29): `l(x, u)` of eq. (13) with the true errors and the law's input `u`; the \
         input term is exact for the held input, the state term uses the trapezoid rule per \
         {} s period. \"vs g_cd(t)\" uses the planned pose (the controller's objective), \"vs \
         g_cd_f\" the final one (the task); with the constant target both are the same. \
         FOV figures are on the true (noise-free) image; abs(eta) = 1 is the FOV edge. \
         Final errors are those of g_cd_f^-1 g_co at t = {} s.{}",
        base.dt,
        base.duration,
        model_note(base, "The receding-horizon rows run").unwrap_or_default()
    );
    if let Some(r) = find(results, &base.name, LawKind::Rhc, true, Some(base.rhc.tf)) {
        let _ = writeln!(
            t,
            "\nPlanner at the end of the run: status `{}`, phi = {}.",
            r.summary.planner_status,
            r.summary.planner_phi.map_or("-".into(), g)
        );
    }
    t
}

/// The sentence of a table on a scenario whose receding-horizon law runs another model than
/// the paper's, ` WHO the model NAME (...).` (`who`: `The receding-horizon rows run`);
/// `None` for the paper's model, so that the paper's scenarios' tables stay as they were,
/// byte for byte.
fn model_note(sc: &Scenario, who: &str) -> Option<String> {
    let model = sc.parameters.model();
    (!model.is_papers()).then(|| format!(" {who} the model {}.", model.described()))
}

/// The Table 1 footnote of one coplanar-square run: the planner's outcome and the task error.
fn coplanar_line(c: &Scenario, s: &Summary) -> String {
    let mode = s.planner_mode.as_deref().unwrap_or("off");
    let final_error = if s.final_rotation_error_deg < 0.1 {
        format!(
            "{:.2e} mm, {:.2e} deg",
            1e3 * s.final_position_error,
            s.final_rotation_error_deg
        )
    } else {
        format!(
            "{:.1} mm, {:.1} deg",
            1e3 * s.final_position_error,
            s.final_rotation_error_deg
        )
    };
    format!(
        "\nCoplanar square (`{}`, {mode} planner): planner status `{}` (phi = {}), final error \
         against g_cd_f {final_error}, max abs(eta) {:.3}; planner_stalled = {}.{}\n",
        c.name,
        s.planner_status,
        s.planner_phi.map_or("-".into(), g),
        s.max_abs_eta,
        s.planner_stalled,
        model_note(c, "Its receding-horizon law ran").unwrap_or_default()
    )
}

/// The scenario files `reproduce` reads from its folder, in the order it takes them: the
/// simulation and the experiment of the two tables, then the coplanar square with the
/// paper's planner and with the hybrid one.
pub const FILES: [&str; 4] = [
    "paper-simulation.toml",
    "paper-experiment.toml",
    "coplanar-square.toml",
    "coplanar-square-hybrid.toml",
];

/// The folder `reproduce` reads [`FILES`] from and how it was chosen: `given`, else
/// `./scenarios` when it holds the first of them; `None` when neither, where each caller
/// has its own fallback (the program the source tree's folder, Python its compiled-in
/// copies).
pub fn scenarios_folder(given: Option<&Path>) -> Option<(PathBuf, FolderChoice)> {
    if let Some(d) = given {
        return Some((d.to_path_buf(), FolderChoice::Given));
    }
    let local = PathBuf::from("scenarios");
    local
        .join(FILES[0])
        .is_file()
        .then_some((local, FolderChoice::CurrentFolder))
}

/// The checks of [`reproduce`]'s inputs that no single file can fail, made before anything
/// runs: `scenarios` are the files of [`FILES`], in that order. Two of one scenario name
/// are refused (`distinct_names`), and so are runs too long to keep in memory
/// (`check_size`). Every caller makes both with this one call.
pub fn check_inputs(scenarios: &[Scenario]) -> Result<(), String> {
    let named: Vec<(&str, &Scenario)> = FILES.iter().copied().zip(scenarios).collect();
    distinct_names(&named)?;
    match scenarios {
        [simulation, experiment, coplanar @ ..] => check_size(simulation, experiment, coplanar),
        _ => Ok(()),
    }
}

/// Refuses reproduce inputs (file name, scenario) of which two share a scenario name: the
/// runs, their CSVs and the tables' rows are told apart by it, so one would overwrite the
/// other's. The error names both files.
fn distinct_names(inputs: &[(&str, &Scenario)]) -> Result<(), String> {
    for (i, (a, first)) in inputs.iter().enumerate() {
        if let Some((b, _)) = inputs[i + 1..].iter().find(|(_, s)| s.name == first.name) {
            return Err(format!(
                "{a} and {b} both have name = {:?}; reproduce names its runs and CSVs by it, \
                 so each file needs a name of its own",
                first.name
            ));
        }
    }
    Ok(())
}

/// Most control periods [`reproduce`] keeps in memory over all its runs. It keeps every
/// period of every run (its figures are drawn from all of them and its CSVs written from
/// them): a sample of about 1.2 kB and a CSV row of 0.7 to 1.3 kB each, so this bounds its
/// memory to about 1 to 2 GB. The shipped files need 24 000; a longer run is one for `pvfc
/// simulate`, which streams its CSV and keeps a bounded number of samples.
pub const MAX_KEPT_PERIODS: usize = 500_000;

/// Every run of a reproduction, in order: each table's jobs ([`table_jobs`]), then each of
/// `coplanar` as its file says.
fn all_jobs(simulation: &Scenario, experiment: &Scenario, coplanar: &[Scenario]) -> Vec<Job> {
    let mut jobs = table_jobs(simulation);
    jobs.extend(table_jobs(experiment));
    for c in coplanar {
        jobs.push(job(c, LawKind::Rhc, true, Some(c.rhc.tf)));
    }
    jobs
}

/// Refuses, before anything runs, inputs whose runs would keep more than
/// [`MAX_KEPT_PERIODS`] periods in memory (long durations, many `reproduce.horizons`),
/// naming the scenario whose runs keep the most; the arguments are those of [`reproduce`].
fn check_size(
    simulation: &Scenario,
    experiment: &Scenario,
    coplanar: &[Scenario],
) -> Result<(), String> {
    let jobs = all_jobs(simulation, experiment, coplanar);
    let total: usize = jobs.iter().map(|j| j.scenario.steps()).sum();
    if total <= MAX_KEPT_PERIODS {
        return Ok(());
    }
    let mut inputs: Vec<&Scenario> = vec![simulation, experiment];
    inputs.extend(coplanar);
    let runs = |s: &Scenario| jobs.iter().filter(|j| j.scenario.name == s.name).count();
    let most = inputs
        .into_iter()
        .max_by_key(|s| runs(s) * s.steps())
        .unwrap_or(simulation);
    Err(format!(
        "reproduce keeps every period of its runs in memory (their CSVs and figures are made \
         from them), at most {MAX_KEPT_PERIODS} in all, and these files' {} have {total}; \
         {}'s {} have the most, {} periods each (time.duration = {} s at time.dt = {} s): \
         shorten its time.duration (or list fewer reproduce.horizons), or run it with pvfc \
         simulate, which streams its CSV",
        text::count(jobs.len(), "run", "runs"),
        most.name,
        text::count(runs(most), "run", "runs"),
        most.steps(),
        text::num(most.duration),
        text::num(most.dt)
    ))
}

/// Runs everything. `simulation` and `experiment` are the two tables' scenario files; the
/// laws, horizons and planner settings are taken from them and varied as the tables need.
/// Each of `coplanar` (the coplanar square with the paper's planner, then with the hybrid
/// one) is run once as its file says (RHC, planner on) and reported under Table 1. Every
/// run keeps every sample in memory (the figures are drawn from all of them; the paper's
/// runs are 750 and 1500 periods; [`check_inputs`] bounds them all); `stop` is asked before
/// every period.
pub fn reproduce(
    simulation: &Scenario,
    experiment: &Scenario,
    coplanar: &[Scenario],
    stop: &dyn Fn() -> bool,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Reproduction, ReproduceError> {
    let jobs = all_jobs(simulation, experiment, coplanar);
    let total = jobs.len();
    let mut results: Vec<(Job, RunResult)> = Vec::with_capacity(total);
    for (i, j) in jobs.into_iter().enumerate() {
        let label = j.label.clone();
        let r = run_recorded(&j.scenario, Recording::all(stop), &mut |fraction| {
            progress(Progress {
                run: i,
                total,
                label: &label,
                fraction,
            })
        })
        .map_err(|source| ReproduceError::Run {
            label: label.clone(),
            source,
        })?;
        results.push((j, r));
    }

    let mut table1 = table(simulation, &results);
    for c in coplanar {
        if let Some(r) = find(&results, &c.name, LawKind::Rhc, true, None) {
            table1.push_str(&coplanar_line(c, &r.summary));
        }
    }
    let table2 = table(experiment, &results);

    let mut files: Files = Vec::new();
    let missing = |what: &str| ReproduceError::MissingRun(what.to_string());
    let (s_h, e_h) = (Some(simulation.rhc.tf), Some(experiment.rhc.tf));
    let sim_on = find(&results, &simulation.name, LawKind::Rhc, true, s_h)
        .ok_or_else(|| missing("simulation rhc planner"))?;
    let sim_off = find(&results, &simulation.name, LawKind::Rhc, false, s_h)
        .ok_or_else(|| missing("simulation rhc constant"))?;
    let sim_pass_off = find(&results, &simulation.name, LawKind::Passivity, false, None)
        .ok_or_else(|| missing("simulation passivity constant"))?;
    let exp_on = find(&results, &experiment.name, LawKind::Rhc, true, e_h)
        .ok_or_else(|| missing("experiment rhc planner"))?;
    let exp_off = find(&results, &experiment.name, LawKind::Rhc, false, e_h)
        .ok_or_else(|| missing("experiment rhc constant"))?;
    let sh = text::num(simulation.rhc.tf);
    let eh = text::num(experiment.rhc.tf);
    let figs = [
        (
            "fig4.svg",
            figures::fig4(
                &format!(
                    "Fig. 4: norm of the state (simulation; RHC T = {sh} s and passivity law)"
                ),
                &[
                    ("proposed (planner)", sim_on),
                    ("constant target, ref. [13]", sim_off),
                    ("passivity, constant target", sim_pass_off),
                ],
            ),
        ),
        (
            "fig5.svg",
            figures::fig5(
                &format!("Fig. 5: image trajectories (simulation, RHC T = {sh} s)"),
                simulation.camera.fov(),
                sim_on,
                sim_off,
            ),
        ),
        (
            "fig6.svg",
            figures::fig6(
                &format!("Fig. 6: pose error against g_cd_f (simulation, proposed, T = {sh} s)"),
                sim_on,
            ),
        ),
        (
            "fig8.svg",
            figures::fig8(
                &format!(
                    "Fig. 8: pose control and estimation errors (experiment emulation, proposed, T = {eh} s)"
                ),
                exp_on,
            ),
        ),
        (
            "fig9.svg",
            figures::fig9(
                &format!(
                    "Fig. 9: estimated and planned relative pose (experiment emulation, T = {eh} s)"
                ),
                exp_on,
            ),
        ),
        (
            "fig10.svg",
            figures::fig10(
                &format!("Fig. 10: image trajectories (experiment emulation, T = {eh} s)"),
                experiment.camera.fov(),
                exp_off,
                exp_on,
            ),
        ),
    ];
    for (name, svg) in figs {
        files.push((name.to_string(), svg.into_bytes()));
    }
    files.push(("table1.md".into(), table1.clone().into_bytes()));
    files.push(("table2.md".into(), table2.clone().into_bytes()));
    let summaries: Vec<Summary> = results.iter().map(|(_, r)| r.summary.clone()).collect();
    let json = serde_json::to_string_pretty(&summaries).unwrap_or_else(|_| "[]".into());
    files.push(("summary.json".into(), (json + "\n").into_bytes()));
    for (j, r) in &results {
        files.push((
            j.file.clone(),
            to_csv(&r.samples, r.f_final.points()).into_bytes(),
        ));
    }
    Ok(Reproduction {
        files,
        table1,
        table2,
        summaries,
    })
}
