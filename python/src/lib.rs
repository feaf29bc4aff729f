//! `pvfc._native`: the Rust side of the `pvfc` Python package.
//!
//! The Python layer (`python/pvfc/__init__.py`) builds the public API on these pieces:
//! [`scenario`] (scenario documents edited by key path and checked by the simulator's
//! loader), [`run`] (one simulation as a NumPy table, the paper's reproduction),
//! [`controller`] (the C/GMRES solver of the paper's model), [`visual_loop`] (the whole
//! control loop of a scenario minus its plant), [`errors`] (the exceptions)
//! [`convert`] (Python values to and from TOML values) and [`args`] (numbers and arrays
//! from Python, refused by name when they are not real). No panic crosses into Python:
//! every call into the library is guarded and a panic becomes a `RuntimeError`.

use pyo3::prelude::*;

use pvfc::camera::{DEFAULT_CAPACITY, MIN_POINTS};
use pvfc::kernels::visual_servo::{INPUT_NAMES, NP, NU, NX, PARAMETER_NAMES, STATE_NAMES};

pub mod args;
pub mod controller;
pub mod convert;
pub mod errors;
pub mod run;
pub mod scenario;
mod signals;
pub mod visual_loop;

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ScenarioError", py.get_type::<errors::ScenarioError>())?;
    m.add("SimulationError", py.get_type::<errors::SimulationError>())?;
    m.add("SolverError", py.get_type::<errors::SolverError>())?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<scenario::Section>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<controller::PyStatus>()?;
    m.add_class::<visual_loop::PyVisualLoop>()?;
    m.add_class::<visual_loop::LoopOutput>()?;
    m.add_function(wrap_pyfunction!(scenario::builtin_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::_scenario_from_toml, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(run::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(run::_sample_blocks, m)?)?;
    m.add_function(wrap_pyfunction!(controller::pack_state, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_reference_loop, m)?)?;
    m.add_function(wrap_pyfunction!(controller::_status, m)?)?;
    m.add("NX", NX)?;
    m.add("NU", NU)?;
    m.add("NP", NP)?;
    m.add("MIN_POINTS", MIN_POINTS)?;
    m.add("MAX_POINTS", DEFAULT_CAPACITY)?;
    m.add("STATE_NAMES", STATE_NAMES.to_vec())?;
    m.add("INPUT_NAMES", INPUT_NAMES.to_vec())?;
    m.add("PARAMETER_NAMES", PARAMETER_NAMES.to_vec())?;
    m.add(
        "MODELS",
        pvfc::loop_model::LoopModel::all()
            .iter()
            .map(|m| m.name)
            .collect::<Vec<_>>(),
    )?;
    m.add(
        "BUILTIN_SCENARIOS",
        scenario::BUILTIN.map(|(n, _)| n).to_vec(),
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
