//! `generated/src/gen/mod.rs`: the list of per-model modules and the table of all models.
//! Everything else at the crate root (the `OcpModel` trait, the kernel table types, the
//! state and parameter checks, the math routing) is hand-written in `generated/src/lib.rs`,
//! `checks.rs`, `number.rs` and `math.rs`; only what depends
//! on which models exist is emitted, so adding a model to the derivations needs no glue.

use quote::{format_ident, quote};

use crate::emit::{escape_doc, header, type_name, unparse};
use crate::error::Result;
use crate::export::Export;

/// Where the per-model modules live, relative to the workspace root.
pub const GEN_DIR: &str = "generated/src/gen";

/// The source of `generated/src/gen/mod.rs` for these exports (in any order; sorted here).
pub fn models_module(exports: &[Export]) -> Result<String> {
    let mut models: Vec<&Export> = exports.iter().collect();
    models.sort_by(|a, b| a.model.cmp(&b.model));
    let mods = models.iter().map(|e| {
        let m = format_ident!("{}", e.model);
        let text = format!(" {}", escape_doc(&e.doc));
        quote!(#[doc = #text] pub mod #m;)
    });
    let table = models.iter().map(|e| {
        let m = format_ident!("{}", e.model);
        let (name, kind) = (&e.model, &e.kind);
        quote!(crate::Model { name: #name, kind: #kind, kernels: #m::KERNELS })
    });
    let chosen: Vec<&Export> = loop_models(&models).collect();
    let base_states = models
        .iter()
        .find(|e| e.model == LOOP_MODEL)
        .map_or(0, |e| state_count(e));
    let loop_models = chosen.iter().map(|e| {
        let m = format_ident!("{}", e.model);
        let t = format_ident!("{}", type_name(&e.model));
        let extra = proc_macro2::Literal::usize_unsuffixed(state_count(e) - base_states);
        quote!(#m => #m::#t [#extra])
    });
    // Each of them to the paper model's parameters, field by field: what a program takes
    // from any of them for the paper's own uses (a default gain, a reported cost).
    let base = format_ident!("{}", LOOP_MODEL);
    let base_fields: Vec<_> = models
        .iter()
        .find(|e| e.model == LOOP_MODEL)
        .map(|e| {
            e.parameters
                .iter()
                .map(|c| format_ident!("{}", c.name))
                .collect()
        })
        .unwrap_or_default();
    let to_base = chosen.iter().filter(|e| e.model != LOOP_MODEL).map(|e| {
        let m = format_ident!("{}", e.model);
        let fields = &base_fields;
        let text = format!(
            " The `{LOOP_MODEL}` parameters among those of `{}`, by name.",
            e.model
        );
        quote! {
            #[doc = #text]
            impl From<#m::Params> for #base::Params {
                #[inline]
                fn from(p: #m::Params) -> Self {
                    Self { #(#fields: p.#fields),* }
                }
            }
        }
    });
    let head = header("the exports in `generated/export/`");
    let tokens = quote! {
        #head
        #![doc = ""]
        #![doc = " One module per exported model, and the table of all of them."]
        #![cfg_attr(rustfmt, rustfmt::skip)]

        #(#mods)*

        /// Every model in this crate.
        pub const MODELS: &[crate::Model] = &[#(#table),*];

        /// Calls `callback! { name => module::Type [k], .. }` with every optimal-control
        /// model whose states begin with the `visual_servo` model's, block for block,
        /// whose inputs are its inputs and whose parameters include its parameters: the
        /// models a control loop that builds that state from poses can run, each
        /// convertible to the `visual_servo` parameters (`From`). `k` is the number of
        /// states after the measured ones (0 for a model of the same states), which the
        /// loop keeps itself by the model's own rate. A program offers each of them by
        /// name through this list, so a model added to the derivations needs no glue there
        /// either.
        #[macro_export]
        macro_rules! visual_servo_models {
            ($callback:ident) => {
                $callback! { #(#loop_models),* }
            };
        }

        #(#to_base)*
    };
    unparse(tokens, "generated/src/gen/mod.rs")
}

/// The model whose state and input layout the visual-servo control loop builds.
const LOOP_MODEL: &str = "visual_servo";

/// The number of scalars of a model's state.
fn state_count(e: &Export) -> usize {
    e.states.iter().map(|c| c.size).sum()
}

/// The optimal-control models whose states begin with [`LOOP_MODEL`]'s (names and sizes, in
/// order; any further blocks are states the loop keeps itself), with its inputs and its
/// parameter blocks among theirs, that model first among them when present, the others by
/// name. A block inserted before the loop's, or another input, is not listed: the loop
/// would then measure or apply the wrong values.
fn loop_models<'a>(models: &[&'a Export]) -> impl Iterator<Item = &'a Export> {
    let blocks = |v: &[crate::export::Component]| {
        v.iter()
            .map(|c| (c.name.clone(), c.size))
            .collect::<Vec<_>>()
    };
    let base = models.iter().find(|e| e.model == LOOP_MODEL);
    let fits = |e: &Export| {
        base.is_some_and(|b| {
            e.kind == "ocp"
                && blocks(&e.states).starts_with(&blocks(&b.states))
                && blocks(&e.inputs) == blocks(&b.inputs)
                && blocks(&b.parameters)
                    .iter()
                    .all(|p| blocks(&e.parameters).contains(p))
        })
    };
    let mut chosen: Vec<&'a Export> = models.iter().copied().filter(|e| fits(e)).collect();
    chosen.sort_by_key(|e| (e.model != LOOP_MODEL, e.model.clone()));
    chosen.into_iter()
}
