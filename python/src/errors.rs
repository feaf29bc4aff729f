//! The package's exceptions and how the Rust errors become them.
//!
//! Every message is the Rust error's own one-line text, the one the `pvfc` program prints
//! after `pvfc: error: `; the structured parts are attributes as well.

use pyo3::create_exception;
use pyo3::exceptions::{PyAttributeError, PyKeyError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;

use pvfc::cgmres::SolverError as RustSolverError;
use pvfc_sim::text::one_line;
use pvfc_sim::{ScenarioError as RustScenarioError, SimError};

create_exception!(
    pvfc,
    ScenarioError,
    PyValueError,
    "A scenario (a file, or a value set from Python) was rejected: the same one-line message \
     as the `pvfc` program's, `path[:line:column]: key = value: reason`. Attributes: `path`, \
     `line`, `column` (None for values set from Python), `key`, `value` (as written), \
     `reason`, and `errors` (every problem of a failed problem check, else `[reason]`)."
);

create_exception!(
    pvfc,
    SimulationError,
    PyRuntimeError,
    "A run stopped early: a point crossed the image plane, the solver diverged, the planner \
     failed. The message is the `pvfc` program's; attributes `kind` (`\"camera\"`, \
     `\"controller\"`, `\"planner\"`), `time` (s, None when not known) and, from \
     `pvfc.simulate`, `partial` (the `SimulationResult` of the periods before the failing \
     one, None when the first period failed)."
);

create_exception!(
    pvfc,
    SolverError,
    PyRuntimeError,
    "A C/GMRES update or construction failed. The message is the solver's; attribute `kind` \
     names the Rust variant, one of: `\"NonFiniteInput\"` (a NaN or infinite time `t`, or value \
     set as `extra_state` or `initial_guess`), \
     `\"InvalidState\"` (a non-finite state component, or a quaternion of norm below 1e-6 \
     or above 1e6) and `\"TimeWentBackwards\"`, which leave the controller as it was; \
     `\"NonFinite\"`, `\"Diverged\"`, `\"InitialSolveFailed\"` and `\"SaddleStart\"`, \
     after which the controller needs `reset()` and until then raises `\"NeedsReset\"`; \
     `\"Allocation\"` (settings too large for the machine); `\"EmptyModel\"` (never for \
     the paper's model); `\"InvalidArgument\"` (never from the calls this package \
     exposes); `\"ParameterCount\"` (never from this package, which reads weights by \
     name); `\"Stopped\"` (never: a signal handler's exception, such as Ctrl-C's \
     `KeyboardInterrupt`, that stops an initial solve is raised instead). Bad settings \
     and weights (`\"InvalidSettings\"`, `\"Workspace\"`: a workspace above the \
     library's 1 GiB limit, which the package's own size limits refuse first, \
     `\"InvalidParameter\"`: a weight outside its domain) raise `ValueError` naming the \
     key instead."
);

/// The package's plain exceptions, each message made one line of bounded length
/// (`pvfc_sim::text::one_line`: line breaks become spaces, other control characters are
/// escaped): a message may quote a key or value from the caller, and a dict key such as
/// `"\n"` must not break it.
pub fn value_error(message: impl AsRef<str>) -> PyErr {
    PyValueError::new_err(one_line(message.as_ref()))
}

/// See [`value_error`].
pub fn type_error(message: impl AsRef<str>) -> PyErr {
    PyTypeError::new_err(one_line(message.as_ref()))
}

/// See [`value_error`].
pub fn key_error(message: impl AsRef<str>) -> PyErr {
    PyKeyError::new_err(one_line(message.as_ref()))
}

/// See [`value_error`].
pub fn attribute_error(message: impl AsRef<str>) -> PyErr {
    PyAttributeError::new_err(one_line(message.as_ref()))
}

/// See [`value_error`].
pub fn runtime_error(message: impl AsRef<str>) -> PyErr {
    PyRuntimeError::new_err(one_line(message.as_ref()))
}

/// A scenario error as a `ScenarioError`. `from_python`: the value came from Python, not
/// from a file, so the line and column (which would point into a regenerated text) are
/// dropped, as the program drops them for a command-line value.
pub fn scenario_error(py: Python<'_>, mut e: RustScenarioError, from_python: bool) -> PyErr {
    if from_python {
        e = e.without_positions();
    }
    let err = ScenarioError::new_err(e.to_string());
    let set = |name: &str, v: Bound<'_, PyAny>| {
        // Setting an attribute on a fresh exception cannot fail in practice; if it did the
        // message still carries everything.
        let _ = err.value(py).setattr(name, v);
    };
    let none = || py.None().into_bound(py);
    let s = |x: &str| {
        x.into_pyobject(py)
            .map_or_else(|_| none(), |v| v.into_any())
    };
    let opt = |x: &Option<String>| x.as_deref().map_or_else(none, s);
    let n = |x: usize| {
        x.into_pyobject(py)
            .map_or_else(|_| none(), |v| v.into_any())
    };
    let list =
        |xs: &[String]| pyo3::types::PyList::new(py, xs).map_or_else(|_| none(), |l| l.into_any());
    match &e {
        RustScenarioError::Io { path, message } => {
            set("path", s(path));
            set("line", none());
            set("column", none());
            set("key", none());
            set("value", none());
            set("reason", s(message));
            set("errors", list(std::slice::from_ref(message)));
        }
        RustScenarioError::Key {
            path,
            at,
            key,
            value,
            reason,
        } => {
            set("path", s(path));
            set("line", at.map_or_else(none, |a| n(a.0)));
            set("column", at.map_or_else(none, |a| n(a.1)));
            set("key", opt(key));
            set("value", opt(value));
            set("reason", s(reason));
            set("errors", list(std::slice::from_ref(reason)));
        }
        RustScenarioError::Validation { path, errors } => {
            // The first problem's key and place; every problem's message in `errors`.
            let first = errors.first();
            let at = first.and_then(|p| p.at);
            set("path", s(path));
            set("line", at.map_or_else(none, |a| n(a.0)));
            set("column", at.map_or_else(none, |a| n(a.1)));
            set("key", first.map_or_else(none, |p| s(&p.key)));
            // The first problem's value and reason apart when it checks one number; else
            // no value, and every message as the reason.
            let parts = first.and_then(|p| p.value_and_reason.as_ref());
            set("value", parts.map_or_else(none, |(v, _)| s(v)));
            let messages: Vec<String> = errors.iter().map(|p| p.message.clone()).collect();
            match parts {
                Some((_, reason)) if errors.len() == 1 => set("reason", s(reason)),
                _ => set("reason", s(&messages.join("; "))),
            }
            set("errors", list(&messages));
        }
    }
    err
}

/// A failed run as a `SimulationError`, with the program's message `scenario: error`.
pub fn simulation_error(py: Python<'_>, scenario: &str, e: &SimError) -> PyErr {
    let err = SimulationError::new_err(format!("{scenario}: {e}"));
    let (kind, time) = match e {
        SimError::Camera(_) => ("camera", None),
        SimError::Controller { time, .. } => ("controller", Some(*time)),
        SimError::Planner(_) => ("planner", None),
        SimError::Write(_) => ("write", None),
        SimError::Interrupted { time } => ("interrupted", Some(*time)),
    };
    let v = err.value(py);
    let _ = v.setattr("kind", kind);
    let _ = v.setattr("time", time);
    err
}

/// A solver error as a `SolverError`; a weight outside its domain, a bad argument rather than a
/// failure of the solver, as a `ValueError` naming the weight.
pub fn solver_error(py: Python<'_>, e: &RustSolverError) -> PyErr {
    if let RustSolverError::InvalidParameter(_) = e {
        return value_error(format!("weights: {e}"));
    }
    let err = SolverError::new_err(e.to_string());
    let _ = err.value(py).setattr("kind", kind(e));
    err
}

/// The `kind` of a `SolverError`: the variant's name. Exhaustive, so that a new variant is
/// a compile error here until it is added to the list in `SolverError`'s docstring.
fn kind(e: &RustSolverError) -> &'static str {
    match e {
        RustSolverError::InvalidSettings(_) => "InvalidSettings",
        RustSolverError::EmptyModel { .. } => "EmptyModel",
        RustSolverError::NonFiniteInput { .. } => "NonFiniteInput",
        RustSolverError::InvalidArgument { .. } => "InvalidArgument",
        RustSolverError::InvalidParameter(_) => "InvalidParameter",
        RustSolverError::ParameterCount { .. } => "ParameterCount",
        RustSolverError::InvalidState(_) => "InvalidState",
        RustSolverError::TimeWentBackwards { .. } => "TimeWentBackwards",
        RustSolverError::Workspace { .. } => "Workspace",
        RustSolverError::Allocation { .. } => "Allocation",
        RustSolverError::NonFinite { .. } => "NonFinite",
        RustSolverError::Diverged { .. } => "Diverged",
        RustSolverError::InitialSolveFailed { .. } => "InitialSolveFailed",
        RustSolverError::SaddleStart { .. } => "SaddleStart",
        RustSolverError::Stopped { .. } => "Stopped",
        RustSolverError::NeedsReset => "NeedsReset",
    }
}

/// A panic caught at the boundary (a bug): a `RuntimeError` with its message rather than
/// PyO3's `PanicException`, which is not an `Exception`.
pub fn internal_error(what: &str, payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let msg = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    runtime_error(format!(
        "internal error in {what} (a bug in pvfc, please report it): {msg}"
    ))
}
