//! `generated/src/gen/mod.rs`: the list of per-model modules and the table of all models.
//! Everything else at the crate root (the `OcpModel` trait, the kernel table types, the
//! state and parameter checks, the math routing) is hand-written in `generated/src/lib.rs`,
//! `checks.rs`, `number.rs` and `math.rs`; only what depends
//! on which models exist is emitted, so adding a model to the derivations needs no glue.

use quote::{format_ident, quote};

use crate::emit::{escape_doc, header, unparse};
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
    let head = header("the exports in `generated/export/`");
    let tokens = quote! {
        #head
        #![doc = ""]
        #![doc = " One module per exported model, and the table of all of them."]
        #![cfg_attr(rustfmt, rustfmt::skip)]

        #(#mods)*

        /// Every model in this crate.
        pub const MODELS: &[crate::Model] = &[#(#table),*];
    };
    unparse(tokens, "generated/src/gen/mod.rs")
}
