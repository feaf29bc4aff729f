//! Multiple shooting with condensing, after Shimizu, Ohtsuka and Diehl (Int. J. Robust
//! Nonlinear Control 19(8), 2009) and the multiple-shooting C/GMRES of autogenu.
//!
//! Unknowns are `U`, the states `X = (x_1 .. x_N)` and the costates `Lambda = (l_1 .. l_N)`.
//! Besides `F_i = H_u(x_i, u_i, l_{i+1})` (with `x_0` the measured state) there are defects
//!
//! ```text
//! ex_{i+1} = x_{i+1} - x_i - f(x_i, u_i) dtau                 i = 0 .. N-1
//! el_i     = l_i - l_{i+1} - H_x(x_i, u_i, l_{i+1}) dtau      i = 1 .. N-1
//! el_N     = l_N - F_x(x_N)
//! ```
//!
//! Evaluating all of them at the unknowns is one fused `stage` call per stage, with no
//! dependence between stages ([`defects`]). The defects are made to decay like the
//! optimality residual, `d(e)/dt = -zeta e`. Because the defect equations have an identity
//! leading term in `x_{i+1}` and `l_i`, the states and costates that produce a prescribed
//! defect `E` for given inputs follow from one sweep ([`sweep`]): states forward, costates
//! backward, with `E` added at each stage. That eliminates `X` and `Lambda` (condensing), so
//! GMRES runs over `U` only, on the map `W -> [F~(U + h W) - F~(U)] / h` where `F~` is the
//! optimality residual after a sweep injecting `(1 - h zeta) E`. Single shooting is the
//! special case `E = 0`.

use pvfc_kernels::OcpModel;

use super::single::add_scaled;
use super::vector::axpy;

/// Each stage's `f`, `H_x` and Hessian nonzeros at the unknowns, kept by the defect pass
/// for the exact products.
pub(crate) type Keep<'a, const NX: usize> =
    (&'a mut [[f64; NX]], &'a mut [[f64; NX]], &'a mut [f64]);

/// Optimality residual `F` and defects `ex`, `el` (index 0 of each is set to zero) at the
/// unknowns `xs[1..=n]`, `lmds[1..=n]`; `xs[0]` is ignored in favour of `x0`. With `keep`,
/// each stage's `f`, `H_x` and Hessian nonzeros are also stored there (the exact products'
/// `dtau` terms and second derivatives).
#[allow(clippy::too_many_arguments)]
pub(crate) fn defects<M, const NX: usize, const NU: usize, const NP: usize>(
    p: &[f64; NP],
    x0: &[f64; NX],
    dtau: f64,
    u: &[[f64; NU]],
    xs: &[[f64; NX]],
    lmds: &[[f64; NX]],
    ex: &mut [[f64; NX]],
    el: &mut [[f64; NX]],
    out: &mut [[f64; NU]],
    mut keep: Option<Keep<'_, NX>>,
) where
    M: OcpModel<NX, NU, NP>,
{
    let n = u.len();
    let mut dx = [0.0; NX];
    let mut hx = [0.0; NX];
    ex[0] = [0.0; NX];
    el[0] = [0.0; NX];
    for i in 0..n {
        let xi = if i == 0 { x0 } else { &xs[i] };
        M::stage(xi, &u[i], &lmds[i + 1], p, &mut dx, &mut hx, &mut out[i]);
        if let Some((fs, hxs, hzz)) = keep.as_mut() {
            fs[i] = dx;
            hxs[i] = hx;
            M::hessian(
                xi,
                &u[i],
                &lmds[i + 1],
                p,
                &mut hzz[i * M::NH..(i + 1) * M::NH],
            );
        }
        let mut pred = [0.0; NX];
        add_scaled(&mut pred, xi, &dx, dtau);
        add_scaled(&mut ex[i + 1], &xs[i + 1], &pred, -1.0);
        if i >= 1 {
            add_scaled(&mut pred, &lmds[i + 1], &hx, dtau);
            add_scaled(&mut el[i], &lmds[i], &pred, -1.0);
        }
    }
    let mut phix = [0.0; NX];
    M::phix(&xs[n], p, &mut phix);
    add_scaled(&mut el[n], &lmds[n], &phix, -1.0);
}

/// States and costates whose defects are `scale * (ex, el)` for inputs `u` and initial state
/// `x0`, into `xs` and (when given) `lmds`, with the resulting optimality residual in `out`.
/// The residual alone (GMRES's products, the base of the differences) needs no costates:
/// not storing them saves the stores, as in single shooting's sweep.
#[allow(clippy::too_many_arguments)]
pub(crate) fn sweep<M, const NX: usize, const NU: usize, const NP: usize>(
    p: &[f64; NP],
    x0: &[f64; NX],
    dtau: f64,
    u: &[[f64; NU]],
    ex: &[[f64; NX]],
    el: &[[f64; NX]],
    scale: f64,
    xs: &mut [[f64; NX]],
    mut lmds: Option<&mut [[f64; NX]]>,
    out: &mut [[f64; NU]],
) where
    M: OcpModel<NX, NU, NP>,
{
    let n = u.len();
    let mut dx = [0.0; NX];
    let mut hx = [0.0; NX];
    // Running values in locals, as in the single-shooting sweep (no store-to-load forward
    // on the recursion's critical path).
    //
    // The defect is added to the running value before the Euler step, `x_{i+1} = (x_i +
    // scale ex_{i+1}) + dtau f_i` as one fused multiply-add on the value that does not
    // wait for `f_i`: the recursion's critical path is then `f` and one multiply-add, as in
    // single shooting, instead of `f`, a product and two sums.
    let mut x = *x0;
    xs[0] = x;
    for i in 0..n {
        M::f(&x, &u[i], p, &mut dx);
        axpy(scale, &ex[i + 1], &mut x);
        axpy(dtau, &dx, &mut x);
        xs[i + 1] = x;
    }
    let mut phix = [0.0; NX];
    M::phix(&x, p, &mut phix);
    let mut lmd = [0.0; NX];
    add_scaled(&mut lmd, &phix, &el[n], scale);
    if let Some(l) = lmds.as_deref_mut() {
        l[n] = lmd;
    }
    for i in (0..n).rev() {
        M::costate(&xs[i], &u[i], &lmd, p, &mut hx, &mut out[i]);
        if i >= 1 {
            axpy(scale, &el[i], &mut lmd);
            axpy(dtau, &hx, &mut lmd);
            if let Some(l) = lmds.as_deref_mut() {
                l[i] = lmd;
            }
        }
    }
}
