//! Float literals that parse back to exactly the same `f64`.

use proc_macro2::{Span, TokenStream};
use quote::quote;

/// Tokens for a non-negative finite `value` or a non-finite one. Rust's `{:?}` prints the
/// shortest decimal that round-trips, in exponent form when that is shorter, so the literal
/// denotes the same double. Negative values are emitted as a negated literal by the caller.
pub fn float_tokens(value: f64) -> TokenStream {
    if value.is_nan() {
        return quote!(f64::NAN);
    }
    if value.is_infinite() {
        return if value > 0.0 {
            quote!(f64::INFINITY)
        } else {
            quote!(f64::NEG_INFINITY)
        };
    }
    debug_assert!(value >= 0.0 && value.is_sign_positive());
    let lit = syn::LitFloat::new(&float_text(value), Span::call_site());
    quote!(#lit)
}

/// The literal text for a finite non-negative value (always contains `.` or `e`).
pub fn float_text(value: f64) -> String {
    let mut text = format!("{value:?}");
    if !text.contains(['.', 'e', 'E']) {
        text.push_str(".0");
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every bit pattern class that matters: subnormals, extremes, values whose shortest form
    /// uses an exponent, and a deterministic sweep of random bit patterns.
    #[test]
    fn literal_text_round_trips_exactly() {
        let mut values = vec![
            0.0,
            1.0,
            0.5,
            0.1,
            1e-300,
            5e-324,
            f64::MIN_POSITIVE,
            f64::MAX,
            1e16,
            1e22,
            123456789.0,
            2.0f64.sqrt(),
        ];
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..100_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = f64::from_bits(state & !(1 << 63));
            if v.is_finite() {
                values.push(v);
            }
        }
        for v in values {
            let text = float_text(v);
            let back: f64 = text.parse().unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{v:e} printed as {text}");
            // and the literal is one token that syn accepts as a float literal
            let lit = syn::LitFloat::new(&text, Span::call_site());
            assert_eq!(lit.base10_parse::<f64>().unwrap().to_bits(), v.to_bits());
        }
    }
}
