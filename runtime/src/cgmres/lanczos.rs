//! The smallest eigenvalue of the symmetric part of a matrix-free operator, by Lanczos with
//! full reorthogonalisation: the curvature check that tells a minimum of the horizon cost
//! from a saddle.
//!
//! The operator is `F_U` through finite differences, which is symmetric (a Hessian) up to
//! the differencing error. Each new direction is orthogonalised against every previous one,
//! twice (Gram-Schmidt applied twice keeps the basis orthogonal to rounding): for a
//! symmetric operator this is Lanczos without the loss of orthogonality (and the spurious
//! copies of converged eigenvalues) of the three-term recurrence, and for the slightly
//! nonsymmetric difference operator it is Arnoldi, so that the projection `Hk = V^T A V`
//! is exact for any operator. Its symmetric part `(Hk + Hk^T) / 2` is `V^T sym(A) V`, so
//! its eigenvalues are Rayleigh-Ritz values of `sym(A)` on the Krylov space: the smallest
//! is an upper bound on the smallest eigenvalue of `sym(A)` (Cauchy interlacing), which
//! it approaches from above as the space grows, and is exact once the space is invariant.
//! The small projected problem is solved by cyclic Jacobi rotations, in buffers allocated
//! once.

use alloc::vec::Vec;

use pvfc_kernels::math::sqrt;

use super::buffer::filled;
use super::error::SolverError;
use super::gmres::LinearOperator;
use super::vector::{axpy, combine, dot, norm, unscale};

/// Jacobi sweeps before giving up on the last digits (each sweep roughly squares the
/// off-diagonal mass; a dozen suffice for any size that fits the buffers).
const MAX_SWEEPS: usize = 50;

/// What a curvature run found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Curvature {
    /// Smallest Ritz value of the symmetric part.
    pub(crate) min: f64,
    /// Largest Ritz value in magnitude: the operator's scale, for relative tolerances.
    pub(crate) max_abs: f64,
    /// Krylov directions used.
    pub(crate) steps: usize,
}

/// Preallocated Lanczos workspace for a fixed dimension and maximal Krylov dimension.
#[derive(Debug, Clone)]
pub(crate) struct Lanczos {
    dim: usize,
    kmax: usize,
    /// Orthonormal basis, `kmax + 1` vectors of length `dim` one after another.
    basis: Vec<f64>,
    /// Projected matrix, `kmax x kmax`, column `j` at `j * kmax` (entry `(i, j)` is
    /// `v_i . A v_j`); symmetrised and diagonalised in place.
    proj: Vec<f64>,
    /// Eigenvectors of the projected matrix, same layout.
    vecs: Vec<f64>,
}

impl Lanczos {
    /// Workspace for vectors of length `dim` and at most `kmax` directions (capped at `dim`).
    pub(crate) fn new(dim: usize, kmax: usize) -> Result<Self, SolverError> {
        let kmax = kmax.min(dim).max(1);
        Ok(Self {
            dim,
            kmax,
            basis: filled((kmax + 1) * dim, 0.0)?,
            proj: filled(kmax * kmax, 0.0)?,
            vecs: filled(kmax * kmax, 0.0)?,
        })
    }

    /// Runs up to `k` directions (capped at the workspace's `kmax`) from a fixed
    /// pseudo-random start, and writes the unit Ritz vector of the smallest Ritz value into
    /// `ritz`. `None` when a product is not finite.
    ///
    /// The start is pseudo-random rather than structured (all ones, the gradient) so that
    /// it is not orthogonal, by some symmetry of the problem, to the eigenvector sought; it
    /// is fixed so that results are reproducible.
    pub(crate) fn smallest<A: LinearOperator>(
        &mut self,
        op: &mut A,
        k: usize,
        ritz: &mut [f64],
    ) -> Option<Curvature> {
        let (dim, ld) = (self.dim, self.kmax);
        let k = k.min(ld).max(1);
        self.proj.iter_mut().for_each(|a| *a = 0.0);
        let v0 = &mut self.basis[..dim];
        pseudo_random(v0);
        let n0 = norm(v0);
        unscale(v0, n0);
        let mut m = 0;
        for j in 0..k {
            let (done, rest) = self.basis.split_at_mut((j + 1) * dim);
            let w = &mut rest[..dim];
            op.apply(&done[j * dim..], w);
            let norm_aw = norm(w);
            if !norm_aw.is_finite() {
                return None;
            }
            let col = &mut self.proj[j * ld..(j + 1) * ld];
            for _pass in 0..2 {
                for (i, vi) in done.chunks_exact(dim).enumerate() {
                    let c = dot(vi, w);
                    col[i] += c;
                    axpy(-c, vi, w);
                }
            }
            m = j + 1;
            let beta = norm(w);
            // A direction that vanishes to rounding: the space is invariant and its Ritz
            // values are eigenvalues.
            if m == dim || beta <= f64::EPSILON * norm_aw {
                break;
            }
            if m < ld {
                col[m] = beta;
            }
            unscale(w, beta);
        }
        symmetrise(&mut self.proj, m, ld);
        jacobi(&mut self.proj, &mut self.vecs, m, ld);
        let diag = |i: usize| self.proj[i * ld + i];
        let (mut imin, mut max_abs) = (0, 0.0_f64);
        for i in 0..m {
            if diag(i) < diag(imin) {
                imin = i;
            }
            max_abs = max_abs.max(diag(i).abs());
        }
        ritz.iter_mut().for_each(|r| *r = 0.0);
        combine(
            &self.vecs[imin * ld..imin * ld + m],
            &self.basis[..m * dim],
            ritz,
        );
        Some(Curvature {
            min: diag(imin),
            max_abs,
            steps: m,
        })
    }
}

/// Fills `v` with values in `(-1, 1)` from a fixed splitmix64 sequence.
fn pseudo_random(v: &mut [f64]) {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    for x in v.iter_mut() {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        // The top 53 bits as a fraction in [0, 1), mapped to (-1, 1).
        *x = 2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0;
    }
}

/// `a <- (a + a^T) / 2` on the leading `m x m` block (column stride `ld`).
fn symmetrise(a: &mut [f64], m: usize, ld: usize) {
    for j in 0..m {
        for i in 0..j {
            let s = 0.5 * (a[j * ld + i] + a[i * ld + j]);
            a[j * ld + i] = s;
            a[i * ld + j] = s;
        }
    }
}

/// Diagonalises the symmetric leading `m x m` block of `a` by cyclic Jacobi rotations,
/// accumulating them in `v` (so `a_in = V diag(a_out) V^T`). Jacobi is the simplest
/// method that is accurate for every eigenvalue and needs no workspace beyond the two
/// matrices; at the sizes here (tens) its cubic cost per sweep is negligible.
fn jacobi(a: &mut [f64], v: &mut [f64], m: usize, ld: usize) {
    for j in 0..m {
        for i in 0..m {
            v[j * ld + i] = if i == j { 1.0 } else { 0.0 };
        }
    }
    for _ in 0..MAX_SWEEPS {
        let (mut off, mut total) = (0.0, 0.0);
        for j in 0..m {
            for i in 0..m {
                let x = a[j * ld + i] * a[j * ld + i];
                total += x;
                if i != j {
                    off += x;
                }
            }
        }
        // Converged (or not a number, which no rotation would fix).
        if off.is_nan() || off <= f64::EPSILON * f64::EPSILON * total {
            return;
        }
        for p in 0..m {
            for q in p + 1..m {
                let apq = a[q * ld + p];
                if apq == 0.0 {
                    continue;
                }
                // The rotation that zeroes a_pq (Golub and Van Loan's symmetric Schur
                // decomposition of the 2x2 block), with the smaller of the two angles.
                let theta = (a[q * ld + q] - a[p * ld + p]) / (2.0 * apq);
                let t = if theta.abs() > 1e150 {
                    0.5 / theta
                } else {
                    theta.signum() / (theta.abs() + sqrt(theta * theta + 1.0))
                };
                let c = 1.0 / sqrt(t * t + 1.0);
                let s = t * c;
                let rotate = |x: &mut [f64], i: usize, j: usize| {
                    let (xi, xj) = (x[i], x[j]);
                    x[i] = c * xi - s * xj;
                    x[j] = s * xi + c * xj;
                };
                // Columns p and q of A and V, then rows p and q of A.
                for r in 0..m {
                    let (cp, cq) = (p * ld + r, q * ld + r);
                    rotate(a, cp, cq);
                    rotate(v, cp, cq);
                }
                for col in 0..m {
                    rotate(a, col * ld + p, col * ld + q);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn full_space_gives_the_smallest_eigenvalue_and_its_vector() {
        // -I plus the path graph's adjacency (eigenvalues 0, +-sqrt 2): eigenvalues
        // -1 - sqrt 2, -1 and -1 + sqrt 2.
        let a = [-1.0, 1.0, 0.0, 1.0, -1.0, 1.0, 0.0, 1.0, -1.0];
        let mut l = Lanczos::new(3, 3).unwrap();
        let mut ritz = [0.0; 3];
        let c = l
            .smallest(&mut Dense { a: &a, n: 3 }, 3, &mut ritz)
            .unwrap();
        let exact = -1.0 - 2f64.sqrt();
        assert!((c.min - exact).abs() < 1e-14, "{c:?}");
        assert!((c.max_abs - exact.abs()).abs() < 1e-14, "{c:?}");
        // A ritz = lambda ritz, |ritz| = 1.
        let mut ar = [0.0; 3];
        Dense { a: &a, n: 3 }.apply(&ritz, &mut ar);
        for (x, r) in ar.iter().zip(&ritz) {
            assert!((x - exact * r).abs() < 1e-13, "{ritz:?}");
        }
        assert!((norm(&ritz) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn nonsymmetric_operator_gives_its_symmetric_part() {
        // A = S + K with K antisymmetric: the symmetric part S = diag(2, -0.5) decides.
        let a = [2.0, 3.0, -3.0, -0.5];
        let mut ritz = [0.0; 2];
        let c = Lanczos::new(2, 2)
            .unwrap()
            .smallest(&mut Dense { a: &a, n: 2 }, 2, &mut ritz)
            .unwrap();
        assert!((c.min + 0.5).abs() < 1e-14, "{c:?}");
    }

    #[test]
    fn non_finite_products_are_reported() {
        let a = [f64::NAN, 0.0, 0.0, 1.0];
        let mut ritz = [0.0; 2];
        let c = Lanczos::new(2, 2)
            .unwrap()
            .smallest(&mut Dense { a: &a, n: 2 }, 2, &mut ritz);
        assert!(c.is_none());
    }
}
