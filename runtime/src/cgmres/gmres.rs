//! Matrix-free GMRES with a workspace allocated once.
//!
//! The operator is only available as a function (a forward-difference Jacobian product), so
//! GMRES is the natural Krylov method: it needs products only, no transpose, and minimises the
//! residual over the Krylov space, so a truncated run (the continuation uses a fixed small
//! `kmax`) still returns the best step it has seen.
//!
//! Breakdown is the normal end of a converged closed loop: at the equilibrium the right-hand
//! side is exactly zero, and near it Krylov vectors underflow. Norms are therefore computed
//! with scaling (no underflow to zero of a nonzero vector), a zero initial residual returns at
//! once, and a new direction that vanishes (happy breakdown) or a singular Hessenberg column
//! ends the iteration with the least-squares solution over the directions already found,
//! never with a division by zero.

use alloc::vec::Vec;

use super::buffer::filled;
use super::error::SolverError;
use super::vector::{axpy_dot, axpy_sq, combine, dot, norm, norm_from_sq, unscale};

/// A linear map given only through its action on a vector.
pub(crate) trait LinearOperator {
    /// Writes `A v` into `out` (both of the solver's dimension).
    fn apply(&mut self, v: &[f64], out: &mut [f64]);
}

/// Outcome of one GMRES run.
#[derive(Debug, Clone, Copy)]
pub(crate) struct GmresReport {
    /// Residual `|b - A x|` as estimated by the Givens recurrence.
    pub residual: f64,
    /// Krylov directions used.
    pub iterations: usize,
}

/// When GMRES stops adding directions before its limit: once the residual estimate is at
/// most `absolute`, or at most `relative` times the norm of the initial residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Stop {
    pub(crate) absolute: f64,
    pub(crate) relative: f64,
}

impl Stop {
    /// Every direction up to the limit (unless GMRES breaks down).
    #[cfg(test)]
    pub(crate) const NEVER: Self = Self::absolute(0.0);

    /// Stop at a residual of `tol`.
    pub(crate) const fn absolute(tol: f64) -> Self {
        Self {
            absolute: tol,
            relative: 0.0,
        }
    }

    /// Stop once the residual has fallen by the factor `rtol`.
    pub(crate) const fn relative(rtol: f64) -> Self {
        Self {
            absolute: 0.0,
            relative: rtol,
        }
    }
}

/// Alignment in elements of every Krylov vector: 64 bytes, a cache line.
const ALIGN: usize = 8;

/// Preallocated GMRES workspace for a fixed dimension and maximal Krylov dimension.
#[derive(Debug)]
pub(crate) struct Gmres {
    dim: usize,
    kmax: usize,
    /// Krylov basis, `kmax + 1` vectors of length `dim`, stored one after another every
    /// `stride` elements from `basis[offset]`; the operator writes each new direction
    /// straight into its slot and Gram-Schmidt works on it in place, so no vector is ever
    /// copied. Every vector starts on a cache line (`offset` and `stride` are chosen for
    /// that): where the allocator happened to put the basis 16 bytes off a line, every
    /// other 32-byte load of Gram-Schmidt's passes straddled two lines, and the update at
    /// N = 200 took 121 us instead of 107 us at target-cpu=native, by the binary's
    /// allocation pattern alone (BENCHMARKS.md).
    basis: Vec<f64>,
    offset: usize,
    stride: usize,
    /// Hessenberg matrix, column `j` at `j * (kmax + 1)`.
    hess: Vec<f64>,
    cs: Vec<f64>,
    sn: Vec<f64>,
    g: Vec<f64>,
    y: Vec<f64>,
}

impl Gmres {
    /// Workspace for vectors of length `dim` and at most `kmax` directions (`kmax` is capped
    /// at `dim`: an exact solve never needs more).
    pub(crate) fn new(dim: usize, kmax: usize) -> Result<Self, SolverError> {
        let kmax = kmax.min(dim).max(1);
        let stride = dim.next_multiple_of(ALIGN);
        let basis = filled((kmax + 1) * stride + ALIGN - 1, 0.0)?;
        Ok(Self {
            dim,
            kmax,
            offset: aligned_offset(&basis),
            stride,
            basis,
            hess: filled((kmax + 1) * kmax, 0.0)?,
            cs: filled(kmax, 0.0)?,
            sn: filled(kmax, 0.0)?,
            g: filled(kmax + 1, 0.0)?,
            y: filled(kmax, 0.0)?,
        })
    }

    /// The aligned basis slots, `kmax + 1` of `stride` elements.
    fn slots(&mut self) -> &mut [f64] {
        let len = (self.kmax + 1) * self.stride;
        &mut self.basis[self.offset..self.offset + len]
    }

    /// Improves `x` towards `A x = b` with at most `k` directions (capped at the workspace's
    /// `kmax`), starting from the given `x` (warm start), stopping early once the residual
    /// estimate is `<= tol` ([`Stop`]).
    pub(crate) fn solve<A: LinearOperator>(
        &mut self,
        op: &mut A,
        b: &[f64],
        x: &mut [f64],
        k: usize,
        tol: Stop,
    ) -> GmresReport {
        // r0 = b - A x, skipping the product for a zero start (A 0 = 0 exactly).
        let dim = self.dim;
        let (v0, _) = self.slots().split_at_mut(dim);
        if x.iter().all(|&xi| xi == 0.0) {
            v0.copy_from_slice(b);
        } else {
            op.apply(x, v0);
            for (v, &bi) in v0.iter_mut().zip(b) {
                *v = bi - *v;
            }
        }
        self.iterate(op, x, k, tol)
    }

    /// Like [`solve`](Self::solve), but the caller writes the initial residual `b - A x`
    /// itself (into the slice `r0` is given): when the residual can be formed from
    /// evaluations the caller needs anyway, that saves the product `A x`. Adds the
    /// correction to `x`.
    pub(crate) fn solve_from_residual<A: LinearOperator>(
        &mut self,
        op: &mut A,
        r0: impl FnOnce(&mut [f64]),
        x: &mut [f64],
        k: usize,
        tol: Stop,
    ) -> GmresReport {
        let dim = self.dim;
        r0(&mut self.slots()[..dim]);
        self.iterate(op, x, k, tol)
    }

    /// The Arnoldi iteration from the initial residual in the first basis slot.
    fn iterate<A: LinearOperator>(
        &mut self,
        op: &mut A,
        x: &mut [f64],
        k: usize,
        tol: Stop,
    ) -> GmresReport {
        let dim = self.dim;
        let kmax = self.kmax;
        let k = k.min(kmax);
        let ld = kmax + 1;
        let st = self.stride;
        let basis_len = (kmax + 1) * st;
        let basis = &mut self.basis[self.offset..self.offset + basis_len];
        let (v0, _) = basis.split_at_mut(dim);
        let beta = norm(v0);
        if beta.is_nan() || beta <= tol.absolute || beta == 0.0 {
            // Converged already, or non-finite: the caller checks the residual.
            return GmresReport {
                residual: beta,
                iterations: 0,
            };
        }
        // Divide rather than multiply by the reciprocal: 1/beta overflows for subnormal beta.
        unscale(v0, beta);
        let stop_at = tol.absolute.max(tol.relative * beta);
        self.g.iter_mut().for_each(|gi| *gi = 0.0);
        self.g[0] = beta;

        let mut m = 0;
        for j in 0..k {
            let (done, rest) = basis.split_at_mut((j + 1) * st);
            let w = &mut rest[..dim];
            op.apply(&done[j * st..j * st + dim], w);
            let col = &mut self.hess[j * ld..(j + 1) * ld];
            // Modified Gram-Schmidt against v_0..v_j, one pass over w per basis vector: each
            // pass subtracts the projection on v_i and already takes the dot product with
            // v_{i+1} (or w's squared norm after the last one) from the updated values. The
            // arithmetic is exactly that of separate axpy and dot passes, with one pass over
            // w per basis vector instead of two.
            let mut d = dot(w, &done[..dim]);
            let mut sq_next = 0.0;
            for i in 0..=j {
                col[i] = d;
                let vi = &done[i * st..i * st + dim];
                if i < j {
                    let next = &done[(i + 1) * st..(i + 1) * st + dim];
                    d = axpy_dot(-d, vi, w, next);
                } else {
                    sq_next = axpy_sq(-d, vi, w);
                }
            }
            let h_next = norm_from_sq(sq_next, w);
            col[j + 1] = h_next;
            // |A v_j| for the breakdown test, by Pythagoras on the orthonormal basis rather
            // than by another pass over A v_j: A v_j = sum_i h_ij v_i + h_next v_{j+1}.
            let norm_w = norm(&col[..j + 2]);
            // Previous rotations, then a new one annihilating the subdiagonal.
            for i in 0..j {
                let (c, s) = (self.cs[i], self.sn[i]);
                let (a, bb) = (col[i], col[i + 1]);
                col[i] = c * a + s * bb;
                col[i + 1] = -s * a + c * bb;
            }
            let (a, bb) = (col[j], col[j + 1]);
            // sqrt(a^2 + b^2) guarded against over- and underflow, without the library
            // hypot's slow path (about 20 ns per call, a few percent of an update at N = 10).
            let r = norm_from_sq(a * a + bb * bb, &[a, bb]);
            if r == 0.0 {
                // The new column lies in the span of the previous ones: the operator is
                // singular on the Krylov space; keep the solution over v_0..v_{j-1}.
                break;
            }
            let (c, s) = (a / r, bb / r);
            self.cs[j] = c;
            self.sn[j] = s;
            col[j] = r;
            col[j + 1] = 0.0;
            self.g[j + 1] = -s * self.g[j];
            self.g[j] *= c;
            m = j + 1;
            let breakdown = h_next.is_nan() || h_next <= f64::EPSILON * norm_w;
            if breakdown || self.g[j + 1].abs() <= stop_at {
                break;
            }
            unscale(w, h_next);
        }

        // Back substitution R y = g on the m x m upper triangle.
        for i in (0..m).rev() {
            let mut acc = self.g[i];
            for l in i + 1..m {
                acc -= self.hess[l * ld + i] * self.y[l];
            }
            self.y[i] = acc / self.hess[i * ld + i];
        }
        combine(&self.y[..m], basis, st, x);
        GmresReport {
            residual: self.g[m].abs(),
            iterations: m,
        }
    }
}

/// The index of the first element of `v` on a cache line. Only an address is read (no
/// pointer is formed from it), so this is safe code; a clone re-aligns its own copy.
fn aligned_offset(v: &[f64]) -> usize {
    let misalign = (v.as_ptr() as usize / core::mem::size_of::<f64>()) % ALIGN;
    (ALIGN - misalign) % ALIGN
}

impl Clone for Gmres {
    fn clone(&self) -> Self {
        let mut basis = self.basis.clone();
        let offset = aligned_offset(&basis);
        let len = (self.kmax + 1) * self.stride;
        basis.copy_within(self.offset..self.offset + len, offset);
        Self {
            dim: self.dim,
            kmax: self.kmax,
            basis,
            offset,
            stride: self.stride,
            hess: self.hess.clone(),
            cs: self.cs.clone(),
            sn: self.sn.clone(),
            g: self.g.clone(),
            y: self.y.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

    /// A dense matrix as an operator, for checking GMRES against known solutions.
    struct Dense<'a> {
        a: &'a [f64],
        n: usize,
    }

    impl LinearOperator for Dense<'_> {
        fn apply(&mut self, v: &[f64], out: &mut [f64]) {
            for (i, o) in out.iter_mut().enumerate() {
                *o = dot(&self.a[i * self.n..(i + 1) * self.n], v);
            }
        }
    }

    #[test]
    fn solves_nonsymmetric_system_exactly_with_full_krylov_space() {
        let a = [4.0, 1.0, 0.0, -2.0, 3.0, 1.0, 0.5, 0.0, 2.0];
        let x_true = [1.0, -2.0, 0.5];
        let mut b = [0.0; 3];
        Dense { a: &a, n: 3 }.apply(&x_true, &mut b);
        let mut gm = Gmres::new(3, 3).unwrap();
        let mut x = [0.0; 3];
        let rep = gm.solve(&mut Dense { a: &a, n: 3 }, &b, &mut x, 3, Stop::NEVER);
        // A well-conditioned 3x3 system: GMRES in 3 steps is a direct solve, exact to
        // a few rounding errors of entries of size ~4.
        for (xi, ti) in x.iter().zip(&x_true) {
            assert!((xi - ti).abs() < 1e-14, "{x:?}");
        }
        assert!(rep.residual < 1e-14);
    }

    #[test]
    fn caller_formed_residual_continues_a_warm_start_like_solve() {
        // The same system from a nonzero start: solve() forms b - A x0 itself,
        // solve_from_residual() is handed it; both must add the same correction to x0.
        let a = [4.0, 1.0, 0.0, -2.0, 3.0, 1.0, 0.5, 0.0, 2.0];
        let b = [1.0, 2.0, 3.0];
        let x0 = [0.3, -0.1, 0.2];
        let mut r0 = [0.0; 3];
        Dense { a: &a, n: 3 }.apply(&x0, &mut r0);
        r0.iter_mut().zip(&b).for_each(|(r, bi)| *r = bi - *r);
        let (mut x_solve, mut x_from) = (x0, x0);
        let mut gm = Gmres::new(3, 3).unwrap();
        gm.solve(&mut Dense { a: &a, n: 3 }, &b, &mut x_solve, 2, Stop::NEVER);
        let rep = gm.solve_from_residual(
            &mut Dense { a: &a, n: 3 },
            |v0| v0.copy_from_slice(&r0),
            &mut x_from,
            2,
            Stop::NEVER,
        );
        // The residual was formed with solve()'s own arithmetic, so the results are equal
        // to the bit.
        assert_eq!(x_solve, x_from);
        assert_eq!(rep.iterations, 2);
        assert!(x_from != x0);
    }

    #[test]
    fn basis_vectors_start_on_cache_lines_also_in_a_clone() {
        // An odd dimension (vectors padded to the stride), and a clone whose allocation the
        // allocator places anew: both align every slot, and solve alike to the bit.
        let a = [4.0, 1.0, 0.0, -2.0, 3.0, 1.0, 0.5, 0.0, 2.0];
        let b = [1.0, 2.0, 3.0];
        let mut gm = Gmres::new(3, 3).unwrap();
        let twin = gm.clone();
        for g in [&gm, &twin] {
            let first = g.basis[g.offset..].as_ptr() as usize;
            assert_eq!(first % 64, 0);
            assert_eq!((g.stride * 8) % 64, 0);
        }
        let (mut x1, mut x2) = ([0.0; 3], [0.0; 3]);
        gm.solve(&mut Dense { a: &a, n: 3 }, &b, &mut x1, 3, Stop::NEVER);
        let mut twin = twin;
        twin.solve(&mut Dense { a: &a, n: 3 }, &b, &mut x2, 3, Stop::NEVER);
        assert_eq!(x1, x2);
        let again = gm.clone();
        assert_eq!(
            again.basis[again.offset..again.offset + 3],
            gm.basis[gm.offset..gm.offset + 3]
        );
    }

    #[test]
    fn zero_rhs_and_zero_start_return_zero_without_nan() {
        let a = [1.0, 0.0, 0.0, 1.0];
        let mut gm = Gmres::new(2, 2).unwrap();
        let mut x = [0.0; 2];
        let rep = gm.solve(
            &mut Dense { a: &a, n: 2 },
            &[0.0; 2],
            &mut x,
            2,
            Stop::NEVER,
        );
        assert_eq!(x, [0.0; 2]);
        assert_eq!(rep.iterations, 0);
        assert_eq!(rep.residual, 0.0);
    }

    #[test]
    fn happy_breakdown_on_invariant_subspace_is_exact() {
        // b is an eigenvector: the Krylov space is one-dimensional, the second direction
        // vanishes exactly, and GMRES must stop with the exact solution, not divide by zero.
        let a = [2.0, 0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0, 5.0];
        let b = [0.0, 6.0, 0.0];
        let mut gm = Gmres::new(3, 3).unwrap();
        let mut x = [0.0; 3];
        let rep = gm.solve(&mut Dense { a: &a, n: 3 }, &b, &mut x, 3, Stop::NEVER);
        assert_eq!(rep.iterations, 1);
        assert_eq!(x, [0.0, 2.0, 0.0]);
    }

    #[test]
    fn singular_operator_gives_finite_least_squares_step() {
        let a = [0.0; 4];
        let mut gm = Gmres::new(2, 2).unwrap();
        let mut x = [0.0; 2];
        let rep = gm.solve(
            &mut Dense { a: &a, n: 2 },
            &[1.0, 1.0],
            &mut x,
            2,
            Stop::NEVER,
        );
        assert_eq!(x, [0.0, 0.0]);
        assert_eq!(rep.iterations, 0);
        assert_eq!(rep.residual, 2f64.sqrt());
    }
    #[test]
    fn relative_stop_ends_at_the_first_direction_that_meets_it() {
        // A nonsymmetric 12 x 12 system whose spectrum lies in three clusters (diagonal 1, 2
        // and 3, and a small coupling), on which GMRES falls fast but not at once.
        let n = 12;
        let a: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                if i == j {
                    (1 + i % 3) as f64
                } else {
                    0.01 * ((3 * i + 7 * j) % 5) as f64 - 0.02
                }
            })
            .collect();
        let b: Vec<f64> = (0..n).map(|i| 1.0 + 0.3 * (i as f64).sin()).collect();
        let true_residual = |x: &[f64]| {
            let mut ax = vec![0.0; n];
            Dense { a: &a, n }.apply(x, &mut ax);
            norm(&ax.iter().zip(&b).map(|(p, q)| q - p).collect::<Vec<_>>())
        };
        let rtol = 1e-6;
        let mut gm = Gmres::new(n, n).unwrap();
        let mut x = vec![0.0; n];
        let rep = gm.solve(&mut Dense { a: &a, n }, &b, &mut x, n, Stop::relative(rtol));
        let m = rep.iterations;
        assert!(m > 3 && m < n - 2, "{rep:?}");
        // Stopped because the residual fell by rtol: the true one, formed here, agrees.
        let r0 = norm(&b);
        assert!(rep.residual <= rtol * r0, "{rep:?}");
        assert!(
            true_residual(&x) <= rtol * r0 * (1.0 + 1e-6),
            "{}",
            true_residual(&x)
        );
        // The same arithmetic as a run limited to m directions, and one direction fewer
        // would not have met the tolerance: it stopped at the first that does.
        let mut x_m = vec![0.0; n];
        gm.solve(&mut Dense { a: &a, n }, &b, &mut x_m, m, Stop::NEVER);
        assert_eq!(x, x_m);
        let mut x_less = vec![0.0; n];
        gm.solve(&mut Dense { a: &a, n }, &b, &mut x_less, m - 1, Stop::NEVER);
        assert!(true_residual(&x_less) > rtol * r0);
    }
}
