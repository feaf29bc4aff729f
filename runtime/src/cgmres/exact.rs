//! Exact Jacobian products: tangent (forward-mode) sweeps through the model's generated
//! `f_jvp`, `costate_jvp` and `phix_jvp` kernels ([`Products::Exact`](super::Products)).
//!
//! The single-shooting residual is a composition of the forward recursion
//! `x_{i+1} = x_i + dtau f(x_i, u_i)`, the terminal costate `lambda_N = F_x(x_N)`, the
//! backward recursion `lambda_i = lambda_{i+1} + dtau H_x(x_i, u_i, lambda_{i+1})` and
//! `F_i = H_u(x_i, u_i, lambda_{i+1})`. Its derivative along a direction `(dX, dU, ddtau)`
//! of the measured state, the inputs and the step length is the same composition
//! linearised about the sweep's trajectory (the tangent sweep):
//!
//! ```text
//! dx_0 = dX,         dx_{i+1} = dx_i + dtau df_i + ddtau f_i,     df_i = f_x dx_i + f_u du_i
//! dlmd_N = F_xx dx_N,   dlmd_i = dlmd_{i+1} + dtau dhx_i + ddtau hx_i
//! dF_i = dhu_i,         (dhx_i, dhu_i) = costate_jvp(x_i, u_i, lambda_{i+1}; dx_i, du_i, dlmd_{i+1})
//! ```
//!
//! The sweeps call `costate_jvp` in its stored-Hessian form, `costate_tangent` with the
//! stage's `H_zz` nonzeros from `hessian`, which the residual evaluation that fixes the
//! linearisation point stores: the second derivatives are formed once per update instead
//! of once per product.
//!
//! With `dX = 0`, `ddtau = 0` it is `F_U dU` to rounding, with no step to choose
//! ([`product`]); with `dX = xdot`, `ddtau = dtau'(t)` and `dU = 0` it is the continuation's
//! `F_x xdot + F_t` ([`affine`]). The tangent is linear in the direction, so one sweep along
//! `(xdot, dU0, dtau')` gives `F_x xdot + F_t + F_U dU0` for GMRES's warm start at once.
//!
//! Multiple shooting linearises about its unknowns `(X, Lambda)` instead of a sweep: the
//! condensed Jacobian is the same tangent sweep with the stored states and costates as the
//! linearisation point (the defect equations have identity leading terms, so eliminating
//! the state and costate rates is exactly this recursion), and the rates of the unknowns
//! that make the defects decay as `-zeta E` come from the same sweep with `-zeta E`
//! injected ([`Injection`]).

use pvfc_kernels::OcpModel;

use super::gmres::LinearOperator;
use super::vector::axpy;

/// The linearisation point of a tangent sweep: inputs, states `xs[0..=n]` and each stage's
/// stored Hessian nonzeros (`OcpModel::hessian` at `(x_i, u_i, lambda_{i+1})`, `NH` per
/// stage), which carry the costates' part.
#[derive(Clone, Copy)]
pub(crate) struct Base<'a, const NX: usize, const NU: usize, const NP: usize> {
    pub(crate) p: &'a [f64; NP],
    pub(crate) dtau: f64,
    pub(crate) u: &'a [[f64; NU]],
    pub(crate) xs: &'a [[f64; NX]],
    pub(crate) hzz: &'a [f64],
}

/// Stage `i`'s slice of the stored Hessian nonzeros.
#[inline(always)]
fn stage_hessian<M, const NX: usize, const NU: usize, const NP: usize>(
    hzz: &[f64],
    i: usize,
) -> &[f64]
where
    M: OcpModel<NX, NU, NP>,
{
    &hzz[i * M::NH..(i + 1) * M::NH]
}

/// `F(U, x0, dtau)` into `out` like [`single::residual`](super::single::residual), keeping
/// what the tangent sweeps need: the states `xs[0..=n]`, each stage's `f` and `H_x` (the
/// derivative of the Euler steps with respect to `dtau`) and its Hessian nonzeros in `hzz`
/// (`NH` per stage).
#[allow(clippy::too_many_arguments)]
pub(crate) fn primal<M, const NX: usize, const NU: usize, const NP: usize>(
    p: &[f64; NP],
    x0: &[f64; NX],
    dtau: f64,
    u: &[[f64; NU]],
    xs: &mut [[f64; NX]],
    fs: &mut [[f64; NX]],
    hxs: &mut [[f64; NX]],
    hzz: &mut [f64],
    out: &mut [[f64; NU]],
) where
    M: OcpModel<NX, NU, NP>,
{
    let n = u.len();
    let mut dx = [0.0; NX];
    let mut hx = [0.0; NX];
    // Running values in locals, as in the residual sweep (no store-to-load forward on the
    // recursions' critical paths).
    let mut x = *x0;
    xs[0] = x;
    for i in 0..n {
        M::f(&x, &u[i], p, &mut dx);
        fs[i] = dx;
        axpy(dtau, &dx, &mut x);
        xs[i + 1] = x;
    }
    let mut lmd = [0.0; NX];
    M::phix(&x, p, &mut lmd);
    for i in (0..n).rev() {
        M::costate(&xs[i], &u[i], &lmd, p, &mut hx, &mut out[i]);
        M::hessian(&xs[i], &u[i], &lmd, p, &mut hzz[i * M::NH..(i + 1) * M::NH]);
        hxs[i] = hx;
        axpy(dtau, &hx, &mut lmd);
    }
}

/// `out = F_U du` at `base`: the tangent sweep with `dX = 0`, `ddtau = 0`. `dxs` (n + 1
/// states) is scratch.
pub(crate) fn product<M, const NX: usize, const NU: usize, const NP: usize>(
    base: &Base<'_, NX, NU, NP>,
    du: &[[f64; NU]],
    dxs: &mut [[f64; NX]],
    out: &mut [[f64; NU]],
) where
    M: OcpModel<NX, NU, NP>,
{
    let Base {
        p,
        dtau,
        u,
        xs,
        hzz,
    } = *base;
    let n = u.len();
    let mut df = [0.0; NX];
    let mut dhx = [0.0; NX];
    let mut dx = [0.0; NX];
    dxs[0] = dx;
    for i in 0..n {
        M::f_jvp(&xs[i], &u[i], p, &dx, &du[i], &mut df);
        axpy(dtau, &df, &mut dx);
        dxs[i + 1] = dx;
    }
    let mut dlmd = [0.0; NX];
    M::phix_jvp(&xs[n], p, &dx, &mut dlmd);
    for i in (0..n).rev() {
        M::costate_tangent(
            &xs[i],
            &u[i],
            p,
            stage_hessian::<M, NX, NU, NP>(hzz, i),
            &dxs[i],
            &du[i],
            &dlmd,
            &mut dhx,
            &mut out[i],
        );
        axpy(dtau, &dhx, &mut dlmd);
    }
}

/// Defect rates added to a tangent sweep (multiple shooting): `scale * ex[i + 1]` to
/// `dx_{i+1}`, `scale * el[i]` to `dlmd_i` for `i >= 1`.
pub(crate) struct Injection<'a, const NX: usize> {
    pub(crate) ex: &'a [[f64; NX]],
    pub(crate) el: &'a [[f64; NX]],
    pub(crate) scale: f64,
}

/// The general tangent sweep at `base` along `(dx0, du, ddtau)` with each stage's `f` and
/// `H_x` in `fs`, `hxs` (the `ddtau` terms) and, for multiple shooting, the defect rates
/// `inject`: `dF` into `out`, the state tangents into `dxs` (n + 1) and, when given, the
/// costate tangents `dlmd_1 ..= dlmd_n` into `dlmds[1..=n]`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn affine<M, const NX: usize, const NU: usize, const NP: usize>(
    base: &Base<'_, NX, NU, NP>,
    dx0: &[f64; NX],
    du: &[[f64; NU]],
    ddtau: f64,
    fs: &[[f64; NX]],
    hxs: &[[f64; NX]],
    inject: Option<&Injection<'_, NX>>,
    dxs: &mut [[f64; NX]],
    mut dlmds: Option<&mut [[f64; NX]]>,
    out: &mut [[f64; NU]],
) where
    M: OcpModel<NX, NU, NP>,
{
    let Base {
        p,
        dtau,
        u,
        xs,
        hzz,
    } = *base;
    let n = u.len();
    let mut df = [0.0; NX];
    let mut dhx = [0.0; NX];
    let mut dx = *dx0;
    dxs[0] = dx;
    for i in 0..n {
        M::f_jvp(&xs[i], &u[i], p, &dx, &du[i], &mut df);
        axpy(ddtau, &fs[i], &mut dx);
        if let Some(e) = inject {
            axpy(e.scale, &e.ex[i + 1], &mut dx);
        }
        axpy(dtau, &df, &mut dx);
        dxs[i + 1] = dx;
    }
    let mut dlmd = [0.0; NX];
    M::phix_jvp(&xs[n], p, &dx, &mut dlmd);
    if let Some(e) = inject {
        axpy(e.scale, &e.el[n], &mut dlmd);
    }
    if let Some(d) = dlmds.as_deref_mut() {
        d[n] = dlmd;
    }
    for i in (0..n).rev() {
        M::costate_tangent(
            &xs[i],
            &u[i],
            p,
            stage_hessian::<M, NX, NU, NP>(hzz, i),
            &dxs[i],
            &du[i],
            &dlmd,
            &mut dhx,
            &mut out[i],
        );
        if i >= 1 {
            axpy(ddtau, &hxs[i], &mut dlmd);
            if let Some(e) = inject {
                axpy(e.scale, &e.el[i], &mut dlmd);
            }
            axpy(dtau, &dhx, &mut dlmd);
            if let Some(d) = dlmds.as_deref_mut() {
                d[i] = dlmd;
            }
        }
    }
}

/// `W -> F_U W` exactly, by [`product`] at a fixed linearisation point.
pub(crate) struct Tangent<'a, M, const NX: usize, const NU: usize, const NP: usize> {
    pub(crate) base: Base<'a, NX, NU, NP>,
    /// Scratch for the state tangents (n + 1).
    pub(crate) dxs: &'a mut [[f64; NX]],
    pub(crate) model: core::marker::PhantomData<fn() -> M>,
}

impl<M, const NX: usize, const NU: usize, const NP: usize> LinearOperator
    for Tangent<'_, M, NX, NU, NP>
where
    M: OcpModel<NX, NU, NP>,
{
    fn apply(&mut self, v: &[f64], out: &mut [f64]) {
        let (du, _) = v.as_chunks::<NU>();
        let (out, _) = out.as_chunks_mut::<NU>();
        product::<M, NX, NU, NP>(&self.base, du, self.dxs, out);
    }
}
