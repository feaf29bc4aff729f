//! Python values to and from TOML values, and dotted key paths into a TOML table.
//!
//! A scenario lives on the Python side as the serde types' own TOML document, so every key
//! the schema has is reachable by its file name with no field mirrored here.

use crate::args;
use crate::errors::{key_error, type_error, value_error};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// The key paths are the simulator's ([`pvfc_sim::keypath`]), shared with `pvfc study`'s
/// `--set`: one parser and one editor of the document for both.
pub use pvfc_sim::keypath::{Step, describe, get, set};

/// Parses `camera.points[1][2]` into its steps (the form the scenario errors print); a
/// malformed path is a `KeyError`.
pub fn parse_path(key: &str) -> PyResult<Vec<Step>> {
    pvfc_sim::keypath::parse(key).map_err(key_error)
}

/// A TOML value as a Python object: tables are dicts, arrays lists, datetimes strings.
pub fn to_py<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::String(s) => PyString::new(py, s).into_any(),
        toml::Value::Integer(i) => i.into_pyobject(py)?.into_any(),
        toml::Value::Float(f) => PyFloat::new(py, *f).into_any(),
        toml::Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::Datetime(d) => PyString::new(py, &d.to_string()).into_any(),
        toml::Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any()
        }
        toml::Value::Table(t) => table_to_py(py, t)?.into_any(),
    })
}

/// A TOML table as a Python dict.
pub fn table_to_py<'py>(py: Python<'py>, t: &toml::Table) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in t {
        d.set_item(k, to_py(py, v)?)?;
    }
    Ok(d)
}

/// A Python object as a TOML value; `None` is "absent" (an omitted optional key). Accepts
/// bool, int, float, str, mappings (anything with `items()`, or a `to_dict()` such as a
/// scenario section), sequences (list, tuple, and NumPy arrays and scalars through
/// `tolist()`).
pub fn from_py(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Option<toml::Value>> {
    if obj.is_none() {
        return Ok(None);
    }
    Ok(Some(value_from_py(obj, what, 0)?))
}

fn value_from_py(obj: &Bound<'_, PyAny>, what: &str, depth: usize) -> PyResult<toml::Value> {
    if depth > 32 {
        return Err(value_error(format!("{what}: nested too deeply")));
    }
    if obj.is_none() {
        return Err(type_error(format!(
            "{what}: None inside a value (None is only accepted for a whole key, to omit it)"
        )));
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<PyInt>() {
        let i: i64 = obj.extract().map_err(|_| {
            value_error(format!(
                "{what}: integer {} does not fit a TOML integer (64 bits)",
                pvfc_sim::text::snippet(&obj.to_string())
            ))
        })?;
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(toml::Value::Float(f.value()));
    }
    if let Some(s) = args::text(obj, what)? {
        return Ok(toml::Value::String(s));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let k = args::text(&k, &format!("{what}: a key"))?
                .ok_or_else(|| type_error(format!("{what}: table keys are strings")))?;
            // The key as the message shows it: a control character escaped, not printed.
            let sub = format!("{what}.{}", pvfc_sim::text::escape(&k));
            // None inside a table omits that key, as at the top.
            if !v.is_none() {
                t.insert(k, value_from_py(&v, &sub, depth + 1)?);
            }
        }
        return Ok(toml::Value::Table(t));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            a.push(value_from_py(&item?, &format!("{what}[{i}]"), depth + 1)?);
        }
        return Ok(toml::Value::Array(a));
    }
    // NumPy arrays and scalars: their Python equivalents.
    if let Ok(tolist) = obj.getattr("tolist") {
        let plain = tolist.call0()?;
        if !plain.is(obj) {
            return value_from_py(&plain, what, depth + 1);
        }
    }
    // Other mappings (a scenario section, MappingProxy, ...).
    if let Ok(to_dict) = obj.getattr("to_dict") {
        return value_from_py(&to_dict.call0()?, what, depth + 1);
    }
    if obj.hasattr("items")? {
        let d = PyDict::new(obj.py());
        for pair in obj.call_method0("items")?.try_iter()? {
            let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = pair?.extract()?;
            d.set_item(k, v)?;
        }
        return value_from_py(d.as_any(), what, depth + 1);
    }
    // Said of a scenario's value and of a controller's weight or setting alike.
    Err(type_error(format!(
        "{what}: a {} is not a value (bool, int, float, str, list, dict or a NumPy array)",
        obj.get_type().name()?
    )))
}
