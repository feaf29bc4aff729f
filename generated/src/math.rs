//! The math functions the generated kernels call, routed once for every kernel: the
//! platform's with the `std` feature (the default, as CasADi's C code uses the C library),
//! `libm`'s without it, so the kernels and the controller library built on them need no
//! `std`. The controller library calls the same functions for its own arithmetic, so a
//! `no_std` build of it computes exactly what the kernels compute.

/// Defines each function twice, for `std` (through the `f64` method) and without it
/// (through `libm`), or once through `libm` where `f64` has no such method.
macro_rules! routed {
    ($($name:ident($a:ident $(, $b:ident)?) => $method:ident),* $(,)?) => {$(
        #[doc = concat!(" `", stringify!($name), "` as in C's math library.")]
        #[cfg(feature = "std")]
        #[inline(always)]
        pub fn $name($a: f64 $(, $b: f64)?) -> f64 {
            $a.$method($($b)?)
        }
        #[doc = concat!(" `", stringify!($name), "` as in C's math library.")]
        #[cfg(not(feature = "std"))]
        #[inline(always)]
        pub fn $name($a: f64 $(, $b: f64)?) -> f64 {
            libm::$name($a $(, $b)?)
        }
    )*};
    (libm: $($name:ident($a:ident $(, $b:ident)?)),* $(,)?) => {$(
        #[doc = concat!(" `", stringify!($name), "` as in C's math library.")]
        #[inline(always)]
        pub fn $name($a: f64 $(, $b: f64)?) -> f64 {
            libm::$name($a $(, $b)?)
        }
    )*};
}

routed! {
    sqrt(a) => sqrt,
    exp(a) => exp,
    log(a) => ln,
    sin(a) => sin,
    cos(a) => cos,
    tan(a) => tan,
    asin(a) => asin,
    acos(a) => acos,
    atan(a) => atan,
    sinh(a) => sinh,
    cosh(a) => cosh,
    tanh(a) => tanh,
    asinh(a) => asinh,
    acosh(a) => acosh,
    atanh(a) => atanh,
    fabs(a) => abs,
    floor(a) => floor,
    ceil(a) => ceil,
    log1p(a) => ln_1p,
    expm1(a) => exp_m1,
    fmin(a, b) => min,
    fmax(a, b) => max,
    atan2(a, b) => atan2,
    copysign(a, b) => copysign,
    hypot(a, b) => hypot,
}

routed! { libm: erf(a), fmod(a, b), remainder(a, b) }

/// `pow` as in C's math library, with the exponents 1 and 2 taken as `a` and `a * a`: the
/// exact power and its correctly rounded square, which the library's `pow` (error below
/// one unit in the last place) returns too, in all but the rarest last-bit cases. The
/// camera kernels raise to a runtime `kappa` and `kappa - 1` (2 and 1 in every shipped
/// scenario); those `pow` calls, about 20 ns each, were 40 % of the planner's time
/// (BENCHMARKS.md). Their other power, `1 / (2 kappa)`, the derivation writes as an
/// exponential of a logarithm, whose derivative reuses its value.
#[inline(always)]
pub fn pow(a: f64, b: f64) -> f64 {
    if b == 2.0 {
        a * a
    } else if b == 1.0 {
        a
    } else {
        #[cfg(feature = "std")]
        return a.powf(b);
        #[cfg(not(feature = "std"))]
        return libm::pow(a, b);
    }
}

/// `a * b + c`, fused into one rounding where the target has FMA instructions (and `std`,
/// whose `mul_add` emits them); two roundings elsewhere. The kernels call it for each
/// product whose only use is a sum, and the solver's vector kernels for theirs.
#[inline(always)]
pub fn mul_add(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(all(feature = "std", target_feature = "fma"))]
    return a.mul_add(b, c);
    #[cfg(not(all(feature = "std", target_feature = "fma")))]
    return a * b + c;
}
