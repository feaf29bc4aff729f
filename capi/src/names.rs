//! The models' and their parameters' names as C strings, made once: C reads them through
//! static pointers, and the library's names are Rust strings without a terminating NUL.

use std::ffi::CString;
use std::sync::LazyLock;

use pvfc::loop_model::LoopModel;

/// One model's names.
pub(crate) struct Names {
    /// The model's name.
    pub(crate) model: CString,
    /// Its parameters' names, in order.
    pub(crate) parameters: Vec<CString>,
}

/// Generated names are identifiers and `name[k]`: none holds a NUL (tested), so the
/// conversion keeps each whole.
fn c_string(s: &str) -> CString {
    CString::new(s).unwrap_or_default()
}

static NAMES: LazyLock<Vec<Names>> = LazyLock::new(|| {
    LoopModel::all()
        .iter()
        .map(|m| Names {
            model: c_string(m.name),
            parameters: m.parameter_names.iter().map(|n| c_string(n)).collect(),
        })
        .collect()
});

/// Every model's names, in the order of [`LoopModel::all`].
pub(crate) fn models() -> &'static [Names] {
    &NAMES
}

/// The names of the model called `name`, `None` for a name of no model.
pub(crate) fn of(name: &str) -> Option<&'static Names> {
    let i = LoopModel::all().iter().position(|m| m.name == name)?;
    NAMES.get(i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_converts_whole() {
        for (m, n) in LoopModel::all().iter().zip(models()) {
            assert_eq!(n.model.to_str().unwrap(), m.name);
            let params: Vec<&str> = n.parameters.iter().map(|p| p.to_str().unwrap()).collect();
            assert_eq!(params, m.parameter_names);
            assert!(std::ptr::eq(of(m.name).unwrap(), n));
        }
    }
}
