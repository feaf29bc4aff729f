//! Rust source for one model: SSA `let` bindings from a typed tape, one `#[inline]` function
//! per kernel over fixed-size arrays, the dynamic kernel table, and (for "ocp" models) the
//! `OcpModel` impl.

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

use crate::error::{CodegenError, Result};
use crate::export::{Component, Export, Function, Number, PARAMETER_KINDS};
use crate::literal::float_tokens;
use crate::tape::{Binary, Instr, Tape, Unary};

/// What a work slot currently holds. CasADi reuses slots; each write rebinds the slot to a
/// fresh name, so the emitted code never reassigns a variable.
#[derive(Clone)]
enum Value {
    /// A `let` temporary.
    Temp(Ident),
    /// An element of an input array, read in place.
    Input(Ident, usize),
    /// A non-negative (or non-finite) constant written inline.
    Literal(f64),
    /// A product not yet emitted: its only use is a sum, which takes it as a `mul_add`.
    Product(TokenStream, TokenStream),
}

impl Value {
    fn tokens(&self) -> TokenStream {
        match self {
            Value::Temp(id) => quote!(#id),
            Value::Input(arg, i) => {
                let i = proc_macro2::Literal::usize_unsuffixed(*i);
                quote!(#arg[#i])
            }
            Value::Literal(v) => float_tokens(*v),
            Value::Product(a, b) => quote!(#a * #b),
        }
    }
}

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

/// Text from an export as Markdown prose: brackets are escaped so that rustdoc does not
/// read `[v; w]` or `[acceleration]` as intra-doc links.
pub(crate) fn escape_doc(text: &str) -> String {
    text.replace('[', "\\[").replace(']', "\\]")
}

fn doc(text: &str) -> TokenStream {
    let text = format!(" {text}");
    quote!(#[doc = #text])
}

fn len_lit(n: usize) -> proc_macro2::Literal {
    proc_macro2::Literal::usize_unsuffixed(n)
}

fn unary_expr(op: Unary, a: TokenStream) -> TokenStream {
    let call = |f: &str| {
        let f = ident(f);
        quote!(crate::math::#f(#a))
    };
    match op {
        Unary::Neg => quote!(-#a),
        Unary::Sq => quote!(#a * #a),
        Unary::Twice => quote!(2.0 * #a),
        Unary::Inv => quote!(1.0 / #a),
        Unary::Sign => quote!(if #a > 0.0 { 1.0 } else if #a < 0.0 { -1.0 } else { #a }),
        Unary::Not => quote!(if #a == 0.0 { 1.0 } else { 0.0 }),
        Unary::Sqrt => call("sqrt"),
        Unary::Exp => call("exp"),
        Unary::Log => call("log"),
        Unary::Sin => call("sin"),
        Unary::Cos => call("cos"),
        Unary::Tan => call("tan"),
        Unary::Asin => call("asin"),
        Unary::Acos => call("acos"),
        Unary::Atan => call("atan"),
        Unary::Sinh => call("sinh"),
        Unary::Cosh => call("cosh"),
        Unary::Tanh => call("tanh"),
        Unary::Asinh => call("asinh"),
        Unary::Acosh => call("acosh"),
        Unary::Atanh => call("atanh"),
        Unary::Fabs => call("fabs"),
        Unary::Floor => call("floor"),
        Unary::Ceil => call("ceil"),
        Unary::Erf => call("erf"),
        Unary::Log1p => call("log1p"),
        Unary::Expm1 => call("expm1"),
    }
}

fn binary_expr(op: Binary, a: TokenStream, b: TokenStream) -> TokenStream {
    let call = |f: &str| {
        let f = ident(f);
        quote!(crate::math::#f(#a, #b))
    };
    let test = |cond: TokenStream| quote!(if #cond { 1.0 } else { 0.0 });
    match op {
        Binary::Add => quote!(#a + #b),
        Binary::Sub => quote!(#a - #b),
        Binary::Mul => quote!(#a * #b),
        Binary::Div => quote!(#a / #b),
        Binary::Pow | Binary::ConstPow => call("pow"),
        Binary::Lt => test(quote!(#a < #b)),
        Binary::Le => test(quote!(#a <= #b)),
        Binary::Eq => test(quote!(#a == #b)),
        Binary::Ne => test(quote!(#a != #b)),
        Binary::And => test(quote!(#a != 0.0 && #b != 0.0)),
        Binary::Or => test(quote!(#a != 0.0 || #b != 0.0)),
        Binary::Fmin => call("fmin"),
        Binary::Fmax => call("fmax"),
        Binary::Fmod => call("fmod"),
        Binary::Atan2 => call("atan2"),
        Binary::Copysign => call("copysign"),
        Binary::Hypot => call("hypot"),
        Binary::Remainder => call("remainder"),
        Binary::IfElseZero => quote!(if #a != 0.0 { #b } else { 0.0 }),
    }
}

/// How the tape's live values are used, each value indexed by the instruction that defines
/// it and followed through `ASSIGN` (which only renames a value).
struct ValueUses {
    /// For a division, the value it divides by (`usize::MAX` for every other instruction). A
    /// reciprocal (`INV`) counts as the division of 1 by its argument.
    divisor: Vec<usize>,
    /// How many live divisions (reciprocals included) divide by each value.
    divisions: Vec<usize>,
    /// Whether each value is a product read exactly once, by an addition or subtraction (so
    /// the two can become one `mul_add`).
    fusable: Vec<bool>,
}

fn value_uses(tape: &Tape, work_size: usize) -> ValueUses {
    let n = tape.instrs.len();
    let mut def = vec![usize::MAX; work_size];
    let mut divisor = vec![usize::MAX; n];
    let mut divisions = vec![0usize; n];
    let mut reads = vec![0usize; n];
    let mut read_by_sum = vec![false; n];
    for (k, (instr, live)) in tape.instrs.iter().zip(&tape.live).enumerate() {
        if !live {
            continue;
        }
        if let Instr::Assign { slot, src } = *instr {
            def[slot] = def[src];
            continue;
        }
        let is_sum = matches!(
            instr,
            Instr::Binary {
                op: Binary::Add | Binary::Sub,
                ..
            }
        );
        for slot in instr.read_slots().into_iter().flatten() {
            reads[def[slot]] += 1;
            read_by_sum[def[slot]] = is_sum;
        }
        if let Instr::Binary {
            op: Binary::Div, b, ..
        }
        | Instr::Unary {
            op: Unary::Inv,
            a: b,
            ..
        } = *instr
        {
            divisor[k] = def[b];
            divisions[def[b]] += 1;
        }
        if let Some(slot) = instr.written_slot() {
            def[slot] = k;
        }
    }
    let fusable = tape
        .instrs
        .iter()
        .enumerate()
        .map(|(k, instr)| {
            matches!(
                instr,
                Instr::Binary {
                    op: Binary::Mul,
                    ..
                }
            ) && reads[k] == 1
                && read_by_sum[k]
        })
        .collect();
    ValueUses {
        divisor,
        divisions,
        fusable,
    }
}

/// The statements of one kernel body, and which inputs it reads.
///
/// Products whose value is read only by one addition or subtraction are emitted as
/// `crate::math::mul_add` (see [`ValueUses::fusable`]): a single FMA instruction on targets
/// that have it, shortening the kernels' dependency chains and removing an operation; a
/// product and a sum, exactly the tape's arithmetic, elsewhere. Negations needed to fold a
/// subtraction in (`a b - c = mul_add(a, b, -c)`, `c - a b = mul_add(-a, b, c)`) are exact.
///
/// One further rewrite is applied to the tape: a value that two or more divisions divide by
/// (a reciprocal, `INV`, counting as the division of 1 by it) gets its reciprocal computed
/// once, and those divisions become multiplications by it (`a / d` -> `a * (1 / d)`; an
/// `INV` is that same reciprocal). A division takes several
/// times as long as a multiplication and cannot overlap with the next one on most cores;
/// CasADi's derivatives of a quotient divide by the same denominator repeatedly (`(a / d) /
/// d` in the gradient of `a / d`), and its derivative of `x^(1 / d)` divides by `d` next to
/// the exponent's `1 / d`. It
/// is the only place where the emitted arithmetic differs from the tape's on every target
/// (the multiply-adds differ only where they are fused): each rewritten quotient carries
/// one more rounding (relative change at most about 2^-52), within the
/// tolerance every fixture and cross-check applies.
fn body(function: &Function, tape: &Tape) -> (Vec<TokenStream>, Vec<bool>) {
    let input_names: Vec<Ident> = function.inputs.iter().map(|a| ident(&a.name)).collect();
    let output_names: Vec<Ident> = function.outputs.iter().map(|a| ident(&a.name)).collect();
    let mut slots: Vec<Option<Value>> = vec![None; function.work_size];
    let mut used_inputs = vec![false; function.inputs.len()];
    let mut statements = Vec::new();
    let mut temps = 0usize;
    let mut fresh = || {
        let id = format_ident!("t{}", temps);
        temps += 1;
        id
    };
    // `Tape::from_function` guarantees every read slot holds a value.
    let get = |slots: &[Option<Value>], s: usize| {
        slots[s]
            .clone()
            .expect("validated tape reads written slots")
            .tokens()
    };
    let uses = value_uses(tape, function.work_size);
    // The reciprocals emitted so far, by the instruction defining the divisor.
    let mut reciprocal: Vec<Option<Ident>> = vec![None; tape.instrs.len()];
    for (k, (instr, live)) in tape.instrs.iter().zip(&tape.live).enumerate() {
        if !live {
            continue;
        }
        match *instr {
            Instr::Binary {
                slot,
                op: Binary::Div,
                a: _,
                b,
            }
            | Instr::Unary {
                slot,
                op: Unary::Inv,
                a: b,
            } if uses.divisions[uses.divisor[k]] >= 2 => {
                let divisor = uses.divisor[k];
                let r = match &reciprocal[divisor] {
                    Some(r) => r.clone(),
                    None => {
                        let r = fresh();
                        let d = get(&slots, b);
                        statements.push(quote!(let #r = 1.0 / #d;));
                        reciprocal[divisor] = Some(r.clone());
                        r
                    }
                };
                let numerator = match *instr {
                    Instr::Binary { a, .. } => slots[a]
                        .clone()
                        .expect("validated tape reads written slots"),
                    _ => Value::Literal(1.0),
                };
                slots[slot] = Some(match numerator {
                    // 1 * r = r exactly.
                    Value::Literal(1.0) => Value::Temp(r),
                    numerator => {
                        let id = fresh();
                        let n = numerator.tokens();
                        statements.push(quote!(let #id = #n * #r;));
                        Value::Temp(id)
                    }
                });
            }
            Instr::Input { slot, arg, element } => {
                used_inputs[arg] = true;
                slots[slot] = Some(Value::Input(input_names[arg].clone(), element));
            }
            Instr::Const { slot, value } => {
                if value.is_sign_negative() && !value.is_nan() && value.is_finite() {
                    // A negative constant gets a name so that no operator ever sits next to a
                    // negated literal (`a - -0.5`, `--0.5`).
                    let id = fresh();
                    let lit = float_tokens(-value);
                    statements.push(quote!(let #id = -#lit;));
                    slots[slot] = Some(Value::Temp(id));
                } else {
                    slots[slot] = Some(Value::Literal(value));
                }
            }
            Instr::Assign { slot, src } => slots[slot] = slots[src].clone(),
            Instr::Unary { slot, op, a } => {
                let expr = unary_expr(op, get(&slots, a));
                let id = fresh();
                statements.push(quote!(let #id = #expr;));
                slots[slot] = Some(Value::Temp(id));
            }
            Instr::Binary {
                slot,
                op: Binary::Mul,
                a,
                b,
            } if uses.fusable[k] => {
                slots[slot] = Some(Value::Product(get(&slots, a), get(&slots, b)));
            }
            Instr::Binary {
                slot,
                op: op @ (Binary::Add | Binary::Sub),
                a,
                b,
            } if matches!(slots[a], Some(Value::Product(..)))
                || matches!(slots[b], Some(Value::Product(..))) =>
            {
                let (va, vb) = (slots[a].clone(), slots[b].clone());
                let expr = match (op, va, vb) {
                    (Binary::Add, Some(Value::Product(x, y)), Some(c))
                    | (Binary::Add, Some(c), Some(Value::Product(x, y))) => {
                        let c = c.tokens();
                        quote!(crate::math::mul_add(#x, #y, #c))
                    }
                    (Binary::Sub, Some(Value::Product(x, y)), Some(c)) => {
                        let c = c.tokens();
                        quote!(crate::math::mul_add(#x, #y, -#c))
                    }
                    (_, Some(c), Some(Value::Product(x, y))) => {
                        let c = c.tokens();
                        quote!(crate::math::mul_add(-#x, #y, #c))
                    }
                    _ => unreachable!("one operand is a pending product"),
                };
                let id = fresh();
                statements.push(quote!(let #id = #expr;));
                slots[slot] = Some(Value::Temp(id));
            }
            Instr::Binary { slot, op, a, b } => {
                let expr = binary_expr(op, get(&slots, a), get(&slots, b));
                let id = fresh();
                statements.push(quote!(let #id = #expr;));
                slots[slot] = Some(Value::Temp(id));
            }
            Instr::Output { slot, arg, element } => {
                let out = &output_names[arg];
                let i = len_lit(element);
                let v = get(&slots, slot);
                statements.push(quote!(#out[#i] = #v;));
            }
        }
    }
    (statements, used_inputs)
}

fn arg_doc(name: &str, rows: usize, cols: usize, text: &str, unused: bool) -> String {
    let note = if unused {
        " (not read by this kernel)"
    } else {
        ""
    };
    format!("* `{name}` ({rows}x{cols}): {}{note}", escape_doc(text))
}

/// Kernels emitted `#[inline(always)]` (every other one is `#[inline]`): the tangent
/// kernels of an "ocp" model's exact Jacobian products (`costate_tangent` for the same
/// reason as `costate_jvp`). LLVM's inlining threshold leaves
/// them out of line (`costate_jvp` has 484 operations on the visual-servo model), and each
/// tangent sweep then pays a call per stage with its arguments passed through memory:
/// inlined, an exact update was 8 % faster at target-cpu=native (BENCHMARKS.md).
pub const ALWAYS_INLINE: [&str; 3] = ["f_jvp", "costate_jvp", "costate_tangent"];

fn inline_attr(name: &str) -> TokenStream {
    if ALWAYS_INLINE.contains(&name) {
        quote!(#[inline(always)])
    } else {
        quote!(#[inline])
    }
}

/// One `#[inline] pub fn` for a kernel (`#[inline(always)]` for [`ALWAYS_INLINE`]).
fn kernel_fn(function: &Function, tape: &Tape) -> TokenStream {
    let (statements, used) = body(function, tape);
    let name = ident(&function.name);
    let mut docs = vec![doc(&escape_doc(&function.doc)), doc(""), doc("Inputs:")];
    let mut params = Vec::new();
    for (arg, used) in function.inputs.iter().zip(&used) {
        docs.push(doc(&arg_doc(
            &arg.name, arg.rows, arg.cols, &arg.doc, !used,
        )));
        let id = if *used {
            ident(&arg.name)
        } else {
            format_ident!("_{}", arg.name)
        };
        let n = len_lit(arg.len());
        params.push(quote!(#id: &[f64; #n]));
    }
    docs.push(doc(""));
    docs.push(doc("Outputs (every element is written):"));
    for arg in &function.outputs {
        docs.push(doc(&arg_doc(
            &arg.name, arg.rows, arg.cols, &arg.doc, false,
        )));
        let id = ident(&arg.name);
        let n = len_lit(arg.len());
        params.push(quote!(#id: &mut [f64; #n]));
    }
    let inline = inline_attr(&function.name);
    quote! {
        #(#docs)*
        #inline
        pub fn #name(#(#params),*) {
            #(#statements)*
        }
    }
}

/// A slice-based wrapper for the kernel table: checks argument count and lengths, then calls
/// the fixed-size kernel.
pub(crate) fn dynamic_wrapper(
    model: &str,
    function: &Function,
    krate: &TokenStream,
) -> TokenStream {
    let name = ident(&function.name);
    let wrapper = format_ident!("eval_{}", function.name);
    let kernel = &function.name;
    let ins: Vec<Ident> = function.inputs.iter().map(|a| ident(&a.name)).collect();
    let outs: Vec<Ident> = function.outputs.iter().map(|a| ident(&a.name)).collect();
    let in_names: Vec<&str> = function.inputs.iter().map(|a| a.name.as_str()).collect();
    let out_names: Vec<&str> = function.outputs.iter().map(|a| a.name.as_str()).collect();
    let (n_in, n_out) = (len_lit(ins.len()), len_lit(outs.len()));
    let full = format!("{model}::{kernel}");
    let text = format!("Slice form of [`{}`] for the kernel table.", function.name);
    quote! {
        #[doc = #text]
        fn #wrapper(inputs: &[&[f64]], outputs: &mut [&mut [f64]]) -> Result<(), #krate::ArgError> {
            let [#(#ins),*] = inputs else {
                return Err(#krate::ArgError::Count { kernel: #full, what: "inputs", expected: #n_in, got: inputs.len() });
            };
            let got = outputs.len();
            let [#(#outs),*] = outputs else {
                return Err(#krate::ArgError::Count { kernel: #full, what: "outputs", expected: #n_out, got });
            };
            #(let #ins = #krate::fixed(#ins, #full, #in_names)?;)*
            #(let #outs = #krate::fixed_mut(#outs, #full, #out_names)?;)*
            self::#name(#(#ins,)* #(#outs),*);
            Ok(())
        }
    }
}

fn arg_table(args: &[crate::export::Arg], krate: &TokenStream) -> TokenStream {
    let entries = args.iter().map(|a| {
        let (name, rows, cols) = (&a.name, len_lit(a.rows), len_lit(a.cols));
        quote!(#krate::Arg { name: #name, rows: #rows, cols: #cols })
    });
    quote!(&[#(#entries),*])
}

/// `CamelCase` type name of a snake_case model name.
pub fn type_name(model: &str) -> String {
    model
        .split('_')
        .filter(|s| !s.is_empty())
        .map(|s| {
            let mut c = s.chars();
            c.next()
                .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                .unwrap_or_default()
        })
        .collect()
}

/// The kernels an "ocp" model must export, with the lengths the `OcpModel` impl expects,
/// in terms of (NX, NU, NP) and the number NH of stored Hessian nonzeros; `1` is a scalar.
fn ocp_signatures(
    nx: usize,
    nu: usize,
    np: usize,
    nh: usize,
) -> [(&'static str, Vec<usize>, Vec<usize>); 14] {
    [
        ("f", vec![nx, nu, np], vec![nx]),
        ("l", vec![nx, nu, np], vec![1]),
        ("terminal", vec![nx, np], vec![1]),
        ("phix", vec![nx, np], vec![nx]),
        ("hamiltonian", vec![nx, nu, nx, np], vec![1]),
        ("hx", vec![nx, nu, nx, np], vec![nx]),
        ("hu", vec![nx, nu, nx, np], vec![nu]),
        ("stage", vec![nx, nu, nx, np], vec![nx, nx, nu]),
        ("costate", vec![nx, nu, nx, np], vec![nx, nu]),
        ("f_jvp", vec![nx, nu, np, nx, nu], vec![nx]),
        (
            "costate_jvp",
            vec![nx, nu, nx, np, nx, nu, nx],
            vec![nx, nu],
        ),
        ("phix_jvp", vec![nx, np, nx], vec![nx]),
        ("hessian", vec![nx, nu, nx, np], vec![nh]),
        (
            "costate_tangent",
            vec![nx, nu, np, nh, nx, nu, nx],
            vec![nx, nu],
        ),
    ]
}

fn ocp_impl(export: &Export) -> Result<TokenStream> {
    let source = export.location();
    let missing = |name: &str| {
        CodegenError::invalid(
            source,
            None,
            None,
            format!("kind \"ocp\" needs a kernel `{name}`"),
        )
    };
    let f = export.function("f").ok_or_else(|| missing("f"))?;
    if f.inputs.len() != 3 {
        return Err(CodegenError::invalid(
            source,
            Some("f"),
            None,
            format!("needs inputs (x, u, p), found {}", f.inputs.len()),
        ));
    }
    let (nx, nu, np) = (f.inputs[0].len(), f.inputs[1].len(), f.inputs[2].len());
    // The number of stored Hessian nonzeros is the model's: `hessian` says it.
    let nh = export
        .function("hessian")
        .ok_or_else(|| missing("hessian"))?
        .outputs
        .first()
        .map_or(0, |a| a.len());
    for (name, ins, outs) in ocp_signatures(nx, nu, np, nh) {
        let func = export.function(name).ok_or_else(|| missing(name))?;
        let got_in: Vec<usize> = func.inputs.iter().map(|a| a.len()).collect();
        let got_out: Vec<usize> = func.outputs.iter().map(|a| a.len()).collect();
        if got_in != ins || got_out != outs {
            return Err(CodegenError::invalid(
                source,
                Some(name),
                None,
                format!(
                    "argument lengths {got_in:?} -> {got_out:?}; the OcpModel impl with NX = {nx}, NU = {nu}, NP = {np} needs {ins:?} -> {outs:?}"
                ),
            ));
        }
    }
    for (constant, value) in [("NX", nx), ("NU", nu), ("NP", np)] {
        match export.constants.get(constant) {
            Some(&declared) if declared == value => {}
            Some(&declared) => {
                return Err(CodegenError::invalid(
                    source,
                    None,
                    None,
                    format!("constant {constant} = {declared} but the kernels have {value}"),
                ));
            }
            None => {
                return Err(CodegenError::invalid(
                    source,
                    None,
                    None,
                    format!("kind \"ocp\" needs the constant {constant} (= {value})"),
                ));
            }
        }
    }
    for (field, blocks, len) in [
        ("states", &export.states, nx),
        ("inputs", &export.inputs, nu),
        ("parameters", &export.parameters, np),
    ] {
        let total: usize = blocks.iter().map(|c| c.size).sum();
        if total != len {
            return Err(CodegenError::invalid(
                source,
                None,
                None,
                format!(
                    "`{field}` describes {total} scalars but the kernels take {len}: every scalar of an ocp model's x, u and p must belong to a named block"
                ),
            ));
        }
    }
    let ty = ident(&type_name(&export.model));
    let model = &export.model;
    let names = |blocks: &[Component]| -> Vec<String> {
        blocks.iter().flat_map(Component::scalar_names).collect()
    };
    let (state_names, input_names, param_names) = (
        names(&export.states),
        names(&export.inputs),
        names(&export.parameters),
    );
    let domains = parameter_domains(&export.parameters);
    let defaults = parameter_defaults(&export.parameters);
    let quaternions = quaternion_checks(&export.states);
    let check_state = if quaternions.is_empty() {
        quote!()
    } else {
        quote! {
            #[inline]
            fn check_state(x: &[f64; NX]) -> Result<(), crate::StateError> {
                crate::check_finite(x, &STATE_NAMES)?;
                #(#quaternions)*
                Ok(())
            }
        }
    };
    let params = params_struct(export);
    let type_doc = format!(
        " The `{model}` model as a zero-sized type, for solvers generic over [`crate::OcpModel`]."
    );
    let names_doc = |what: &str| {
        format!(
            " Names of the {what} of the `{model}` model, one per scalar in vector order (blocks of more than one scalar are indexed `name[k]`)."
        )
    };
    let (doc_x, doc_u, doc_p) = (
        names_doc("states"),
        names_doc("inputs"),
        names_doc("parameters"),
    );
    let doc_domains = format!(
        " The values each parameter of the `{model}` model may take, in the order of [`PARAMETER_NAMES`] (the kinds of the derivation's parameter blocks)."
    );
    let doc_defaults = format!(
        " The value each parameter of the `{model}` model takes when a configuration omits its block, in the order of [`PARAMETER_NAMES`]; `None` for a parameter every caller must give (its block has no default in the derivation)."
    );
    let (f_jvp_inline, costate_jvp_inline) = (inline_attr("f_jvp"), inline_attr("costate_jvp"));
    let costate_tangent_inline = inline_attr("costate_tangent");
    let nh_lit = len_lit(nh);
    Ok(quote! {
        #[doc = #doc_x]
        pub const STATE_NAMES: [&str; NX] = [#(#state_names),*];
        #[doc = #doc_u]
        pub const INPUT_NAMES: [&str; NU] = [#(#input_names),*];
        #[doc = #doc_p]
        pub const PARAMETER_NAMES: [&str; NP] = [#(#param_names),*];
        #[doc = #doc_domains]
        pub const PARAMETER_DOMAINS: [crate::Domain; NP] = [#(#domains),*];
        #[doc = #doc_defaults]
        pub const PARAMETER_DEFAULTS: [Option<f64>; NP] = [#(#defaults),*];

        #params

        #[doc = #type_doc]
        #[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
        pub struct #ty;

        impl crate::OcpModel<NX, NU, NP> for #ty {
            const NAME: &'static str = #model;
            const STATE_NAMES: [&'static str; NX] = STATE_NAMES;
            const INPUT_NAMES: [&'static str; NU] = INPUT_NAMES;
            const PARAMETER_NAMES: [&'static str; NP] = PARAMETER_NAMES;
            const PARAMETER_DOMAINS: [crate::Domain; NP] = PARAMETER_DOMAINS;
            type Params = Params;
            #[inline]
            fn f(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP], dx: &mut [f64; NX]) {
                self::f(x, u, p, dx)
            }
            #[inline]
            fn l(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP]) -> f64 {
                let mut out = [0.0];
                self::l(x, u, p, &mut out);
                out[0]
            }
            #[inline]
            fn terminal(x: &[f64; NX], p: &[f64; NP]) -> f64 {
                let mut out = [0.0];
                self::terminal(x, p, &mut out);
                out[0]
            }
            #[inline]
            fn phix(x: &[f64; NX], p: &[f64; NP], phix: &mut [f64; NX]) {
                self::phix(x, p, phix)
            }
            #[inline]
            fn stage(
                x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP],
                dx: &mut [f64; NX], hx: &mut [f64; NX], hu: &mut [f64; NU],
            ) {
                self::stage(x, u, lmd, p, dx, hx, hu)
            }
            #[inline]
            fn costate(
                x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP],
                hx: &mut [f64; NX], hu: &mut [f64; NU],
            ) {
                self::costate(x, u, lmd, p, hx, hu)
            }
            #f_jvp_inline
            fn f_jvp(
                x: &[f64; NX], u: &[f64; NU], p: &[f64; NP],
                dx: &[f64; NX], du: &[f64; NU], df: &mut [f64; NX],
            ) {
                self::f_jvp(x, u, p, dx, du, df)
            }
            #costate_jvp_inline
            fn costate_jvp(
                x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP],
                dx: &[f64; NX], du: &[f64; NU], dlmd: &[f64; NX],
                dhx: &mut [f64; NX], dhu: &mut [f64; NU],
            ) {
                self::costate_jvp(x, u, lmd, p, dx, du, dlmd, dhx, dhu)
            }
            #[inline]
            fn phix_jvp(x: &[f64; NX], p: &[f64; NP], dx: &[f64; NX], dphix: &mut [f64; NX]) {
                self::phix_jvp(x, p, dx, dphix)
            }
            const NH: usize = #nh_lit;
            #[inline]
            fn hessian(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hzz: &mut [f64]) {
                let hzz: &mut [f64; #nh_lit] = hzz.try_into().expect("hessian: NH values");
                self::hessian(x, u, lmd, p, hzz)
            }
            #costate_tangent_inline
            fn costate_tangent(
                x: &[f64; NX], u: &[f64; NU], p: &[f64; NP], hzz: &[f64],
                dx: &[f64; NX], du: &[f64; NU], dlmd: &[f64; NX],
                dhx: &mut [f64; NX], dhu: &mut [f64; NU],
            ) {
                let hzz: &[f64; #nh_lit] = hzz.try_into().expect("costate_tangent: NH values");
                self::costate_tangent(x, u, p, hzz, dx, du, dlmd, dhx, dhu)
            }
            #check_state
        }
    })
}

/// `crate::Domain::..` for every scalar of the parameter blocks, from each block's kind.
fn parameter_domains(parameters: &[Component]) -> Vec<TokenStream> {
    parameters
        .iter()
        .flat_map(|c| {
            let variant = PARAMETER_KINDS
                .iter()
                .find(|(kind, _)| *kind == c.kind)
                .map_or("Real", |(_, variant)| variant);
            let variant = ident(variant);
            std::iter::repeat_n(quote!(crate::Domain::#variant), c.size)
        })
        .collect()
}

/// Each parameter's default, `Some(value)` or `None`, one per scalar: a block's default
/// holds for every scalar of the block.
fn parameter_defaults(parameters: &[Component]) -> Vec<TokenStream> {
    parameters
        .iter()
        .flat_map(|c| {
            let value = match c.default {
                Some(Number(v)) => {
                    let lit = float_tokens(v);
                    quote!(Some(#lit))
                }
                None => quote!(None),
            };
            std::iter::repeat_n(value, c.size)
        })
        .collect()
}

/// `crate::check_quaternion(x, offset, name)?;` for every unit-quaternion state block.
fn quaternion_checks(states: &[Component]) -> Vec<TokenStream> {
    let mut at = 0usize;
    let mut checks = Vec::new();
    for c in states {
        if c.kind == "unit_quaternion" {
            let (offset, name) = (len_lit(at), &c.name);
            checks.push(quote!(crate::check_quaternion(x, #offset, #name)?;));
        }
        at += c.size;
    }
    checks
}

/// The model's `Params`: one field per parameter block, with the conversions to and from the
/// kernels' `p`. With the kernels crate's `serde` feature it is also a configuration table
/// (unknown keys rejected; a block with a default may be omitted, any other is required).
fn params_struct(export: &Export) -> TokenStream {
    let model = &export.model;
    let mut fields = Vec::new();
    let mut to_array = Vec::new();
    let mut from_array = Vec::new();
    let mut defaults = Vec::new();
    // `RequiredParams`: the blocks without a default, and how `Params` is built from them.
    let mut required_fields = Vec::new();
    let mut from_required = Vec::new();
    let mut at = 0usize;
    for c in &export.parameters {
        let name = ident(&c.name);
        let n = len_lit(c.size);
        let start = len_lit(at);
        let (ty, to, from) = if c.size == 1 {
            (
                quote!(f64),
                quote!(p[#start] = self.#name;),
                quote!(#name: p[#start]),
            )
        } else {
            let end = len_lit(at + c.size);
            (
                quote!([f64; #n]),
                quote!(p[#start..#end].copy_from_slice(&self.#name);),
                quote!(#name: core::array::from_fn(|k| p[#start + k])),
            )
        };
        let mut attrs = vec![doc(&escape_doc(&c.doc))];
        let requirement = match c.kind.as_str() {
            "nonnegative" => "finite and >= 0",
            "positive" => "finite and > 0",
            _ => "finite",
        };
        attrs.push(doc(""));
        attrs.push(doc(&format!(
            "Must be {requirement} (`PARAMETER_DOMAINS`; every solver checks it)."
        )));
        if let Some(Number(v)) = c.default {
            let lit = float_tokens(v);
            from_required.push(if c.size == 1 {
                quote!(#name: #lit)
            } else {
                quote!(#name: [#lit; #n])
            });
        } else {
            let field_doc = doc(&escape_doc(&c.doc));
            required_fields.push(quote!(#field_doc pub #name: #ty,));
            from_required.push(quote!(#name: required.#name));
        }
        if let Some(Number(v)) = c.default {
            let default_fn = format_ident!("default_{}", c.name);
            let fn_path = default_fn.to_string();
            let lit = float_tokens(v);
            let value = if c.size == 1 {
                quote!(#lit)
            } else {
                quote!([#lit; #n])
            };
            attrs.push(doc(""));
            attrs.push(doc(&format!("Optional in configurations, default {v:?}.")));
            attrs.push(quote!(#[cfg_attr(feature = "serde", serde(default = #fn_path))]));
            defaults.push(quote! {
                #[cfg(feature = "serde")]
                fn #default_fn() -> #ty { #value }
            });
        }
        fields.push(quote!(#(#attrs)* pub #name: #ty,));
        to_array.push(to);
        from_array.push(from);
        at += c.size;
    }
    let struct_doc = format!(
        " Named parameters of the `{model}` model, in the order of the kernels' `p` (see [`PARAMETER_NAMES`])."
    );
    quote! {
        #[doc = #struct_doc]
        #[doc = ""]
        #[doc = " With the `serde` feature it (de)serialises as a table of these fields: unknown keys are"]
        #[doc = " rejected, and every field without a stated default is required."]
        #[doc = ""]
        #[doc = " Laid out as in C, so a C interface takes it as is: `capi/include/pvfc.h` declares the"]
        #[doc = " paper model's as `PvfcWeights`, generated from this struct."]
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq)]
        #[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
        #[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
        pub struct Params {
            #(#fields)*
        }

        impl crate::Parameters<NP> for Params {
            #[inline]
            fn to_array(&self) -> [f64; NP] {
                let mut p = [0.0; NP];
                #(#to_array)*
                p
            }
            #[inline]
            fn from_array(p: &[f64; NP]) -> Self {
                Self { #(#from_array),* }
            }
        }

        #(#defaults)*

        /// The blocks of [`Params`] that have no default: what every caller must give.
        /// `Params::from` fills in the others at their defaults, so code that builds its
        /// parameters this way keeps compiling when the derivation adds a block with a
        /// default (a block without one is a new field here too, as it must be).
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct RequiredParams {
            #(#required_fields)*
        }

        impl From<RequiredParams> for Params {
            #[inline]
            fn from(required: RequiredParams) -> Self {
                Self { #(#from_required),* }
            }
        }
    }
}

/// The slice wrappers and the `KERNELS` table; `krate` is the path of the kernels crate
/// (`crate` inside it, `pvfc_kernels` from the CasADi C bindings).
pub(crate) fn kernel_table(export: &Export, krate: &TokenStream) -> Result<TokenStream> {
    let wrappers = export
        .functions
        .iter()
        .map(|f| dynamic_wrapper(&export.model, f, krate));
    let mut entries = Vec::new();
    for f in &export.functions {
        let name = &f.name;
        let (ins, outs) = (arg_table(&f.inputs, krate), arg_table(&f.outputs, krate));
        let eval = format_ident!("eval_{}", f.name);
        let flops = len_lit(Tape::from_function(f, export.location())?.flops());
        entries.push(quote!(#krate::Kernel { name: #name, inputs: #ins, outputs: #outs, flops: #flops, eval: #eval }));
    }
    Ok(quote! {
        #(#wrappers)*
        /// Every kernel of this model with its argument shapes, callable with slices.
        pub const KERNELS: &[#krate::Kernel] = &[#(#entries),*];
    })
}

/// The header every generated file starts with.
pub fn header(what: &str) -> TokenStream {
    let lines = [
        format!(" @generated by `cargo xtask regen` from {what}."),
        " Do not edit: change `derivations/` (or `codegen/`) and run `cargo xtask regen`;"
            .to_string(),
        " `cargo xtask regen --check` fails while this file is stale.".to_string(),
    ];
    quote!(#(#![doc = #lines])*)
}

/// The complete source of `generated/src/gen/<model>.rs`. `source` names the export in the
/// header (a path relative to the workspace root); errors name [`Export::location`].
pub fn model_source(export: &Export, source: &str) -> Result<String> {
    let mut items = Vec::new();
    for (name, value) in &export.constants {
        let id = ident(name);
        let v = len_lit(*value);
        let text = format!(
            " `{name}` of the `{}` model, fixed at export time.",
            export.model
        );
        items.push(quote!(#[doc = #text] pub const #id: usize = #v;));
    }
    for function in &export.functions {
        let tape = Tape::from_function(function, export.location())?;
        items.push(kernel_fn(function, &tape));
    }
    if export.kind == "ocp" {
        items.push(ocp_impl(export)?);
    }
    items.push(kernel_table(export, &quote!(crate))?);
    let head = header(&format!(
        "`{source}` (CasADi {} tape, schema v{})",
        export.casadi_version, export.schema_version
    ));
    let model_doc = format!(" {}", escape_doc(&export.doc));
    let tokens = quote! {
        #head
        #![doc = ""]
        #![doc = #model_doc]
        #![cfg_attr(rustfmt, rustfmt::skip)]
        // Generated arithmetic follows the tape (reciprocals of repeated divisors and fused multiply-adds aside).
        #![allow(clippy::approx_constant, clippy::too_many_arguments, clippy::float_cmp, clippy::excessive_precision)]
        #(#items)*
    };
    unparse(tokens, source)
}

/// Formats tokens through syn and prettyplease (the only formatter the generated crate sees).
pub fn unparse(tokens: TokenStream, source: &str) -> Result<String> {
    let file: syn::File = syn::parse2(tokens).map_err(|e| {
        CodegenError::Step(format!(
            "internal error: emitted Rust for {source} does not parse: {e}"
        ))
    })?;
    Ok(prettyplease::unparse(&file))
}
