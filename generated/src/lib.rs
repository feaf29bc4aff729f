//! PLACEHOLDER until codegen emits this file. API contract for the runtime:
#![no_std]

/// A continuous-time optimal control problem with its Hamiltonian derivatives.
///
/// `NX` states, `NU` inputs, `NP` runtime parameters. All kernels are associated
/// functions (the model is a zero-sized type), so a solver generic over `M: OcpModel`
/// calls `M::hx(...)` with no dynamic dispatch.
pub trait OcpModel<const NX: usize, const NU: usize, const NP: usize> {
    /// Model name as exported by the derivations.
    const NAME: &'static str;
    /// State equation: `dx = f(x, u, p)`.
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
    /// Fused `f`, `H_x`, `H_u` of one stage (they share most subexpressions).
    fn stage(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        dx: &mut [f64; NX],
        hx: &mut [f64; NX],
        hu: &mut [f64; NU],
    );
}
