//! Arguments from Python, checked before they reach the library: numbers, counts and real
//! arrays, each refused with one line that names the argument, what it needs and what was
//! given.
//!
//! PyO3's own extraction of an `f64`, a `usize` or a NumPy array raises messages such as
//! `must be real number, not str` or `dimensionality mismatch:\n from=2, to=1`, with no
//! argument name; and NumPy's coercion accepts numeric strings, booleans and complex
//! numbers (dropping the imaginary part) as reals. These helpers take the argument as a
//! plain object instead and accept only real numbers.

use numpy::{
    PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};

use crate::errors::{type_error, value_error};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyFloat, PyInt, PyString};

/// A number as the bindings print it: as the library's messages do
/// ([`pvfc::kernels::Num`]: plain between `1e-4` and `1e6`, the exponent form outside), so
/// that `1e300` is not printed as a 301-digit integer and a value reads the same in a
/// message of the bindings and in one of the library.
pub fn num(v: f64) -> String {
    pvfc::kernels::Num(v).to_string()
}

/// The value as the error message shows it: its `repr`, cut to keep the message short.
pub fn shown(obj: &Bound<'_, PyAny>) -> String {
    let text = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "?".to_string());
    let text = text.replace('\n', " ");
    if text.chars().count() > 60 {
        let cut: String = text.chars().take(57).collect();
        format!("{cut}...")
    } else {
        text
    }
}

/// A Python `str` as Rust text, `None` for an object of another type (the caller says what
/// it wanted instead). A `str` that UTF-8 cannot hold, one with a lone surrogate such as
/// `"\ud800"` (Python allows them, no scenario file or Rust string can hold them), is
/// refused naming `what`: PyO3's own conversion raises a bare `UnicodeEncodeError` naming no
/// key, and a `str` is no type error.
pub fn text(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Option<String>> {
    let Ok(s) = obj.cast::<PyString>() else {
        return Ok(None);
    };
    match s.to_str() {
        Ok(t) => Ok(Some(t.to_owned())),
        Err(_) => Err(value_error(format!(
            "{what}: {}: not valid Unicode text (it holds a lone surrogate)",
            shown(obj)
        ))),
    }
}

/// The key of a scenario's or a section's item (`sc["rhc.n"]`, `"n" in sc.rhc`): a `str`,
/// through [`text`]. PyO3's own `&str` says "'int' object is not an instance of 'str'" for
/// `sc[5]` and raises a bare `UnicodeEncodeError` for a lone surrogate, naming no key.
pub struct Key(String);

impl<'a, 'py> FromPyObject<'a, 'py> for Key {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        text(&obj, "key")?.map(Key).ok_or_else(|| {
            type_error(format!(
                "key: expected a dotted name (a str), got {} {}",
                type_name(&obj),
                shown(&obj)
            ))
        })
    }
}

impl From<String> for Key {
    fn from(key: String) -> Self {
        Key(key)
    }
}

impl core::ops::Deref for Key {
    type Target = str;

    fn deref(&self) -> &str {
        &self.0
    }
}

/// The name of an object's Python type, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".to_string())
}

/// Whether the object is a NumPy scalar of the given abstract type (`integer`, `floating`).
pub fn is_numpy_scalar(obj: &Bound<'_, PyAny>, abstract_type: &str) -> bool {
    let Ok(numpy) = obj.py().import("numpy") else {
        return false;
    };
    numpy
        .getattr(abstract_type)
        .and_then(|t| obj.is_instance(&t))
        .unwrap_or(false)
}

/// The number a 0-d NumPy array of one of `kinds` (dtype kind characters: `iu` integers,
/// `f` floats) holds, as a Python number; `None` for any other object. A scenario key and a
/// controller setting take such an array as the number it holds (`np.array(0.5)`, what
/// `np.asarray` and many reductions give), so the numbers taken as arguments do too.
fn zero_d_item<'py>(obj: &Bound<'py, PyAny>, kinds: &[u8]) -> Option<Bound<'py, PyAny>> {
    let a = obj.cast::<PyUntypedArray>().ok()?;
    if a.ndim() != 0 || !kinds.contains(&a.dtype().kind()) {
        return None;
    }
    a.call_method0("item").ok()
}

/// A real number: a Python `int` or `float`, a NumPy integer or float scalar, or a 0-d
/// NumPy array of an integer or float dtype. A `bool`, a string (even a numeric one) or a
/// complex number is refused, naming `name`.
pub fn real(obj: &Bound<'_, PyAny>, name: &str, unit: &str) -> PyResult<f64> {
    if let Some(item) = zero_d_item(obj, b"iuf") {
        return real(&item, name, unit);
    }
    let refused = || {
        type_error(format!(
            "{name} = {}: must be a real number{unit}, not {}",
            shown(obj),
            type_name(obj)
        ))
    };
    if obj.is_instance_of::<PyBool>() {
        return Err(refused());
    }
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(f.value());
    }
    if obj.is_instance_of::<PyInt>()
        || is_numpy_scalar(obj, "integer")
        || is_numpy_scalar(obj, "floating")
    {
        // An int too large for a float becomes inf, which the checks below refuse by name.
        return obj.extract::<f64>().or_else(|_| Ok(f64::INFINITY));
    }
    Err(refused())
}

/// A finite real number (see [`real`]); NaN and infinities are refused by name.
pub fn finite_real(obj: &Bound<'_, PyAny>, name: &str, unit: &str) -> PyResult<f64> {
    let v = real(obj, name, unit)?;
    if !v.is_finite() {
        return Err(value_error(format!("{name} = {}: must be finite", num(v))));
    }
    Ok(v)
}

/// An integer in `lo..=hi`: a Python `int`, a NumPy integer or a 0-d NumPy array of an
/// integer dtype (not a `bool`, a float or a string). `requirement` is what the message says
/// it must be, e.g. `at least 1`.
pub fn integer(
    obj: &Bound<'_, PyAny>,
    name: &str,
    lo: u64,
    hi: u64,
    requirement: &str,
) -> PyResult<u64> {
    if let Some(item) = zero_d_item(obj, b"iu") {
        return integer(&item, name, lo, hi, requirement);
    }
    if obj.is_instance_of::<PyBool>()
        || !(obj.is_instance_of::<PyInt>() || is_numpy_scalar(obj, "integer"))
    {
        return Err(type_error(format!(
            "{name} = {}: must be an integer {requirement}, not {}",
            shown(obj),
            type_name(obj)
        )));
    }
    match obj.extract::<u64>() {
        Ok(v) if (lo..=hi).contains(&v) => Ok(v),
        _ => Err(value_error(format!(
            "{name} = {}: must be {requirement}",
            shown(obj)
        ))),
    }
}

/// [`integer`] as a `usize`.
pub fn count(
    obj: &Bound<'_, PyAny>,
    name: &str,
    lo: usize,
    hi: usize,
    requirement: &str,
) -> PyResult<usize> {
    let v = integer(obj, name, lo as u64, hi as u64, requirement)?;
    // In range of `lo..=hi`, both usize.
    Ok(v as usize)
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [] => "() (a scalar)".to_string(),
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A real array of exactly `shape`, as `f64`: a NumPy array of an integer or float dtype,
/// or a (nested) sequence of Python numbers. Anything else is a one-line `TypeError`
/// (`None`, a string, an array of bools, complex numbers, strings or objects) or
/// `ValueError` (another shape) naming `name` and `expected`, the shape in words.
pub fn real_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    shape: &[usize],
    expected: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    let given = |what: String| type_error(format!("{name}: expected {expected}, got {what}"));
    if obj.is_none() || obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBool>() {
        return Err(given(format!("{} {}", type_name(obj), shown(obj))));
    }
    let array = match obj.cast::<PyUntypedArray>() {
        Ok(a) => a.clone(),
        Err(_) => {
            let numpy = py.import("numpy")?;
            let converted = numpy.call_method1("asarray", (obj,)).map_err(|e| {
                let why = e.value(py).to_string();
                let why = why.lines().next().unwrap_or_default().to_string();
                given(format!(
                    "a {} NumPy cannot read as an array ({why})",
                    type_name(obj)
                ))
            })?;
            converted
                .cast_into::<PyUntypedArray>()
                .map_err(|_| given(format!("a {}", type_name(obj))))?
        }
    };
    let dtype = array.dtype();
    // 'i' signed, 'u' unsigned integers, 'f' floats; not 'b' (bool), 'c' (complex), 'U'/'S'
    // (strings), 'O' (objects: None, Decimal, ...), 'M'/'m' (dates).
    if !matches!(dtype.kind(), b'i' | b'u' | b'f') {
        return Err(given(format!(
            "an array of dtype {} (only real numbers: int or float)",
            dtype
                .str()
                .map(|s| s.to_string())
                .unwrap_or_else(|_| "?".into())
        )));
    }
    if array.shape() != shape {
        return Err(value_error(format!(
            "{name}: expected {expected}, got shape {}",
            shape_text(array.shape())
        )));
    }
    match array.cast::<PyArrayDyn<f64>>() {
        Ok(a) => Ok(a.clone()),
        Err(_) => {
            let f64_type = py.import("numpy")?.getattr("float64")?;
            Ok(array
                .call_method1("astype", (f64_type,))?
                .cast_into::<PyArrayDyn<f64>>()?)
        }
    }
}

/// A real vector of `N` values (see [`real_array`]), copied out.
pub fn real_vector<const N: usize>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    expected: &str,
) -> PyResult<[f64; N]> {
    let a = real_array(obj, name, &[N], expected)?;
    let ro = a.try_readonly()?;
    let mut out = [0.0; N];
    out.iter_mut()
        .zip(ro.as_array().iter())
        .for_each(|(o, v)| *o = *v);
    Ok(out)
}

/// A real 4 x 4 matrix (see [`real_array`]), copied out row by row.
pub fn real_matrix4(obj: &Bound<'_, PyAny>, name: &str, expected: &str) -> PyResult<[[f64; 4]; 4]> {
    let a = real_array(obj, name, &[4, 4], expected)?;
    let ro = a.try_readonly()?;
    let mut out = [[0.0; 4]; 4];
    // `iter` walks the elements in logical (row-major) order, whatever the strides.
    out.iter_mut()
        .flatten()
        .zip(ro.as_array().iter())
        .for_each(|(o, v)| *o = *v);
    Ok(out)
}
