//! How the paper's table moves with each assumption the paper does not state
//! (`pvfc assumptions`): the table's runs (the passivity law and receding-horizon control at
//! every `reproduce.horizons`, each with the constant target and with the file's planner)
//! once with the file as it is, then once per value of `[sweep.assumptions]`, one assumption
//! changed at a time: the initial estimate `gbar(0)`, the passivity gain, `lx = ly` and the
//! horizon growth rate `rhc.alpha`. A value for which the problem is undefined (a feature
//! outside the field of view at the start, the estimate or the target) is listed with the
//! validation module's reason instead of being run. Runs go through the sweep's parallel
//! runner ([`crate::sweep::run_parallel`]) and are classified like a sweep's runs.

use core::fmt::Write as _;

use serde::Serialize;

use crate::model::Model;
use crate::output::Files;
use crate::scenario::{LawKind, PaperTable, Scenario};
use crate::sweep::{self, Outcome, ReferenceKind, RunRecord, SweepError, Tolerances, problem};
use crate::text;
use crate::validation;
use pvfc::camera::CameraModel;

/// Which rows of the table an assumption can change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Rows {
    All,
    Passivity,
    Rhc,
}

/// One value of one assumption.
#[derive(Clone, Debug)]
struct Variant {
    assumption: &'static str,
    value: String,
    rows: Rows,
    /// The scenario to run, or why this value leaves the problem undefined.
    scenario: Result<Scenario, String>,
}

/// One row of the paper's table.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Row {
    law: LawKind,
    horizon: Option<f64>,
    paper: f64,
}

impl Row {
    fn label(&self) -> String {
        match self.horizon {
            None => "passivity".into(),
            Some(h) => format!("RHC T = {} s", text::num(h)),
        }
    }
}

/// A run of the study: variant, row, reference.
#[derive(Clone, Debug)]
struct Job {
    variant: usize,
    row: usize,
    reference: ReferenceKind,
}

/// The study's runs, before they run.
#[derive(Clone, Debug)]
pub struct Plan {
    paper: PaperTable,
    planner: ReferenceKind,
    rows: Vec<Row>,
    variants: Vec<Variant>,
    jobs: Vec<Job>,
    tol: Tolerances,
    scenario: String,
    /// The model the receding-horizon rows run (the file's `controller.model`).
    model: Model,
}

/// The completed study.
#[derive(Clone, Debug)]
pub struct Study {
    plan: Plan,
    records: Vec<RunRecord>,
}

/// The scenario with its checks run again (a changed value may leave the domain); the
/// reason is the first error and the count of the others.
fn checked(s: Scenario) -> Result<Scenario, String> {
    validation::validate(&problem(&s, s.camera.points(), s.g_co0, s.g_bar0))
        .map(|_| s)
        .map_err(|e| {
            let first = e.0.first().map_or_else(String::new, ToString::to_string);
            match e.0.len() {
                0 | 1 => first,
                n => format!("{first} (and {} more)", n - 1),
            }
        })
}

/// The scenario's camera model with `lx = ly = l`, or why it cannot be built.
fn with_intrinsics(sc: &Scenario, l: f64) -> Result<CameraModel, String> {
    CameraModel::new(sc.camera.points(), l, l, *sc.camera.fov()).map_err(|e| e.to_string())
}

/// The receding-horizon settings' checks, run again after a change, as a reason.
fn rhc_checked(s: &Scenario) -> Result<(), String> {
    s.rhc
        .validate()
        .map_err(|e| format!("rhc.{} {}", e.field, e.requirement))
}

/// Plans the study of a scenario with `[reproduce]` and `[sweep.assumptions]` tables.
pub fn plan(sc: &Scenario) -> Result<Plan, SweepError> {
    let missing = |what: &str| {
        SweepError::NotConfigured(format!(
            "scenario `{}` has no {what} table: the assumption study needs [reproduce] (the \
             paper's table) and [sweep.assumptions] (docs/notes/sweeps.md)",
            sc.name
        ))
    };
    let cfg = sweep::config(sc)?;
    let study = cfg
        .assumptions
        .as_ref()
        .ok_or_else(|| missing("[sweep.assumptions]"))?;
    let paper = sc.paper.clone().ok_or_else(|| missing("[reproduce]"))?;
    let mut rows = vec![Row {
        law: LawKind::Passivity,
        horizon: None,
        paper: paper.paper_passivity_cost,
    }];
    rows.extend(paper.rhc().map(|(h, c)| Row {
        law: LawKind::Rhc,
        horizon: Some(h),
        paper: c,
    }));
    let planner = ReferenceKind::from(sc.planner_config.mode);
    let mut variants = vec![Variant {
        assumption: "as in the file",
        value: "-".into(),
        rows: Rows::All,
        scenario: Ok(sc.clone()),
    }];
    for g in &study.g_bar {
        let mut s = sc.clone();
        s.g_bar0 = g.pose();
        variants.push(Variant {
            assumption: "initial estimate gbar(0)",
            value: format!(
                "p = {}, xi theta = {}",
                text::nums(&g.p),
                text::nums(&g.xi_theta)
            ),
            rows: Rows::All,
            scenario: checked(s),
        });
    }
    for k in &study.passivity_gains {
        let mut s = sc.clone();
        s.passivity_gain = Some(*k);
        variants.push(Variant {
            assumption: "passivity gain K",
            value: gain_name(sc, k),
            rows: Rows::Passivity,
            scenario: Ok(s),
        });
    }
    for &l in &study.intrinsics {
        let mut s = sc.clone();
        variants.push(Variant {
            assumption: "lx = ly [px]",
            value: text::num(l),
            rows: Rows::All,
            scenario: with_intrinsics(sc, l).and_then(|c| {
                s.camera = c;
                checked(s)
            }),
        });
    }
    for &a in &study.alpha {
        let mut s = sc.clone();
        s.rhc.alpha = a;
        variants.push(Variant {
            assumption: "rhc.alpha [1/s]",
            value: text::num(a),
            rows: Rows::Rhc,
            scenario: rhc_checked(&s).map(|()| s.clone()),
        });
    }
    for c in &study.combinations {
        let mut s = sc.clone();
        let mut parts = Vec::new();
        if let Some(g) = &c.g_bar {
            s.g_bar0 = g.pose();
            parts.push(format!("gbar(0).p = {}", text::nums(&g.p)));
        }
        if let Some(k) = &c.passivity_gain {
            s.passivity_gain = Some(*k);
            parts.push(format!("K = {}", gain_name(sc, k)));
        }
        if let Some(a) = c.alpha {
            s.rhc.alpha = a;
            parts.push(format!("alpha = {}", text::num(a)));
        }
        let mut scenario = Ok(());
        if let Some(l) = c.intrinsics {
            parts.push(format!("lx = ly = {}", text::num(l)));
            match with_intrinsics(sc, l) {
                Ok(cam) => s.camera = cam,
                Err(e) => scenario = Err(e),
            }
        }
        variants.push(Variant {
            assumption: "combined",
            value: parts.join(", "),
            rows: Rows::All,
            scenario: scenario.and_then(|()| {
                rhc_checked(&s)?;
                checked(s)
            }),
        });
    }
    let mut jobs = Vec::new();
    for (v, var) in variants.iter().enumerate() {
        if var.scenario.is_err() {
            continue;
        }
        for (r, row) in rows.iter().enumerate() {
            let applies = match var.rows {
                Rows::All => true,
                Rows::Passivity => row.law == LawKind::Passivity,
                Rows::Rhc => row.law == LawKind::Rhc,
            };
            if applies {
                for reference in [ReferenceKind::Constant, planner] {
                    jobs.push(Job {
                        variant: v,
                        row: r,
                        reference,
                    });
                }
            }
        }
    }
    Ok(Plan {
        paper,
        planner,
        rows,
        variants,
        jobs,
        tol: Tolerances::of(cfg),
        scenario: sc.name.clone(),
        model: sc.parameters.model(),
    })
}

/// A passivity gain by name when it is a familiar one.
fn gain_name(sc: &Scenario, k: &[f64; 12]) -> String {
    if k.iter().all(|&v| v == 1.0) {
        return "I".into();
    }
    let w = &sc.weights();
    let default: Vec<f64> = w.r.iter().map(|r| w.rho / (2.0 * r)).collect();
    if k.iter()
        .zip(&default)
        .all(|(a, b)| (a - b).abs() <= 1e-12 * b.abs())
    {
        return "(rho/2) R^-1".into();
    }
    let r_inv: Vec<f64> = w.r.iter().map(|r| 1.0 / r).collect();
    if let Some(c) = (k[0] / r_inv[0]).is_finite().then_some(k[0] / r_inv[0])
        && k.iter()
            .zip(&r_inv)
            .all(|(a, b)| (a - c * b).abs() <= 1e-9 * a.abs())
    {
        return format!("{} R^-1", text::num(c));
    }
    text::nums(k)
}

impl Plan {
    /// Number of runs.
    pub fn run_count(&self) -> usize {
        self.jobs.len()
    }

    /// Runs the study on rayon's current pool.
    pub fn run(
        &self,
        stop: &(dyn Fn() -> bool + Sync),
        done: &(dyn Fn() + Sync),
    ) -> Result<Study, SweepError> {
        let make = |j: &Job| {
            let row = self.rows[j.row];
            let base = match &self.variants[j.variant].scenario {
                Ok(s) => s,
                // Jobs are planned for runnable variants only.
                Err(_) => unreachable!("a job of an undefined variant"),
            };
            sweep::scheme_scenario(base, j.reference, row.law, row.horizon)
        };
        let records = sweep::run_parallel(&self.jobs, &make, self.tol, stop, done)?;
        Ok(Study {
            plan: self.clone(),
            records,
        })
    }
}

/// One run of the study, as written to `assumptions.csv` and `.json`.
#[derive(Clone, Debug, Serialize)]
struct Line<'a> {
    assumption: &'a str,
    value: &'a str,
    row: String,
    paper: f64,
    reference: &'static str,
    #[serde(flatten)]
    record: &'a RunRecord,
}

impl Study {
    fn find(&self, v: usize, r: usize, reference: ReferenceKind) -> Option<&RunRecord> {
        self.plan
            .jobs
            .iter()
            .position(|j| j.variant == v && j.row == r && j.reference == reference)
            .map(|i| &self.records[i])
    }

    fn lines(&self) -> Vec<Line<'_>> {
        self.plan
            .jobs
            .iter()
            .zip(&self.records)
            .map(|(j, rec)| {
                let var = &self.plan.variants[j.variant];
                let row = &self.plan.rows[j.row];
                Line {
                    assumption: var.assumption,
                    value: &var.value,
                    row: row.label(),
                    paper: row.paper,
                    reference: j.reference.name(),
                    record: rec,
                }
            })
            .collect()
    }

    /// `assumptions.md`: cost (29) per row under each variant, constant target and planner.
    pub fn table(&self) -> String {
        let p = &self.plan;
        let mut t = String::new();
        let _ = writeln!(
            t,
            "{} of the paper, scenario `{}`, one unstated assumption changed at a time. Each \
             cell: cost (29) with the constant target (ref. [13]) / with the planner ({} mode, \
             cost against g_cd(t)); `*` marks a run in which a feature left the field of view, \
             `=` a value that cannot change the row (it is the file's).\n",
            p.paper.table,
            p.scenario,
            p.planner.name()
        );
        // Which model gave the receding-horizon rows, said whichever it is: a table of
        // another model's runs beside the paper's numbers must not pass for the paper's.
        let _ = writeln!(
            t,
            "Model of the receding-horizon rows: {}; the passivity law runs no model.\n",
            p.model.described()
        );
        t.push_str("| assumption | value |");
        for r in &p.rows {
            let _ = write!(t, " {} |", r.label());
        }
        t.push_str("\n|---|---|");
        t.push_str(&"---|".repeat(p.rows.len()));
        t.push_str("\n| the paper | - |");
        for r in &p.rows {
            let _ = write!(t, " {} |", r.paper);
        }
        t.push('\n');
        for (v, var) in p.variants.iter().enumerate() {
            let _ = write!(t, "| {} | {} |", var.assumption, var.value);
            if let Err(reason) = &var.scenario {
                let _ = writeln!(
                    t,
                    " not run: {} |{}",
                    text::one_line(reason),
                    " |".repeat(p.rows.len().saturating_sub(1))
                );
                continue;
            }
            for r in 0..p.rows.len() {
                let cell = |reference| match self.find(v, r, reference) {
                    None => "=".to_string(),
                    Some(rec) => cell(rec),
                };
                let (a, b) = (cell(ReferenceKind::Constant), cell(p.planner));
                if a == "=" && b == "=" {
                    t.push_str(" = |");
                } else {
                    let _ = write!(t, " {a} / {b} |");
                }
            }
            t.push('\n');
        }
        t
    }

    /// `assumptions.csv`: one row per run.
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "assumption,value,row,paper,reference,outcome,cost_planned,cost_final,max_abs_eta,\
             seconds_outside_fov,final_position_error,final_rotation_error_deg,max_residual,\
             failure\n",
        );
        for l in self.lines() {
            let r = l.record;
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                text::csv_quoted(l.assumption, true),
                text::csv_quoted(l.value, true),
                l.row,
                l.paper,
                l.reference,
                r.outcome.name(),
                r.cost_planned,
                r.cost_final,
                r.max_abs_eta,
                r.seconds_outside_fov,
                r.final_position_error,
                r.final_rotation_error_deg,
                r.max_residual,
                text::csv_quoted(r.failure.as_deref().unwrap_or(""), true)
            );
        }
        s
    }

    /// The output files: `assumptions.md`, `assumptions.csv`, `assumptions.json`.
    pub fn files(&self) -> Files {
        #[derive(Serialize)]
        struct Skipped<'a> {
            assumption: &'a str,
            value: &'a str,
            reason: &'a str,
        }
        #[derive(Serialize)]
        struct Out<'a> {
            scenario: &'a str,
            model: &'a str,
            runs: Vec<Line<'a>>,
            not_run: Vec<Skipped<'a>>,
        }
        let out = Out {
            scenario: &self.plan.scenario,
            model: self.plan.model.name(),
            runs: self.lines(),
            not_run: self
                .plan
                .variants
                .iter()
                .filter_map(|v| {
                    v.scenario.as_ref().err().map(|reason| Skipped {
                        assumption: v.assumption,
                        value: &v.value,
                        reason,
                    })
                })
                .collect(),
        };
        let json = serde_json::to_string_pretty(&out).unwrap_or_else(|_| "{}".into()) + "\n";
        vec![
            ("assumptions.md".into(), self.table().into_bytes()),
            ("assumptions.csv".into(), self.csv().into_bytes()),
            ("assumptions.json".into(), json.into_bytes()),
        ]
    }
}

/// A table cell: the cost, `*` if a feature left the FOV, or the failure kind.
fn cell(r: &RunRecord) -> String {
    if r.outcome.is_failure() {
        return r.outcome.name().replace('_', " ");
    }
    let v = text::table_num(r.cost_planned, 1, None);
    if r.outcome == Outcome::FovViolation {
        v + "*"
    } else {
        v
    }
}
