//! Single shooting: the optimality residual `F(U, x, t)` by one forward sweep of the states
//! (`x_{i+1} = x_i + f(x_i, u_i) dtau`) and one backward sweep of the costates
//! (`lambda_N = F_x(x_N)`, `lambda_i = lambda_{i+1} + H_x dtau`, `F_i = H_u(x_i, u_i,
//! lambda_{i+1})`), the discretised cost whose gradient that residual is, and the
//! finite-difference Jacobian products built on it.
//!
//! The costate recursion is exactly the adjoint of the Euler map, so `F` is the gradient of
//! the discretised cost `J(U) = sum_i l(x_i, u_i) dtau + F(x_N)` divided by `dtau`: the
//! initial solve can minimise `J` with `F` as its gradient and differences of `F` as its
//! Hessian products ([`merit`]).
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

/// The discretised cost of an input sequence, and the merit function the initial solve
/// minimises, evaluated from the states of a forward sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Merit {
    /// The merit `M(U)`, whose gradient is exactly `F` (see [`merit`]).
    pub(crate) value: f64,
    /// Sum of the magnitudes of the terms of `value`: its rounding error is a small multiple
    /// of `eps * scale`, so merit differences below that are noise.
    pub(crate) scale: f64,
    /// The discretised cost `J = sum_i l(x_i, u_i) dtau + F(x_N)` (at `dtau = 0`, `F(x_0)`).
    pub(crate) cost: f64,
}

/// Merit and cost of the inputs `u` from the states `xs` their forward sweep left (as
/// [`residual`] does, with `xs[0]` the initial state), all from the model's `l`, `terminal`
/// (and, at `dtau = 0`, `hamiltonian` and `phix`) kernels.
///
/// For `dtau > 0` the merit is `M = sum_i l(x_i, u_i) + (F(x_N) - F(x_0)) / dtau`, that is
/// `(J - F(x_0)) / dtau`: `F(x_0)` does not depend on `U`, so `M` has `J`'s minimisers and
/// the gradient `dJ/dU / dtau = F` exactly, and it stays of order one as the horizon
/// shrinks. At `dtau = 0` (the zero horizon that horizon growth starts from) that quotient
/// is replaced by its limit `F_x(x_0)^T f(x_0, u_i)` per stage, so `M = sum_i H(x_0, u_i,
/// F_x(x_0))`, whose gradient `H_u(x_0, u_i, F_x(x_0))` is again `F`.
pub(crate) fn merit<M, const NX: usize, const NU: usize, const NP: usize>(
    p: &[f64; NP],
    dtau: f64,
    u: &[[f64; NU]],
    xs: &[[f64; NX]],
) -> Merit
where
    M: OcpModel<NX, NU, NP>,
{
    let n = u.len();
    let (mut stage, mut scale) = (0.0, 0.0);
    if dtau == 0.0 {
        let mut lmd = [0.0; NX];
        M::phix(&xs[0], p, &mut lmd);
        for ui in u {
            let l = M::l(&xs[0], ui, p);
            let h = M::hamiltonian(&xs[0], ui, &lmd, p);
            stage += h;
            scale += l.abs() + (h - l).abs();
        }
        let initial = M::terminal(&xs[0], p);
        return Merit {
            value: stage,
            scale,
            cost: initial,
        };
    }
    for (xi, ui) in xs.iter().zip(u) {
        let l = M::l(xi, ui, p);
        stage += l;
        scale += l.abs();
    }
    let (initial, terminal) = (M::terminal(&xs[0], p), M::terminal(&xs[n], p));
    Merit {
        value: stage + (terminal - initial) / dtau,
        scale: scale + (terminal.abs() + initial.abs()) / dtau,
        cost: stage * dtau + terminal,
    }
}

/// `out = a + s d` as a product and a sum on every target: multiple shooting's defects
/// and terminal costate, the advance of its unknowns, and Newton's trial iterates. (Its
/// sweep's Euler steps are fused multiply-adds since the defect is added off the
/// recursion's critical path, `multiple::sweep`; fusing the two steps as they were, a
/// product and a sum each on that path, had made the update 28 % slower at native.)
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

/// `W -> [F(U + h W) - F(U - h W)] / (2 h)`, the central-difference `F_U W`: truncation
/// error `O(h^2)` instead of `O(h)` for two sweeps instead of one, for where the product's
/// accuracy matters more than its cost (the curvature check of the initial solution).
pub(crate) struct CentralDifference<'a, const NU: usize, S> {
    pub(crate) h: f64,
    pub(crate) u: &'a [[f64; NU]],
    pub(crate) u_pert: &'a mut [[f64; NU]],
    pub(crate) f_plus: &'a mut [[f64; NU]],
    pub(crate) f_minus: &'a mut [[f64; NU]],
    /// `(U, out) -> out = F(U)` with everything but the inputs fixed.
    pub(crate) sweep: S,
}

impl<const NU: usize, S> LinearOperator for CentralDifference<'_, NU, S>
where
    S: FnMut(&[[f64; NU]], &mut [[f64; NU]]),
{
    fn apply(&mut self, v: &[f64], out: &mut [f64]) {
        let u = self.u.as_flattened();
        add_scaled_slice(self.u_pert.as_flattened_mut(), u, v, self.h);
        (self.sweep)(self.u_pert, self.f_plus);
        add_scaled_slice(self.u_pert.as_flattened_mut(), u, v, -self.h);
        (self.sweep)(self.u_pert, self.f_minus);
        difference(
            out,
            self.f_plus.as_flattened(),
            self.f_minus.as_flattened(),
            0.5 / self.h,
        );
    }
}
