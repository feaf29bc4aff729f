//! The instruction tape in typed form. Parsing checks everything the emitter relies on:
//! known operations with the right arity, slots inside the work vector and written before
//! they are read, argument indices and elements in range, every output element written once.

use crate::error::{CodegenError, Result};
use crate::export::Function;

/// Operations with one operand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Unary {
    Neg,
    Sq,
    Twice,
    Inv,
    Sqrt,
    Exp,
    Log,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Asinh,
    Acosh,
    Atanh,
    Fabs,
    Floor,
    Ceil,
    Sign,
    Not,
    Erf,
    Log1p,
    Expm1,
}

/// Operations with two operands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Binary {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
    ConstPow,
    Lt,
    Le,
    Eq,
    Ne,
    And,
    Or,
    Fmin,
    Fmax,
    Fmod,
    Atan2,
    Copysign,
    Hypot,
    IfElseZero,
    Remainder,
}

impl Unary {
    fn from_name(name: &str) -> Option<Unary> {
        use Unary::*;
        Some(match name {
            "NEG" => Neg,
            "SQ" => Sq,
            "TWICE" => Twice,
            "INV" => Inv,
            "SQRT" => Sqrt,
            "EXP" => Exp,
            "LOG" => Log,
            "SIN" => Sin,
            "COS" => Cos,
            "TAN" => Tan,
            "ASIN" => Asin,
            "ACOS" => Acos,
            "ATAN" => Atan,
            "SINH" => Sinh,
            "COSH" => Cosh,
            "TANH" => Tanh,
            "ASINH" => Asinh,
            "ACOSH" => Acosh,
            "ATANH" => Atanh,
            "FABS" => Fabs,
            "FLOOR" => Floor,
            "CEIL" => Ceil,
            "SIGN" => Sign,
            "NOT" => Not,
            "ERF" => Erf,
            "LOG1P" => Log1p,
            "EXPM1" => Expm1,
            _ => return None,
        })
    }
}

impl Binary {
    fn from_name(name: &str) -> Option<Binary> {
        use Binary::*;
        Some(match name {
            "ADD" => Add,
            "SUB" => Sub,
            "MUL" => Mul,
            "DIV" => Div,
            "POW" => Pow,
            "CONSTPOW" => ConstPow,
            "LT" => Lt,
            "LE" => Le,
            "EQ" => Eq,
            "NE" => Ne,
            "AND" => And,
            "OR" => Or,
            "FMIN" => Fmin,
            "FMAX" => Fmax,
            "FMOD" => Fmod,
            "ATAN2" => Atan2,
            "COPYSIGN" => Copysign,
            "HYPOT" => Hypot,
            "IF_ELSE_ZERO" => IfElseZero,
            "REMAINDER" => Remainder,
            _ => return None,
        })
    }
}

/// One instruction; `slot` is the work-vector index it writes. Fields are named as in the
/// variant docs.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(missing_docs)]
pub enum Instr {
    /// `w[slot] = input[arg][element]`
    Input {
        slot: usize,
        arg: usize,
        element: usize,
    },
    /// `output[arg][element] = w[slot]`
    Output {
        slot: usize,
        arg: usize,
        element: usize,
    },
    /// `w[slot] = value`
    Const { slot: usize, value: f64 },
    /// `w[slot] = w[src]`
    Assign { slot: usize, src: usize },
    /// `w[slot] = op(w[a])`
    Unary { slot: usize, op: Unary, a: usize },
    /// `w[slot] = op(w[a], w[b])`
    Binary {
        slot: usize,
        op: Binary,
        a: usize,
        b: usize,
    },
}

/// A validated tape.
#[derive(Debug, Clone)]
pub struct Tape {
    /// Instructions in execution order.
    pub instrs: Vec<Instr>,
    /// `live[k]` is false for instructions whose result never reaches an output.
    pub live: Vec<bool>,
}

impl Tape {
    /// Types and validates the tape of `function`; `source` names the export in errors
    /// ([`crate::Export::location`]).
    pub fn from_function(function: &Function, source: &str) -> Result<Tape> {
        let fname = function.name.as_str();
        let mut written = vec![false; function.work_size];
        let mut output_written: Vec<Vec<bool>> = function
            .outputs
            .iter()
            .map(|a| vec![false; a.len()])
            .collect();
        let mut instrs = Vec::with_capacity(function.instructions.len());
        for (k, raw) in function.instructions.iter().enumerate() {
            let err =
                |message: String| CodegenError::invalid(source, Some(fname), Some(k), message);
            let arity = |n_in: usize, n_out: usize| -> Result<()> {
                if raw.inputs.len() != n_in || raw.outputs.len() != n_out {
                    return Err(err(format!(
                        "operation `{}` needs {n_in} input and {n_out} output indices, found {:?} and {:?}",
                        raw.op, raw.inputs, raw.outputs
                    )));
                }
                Ok(())
            };
            if raw.op != "CONST" && raw.value.is_some() {
                return Err(err(format!(
                    "operation `{}` carries a `value`; only CONST may",
                    raw.op
                )));
            }
            let read = |slot: usize| -> Result<usize> {
                if slot >= written.len() {
                    return Err(err(format!(
                        "reads work slot {slot}, outside work_size {}",
                        function.work_size
                    )));
                }
                if !written[slot] {
                    return Err(err(format!(
                        "reads work slot {slot} before any instruction wrote it"
                    )));
                }
                Ok(slot)
            };
            let instr = match raw.op.as_str() {
                "INPUT" => {
                    arity(2, 1)?;
                    let (arg, element) = (raw.inputs[0], raw.inputs[1]);
                    let a = function.inputs.get(arg).ok_or_else(|| {
                        err(format!(
                            "input index {arg} out of range ({} inputs)",
                            function.inputs.len()
                        ))
                    })?;
                    if element >= a.len() {
                        return Err(err(format!(
                            "element {element} of input `{}` out of range (length {})",
                            a.name,
                            a.len()
                        )));
                    }
                    Instr::Input {
                        slot: raw.outputs[0],
                        arg,
                        element,
                    }
                }
                "OUTPUT" => {
                    arity(1, 2)?;
                    let (arg, element) = (raw.outputs[0], raw.outputs[1]);
                    let a = function.outputs.get(arg).ok_or_else(|| {
                        err(format!(
                            "output index {arg} out of range ({} outputs)",
                            function.outputs.len()
                        ))
                    })?;
                    if element >= a.len() {
                        return Err(err(format!(
                            "element {element} of output `{}` out of range (length {})",
                            a.name,
                            a.len()
                        )));
                    }
                    if std::mem::replace(&mut output_written[arg][element], true) {
                        return Err(err(format!(
                            "element {element} of output `{}` written twice",
                            a.name
                        )));
                    }
                    Instr::Output {
                        slot: read(raw.inputs[0])?,
                        arg,
                        element,
                    }
                }
                "CONST" => {
                    arity(0, 1)?;
                    let value = raw
                        .value
                        .ok_or_else(|| err("CONST without a `value`".to_string()))?
                        .0;
                    Instr::Const {
                        slot: raw.outputs[0],
                        value,
                    }
                }
                "ASSIGN" => {
                    arity(1, 1)?;
                    Instr::Assign {
                        slot: raw.outputs[0],
                        src: read(raw.inputs[0])?,
                    }
                }
                name => {
                    if let Some(op) = Unary::from_name(name) {
                        arity(1, 1)?;
                        Instr::Unary {
                            slot: raw.outputs[0],
                            op,
                            a: read(raw.inputs[0])?,
                        }
                    } else if let Some(op) = Binary::from_name(name) {
                        arity(2, 1)?;
                        Instr::Binary {
                            slot: raw.outputs[0],
                            op,
                            a: read(raw.inputs[0])?,
                            b: read(raw.inputs[1])?,
                        }
                    } else {
                        return Err(err(format!(
                            "operation `{name}` is not one the generator emits (derivations/SCHEMA.md lists those it does)"
                        )));
                    }
                }
            };
            if let Some(slot) = instr.written_slot() {
                if slot >= written.len() {
                    return Err(err(format!(
                        "writes work slot {slot}, outside work_size {}",
                        function.work_size
                    )));
                }
                written[slot] = true;
            }
            instrs.push(instr);
        }
        for (arg, done) in function.outputs.iter().zip(&output_written) {
            if let Some(element) = done.iter().position(|w| !w) {
                return Err(CodegenError::invalid(
                    source,
                    Some(fname),
                    None,
                    format!(
                        "element {element} of output `{}` is never written (outputs must be dense)",
                        arg.name
                    ),
                ));
            }
        }
        let live = liveness(&instrs);
        Ok(Tape { instrs, live })
    }
}

impl Tape {
    /// Floating-point operations per evaluation: live unary and binary instructions.
    pub fn flops(&self) -> usize {
        self.instrs
            .iter()
            .zip(&self.live)
            .filter(|(i, live)| **live && matches!(i, Instr::Unary { .. } | Instr::Binary { .. }))
            .count()
    }
}

impl Instr {
    /// The work slot this instruction writes, if any.
    pub fn written_slot(&self) -> Option<usize> {
        match *self {
            Instr::Output { .. } => None,
            Instr::Input { slot, .. }
            | Instr::Const { slot, .. }
            | Instr::Assign { slot, .. }
            | Instr::Unary { slot, .. }
            | Instr::Binary { slot, .. } => Some(slot),
        }
    }

    pub(crate) fn read_slots(&self) -> [Option<usize>; 2] {
        match *self {
            Instr::Output { slot, .. } => [Some(slot), None],
            Instr::Assign { src, .. } => [Some(src), None],
            Instr::Unary { a, .. } => [Some(a), None],
            Instr::Binary { a, b, .. } => [Some(a), Some(b)],
            Instr::Input { .. } | Instr::Const { .. } => [None, None],
        }
    }
}

/// Backward pass: an instruction is live if a later live instruction reads its slot
/// before the slot is overwritten. Outputs are always live.
fn liveness(instrs: &[Instr]) -> Vec<bool> {
    let slots = instrs
        .iter()
        .flat_map(|i| {
            i.written_slot()
                .into_iter()
                .chain(i.read_slots().into_iter().flatten())
        })
        .max()
        .map_or(0, |m| m + 1);
    let mut needed = vec![false; slots];
    let mut live = vec![false; instrs.len()];
    for (k, instr) in instrs.iter().enumerate().rev() {
        let is_live = match instr.written_slot() {
            None => true,
            Some(slot) => std::mem::replace(&mut needed[slot], false),
        };
        if is_live {
            live[k] = true;
            for slot in instr.read_slots().into_iter().flatten() {
                needed[slot] = true;
            }
        }
    }
    live
}
