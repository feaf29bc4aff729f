//! Symbolically derived kernels of the predictive visual feedback controller, as unrolled,
//! allocation-free Rust over fixed-size arrays, and the interface a solver needs of them.
//!
//! This file, `checks.rs`, `number.rs` and `math.rs` are written by hand: the [`OcpModel`]
//! trait, the parameter trait, the state and parameter checks and their errors, the
//! numbers of messages, the slice-based kernel table types and the math routing. The
//! per-model code (one module per model: its kernels, names, parameter struct and trait
//! impl) is emitted by `cargo xtask regen` into `src/gen/` and never edited by hand, as a
//! derivation in `derivations/` defines it.
//!
//! `no_std`: with the default `std` feature transcendental functions are the platform's,
//! without it `libm`'s. The optional `serde` feature derives (de)serialisation on every
//! model's `Params`, so a configuration file can name the parameters.
#![no_std]

#[cfg(feature = "std")]
extern crate std;

mod checks;
pub mod math;
mod number;

pub use checks::{
    Domain, MAX_QUATERNION_NORM, MIN_QUATERNION_NORM, ParameterError, StateError, check_finite,
    check_parameters, check_quaternion, parameter_problems,
};
pub use number::Num;

#[path = "gen/mod.rs"]
mod models;

pub use models::*;

/// A continuous-time optimal control problem with the derivatives C/GMRES needs.
///
/// `NX` states, `NU` inputs, `NP` runtime parameters. Kernels are associated functions of
/// a zero-sized model type, so a solver generic over `M: OcpModel` calls them with no
/// dynamic dispatch. The generator implements it for every model of kind `"ocp"`; the
/// methods with default bodies are derived from the required kernels.
pub trait OcpModel<const NX: usize, const NU: usize, const NP: usize> {
    /// Model name as exported by the derivations.
    const NAME: &'static str;
    /// Name of each state component (`"q_ec[0]"`), for messages and logs.
    const STATE_NAMES: [&'static str; NX];
    /// Name of each input component.
    const INPUT_NAMES: [&'static str; NU];
    /// Name of each parameter, in the order of `p`.
    const PARAMETER_NAMES: [&'static str; NP];
    /// The values each parameter may take, in the order of `p`: the kinds of the
    /// derivation's parameter blocks. Any finite value unless the model says otherwise.
    const PARAMETER_DOMAINS: [Domain; NP] = [Domain::Real; NP];
    /// The parameters with named fields; [`Parameters::to_array`] gives the kernels' `p`.
    type Params: Parameters<NP>;

    /// State equation `dx = f(x, u, p)`.
    fn f(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP], dx: &mut [f64; NX]);
    /// Stage cost `l(x, u, p)`.
    fn l(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP]) -> f64;
    /// Terminal cost `F(x, p)`.
    fn terminal(x: &[f64; NX], p: &[f64; NP]) -> f64;
    /// Gradient of the terminal cost, `F_x(x, p)`.
    fn phix(x: &[f64; NX], p: &[f64; NP], phix: &mut [f64; NX]);
    /// `f`, `H_x` and `H_u` of one stage in one pass (they share most subexpressions), with
    /// the Hamiltonian `H = l + lmd^T f`.
    #[allow(clippy::too_many_arguments)]
    fn stage(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        dx: &mut [f64; NX],
        hx: &mut [f64; NX],
        hu: &mut [f64; NU],
    );
    /// `H_x` and `H_u` of one stage in one pass: the backward sweep's kernel, which needs
    /// no `f` (the forward sweep already evaluated it).
    fn costate(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        hx: &mut [f64; NX],
        hu: &mut [f64; NU],
    );

    /// Tangent of the state equation at `(x, u)` along `(dx, du)`: `df = f_x dx + f_u du`,
    /// CasADi's forward mode on `f` (the linearised forward sweep of the exact Jacobian
    /// products).
    fn f_jvp(
        x: &[f64; NX],
        u: &[f64; NU],
        p: &[f64; NP],
        dx: &[f64; NX],
        du: &[f64; NU],
        df: &mut [f64; NX],
    );
    /// Tangent of `H_x` and `H_u` at `(x, u, lmd)` along `(dx, du, dlmd)` in one pass:
    /// `dhx = H_xx dx + H_xu du + f_x^T dlmd`, `dhu = H_ux dx + H_uu du + f_u^T dlmd`
    /// (the linearised backward sweep).
    #[allow(clippy::too_many_arguments)]
    fn costate_jvp(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        dx: &[f64; NX],
        du: &[f64; NU],
        dlmd: &[f64; NX],
        dhx: &mut [f64; NX],
        dhu: &mut [f64; NU],
    );
    /// Tangent of the terminal costate along `dx`: `dphix = F_xx(x, p) dx`.
    fn phix_jvp(x: &[f64; NX], p: &[f64; NP], dx: &[f64; NX], dphix: &mut [f64; NX]);
    /// Number of values [`hessian`](Self::hessian) stores: the nonzeros of the lower
    /// triangle of `H_zz`, `z = (x, u)` (its sparsity is the model's).
    const NH: usize;
    /// The nonzeros of the lower triangle of `H_zz(x, u, lmd, p)`, `z = (x, u)`, into `hzz`
    /// ([`NH`](Self::NH) values): what [`costate_tangent`](Self::costate_tangent) reads, so
    /// that the second derivatives of a linearisation point used for many products are
    /// computed once.
    ///
    /// # Panics
    ///
    /// If `hzz` does not hold `NH` values.
    fn hessian(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hzz: &mut [f64]);
    /// [`costate_jvp`](Self::costate_jvp) at the point whose [`hessian`](Self::hessian) is
    /// `hzz`: `dhx, dhu = H_zz (dx, du) + (f_x^T dlmd, f_u^T dlmd)`.
    ///
    /// # Panics
    ///
    /// If `hzz` does not hold `NH` values.
    #[allow(clippy::too_many_arguments)]
    fn costate_tangent(
        x: &[f64; NX],
        u: &[f64; NU],
        p: &[f64; NP],
        hzz: &[f64],
        dx: &[f64; NX],
        du: &[f64; NU],
        dlmd: &[f64; NX],
        dhx: &mut [f64; NX],
        dhu: &mut [f64; NU],
    );

    /// `H_x(x, u, lmd, p)`, from [`costate`](Self::costate).
    fn hx(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hx: &mut [f64; NX]) {
        let mut hu = [0.0; NU];
        Self::costate(x, u, lmd, p, hx, &mut hu);
    }
    /// `H_u(x, u, lmd, p)`, from [`costate`](Self::costate).
    fn hu(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hu: &mut [f64; NU]) {
        let mut hx = [0.0; NX];
        Self::costate(x, u, lmd, p, &mut hx, hu);
    }
    /// The Hamiltonian `H = l + lmd^T f`, from [`l`](Self::l) and [`f`](Self::f).
    fn hamiltonian(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP]) -> f64 {
        let mut dx = [0.0; NX];
        Self::f(x, u, p, &mut dx);
        lmd.iter()
            .zip(&dx)
            .fold(Self::l(x, u, p), |h, (l, d)| math::mul_add(*l, *d, h))
    }
    /// Rejects a state the kernels cannot evaluate meaningfully: a non-finite component,
    /// and (for models whose state holds unit quaternions) a quaternion whose norm is too
    /// small to encode a rotation or too large to evaluate. The error names the component.
    fn check_state(x: &[f64; NX]) -> Result<(), StateError> {
        check_finite(x, &Self::STATE_NAMES)
    }
    /// Rejects parameters outside their [`PARAMETER_DOMAINS`](Self::PARAMETER_DOMAINS)
    /// (every one must be finite; a weight declared `positive` must also be `> 0`): the
    /// error names the first. A solver checks its parameters with this before any kernel
    /// sees them, so a negative weight is refused where it is given, not found later as a
    /// cost without a minimum.
    fn check_params(p: &[f64; NP]) -> Result<(), ParameterError> {
        check_parameters(p, &Self::PARAMETER_NAMES, &Self::PARAMETER_DOMAINS)
    }
}

/// A model's named parameters and the kernels' parameter vector `p`, converted both ways.
pub trait Parameters<const NP: usize>: Copy + core::fmt::Debug + PartialEq {
    /// `p` in the kernels' order.
    fn to_array(&self) -> [f64; NP];
    /// The named parameters of a `p`.
    fn from_array(p: &[f64; NP]) -> Self;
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
    /// Floating-point operations per call: the live unary and binary instructions of the
    /// tape (a `sqrt` or `pow` counts as one).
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
            ArgError::Count {
                kernel,
                what,
                expected,
                got,
            } => write!(f, "{kernel}: expected {expected} {what}, got {got}"),
            ArgError::Length {
                kernel,
                arg,
                expected,
                got,
            } => write!(
                f,
                "{kernel}: argument `{arg}` needs {expected} values, got {got}"
            ),
        }
    }
}

impl core::error::Error for ArgError {}

/// Slice to array reference, for the kernel tables.
#[doc(hidden)]
pub fn fixed<'a, const N: usize>(
    s: &'a [f64],
    kernel: &'static str,
    arg: &'static str,
) -> Result<&'a [f64; N], ArgError> {
    s.try_into().map_err(|_| ArgError::Length {
        kernel,
        arg,
        expected: N,
        got: s.len(),
    })
}

/// Mutable slice to array reference, for the kernel tables.
#[doc(hidden)]
pub fn fixed_mut<'a, const N: usize>(
    s: &'a mut [f64],
    kernel: &'static str,
    arg: &'static str,
) -> Result<&'a mut [f64; N], ArgError> {
    let got = s.len();
    s.try_into().map_err(|_| ArgError::Length {
        kernel,
        arg,
        expected: N,
        got,
    })
}
