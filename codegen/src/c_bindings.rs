//! Rust bindings to CasADi's own C code for the same kernels (`generated/casadi-c`), with the
//! same signatures as the generated Rust, so benchmarks and tests can swap one for the other.

use proc_macro2::{Ident, Span, TokenStream};
use quote::{format_ident, quote};

use crate::emit::{header, kernel_table, unparse};
use crate::error::Result;
use crate::export::{Export, Function};

fn ident(name: &str) -> Ident {
    Ident::new(name, Span::call_site())
}

fn c_name(model: &str, function: &Function) -> Ident {
    format_ident!("{}_{}", model, function.name)
}

fn wrapper(model: &str, function: &Function) -> TokenStream {
    let name = ident(&function.name);
    let c = c_name(model, function);
    let ins: Vec<Ident> = function.inputs.iter().map(|a| ident(&a.name)).collect();
    let outs: Vec<Ident> = function.outputs.iter().map(|a| ident(&a.name)).collect();
    let in_lens = function
        .inputs
        .iter()
        .map(|a| proc_macro2::Literal::usize_unsuffixed(a.len()));
    let out_lens = function
        .outputs
        .iter()
        .map(|a| proc_macro2::Literal::usize_unsuffixed(a.len()));
    let text = format!(
        " `{c}` from CasADi's C code generator: the reference for `pvfc_kernels::{model}::{}`.",
        function.name
    );
    let safety = " The C function reads exactly the input lengths and writes exactly the output lengths of its CasADi signature, which are these array lengths, and needs no work vectors (`work_sizes_are_zero` tests that).";
    quote! {
        #[doc = #text]
        #[doc = ""]
        #[doc = #safety]
        #[inline]
        pub fn #name(#(#ins: &[f64; #in_lens],)* #(#outs: &mut [f64; #out_lens]),*) {
            let arg = [#(#ins.as_ptr()),*];
            let res = [#(#outs.as_mut_ptr()),*];
            let status = unsafe { super::ffi::#c(arg.as_ptr(), res.as_ptr(), core::ptr::null_mut(), core::ptr::null_mut(), 0) };
            debug_assert_eq!(status, 0);
        }
    }
}

/// The source of `generated/casadi-c/src/lib.rs`.
pub fn bindings_source(exports: &[Export]) -> Result<String> {
    let mut models: Vec<&Export> = exports.iter().collect();
    models.sort_by(|a, b| a.model.cmp(&b.model));
    let mut decls = Vec::new();
    let mut work_checks = Vec::new();
    let mut modules = Vec::new();
    for export in &models {
        let mut items = Vec::new();
        for function in &export.functions {
            let c = c_name(&export.model, function);
            let work = format_ident!("{}_work", c);
            decls.push(quote! {
                pub fn #c(arg: *const *const f64, res: *const *mut f64, iw: *mut i64, w: *mut f64, mem: i32) -> i32;
                pub fn #work(sz_arg: *mut i64, sz_res: *mut i64, sz_iw: *mut i64, sz_w: *mut i64) -> i32;
            });
            let label = c.to_string();
            work_checks.push(quote!((#label, ffi::#work as WorkFn)));
            items.push(wrapper(&export.model, function));
        }
        items.push(kernel_table(export, &quote!(pvfc_kernels))?);
        let m = ident(&export.model);
        let doc = format!(" CasADi's C code for the `{}` model.", export.model);
        modules.push(quote! {
            #[doc = #doc]
            pub mod #m {
                #(#items)*
            }
        });
    }
    let table = models.iter().map(|e| {
        let m = ident(&e.model);
        let (name, kind) = (&e.model, &e.kind);
        quote!(pvfc_kernels::Model { name: #name, kind: #kind, kernels: #m::KERNELS })
    });
    let head =
        header("the exports in `generated/export/` and `generated/casadi-c/c/casadi_kernels.c`");
    let tokens = quote! {
        #head
        #![doc = ""]
        #![doc = " Benchmark and cross-check reference only: the runtime never links this crate."]
        #![cfg_attr(rustfmt, rustfmt::skip)]
        #![allow(unsafe_code, clippy::too_many_arguments)]

        #(#modules)*

        /// Every model, as in `pvfc_kernels::MODELS`, evaluated by CasADi's C code.
        pub const MODELS: &[pvfc_kernels::Model] = &[#(#table),*];

        /// Signature of CasADi's `<name>_work` size queries.
        pub type WorkFn = unsafe extern "C" fn(*mut i64, *mut i64, *mut i64, *mut i64) -> i32;

        /// The work-size query of every C kernel, by C name.
        pub const WORK_SIZES: &[(&str, WorkFn)] = &[#(#work_checks),*];

        /// `(sz_iw, sz_w)` of a C kernel.
        pub fn work_sizes(query: WorkFn) -> (i64, i64) {
            let (mut a, mut r, mut iw, mut w) = (0, 0, 0, 0);
            // SAFETY: CasADi's size queries only write the four integers passed.
            unsafe { query(&mut a, &mut r, &mut iw, &mut w) };
            (iw, w)
        }

        mod ffi {
            unsafe extern "C" {
                #(#decls)*
            }
        }
    };
    unparse(tokens, "generated/casadi-c/src/lib.rs")
}
