//! Single shooting (SPEC section 4): the optimality residual `F(U, x, t)` by one forward
//! sweep of the states and one backward sweep of the costates, and the forward-difference
//! Jacobian product built on it.
//!
//! The backward sweep calls the model's fused `costate` kernel, which returns `H_x` and
//! `H_u` of a stage together (they share most subexpressions) without `f`: the forward
//! sweep has already evaluated `f` at every stage, and recomputing it there (74 of the
//! fused `stage` kernel's 326 flops) is work the compiler can only partly discard.

use pvfc_kernels::OcpModel;

use super::gmres::LinearOperator;
use super::vector::axpy;

/// `F(U, x0, dtau)` into `out`, leaving the predicted states (`n + 1`) in `xs`.
///
/// The running state and costate live in locals and are only copied out: read back from
/// the trajectory buffers, every stage would wait for a store-to-load forward on the
/// sweep's critical path (measured: about 15 % of the forward sweep's time). The costates
/// are not stored at all, as nothing reads them (multiple shooting, which needs them,
/// has its own sweep); that saves, measured with fused multiply-adds at native, about 7 %
/// of an update at N = 10 and 8 % at N = 200.
pub(crate) fn residual<M, const NX: usize, const NU: usize, const NP: usize>(
    p: &[f64; NP],
    x0: &[f64; NX],
    dtau: f64,
    u: &[[f64; NU]],
    xs: &mut [[f64; NX]],
    out: &mut [[f64; NU]],
) where
    M: OcpModel<NX, NU, NP>,
{
    let n = u.len();
    let mut dx = [0.0; NX];
    let mut hx = [0.0; NX];
    let mut x = *x0;
    xs[0] = x;
    for (ui, next) in u.iter().zip(&mut xs[1..]) {
        M::f(&x, ui, p, &mut dx);
        axpy(dtau, &dx, &mut x);
        *next = x;
    }
    let mut lmd = [0.0; NX];
    M::phix(&x, p, &mut lmd);
    for i in (0..n).rev() {
        M::costate(&xs[i], &u[i], &lmd, p, &mut hx, &mut out[i]);
        axpy(dtau, &hx, &mut lmd);
    }
}

/// `out = a + s d` as a product and a sum on every target: multiple shooting's Euler steps
/// (fused multiply-adds there made its update 28 % slower at native, BENCHMARKS.md) and
/// Newton's trial iterates.
#[inline]
pub(crate) fn add_scaled<const K: usize>(out: &mut [f64; K], a: &[f64; K], d: &[f64; K], s: f64) {
    for ((o, ai), di) in out.iter_mut().zip(a).zip(d) {
        *o = ai + s * di;
    }
}

/// `out = a + s d` on whole sequences. The Jacobian products reach their buffers through
/// `self`, where LLVM cannot see that they do not overlap and leaves the loop scalar; as
/// function arguments the slices are known not to alias, and the loop vectorises.
#[inline]
pub(crate) fn add_scaled_slice(out: &mut [f64], a: &[f64], d: &[f64], s: f64) {
    for ((o, ai), di) in out.iter_mut().zip(a).zip(d) {
        *o = pvfc_kernels::math::mul_add(s, *di, *ai);
    }
}

/// `out = (a - b) * inv_h`, the forward difference of two residuals (vectorised for the
/// reason given at [`add_scaled_slice`]).
#[inline]
pub(crate) fn difference(out: &mut [f64], a: &[f64], b: &[f64], inv_h: f64) {
    for ((o, ai), bi) in out.iter_mut().zip(a).zip(b) {
        *o = (ai - bi) * inv_h;
    }
}

/// `W -> [F(U + h W) - F(U)] / h`, the matrix-free `F_U W` of any residual sweep: single
/// shooting's `F(U, x0, dtau)` ([`residual`]) or multiple shooting's condensed `F~(U)`.
pub(crate) struct ForwardDifference<'a, const NU: usize, S> {
    pub(crate) h: f64,
    pub(crate) u: &'a [[f64; NU]],
    /// `F(U)`, computed once by the caller.
    pub(crate) f_base: &'a [[f64; NU]],
    pub(crate) u_pert: &'a mut [[f64; NU]],
    pub(crate) f_pert: &'a mut [[f64; NU]],
    /// `(U, out) -> out = F(U)` with everything but the inputs fixed.
    pub(crate) sweep: S,
}

impl<const NU: usize, S> LinearOperator for ForwardDifference<'_, NU, S>
where
    S: FnMut(&[[f64; NU]], &mut [[f64; NU]]),
{
    fn apply(&mut self, v: &[f64], out: &mut [f64]) {
        add_scaled_slice(
            self.u_pert.as_flattened_mut(),
            self.u.as_flattened(),
            v,
            self.h,
        );
        (self.sweep)(self.u_pert, self.f_pert);
        difference(
            out,
            self.f_pert.as_flattened(),
            self.f_base.as_flattened(),
            1.0 / self.h,
        );
    }
}
