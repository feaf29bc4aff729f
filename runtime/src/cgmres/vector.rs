//! Vector kernels of GMRES: norms that neither under- nor overflow, dot products with a
//! fixed assignment of elements to partial sums, and the fused passes of Gram-Schmidt.
//!
//! Every sum is taken in an order fixed here, not by the compiler. Each product that only
//! feeds a sum is `pvfc_kernels::math::mul_add`, like the generated kernels: one fused
//! multiply-add where the target has FMA (half the floating-point instructions of
//! Gram-Schmidt, whose passes are bound by them), the plain product and sum elsewhere. So
//! every target without FMA computes the same bits, and every target with it the same
//! bits too; the two differ in the last places only.

/// Euclidean norm that neither underflows nor overflows: the plain sum of squares when it
/// is safely in range (the common case), a rescaled one otherwise. NaN propagates.
pub(crate) fn norm(v: &[f64]) -> f64 {
    norm_from_sq(dot(v, v), v)
}

/// [`norm`] of `v` given its plain sum of squares `s`, so that fused passes that already
/// produced `s` pay for the rescaled sum only when it is needed.
pub(crate) fn norm_from_sq(s: f64, v: &[f64]) -> f64 {
    if s.is_nan() {
        return f64::NAN;
    }
    if s > 1e-280 && s < 1e280 {
        return pvfc_kernels::math::sqrt(s);
    }
    let m = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if m == 0.0 || m.is_infinite() {
        return m;
    }
    // Divide by m (its reciprocal overflows for subnormal m).
    let s: f64 = v.iter().map(|x| (x / m) * (x / m)).sum();
    m * pvfc_kernels::math::sqrt(s)
}

/// Lanes of the dot products: independent partial sums. A single running sum is one long
/// dependency chain (latency-bound, and not vectorisable under strict floating-point
/// order). Sixteen lanes are eight independent 2-wide chains on SSE2 and four 4-wide ones
/// with AVX (see [`reduce`]): enough that a Gram-Schmidt pass is bound by its loads and
/// arithmetic, not by the latency of its additions. The assignment of elements to lanes is
/// fixed here, not by the compiler, so the vector width does not change the sums.
const LANES: usize = 16;

/// Half of [`LANES`]: the block size of the remainder.
const HALF: usize = LANES / 2;

/// Sum of eight lanes in the order that maps onto vector registers without shuffles
/// (halves added first).
#[inline(always)]
fn reduce8(a: [f64; HALF]) -> f64 {
    ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7]))
}

/// Sum of all lanes: the two halves lane by lane, then [`reduce8`].
///
/// The lanes pass through `black_box` first. Without it LLVM's SLP vectoriser plans the
/// loop that fills `acc` together with this reduction tree, whose pairwise shape leads it
/// to 128-bit registers on every target; behind the barrier the loop is vectorised on its
/// own and uses the full 256-bit registers of AVX targets (four independent chains of
/// four lanes), while SSE2 builds keep their eight 2-wide chains. The barrier costs one
/// spill of the sixteen lanes per dot product; the arithmetic, and so the result, is the
/// same on every target.
#[inline(always)]
fn reduce(acc: [f64; LANES]) -> f64 {
    let acc = core::hint::black_box(acc);
    reduce8(core::array::from_fn(|k| acc[k] + acc[k + HALF]))
}

/// Dot product: element `k` of each full block of [`LANES`] into lane `k`, a remaining
/// block of [`HALF`] into the low lanes, then the last few elements one by one.
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, ra) = a.as_chunks::<LANES>();
    let (cb, rb) = b.as_chunks::<LANES>();
    let mut acc = [0.0; LANES];
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..LANES {
            acc[k] = pvfc_kernels::math::mul_add(x[k], y[k], acc[k]);
        }
    }
    let (ca, ra) = ra.as_chunks::<HALF>();
    let (cb, rb) = rb.as_chunks::<HALF>();
    for (x, y) in ca.iter().zip(cb) {
        for k in 0..HALF {
            acc[k] = pvfc_kernels::math::mul_add(x[k], y[k], acc[k]);
        }
    }
    let tail = ra
        .iter()
        .zip(rb)
        .fold(0.0, |t, (x, y)| pvfc_kernels::math::mul_add(*x, *y, t));
    reduce(acc) + tail
}

/// `w += a v`, then returns `w . z` of the updated `w`: an [`axpy`] and a [`dot`] in one
/// pass, with their exact arithmetic.
pub(crate) fn axpy_dot(a: f64, v: &[f64], w: &mut [f64], z: &[f64]) -> f64 {
    let (cv, rv) = v.as_chunks::<LANES>();
    let (cw, rw) = w.as_chunks_mut::<LANES>();
    let (cz, rz) = z.as_chunks::<LANES>();
    let mut acc = [0.0; LANES];
    for ((x, y), zz) in cv.iter().zip(cw.iter_mut()).zip(cz) {
        for k in 0..LANES {
            y[k] = pvfc_kernels::math::mul_add(a, x[k], y[k]);
            acc[k] = pvfc_kernels::math::mul_add(y[k], zz[k], acc[k]);
        }
    }
    let (cv, rv) = rv.as_chunks::<HALF>();
    let (cw, rw) = rw.as_chunks_mut::<HALF>();
    let (cz, rz) = rz.as_chunks::<HALF>();
    for ((x, y), zz) in cv.iter().zip(cw.iter_mut()).zip(cz) {
        for k in 0..HALF {
            y[k] = pvfc_kernels::math::mul_add(a, x[k], y[k]);
            acc[k] = pvfc_kernels::math::mul_add(y[k], zz[k], acc[k]);
        }
    }
    let mut tail = 0.0;
    for ((x, y), zz) in rv.iter().zip(rw.iter_mut()).zip(rz) {
        *y = pvfc_kernels::math::mul_add(a, *x, *y);
        tail = pvfc_kernels::math::mul_add(*y, *zz, tail);
    }
    reduce(acc) + tail
}

/// `w += a v`, then returns `w . w` of the updated `w` (summed as [`dot`] does).
pub(crate) fn axpy_sq(a: f64, v: &[f64], w: &mut [f64]) -> f64 {
    let (cv, rv) = v.as_chunks::<LANES>();
    let (cw, rw) = w.as_chunks_mut::<LANES>();
    let mut acc = [0.0; LANES];
    for (x, y) in cv.iter().zip(cw.iter_mut()) {
        for k in 0..LANES {
            y[k] = pvfc_kernels::math::mul_add(a, x[k], y[k]);
            acc[k] = pvfc_kernels::math::mul_add(y[k], y[k], acc[k]);
        }
    }
    let (cv, rv) = rv.as_chunks::<HALF>();
    let (cw, rw) = rw.as_chunks_mut::<HALF>();
    for (x, y) in cv.iter().zip(cw.iter_mut()) {
        for k in 0..HALF {
            y[k] = pvfc_kernels::math::mul_add(a, x[k], y[k]);
            acc[k] = pvfc_kernels::math::mul_add(y[k], y[k], acc[k]);
        }
    }
    let mut tail = 0.0;
    for (x, y) in rv.iter().zip(rw.iter_mut()) {
        *y = pvfc_kernels::math::mul_add(a, *x, *y);
        tail = pvfc_kernels::math::mul_add(*y, *y, tail);
    }
    reduce(acc) + tail
}

/// `y += a x`; also the Euler step of the single-shooting sweep, where the fused form
/// shortens the state and costate recursions' dependency chains.
#[inline]
pub(crate) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi = pvfc_kernels::math::mul_add(a, *xi, *yi);
    }
}

/// `x += sum_i c_i v_i` over the first `c.len()` vectors of `basis` (vector `i` at
/// `i * stride`), adding the terms to each element in order `i = 0, 1, ..` (as successive
/// axpys would) but in one pass over `x`, a block of [`HALF`] elements at a time.
pub(crate) fn combine(c: &[f64], basis: &[f64], stride: usize, x: &mut [f64]) {
    let dim = x.len();
    let (cx, _) = x.as_chunks_mut::<HALF>();
    let full = cx.len() * HALF;
    for (blk, xb) in cx.iter_mut().enumerate() {
        let at = blk * HALF;
        for (i, &ci) in c.iter().enumerate() {
            let v: &[f64; HALF] = basis[i * stride + at..i * stride + at + HALF]
                .try_into()
                .expect("a full block");
            for k in 0..HALF {
                xb[k] = pvfc_kernels::math::mul_add(ci, v[k], xb[k]);
            }
        }
    }
    for (i, &ci) in c.iter().enumerate() {
        axpy(
            ci,
            &basis[i * stride + full..i * stride + dim],
            &mut x[full..],
        );
    }
}

/// `v /= d` for `d = |v|`: multiplies by the reciprocal (a division per element is several
/// times slower) unless `d` is so small that `1/d` overflows; dividing is then still safe
/// because every `|v_i| <= d`.
pub(crate) fn unscale(v: &mut [f64], d: f64) {
    let inv = 1.0 / d;
    if inv.is_finite() {
        v.iter_mut().for_each(|x| *x *= inv);
    } else {
        v.iter_mut().for_each(|x| *x /= d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn norm_survives_subnormal_and_huge_vectors() {
        // Subnormals near 4e-310 still carry about 46 significant bits (relative 2e-14).
        let tiny = [3e-310, 4e-310];
        assert!((norm(&tiny) / 5e-310 - 1.0).abs() < 1e-13);
        let huge = [3e200, 4e200];
        assert!((norm(&huge) / 5e200 - 1.0).abs() < 1e-15);
        assert!(norm(&[0.0, f64::NAN]).is_nan());
        assert_eq!(norm(&[0.0, 0.0]), 0.0);
    }
}
