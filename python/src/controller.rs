//! `pvfc.Controller`: the C/GMRES solver on the paper's model, or on any model of its state
//! layout chosen by name, for a user's own loop, and the helpers around it (the state layout, `pack_state`, an in-process reference run).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::LazyLock;

use numpy::{PyArray1, PyArray2, PyArrayMethods};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use serde::Deserialize;

use pvfc::cgmres::{Settings, SettingsError, SolverError as RustSolverError, StartReport, Status};
use pvfc::controller::{VisualServoSolver, Weights};
use pvfc::kernels::visual_servo::{NU, NX, VisualServo};
use pvfc::kernels::{OcpModel, Parameters};
use pvfc::loop_model::{LoopModel, LoopSolver};
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::se3::{self, Pose, PoseError};
use pvfc_sim::model::{Model, ModelParams};
use pvfc_sim::scenario::solver_size_problem;

use crate::args::{self, num};
use crate::convert;
use crate::errors::{internal_error, solver_error};
use crate::errors::{runtime_error, type_error, value_error};
use crate::scenario::scenario_argument;
use crate::signals::SignalWatch;

/// Deserialises a Python mapping into a serde type, errors naming `prefix.key`.
fn from_mapping<T: for<'de> Deserialize<'de>>(value: toml::Value, prefix: &str) -> PyResult<T> {
    from_mapping_by(value, prefix, |d| T::deserialize(d))
}

/// Deserialises a Python mapping by `read` (a type's `deserialize`, or a reader chosen at
/// run time such as a model's parameters), errors naming `prefix.key`.
fn from_mapping_by<T>(
    value: toml::Value,
    prefix: &str,
    read: impl FnOnce(
        serde_path_to_error::Deserializer<'_, '_, toml::Value>,
    ) -> Result<T, toml::de::Error>,
) -> PyResult<T> {
    let mut track = serde_path_to_error::Track::new();
    let read = read(serde_path_to_error::Deserializer::new(value, &mut track));
    read.map_err(|e| serde_path_to_error::Error::new(track.path(), e))
        .map_err(|e| {
            let path = e.path().to_string();
            let key = if path == "." {
                prefix.to_string()
            } else {
                format!("{prefix}.{path}")
            };
            let message = e.inner().message().trim().to_string();
            let message = match message
                .strip_prefix("missing field `")
                .and_then(|r| r.strip_suffix('`'))
            {
                Some(field) => return value_error(format!("{key}.{field}: missing")),
                None => message,
            };
            value_error(format!("{key}: {message}"))
        })
}

fn mapping(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<toml::Table> {
    let refused = || {
        type_error(format!(
            "{what}: expected a mapping of names to values (a dict), got {}",
            args::type_name(obj)
        ))
    };
    // What the conversion takes as a table: a dict, a scenario section (`to_dict`) or
    // another mapping (`items`). Anything else is refused here, before the conversion
    // would name it as a value it cannot take.
    let table_like =
        obj.is_instance_of::<PyDict>() || obj.hasattr("to_dict")? || obj.hasattr("items")?;
    if obj.is_none() || !table_like {
        return Err(refused());
    }
    match convert::from_py(obj, what)? {
        Some(toml::Value::Table(t)) => Ok(t),
        _ => Err(refused()),
    }
}

/// The paper's weights from a mapping (`q_pc`, `q_rc`, `q_pe`, `q_re`, `r`, `rho`).
fn weights_from(obj: &Bound<'_, PyAny>) -> PyResult<Weights> {
    from_mapping(toml::Value::Table(mapping(obj, "weights")?), "weights")
}

/// A model's parameters from a mapping, by the names of its generated parameter struct.
fn params_from(model: Model, table: toml::Table) -> PyResult<ModelParams> {
    from_mapping_by(toml::Value::Table(table), "weights", |d| {
        model.read_params(d)
    })
}

/// `current` with the weights a mapping names replaced: the getter returns a dict, so a
/// user naturally sets one key (`ctl.weights = {"rho": 2.0}`) and means the others to stay.
/// A key set to None is refused: elsewhere None omits a key, which here would keep its
/// value without a word (`ctl.weights = {"q_dz": None}` meaning to turn it off).
fn weights_over(current: &ModelParams, obj: &Bound<'_, PyAny>) -> PyResult<ModelParams> {
    if let Some(key) = key_set_to_none(obj)? {
        return Err(value_error(format!(
            "weights.{key} = None: a controller's weights cannot be omitted (the keys not \
             given keep their values; give a number)"
        )));
    }
    let mut table = toml::Table::try_from(current)
        .map_err(|e| runtime_error(format!("internal error (weights): {e}")))?;
    table.extend(mapping(obj, "weights")?);
    params_from(current.model(), table)
}

/// The first key of a dict (or of another object with `items()`) whose value is None,
/// escaped for a message.
fn key_set_to_none(obj: &Bound<'_, PyAny>) -> PyResult<Option<String>> {
    let items = match obj.cast::<PyDict>() {
        Ok(d) => d.items().into_any(),
        Err(_) if obj.hasattr("items")? => obj.call_method0("items")?,
        Err(_) => return Ok(None),
    };
    for pair in items.try_iter()? {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = pair?.extract()?;
        if v.is_none() {
            return Ok(Some(pvfc_sim::text::escape(&k.str()?.to_string_lossy())));
        }
    }
    Ok(None)
}

/// The model of a name (`model=` of `pvfc.Controller`), the error listing the names.
fn model_named(obj: &Bound<'_, PyAny>) -> PyResult<Model> {
    // Lossily: a str that is no UTF-8 (a lone surrogate) is a name of no model, not a
    // "got str" type error.
    let name = obj
        .cast::<PyString>()
        .map_err(|_| {
            type_error(format!(
                "model: expected a model's name (a str), got {}",
                args::type_name(obj)
            ))
        })?
        .to_string_lossy();
    Model::named(&name).ok_or_else(|| {
        value_error(format!(
            "model = {}: no such model; the models of the loop's state are {} \
                 (pvfc.MODELS)",
            LoopModel::shown_name(&name),
            LoopModel::names()
        ))
    })
}

/// A settings error as the `ValueError` of every other bad setting: `settings.<key> =
/// value: requirement`, under the `[rhc]` name (`horizon` for `tf`) and with `prefix`
/// (`settings`, or `rhc` for a scenario's). Whether `validate` or the solver's own
/// workspace check found it, the user sees one kind of error for one kind of mistake.
fn settings_error(e: &SettingsError, prefix: &str) -> PyErr {
    let key = match e.field {
        "tf" => format!("{prefix}.horizon"),
        "dt" => "dt".to_string(),
        f => format!("{prefix}.{f}"),
    };
    value_error(format!("{key} = {}: {}", e.value, e.requirement))
}

/// Solver settings: `Settings::new(horizon, dt)`'s defaults under the keys given (the
/// scenario file's `[rhc]` names: `horizon`, `n`, `alpha`, ...), checked.
fn settings_from(obj: &Bound<'_, PyAny>, dt: f64) -> PyResult<Settings> {
    let given = mapping(obj, "settings")?;
    let horizon = match given.get("horizon") {
        Some(toml::Value::Float(h)) => *h,
        Some(toml::Value::Integer(h)) => *h as f64,
        Some(other) => {
            return Err(value_error(format!(
                "settings.horizon = {other}: must be a real number (s)"
            )));
        }
        None => {
            return Err(value_error(
                "settings.horizon: missing (the final horizon T_f in seconds; every other \
                 setting has a default)",
            ));
        }
    };
    let mut table = toml::Table::try_from(Settings::new(horizon, dt))
        .map_err(|e| runtime_error(format!("internal error (settings): {e}")))?;
    let zeta_given = given.contains_key("zeta");
    for (k, v) in given {
        table.insert(k, v);
    }
    let mut s: Settings = from_mapping(toml::Value::Table(table), "settings")?;
    s.dt = dt;
    s.validate().map_err(|e| match e.field {
        // The default `zeta = 1 / dt` of a positive `dt` can still be infinite (a
        // subnormal `dt`): the value to change is `dt`, or `zeta` given.
        "zeta" if !zeta_given && dt.is_finite() && dt > 0.0 => value_error(format!(
            "dt = {}: its default settings.zeta = 1/dt = {}: {} (give settings.zeta)",
            num(dt),
            e.value,
            e.requirement
        )),
        _ => settings_error(&e, "settings"),
    })?;
    // The size limits of a scenario file's `[rhc]`, so that a typo cannot reserve gigabytes
    // here either.
    if let Some((key, value, reason)) = solver_size_problem(&s, "settings") {
        return Err(value_error(format!("{key} = {value}: {reason}")));
    }
    Ok(s)
}

fn settings_to_py<'py>(py: Python<'py>, s: &Settings) -> PyResult<Bound<'py, PyDict>> {
    let t = toml::Table::try_from(*s)
        .map_err(|e| runtime_error(format!("internal error (settings): {e}")))?;
    convert::table_to_py(py, &t)
}

/// Health of the last update: `|F|`, the horizon and GMRES's work.
#[pyclass(module = "pvfc", name = "Status", frozen, get_all)]
#[derive(Clone)]
pub struct PyStatus {
    /// Time of the update (s).
    t: f64,
    /// Horizon length `T(t)` used (s).
    horizon: f64,
    /// Optimality residual `|F(U, x, t)|` before the step: the solver's health.
    optimality: f64,
    /// Norm of the multiple-shooting defects (0 for single shooting).
    defect: f64,
    /// `hypot(optimality, defect)`, the value checked against the divergence bound.
    residual: f64,
    /// Residual left by GMRES.
    gmres_residual: f64,
    /// Krylov directions GMRES used.
    gmres_iterations: usize,
}

impl From<&Status> for PyStatus {
    fn from(s: &Status) -> Self {
        // No `..`: a field added to the library's `Status` is a compile error here.
        let &Status {
            t,
            horizon,
            optimality,
            defect,
            residual,
            gmres_residual,
            gmres_iterations,
        } = s;
        Self {
            t,
            horizon,
            optimality,
            defect,
            residual,
            gmres_residual,
            gmres_iterations,
        }
    }
}

/// Rebuilds a pickled or copied [`PyStatus`] from its fields, in their order.
#[pyfunction]
pub fn _status(
    t: f64,
    horizon: f64,
    optimality: f64,
    defect: f64,
    residual: f64,
    gmres_residual: f64,
    gmres_iterations: usize,
) -> PyStatus {
    PyStatus {
        t,
        horizon,
        optimality,
        defect,
        residual,
        gmres_residual,
        gmres_iterations,
    }
}

/// The fields of a [`PyStatus`], in the order [`_status`] takes them.
type StatusFields = (f64, f64, f64, f64, f64, f64, usize);

#[pymethods]
impl PyStatus {
    /// Pickles (and copies) as its fields: a status is a plain record of numbers, which a
    /// log kept across processes or a `copy.copy` holds.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, StatusFields)> {
        let rebuild = py.import("pvfc._native")?.getattr("_status")?;
        // No `..`: a field added to the status is a compile error here.
        let &PyStatus {
            t,
            horizon,
            optimality,
            defect,
            residual,
            gmres_residual,
            gmres_iterations,
        } = self;
        Ok((
            rebuild,
            (
                t,
                horizon,
                optimality,
                defect,
                residual,
                gmres_residual,
                gmres_iterations,
            ),
        ))
    }

    fn __repr__(&self) -> String {
        format!(
            "Status(t={}, horizon={}, optimality={:e}, residual={:e}, gmres_iterations={})",
            num(self.t),
            num(self.horizon),
            self.optimality,
            self.residual,
            self.gmres_iterations
        )
    }
}

/// The initial solve's report as a dict (`Controller.start_report`).
pub(crate) fn start_report_to_py<'py>(
    py: Python<'py>,
    r: &StartReport,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let method = toml::Value::try_from(r.method)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| r.method.to_string());
    d.set_item("method", method)?;
    d.set_item("horizon", r.horizon)?;
    d.set_item("cost", r.cost)?;
    d.set_item("residual", r.residual)?;
    d.set_item("min_eigenvalue", r.min_eigenvalue)?;
    d.set_item("max_abs_eigenvalue", r.max_abs_eigenvalue)?;
    d.set_item("curvature_tolerance", r.curvature_tolerance)?;
    d.set_item("is_minimum", r.is_minimum)?;
    d.set_item("iterations", r.iterations)?;
    d.set_item("damped_steps", r.damped_steps)?;
    d.set_item("inner_iterations", r.inner_iterations)?;
    d.set_item("lanczos_steps", r.lanczos_steps)?;
    d.set_item("saddle_escapes", r.saddle_escapes)?;
    Ok(d)
}

/// An input sequence, `NU` per stage, as a NumPy array of shape `(stages, NU)`.
fn sequence_array<'py>(py: Python<'py>, u: &[[f64; NU]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, u.as_flattened()).reshape([u.len(), NU])
}

/// The prediction state of the paper's model from any real array-like, named `name`.
fn state_array(state: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; NX]> {
    // The sizes come from the generated model, so the message follows a model change.
    static EXPECTED: LazyLock<String> = LazyLock::new(|| {
        format!(
            "the {NX} real values of the paper's model's state, shape ({NX},) \
             (pvfc.STATE_NAMES; pvfc.pack_state builds it)"
        )
    });
    args::real_vector::<NX>(state, name, &EXPECTED)
}

/// The receding-horizon controller (C/GMRES) of the paper's model, `visual_servo`, or of
/// another generated model with its states and inputs (`model=`, one of `pvfc.MODELS`), for
/// a simulator or robot loop of one's own: each `update(t, X)` takes the prediction state
/// `X = [p_ec, q_ec, p_ee, q_ee]` (14 values, quaternions scalar first) and returns the
/// input `u = [u_c; u_e]` (12 values, m/s and rad/s) to hold over the coming period.
#[pyclass(module = "pvfc", name = "Controller")]
pub struct Controller {
    solver: Box<dyn LoopSolver>,
    /// The model the solver runs, whose parameter struct reads and shows the weights.
    model: Model,
    /// The status of the last successful update since creation or `reset()`, kept here so
    /// that `status` still has it after a failed update (the solver's own is all zero
    /// before the first update, which Python shows as None instead).
    last_status: Option<Status>,
}

impl Controller {
    /// Builds the solver, a panic in the library becoming an internal error. `prefix`
    /// names the settings in errors (`settings`, or `rhc` for a scenario's).
    fn build(
        py: Python<'_>,
        settings: Settings,
        params: &ModelParams,
        prefix: &str,
    ) -> PyResult<Self> {
        let model = params.model();
        let p = params.to_vec();
        let solver = catch_unwind(|| model.loop_model().solver(settings, &p))
            .map_err(|e| internal_error("building the controller", e))?
            .map_err(|e| match e {
                // The workspace check of `new` (e.g. `n = 2**62`) is a bad setting like
                // any `validate` finds.
                RustSolverError::InvalidSettings(s) => settings_error(&s, prefix),
                // Above the library's workspace limit: the package's own size limits
                // (`solver_size_problem`) refuse such settings first, by key.
                e @ RustSolverError::Workspace { .. } => value_error(e.to_string()),
                e => solver_error(py, &e),
            })?;
        Ok(Self {
            solver,
            model,
            last_status: None,
        })
    }

    /// The solver's parameters as the model's parameter struct.
    fn params(&self) -> PyResult<ModelParams> {
        self.model.params_from(self.solver.params()).ok_or_else(|| {
            runtime_error("internal error (weights): the solver's model is not its own")
        })
    }

    /// Runs `f` on the solver with the interpreter released (`Python::detach`), so that
    /// other Python threads (a camera callback, a GUI, a ROS node's spinner) run during an
    /// update or a start; the inputs are copied out of Python objects before, the results
    /// turned into Python objects after. Releasing and taking back the interpreter costs
    /// at most about 1 % of a call (BENCHMARKS.md). `f` gets the question an initial solve
    /// asks between its iterations, which looks at Python's signal handlers: an exception
    /// they raise (Ctrl-C's `KeyboardInterrupt`) stops the solve and is raised here.
    fn guarded<T: Send>(
        &mut self,
        py: Python<'_>,
        f: impl FnOnce(&mut dyn LoopSolver, &dyn Fn() -> bool) -> Result<T, RustSolverError> + Send,
    ) -> PyResult<T> {
        let solver = self.solver.as_mut();
        let out = py.detach(|| {
            let watch = SignalWatch::new();
            let out = catch_unwind(AssertUnwindSafe(|| f(solver, &|| watch.stop())));
            (out, watch.into_raised())
        });
        match out {
            (Ok(Ok(v)), _) => Ok(v),
            (Ok(Err(RustSolverError::Stopped { .. })), Some(raised)) => Err(raised),
            (Ok(Err(e)), _) => Err(solver_error(py, &e)),
            (Err(p), _) => Err(internal_error("the controller", p)),
        }
    }
}

#[pymethods]
impl Controller {
    /// Builds the solver once, with all its memory: `weights` by name (for the paper's
    /// model `q_pc`, `q_rc`, `q_pe`, `q_re`, `r` (12), `rho`; another model's are those of
    /// its parameter struct, e.g. `q_dz` too), `settings` by the scenario file's `[rhc]`
    /// names (`horizon` required; the others default as `Settings::new` documents), `dt`
    /// the control period in seconds, `model` the name of the model (`pvfc.MODELS`).
    #[new]
    #[pyo3(signature = (weights, settings, dt, model = None))]
    fn new(
        py: Python<'_>,
        weights: &Bound<'_, PyAny>,
        settings: &Bound<'_, PyAny>,
        dt: &Bound<'_, PyAny>,
        model: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let dt = args::real(dt, "dt", " (s)")?;
        let model = model.map(model_named).transpose()?.unwrap_or_default();
        let params = params_from(model, mapping(weights, "weights")?)?;
        let settings = settings_from(settings, dt)?;
        Self::build(py, settings, &params, "settings")
    }

    /// The controller a scenario's receding-horizon runs use: its model
    /// (`controller.model`), its `[weights]`, its `[rhc]` settings and its `time.dt`.
    #[staticmethod]
    fn from_scenario(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        let scenario = scenario_argument(scenario, "scenario")?;
        let sc = &scenario.borrow().checked;
        Self::build(py, sc.rhc, &sc.parameters, "rhc")
    }

    /// One control period: the input `u` (12 values) to apply over `[t, t + dt)` for the
    /// measured or estimated state `X` (14 values). The first call (and the first after
    /// `reset()`) solves the initial problem. Raises `pvfc.SolverError` on divergence, a
    /// non-finite value, a saddle start, an invalid state or a time before the previous
    /// update; after such an error call `reset()`. Other Python threads run while the
    /// solver works; a call from another thread on this controller meanwhile raises
    /// `RuntimeError` and changes nothing. Ctrl-C during the initial solve raises
    /// `KeyboardInterrupt` within a few milliseconds and leaves the controller as `reset()`
    /// does.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        // A non-finite `t` is the solver's to refuse (SolverError, kind NonFiniteInput).
        let t = args::real(t, "t", " (s)")?;
        let x = state_array(state, "state")?;
        let (u, status) = self.guarded(py, |s, stop| {
            let status = s.update_with_stop(t, &x, stop)?;
            Ok((*s.u0(), status))
        })?;
        self.last_status = Some(status);
        Ok(PyArray1::from_slice(py, &u))
    }

    /// The states the current input sequence predicts over the horizon from the state
    /// `state` (14 values) at time `t` (s), shape `(n + 1, 14)`: `state` first, each next
    /// one an Euler step of the model over the horizon's step `T(t) / n` (the model the
    /// controller optimises). After an update at `t` the sequence is the one advanced for
    /// the next period. For looking ahead: where the plan takes the camera, whether the
    /// image features stay in view along it. Changes nothing.
    fn predicted_states<'py>(
        &mut self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = args::real(t, "t", " (s)")?;
        let x = state_array(state, "state")?;
        let mut out = vec![[0.0; NX]; self.solver.settings().n + 1];
        self.guarded(py, |s, _| s.predicted_states(t, &x, &mut out))?;
        PyArray1::from_slice(py, out.as_flattened()).reshape([out.len(), NX])
    }

    /// Forgets the iterate: the next `update` solves the initial problem again (needed
    /// after a failed update); `status` is None again until it succeeds.
    fn reset(&mut self) {
        self.solver.reset();
        self.last_status = None;
    }

    /// Status of the last successful update since creation or `reset()` (None before the
    /// first), also after a failed update, as C's `pvfc_controller_status` gives it.
    #[getter]
    fn status(&self) -> Option<PyStatus> {
        self.last_status.as_ref().map(PyStatus::from)
    }

    /// What the initial solve found (cost `J`, `|F|`, smallest curvature, whether it is a
    /// minimum, iterations) as a dict; None before the first update and after `reset()`.
    #[getter]
    fn start_report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.solver
            .start_report()
            .map(|r| start_report_to_py(py, r))
            .transpose()
    }

    /// Whether an initial solution exists and updates continue from it.
    #[getter]
    fn initialized(&self) -> bool {
        self.solver.is_initialized()
    }

    /// The input applied last, `u_0` (zeros before the first update).
    #[getter]
    fn u0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.solver.u0())
    }

    /// The whole input sequence `U` over the horizon, shape `(n, 12)`: zero before the
    /// first update and after `reset()`, unless `initial_guess` was set.
    #[getter]
    fn solution<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        sequence_array(py, self.solver.solution())
    }

    /// The input sequence every initial solve starts from, shape `(n, 12)`: zero unless
    /// set. Setting it to one input, shape `(12,)`, puts that input at every stage; shape
    /// `(n, 12)` gives one per stage (a previous run's `solution`, an offline plan). A
    /// start near the solution wanted needs fewer iterations and may reach a minimum that
    /// a start from zero misses. Before the first update the solution becomes the guess at
    /// once; on a running controller the guess waits for the next start, after `reset()`,
    /// which keeps it. A value of another shape or not finite is refused and changes
    /// nothing.
    #[getter]
    fn initial_guess<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        sequence_array(py, self.solver.initial_guess())
    }

    #[setter]
    fn set_initial_guess(&mut self, py: Python<'_>, u: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.solver.settings().n;
        let expected = format!(
            "one input of {NU} real values for every stage, shape ({NU},), or one per stage, \
             shape ({n}, {NU})"
        );
        // One dimension means the one input; anything else is read as the sequence, whose
        // shape check then names what was given.
        let ndim = py.import("numpy")?.call_method1("ndim", (u,));
        let one = ndim.and_then(|d| d.extract::<usize>()).ok() == Some(1);
        let shape: &[usize] = if one { &[NU] } else { &[n, NU] };
        let u = args::real_array(u, "initial_guess", shape, &expected)?;
        // `iter` walks the values in logical order, whatever the strides.
        let values: Vec<f64> = u.try_readonly()?.as_array().iter().copied().collect();
        let (stages, _) = values.as_chunks::<NU>();
        self.guarded(py, |s, _| s.set_initial_guess(stages))
    }

    /// Horizon length `T(t)` at time `t` (s), measured from the initial solve.
    fn horizon_at(&self, t: &Bound<'_, PyAny>) -> PyResult<f64> {
        // `horizon` clamps a NaN elapsed time to 0 and would answer 0.0.
        let t = args::finite_real(t, "t", " (s)")?;
        Ok(self.solver.horizon(t))
    }

    /// The settings the solver was built with, by the `[rhc]` names (`dt` not included).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        settings_to_py(py, self.solver.settings())
    }

    /// The name of the model the controller runs (one of `pvfc.MODELS`).
    #[getter]
    fn model(&self) -> &'static str {
        self.model.name()
    }

    /// The weights (the model's parameters), by name.
    #[getter]
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = toml::Table::try_from(self.params()?)
            .map_err(|e| runtime_error(format!("internal error (weights): {e}")))?;
        convert::table_to_py(py, &t)
    }

    /// Changes the weights between updates (the continuation then tracks the new optimum).
    /// Only the weights the mapping names change: `ctl.weights = {"rho": 2.0}` keeps the
    /// others. A weight set to None is refused (a controller's weights have no default).
    #[setter]
    fn set_weights(&mut self, py: Python<'_>, weights: &Bound<'_, PyAny>) -> PyResult<()> {
        let w = weights_over(&self.params()?, weights)?;
        self.guarded(py, |s, _| s.set_params(&w.to_vec()))
    }

    /// The states the controller keeps itself, as of its last update: the model's states
    /// after the 14 measured ones (`visual_servo_integral`'s integral of the position
    /// error; none for a model of the paper's states). Zero before the first update and
    /// after `reset()`.
    #[getter]
    fn extra_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.solver.extra_state())
    }

    /// Sets the states the controller keeps itself (as many as it has, finite), from which
    /// its next update advances them; a refused value changes nothing.
    #[setter]
    fn set_extra_state(&mut self, py: Python<'_>, z: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.solver.extra_state().len();
        let expected = format!(
            "the {n} real values of the states the model `{}` keeps after the measured 14, \
             shape ({n},)",
            self.model.name()
        );
        let z = args::real_array(z, "extra_state", &[n], &expected)?;
        // `iter` walks the values in logical order, whatever the strides: `as_slice` would
        // refuse a strided view, such as every other value of a longer array.
        let z: Vec<f64> = z.try_readonly()?.as_array().iter().copied().collect();
        self.guarded(py, |s, _| s.set_extra_state(&z))
    }

    /// Control period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.solver.settings().dt
    }

    /// An independent copy (same iterate, same settings).
    fn copy(&self) -> Self {
        Self {
            solver: self.solver.clone(),
            model: self.model,
            last_status: self.last_status,
        }
    }

    fn __copy__(&self) -> Self {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy()
    }

    /// Refused with the way out: a pickle could only rebuild the controller without its
    /// running iterate, whose next update would silently solve the initial problem again.
    fn __reduce__(&self) -> PyResult<()> {
        Err(type_error(format!(
            "pvfc.Controller (model {}) cannot be pickled: it holds the solver's running \
             iterate; pickle its scenario (pvfc.Controller.from_scenario) or its weights, \
             settings, dt and model, and build it again (copy() copies it, iterate included)",
            self.model.name()
        )))
    }

    fn __repr__(&self) -> String {
        let s = self.solver.settings();
        format!(
            "<pvfc.Controller model={}, horizon={} s, n={}, dt={} s, {}>",
            self.model.name(),
            num(s.tf),
            s.n,
            num(s.dt),
            if self.solver.is_initialized() {
                "running"
            } else {
                "not started"
            }
        )
    }
}

/// How far the bottom row of a homogeneous transform may be from `[0, 0, 0, 1]`: rounding
/// only. A larger difference means the matrix is not a transform (often a transpose, whose
/// translation would be dropped without a word).
const BOTTOM_ROW_TOLERANCE: f64 = 1e-12;

/// A pose argument (a 4 x 4 homogeneous transform), refused by name when it is not one.
pub(crate) fn pose_from(m: &Bound<'_, PyAny>, what: &str) -> PyResult<Pose> {
    let a = args::real_matrix4(
        m,
        what,
        "a 4 x 4 homogeneous transform [[R, p], [0, 0, 0, 1]]",
    )?;
    let g = Pose::new(
        Matrix3::from_fn(|i, j| a[i][j]),
        Vector3::new(a[0][3], a[1][3], a[2][3]),
    );
    let bottom = a[3];
    if !g.is_finite() || bottom.iter().any(|v| !v.is_finite()) {
        return Err(value_error(format!("{what}: not finite")));
    }
    let off = bottom
        .iter()
        .zip([0.0, 0.0, 0.0, 1.0])
        .any(|(v, want)| (v - want).abs() > BOTTOM_ROW_TOLERANCE);
    if off {
        return Err(value_error(format!(
            "{what}: the bottom row of a homogeneous transform is [0, 0, 0, 1], got [{}] \
             (a transposed matrix?)",
            bottom.map(num).join(", ")
        )));
    }
    // The library's test of a pose; its entries are finite here, so only the rotation can
    // fail it (`|R^T R - I| + |det R - 1|`: a reflection, det -1, is 2 away).
    if let Err(PoseError::NotARotation { defect }) = g.check() {
        return Err(value_error(format!(
            "{what}: the upper-left 3 x 3 block is not a rotation (|R^T R - I| + |det R - 1| = \
             {defect:e}, det {})",
            g.r.determinant()
        )));
    }
    Ok(g)
}

/// The prediction state `X = [p_ec, q_ec, p_ee, q_ee]` of a control error `g_ec` and an
/// estimation error `g_ee`, each a 4 x 4 homogeneous transform.
#[pyfunction]
pub fn pack_state<'py>(
    py: Python<'py>,
    g_ec: &Bound<'py, PyAny>,
    g_ee: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = se3::pack_state(&pose_from(g_ec, "g_ec")?, &pose_from(g_ee, "g_ee")?);
    Ok(PyArray1::from_slice(py, &x))
}

/// `(times, states, inputs)` of [`_reference_loop`].
type ReferenceRun<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// A reference for the tests, computed by Rust alone: the README's first library example,
/// the solver on the paper's model in a loop that integrates the model's own equation
/// (`X <- X + dt f(X, u)`) for `steps` periods from `x0`. Returns `(times, states, inputs)`:
/// the state each update saw and the input it returned.
#[pyfunction]
pub fn _reference_loop<'py>(
    py: Python<'py>,
    weights: &Bound<'py, PyAny>,
    settings: &Bound<'py, PyAny>,
    dt: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    steps: &Bound<'py, PyAny>,
) -> PyResult<ReferenceRun<'py>> {
    let dt = args::real(dt, "dt", " (s)")?;
    let steps = args::count(steps, "steps", 0, 1 << 24, "0 to 2**24")?;
    let w = weights_from(weights)?;
    let s = settings_from(settings, dt)?;
    let mut x = state_array(x0, "x0")?;
    let p = w.to_array();
    let run = || -> Result<_, RustSolverError> {
        let mut solver = VisualServoSolver::new(s, p)?;
        let (mut ts, mut xs, mut us) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..steps {
            let t = k as f64 * dt;
            solver.update(t, &x)?;
            let u = *solver.u0();
            ts.push(t);
            xs.extend_from_slice(&x);
            us.extend_from_slice(&u);
            let mut dx = [0.0; NX];
            VisualServo::f(&x, &u, &p, &mut dx);
            x.iter_mut().zip(&dx).for_each(|(xi, di)| *xi += dt * di);
        }
        Ok((ts, xs, us))
    };
    let (ts, xs, us) = catch_unwind(AssertUnwindSafe(run))
        .map_err(|e| internal_error("the reference loop", e))?
        .map_err(|e| solver_error(py, &e))?;
    Ok((
        PyArray1::from_vec(py, ts),
        PyArray1::from_vec(py, xs).reshape([steps, NX])?,
        PyArray1::from_vec(py, us).reshape([steps, NU])?,
    ))
}
