//! `generated/src/lib.rs`: the module list, the `OcpModel` trait the runtime is generic
//! over, and the slice-based kernel table types. Emitted rather than hand-written so that
//! adding a model to the derivations needs no glue code anywhere.

use quote::{format_ident, quote};

use crate::emit::{header, unparse};
use crate::error::Result;
use crate::export::Export;

/// Math functions the kernels may call: (name, arity, std method or `None` where std has none).
/// With the `std` feature (default) they are the platform's, as CasADi's C code uses the C
/// library; without it, `libm`'s portable implementations.
const MATH: &[(&str, usize, Option<&str>)] = &[
    ("sqrt", 1, Some("sqrt")),
    ("exp", 1, Some("exp")),
    ("log", 1, Some("ln")),
    ("sin", 1, Some("sin")),
    ("cos", 1, Some("cos")),
    ("tan", 1, Some("tan")),
    ("asin", 1, Some("asin")),
    ("acos", 1, Some("acos")),
    ("atan", 1, Some("atan")),
    ("sinh", 1, Some("sinh")),
    ("cosh", 1, Some("cosh")),
    ("tanh", 1, Some("tanh")),
    ("asinh", 1, Some("asinh")),
    ("acosh", 1, Some("acosh")),
    ("atanh", 1, Some("atanh")),
    ("fabs", 1, Some("abs")),
    ("floor", 1, Some("floor")),
    ("ceil", 1, Some("ceil")),
    ("erf", 1, None),
    ("log1p", 1, Some("ln_1p")),
    ("expm1", 1, Some("exp_m1")),
    ("pow", 2, Some("powf")),
    ("fmin", 2, Some("min")),
    ("fmax", 2, Some("max")),
    ("fmod", 2, None),
    ("atan2", 2, Some("atan2")),
    ("copysign", 2, Some("copysign")),
    ("hypot", 2, Some("hypot")),
    ("remainder", 2, None),
];

fn math_module() -> proc_macro2::TokenStream {
    let fns = MATH.iter().map(|(name, arity, std_name)| {
        let f = format_ident!("{}", name);
        let (params, args) = if *arity == 1 {
            (quote!(a: f64), quote!(a))
        } else {
            (quote!(a: f64, b: f64), quote!(a, b))
        };
        let method_args = if *arity == 1 { quote!() } else { quote!(b) };
        let doc = format!(" `{name}` as in C's math library.");
        match std_name {
            Some(m) => {
                let m = format_ident!("{}", m);
                quote! {
                    #[doc = #doc]
                    #[cfg(feature = "std")]
                    #[inline(always)]
                    pub fn #f(#params) -> f64 { a.#m(#method_args) }
                    #[doc = #doc]
                    #[cfg(not(feature = "std"))]
                    #[inline(always)]
                    pub fn #f(#params) -> f64 { libm::#f(#args) }
                }
            }
            None => quote! {
                #[doc = #doc]
                #[inline(always)]
                pub fn #f(#params) -> f64 { libm::#f(#args) }
            },
        }
    });
    quote! {
        /// Math functions called by the kernels: the platform's with the `std` feature (the
        /// default, as CasADi's C code uses the C library), `libm`'s without it.
        pub mod math {
            #(#fns)*
            /// `a * b + c`, fused into one rounding where the target has FMA instructions
            /// (and `std`, whose `mul_add` emits them); two roundings elsewhere. The
            /// kernels call it for each product whose only use is a sum.
            #[inline(always)]
            pub fn mul_add(a: f64, b: f64, c: f64) -> f64 {
                #[cfg(all(feature = "std", target_feature = "fma"))]
                return a.mul_add(b, c);
                #[cfg(not(all(feature = "std", target_feature = "fma")))]
                return a * b + c;
            }
        }
    }
}

/// The source of `generated/src/lib.rs` for these exports (in any order; sorted here).
pub fn crate_root(exports: &[Export]) -> Result<String> {
    let mut models: Vec<&Export> = exports.iter().collect();
    models.sort_by(|a, b| a.model.cmp(&b.model));
    let mods = models.iter().map(|e| {
        let m = format_ident!("{}", e.model);
        let text = format!(" {}", crate::emit::escape_doc(&e.doc));
        quote!(#[doc = #text] pub mod #m;)
    });
    let table = models.iter().map(|e| {
        let m = format_ident!("{}", e.model);
        let (name, kind) = (&e.model, &e.kind);
        quote!(Model { name: #name, kind: #kind, kernels: #m::KERNELS })
    });
    let head = header("the exports in `generated/export/`");
    let math = math_module();
    let tokens = quote! {
        #head
        #![doc = ""]
        #![doc = " Symbolically derived kernels of the predictive visual feedback controller, as"]
        #![doc = " unrolled, allocation-free Rust over fixed-size arrays. `no_std`: with the default"]
        #![doc = " `std` feature transcendental functions are the platform's, without it `libm`'s."]
        #![no_std]
        #![cfg_attr(rustfmt, rustfmt::skip)]

        #[cfg(feature = "std")]
        extern crate std;

        #(#mods)*

        #math

        /// A continuous-time optimal control problem with the derivatives C/GMRES needs.
        ///
        /// `NX` states, `NU` inputs, `NP` runtime parameters. Kernels are associated functions
        /// of a zero-sized model type, so a solver generic over `M: OcpModel` calls them with
        /// no dynamic dispatch.
        pub trait OcpModel<const NX: usize, const NU: usize, const NP: usize> {
            /// Model name as exported by the derivations.
            const NAME: &'static str;
            /// State equation `dx = f(x, u, p)`.
            fn f(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP], dx: &mut [f64; NX]);
            /// Stage cost `l(x, u, p)`.
            fn l(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP]) -> f64;
            /// Terminal cost `F(x, p)`.
            fn terminal(x: &[f64; NX], p: &[f64; NP]) -> f64;
            /// Gradient of the terminal cost, `F_x(x, p)`.
            fn phix(x: &[f64; NX], p: &[f64; NP], phix: &mut [f64; NX]);
            /// Hamiltonian `H = l + lmd^T f`.
            fn hamiltonian(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP]) -> f64;
            /// `H_x(x, u, lmd, p)`.
            fn hx(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hx: &mut [f64; NX]);
            /// `H_u(x, u, lmd, p)`.
            fn hu(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hu: &mut [f64; NU]);
            /// `f`, `H_x` and `H_u` of one stage in one pass: they share most subexpressions.
            #[allow(clippy::too_many_arguments)]
            fn stage(
                x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP],
                dx: &mut [f64; NX], hx: &mut [f64; NX], hu: &mut [f64; NU],
            );
            /// `H_x` and `H_u` of one stage in one pass: the backward sweep's kernel, which
            /// needs no `f` (the forward sweep already evaluated it).
            fn costate(
                x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP],
                hx: &mut [f64; NX], hu: &mut [f64; NU],
            );
        }

        /// Name and dense shape of one kernel argument (column-major storage).
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub struct Arg {
            /// Argument name.
            pub name: &'static str,
            /// Rows.
            pub rows: usize,
            /// Columns.
            pub cols: usize,
        }

        impl Arg {
            /// Number of scalars.
            pub const fn len(&self) -> usize {
                self.rows * self.cols
            }
            /// True for an argument with no scalars (never emitted).
            pub const fn is_empty(&self) -> bool {
                self.len() == 0
            }
        }

        /// A kernel callable with slices, for tests, bindings and tools that pick kernels by name.
        #[derive(Debug, Clone, Copy)]
        pub struct Kernel {
            /// Function name.
            pub name: &'static str,
            /// Inputs in call order.
            pub inputs: &'static [Arg],
            /// Outputs in call order.
            pub outputs: &'static [Arg],
            /// Floating-point operations per call: the live unary and binary instructions of
            /// the tape (a `sqrt` or `pow` counts as one).
            pub flops: usize,
            /// Checks the slices against the shapes, then evaluates.
            pub eval: EvalFn,
        }

        /// Signature of [`Kernel::eval`]: input slices, output slices.
        pub type EvalFn = fn(&[&[f64]], &mut [&mut [f64]]) -> Result<(), ArgError>;

        /// One exported model.
        #[derive(Debug, Clone, Copy)]
        pub struct Model {
            /// Module name.
            pub name: &'static str,
            /// "ocp" or "camera".
            pub kind: &'static str,
            /// Its kernels.
            pub kernels: &'static [Kernel],
        }

        /// Every model in this crate.
        pub const MODELS: &[Model] = &[#(#table),*];

        /// Wrong arguments passed to [`Kernel::eval`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum ArgError {
            /// Wrong number of input or output slices.
            Count {
                /// `model::kernel`.
                kernel: &'static str,
                /// "inputs" or "outputs".
                what: &'static str,
                /// Expected count.
                expected: usize,
                /// Count passed.
                got: usize,
            },
            /// A slice of the wrong length.
            Length {
                /// `model::kernel`.
                kernel: &'static str,
                /// Argument name.
                arg: &'static str,
                /// Expected length.
                expected: usize,
                /// Length passed.
                got: usize,
            },
        }

        impl core::fmt::Display for ArgError {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                match self {
                    ArgError::Count { kernel, what, expected, got } => {
                        write!(f, "{kernel}: expected {expected} {what}, got {got}")
                    }
                    ArgError::Length { kernel, arg, expected, got } => {
                        write!(f, "{kernel}: argument `{arg}` needs {expected} values, got {got}")
                    }
                }
            }
        }

        impl core::error::Error for ArgError {}

        #[doc(hidden)]
        /// Slice to array reference, for the kernel tables.
        pub fn fixed<'a, const N: usize>(s: &'a [f64], kernel: &'static str, arg: &'static str) -> Result<&'a [f64; N], ArgError> {
            s.try_into().map_err(|_| ArgError::Length { kernel, arg, expected: N, got: s.len() })
        }

        #[doc(hidden)]
        /// Mutable slice to array reference, for the kernel tables.
        pub fn fixed_mut<'a, const N: usize>(s: &'a mut [f64], kernel: &'static str, arg: &'static str) -> Result<&'a mut [f64; N], ArgError> {
            let got = s.len();
            s.try_into().map_err(|_| ArgError::Length { kernel, arg, expected: N, got })
        }
    };
    unparse(tokens, "generated/src/lib.rs")
}
