//! Text of one-line messages: compact numbers, escaped control characters, bounded length;
//! and the cells of the output tables and CSVs ([`table_num`], [`csv_quoted`]).
//!
//! Error messages quote values from files and the command line. A message must stay one
//! short line whatever the input holds: `1e300` is printed as `1e300`, not as 301 digits;
//! a control character from the file (an escape sequence, a carriage return) is shown
//! escaped, never sent to the terminal; and a quoted piece of the file is cut short.

use core::fmt::Write as _;

/// Longest quoted piece of a file, in characters.
const SNIPPET_CHARS: usize = 60;
/// Longest message, in characters: far beyond any real error, a bound for a pathological one.
const MESSAGE_CHARS: usize = 1000;

/// A number as a human writes it: plain between 1e-4 and 1e6, else in exponent form (the
/// shortest text that reads back to the same `f64` either way), as the library's errors
/// print theirs ([`pvfc::kernels::Num`]).
pub fn num(v: f64) -> String {
    pvfc::kernels::Num(v).to_string()
}

/// `v` rounded to 12 significant digits, then as [`num`] prints it: for a quotient computed
/// in floating point, whose last digits are its rounding (`0.0031 / 0.002` is
/// `1.5499999999999998`, shown `1.55`). Twelve digits keep any difference above `1e-11`
/// relative, finer than the checks that print such quotients.
pub fn quotient(v: f64) -> String {
    let rounded: f64 = format!("{v:.11e}").parse().unwrap_or(v);
    num(rounded)
}

/// The longest start of `s` of at most `max_bytes` bytes that ends on a character.
pub fn prefix(s: &str, max_bytes: usize) -> &str {
    let end = (0..=max_bytes.min(s.len()))
        .rev()
        .find(|&i| s.is_char_boundary(i))
        .unwrap_or(0);
    &s[..end]
}

/// Two computed values that a message compares (`a > b`), each as [`quotient`] shows it,
/// unless rounding would show them equal: then both in full ([`num`]), so that the line
/// never reads `0.01 > 0.01`.
pub fn compared(a: f64, b: f64) -> (String, String) {
    let (ra, rb) = (quotient(a), quotient(b));
    if ra == rb && a != b {
        (num(a), num(b))
    } else {
        (ra, rb)
    }
}

/// `[a, b, ...]` with [`num`] for each entry.
pub fn nums(v: &[f64]) -> String {
    let mut s = String::from("[");
    for (i, x) in v.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        s.push_str(&num(*x));
    }
    s.push(']');
    snippet(&s)
}

/// A piece of a file quoted in a message: whitespace runs (line breaks included) become one
/// space, control characters are escaped, and it is cut to 60 characters.
pub fn snippet(text: &str) -> String {
    let joined = text.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut out = escape(&joined);
    if out.chars().count() > SNIPPET_CHARS {
        out = out.chars().take(SNIPPET_CHARS).collect();
        out.push_str(" ...");
    }
    out
}

/// Control characters as `\u{..}` escapes, everything else as it is.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            let _ = write!(out, "\\u{{{:x}}}", c as u32);
        } else {
            out.push(c);
        }
    }
    out
}

/// A complete message: one line (this program's own line breaks become spaces; any other
/// control character is escaped) of at most 1000 characters.
pub fn one_line(message: &str) -> String {
    let mut out = escape(&message.replace(['\n', '\r'], " "));
    if out.chars().count() > MESSAGE_CHARS {
        out = out.chars().take(MESSAGE_CHARS).collect();
        out.push_str(" ...");
    }
    out
}

/// `n` with the noun that goes with it, `1 sample` or `0 samples`: a count printed to the
/// user reads as written English for every `n`, one included (a sweep of one sample, one
/// thread, a file with one entry).
pub fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", noun(n, one, many))
}

/// Choices as written English, `a`, `a or b`, `a, b or c`: the values an option or key
/// takes, in the one-line errors.
pub fn either<S: AsRef<str>>(choices: &[S]) -> String {
    let mut out = String::new();
    for (i, c) in choices.iter().enumerate() {
        out.push_str(match i {
            0 => "",
            i if i + 1 == choices.len() => " or ",
            _ => ", ",
        });
        out.push_str(c.as_ref());
    }
    out
}

/// The noun of a count of `n`, for a count written apart from it (`3 of 1000 samples`
/// takes the noun of the 1000): `one` for a count of one, else `many`.
pub fn noun<'a>(n: usize, one: &'a str, many: &'a str) -> &'a str {
    if n == 1 { one } else { many }
}

/// A number in a results table: `0`, four decimals for magnitudes from 1e-3 to below 1e4,
/// else exponent form with `exp_digits` decimals. A NaN or infinite value is `non_finite`
/// when given, else as Rust prints it in exponent form (`NaN`, `inf`).
pub fn table_num(v: f64, exp_digits: usize, non_finite: Option<&str>) -> String {
    match non_finite {
        Some(text) if !v.is_finite() => text.into(),
        _ if v == 0.0 => "0".into(),
        _ if v.abs() >= 1e-3 && v.abs() < 1e4 => format!("{v:.4}"),
        _ => format!("{v:.exp_digits$e}"),
    }
}

/// A free-text CSV field: quoted, inner quotes doubled; an empty text is `""` when
/// `quote_empty`, else left empty.
pub fn csv_quoted(s: &str, quote_empty: bool) -> String {
    if s.is_empty() && !quote_empty {
        String::new()
    } else {
        format!("\"{}\"", s.replace('"', "\"\""))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choices_read_as_english() {
        assert_eq!(either::<&str>(&[]), "");
        assert_eq!(either(&["on"]), "on");
        assert_eq!(either(&["on", "off"]), "on or off");
        assert_eq!(either(&["a", "b", "c"]), "a, b or c");
    }

    #[test]
    fn a_quotient_is_shown_without_its_rounding() {
        assert_eq!(format!("{}", 0.0031 / 0.002), "1.5499999999999998");
        assert_eq!(quotient(0.0031 / 0.002), "1.55");
        assert_eq!(quotient(1.5005 / 0.002), "750.25");
        // A difference above 1e-11 relative stays visible, whole numbers stay whole.
        assert_eq!(quotient(3.0 + 3e-9), "3.000000003");
        assert_eq!(quotient(750.0), "750");
        assert_eq!(quotient(1e300 / 3.0), "3.33333333333e299");
    }

    #[test]
    fn a_prefix_ends_on_a_character() {
        assert_eq!(prefix("aéb", 2), "a");
        assert_eq!(prefix("aéb", 3), "aé");
        assert_eq!(prefix("aéb", 99), "aéb");
        assert_eq!(prefix("é", 0), "");
    }

    #[test]
    fn compared_values_lose_their_rounding_but_never_their_order() {
        // 4 * 0.03 and 0.1^2 as floating point computes them.
        assert_eq!(
            compared(4.0 * 0.03, 0.1 * 0.1),
            ("0.12".into(), "0.01".into())
        );
        // Apart only past the twelfth digit: shown in full, so the two still differ.
        let (a, b) = compared(0.01 + 1e-15, 0.01);
        assert_eq!((a.as_str(), b.as_str()), ("0.010000000000001", "0.01"));
        assert_eq!(
            compared(0.1 * 0.1, 0.1 * 0.1),
            ("0.01".into(), "0.01".into())
        );
    }

    #[test]
    fn numbers_are_compact_and_exact() {
        assert_eq!(num(1e300), "1e300");
        assert_eq!(num(-6e6), "-6e6");
        assert_eq!(num(0.002), "0.002");
        assert_eq!(num(1e-4), "0.0001");
        assert_eq!(num(1e-5), "1e-5");
        assert_eq!(num(1.5), "1.5");
        assert_eq!(num(f64::NAN), "NaN");
        assert_eq!(num(1e-300).parse::<f64>().unwrap(), 1e-300);
        assert!(nums(&[1e300; 13]).len() < 80);
    }

    #[test]
    fn counts_of_one_are_singular() {
        assert_eq!(count(1, "sample", "samples"), "1 sample");
        assert_eq!(count(0, "sample", "samples"), "0 samples");
        assert_eq!(count(2, "entry", "entries"), "2 entries");
        assert_eq!(noun(1000, "run", "runs"), "runs");
    }

    #[test]
    fn table_cells_are_fixed_or_exponent() {
        assert_eq!(table_num(0.0, 2, None), "0");
        assert_eq!(table_num(1.23456, 2, None), "1.2346");
        assert_eq!(table_num(12345.0, 2, None), "1.23e4");
        assert_eq!(table_num(12345.0, 1, None), "1.2e4");
        assert_eq!(table_num(f64::NAN, 2, None), "NaN");
        assert_eq!(table_num(f64::INFINITY, 2, Some("-")), "-");
        assert_eq!(csv_quoted("", false), "");
        assert_eq!(csv_quoted("", true), "\"\"");
        assert_eq!(csv_quoted("a \"b\"", false), "\"a \"\"b\"\"\"");
    }

    #[test]
    fn control_characters_are_escaped_and_length_is_bounded() {
        assert_eq!(escape("a\u{1b}[31mb"), "a\\u{1b}[31mb");
        assert_eq!(one_line("x\ny"), "x y");
        assert_eq!(snippet("[1,\n   2]"), "[1, 2]");
        assert!(one_line(&"z".repeat(5000)).chars().count() < MESSAGE_CHARS + 5);
    }
}
