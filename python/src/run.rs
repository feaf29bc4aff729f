//! Running scenarios: one run with its time series as one NumPy table, and the paper's
//! reproduction written to a folder.
//!
//! Both run with the interpreter released (other Python threads go on) and look at
//! Python's signal handlers every few milliseconds (`signals`), so Ctrl-C stops a run with
//! `KeyboardInterrupt` as it stops the `pvfc` program, leaving no file behind.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArrayMethods};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use pvfc_sim::output::{Staging, check_destination};
use pvfc_sim::provenance::{COPIES, FolderChoice, Input, Provenance, read_scenario};
use pvfc_sim::record::{Sample, csv_header};
use pvfc_sim::reproduce::{
    FILES, ReproduceError, check_inputs, reproduce as rust_reproduce, scenarios_folder,
};
use pvfc_sim::simulator::{Recording, Run, RunResult, SimError, run_until_failure};
use pvfc_sim::{Overrides, Scenario};

use crate::args;
use crate::errors::{internal_error, scenario_error, simulation_error};
use crate::errors::{runtime_error, value_error};
use crate::scenario::{BUILTIN, path_argument, scenario_argument};
use crate::signals::SignalWatch;

/// Runs `f` with the interpreter released and a panic turned into an error value.
fn detached<T: Send>(
    py: Python<'_>,
    what: &str,
    f: impl FnOnce(&SignalWatch) -> T + Send,
) -> PyResult<(T, Option<PyErr>)> {
    py.detach(|| {
        let watch = SignalWatch::new();
        let out = catch_unwind(AssertUnwindSafe(|| f(&watch)));
        let raised = watch.into_raised();
        out.map(|v| (v, raised))
    })
    .map_err(|p| internal_error(what, p))
}

/// `json.loads` of a serde serialisation: the same dict a reader of the program's
/// `summary.json` gets.
fn json_to_py<'py>(py: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| runtime_error(format!("internal error (summary to JSON): {e}")))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// Runs a checked scenario; returns the pieces `pvfc.SimulationResult` is built from.
#[pyfunction]
// The numbers are taken as objects and checked by `args` (errors naming them); `None`
// stands for the default, which the text signature shows.
#[pyo3(signature = (scenario, keep_every = None), text_signature = "(scenario, keep_every=1)")]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    keep_every: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_argument(scenario, "scenario")?;
    let keep_every = match keep_every {
        Some(k) => args::count(k, "keep_every", 1, usize::MAX, "at least 1")?,
        None => 1,
    };
    let sc: Scenario = scenario.borrow().checked.clone();
    let (result, raised) = detached(py, "simulate", |watch| {
        let stop = || watch.stop();
        let recording = Recording {
            csv: None,
            keep_every,
            stop: &stop,
        };
        run_until_failure(&sc, recording, &mut |_| {})
    })?;
    match result {
        Ok(Run {
            result,
            failure: None,
        }) => result_dict(py, &sc, &result),
        // The periods before the failure go with the error, as the program writes them;
        // `pvfc.simulate` turns them into the exception's `partial`.
        Ok(Run {
            result,
            failure: Some(e),
        }) => {
            let err = simulation_error(py, &sc.name, &e);
            err.value(py)
                .setattr("_partial", result_dict(py, &sc, &result)?)?;
            Err(err)
        }
        Err(SimError::Interrupted { .. }) if raised.is_some() => {
            Err(raised.unwrap_or_else(|| runtime_error("interrupted")))
        }
        Err(e) => Err(simulation_error(py, &sc.name, &e)),
    }
}

/// The pieces `pvfc.SimulationResult` is built from, of a run or of the part of it before
/// its failure.
fn result_dict<'py>(py: Python<'py>, sc: &Scenario, r: &RunResult) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("summary", json_to_py(py, &r.summary)?)?;
    // The samples as one (periods, columns) table in CSV column order; the blocks say
    // which columns are which signal.
    let first = r.samples.first().copied().unwrap_or_default();
    let blocks = first.blocks();
    let width: usize = blocks.iter().map(|(_, b)| b.len()).sum();
    let columns: Vec<String> = csv_header(sc.camera.point_count())
        .trim_end()
        .split(',')
        .map(str::to_string)
        .collect();
    if columns.len() != width {
        return Err(runtime_error(format!(
            "internal error: {} CSV columns but {width} sample values",
            columns.len()
        )));
    }
    let mut values = Vec::with_capacity(r.samples.len() * width);
    for s in &r.samples {
        values.extend(s.blocks().iter().flat_map(|(_, b)| b.iter().copied()));
    }
    let table = PyArray1::from_vec(py, values).reshape([r.samples.len(), width])?;
    out.set_item("table", table)?;
    out.set_item("columns", columns)?;
    let mut start = 0;
    let spans = PyList::empty(py);
    for (name, b) in blocks {
        spans.append((name, start, b.len()))?;
        start += b.len();
    }
    out.set_item("blocks", spans)?;
    out.set_item("f_final", PyArray1::from_slice(py, r.f_final.as_slice()))?;
    let goals = PyList::empty(py);
    for (t, f) in &r.goal_images {
        goals.append((*t, PyArray1::from_slice(py, f.as_slice())))?;
    }
    out.set_item("goal_images", goals)?;
    let fov = sc.camera.fov();
    out.set_item("fov", (fov.x_min, fov.x_max, fov.y_min, fov.y_max))?;
    out.set_item("dt", sc.dt)?;
    out.set_item("name", sc.name.clone())?;
    out.set_item("warnings", sc.warnings.clone())?;
    Ok(out)
}

/// Checks that the blocks of a sample of `points` feature points still cover the CSV
/// header (used by the tests).
#[pyfunction]
pub fn _sample_blocks(points: usize) -> Vec<(String, usize)> {
    let f = pvfc::camera::Features::zeros(points);
    Sample {
        f,
        f_meas: f,
        ..Sample::default()
    }
    .blocks()
    .iter()
    .map(|(n, b)| (n.to_string(), b.len()))
    .collect()
}

/// The scenarios `pvfc.reproduce` runs (`reproduce::FILES`), from `dir` or else the
/// compiled-in copies, each with the exact bytes it was parsed from (for the output's
/// provenance).
fn reproduce_inputs(py: Python<'_>, dir: Option<&Path>) -> PyResult<Vec<(Scenario, Input)>> {
    FILES
        .iter()
        .map(|file| {
            let read = match dir {
                Some(d) => read_scenario(&d.join(file), &Overrides::default()),
                None => {
                    let stem = file.trim_end_matches(".toml");
                    let (_, text) =
                        BUILTIN
                            .iter()
                            .find(|(name, _)| *name == stem)
                            .ok_or_else(|| {
                                runtime_error(format!("internal error: {file} not compiled in"))
                            })?;
                    Scenario::from_toml(text, &format!("scenarios/{file}"), &Overrides::default())
                        .map(|sc| (sc, Input::compiled(file, text.as_bytes().to_vec())))
                }
            };
            read.map_err(|e| scenario_error(py, e, false))
        })
        .collect()
}

/// Runs every comparison of the paper and writes the program's output set into `out`
/// (atomically: the folder holds its old contents or the complete new set).
#[pyfunction]
#[pyo3(signature = (out, scenarios = None))]
pub fn reproduce<'py>(
    py: Python<'py>,
    out: &Bound<'py, PyAny>,
    scenarios: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = path_argument(out, "out", "the output folder's path")?;
    let scenarios = scenarios
        .filter(|d| !d.is_none())
        .map(|d| path_argument(d, "scenarios", "a folder's path"))
        .transpose()?;
    check_destination(&out).map_err(|m| value_error(format!("out {m}")))?;
    let given = scenarios.as_ref().map(|d| d.display().to_string());
    let folder = scenarios_folder(scenarios.as_deref());
    let dir = folder.as_ref().map(|(d, _)| d.as_path());
    let (scenarios, inputs): (Vec<Scenario>, Vec<Input>) =
        reproduce_inputs(py, dir)?.into_iter().unzip();
    check_inputs(&scenarios).map_err(|m| value_error(format!("scenarios: {m}")))?;
    let warnings: Vec<String> = scenarios
        .iter()
        .flat_map(|s| s.warnings.iter().cloned())
        .collect();
    let provenance = Provenance {
        inputs,
        folder: Some(folder.unwrap_or((PathBuf::from(COPIES), FolderChoice::Compiled))),
    };
    let [sim, exp, cop, hyb] = <[Scenario; 4]>::try_from(scenarios)
        .map_err(|_| runtime_error("internal error: four scenarios expected"))?;
    let coplanar = [cop, hyb];
    let (result, raised) = detached(py, "reproduce", |watch| {
        let stop = || watch.stop();
        rust_reproduce(&sim, &exp, &coplanar, &stop, &mut |_| {})
    })?;
    if let Some(e) = raised {
        return Err(e);
    }
    let mut rep = result.map_err(|e| match &e {
        ReproduceError::Run { label, source } => {
            simulation_error(py, &format!("run `{label}` failed"), source)
        }
        ReproduceError::MissingRun(_) => runtime_error(e.to_string()),
    })?;
    // The call as Python made it, in place of a command line.
    let mut call = vec![
        "pvfc.reproduce".to_string(),
        format!("out={}", out.display()),
    ];
    if let Some(d) = &given {
        call.push(format!("scenarios={d}"));
    }
    rep.files.extend(provenance.files(call));
    let written = {
        let staging = Staging::new(&out).map_err(|e| runtime_error(e.to_string()))?;
        staging
            .write_all(&rep.files)
            .map_err(|e| runtime_error(e.to_string()))?;
        staging.commit().map_err(|e| runtime_error(e.to_string()))?
    };
    let d = PyDict::new(py);
    d.set_item("table1", rep.table1.clone())?;
    d.set_item("table2", rep.table2.clone())?;
    d.set_item("summaries", json_to_py(py, &rep.summaries)?)?;
    let names: Vec<String> = rep.files.iter().map(|(n, _)| n.clone()).collect();
    d.set_item("files", names)?;
    d.set_item("written", written)?;
    d.set_item("out", std::path::absolute(&out).unwrap_or(out))?;
    d.set_item("warnings", warnings)?;
    Ok(d)
}

/// Runs a sweep (`pvfc sweep`) of `samples` samples with seed `seed` on rayon's threads and
/// returns its `sweep.json` as a dict with the table (`sweep.md`) and the CSV. The sweep
/// runs on a thread of its own while this thread looks at Python's signal handlers, so
/// Ctrl-C stops it with `KeyboardInterrupt`; as with the program, the samples that had
/// finished (the longest prefix of them) are kept, and go with the exception as its
/// `_partial` (the same dict, flagged `interrupted`), which `pvfc.sweep` turns into its
/// `partial`. None finished: no `_partial`.
#[pyfunction]
#[pyo3(
    signature = (scenario, samples, seed = None),
    text_signature = "(scenario, samples, seed=0)"
)]
pub fn sweep<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    samples: &Bound<'py, PyAny>,
    seed: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = scenario_argument(scenario, "scenario")?;
    use std::sync::atomic::{AtomicBool, Ordering};

    use pvfc_sim::sweep::{self, SweepError};

    let max = sweep::MAX_SAMPLES;
    let samples = args::count(samples, "samples", 1, max, &format!("1 to {max}"))?;
    let seed = match seed {
        Some(s) => args::integer(s, "seed", 0, u64::MAX, "0 to 2**64 - 1")?,
        None => 0,
    };
    let sc: Scenario = scenario.borrow().checked.clone();
    let refused = |e: SweepError| value_error(format!("{}: {e}", sc.name));
    sweep::run_count(&sc, samples).map_err(refused)?;
    let stop = AtomicBool::new(false);
    let (result, raised) = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                catch_unwind(AssertUnwindSafe(|| {
                    let stop = || stop.load(Ordering::Relaxed);
                    sweep::sweep_until_stopped(&sc, seed, samples, &stop, &|| {})
                }))
            });
            let mut raised = None;
            while !worker.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(20));
                if raised.is_none()
                    && let Err(e) = Python::attach(|py| py.check_signals())
                {
                    raised = Some(e);
                    stop.store(true, Ordering::Relaxed);
                }
            }
            (worker.join(), raised)
        })
    });
    let sw = match (result, raised) {
        // Stopped by a signal: the exception its handler raised is raised, with the
        // samples that finished (all of them when the signal came as the last run ended).
        // Attaching them cannot replace that exception: should it fail (a handler's own
        // exception refusing attributes), the exception goes without them.
        (Ok(Ok(Ok(sw))), Some(e)) => {
            if let Ok(d) = sweep_dict(py, &sw) {
                let _ = e.value(py).setattr("_partial", d);
            }
            return Err(e);
        }
        (Ok(Ok(Err(SweepError::Interrupted))), Some(e)) => return Err(e),
        // Only a signal sets `stop`; a sweep cut short otherwise is refused whole.
        (Ok(Ok(Ok(sw))), None) if sw.interrupted() => {
            return Err(refused(SweepError::Interrupted));
        }
        (Ok(Ok(Ok(sw))), None) => sw,
        (Ok(Ok(Err(e))), _) => return Err(refused(e)),
        (Ok(Err(p)) | Err(p), _) => return Err(internal_error("sweep", p)),
    };
    sweep_dict(py, &sw)
}

/// The pieces `pvfc.SweepResult` is built from: `sweep.json` as a dict, `sweep.md` and
/// `sweep.csv`.
fn sweep_dict<'py>(py: Python<'py>, sw: &pvfc_sim::sweep::Sweep) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item(
        "report",
        py.import("json")?.call_method1("loads", (sw.json(),))?,
    )?;
    out.set_item("table", sw.table())?;
    out.set_item("csv", sw.csv())?;
    Ok(out)
}
