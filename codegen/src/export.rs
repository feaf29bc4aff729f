//! The `pvfc-tape` JSON schema (version 2, documented in `derivations/SCHEMA.md`) as Rust
//! types, with the structural checks that serde alone cannot express.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{CodegenError, Result};
use crate::tape::Tape;

/// The schema name every export must carry.
pub const SCHEMA: &str = "pvfc-tape";
/// The only schema version this generator reads.
pub const SCHEMA_VERSION: u32 = 3;

/// A JSON number, or one of the strings "inf", "-inf", "nan" (JSON has no non-finite numbers).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Number(pub f64);

impl<'de> Deserialize<'de> for Number {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Num(f64),
            Text(String),
        }
        match Raw::deserialize(d)? {
            Raw::Num(v) => Ok(Number(v)),
            Raw::Text(t) => match t.as_str() {
                "inf" => Ok(Number(f64::INFINITY)),
                "-inf" => Ok(Number(f64::NEG_INFINITY)),
                "nan" => Ok(Number(f64::NAN)),
                other => Err(serde::de::Error::custom(format!(
                    "bad number {other:?}: expected a JSON number or one of \"inf\", \"-inf\", \"nan\""
                ))),
            },
        }
    }
}

/// One dense argument (input or output) of a function.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arg {
    /// Argument name; becomes the Rust parameter name.
    pub name: String,
    /// Rows of the dense matrix.
    pub rows: usize,
    /// Columns of the dense matrix (column-major storage).
    pub cols: usize,
    /// One-line description for the doc comment.
    pub doc: String,
}

impl Arg {
    /// Number of scalars, the length of the Rust array.
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }

    /// True for a 0x0 argument (never produced by the derivations; rejected by validation).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// One named block of a model's state, input or parameter vector, in vector order.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Component {
    /// Block name; a field of the parameter struct, the stem of the component names.
    pub name: String,
    /// Number of scalars in the block.
    pub size: usize,
    /// `"real"` (any finite value); `"unit_quaternion"` for a state block encoding a
    /// rotation (size 4, scalar first): the model's state check rejects it when (nearly)
    /// zero, huge or not finite; `"nonnegative"` or `"positive"` for a parameter block
    /// whose values must have that sign (the model's `PARAMETER_DOMAINS`).
    pub kind: String,
    /// One-line description for the doc comment.
    pub doc: String,
    /// Parameters only: the value used when a configuration omits the block (`null`: the
    /// block is required).
    pub default: Option<Number>,
}

impl Component {
    /// Names of the scalars: the block name, with `[k]` for blocks of more than one.
    pub fn scalar_names(&self) -> Vec<String> {
        if self.size == 1 {
            vec![self.name.clone()]
        } else {
            (0..self.size)
                .map(|k| format!("{}[{k}]", self.name))
                .collect()
        }
    }
}

/// Block kinds the generator knows.
pub const COMPONENT_KINDS: [&str; 4] = ["real", "unit_quaternion", "nonnegative", "positive"];

/// The kinds that give a parameter block's domain, with the `pvfc_kernels::Domain`
/// variant each becomes.
pub const PARAMETER_KINDS: [(&str, &str); 3] = [
    ("real", "Real"),
    ("nonnegative", "NonNegative"),
    ("positive", "Positive"),
];

/// Whether `v` lies in the domain of parameter kind `kind` (as `Domain::admits`). Restated
/// here rather than called: the generator must build when the generated crate does not (a
/// broken regeneration is mended by running it again), so it does not depend on its output.
fn admits(kind: &str, v: f64) -> bool {
    v.is_finite()
        && match kind {
            "nonnegative" => v >= 0.0,
            "positive" => v > 0.0,
            _ => true,
        }
}

/// One instruction as CasADi's instruction API reports it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawInstruction {
    /// Operation name without the `OP_` prefix.
    pub op: String,
    /// `instruction_input`: work slots read (for INPUT: argument index and element).
    #[serde(rename = "in")]
    pub inputs: Vec<usize>,
    /// `instruction_output`: work slot written (for OUTPUT: argument index and element).
    #[serde(rename = "out")]
    pub outputs: Vec<usize>,
    /// `instruction_constant`, present for CONST only.
    pub value: Option<Number>,
}

/// Reference evaluation by CasADi at one input point.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fixture {
    /// One dense column-major vector per input.
    pub inputs: Vec<Vec<Number>>,
    /// One dense column-major vector per output.
    pub outputs: Vec<Vec<Number>>,
}

/// One exported CasADi function.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Function {
    /// Function name; becomes the Rust function name.
    pub name: String,
    /// Description for the doc comment.
    pub doc: String,
    /// Inputs in call order.
    pub inputs: Vec<Arg>,
    /// Outputs in call order.
    pub outputs: Vec<Arg>,
    /// CasADi's work vector size (`sz_w`); slots are indices below it.
    pub work_size: usize,
    /// The instruction tape.
    pub instructions: Vec<RawInstruction>,
    /// Reference values from CasADi.
    pub fixtures: Vec<Fixture>,
}

/// One model file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Export {
    /// Must be [`SCHEMA`].
    pub schema: String,
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// CasADi version that produced the tape.
    pub casadi_version: String,
    /// Model name; becomes the Rust module name.
    pub model: String,
    /// The derivation the model was exported from, relative to the workspace root
    /// (`derivations/pvfc/lq.py`): what the generator's errors name.
    pub derivation: String,
    /// "ocp" (implements `OcpModel`) or "camera" (free functions only).
    pub kind: String,
    /// Description for the module doc comment.
    pub doc: String,
    /// Export options (none of the current models has any).
    pub options: BTreeMap<String, i64>,
    /// Dimension constants emitted as `pub const`.
    pub constants: BTreeMap<String, usize>,
    /// Layout of the state `x` ("ocp" models).
    #[serde(default)]
    pub states: Vec<Component>,
    /// Layout of the input `u` ("ocp" models).
    #[serde(default)]
    pub inputs: Vec<Component>,
    /// Layout of the parameters `p` ("ocp" models).
    #[serde(default)]
    pub parameters: Vec<Component>,
    /// The functions.
    pub functions: Vec<Function>,
    /// Where the export came from, as the generator's errors name it (set by
    /// [`Export::parse`] and [`Export::parse_fresh`]).
    #[serde(skip)]
    location: String,
}

/// The model kinds the generator knows.
pub const KINDS: [&str; 2] = ["ocp", "camera"];

/// The constants every model module gets from the generator itself, which an export's
/// `constants` may not name.
pub const RESERVED_CONSTANTS: [&str; 6] = [
    "STATE_NAMES",
    "INPUT_NAMES",
    "PARAMETER_NAMES",
    "PARAMETER_DOMAINS",
    "PARAMETER_DEFAULTS",
    "KERNELS",
];

impl Export {
    /// Parses and validates an export read from the file `source`; errors name the file,
    /// and the model and derivation it holds.
    pub fn parse(text: &str, source: &str) -> Result<Export> {
        Export::parse_as(text, source, false)
    }

    /// Parses and validates an export that `derivations/export.py` has just written to a
    /// scratch directory, `label` being the file it would become: errors name the model and
    /// its derivation file, which the user edited, and not the export, which is not written.
    pub fn parse_fresh(text: &str, label: &str) -> Result<Export> {
        Export::parse_as(text, label, true)
    }

    fn parse_as(text: &str, file: &str, fresh: bool) -> Result<Export> {
        // The model and the derivation are read first on their own, so that an export that
        // does not parse as the schema is named by them too.
        let value: Option<serde_json::Value> = serde_json::from_str(text).ok();
        let field = |key: &str| {
            value
                .as_ref()
                .and_then(|v| v.get(key))
                .and_then(|v| v.as_str())
                .map(str::to_string)
        };
        let location = location(file, field("model"), field("derivation"), fresh);
        let mut export: Export = serde_json::from_str(text).map_err(|e| CodegenError::Parse {
            source: location.clone(),
            message: e.to_string(),
        })?;
        export.location = location;
        export.validate(&export.location)?;
        Ok(export)
    }

    /// How the generator's errors name this export: `derivations/pvfc/lq.py: model lq` for
    /// a fresh export, `generated/export/lq.json (model lq, from derivations/pvfc/lq.py)`
    /// for a file.
    pub fn location(&self) -> &str {
        &self.location
    }

    /// Reads, parses and validates an export file.
    pub fn load(path: &Path) -> Result<Export> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| CodegenError::io(format!("reading {}", path.display()), e))?;
        Export::parse(&text, &path.display().to_string())
    }

    /// Looks a function up by name.
    pub fn function(&self, name: &str) -> Option<&Function> {
        self.functions.iter().find(|f| f.name == name)
    }

    fn validate(&self, source: &str) -> Result<()> {
        let bad = |function: Option<&str>, message: String| {
            CodegenError::invalid(source, function, None, message)
        };
        if self.schema != SCHEMA {
            return Err(bad(
                None,
                format!("field `schema` is {:?}, expected {SCHEMA:?}", self.schema),
            ));
        }
        if self.schema_version != SCHEMA_VERSION {
            return Err(bad(
                None,
                format!(
                    "field `schema_version` is {}, this generator reads {SCHEMA_VERSION}",
                    self.schema_version
                ),
            ));
        }
        check_identifier(&self.model).map_err(|m| bad(None, format!("field `model`: {m}")))?;
        if !KINDS.contains(&self.kind.as_str()) {
            return Err(bad(
                None,
                format!("field `kind` is {:?}, expected one of {KINDS:?}", self.kind),
            ));
        }
        for name in self.constants.keys() {
            if !name.starts_with(|c: char| c.is_ascii_uppercase())
                || !name
                    .chars()
                    .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
            {
                return Err(bad(
                    None,
                    format!(
                        "constant {name:?}: the name is not SCREAMING_SNAKE_CASE (A-Z, 0-9, _; starting with a letter)"
                    ),
                ));
            }
            if RESERVED_CONSTANTS.contains(&name.as_str()) {
                return Err(bad(
                    None,
                    format!(
                        "constant {name:?}: the generator emits a constant of that name itself"
                    ),
                ));
            }
        }
        for (field, blocks) in [
            ("states", &self.states),
            ("inputs", &self.inputs),
            ("parameters", &self.parameters),
        ] {
            check_components(field, blocks).map_err(|m| bad(None, m))?;
        }
        if self.functions.is_empty() {
            return Err(bad(
                None,
                "field `functions` is empty: no kernels".to_string(),
            ));
        }
        let mut seen = std::collections::BTreeSet::new();
        for function in &self.functions {
            let fname = Some(function.name.as_str());
            if !seen.insert(function.name.as_str()) {
                return Err(bad(
                    fname,
                    "a second kernel of that name (each kernel needs its own name)".to_string(),
                ));
            }
            check_identifier(&function.name)
                .map_err(|m| bad(fname, format!("field `name`: {m}")))?;
            let mut names = std::collections::BTreeSet::new();
            for arg in function.inputs.iter().chain(&function.outputs) {
                check_identifier(&arg.name)
                    .map_err(|m| bad(fname, format!("argument name: {m}")))?;
                if is_temporary_name(&arg.name) {
                    return Err(bad(
                        fname,
                        format!(
                            "argument name `{}` collides with the generator's temporaries t<N>",
                            arg.name
                        ),
                    ));
                }
                if !names.insert(arg.name.as_str()) {
                    return Err(bad(
                        fname,
                        format!("argument name `{}` used twice", arg.name),
                    ));
                }
                if arg.is_empty() {
                    return Err(bad(
                        fname,
                        format!(
                            "argument `{}` has shape {}x{}: empty arguments are not supported",
                            arg.name, arg.rows, arg.cols
                        ),
                    ));
                }
            }
            if function.outputs.is_empty() {
                return Err(bad(
                    fname,
                    "no outputs, a kernel needs at least one".to_string(),
                ));
            }
            for (k, fixture) in function.fixtures.iter().enumerate() {
                check_shapes(&function.inputs, &fixture.inputs)
                    .and_then(|_| check_shapes(&function.outputs, &fixture.outputs))
                    .map_err(|m| bad(fname, format!("fixture {k}: {m}")))?;
            }
            Tape::from_function(function, source)?;
        }
        Ok(())
    }
}

/// The generator's name for an export in its errors (see [`Export::location`]).
fn location(file: &str, model: Option<String>, derivation: Option<String>, fresh: bool) -> String {
    match (model, derivation, fresh) {
        (Some(model), Some(derivation), true) => format!("{derivation}: model {model}"),
        (Some(model), None, true) => {
            format!("model {model} (as derivations/export.py exported it)")
        }
        (None, _, true) => format!("{file} (as derivations/export.py exported it, not written)"),
        (Some(model), Some(derivation), false) => {
            format!("{file} (model {model}, from {derivation})")
        }
        (Some(model), None, false) => format!("{file} (model {model})"),
        (None, _, false) => file.to_string(),
    }
}

/// Names, sizes, kinds and defaults of one layout.
fn check_components(field: &str, blocks: &[Component]) -> std::result::Result<(), String> {
    let mut names = std::collections::BTreeSet::new();
    for c in blocks {
        check_identifier(&c.name).map_err(|m| format!("`{field}`: {m}"))?;
        if !names.insert(c.name.as_str()) {
            return Err(format!("`{field}`: block `{}` named twice", c.name));
        }
        if c.size == 0 {
            return Err(format!("`{field}`: block `{}` has size 0", c.name));
        }
        if !COMPONENT_KINDS.contains(&c.kind.as_str()) {
            return Err(format!(
                "`{field}`: block `{}` has kind {:?}, expected one of {COMPONENT_KINDS:?}",
                c.name, c.kind
            ));
        }
        if c.kind == "unit_quaternion" && (field != "states" || c.size != 4) {
            return Err(format!(
                "`{field}`: block `{}` is a unit quaternion, which must be a state block of size 4",
                c.name
            ));
        }
        if matches!(c.kind.as_str(), "nonnegative" | "positive") && field != "parameters" {
            return Err(format!(
                "`{field}`: block `{}` has kind {:?}, which only parameter blocks may have",
                c.name, c.kind
            ));
        }
        match c.default {
            Some(_) if field != "parameters" => {
                return Err(format!(
                    "`{field}`: block `{}` has a default, which only parameters may have",
                    c.name
                ));
            }
            Some(Number(v)) if !admits(&c.kind, v) => {
                return Err(format!(
                    "`{field}`: block `{}` has the default {v}, outside its kind {:?}",
                    c.name, c.kind
                ));
            }
            _ => {}
        }
    }
    Ok(())
}

fn check_shapes(args: &[Arg], values: &[Vec<Number>]) -> std::result::Result<(), String> {
    if args.len() != values.len() {
        return Err(format!(
            "{} vectors for {} arguments",
            values.len(),
            args.len()
        ));
    }
    for (arg, v) in args.iter().zip(values) {
        if v.len() != arg.len() {
            return Err(format!(
                "argument `{}` has {} values, its shape {}x{} needs {}",
                arg.name,
                v.len(),
                arg.rows,
                arg.cols,
                arg.len()
            ));
        }
    }
    Ok(())
}

/// Names of the form `t123` are reserved for the generator's SSA temporaries.
fn is_temporary_name(name: &str) -> bool {
    name.len() > 1 && name.starts_with('t') && name[1..].chars().all(|c| c.is_ascii_digit())
}

/// Rust keywords that cannot be used as plain identifiers.
const KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "gen", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut",
    "pub", "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "try", "typeof", "unsized", "virtual", "yield",
];

fn check_identifier(name: &str) -> std::result::Result<(), String> {
    let mut chars = name.chars();
    let first_ok = chars.next().is_some_and(|c| c.is_ascii_lowercase());
    if !first_ok
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return Err(format!(
            "{name:?} is not a snake_case identifier (a-z, 0-9, _; starting with a letter)"
        ));
    }
    if KEYWORDS.contains(&name) {
        return Err(format!("{name:?} is a Rust keyword"));
    }
    Ok(())
}

/// The schema name of the reference fixture files (`generated/export/reference/`).
pub const REFERENCE_SCHEMA: &str = "pvfc-reference";
/// The only reference schema version read here.
pub const REFERENCE_SCHEMA_VERSION: u32 = 1;

/// CasADi's evaluation of one function that no code is generated from: the stacked camera
/// and navigation functions for one point count, against which the library's combination
/// of the per-point kernels is checked (`derivations/SCHEMA.md`, schema `pvfc-reference`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// Must be [`REFERENCE_SCHEMA`].
    pub schema: String,
    /// Must be [`REFERENCE_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// CasADi version that produced the fixtures.
    pub casadi_version: String,
    /// Function name (`camera_n<points>`).
    pub name: String,
    /// What it is.
    pub doc: String,
    /// The number of feature points it stacks.
    pub points: usize,
    /// Inputs in call order.
    pub inputs: Vec<Arg>,
    /// Outputs in call order.
    pub outputs: Vec<Arg>,
    /// CasADi's evaluations.
    pub fixtures: Vec<Fixture>,
}

impl Reference {
    /// Reads and checks a reference file: schema, version, and every fixture's vectors of
    /// the arguments' lengths.
    pub fn load(path: &Path) -> Result<Reference> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| CodegenError::io(format!("reading {source}"), e))?;
        let reference: Reference =
            serde_json::from_str(&text).map_err(|e| CodegenError::Parse {
                source: source.clone(),
                message: e.to_string(),
            })?;
        let bad = |message: String| CodegenError::invalid(&source, None, None, message);
        if reference.schema != REFERENCE_SCHEMA
            || reference.schema_version != REFERENCE_SCHEMA_VERSION
        {
            return Err(bad(format!(
                "schema {:?} version {}, expected {REFERENCE_SCHEMA:?} version {REFERENCE_SCHEMA_VERSION}",
                reference.schema, reference.schema_version
            )));
        }
        for (k, fixture) in reference.fixtures.iter().enumerate() {
            check_shapes(&reference.inputs, &fixture.inputs)
                .and_then(|_| check_shapes(&reference.outputs, &fixture.outputs))
                .map_err(|m| bad(format!("fixture {k}: {m}")))?;
        }
        Ok(reference)
    }

    /// Input `name` of fixture `k` (panics on an unknown name: a test's typo).
    pub fn input(&self, k: usize, name: &str) -> Vec<f64> {
        self.value(&self.inputs, |f| &f.inputs, "input", k, name)
    }

    /// Output `name` of fixture `k` (panics on an unknown name).
    pub fn output(&self, k: usize, name: &str) -> Vec<f64> {
        self.value(&self.outputs, |f| &f.outputs, "output", k, name)
    }

    /// Argument `name` of `args` in fixture `k`, whose vectors `values` picks.
    fn value(
        &self,
        args: &[Arg],
        values: impl Fn(&Fixture) -> &Vec<Vec<Number>>,
        what: &str,
        k: usize,
        name: &str,
    ) -> Vec<f64> {
        let i = args
            .iter()
            .position(|a| a.name == name)
            .unwrap_or_else(|| panic!("{}: no {what} `{name}`", self.name));
        values(&self.fixtures[k])[i].iter().map(|n| n.0).collect()
    }
}
