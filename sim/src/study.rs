//! Parameter studies over any scenario key (`pvfc study`): a grid of values for dotted keys
//! of the scenario file (`--set weights.q_dz=0,10,100 --set rhc.n=10,20`), one run of the
//! file per point of the cartesian product, and a table of outcomes.
//!
//! **Points.** A point is the file with its keys replaced: the parsed file's TOML document
//! ([`crate::keypath`]) edited at each key and loaded again by the scenario reader, so a
//! value is checked by the same code, and refused with the same one-line error, as a value
//! written in the file (a wrong type, out of range, an unknown key), and no key of the
//! schema is named here. Every point is loaded before the first run: a bad value anywhere
//! in the grid runs nothing. The first `--set` varies slowest, as in nested loops.
//!
//! **Runs and outcomes.** Points run through the sweep's parallel runner
//! ([`crate::sweep::run_until_stopped`]) and are classified as a sweep's runs
//! ([`RunRecord`]), against the base file's `[sweep]` tolerances; a file without that table
//! has its completed runs listed as `not_judged` (in view, no stall, convergence not
//! judged). The tolerances are the file's, one set for the whole grid, so the `sweep.*`
//! keys cannot be varied (they configure `pvfc sweep`, not a run). Records come back in
//! point order and carry no wall time, so the outputs are the same bytes for any thread
//! count.
//!
//! **Stopping.** When the runner is stopped, the points that finished are kept (each row
//! names its values, so any subset of the grid is a record of what ran) and the table says
//! how many of the grid's points it lists.

use core::fmt::Write as _;

use crate::keypath::{self, Step};
use crate::output::Files;
use crate::scenario::{Overrides, Scenario, ScenarioFile, parse_file};
use crate::sweep::{self, Outcome, RunRecord, SweepError, Tolerances};
use crate::sweep_figures::{self, StudyPoint};
use crate::text;

/// Most points of a grid: far beyond any study run by hand (each point is a full run), small
/// enough that a typo in a list cannot queue days of runs or gigabytes of scenarios.
pub const MAX_POINTS: usize = 10_000;

/// One value of a `--set` list.
#[derive(Clone, Debug, PartialEq)]
pub struct Value {
    /// As printed in the outputs and errors: a string's text, else the value as given.
    pub shown: String,
    /// As put into the document.
    pub toml: toml::Value,
}

/// One `--set KEY=V1,V2,...`: a dotted key of the scenario file and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    /// The key as printed in the outputs (`weights.q_dz`, `camera.points[1]`): as given, but
    /// with each index in its plain form (`p[02]` is `p[2]`), so that two spellings of one
    /// key are found to be one key given twice, and a figure's name stays short.
    pub key: String,
    /// The list as given, after the `=`, for the messages.
    list: String,
    steps: Vec<Step>,
    /// The values, in the order given.
    pub values: Vec<Value>,
}

/// The values of a list split at its top-level commas: a comma inside an array, an inline
/// table or a quoted string belongs to the value (`initial.g_co.p=[0,0,-1],[0,0,-2]`).
fn split_values(list: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let (mut depth, mut quote, mut start) = (0i32, None, 0);
    let mut escaped = false;
    for (i, c) in list.char_indices() {
        match quote {
            Some(q) => {
                if escaped {
                    escaped = false;
                } else if c == '\\' && q == '"' {
                    escaped = true;
                } else if c == q {
                    quote = None;
                }
            }
            None => match c {
                '"' | '\'' => quote = Some(c),
                '[' | '{' => depth += 1,
                ']' | '}' => depth -= 1,
                ',' if depth == 0 => {
                    parts.push(&list[start..i]);
                    start = i + 1;
                }
                _ => {}
            },
        }
    }
    parts.push(&list[start..]);
    parts
}

/// A bare word, read as a string where TOML would need quotes (`controller.law=rhc`).
fn bare_word(s: &str) -> bool {
    s.chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '+'))
}

/// One value as written on the command line: a TOML value (number, boolean, quoted string,
/// array, inline table), or a bare word as a string. Which type the key takes is left to
/// the scenario reader.
fn parse_value(text: &str) -> Result<Value, String> {
    let parsed = format!("v = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"));
    let digits = text.strip_prefix(['+', '-']).unwrap_or(text);
    let toml = match parsed {
        Some(v) => v,
        // A whole number TOML could not hold, not a word: said so, rather than passed on
        // as a string for the reader to call "not a whole number".
        None if !digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit()) => {
            return Err(format!(
                "{text} is beyond the integers of a TOML document (-2^63 to 2^63 - 1)"
            ));
        }
        None if bare_word(text) => toml::Value::String(text.to_string()),
        None => {
            return Err(format!(
                "`{}` is not a TOML value (a number, true or false, a word or a \"quoted \
                 string\", an [array])",
                text::snippet(text)
            ));
        }
    };
    let shown = match &toml {
        toml::Value::String(s) => s.clone(),
        _ => text.to_string(),
    };
    Ok(Value { shown, toml })
}

impl Setting {
    /// Parses `KEY=V1,V2,...`. The error is one line naming the argument.
    pub fn parse(arg: &str) -> Result<Self, String> {
        if arg.chars().any(char::is_control) {
            return Err(
                "a --set argument is one line: no line breaks or other control characters".into(),
            );
        }
        let (key, list) = arg
            .split_once('=')
            .ok_or("no `=`: write KEY=V1,V2,... (e.g. weights.q_dz=0,10,100)")?;
        let key = key.trim();
        if key.is_empty() {
            return Err("no key before `=` (e.g. weights.q_dz=0,10,100)".into());
        }
        let steps = keypath::parse(key)?;
        if list.trim().is_empty() {
            return Err(format!("{key}: no values after `=` (e.g. {key}=1,2)"));
        }
        let values = split_values(list)
            .into_iter()
            .enumerate()
            .map(|(i, v)| {
                let v = v.trim();
                if v.is_empty() {
                    Err(format!("{key}: value {} of the list is empty", i + 1))
                } else {
                    parse_value(v).map_err(|e| format!("{key}: {e}"))
                }
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            key: keypath::describe(&steps),
            list: list.trim().to_string(),
            steps,
            values,
        })
    }

    /// Whether the setting gives `key`: the key itself, a key below it or a table above it
    /// (`sensor = {...}` gives `sensor.seed`).
    fn touches(&self, key: &str) -> bool {
        keypath::overlaps(&self.key, key)
    }
}

/// One point of the grid: the index of its value of each setting, and its scenario.
#[derive(Clone, Debug)]
struct Point {
    values: Vec<usize>,
    scenario: Scenario,
}

/// The study's runs, checked, before they run.
#[derive(Clone, Debug)]
pub struct Plan {
    scenario: String,
    settings: Vec<Setting>,
    points: Vec<Point>,
    tolerances: Option<Tolerances>,
}

/// The index vectors of the cartesian product, the first list varying slowest.
fn grid(sizes: &[usize]) -> Vec<Vec<usize>> {
    let mut points = vec![Vec::new()];
    for &n in sizes {
        points = points
            .into_iter()
            .flat_map(|p| {
                (0..n).map(move |i| {
                    let mut q = p.clone();
                    q.push(i);
                    q
                })
            })
            .collect();
    }
    points
}

/// The grid's errors that need no scenario: a key given twice, a key the study cannot vary,
/// a grid over [`MAX_POINTS`]. Returns the number of points.
fn check_grid(settings: &[Setting], overrides: &Overrides) -> Result<usize, String> {
    if settings.is_empty() {
        return Err("no --set: give at least one KEY=V1,V2,...".into());
    }
    for (i, s) in settings.iter().enumerate() {
        if let Some(other) = settings[..i].iter().find(|o| o.touches(&s.key)) {
            return Err(format!(
                "--set {}={}: given twice (also as --set {}={}); give one list per key",
                s.key,
                text::snippet(&s.list),
                other.key,
                text::snippet(&other.list)
            ));
        }
        if s.touches("sweep") {
            return Err(format!(
                "--set {}={}: the [sweep] table configures pvfc sweep and the study's tolerances, \
                 one set for the whole grid; edit it in the file",
                s.key,
                text::snippet(&s.list)
            ));
        }
        if overrides.duration.is_some()
            && (s.touches("time.duration") || s.touches("time.cost_interval"))
        {
            return Err(format!(
                "--set {}={} and --duration: --duration sets time.duration and clips \
                 time.cost_interval; give one of the two",
                s.key,
                text::snippet(&s.list)
            ));
        }
    }
    let mut total: usize = 1;
    for s in settings {
        total = total
            .checked_mul(s.values.len())
            .filter(|&n| n <= MAX_POINTS)
            .ok_or_else(|| {
                let sizes: Vec<String> = settings
                    .iter()
                    .map(|s| s.values.len().to_string())
                    .collect();
                format!(
                    "the grid of {} points is too large: at most {MAX_POINTS} points (each a \
                     full run); use fewer values",
                    sizes.join(" x ")
                )
            })?;
    }
    Ok(total)
}

/// Plans a study of scenario text `text` (read from `path`, which labels the errors; `base`
/// is that text loaded with `overrides`, which gives the name and the tolerances): every
/// point loaded and checked, with `overrides` (the command line's `--duration`) applied to
/// each. The error is one line: the grid's (`--set KEY: ...`) or the scenario reader's for
/// the first point that fails (`PATH with --set KEY=VALUE: KEY = VALUE: REASON`).
pub fn plan(
    base: &Scenario,
    text: &str,
    path: &str,
    settings: Vec<Setting>,
    overrides: &Overrides,
) -> Result<Plan, String> {
    let total = check_grid(&settings, overrides)?;
    let file: ScenarioFile =
        parse_file(text, path, &Overrides::default()).map_err(|e| e.to_string())?;
    let keypath::Document {
        table: doc,
        big_seed,
    } = keypath::document(&file).map_err(|e| format!("{path}: cannot be edited by --set: {e}"))?;
    let mut overrides = *overrides;
    if !settings.iter().any(|s| s.touches(keypath::SEED)) {
        overrides.seed = overrides.seed.or(big_seed);
    }
    let overrides = &overrides;
    let sizes: Vec<usize> = settings.iter().map(|s| s.values.len()).collect();
    let mut points = Vec::with_capacity(total);
    for values in grid(&sizes) {
        let mut edited = doc.clone();
        let mut label = path.to_string();
        for (s, &v) in settings.iter().zip(&values) {
            let value = &s.values[v];
            let _ = write!(label, " --set {}={}", s.key, value.shown);
            keypath::set(&mut edited, &s.steps, Some(value.toml.clone())).map_err(|reason| {
                format!("--set {}={}: {reason}", s.key, text::snippet(&value.shown))
            })?;
        }
        let label = label.replacen(" --set", " with --set", 1);
        let edited_text = toml::to_string(&edited)
            .map_err(|e| format!("{label}: cannot write the scenario as TOML: {e}"))?;
        let scenario = Scenario::from_toml(&edited_text, &label, overrides)
            .map_err(|e| e.without_positions().to_string())?;
        points.push(Point { values, scenario });
    }
    Ok(Plan {
        scenario: base.name.clone(),
        settings,
        points,
        tolerances: base.sweep.as_ref().map(Tolerances::of),
    })
}

impl Plan {
    /// Number of runs (one per point).
    pub fn run_count(&self) -> usize {
        self.points.len()
    }

    /// The scenario's name.
    pub fn scenario(&self) -> &str {
        &self.scenario
    }

    /// The warnings of the points' validation, each once, in the order first met.
    pub fn warnings(&self) -> Vec<&str> {
        let mut seen: Vec<&str> = Vec::new();
        for w in self.points.iter().flat_map(|p| &p.scenario.warnings) {
            if !seen.contains(&w.as_str()) {
                seen.push(w);
            }
        }
        seen
    }

    /// Runs every point on rayon's current pool. When `stop` answers yes the finished
    /// points are kept (module documentation); [`SweepError::Interrupted`] when none had.
    pub fn run(
        &self,
        stop: &(dyn Fn() -> bool + Sync),
        done: &(dyn Fn() + Sync),
    ) -> Result<Study, SweepError> {
        // Without tolerances every completed run in view is a success by these (a NaN
        // error aside); its outcome is then written as not judged ([`outcome_name`]).
        let tol = self.tolerances.unwrap_or(Tolerances {
            position: f64::INFINITY,
            rotation_deg: f64::INFINITY,
        });
        let make = |p: &Point| p.scenario.clone();
        let records = sweep::run_until_stopped(&self.points, &make, tol, stop, done);
        if !self.points.is_empty() && records.iter().all(Option::is_none) {
            return Err(SweepError::Interrupted);
        }
        Ok(Study {
            plan: self.clone(),
            records,
        })
    }
}

/// A completed (or stopped) study.
#[derive(Clone, Debug)]
pub struct Study {
    plan: Plan,
    /// One per point, `None` for a point stopped or never started.
    records: Vec<Option<RunRecord>>,
}

/// Columns of `study.csv` after the varied keys.
const CSV_COLUMNS: &str = "outcome,final_position_error,final_rotation_error_deg,cost_planned,\
                           cost_final,max_abs_eta,seconds_outside_fov,max_residual,\
                           failure_time,failure";

impl Study {
    /// Points that finished.
    pub fn finished(&self) -> usize {
        self.records.iter().filter(|r| r.is_some()).count()
    }

    /// Points of the grid.
    pub fn requested(&self) -> usize {
        self.records.len()
    }

    /// Whether some point did not finish (the runner was stopped).
    pub fn interrupted(&self) -> bool {
        self.finished() < self.requested()
    }

    /// The finished points with their records, in grid order.
    fn rows(&self) -> impl Iterator<Item = (&Point, &RunRecord)> {
        self.plan
            .points
            .iter()
            .zip(&self.records)
            .filter_map(|(p, r)| Some((p, r.as_ref()?)))
    }

    /// A record's outcome as written: the sweep's name, or `not_judged` for a completed run
    /// in view without a stall when the file has no tolerances to judge convergence by.
    fn outcome_name(&self, r: &RunRecord) -> &'static str {
        match (self.plan.tolerances, r.outcome) {
            (None, Outcome::Success | Outcome::NotConverged) => "not_judged",
            (_, o) => o.name(),
        }
    }

    /// `study.csv`: one row per finished point, the varied keys' values first (in `--set`
    /// order), then the run's figures in full precision (the shortest text that reads back
    /// to the same number; `NaN` for a failed run's).
    pub fn csv(&self) -> String {
        let mut s = String::new();
        for set in &self.plan.settings {
            // A key of the schema has no comma or quote; quoted if one had.
            let key = if set.key.contains([',', '"']) {
                text::csv_quoted(&set.key, false)
            } else {
                set.key.clone()
            };
            let _ = write!(s, "{key},");
        }
        s.push_str(CSV_COLUMNS);
        s.push('\n');
        for (p, r) in self.rows() {
            for (set, &v) in self.plan.settings.iter().zip(&p.values) {
                let value = &set.values[v];
                let cell = match value.toml {
                    toml::Value::String(_) | toml::Value::Array(_) | toml::Value::Table(_) => {
                        text::csv_quoted(&value.shown, true)
                    }
                    _ => value.shown.clone(),
                };
                let _ = write!(s, "{cell},");
            }
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{}",
                self.outcome_name(r),
                r.final_position_error,
                r.final_rotation_error_deg,
                r.cost_planned,
                r.cost_final,
                r.max_abs_eta,
                r.seconds_outside_fov,
                r.max_residual,
                r.failure_time.map_or(String::new(), |t| t.to_string()),
                text::csv_quoted(r.failure.as_deref().unwrap_or(""), false)
            );
        }
        s
    }

    /// `study.md`: what was varied, how many points ran, and the table of outcomes.
    pub fn table(&self) -> String {
        let p = &self.plan;
        let mut t = String::new();
        if self.interrupted() {
            let _ = writeln!(
                t,
                "interrupted: {} of {} points finished; the others are not listed\n",
                self.finished(),
                self.requested()
            );
        }
        let varied: Vec<String> = p
            .settings
            .iter()
            .map(|s| {
                let values: Vec<&str> = s.values.iter().map(|v| v.shown.as_str()).collect();
                format!("`{}` over {}", s.key, values.join(", "))
            })
            .collect();
        // The simulated time, when the points share it (a study of time.duration has its
        // own per point, in that column).
        let durations: Vec<f64> = p
            .points
            .iter()
            .map(|q| q.scenario.steps() as f64 * q.scenario.dt)
            .collect();
        let each = match durations.first() {
            Some(&d) if durations.iter().all(|&e| e == d) => format!(" of {} s each", text::num(d)),
            _ => String::new(),
        };
        let _ = writeln!(
            t,
            "Study of scenario `{}`: {} varied ({}); {}{each} ran.\n",
            p.scenario,
            text::count(p.settings.len(), "key", "keys"),
            varied.join("; "),
            text::count(self.finished(), "point", "points"),
        );
        let judged = match p.tolerances {
            Some(tol) => format!(
                "judged against the file's [sweep] tolerances ({} m, {} deg)",
                text::num(tol.position),
                text::num(tol.rotation_deg)
            ),
            None => "convergence not judged (the file has no [sweep] tolerances)".into(),
        };
        let _ = writeln!(
            t,
            "Outcome as in pvfc sweep, {judged}; cost (29) against g_cd(t) and against g_cd_f; \
             max |eta| is the image-plane field-of-view measure (1 is the edge); max |F| the \
             largest optimality residual.\n"
        );
        t.push('|');
        for s in &p.settings {
            let _ = write!(t, " {} |", s.key);
        }
        t.push_str(
            " outcome | final position error [mm] | final rotation error [deg] | cost (29) vs \
             g_cd(t) | cost (29) vs g_cd_f | max abs eta | max abs F | failure |\n|",
        );
        t.push_str(&"---|".repeat(p.settings.len() + 8));
        t.push('\n');
        let num = |v: f64| text::table_num(v, 2, Some("-"));
        for (point, r) in self.rows() {
            t.push('|');
            for (s, &v) in p.settings.iter().zip(&point.values) {
                let _ = write!(t, " {} |", text::one_line(&s.values[v].shown));
            }
            let failure = match (&r.failure, r.failure_time) {
                (Some(f), Some(time)) => format!("at {} s: {f}", text::num(time)),
                (Some(f), None) => f.clone(),
                (None, _) => "-".into(),
            };
            let _ = writeln!(
                t,
                " {} | {} | {} | {} | {} | {} | {} | {} |",
                self.outcome_name(r),
                num(1e3 * r.final_position_error),
                num(r.final_rotation_error_deg),
                num(r.cost_planned),
                num(r.cost_final),
                num(r.max_abs_eta),
                num(r.max_residual),
                failure.replace('|', "\\|")
            );
        }
        t
    }

    /// The points' series in the figure of key `k`: one per combination of the values of
    /// the other keys that vary (those given more than one value), numbered in the
    /// grid's order, with a label naming that combination (`controller.planner = true,
    /// rhc.n = 20`). With no other varied key, every point is in the one series `0`,
    /// labelled by nothing.
    fn series_apart_from(&self, k: usize) -> (impl Fn(&Point) -> usize + '_, Vec<String>) {
        let settings = &self.plan.settings;
        let others: Vec<usize> = (0..settings.len())
            .filter(|&o| o != k && settings[o].values.len() > 1)
            .collect();
        // Mixed radix over the other varied keys, the first slowest (the grid's order).
        let sizes: Vec<usize> = others.iter().map(|&o| settings[o].values.len()).collect();
        let labels: Vec<String> = grid(&sizes)
            .iter()
            .map(|combo| {
                let parts: Vec<String> = others
                    .iter()
                    .zip(combo)
                    .map(|(&o, &v)| {
                        format!("{} = {}", settings[o].key, settings[o].values[v].shown)
                    })
                    .collect();
                parts.join(", ")
            })
            .collect();
        let index = move |point: &Point| {
            others
                .iter()
                .zip(&sizes)
                .fold(0, |acc, (&o, &n)| acc * n + point.values[o])
        };
        (index, labels)
    }

    /// The figures: for each key whose values are all numbers, `final_error_KEY.svg`, the
    /// final errors of the finished points against its value ([`sweep_figures::against_key`]);
    /// none for a key of words, booleans or arrays.
    fn figures(&self) -> Files {
        let p = &self.plan;
        p.settings
            .iter()
            .enumerate()
            .filter_map(|(k, set)| {
                let numbers: Vec<f64> = set
                    .values
                    .iter()
                    .map(|v| match v.toml {
                        toml::Value::Integer(i) => Some(i as f64),
                        toml::Value::Float(f) => Some(f),
                        _ => None,
                    })
                    .collect::<Option<_>>()?;
                let (series, labels) = self.series_apart_from(k);
                let points: Vec<StudyPoint<'_>> = self
                    .rows()
                    .map(|(point, r)| StudyPoint {
                        value: numbers[point.values[k]],
                        series: series(point),
                        outcome: (r.outcome, self.outcome_name(r)),
                        position: r.final_position_error,
                        rotation_deg: r.final_rotation_error_deg,
                    })
                    .collect();
                let title = format!(
                    "Final errors against {}: study of {}, {}",
                    set.key,
                    p.scenario,
                    text::count(points.len(), "point", "points")
                );
                // A file name of the key: its letters, digits, `.` and `_`, all else `_`.
                let stem: String = set
                    .key
                    .chars()
                    .map(|c| {
                        if c.is_ascii_alphanumeric() || c == '.' {
                            c
                        } else {
                            '_'
                        }
                    })
                    .collect();
                let svg = sweep_figures::against_key(&title, &set.key, &points, &labels);
                Some((format!("final_error_{stem}.svg"), svg.into_bytes()))
            })
            .collect()
    }

    /// The output files: `study.csv`, `study.md` and a figure per numeric key,
    /// `final_error_KEY.svg`.
    pub fn files(&self) -> Files {
        let mut files = vec![
            ("study.csv".into(), self.csv().into_bytes()),
            ("study.md".into(), self.table().into_bytes()),
        ];
        files.extend(self.figures());
        files
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_split_at_top_level_commas_only() {
        assert_eq!(split_values("0,10,1e3"), ["0", "10", "1e3"]);
        assert_eq!(split_values("[0,0,-1], [1,2,3]"), ["[0,0,-1]", " [1,2,3]"]);
        assert_eq!(split_values(r#""a,b",'c,d',e"#), [r#""a,b""#, "'c,d'", "e"]);
        assert_eq!(split_values(r#""a\",b",c"#), [r#""a\",b""#, "c"]);
    }

    #[test]
    fn values_are_toml_or_bare_words() {
        let s = Setting::parse("controller.law=passivity,\"rhc\"").unwrap();
        assert_eq!(s.values[0].toml, toml::Value::String("passivity".into()));
        assert_eq!(s.values[1].shown, "rhc");
        let s = Setting::parse("rhc.n=10, 2.5,true").unwrap();
        assert_eq!(s.values[0].toml, toml::Value::Integer(10));
        assert_eq!(s.values[1].toml, toml::Value::Float(2.5));
        assert_eq!(s.values[2].toml, toml::Value::Boolean(true));
        assert!(Setting::parse("rhc.n").unwrap_err().contains("no `=`"));
        assert!(Setting::parse("rhc.n=").unwrap_err().contains("no values"));
        assert!(Setting::parse("rhc.n=1,,2").unwrap_err().contains("empty"));
        assert!(
            Setting::parse("rhc.n=1\n2")
                .unwrap_err()
                .contains("one line")
        );
        assert!(
            Setting::parse("rhc.n=[1")
                .unwrap_err()
                .contains("not a TOML value")
        );
        assert!(Setting::parse("=1").unwrap_err().contains("no key"));
        assert!(
            Setting::parse("sensor.seed=18446744073709551615")
                .unwrap_err()
                .contains("beyond the integers")
        );
    }

    #[test]
    fn the_grid_is_the_product_first_list_slowest() {
        assert_eq!(
            grid(&[2, 3]),
            [[0, 0], [0, 1], [0, 2], [1, 0], [1, 1], [1, 2]]
        );
        let set = |a: &str| Setting::parse(a).unwrap();
        let o = Overrides::default();
        assert_eq!(
            check_grid(&[set("rhc.n=1,2"), set("rhc.kmax=1,2,3")], &o),
            Ok(6)
        );
        assert!(
            check_grid(&[set("rhc.n=1"), set("rhc.n=2")], &o)
                .unwrap_err()
                .contains("given twice")
        );
        assert!(
            check_grid(&[set("initial.g_co=1"), set("initial.g_co.p=2")], &o)
                .unwrap_err()
                .contains("given twice")
        );
        let many = |key: &str| set(&format!("{key}={}", vec!["1"; 101].join(",")));
        assert!(
            check_grid(&[many("rhc.n"), many("rhc.kmax")], &o)
                .unwrap_err()
                .contains("101 x 101")
        );
        assert!(check_grid(&[set("sweep.position_tolerance=1")], &o).is_err());
        // A table above a key gives it too.
        let d = Overrides {
            duration: Some(1.0),
            ..Overrides::default()
        };
        assert!(check_grid(&[set("time={duration = 2}")], &d).is_err());
        assert!(check_grid(&[set("time.dt=0.001")], &d).is_ok());
        assert!(set("sensor={seed = 1}").touches("sensor.seed"));
        assert!(set("sensor.seed=1").touches("sensor.seed"));
        assert!(!set("sensor.noise_std=1").touches("sensor.seed"));
        assert!(!set("sensor.seeds=1").touches("sensor.seed"));
    }
}
