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
//! The small projected problem is solved by Householder tridiagonalisation and the QL
//! iteration, in buffers allocated once.

use alloc::vec::Vec;

use pvfc_kernels::math::{hypot, sqrt};

use super::buffer::filled;
use super::error::SolverError;
use super::gmres::LinearOperator;
use super::vector::{axpy, combine, dot, norm, unscale};

/// QL iterations per eigenvalue before the eigen-solver gives up (it converges cubically:
/// two or three are usual, and 30 is EISPACK's limit).
const MAX_QL_ITERATIONS: usize = 30;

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

/// Why [`Lanczos::smallest`] gave no curvature.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LanczosEnd {
    /// A product, or the eigenvalues of the projection, were not finite.
    NonFinite,
    /// The caller's `stop` said so.
    Stopped,
}

/// Preallocated Lanczos workspace for a fixed dimension and maximal Krylov dimension.
#[derive(Debug, Clone)]
pub(crate) struct Lanczos {
    dim: usize,
    kmax: usize,
    /// Orthonormal basis, `kmax + 1` vectors of length `dim` one after another.
    basis: Vec<f64>,
    /// Projected matrix, `kmax x kmax`, column `j` at `j * kmax` (entry `(i, j)` is
    /// `v_i . A v_j`); symmetrised in place.
    proj: Vec<f64>,
    /// Eigenvectors of the projected matrix, same layout.
    vecs: Vec<f64>,
    /// Eigenvalues of the projected matrix, and the eigen-solver's scratch.
    values: Vec<f64>,
    scratch: Vec<f64>,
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
            values: filled(kmax, 0.0)?,
            scratch: filled(kmax, 0.0)?,
        })
    }

    /// Runs up to `k` directions (capped at the workspace's `kmax`) from a fixed
    /// pseudo-random start, and writes the unit Ritz vector of the smallest Ritz value into
    /// `ritz`. Ends early, before a product, once `stop` says so (the basis grows by one
    /// product per direction, up to `init_kmax` of them on the whole horizon).
    ///
    /// The start is pseudo-random rather than structured (all ones, the gradient) so that
    /// it is not orthogonal, by some symmetry of the problem, to the eigenvector sought; it
    /// is fixed so that results are reproducible.
    pub(crate) fn smallest<A: LinearOperator>(
        &mut self,
        op: &mut A,
        k: usize,
        ritz: &mut [f64],
        stop: &dyn Fn() -> bool,
    ) -> Result<Curvature, LanczosEnd> {
        let (dim, ld) = (self.dim, self.kmax);
        let k = k.min(ld).max(1);
        self.proj.iter_mut().for_each(|a| *a = 0.0);
        let v0 = &mut self.basis[..dim];
        pseudo_random(v0);
        let n0 = norm(v0);
        unscale(v0, n0);
        let mut m = 0;
        for j in 0..k {
            if stop() {
                return Err(LanczosEnd::Stopped);
            }
            let (done, rest) = self.basis.split_at_mut((j + 1) * dim);
            let w = &mut rest[..dim];
            op.apply(&done[j * dim..], w);
            let norm_aw = norm(w);
            if !norm_aw.is_finite() {
                return Err(LanczosEnd::NonFinite);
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
        if !eigen(
            &self.proj,
            &mut self.vecs,
            &mut self.values,
            &mut self.scratch,
            m,
            ld,
        ) {
            return Err(LanczosEnd::NonFinite);
        }
        let diag = |i: usize| self.values[i];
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
            dim,
            ritz,
        );
        Ok(Curvature {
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

/// Eigenvalues `d[..m]` and orthonormal eigenvectors (columns of `v`, stride `ld`) of the
/// symmetric leading `m x m` block of `a`, which is left as it was: Householder reduction
/// to tridiagonal form, then the tridiagonal QL iteration with implicit shifts, the
/// eigenvectors accumulated through both (EISPACK's `tred2` and `tql2`, in the form of
/// the public-domain JAMA library). About `9 m^3` operations, against several times that
/// per sweep for the cyclic Jacobi rotations this replaced, which took most of an initial
/// solve's time at `m = 50` (BENCHMARKS.md). `e` is scratch of length `m`. Returns `false`
/// when the matrix is not finite or the iteration does not converge.
fn eigen(a: &[f64], v: &mut [f64], d: &mut [f64], e: &mut [f64], m: usize, ld: usize) -> bool {
    let n = m;
    if n == 0 {
        return true;
    }
    let at = |r: usize, c: usize| c * ld + r;
    for c in 0..n {
        for r in 0..n {
            let x = a[at(r, c)];
            if !x.is_finite() {
                return false;
            }
            v[at(r, c)] = x;
        }
    }
    // tred2: V holds the matrix; afterwards d the diagonal, e the subdiagonal (e[0] = 0)
    // and V the orthogonal transformation.
    for j in 0..n {
        d[j] = v[at(n - 1, j)];
    }
    for i in (1..n).rev() {
        let mut scale = 0.0;
        let mut h = 0.0;
        for dk in d.iter().take(i) {
            scale += dk.abs();
        }
        if scale == 0.0 {
            e[i] = d[i - 1];
            for j in 0..i {
                d[j] = v[at(i - 1, j)];
                v[at(i, j)] = 0.0;
                v[at(j, i)] = 0.0;
            }
        } else {
            for dk in d.iter_mut().take(i) {
                *dk /= scale;
                h += *dk * *dk;
            }
            let mut f = d[i - 1];
            let mut g = sqrt(h);
            if f > 0.0 {
                g = -g;
            }
            e[i] = scale * g;
            h -= f * g;
            d[i - 1] = f - g;
            e[..i].iter_mut().for_each(|x| *x = 0.0);
            for j in 0..i {
                f = d[j];
                v[at(j, i)] = f;
                g = e[j] + v[at(j, j)] * f;
                for k in j + 1..i {
                    g += v[at(k, j)] * d[k];
                    e[k] += v[at(k, j)] * f;
                }
                e[j] = g;
            }
            f = 0.0;
            for j in 0..i {
                e[j] /= h;
                f += e[j] * d[j];
            }
            let hh = f / (h + h);
            for j in 0..i {
                e[j] -= hh * d[j];
            }
            for j in 0..i {
                f = d[j];
                g = e[j];
                for k in j..i {
                    v[at(k, j)] -= f * e[k] + g * d[k];
                }
                d[j] = v[at(i - 1, j)];
                v[at(i, j)] = 0.0;
            }
        }
        d[i] = h;
    }
    for i in 0..n - 1 {
        v[at(n - 1, i)] = v[at(i, i)];
        v[at(i, i)] = 1.0;
        let h = d[i + 1];
        if h != 0.0 {
            for k in 0..=i {
                d[k] = v[at(k, i + 1)] / h;
            }
            for j in 0..=i {
                let mut g = 0.0;
                for k in 0..=i {
                    g += v[at(k, i + 1)] * v[at(k, j)];
                }
                for k in 0..=i {
                    v[at(k, j)] -= g * d[k];
                }
            }
        }
        for k in 0..=i {
            v[at(k, i + 1)] = 0.0;
        }
    }
    for j in 0..n {
        d[j] = v[at(n - 1, j)];
        v[at(n - 1, j)] = 0.0;
    }
    v[at(n - 1, n - 1)] = 1.0;
    e[0] = 0.0;

    // tql2: QL with implicit shifts on (d, e), rotations applied to V's columns.
    for i in 1..n {
        e[i - 1] = e[i];
    }
    e[n - 1] = 0.0;
    let mut f = 0.0;
    let mut tst1 = 0.0_f64;
    for l in 0..n {
        tst1 = tst1.max(d[l].abs() + e[l].abs());
        let mut mm = l;
        while mm < n - 1 && e[mm].abs() > f64::EPSILON * tst1 {
            mm += 1;
        }
        if mm > l {
            let mut iterations = 0;
            loop {
                iterations += 1;
                if iterations > MAX_QL_ITERATIONS {
                    return false;
                }
                let g = d[l];
                let mut p = (d[l + 1] - g) / (2.0 * e[l]);
                let mut r = hypot(p, 1.0);
                if p < 0.0 {
                    r = -r;
                }
                d[l] = e[l] / (p + r);
                d[l + 1] = e[l] * (p + r);
                let dl1 = d[l + 1];
                let mut h = g - d[l];
                for di in d.iter_mut().take(n).skip(l + 2) {
                    *di -= h;
                }
                f += h;
                p = d[mm];
                let (mut c, mut c2, mut c3) = (1.0, 1.0, 1.0);
                let el1 = e[l + 1];
                let (mut s, mut s2) = (0.0, 0.0);
                for i in (l..mm).rev() {
                    c3 = c2;
                    c2 = c;
                    s2 = s;
                    let g = c * e[i];
                    h = c * p;
                    r = hypot(p, e[i]);
                    e[i + 1] = s * r;
                    s = e[i] / r;
                    c = p / r;
                    p = c * d[i] - s * g;
                    d[i + 1] = h + s * (c * g + s * d[i]);
                    for k in 0..n {
                        let h = v[at(k, i + 1)];
                        v[at(k, i + 1)] = s * v[at(k, i)] + c * h;
                        v[at(k, i)] = c * v[at(k, i)] - s * h;
                    }
                }
                p = -s * s2 * c3 * el1 * e[l] / dl1;
                e[l] = s * p;
                d[l] = c * p;
                let rest = e[l].abs();
                if rest.is_nan() || rest <= f64::EPSILON * tst1 {
                    break;
                }
            }
        }
        d[l] += f;
        e[l] = 0.0;
    }
    d[..n].iter().all(|x| x.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec;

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
            .smallest(&mut Dense { a: &a, n: 3 }, 3, &mut ritz, &|| false)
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
            .smallest(&mut Dense { a: &a, n: 2 }, 2, &mut ritz, &|| false)
            .unwrap();
        assert!((c.min + 0.5).abs() < 1e-14, "{c:?}");
    }

    /// `A = Q diag(lambda) Q^T` with `Q` from Gram-Schmidt on pseudo-random vectors.
    fn with_spectrum(lambda: &[f64]) -> Vec<f64> {
        let n = lambda.len();
        let mut q = vec![0.0; n * n];
        pseudo_random(&mut q);
        for j in 0..n {
            for i in 0..j {
                let c = dot(&q[i * n..(i + 1) * n], &q[j * n..(j + 1) * n]);
                let (done, rest) = q.split_at_mut(j * n);
                axpy(-c, &done[i * n..(i + 1) * n], &mut rest[..n]);
            }
            let l = norm(&q[j * n..(j + 1) * n]);
            unscale(&mut q[j * n..(j + 1) * n], l);
        }
        let mut a = vec![0.0; n * n];
        for c in 0..n {
            for r in 0..n {
                a[c * n + r] = (0..n)
                    .map(|k| q[k * n + r] * lambda[k] * q[k * n + c])
                    .sum();
            }
        }
        a
    }

    #[test]
    fn eigen_solver_recovers_known_spectra() {
        let cases: [Vec<f64>; 4] = [
            vec![3.5],
            (0..40).map(|k| (k as f64 - 12.3) * 0.37).collect(),
            // Repeated and clustered values, and one far away.
            vec![1.0, 1.0, 1.0, 1.0 + 1e-12, -2.0, 1e6, 0.0],
            // Already diagonal: the Householder steps have nothing to do.
            vec![4.0, -1.0, 2.0, 0.5],
        ];
        for (case, lambda) in cases.iter().enumerate() {
            let n = lambda.len();
            let a = if case == 3 {
                let mut a = vec![0.0; n * n];
                (0..n).for_each(|i| a[i * n + i] = lambda[i]);
                a
            } else {
                with_spectrum(lambda)
            };
            let (mut v, mut d, mut e) = (vec![0.0; n * n], vec![0.0; n], vec![0.0; n]);
            assert!(eigen(&a, &mut v, &mut d, &mut e, n, n));
            let scale = lambda.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            let mut got = d.clone();
            got.sort_by(f64::total_cmp);
            let mut want = lambda.clone();
            want.sort_by(f64::total_cmp);
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-13 * scale,
                    "case {case}: {got:?} vs {want:?}"
                );
            }
            for j in 0..n {
                let vj = &v[j * n..(j + 1) * n];
                assert!((norm(vj) - 1.0).abs() < 1e-13, "case {case}");
                for r in 0..n {
                    let av: f64 = (0..n).map(|c| a[c * n + r] * vj[c]).sum();
                    assert!((av - d[j] * vj[r]).abs() <= 1e-12 * scale, "case {case}");
                }
                for i in 0..j {
                    let vi = &v[i * n..(i + 1) * n];
                    assert!(dot(vi, vj).abs() < 1e-13, "case {case}");
                }
            }
        }
        let mut nan = with_spectrum(&[1.0, 2.0]);
        nan[1] = f64::NAN;
        let (mut v, mut d, mut e) = ([0.0; 4], [0.0; 2], [0.0; 2]);
        assert!(!eigen(&nan, &mut v, &mut d, &mut e, 2, 2));
    }

    #[test]
    fn non_finite_products_are_reported() {
        let a = [f64::NAN, 0.0, 0.0, 1.0];
        let mut ritz = [0.0; 2];
        let c =
            Lanczos::new(2, 2)
                .unwrap()
                .smallest(&mut Dense { a: &a, n: 2 }, 2, &mut ritz, &|| false);
        assert_eq!(c, Err(LanczosEnd::NonFinite));
    }

    #[test]
    fn a_stop_ends_it_before_the_next_product() {
        let a = [2.0, 0.0, 0.0, 1.0];
        let mut ritz = [0.0; 2];
        struct Counted<'a>(Dense<'a>, usize);
        impl LinearOperator for Counted<'_> {
            fn apply(&mut self, v: &[f64], out: &mut [f64]) {
                self.1 += 1;
                self.0.apply(v, out);
            }
        }
        let mut counted = Counted(Dense { a: &a, n: 2 }, 0);
        let asked = core::cell::Cell::new(0);
        let stop = || {
            asked.set(asked.get() + 1);
            asked.get() == 2
        };
        let c = Lanczos::new(2, 2)
            .unwrap()
            .smallest(&mut counted, 2, &mut ritz, &stop);
        assert_eq!(c, Err(LanczosEnd::Stopped));
        assert_eq!((asked.get(), counted.1), (2, 1));
    }
}
