//! Where an output folder came from: `provenance.json` and a copy of every scenario file
//! the run read, under `scenarios/` in the output folder, so that the run can be repeated
//! from the output alone.
//!
//! `provenance.json` holds the program's name and version, the source commit it was built
//! from (`git describe --always --dirty` at build time, `unknown` for a build outside a
//! repository), the command line, the current folder, and for each scenario file the path
//! as given, the resolved absolute path, its size, its SHA-256 and the name of its copy;
//! `pvfc reproduce` also records the scenarios folder it used and why it chose it.
//!
//! These files are added beside a command's other outputs, which stay free of anything
//! that changes from one build or one machine to the next (a checked-in copy of a table or
//! a summary is compared byte for byte).

use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest as _, Sha256};

use crate::output::Files;
use crate::scenario::{Overrides, Scenario, ScenarioError, read_text};

/// The program's name in `provenance.json`.
pub const PROGRAM: &str = "pvfc";
/// The program's version (`CARGO_PKG_VERSION`).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
/// The source commit the program was built from (see `sim/build.rs`), `unknown` when the
/// build had no git repository.
pub const COMMIT: &str = env!("PVFC_COMMIT");
/// The output folder's subfolder that holds the copies of the scenario files.
pub const COPIES: &str = "scenarios";

/// The lowercase hexadecimal SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A scenario file a run read: where, and the exact bytes it parsed.
#[derive(Clone, Debug)]
pub struct Input {
    /// The path as given (on the command line, or the scenarios folder joined with the
    /// file's name).
    pub given: PathBuf,
    /// The file's name inside the output's `scenarios/` folder.
    pub copy: String,
    /// The bytes read.
    pub bytes: Vec<u8>,
    /// A copy compiled into the program (Python's `pvfc.reproduce` without a scenarios
    /// folder), not a file: recorded as such instead of a resolved path.
    pub compiled: bool,
}

impl Input {
    /// `bytes` read from `given`, copied as `scenarios/` + the file's name.
    pub fn new(given: &Path, bytes: Vec<u8>) -> Self {
        let name = given.file_name().map_or_else(
            || "scenario.toml".into(),
            |n| n.to_string_lossy().into_owned(),
        );
        Self {
            given: given.to_path_buf(),
            copy: format!("{COPIES}/{name}"),
            bytes,
            compiled: false,
        }
    }

    /// The copy of scenario file `name` (`paper-simulation.toml`) compiled into the
    /// program, `bytes` its text.
    pub fn compiled(name: &str, bytes: Vec<u8>) -> Self {
        Self {
            compiled: true,
            ..Self::new(Path::new(name), bytes)
        }
    }
}

/// Reads and checks scenario file `path`, keeping the bytes it parsed for the output's
/// provenance (so that the hash and the copy are of what was parsed).
pub fn read_scenario(
    path: &Path,
    overrides: &Overrides,
) -> Result<(Scenario, Input), ScenarioError> {
    let text = read_text(path)?;
    let scenario = Scenario::from_toml(&text, &path.display().to_string(), overrides)?;
    Ok((scenario, Input::new(path, text.into_bytes())))
}

/// What `provenance.json` gives as the resolved path of a compiled-in scenario.
const COMPILED: &str = "(compiled into the program)";

/// How `pvfc reproduce` chose its scenarios folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FolderChoice {
    /// Given by `--scenarios`.
    Given,
    /// `./scenarios`, found in the current folder.
    CurrentFolder,
    /// The build tree's `scenarios/` (no `--scenarios`, none in the current folder).
    BuildTree,
    /// The copies compiled into the program (Python's `pvfc.reproduce` with no scenarios
    /// folder given or in the current folder).
    Compiled,
}

impl FolderChoice {
    fn reason(self) -> &'static str {
        match self {
            Self::Given => "given by --scenarios",
            Self::CurrentFolder => "no --scenarios; found ./scenarios in the current folder",
            Self::BuildTree => {
                "no --scenarios and no ./scenarios/paper-simulation.toml in the current \
                 folder; the scenarios folder of the source tree the program was built from"
            }
            Self::Compiled => {
                "no scenarios folder given and no ./scenarios/paper-simulation.toml in the \
                 current folder; the copies compiled into the program"
            }
        }
    }
}

/// What `provenance.json` records besides the program.
#[derive(Clone, Debug, Default)]
pub struct Provenance {
    /// The scenario files read, in order.
    pub inputs: Vec<Input>,
    /// `pvfc reproduce`'s scenarios folder and how it was chosen.
    pub folder: Option<(PathBuf, FolderChoice)>,
}

#[derive(Serialize)]
struct ScenarioRecord {
    path: String,
    resolved: String,
    bytes: usize,
    sha256: String,
    copy: String,
}

#[derive(Serialize)]
struct FolderRecord {
    path: String,
    resolved: String,
    chosen: &'static str,
    reason: &'static str,
}

#[derive(Serialize)]
struct Record {
    program: &'static str,
    version: &'static str,
    commit: &'static str,
    command_line: Vec<String>,
    current_folder: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    scenarios_folder: Option<FolderRecord>,
    scenarios: Vec<ScenarioRecord>,
}

/// `path` absolute with its links resolved; absolute as it stands when it cannot be
/// resolved (it went away); as given when not even that.
fn resolved(path: &Path) -> String {
    std::fs::canonicalize(path)
        .or_else(|_| std::path::absolute(path))
        .unwrap_or_else(|_| path.to_path_buf())
        .display()
        .to_string()
}

impl Provenance {
    /// `provenance.json` for a run started with `command_line`, and the copies of the
    /// scenario files, as output files.
    pub fn files(&self, command_line: Vec<String>) -> Files {
        let record = Record {
            program: PROGRAM,
            version: VERSION,
            commit: COMMIT,
            command_line,
            current_folder: std::env::current_dir()
                .map(|d| d.display().to_string())
                .unwrap_or_default(),
            scenarios_folder: self.folder.as_ref().map(|(dir, choice)| FolderRecord {
                path: dir.display().to_string(),
                resolved: match choice {
                    FolderChoice::Compiled => COMPILED.to_string(),
                    _ => resolved(dir),
                },
                chosen: match choice {
                    FolderChoice::Given => "given",
                    FolderChoice::CurrentFolder => "current folder",
                    FolderChoice::BuildTree => "build tree",
                    FolderChoice::Compiled => "compiled in",
                },
                reason: choice.reason(),
            }),
            scenarios: self
                .inputs
                .iter()
                .map(|i| ScenarioRecord {
                    path: i.given.display().to_string(),
                    resolved: if i.compiled {
                        COMPILED.to_string()
                    } else {
                        resolved(&i.given)
                    },
                    bytes: i.bytes.len(),
                    sha256: sha256_hex(&i.bytes),
                    copy: i.copy.clone(),
                })
                .collect(),
        };
        let json = serde_json::to_string_pretty(&record).unwrap_or_else(|_| "{}".into());
        let mut files: Files = vec![("provenance.json".into(), (json + "\n").into_bytes())];
        files.extend(
            self.inputs
                .iter()
                .map(|i| (i.copy.clone(), i.bytes.clone())),
        );
        files
    }
}

/// What decides the names of the files a command writes, from its command line: the
/// command (`simulate`, `reproduce`, `sweep`, `assumptions`, `study`; Python's
/// `pvfc.reproduce` writes what `reproduce` does), for `sweep` whether it ran the sweep or
/// wrote the files of one sample, which are named by it (`sweep --sample 3 --seed 1`), and
/// for `study` its keys, which name its figures (`study --set rhc.n --set weights.q_dz`,
/// the values left out: they change what the files hold). The other
/// options change what the files hold, not their names, so a second command of the same
/// kind into a folder replaces every file of the first. `None` for a line that names no
/// command.
pub fn output_kind(line: &[String]) -> Option<String> {
    let first = line.first()?;
    if let Some(call) = first.strip_prefix("pvfc.") {
        return Some(call.to_string());
    }
    let command = line.get(1)?;
    let value = |option: &str| -> Option<&str> {
        let at = line.iter().position(|a| a == option);
        match at {
            Some(i) => line.get(i + 1).map(String::as_str),
            None => line
                .iter()
                .find_map(|a| a.strip_prefix(option)?.strip_prefix('=')),
        }
    };
    Some(match (command.as_str(), value("--sample")) {
        ("sweep", Some(index)) => format!(
            "sweep --sample {index} --seed {}",
            value("--seed").unwrap_or("?")
        ),
        ("study", _) => {
            let mut kind = command.clone();
            let mut args = line.iter().skip(2);
            while let Some(a) = args.next() {
                let set = match a.strip_prefix("--set") {
                    Some("") => args.next().map(String::as_str),
                    Some(joined) => joined.strip_prefix('='),
                    None => None,
                };
                if let Some(set) = set {
                    let key = set.split_once('=').map_or(set, |(k, _)| k);
                    kind.push_str(&format!(" --set {}", key.trim()));
                }
            }
            kind
        }
        _ => command.clone(),
    })
}

/// What the `provenance.json` of an output folder says of the command that wrote it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Earlier {
    /// Its command line as recorded, the program's path shortened to `pvfc`.
    pub command: String,
    /// What its files' names depend on ([`output_kind`]).
    pub kind: String,
    /// Its copies of the scenario files read (`scenarios/NAME`).
    pub copies: Vec<String>,
}

impl Earlier {
    /// The record of output folder `out`; `None` when it has no `provenance.json`, or one
    /// that names no command. The record is read as a scenario file is ([`read_text`]: a
    /// regular file of at most 1 MiB), since anything may have that name: a FIFO would
    /// block the run before it began, a link to `/dev/zero` fill the memory.
    pub fn read(out: &Path) -> Option<Self> {
        let text = read_text(&out.join("provenance.json")).ok()?;
        let record: serde_json::Value = serde_json::from_str(&text).ok()?;
        let line: Vec<String> = record
            .get("command_line")?
            .as_array()?
            .iter()
            .filter_map(|a| a.as_str().map(str::to_string))
            .collect();
        let kind = output_kind(&line)?;
        let copies = record
            .get("scenarios")
            .and_then(|s| s.as_array())
            .into_iter()
            .flatten()
            .filter_map(|s| s.get("copy")?.as_str().map(str::to_string))
            .collect();
        let mut shown = line;
        if !shown[0].starts_with("pvfc.") {
            shown[0] = PROGRAM.to_string();
        }
        Some(Self {
            command: shown.join(" "),
            kind,
            copies,
        })
    }

    /// Whether a command of `kind` that copies `copies` writes another set than this
    /// record's: another kind of command (a sample's seed counts too: its files under the
    /// same names are then another draw's), or a scenario copy of another name. The folder
    /// keeps files of other names (`crate::output`) while the record is replaced, so the
    /// earlier set's files that the new one does not replace would no longer be described.
    pub fn differs(&self, kind: &str, copies: &[&str]) -> bool {
        self.kind != kind || self.copies.iter().any(|c| !copies.contains(&c.as_str()))
    }
}

/// The program's command line, each argument as text (a non-UTF-8 one lossily).
pub fn command_line() -> Vec<String> {
    std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_known_bytes() {
        // FIPS 180-2's examples.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }

    fn line(args: &[&str]) -> Vec<String> {
        args.iter().map(|a| a.to_string()).collect()
    }

    #[test]
    fn the_kind_of_an_output_is_its_command_and_a_sweeps_sample() {
        let kind = |args: &[&str]| output_kind(&line(args));
        assert_eq!(
            kind(&["/bin/pvfc", "simulate", "a.toml", "--seed", "3"]).unwrap(),
            "simulate"
        );
        assert_eq!(kind(&["pvfc", "reproduce"]).unwrap(), "reproduce");
        assert_eq!(kind(&["pvfc.reproduce", "out=x"]).unwrap(), "reproduce");
        let full = ["pvfc", "sweep", "a.toml", "--samples", "9", "--seed", "1"];
        assert_eq!(kind(&full).unwrap(), "sweep");
        let one = ["pvfc", "sweep", "a.toml", "--seed", "1", "--sample", "3"];
        assert_eq!(kind(&one).unwrap(), "sweep --sample 3 --seed 1");
        let joined = ["pvfc", "sweep", "a.toml", "--seed=2", "--sample=3"];
        assert_eq!(kind(&joined).unwrap(), "sweep --sample 3 --seed 2");
        let study = [
            "pvfc",
            "study",
            "a.toml",
            "--set",
            "rhc.n=1,2",
            "--set=rhc.kmax=3",
        ];
        assert_eq!(kind(&study).unwrap(), "study --set rhc.n --set rhc.kmax");
        assert_eq!(kind(&["pvfc"]), None);
    }

    #[test]
    fn files_hold_the_record_and_the_copies() {
        let p = Provenance {
            inputs: vec![Input::new(Path::new("x/abc.toml"), b"abc".to_vec())],
            folder: Some((PathBuf::from("x"), FolderChoice::Given)),
        };
        let files = p.files(vec!["pvfc".into(), "reproduce".into()]);
        assert_eq!(files.len(), 2);
        assert_eq!(files[1], ("scenarios/abc.toml".into(), b"abc".to_vec()));
        let v: serde_json::Value = serde_json::from_slice(&files[0].1).unwrap();
        assert_eq!(v["program"], "pvfc");
        assert_eq!(v["version"], VERSION);
        assert_eq!(v["command_line"][1], "reproduce");
        assert_eq!(v["scenarios_folder"]["chosen"], "given");
        assert_eq!(v["scenarios"][0]["path"], "x/abc.toml");
        assert_eq!(v["scenarios"][0]["bytes"], 3);
        assert_eq!(v["scenarios"][0]["copy"], "scenarios/abc.toml");
        assert_eq!(
            v["scenarios"][0]["sha256"],
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
