//! What a model's kernels may be evaluated at: the checks of states and parameters that the
//! generator attaches to every model, from the layouts its derivation declares (a state
//! block of kind `unit_quaternion`, a parameter block of kind `nonnegative` or `positive`),
//! and the errors that name the offending component.

use core::fmt;

use crate::Num;
use crate::math;

/// A state the kernels must not be evaluated at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StateError {
    /// A component is NaN or infinite.
    NonFinite {
        /// Its name, e.g. `"p_ec[2]"`.
        component: &'static str,
        /// Its value.
        value: f64,
    },
    /// A unit-quaternion block's norm is outside [`MIN_QUATERNION_NORM`,
    /// `MAX_QUATERNION_NORM`]: (nearly) zero, so it encodes no rotation, or so large that
    /// the kernels' powers of it overflow.
    QuaternionNorm {
        /// The block's name, e.g. `"q_ec"`.
        block: &'static str,
        /// Its Euclidean norm (computed without under- or overflow).
        norm: f64,
    },
}

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StateError::NonFinite { component, value } => {
                write!(
                    f,
                    "state component {component} = {} is not finite",
                    Num(*value)
                )
            }
            StateError::QuaternionNorm { block, norm } if *norm > MAX_QUATERNION_NORM => write!(
                f,
                "state quaternion {block} has norm {}, above {}: the kernels' powers of it \
                 would overflow",
                Num(*norm),
                Num(MAX_QUATERNION_NORM)
            ),
            StateError::QuaternionNorm { block, norm } => write!(
                f,
                "state quaternion {block} has norm {}, below {}: it encodes no rotation",
                Num(*norm),
                Num(MIN_QUATERNION_NORM)
            ),
        }
    }
}

impl core::error::Error for StateError {}

/// Smallest accepted norm of a unit-quaternion state block. The kernels are exact for any
/// non-zero quaternion (they only use its direction), so the bound only has to keep the
/// squared norm far from underflow; a state this far from unit length is a caller's bug.
pub const MIN_QUATERNION_NORM: f64 = 1e-6;

/// Largest accepted norm of a unit-quaternion state block, the mirror of
/// [`MIN_QUATERNION_NORM`]: the kernels' derivatives hold powers of the squared norm up to
/// the fourth, which overflow for norms beyond about `1e77`; `1e6` keeps them far from
/// that, and a quaternion this far from unit length is a caller's bug as well.
pub const MAX_QUATERNION_NORM: f64 = 1e6;

/// The default state check: every component finite.
pub fn check_finite<const N: usize>(
    x: &[f64; N],
    names: &[&'static str; N],
) -> Result<(), StateError> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(StateError::NonFinite {
            component: names[i],
            value: x[i],
        }),
        None => Ok(()),
    }
}

/// Rejects the unit-quaternion block `x[offset..offset + 4]` when its norm is outside
/// [`MIN_QUATERNION_NORM`, `MAX_QUATERNION_NORM`] (the components are assumed finite
/// already). The plain sum of squares decides the common case; only a norm outside the
/// range is computed again, scaled, so that the error reports it right (the squares of
/// `1e-300` underflow to zero, those of `1e200` overflow).
pub fn check_quaternion<const N: usize>(
    x: &[f64; N],
    offset: usize,
    block: &'static str,
) -> Result<(), StateError> {
    let q = &x[offset..offset + 4];
    let sq: f64 = q.iter().map(|v| v * v).sum();
    let (min, max) = (MIN_QUATERNION_NORM, MAX_QUATERNION_NORM);
    if sq >= min * min && sq <= max * max {
        return Ok(());
    }
    let m = q.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let norm = if m == 0.0 {
        0.0
    } else {
        m * math::sqrt(q.iter().map(|v| (v / m) * (v / m)).sum())
    };
    if (min..=max).contains(&norm) {
        // The squares' rounding at the very ends of the range.
        Ok(())
    } else {
        Err(StateError::QuaternionNorm { block, norm })
    }
}

/// The values a parameter block may take, declared with the block in the derivation
/// (its `kind`): a weight of a cost that must stay a cost, a gain that must be positive.
/// Every parameter must be finite; these add a sign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Domain {
    /// Any finite value (kind `real`).
    Real,
    /// Finite and `>= 0` (kind `nonnegative`).
    NonNegative,
    /// Finite and `> 0` (kind `positive`).
    Positive,
}

impl Domain {
    /// Whether `v` lies in the domain (NaN never does).
    pub fn admits(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Domain::Real => true,
                Domain::NonNegative => v >= 0.0,
                Domain::Positive => v > 0.0,
            }
    }

    /// The requirement in words, for messages: `must be finite and > 0`.
    pub const fn requirement(self) -> &'static str {
        match self {
            Domain::Real => "must be finite",
            Domain::NonNegative => "must be finite and >= 0",
            Domain::Positive => "must be finite and > 0",
        }
    }
}

/// A parameter outside its [`Domain`], named by the model's `PARAMETER_NAMES`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterError {
    /// The parameter's name, e.g. `r[3]`.
    pub name: &'static str,
    /// Its index in the model's parameter vector `p`.
    pub index: usize,
    /// The value refused.
    pub value: f64,
    /// The domain it is outside of.
    pub domain: Domain,
}

impl fmt::Display for ParameterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "parameter `{}` (p[{}]) = {}: {}",
            self.name,
            self.index,
            Num(self.value),
            self.domain.requirement()
        )
    }
}

impl core::error::Error for ParameterError {}

/// Every parameter outside its domain, in the order of `p`: the one rule
/// [`check_parameters`] (the first of them) and a reader of a configuration file (all of
/// them, so that one pass fixes the file) both apply. Lazy, so the first costs no more than
/// finding it.
pub fn parameter_problems<'a, const NP: usize>(
    p: &'a [f64; NP],
    names: &'a [&'static str; NP],
    domains: &'a [Domain; NP],
) -> impl Iterator<Item = ParameterError> + 'a {
    (0..NP)
        .filter(|&i| !domains[i].admits(p[i]))
        .map(|index| ParameterError {
            name: names[index],
            index,
            value: p[index],
            domain: domains[index],
        })
}

/// The first parameter outside its domain, if any: the first of [`parameter_problems`].
pub fn check_parameters<const NP: usize>(
    p: &[f64; NP],
    names: &[&'static str; NP],
    domains: &[Domain; NP],
) -> Result<(), ParameterError> {
    parameter_problems(p, names, domains)
        .next()
        .map_or(Ok(()), Err)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;

    #[test]
    fn quaternion_norms_are_checked_without_under_or_overflow() {
        let check = |q: [f64; 4]| check_quaternion(&q, 0, "q");
        assert!(check([1.0, 0.0, 0.0, 0.0]).is_ok());
        assert!(check([1e-6, 0.0, 0.0, 0.0]).is_ok());
        assert!(check([1e6, 0.0, 0.0, 0.0]).is_ok());
        let norm_of = |q| match check(q) {
            Err(StateError::QuaternionNorm { norm, .. }) => norm,
            other => panic!("{q:?} accepted: {other:?}"),
        };
        // Squares that underflow to zero and overflow to infinity, reported as they are.
        let small = norm_of([1e-300, 1e-300, 0.0, 0.0]);
        assert!(
            (small / (1e-300 * 2f64.sqrt()) - 1.0).abs() < 1e-15,
            "{small}"
        );
        let large = norm_of([1e200, 0.0, 0.0, -1e200]);
        assert!(
            (large / (1e200 * 2f64.sqrt()) - 1.0).abs() < 1e-15,
            "{large}"
        );
        assert_eq!(norm_of([0.0; 4]), 0.0);
        assert!(norm_of([0.9e-6, 0.0, 0.0, 0.0]) < MIN_QUATERNION_NORM);
        assert!(norm_of([0.0, 0.0, 1.1e6, 0.0]) > MAX_QUATERNION_NORM);
        let message = check([1e200, 0.0, 0.0, -1e200]).unwrap_err().to_string();
        assert!(
            message.starts_with("state quaternion q has norm 1.414213562373095"),
            "{message}"
        );
        assert!(
            message.ends_with("e200, above 1e6: the kernels' powers of it would overflow"),
            "{message}"
        );
        let message = check([0.0; 4]).unwrap_err().to_string();
        assert_eq!(
            message,
            "state quaternion q has norm 0, below 1e-6: it encodes no rotation"
        );
    }

    #[test]
    fn domains_admit_finite_values_of_their_sign() {
        use Domain::*;
        for (d, v, ok) in [
            (Real, -1e300, true),
            (Real, f64::NAN, false),
            (Real, f64::INFINITY, false),
            (NonNegative, 0.0, true),
            (NonNegative, -0.0, true),
            (NonNegative, -1e-300, false),
            (NonNegative, f64::INFINITY, false),
            (Positive, 5e-324, true),
            (Positive, 0.0, false),
            (Positive, f64::NAN, false),
        ] {
            assert_eq!(d.admits(v), ok, "{d:?} {v}");
        }
    }

    #[test]
    fn the_first_parameter_outside_its_domain_is_named() {
        let names = ["a", "b", "c"];
        let domains = [Domain::Real, Domain::NonNegative, Domain::Positive];
        assert!(check_parameters(&[-1.0, 0.0, 1.0], &names, &domains).is_ok());
        let e = check_parameters(&[-1.0, -2.0, 0.0], &names, &domains).unwrap_err();
        assert_eq!((e.name, e.index, e.value), ("b", 1, -2.0));
        assert_eq!(
            e.to_string(),
            "parameter `b` (p[1]) = -2: must be finite and >= 0"
        );
        let e = check_parameters(&[f64::NAN, 1.0, 0.0], &names, &domains).unwrap_err();
        assert_eq!(e.to_string(), "parameter `a` (p[0]) = NaN: must be finite");
    }

    #[test]
    fn every_parameter_outside_its_domain_is_reported_and_the_first_is_the_error() {
        let names = ["a", "b", "c", "d"];
        let domains = [
            Domain::Real,
            Domain::NonNegative,
            Domain::Positive,
            Domain::Positive,
        ];
        let p = [f64::INFINITY, -2.0, 1.0, 0.0];
        let all: std::vec::Vec<_> = parameter_problems(&p, &names, &domains)
            .map(|e| (e.name, e.index, e.value, e.domain))
            .collect();
        assert_eq!(
            all,
            [
                ("a", 0, f64::INFINITY, Domain::Real),
                ("b", 1, -2.0, Domain::NonNegative),
                ("d", 3, 0.0, Domain::Positive),
            ]
        );
        let first = check_parameters(&p, &names, &domains).unwrap_err();
        assert_eq!(Some(first), parameter_problems(&p, &names, &domains).next());
        let good = [-1.0, 0.0, 1.0, 2.0];
        assert_eq!(parameter_problems(&good, &names, &domains).count(), 0);
    }
}
