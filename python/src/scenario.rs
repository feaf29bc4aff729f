//! `pvfc.Scenario` and its sections: a scenario file as its TOML document, edited by key
//! path and checked after every edit by the simulator's own loader.
//!
//! The document is the serde types' serialisation (`ScenarioFile` -> TOML table), so the
//! keys, their types and their checks are the schema's and nothing is mirrored here. An
//! edit is applied to a copy of the document, which is written out as TOML text and loaded
//! by `Scenario::from_toml` exactly as the `pvfc` program loads a file: the same parse, the
//! same type and range checks, the same problem checks and the same one-line errors (with
//! no line and column, which would point into the regenerated text). Only a document that
//! passes replaces the old one, so a `Scenario` object is always runnable.

use std::panic::catch_unwind;
use std::path::PathBuf;

use pyo3::exceptions::PyKeyError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use pvfc_sim::keypath::{self, Document, SEED};
use pvfc_sim::scenario::{ScenarioFile, parse_file, read_text};
use pvfc_sim::{Overrides, Scenario, ScenarioError as RustScenarioError};

use crate::args;
use crate::convert::{self, Step};
use crate::errors::{attribute_error, key_error, runtime_error, type_error, value_error};
use crate::errors::{internal_error, scenario_error};

/// The shipped scenario files, compiled in so that `pvfc.builtin_scenario` and
/// `pvfc.reproduce` work wherever the package is installed.
pub const BUILTIN: [(&str, &str); 7] = [
    (
        "paper-simulation",
        include_str!("../../scenarios/paper-simulation.toml"),
    ),
    (
        "paper-experiment",
        include_str!("../../scenarios/paper-experiment.toml"),
    ),
    (
        "coplanar-square",
        include_str!("../../scenarios/coplanar-square.toml"),
    ),
    (
        "coplanar-square-hybrid",
        include_str!("../../scenarios/coplanar-square-hybrid.toml"),
    ),
    (
        "planar-marker-8",
        include_str!("../../scenarios/planar-marker-8.toml"),
    ),
    (
        "waypoints-reached",
        include_str!("../../scenarios/waypoints-reached.toml"),
    ),
    (
        "waypoints-tour",
        include_str!("../../scenarios/waypoints-tour.toml"),
    ),
];

fn internal(what: &str, e: impl std::fmt::Display) -> PyErr {
    runtime_error(format!("internal error ({what}): {e}"))
}

/// A checked scenario and its canonical document. A noise seed the document cannot hold is
/// kept beside it ([`Document`]); every value shown to Python and the text written out show
/// the seed ([`PyScenario::with_seed`], [`PyScenario::to_toml`]).
struct Checked {
    scenario: Scenario,
    doc: toml::Table,
    big_seed: Option<u64>,
}

/// Loads checked scenario text, with `seed` (a seed kept beside the document) in place of
/// the text's when given.
fn check_text(
    py: Python<'_>,
    text: &str,
    label: &str,
    from_python: bool,
    seed: Option<u64>,
    doc: Option<&toml::Table>,
) -> PyResult<Checked> {
    let overrides = Overrides {
        seed,
        ..Overrides::default()
    };
    let scenario = catch_unwind(|| Scenario::from_toml(text, label, &overrides))
        .map_err(|p| internal_error("reading a scenario", p))?
        .map_err(|e| scenario_error(py, inline_value(e, doc), from_python))?;
    let file: ScenarioFile = parse_file(text, label, &overrides)
        .map_err(|e| internal("re-reading a checked scenario", e))?;
    let Document { table, big_seed } =
        keypath::document(&file).map_err(|e| internal("serialising a scenario", e))?;
    Ok(Checked {
        scenario,
        doc: table,
        big_seed,
    })
}

/// `e` with its value written inline when it is a table of `doc`, the document the text was
/// written from: the loader shows a value as the text at its place, and `toml` writes a
/// table given from Python (`sc["weights.rho"] = {"a": 1}`) as a header of its own, so the
/// message read `weights.rho = [weights.rho]: must be a number`. Inline it reads as a file
/// with `rho = { a = 1 }` gives it.
fn inline_value(mut e: RustScenarioError, doc: Option<&toml::Table>) -> RustScenarioError {
    if let (
        RustScenarioError::Key {
            key: Some(key),
            value: Some(value),
            ..
        },
        Some(doc),
    ) = (&mut e, doc)
        && let Ok(steps) = convert::parse_path(key)
        && let Some(v) = convert::get(doc, &steps)
        && match v {
            toml::Value::Table(_) => true,
            // An array of tables, written as `[[key]]` headers; other arrays are inline.
            toml::Value::Array(a) => !a.is_empty() && a.iter().all(toml::Value::is_table),
            _ => false,
        }
    {
        *value = v.to_string();
    }
    e
}

/// A scenario: every parameter of a run, by the scenario file's key names.
///
/// Read and change values as attributes (`sc.rhc.horizon = 0.4`, `sc.weights.rho`) or by
/// dotted key (`sc["rhc.horizon"] = 0.4`, `sc["camera.points[1]"]`); tables are returned as
/// live `Section` views, other values as plain Python values (lists for arrays). Every
/// change is checked at once, with the `pvfc` program's checks and messages, and a change
/// that fails (`pvfc.ScenarioError`, a `ValueError`) leaves the scenario as it was; use
/// `update({...})` for changes that are only valid together. Assigning `None` omits an
/// optional key (e.g. `sc.sensor.frame_rate = None`); assigning a dict to a table replaces
/// the table, while `update(rhc={...})` changes only the keys the dict names.
#[pyclass(module = "pvfc", name = "Scenario")]
pub struct PyScenario {
    label: String,
    doc: toml::Table,
    /// The noise seed when the document cannot hold it ([`Checked`]).
    big_seed: Option<u64>,
    /// The checked scenario the simulator runs.
    pub checked: Scenario,
}

impl PyScenario {
    fn from_text(py: Python<'_>, text: &str, label: &str, from_python: bool) -> PyResult<Self> {
        let c = check_text(py, text, label, from_python, None, None)?;
        Ok(Self::from_checked(label, c))
    }

    fn from_checked(label: &str, c: Checked) -> Self {
        Self {
            label: label.to_string(),
            doc: c.doc,
            big_seed: c.big_seed,
            checked: c.scenario,
        }
    }

    /// `obj`, the Python value of the document at `prefix` (a canonical dotted key, `""`
    /// for the whole), with the seed kept beside the document put in.
    fn with_seed<'py>(&self, prefix: &str, obj: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let Some(seed) = self.big_seed else {
            return Ok(obj);
        };
        let py = obj.py();
        match prefix {
            SEED => Ok(seed.into_pyobject(py)?.into_any()),
            "sensor" => {
                obj.set_item("seed", seed)?;
                Ok(obj)
            }
            "" => {
                obj.get_item("sensor")?.set_item("seed", seed)?;
                Ok(obj)
            }
            _ => Ok(obj),
        }
    }

    /// Applies edits `(key, value or None)` together, or none of them. `big_seed`: the edit
    /// (by index) that gives the noise seed a value above a TOML integer, whose value in
    /// the edits is a placeholder ([`seed_beyond_toml`]).
    fn apply(
        &mut self,
        py: Python<'_>,
        edits: Vec<(String, Option<toml::Value>)>,
        big_seed: Option<(usize, u64)>,
    ) -> PyResult<()> {
        let mut doc = self.doc.clone();
        // The seed kept beside the document stays unless an edit gives the seed; a large
        // seed given stays unless a later edit gives the seed again.
        let gives_seed = edits.iter().any(|(k, _)| keypath::overlaps(k, SEED));
        let given = big_seed
            .filter(|&(i, _)| {
                !edits[i + 1..]
                    .iter()
                    .any(|(k, _)| keypath::overlaps(k, SEED))
            })
            .map(|(_, seed)| seed);
        for (key, value) in edits {
            let steps = convert::parse_path(&key)?;
            convert::set(&mut doc, &steps, value).map_err(|reason| {
                scenario_error(
                    py,
                    RustScenarioError::Key {
                        path: self.label.clone(),
                        at: None,
                        key: Some(key.clone()),
                        value: None,
                        reason,
                    },
                    true,
                )
            })?;
        }
        let text = toml::to_string(&doc).map_err(|e| internal("writing a scenario", e))?;
        let seed = given.or(self.big_seed.filter(|_| !gives_seed));
        let c = check_text(py, &text, &self.label, true, seed, Some(&doc))?;
        self.doc = c.doc;
        self.big_seed = c.big_seed;
        self.checked = c.scenario;
        Ok(())
    }

    /// Whether `steps` (absent from the document) is a key of the schema: an optional key
    /// left out. Answered by the loader itself: with a placeholder value there, an unknown
    /// key is reported as `unknown field`, a known one as something else.
    fn schema_has(&self, steps: &[Step]) -> bool {
        if steps.iter().any(|s| matches!(s, Step::Index(_))) {
            return false;
        }
        let mut doc = self.doc.clone();
        if convert::set(
            &mut doc,
            steps,
            Some(toml::Value::Table(toml::Table::new())),
        )
        .is_err()
        {
            return false;
        }
        let Ok(text) = toml::to_string(&doc) else {
            return false;
        };
        let key = convert::describe(steps);
        let unknown = matches!(
            catch_unwind(|| Scenario::from_toml(&text, "", &Overrides::default())),
            Ok(Err(RustScenarioError::Key { key: Some(k), reason, .. }))
                if reason.starts_with("unknown field")
                    && (key == k || key.starts_with(&format!("{k}.")))
        );
        !unknown
    }

    /// The schema's key names of the table at `prefix` (`""`: the top level), in schema
    /// order: the list the loader's "unknown field" message gives.
    fn schema_keys(&self, prefix: &str) -> Vec<String> {
        let probe = "__pvfc_probe__";
        let key = if prefix.is_empty() {
            probe.to_string()
        } else {
            format!("{prefix}.{probe}")
        };
        let mut doc = self.doc.clone();
        let Ok(steps) = convert::parse_path(&key) else {
            return Vec::new();
        };
        if convert::set(&mut doc, &steps, Some(toml::Value::Boolean(true))).is_err() {
            return Vec::new();
        }
        let Ok(text) = toml::to_string(&doc) else {
            return Vec::new();
        };
        match catch_unwind(|| Scenario::from_toml(&text, "", &Overrides::default())) {
            Ok(Err(RustScenarioError::Key { reason, .. }))
                if reason.starts_with("unknown field") =>
            {
                let expected = reason.split_once("expected").map_or("", |(_, r)| r);
                expected
                    .split('`')
                    .skip(1)
                    .step_by(2)
                    .map(str::to_string)
                    .collect()
            }
            _ => Vec::new(),
        }
    }
}

/// `data` (a scenario's dict) with a `sensor.seed` beyond a TOML integer taken out, and that
/// seed, so that `to_dict()` of such a scenario reads back ([`Checked`]); anything else as
/// it is, for the usual conversion and its errors.
fn without_big_seed<'py>(data: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyAny>, Option<u64>)> {
    let unchanged = || Ok((data.clone(), None));
    let Ok(d) = data.cast::<PyDict>() else {
        return unchanged();
    };
    let Some(sensor) = d.get_item("sensor")? else {
        return unchanged();
    };
    let Ok(sensor) = sensor.cast::<PyDict>() else {
        return unchanged();
    };
    let Some(seed) = sensor.get_item("seed")? else {
        return unchanged();
    };
    if !seed.is_exact_instance_of::<pyo3::types::PyInt>() || seed.extract::<i64>().is_ok() {
        return unchanged();
    }
    let Ok(big) = seed.extract::<u64>() else {
        return unchanged();
    };
    let sensor = sensor.copy()?;
    sensor.set_item("seed", 0)?;
    let d = d.copy()?;
    d.set_item("sensor", sensor)?;
    Ok((d.into_any(), Some(big)))
}

/// A `str` argument as Rust text, refused naming `name` and what it is (`what`) when it is
/// another type or holds a lone surrogate: PyO3's own `&str` says "'NoneType' object is not
/// an instance of 'str'" or raises a bare `UnicodeEncodeError`, naming no argument.
fn str_argument(obj: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<String> {
    args::text(obj, name)?.ok_or_else(|| {
        type_error(format!(
            "{name}: expected {what} (a str), got {} {}",
            args::type_name(obj),
            args::shown(obj)
        ))
    })
}

/// A path argument (a `str`, `bytes` or `os.PathLike`), refused naming `name` and what it
/// is (`what`): PyO3's own `PathBuf` says "expected str, bytes or os.PathLike object, not
/// NoneType", naming no argument, and raises a bare `UnicodeEncodeError` for a `str` with a
/// lone surrogate, which no file name can hold.
pub fn path_argument(obj: &Bound<'_, PyAny>, name: &str, what: &str) -> PyResult<PathBuf> {
    obj.extract::<PathBuf>().map_err(|e| {
        if e.is_instance_of::<pyo3::exceptions::PyUnicodeError>(obj.py()) {
            value_error(format!(
                "{name} = {}: not a file name (it holds a lone surrogate)",
                args::shown(obj)
            ))
        } else {
            type_error(format!(
                "{name} = {}: expected {what} (a str or os.PathLike), not {}",
                args::shown(obj),
                args::type_name(obj)
            ))
        }
    })
}

/// A scenario argument named `name`, refused by name when it is no `pvfc.Scenario` (with a
/// hint for a dict, which `Scenario.from_dict` turns into one): PyO3's own refusal
/// ("'str' object is not an instance of 'Scenario'") names no argument and no way to get
/// one. Every entry point that takes a scenario takes it through here.
pub fn scenario_argument<'a, 'py>(
    obj: &'a Bound<'py, PyAny>,
    name: &str,
) -> PyResult<&'a Bound<'py, PyScenario>> {
    obj.cast::<PyScenario>().map_err(|_| {
        let hint = if obj.is_instance_of::<pyo3::types::PyDict>() {
            " (pvfc.Scenario.from_dict builds one)"
        } else {
            ""
        };
        type_error(format!(
            "{name}: expected a pvfc.Scenario (pvfc.load_scenario reads a file), got {}{hint}",
            args::type_name(obj)
        ))
    })
}

/// The `label` argument (what names a scenario in errors), `default` when not given.
fn label_argument(obj: Option<&Bound<'_, PyAny>>, default: &str) -> PyResult<String> {
    match obj {
        Some(l) => str_argument(l, "label", "a name for the scenario's errors"),
        None => Ok(default.to_string()),
    }
}

/// What a key path holds.
enum Found<'py> {
    /// A table: a live section.
    Table(String),
    /// Any other value, converted.
    Value(Bound<'py, PyAny>),
    /// An optional key of the schema, omitted.
    Omitted,
}

fn lookup<'py>(slf: &Bound<'py, PyScenario>, key: &str) -> PyResult<Found<'py>> {
    let py = slf.py();
    let steps = convert::parse_path(key)?;
    let this = slf.borrow();
    match convert::get(&this.doc, &steps) {
        Some(toml::Value::Table(_)) => Ok(Found::Table(convert::describe(&steps))),
        Some(v) => Ok(Found::Value(
            this.with_seed(&convert::describe(&steps), convert::to_py(py, v)?)?,
        )),
        None if this.schema_has(&steps) => Ok(Found::Omitted),
        None => Err(key_error(format!(
            "`{key}` is not a key of the scenario schema (docs/notes/scenarios.md)"
        ))),
    }
}

fn found_to_py<'py>(
    slf: &Bound<'py, PyScenario>,
    found: Found<'py>,
) -> PyResult<Bound<'py, PyAny>> {
    let py = slf.py();
    Ok(match found {
        Found::Table(prefix) => Bound::new(
            py,
            Section {
                scenario: slf.clone().unbind(),
                prefix,
            },
        )?
        .into_any(),
        Found::Value(v) => v,
        Found::Omitted => py.None().into_bound(py),
    })
}

fn get_item<'py>(slf: &Bound<'py, PyScenario>, key: &str) -> PyResult<Bound<'py, PyAny>> {
    let found = lookup(slf, key)?;
    found_to_py(slf, found)
}

fn get_attr<'py>(
    slf: &Bound<'py, PyScenario>,
    key: &str,
    name: &str,
) -> PyResult<Bound<'py, PyAny>> {
    if name.starts_with('_') {
        return Err(attribute_error(name));
    }
    match lookup(slf, key) {
        Ok(found) => found_to_py(slf, found),
        Err(e) if e.is_instance_of::<PyKeyError>(slf.py()) => Err(attribute_error(format!(
            "`{key}` is not a key of the scenario schema (docs/notes/scenarios.md)"
        ))),
        Err(e) => Err(e),
    }
}

/// A whole number above a TOML integer (2^63 - 1) and up to 2^64 - 1 given for the noise
/// seed `key`, which a file may hold (half of those `pvfc sweep --sample` writes) and
/// `pvfc simulate --seed` takes: kept beside the document ([`Checked`]), its value there a
/// placeholder. `None` for any other key or value, which converts as usual.
fn seed_beyond_toml(key: &str, value: &Bound<'_, PyAny>) -> Option<u64> {
    let is_seed = convert::parse_path(key).is_ok_and(|steps| convert::describe(&steps) == SEED);
    let integer = !value.is_instance_of::<pyo3::types::PyBool>()
        && (value.is_instance_of::<pyo3::types::PyInt>()
            || args::is_numpy_scalar(value, "integer"));
    if !is_seed || !integer || value.extract::<i64>().is_ok() {
        return None;
    }
    value.extract::<u64>().ok()
}

/// The placeholder of a seed kept beside the document.
const SEED_PLACEHOLDER: toml::Value = toml::Value::Integer(0);

fn set_item(slf: &Bound<'_, PyScenario>, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
    if let Some(seed) = seed_beyond_toml(key, value) {
        let edit = (key.to_string(), Some(SEED_PLACEHOLDER));
        return slf
            .borrow_mut()
            .apply(slf.py(), vec![edit], Some((0, seed)));
    }
    let v = convert::from_py(value, key)?;
    slf.borrow_mut()
        .apply(slf.py(), vec![(key.to_string(), v)], None)
}

/// `del sc[key]` (`attribute`: `del sc.key`): the key omitted. A key absent from the document
/// is refused unless the schema has it (an optional key already omitted, which stays so):
/// the loader would pass the document unchanged, so that `del sc.sensor.frame_rat`, a typo,
/// did nothing without a word.
fn del_item(slf: &Bound<'_, PyScenario>, key: &str, attribute: bool) -> PyResult<()> {
    let steps = convert::parse_path(key)?;
    {
        let this = slf.borrow();
        // An element past an array's end is the loader's to name ("index 9 is past the end").
        let indexed = steps.iter().any(|s| matches!(s, Step::Index(_)));
        if !indexed && convert::get(&this.doc, &steps).is_none() {
            if this.schema_has(&steps) {
                return Ok(());
            }
            let message =
                format!("`{key}` is not a key of the scenario schema (docs/notes/scenarios.md)");
            return Err(if attribute {
                attribute_error(message)
            } else {
                key_error(message)
            });
        }
    }
    slf.borrow_mut()
        .apply(slf.py(), vec![(key.to_string(), None)], None)
}

/// The edits of `update` for one `key = value`: a dict value (a table) becomes one edit
/// per key it names, recursively, so that it merges into the table there instead of
/// replacing it; `None` in it omits that key. Every other value is one edit. A seed above
/// a TOML integer is a placeholder edit whose index and seed go to `big_seed`.
fn merged_edits(
    key: String,
    value: &Bound<'_, PyAny>,
    edits: &mut Vec<(String, Option<toml::Value>)>,
    big_seed: &mut Option<(usize, u64)>,
    depth: usize,
) -> PyResult<()> {
    if depth > 32 {
        return Err(value_error(format!("{key}: nested too deeply")));
    }
    if let Ok(d) = value.cast::<PyDict>() {
        for (k, v) in d.iter() {
            let k = args::text(&k, &format!("{key}: a key"))?
                .ok_or_else(|| type_error(format!("{key}: table keys are strings")))?;
            merged_edits(join(&key, &k), &v, edits, big_seed, depth + 1)?;
        }
        return Ok(());
    }
    if let Some(seed) = seed_beyond_toml(&key, value) {
        *big_seed = Some((edits.len(), seed));
        edits.push((key, Some(SEED_PLACEHOLDER)));
        return Ok(());
    }
    // A section or another mapping: as the table it converts to.
    match convert::from_py(value, &key)? {
        Some(toml::Value::Table(t)) => {
            for (k, v) in t {
                flatten_table(join(&key, &k), v, edits);
            }
        }
        other => edits.push((key, other)),
    }
    Ok(())
}

fn flatten_table(key: String, value: toml::Value, edits: &mut Vec<(String, Option<toml::Value>)>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                flatten_table(join(&key, &k), v, edits);
            }
        }
        v => edits.push((key, Some(v))),
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

#[pymethods]
impl PyScenario {
    /// Reads and checks a scenario file, as `pvfc simulate FILE` does.
    #[staticmethod]
    fn load(py: Python<'_>, path: &Bound<'_, PyAny>) -> PyResult<Self> {
        let path = path_argument(path, "path", "a scenario file's path")?;
        let label = path.display().to_string();
        let text = read_text(&path).map_err(|e| scenario_error(py, e, false))?;
        Self::from_text(py, &text, &label, false)
    }

    /// Parses and checks scenario text; `label` names it in errors.
    #[staticmethod]
    #[pyo3(signature = (text, label = None), text_signature = "(text, label='<string>')")]
    fn from_toml(
        py: Python<'_>,
        text: &Bound<'_, PyAny>,
        label: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let text = str_argument(text, "text", "a scenario file's TOML text")?;
        let label = label_argument(label, "<string>")?;
        Self::from_text(py, &text, &label, false)
    }

    /// Builds a scenario from a nested dict of the file's tables (as `to_dict()` returns).
    #[staticmethod]
    #[pyo3(signature = (data, label = None), text_signature = "(data, label='<dict>')")]
    fn from_dict(
        py: Python<'_>,
        data: &Bound<'_, PyAny>,
        label: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let label = label_argument(label, "<dict>")?;
        let label = label.as_str();
        let refused = || {
            type_error(format!(
                "data: expected a dict of the scenario file's tables (as to_dict() returns), \
                 got {}",
                args::type_name(data)
            ))
        };
        if data.is_none() {
            return Err(refused());
        }
        let (data, seed) = without_big_seed(data)?;
        let Some(toml::Value::Table(t)) = convert::from_py(&data, "scenario")? else {
            return Err(refused());
        };
        let text = toml::to_string(&t).map_err(|e| internal("writing a scenario", e))?;
        let c = check_text(py, &text, label, true, seed, Some(&t))?;
        Ok(Self::from_checked(label, c))
    }

    /// Where the scenario came from (its file's path, or the label given).
    #[getter]
    fn path(&self) -> &str {
        &self.label
    }

    /// Warnings of the problem checks (outside a theorem's assumptions, but runnable), as
    /// the `pvfc` program prints them.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.checked.warnings.clone()
    }

    /// Number of control periods a run has.
    #[getter]
    fn steps(&self) -> usize {
        self.checked.steps()
    }

    fn __getattr__<'py>(slf: &Bound<'py, Self>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        get_attr(slf, name, name)
    }

    fn __setattr__(slf: &Bound<'_, Self>, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        set_item(slf, name, value)
    }

    fn __delattr__(slf: &Bound<'_, Self>, name: &str) -> PyResult<()> {
        del_item(slf, name, true)
    }

    fn __getitem__<'py>(slf: &Bound<'py, Self>, key: args::Key) -> PyResult<Bound<'py, PyAny>> {
        let key: &str = &key;
        get_item(slf, key)
    }

    fn __setitem__(
        slf: &Bound<'_, Self>,
        key: args::Key,
        value: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let key: &str = &key;
        set_item(slf, key, value)
    }

    fn __delitem__(slf: &Bound<'_, Self>, key: args::Key) -> PyResult<()> {
        del_item(slf, &key, false)
    }

    fn __contains__(&self, key: args::Key) -> PyResult<bool> {
        let key: &str = &key;
        let steps = convert::parse_path(key)?;
        Ok(convert::get(&self.doc, &steps).is_some())
    }

    /// The value at a dotted key, or `default` when it is omitted or not a key.
    #[pyo3(signature = (key, default = None))]
    fn get<'py>(
        slf: &Bound<'py, Self>,
        key: args::Key,
        default: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let key: &str = &key;
        let py = slf.py();
        let default = || default.clone().unwrap_or_else(|| py.None().into_bound(py));
        match lookup(slf, key) {
            Ok(Found::Omitted) => Ok(default()),
            Ok(found) => found_to_py(slf, found),
            Err(e) if e.is_instance_of::<PyKeyError>(py) => Ok(default()),
            Err(e) => Err(e),
        }
    }

    /// Changes several keys at once, checked together: `{"time.dt": 0.001, ...}`. A dict
    /// given for a table changes only the keys it names (`update(rhc={"horizon": 0.2})` is
    /// `update({"rhc.horizon": 0.2})`, the other `rhc` keys stay), and `None` in it omits
    /// that key; assigning a dict to a table (`sc.rhc = {...}`) replaces the whole table.
    #[pyo3(signature = (changes = None, **kwargs))]
    fn update(
        slf: &Bound<'_, Self>,
        changes: Option<&Bound<'_, PyAny>>,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<()> {
        let mut edits = Vec::new();
        let mut big_seed = None;
        let mut add = |mapping: &Bound<'_, PyAny>| -> PyResult<()> {
            let items = if let Ok(d) = mapping.cast::<PyDict>() {
                d.items().into_any()
            } else if mapping.hasattr("items")? {
                mapping.call_method0("items")?
            } else {
                return Err(type_error(format!(
                    "changes: expected a mapping of dotted keys to values (a dict), got {}",
                    args::type_name(mapping)
                )));
            };
            for pair in items.try_iter()? {
                let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = pair?.extract()?;
                let k = args::text(&k, "changes: a key")?.ok_or_else(|| {
                    type_error(format!(
                        "changes: keys are dotted names (str), got {} {}",
                        args::type_name(&k),
                        args::shown(&k)
                    ))
                })?;
                merged_edits(k, &v, &mut edits, &mut big_seed, 0)?;
            }
            Ok(())
        };
        if let Some(c) = changes {
            add(c)?;
        }
        if let Some(k) = kwargs {
            add(k.as_any())?;
        }
        slf.borrow_mut().apply(slf.py(), edits, big_seed)
    }

    /// The whole scenario as a nested dict of the file's tables (a copy).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = convert::table_to_py(py, &self.doc)?;
        Ok(self.with_seed("", d.into_any())?.cast_into::<PyDict>()?)
    }

    /// The scenario as TOML text (the file's keys and values; comments are not kept).
    fn to_toml(&self) -> PyResult<String> {
        let text = toml::to_string(&self.doc).map_err(|e| internal("writing a scenario", e))?;
        let Some(seed) = self.big_seed else {
            return Ok(text);
        };
        // The seed the document cannot hold, written by the scenario types' own writer.
        let overrides = Overrides {
            seed: Some(seed),
            ..Overrides::default()
        };
        let file = parse_file(&text, &self.label, &overrides)
            .map_err(|e| internal("re-reading a checked scenario", e))?;
        pvfc_sim::scenario::to_toml(&file).map_err(|e| internal("writing a scenario", e))
    }

    /// The top-level keys present (tables and values).
    fn keys(&self) -> Vec<String> {
        self.doc.keys().cloned().collect()
    }

    /// The top-level keys, as [`keys`](Self::keys) lists them: without it, `for k in sc`
    /// fell back to the sequence protocol and asked `sc[0]`, a key that is no str.
    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        PyList::new(py, self.doc.keys())?
            .try_iter()
            .map(Bound::into_any)
    }

    /// The number of top-level keys present.
    fn __len__(&self) -> usize {
        self.doc.len()
    }

    /// An independent copy.
    fn copy(&self) -> Self {
        Self {
            label: self.label.clone(),
            doc: self.doc.clone(),
            big_seed: self.big_seed,
            checked: self.checked.clone(),
        }
    }

    fn __copy__(&self) -> Self {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy()
    }

    /// Pickles as its TOML text and label (for multiprocessing).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let rebuild = py.import("pvfc")?.getattr("_scenario_from_toml")?;
        let args = (self.to_toml()?, self.label.clone());
        PyTuple::new(py, [rebuild, args.into_pyobject(py)?.into_any()])
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyScenario>().is_ok_and(|o| {
            let o = o.borrow();
            o.doc == self.doc && o.big_seed == self.big_seed
        })
    }

    fn __dir__(&self) -> Vec<String> {
        let mut names = self.schema_keys("");
        for extra in [
            "copy",
            "from_dict",
            "from_toml",
            "get",
            "keys",
            "load",
            "path",
            "steps",
            "to_dict",
            "to_toml",
            "update",
            "warnings",
        ] {
            names.push(extra.to_string());
        }
        names
    }

    fn __repr__(&self) -> String {
        let name = self
            .doc
            .get("name")
            .and_then(toml::Value::as_str)
            .unwrap_or("?");
        format!("<pvfc.Scenario {name:?} from {}>", self.label)
    }
}

/// A table of a scenario (`sc.rhc`, `sc.camera.fov`): a live view, reading and writing the
/// scenario it came from by the same rules.
#[pyclass(module = "pvfc", name = "Section", frozen)]
pub struct Section {
    scenario: Py<PyScenario>,
    prefix: String,
}

impl Section {
    fn bound<'py>(&self, py: Python<'py>) -> &Bound<'py, PyScenario> {
        self.scenario.bind(py)
    }

    fn table(&self, py: Python<'_>) -> PyResult<toml::Table> {
        let sc = self.bound(py).borrow();
        let steps = convert::parse_path(&self.prefix)?;
        match convert::get(&sc.doc, &steps) {
            Some(toml::Value::Table(t)) => Ok(t.clone()),
            _ => Err(key_error(format!(
                "`{}` is no longer a table of the scenario",
                self.prefix
            ))),
        }
    }
}

#[pymethods]
impl Section {
    fn __getattr__<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        get_attr(self.bound(py), &join(&self.prefix, name), name)
    }

    fn __setattr__(&self, py: Python<'_>, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        set_item(self.bound(py), &join(&self.prefix, name), value)
    }

    fn __delattr__(&self, py: Python<'_>, name: &str) -> PyResult<()> {
        del_item(self.bound(py), &join(&self.prefix, name), true)
    }

    fn __getitem__<'py>(&self, py: Python<'py>, key: args::Key) -> PyResult<Bound<'py, PyAny>> {
        let key: &str = &key;
        get_item(self.bound(py), &join(&self.prefix, key))
    }

    fn __setitem__(
        &self,
        py: Python<'_>,
        key: args::Key,
        value: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let key: &str = &key;
        set_item(self.bound(py), &join(&self.prefix, key), value)
    }

    fn __delitem__(&self, py: Python<'_>, key: args::Key) -> PyResult<()> {
        del_item(self.bound(py), &join(&self.prefix, &key), false)
    }

    fn __contains__(&self, py: Python<'_>, key: args::Key) -> PyResult<bool> {
        let key: &str = &key;
        Ok(self.table(py)?.contains_key(key))
    }

    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        Ok(self.table(py)?.len())
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        PyList::new(py, self.table(py)?.keys())?
            .try_iter()
            .map(Bound::into_any)
    }

    /// The keys present in this table.
    fn keys(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        Ok(self.table(py)?.keys().cloned().collect())
    }

    /// `(key, value)` pairs of this table (values as plain Python values, tables as dicts).
    fn items<'py>(&self, py: Python<'py>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
        let sc = self.bound(py).borrow();
        self.table(py)?
            .iter()
            .map(|(k, v)| {
                let value = sc.with_seed(&join(&self.prefix, k), convert::to_py(py, v)?)?;
                Ok((k.clone(), value))
            })
            .collect()
    }

    /// The value of a key of this table, or `default`.
    #[pyo3(signature = (key, default = None))]
    fn get<'py>(
        &self,
        py: Python<'py>,
        key: args::Key,
        default: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let key = args::Key::from(join(&self.prefix, &key));
        PyScenario::get(self.bound(py), key, default)
    }

    /// This table as a dict (a copy).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = convert::table_to_py(py, &self.table(py)?)?;
        let sc = self.bound(py).borrow();
        Ok(sc
            .with_seed(&self.prefix, d.into_any())?
            .cast_into::<PyDict>()?)
    }

    fn __eq__(&self, py: Python<'_>, other: &Bound<'_, PyAny>) -> PyResult<bool> {
        let mine = self.to_dict(py)?;
        if let Ok(o) = other.cast::<Section>() {
            return mine.eq(o.get().to_dict(py)?);
        }
        if other.is_instance_of::<PyDict>() {
            return mine.eq(other);
        }
        Ok(false)
    }

    fn __dir__(&self, py: Python<'_>) -> Vec<String> {
        let mut names = self.bound(py).borrow().schema_keys(&self.prefix);
        for extra in ["get", "items", "keys", "to_dict"] {
            names.push(extra.to_string());
        }
        names
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "<pvfc.Section {}: {}>",
            self.prefix,
            self.to_dict(py)?.repr()?
        ))
    }
}

/// Rebuilds a pickled scenario.
#[pyfunction]
pub fn _scenario_from_toml(py: Python<'_>, text: &str, label: &str) -> PyResult<PyScenario> {
    PyScenario::from_text(py, text, label, true)
}

/// One of the shipped scenario files, compiled into the package.
#[pyfunction]
pub fn builtin_scenario(py: Python<'_>, name: &Bound<'_, PyAny>) -> PyResult<PyScenario> {
    let name = str_argument(
        name,
        "name",
        "a built-in scenario's name (pvfc.BUILTIN_SCENARIOS)",
    )?;
    let name = pvfc_sim::text::escape(&name);
    let (_, text) = BUILTIN.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        key_error(format!(
            "no built-in scenario `{name}`; there are {}",
            BUILTIN.map(|(n, _)| n).join(", ")
        ))
    })?;
    PyScenario::from_text(py, text, &format!("scenarios/{name}.toml"), false)
}
