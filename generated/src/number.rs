//! Numbers in one-line messages.

use core::fmt;

/// A number as a person writes it in a message: plain between `1e-4` and `1e6` (and zero,
/// NaN and the infinities), in exponent form elsewhere, the shortest text that reads back
/// to the same `f64` either way. So `1e300` prints as `1e300`, not as 301 digits, and `-1`
/// as `-1`, not `-1e0`. Every error of the library and of the program formats its values
/// through it, so they all read alike.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let a = v.abs();
        if v == 0.0 || !v.is_finite() || (1e-4..1e6).contains(&a) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::format;

    use super::Num;

    #[test]
    fn plain_in_the_middle_exponent_at_the_ends() {
        let cases = [
            (0.0, "0"),
            (-1.0, "-1"),
            (0.002, "0.002"),
            (123456.5, "123456.5"),
            (1e6, "1e6"),
            (1e300, "1e300"),
            (-2.5e-7, "-2.5e-7"),
            (f64::MIN_POSITIVE / 4.0, "5.562684646268003e-309"),
            (f64::NAN, "NaN"),
            (f64::NEG_INFINITY, "-inf"),
            (18446744073709551615.0, "1.8446744073709552e19"),
        ];
        for (v, text) in cases {
            assert_eq!(format!("{}", Num(v)), text);
            if v.is_finite() {
                assert_eq!(text.parse::<f64>().unwrap(), v, "{text} reads back");
            }
        }
    }
}
