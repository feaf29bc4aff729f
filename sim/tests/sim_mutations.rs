//! Property test: the shipped scenario files, mutated at random (a key deleted, a value's
//! type changed, an extreme number, an extra array element, random bytes), never make
//! `pvfc simulate` panic or hang. It exits 0, 1 or 2; exit 2 comes with exactly one line on
//! stderr; and the output folder exists only if the run completed, with nothing temporary
//! left beside it. Runs are shortened with `--duration`. 64 seeded cases by default;
//! `PVFC_MUTATION_CASES=2000 PVFC_MUTATION_SEED=7` runs a longer hunt.

use std::path::{Path, PathBuf};
use std::process::Command;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

const FILES: [&str; 3] = [
    "paper-simulation.toml",
    "paper-experiment.toml",
    "coplanar-square.toml",
];

/// Numbers that break naive code: zero, signs, the ends of the f64 and i64 ranges, NaN and
/// the infinities (TOML has `nan` and `inf`).
const EXTREMES: [&str; 12] = [
    "0",
    "-1",
    "1e300",
    "-1e300",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "1e9",
    "0.5",
    "-0.0",
];

/// Values of other types.
const OTHER_TYPES: [&str; 5] = ["\"text\"", "true", "[1, 2]", "{ a = 1 }", "1979-05-27"];

#[derive(Clone, Debug)]
enum Mutation {
    /// Delete the `k`-th `key = value` line.
    DeleteKey(usize),
    /// Replace the `k`-th value by a value of another type.
    ChangeType(usize, usize),
    /// Replace the `k`-th number by an extreme one.
    Extreme(usize, usize),
    /// Add an element before the `k`-th closing bracket.
    ExtraElement(usize, usize),
    /// Overwrite bytes at positions (fractions of the length) with values.
    Bytes(Vec<(f64, u8)>),
}

fn apply(text: &str, m: &Mutation) -> Vec<u8> {
    let lines: Vec<&str> = text.lines().collect();
    let assignments: Vec<usize> = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| {
            let t = l.trim_start();
            !t.starts_with('#') && !t.starts_with('[') && t.contains(" = ")
        })
        .map(|(i, _)| i)
        .collect();
    let with_line = |k: usize, f: &dyn Fn(&str) -> String| {
        let i = assignments[k % assignments.len()];
        let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        out[i] = f(lines[i]);
        (out.join("\n") + "\n").into_bytes()
    };
    match m {
        Mutation::DeleteKey(k) => with_line(*k, &|_| String::new()),
        Mutation::ChangeType(k, t) => with_line(*k, &|l| {
            let (key, _) = l.split_once(" = ").unwrap();
            format!("{key} = {}", OTHER_TYPES[t % OTHER_TYPES.len()])
        }),
        Mutation::Extreme(k, e) => {
            let numbers: Vec<(usize, usize)> = number_spans(text);
            let (a, b) = numbers[k % numbers.len()];
            format!(
                "{}{}{}",
                &text[..a],
                EXTREMES[e % EXTREMES.len()],
                &text[b..]
            )
            .into_bytes()
        }
        Mutation::ExtraElement(k, e) => {
            let closes: Vec<usize> = text.match_indices(']').map(|(i, _)| i).collect();
            let i = closes[k % closes.len()];
            let extra = [", 7", ", \"junk\"", ", [1, 2, 3]", ", true"][e % 4];
            format!("{}{extra}{}", &text[..i], &text[i..]).into_bytes()
        }
        Mutation::Bytes(edits) => {
            let mut b = text.as_bytes().to_vec();
            for &(at, v) in edits {
                let i = ((at * b.len() as f64) as usize).min(b.len() - 1);
                b[i] = v;
            }
            b
        }
    }
}

/// Byte ranges of the numbers in the text outside comments.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let code = line.split('#').next().unwrap_or("");
        let bytes = code.as_bytes();
        let mut i = 0;
        while i < bytes.len() {
            let starts = (bytes[i].is_ascii_digit() || bytes[i] == b'-')
                && (i == 0 || b" [,=".contains(&bytes[i - 1]));
            if starts {
                let j = (i + 1..bytes.len())
                    .find(|&j| !(bytes[j].is_ascii_alphanumeric() || b".-+_".contains(&bytes[j])))
                    .unwrap_or(bytes.len());
                spans.push((offset + i, offset + j));
                i = j;
            } else {
                i += 1;
            }
        }
        offset += line.len();
    }
    spans
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteKey),
        (any::<usize>(), any::<usize>()).prop_map(|(k, t)| Mutation::ChangeType(k, t)),
        (any::<usize>(), any::<usize>()).prop_map(|(k, e)| Mutation::Extreme(k, e)),
        (any::<usize>(), any::<usize>()).prop_map(|(k, e)| Mutation::ExtraElement(k, e)),
        proptest::collection::vec((0.0..1.0f64, any::<u8>()), 1..4).prop_map(Mutation::Bytes),
    ]
}

/// Exit codes seen: 0, 1, 2.
static SEEN: pvfc_tests::Outcomes<3> = pvfc_tests::Outcomes::new();

fn check(dir: &Path, case: usize, file: &str, m: &Mutation) -> Result<(), TestCaseError> {
    let base = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios")
            .join(file),
    )
    .unwrap();
    let case_dir = dir.join(format!("case{case}"));
    std::fs::create_dir_all(&case_dir).unwrap();
    let input = case_dir.join("mutated.toml");
    let mutated = apply(&base, m);
    std::fs::write(&input, &mutated).unwrap();
    let out = case_dir.join("out");
    let run = pvfc_tests::run_within(
        Command::new(env!("CARGO_BIN_EXE_pvfc"))
            .arg("simulate")
            .arg(&input)
            .args(["--duration", "0.02", "--json", "--out"])
            .arg(&out),
        60,
    );
    let Some((status, stderr)) = run else {
        return Err(TestCaseError::fail(format!(
            "{file} {m:?}: no exit after 60 s:\n{}",
            String::from_utf8_lossy(&mutated)
        )));
    };
    let code = status.code();
    let context = || format!("{file} {m:?}: exit {code:?}, stderr {stderr:?}");
    prop_assert!(matches!(code, Some(0..=2)), "{}", context());
    if let Some(c) = code {
        SEEN.add(c as usize);
    }
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| !l.starts_with("pvfc: warning:"))
        .collect();
    if code == Some(2) {
        prop_assert_eq!(errors.len(), 1, "{}", context());
        prop_assert!(errors[0].starts_with("pvfc: error: "), "{}", context());
    }
    prop_assert!(
        !stderr.chars().any(|c| c.is_control() && c != '\n'),
        "{}",
        context()
    );
    prop_assert_eq!(out.exists(), code == Some(0), "{}", context());
    if code == Some(0) {
        prop_assert!(out.join("summary.json").is_file() && out.join("poses.svg").is_file());
    }
    let beside: Vec<String> = std::fs::read_dir(&case_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "mutated.toml" && n != "out")
        .collect();
    prop_assert!(beside.is_empty(), "{}: left {:?}", context(), beside);
    std::fs::remove_dir_all(&case_dir).unwrap();
    Ok(())
}

#[test]
fn mutated_scenario_files_never_panic_hang_or_half_write() {
    let dir = std::env::temp_dir().join(format!("pvfc-mutations-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // 64 seeded cases in CI; PVFC_MUTATION_CASES and PVFC_MUTATION_SEED run a longer hunt.
    let mut runner = pvfc_tests::seeded_runner("PVFC_MUTATION", 64, 18);
    let case = std::sync::atomic::AtomicUsize::new(0);
    let result = runner.run(&(0..FILES.len(), mutation()), |(f, m)| {
        let n = case.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        check(&dir, n, FILES[f], &m)
    });
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(e) = result {
        panic!("{e}");
    }
    let seen = SEEN.counts();
    eprintln!("exit codes 0, 1, 2: {seen:?}");
    // Both outcomes occur: the mutations are neither all harmless nor all rejected.
    assert!(seen[0] > 0 && seen[2] > 0, "{seen:?}");
}
