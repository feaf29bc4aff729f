//! Dotted key paths into a scenario's TOML document (`rhc.horizon`, `camera.points[1][2]`,
//! the form the scenario errors print), for the readers that edit a parsed file by key:
//! `pvfc study`'s `--set` and the Python package's `Scenario`.
//!
//! The document is the serde types' own serialisation of a [`ScenarioFile`]
//! ([`document`], with a noise seed beyond a TOML integer kept beside it), so every key of
//! the schema is reachable by its file name and no field is mirrored here; an edited document is checked by loading it again
//! ([`crate::Scenario::from_toml`] on its text), never by code of its own.
//!
//! [`ScenarioFile`]: crate::scenario::ScenarioFile

use crate::scenario::ScenarioFile;

/// The key whose values may exceed a TOML document's integers.
pub const SEED: &str = "sensor.seed";

/// A scenario file as its editable TOML document.
#[derive(Clone, Debug, PartialEq)]
pub struct Document {
    /// The document: the serde types' own serialisation of the file.
    pub table: toml::Table,
    /// The noise seed when the document cannot hold it. A TOML value holds integers up to
    /// 2^63 - 1, a seed goes to 2^64 - 1 (half of the files `pvfc sweep --sample` writes
    /// have a larger one): such a seed is kept here and the document holds 0 in its place.
    /// An edited document is read again with it as the reader's seed override
    /// (`Overrides::seed`), unless the edit gives the seed ([`overlaps`] with [`SEED`]).
    pub big_seed: Option<u64>,
}

/// The editable document of a parsed file (see [`Document`]).
pub fn document(file: &ScenarioFile) -> Result<Document, String> {
    let big_seed = i64::try_from(file.sensor.seed)
        .is_err()
        .then_some(file.sensor.seed);
    let table = match big_seed {
        Some(_) => {
            let mut file = file.clone();
            file.sensor.seed = 0;
            toml::Table::try_from(&file)
        }
        None => toml::Table::try_from(file),
    }
    .map_err(|e| e.to_string())?;
    Ok(Document { table, big_seed })
}

/// Most steps (names and indices) of a key path: far beyond the schema's deepest key
/// (`sweep.assumptions.combinations[0].g_bar.p[2]` has 7), small enough that the nested
/// tables an edit creates on its way (and their writing, reading and freeing, each
/// recursive) stay far from the stack's end: a `--set` key of 5000 names aborted the program
/// with a stack overflow.
pub const MAX_STEPS: usize = 32;

/// One step of a key path: a table key or an array index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Step {
    /// `name` in `a.name`.
    Key(String),
    /// `i` in `a[i]`.
    Index(usize),
}

/// Parses `camera.points[1][2]` into its steps. The error names the key as given, ``key
/// `KEY`: REASON`` (its callers print messages through [`crate::text::one_line`], which
/// escapes what a key from the command line or Python may hold).
pub fn parse(key: &str) -> Result<Vec<Step>, String> {
    let bad = |why: &str| format!("key `{key}`: {why}");
    let mut steps = Vec::new();
    for segment in key.split('.') {
        let (name, mut rest) = match segment.find('[') {
            Some(i) => (&segment[..i], &segment[i..]),
            None => (segment, ""),
        };
        if name.is_empty() {
            return Err(bad("empty name (keys are dotted names, e.g. rhc.horizon)"));
        }
        steps.push(Step::Key(name.to_string()));
        while !rest.is_empty() {
            let close = rest
                .find(']')
                .filter(|_| rest.starts_with('['))
                .ok_or_else(|| bad("malformed index (write e.g. camera.points[1])"))?;
            let index = rest[1..close]
                .parse::<usize>()
                .map_err(|_| bad("an index is a non-negative integer"))?;
            steps.push(Step::Index(index));
            rest = &rest[close + 1..];
        }
        if steps.len() > MAX_STEPS {
            let parts = key.split('.').count() + key.matches('[').count();
            return Err(format!(
                "key `{}`: {parts} names and indices; a scenario key has at most \
                 {MAX_STEPS} (the schema's deepest has 7)",
                crate::text::snippet(key)
            ));
        }
    }
    Ok(steps)
}

/// Whether setting the dotted key `a` gives the dotted key `b` or what lies below it: `a`
/// is `b`, lies below it, or is a table above it (`sensor` gives `sensor.seed`).
pub fn overlaps(a: &str, b: &str) -> bool {
    let below = |key: &str, base: &str| {
        key == base
            || key
                .strip_prefix(base)
                .is_some_and(|r| r.starts_with(['.', '[']))
    };
    below(a, b) || below(b, a)
}

/// The value at a path, `None` when a step is absent.
pub fn get<'a>(table: &'a toml::Table, steps: &[Step]) -> Option<&'a toml::Value> {
    let (first, rest) = steps.split_first()?;
    let Step::Key(k) = first else { return None };
    let mut v = table.get(k)?;
    for s in rest {
        v = match (s, v) {
            (Step::Key(k), toml::Value::Table(t)) => t.get(k)?,
            (Step::Index(i), toml::Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

/// Sets (`Some`) or removes (`None`) the value at a path. Missing tables on the way are
/// created (an optional table left out of the file, such as `[sweep]`, is then reported by
/// the loader as incomplete rather than here); an index must name an existing element.
/// Returns a message when the path does not fit the document (indexing a number, an index
/// past the end).
pub fn set(
    table: &mut toml::Table,
    steps: &[Step],
    value: Option<toml::Value>,
) -> Result<(), String> {
    if !matches!(steps.first(), Some(Step::Key(_))) {
        return Err("a key starts with a name".into());
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_at(&mut root, steps, 0, value);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_at(
    here: &mut toml::Value,
    steps: &[Step],
    depth: usize,
    value: Option<toml::Value>,
) -> Result<(), String> {
    let last = depth + 1 == steps.len();
    match (&steps[depth], here) {
        (Step::Key(k), toml::Value::Table(t)) if last => {
            match value {
                Some(v) => {
                    t.insert(k.clone(), v);
                }
                None => {
                    t.remove(k);
                }
            }
            Ok(())
        }
        (Step::Key(k), toml::Value::Table(t)) => {
            if value.is_none() && !t.contains_key(k) {
                return Ok(()); // removing below an absent table: nothing to do
            }
            let next = t
                .entry(k.clone())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            set_at(next, steps, depth + 1, value)
        }
        (Step::Index(i), toml::Value::Array(a)) => {
            let n = a.len();
            let slot = a
                .get_mut(*i)
                .ok_or_else(|| format!("index {i} is past the end ({n} elements)"))?;
            if last {
                match value {
                    Some(v) => *slot = v,
                    None => {
                        return Err(
                            "an array element cannot be removed; assign the whole array".into()
                        );
                    }
                }
                Ok(())
            } else {
                set_at(slot, steps, depth + 1, value)
            }
        }
        (Step::Key(_), _) => Err(format!("{} is not a table", describe(&steps[..depth]))),
        (Step::Index(_), _) => Err(format!("{} is not an array", describe(&steps[..depth]))),
    }
}

/// A path as printed: `camera.points[1]`.
pub fn describe(steps: &[Step]) -> String {
    let mut s = String::new();
    for step in steps {
        match step {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_set_and_print() {
        let steps = parse("camera.points[1][2]").unwrap();
        assert_eq!(
            steps,
            [
                Step::Key("camera".into()),
                Step::Key("points".into()),
                Step::Index(1),
                Step::Index(2)
            ]
        );
        assert_eq!(describe(&steps), "camera.points[1][2]");
        assert!(parse("rhc..n").unwrap_err().contains("empty name"));
        assert!(parse("camera.points[x]").unwrap_err().contains("index"));

        let mut doc: toml::Table = "a = { b = [1, 2] }\nc = 3".parse().unwrap();
        set(&mut doc, &parse("a.b[1]").unwrap(), Some(5.into())).unwrap();
        assert_eq!(
            get(&doc, &parse("a.b[1]").unwrap()),
            Some(&toml::Value::from(5))
        );
        set(&mut doc, &parse("d.e").unwrap(), Some(true.into())).unwrap();
        assert_eq!(
            get(&doc, &parse("d.e").unwrap()),
            Some(&toml::Value::from(true))
        );
        assert_eq!(
            set(&mut doc, &parse("c.x").unwrap(), Some(1.into())),
            Err("c is not a table".into())
        );
        assert!(set(&mut doc, &parse("a.b[7]").unwrap(), Some(1.into())).is_err());
    }
}
