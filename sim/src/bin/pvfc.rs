//! `pvfc`: run a scenario, or reproduce the paper's tables and figures.
//!
//! ```text
//! pvfc simulate SCENARIO [--controller passivity|rhc] [--planner on|off] [--horizon T]
//!               [--duration S] [--seed N] [--out DIR] [--json]
//! pvfc reproduce [--out DIR] [--scenarios DIR]
//! pvfc sweep SCENARIO --samples N --seed S [--out DIR] [--threads N] [--duration S]
//! pvfc sweep SCENARIO --sample I --seed S [--out DIR] [--duration S]
//! pvfc assumptions SCENARIO [--out DIR] [--threads N]
//! pvfc study SCENARIO --set KEY=V1,V2,... [--set KEY=...] [--out DIR] [--threads N]
//!            [--duration S]
//! ```
//!
//! `sweep --sample I` runs nothing: it writes sample I's scenario file per scheme
//! (`sample-I-REFERENCE-LAW.toml`, see `pvfc_sim::sweep::sample_file`), which `simulate`
//! runs as the sweep ran that sample.
//!
//! Errors (bad file, bad value, bad command line, a point crossing the image plane, a solver
//! failure) are one line on stderr and a non-zero exit: 2 for a rejected scenario or command
//! line, 1 for a run or write failure, 128 + the signal's number (130, 143, 129) when
//! SIGINT, SIGTERM or SIGHUP stopped it. The output folder changes only when everything has
//! been written: it then holds the complete new set, otherwise exactly its old contents (see
//! `pvfc_sim::output`). Two exceptions keep work that would otherwise be lost. A `simulate`
//! run that fails after its first period writes the set of the periods before the failure
//! (its summary names the failure) and still exits 1. A `sweep` stopped by a signal keeps
//! the first samples whose runs all finished (`pvfc_sim::sweep::sweep_until_stopped`),
//! writes their complete output set flagged as interrupted (`sweep.json`: `"interrupted":
//! true`, `"samples_requested"`; `sweep.md`: a first line saying so), says `pvfc:
//! interrupted by SIGINT: kept the K finished samples of N in DIR`, and still exits with
//! 128 plus the signal's number; with no finished sample it leaves the folder as it was. A
//! `study` stopped so keeps its finished points likewise (`study.md`'s first line says how
//! many of the grid's points it lists).
//! Every output folder also gets `provenance.json` and a copy of each scenario file read
//! under `scenarios/` (see `pvfc_sim::provenance`).
//!
//! Progress goes to stderr: a bar on a terminal; otherwise (a pipe, a log, where no bar is
//! drawn) a plain line at every tenth of a `simulate`, `sweep`, `assumptions` or `study`
//! run and one line per run of `reproduce`, so a long run in a log shows how far it got.
//!
//! Text on stdout and stderr is written without ever panicking: a reader that went away
//! (`pvfc sweep .. 2>&1 | head -1`) must not throw away the study, whose results are the
//! output folder. A failed write of a progress or result line is ignored.

use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

use clap::error::ErrorKind;
use clap::{CommandFactory, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use pvfc_sim::output::{Files, Staging, check_destination};
use pvfc_sim::provenance::{self, FolderChoice, Input, Provenance};
use pvfc_sim::record::csv_header;
use pvfc_sim::reproduce::{FILES, Progress, check_inputs, reproduce, scenarios_folder};
use pvfc_sim::scenario::TakeOver;
use pvfc_sim::simulator::{Recording, Run, SimError, Summary, run_until_failure};
use pvfc_sim::study::Setting;
use pvfc_sim::sweep::{Outcome, SweepError};
use pvfc_sim::{LawKind, Overrides, RunResult, Scenario, figures, text};

/// `println!` that ignores a failed write (a closed pipe) instead of panicking.
macro_rules! say {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stdout().lock(), $($arg)*);
    }};
}

/// Text as it is (no newline added) on stdout, a failed write ignored as by `say!`.
fn say_text(text: &str) {
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

/// `eprintln!` that ignores a failed write (a closed pipe) instead of panicking.
macro_rules! say_err {
    ($($arg:tt)*) => {{
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// Samples `pvfc simulate` keeps in memory for its figures at most: a longer run keeps every
/// k-th period (and the last), so memory stays bounded for any duration while the CSV has
/// every period.
const FIGURE_SAMPLES: usize = 5000;

/// Most samples of a sweep (`--samples`), and one more than the largest `--sample`.
const MAX_SAMPLES: u64 = pvfc_sim::sweep::MAX_SAMPLES as u64;

/// Most worker threads (`--threads`): far beyond any machine this runs on, small enough
/// that a typo cannot ask for a thread per sample.
const MAX_THREADS: u64 = 1024;

/// The parser of a whole-number option whose values are `min` to `max`. Every other text
/// (negative, fractional, too large, not a number) gets one reason, `must be WHAT, a whole
/// number from MIN to MAX`, which [`clap_line`] prints after the option and the value:
/// clap's own would say `invalid digit found in string`, and without
/// `allow_negative_numbers` a `-1` would not even reach it (it reads as an unknown flag).
/// (Other text beginning with `-` still reads as a flag: `allow_hyphen_values` would take
/// `--seed --out` as a seed, and a missing value would then be reported as the next flag.)
fn whole(
    what: &'static str,
    min: u64,
    max: u64,
) -> impl Fn(&str) -> Result<u64, String> + Clone + Send + Sync + 'static {
    move |text: &str| {
        text.parse::<u64>()
            .ok()
            .filter(|v| (min..=max).contains(v))
            .ok_or_else(|| format!("must be {what}, a whole number from {min} to {max}"))
    }
}

/// The parser of an option in seconds: any number reaches the scenario's checks, which
/// name the option beside its key (`time.duration (--duration) = -1: ...`); text that is no
/// number is refused here.
fn seconds(text: &str) -> Result<f64, String> {
    text.parse::<f64>()
        .map_err(|_| "must be a number of seconds, e.g. 1.5".to_string())
}

#[derive(Parser)]
#[command(
    name = "pvfc",
    version,
    about = "Stabilizing predictive visual feedback control: closed-loop simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Controller {
    Passivity,
    Rhc,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Subcommand)]
enum Command {
    /// Run one scenario file; write its time series (CSV) and figures (SVG).
    Simulate {
        /// Scenario file (TOML), e.g. scenarios/paper-simulation.toml.
        scenario: PathBuf,
        /// Control law (default: the file's).
        #[arg(long, value_enum)]
        controller: Option<Controller>,
        /// Navigation-function planner: on (proposed) or off (constant target, ref. [13]); default: the file's.
        #[arg(long, value_enum)]
        planner: Option<OnOff>,
        /// Receding-horizon final horizon T in seconds (default: the file's).
        #[arg(long, allow_negative_numbers = true, value_parser = seconds)]
        horizon: Option<f64>,
        /// Simulated time in seconds (default: the file's; the cost interval is clipped to it).
        #[arg(long, allow_negative_numbers = true, value_parser = seconds)]
        duration: Option<f64>,
        /// Pixel-noise seed (default: the file's).
        #[arg(long, allow_negative_numbers = true, value_parser = whole("a seed", 0, u64::MAX))]
        seed: Option<u64>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Print the run's figures as one JSON object on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Monte Carlo field-of-view study: random starts from the file's [sweep] ranges, every
    /// scheme of the table run on each; write sweep.json, sweep.csv, sweep.md and figures.
    /// With --sample I instead: write sample I's scenario file for each scheme
    /// (sample-I-REFERENCE-LAW.toml), which `pvfc simulate` runs as the sweep ran it.
    #[command(group(clap::ArgGroup::new("count").required(true).args(["samples", "sample"])))]
    Sweep {
        /// Scenario file (TOML) with a [sweep] table, e.g. scenarios/paper-simulation.toml.
        scenario: PathBuf,
        /// Number of samples (each runs every scheme). SIGINT, SIGTERM or SIGHUP keeps the first
        /// samples whose runs all finished.
        #[arg(long, allow_negative_numbers = true, value_parser = whole("a number of samples", 1, MAX_SAMPLES))]
        samples: Option<u64>,
        /// Write the scenario files of sample I (0-based, as in sweep.csv) instead of running
        /// the sweep.
        #[arg(long, value_name = "I", allow_negative_numbers = true, value_parser = whole("a sample index", 0, MAX_SAMPLES - 1))]
        sample: Option<u64>,
        /// Seed of the samples' draws (sample i uses a seed derived from this and i).
        #[arg(long, allow_negative_numbers = true, value_parser = whole("a seed", 0, u64::MAX))]
        seed: u64,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Worker threads (default: one per core); the results do not depend on it.
        #[arg(long, conflicts_with = "sample", allow_negative_numbers = true, value_parser = whole("a number of worker threads", 1, MAX_THREADS))]
        threads: Option<u64>,
        /// Simulated time of each run in seconds (default: the file's).
        #[arg(long, allow_negative_numbers = true, value_parser = seconds)]
        duration: Option<f64>,
    },
    /// The paper's table under each of its unstated assumptions, one at a time, from the
    /// file's [sweep.assumptions] table; write assumptions.md, .csv and .json.
    Assumptions {
        /// Scenario file (TOML) with [reproduce] and [sweep.assumptions] tables.
        scenario: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Worker threads (default: one per core); the results do not depend on it.
        #[arg(long, allow_negative_numbers = true, value_parser = whole("a number of worker threads", 1, MAX_THREADS))]
        threads: Option<u64>,
    },
    /// Parameter study: one run of the file per point of the grid of --set values (the first
    /// --set varies slowest); write study.csv, study.md and a figure per numeric key.
    Study {
        /// Scenario file (TOML), e.g. scenarios/paper-simulation.toml.
        scenario: PathBuf,
        /// A dotted key of the scenario file and its values, comma-separated TOML values (a
        /// word for a string), e.g. weights.q_dz=0,10,100 or controller.law=passivity,rhc;
        /// repeat for a grid. Every point is checked as a file would be before any runs.
        /// SIGINT, SIGTERM or SIGHUP keeps the points that finished.
        #[arg(long = "set", value_name = "KEY=V1,V2,...", required = true, value_parser = Setting::parse)]
        set: Vec<Setting>,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Worker threads (default: one per core); the results do not depend on it.
        #[arg(long, allow_negative_numbers = true, value_parser = whole("a number of worker threads", 1, MAX_THREADS))]
        threads: Option<u64>,
        /// Simulated time of each run in seconds (default: the file's; the cost interval is
        /// clipped to it).
        #[arg(long, allow_negative_numbers = true, value_parser = seconds)]
        duration: Option<f64>,
    },
    /// Run every comparison of the paper's Sections 4 and 5; write Tables 1 and 2, the CSVs
    /// and Figures 4, 5, 6, 8, 9, 10.
    Reproduce {
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Folder with paper-simulation.toml, paper-experiment.toml, coplanar-square.toml and
        /// coplanar-square-hybrid.toml (default: ./scenarios, else the workspace's).
        #[arg(long)]
        scenarios: Option<PathBuf>,
    },
}

/// A failure with its exit code.
struct Failure {
    code: u8,
    message: String,
    /// Printed as `pvfc: error: MESSAGE`; otherwise `pvfc: MESSAGE` (an interrupted sweep
    /// that kept its finished samples).
    error: bool,
}

fn fail(code: u8, message: impl ToString) -> Failure {
    Failure {
        code,
        message: message.to_string(),
        error: true,
    }
}

/// The signal (SIGINT, SIGTERM) that asked the program to stop, 0 while none has.
#[derive(Clone)]
struct Signals(Arc<AtomicUsize>);

impl Signals {
    /// Replaces the default action of SIGINT and SIGTERM (terminate at once) by recording
    /// the signal, so that a run stops at its next period and removes what it staged.
    fn install() -> Self {
        let flag = Arc::new(AtomicUsize::new(0));
        // SIGHUP too: a closed terminal or ssh session sends it, and a long run killed by
        // it would leave its staging folder (gigabytes of CSV) behind.
        for sig in [
            signal_hook::consts::SIGINT,
            signal_hook::consts::SIGTERM,
            signal_hook::consts::SIGHUP,
        ] {
            // Without the handler a signal still ends the program, only less tidily.
            let _ = signal_hook::flag::register_usize(sig, Arc::clone(&flag), sig as usize);
        }
        Self(flag)
    }

    fn caught(&self) -> usize {
        self.0.load(Ordering::Relaxed)
    }

    /// The question a run asks before every period: has a signal come?
    fn stop(&self) -> impl Fn() -> bool + Sync + '_ {
        || self.caught() != 0
    }

    /// The failure to report when a signal was caught.
    fn check(&self) -> Result<(), Failure> {
        match self.caught() {
            0 => Ok(()),
            sig => Err(interrupted(sig)),
        }
    }
}

/// The name of a caught signal.
fn signal_name(sig: usize) -> &'static str {
    use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
    match sig as i32 {
        SIGHUP => "SIGHUP",
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// The exit code of a run stopped by signal `sig`: 128 + its number.
fn signal_code(sig: usize) -> u8 {
    (128 + sig).min(255) as u8
}

fn interrupted(sig: usize) -> Failure {
    fail(
        signal_code(sig),
        format!(
            "interrupted by {}; the output folder is unchanged",
            signal_name(sig)
        ),
    )
}

/// A command-line error as one line: clap's message and tips (possible values, a similar
/// flag) without its `error: ` prefix and its usage block.
fn clap_line(e: &clap::Error) -> String {
    if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        let names: Vec<String> = Cli::command()
            .get_subcommands()
            .map(|c| c.get_name().to_string())
            .collect();
        return format!(
            "a subcommand is required: {} (see pvfc --help)",
            text::either(&names)
        );
    }
    if let Some(line) = value_line(e) {
        return format!("{line} (see pvfc --help)");
    }
    let rendered = e.render().to_string();
    let parts: Vec<&str> = rendered
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        // clap's tip for an unknown argument that begins with `-`, "to pass '-x' as a
        // value, use '-- -x'", passes a positional value, and no argument of pvfc takes one
        // that begins with `-`: after an option it would mislead.
        .filter(|l| !(l.starts_with("tip: to pass") && l.contains("as a value, use '--")))
        .collect();
    // A line that ends in `:` introduces the next one (clap's list of missing arguments).
    let mut message = String::new();
    for part in parts {
        if !message.is_empty() {
            message.push_str(if message.ends_with(':') { " " } else { "; " });
        }
        message.push_str(part);
    }
    let message = message.strip_prefix("error: ").unwrap_or(&message);
    format!("{message} (see pvfc --help)")
}

/// A value an option's parser refused, as the project's errors say it: `--OPTION VALUE:
/// REASON` (clap's own line is `invalid value 'VALUE' for '--OPTION <NAME>': REASON`, and
/// for a value outside an option's choices `...; [possible values: A, B]`). `None` for
/// every other error.
fn value_line(e: &clap::Error) -> Option<String> {
    use clap::error::{ContextKind, ContextValue};
    let (Some(ContextValue::String(arg)), Some(ContextValue::String(value))) = (
        e.get(ContextKind::InvalidArg),
        e.get(ContextKind::InvalidValue),
    ) else {
        return None;
    };
    // `--sample <I>`: the option without its value's name.
    let option = arg.split(' ').next().unwrap_or(arg);
    let reason = match (e.kind(), e.get(ContextKind::ValidValue)) {
        (ErrorKind::ValueValidation, _) => std::error::Error::source(e)?.to_string(),
        (ErrorKind::InvalidValue, Some(ContextValue::Strings(choices))) if !choices.is_empty() => {
            let choices = text::either(choices);
            if value.is_empty() {
                // clap's "a value is required" comes as an empty value too.
                return Some(format!("{option} needs a value: {choices}"));
            }
            format!("must be {choices}")
        }
        _ => return None,
    };
    let value = if value.is_empty() {
        "\"\"".to_string()
    } else {
        text::snippet(value)
    };
    Some(format!("{option} {value}: {reason}"))
}

fn main() -> ExitCode {
    let signals = Signals::install();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {
            e.exit()
        }
        Err(e) => {
            say_err!("pvfc: error: {}", text::one_line(&clap_line(&e)));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Simulate {
            scenario,
            controller,
            planner,
            horizon,
            duration,
            seed,
            out,
            json,
        } => simulate(
            &scenario,
            Overrides {
                law: controller.map(|c| match c {
                    Controller::Passivity => LawKind::Passivity,
                    Controller::Rhc => LawKind::Rhc,
                }),
                planner: planner.map(|p| matches!(p, OnOff::On)),
                horizon,
                duration,
                seed,
            },
            &out,
            json,
            &signals,
        ),
        Command::Reproduce { out, scenarios } => {
            reproduce_all(&out, scenarios.as_deref(), &signals)
        }
        Command::Sweep {
            scenario,
            samples,
            sample,
            seed,
            out,
            threads,
            duration,
        } => match (samples, sample) {
            (_, Some(index)) => {
                sweep_sample(&scenario, seed, index as usize, duration, &out, &signals)
            }
            (samples, None) => sweep(
                &scenario,
                SweepArgs {
                    samples: samples.unwrap_or(1) as usize,
                    seed,
                    threads,
                    duration,
                },
                &out,
                &signals,
            ),
        },
        Command::Assumptions {
            scenario,
            out,
            threads,
        } => assumptions(&scenario, &out, threads, &signals),
        Command::Study {
            scenario,
            set,
            out,
            threads,
            duration,
        } => study(
            &scenario,
            set,
            StudyArgs { threads, duration },
            &out,
            &signals,
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            let kind = if f.error { "error: " } else { "" };
            say_err!("pvfc: {kind}{}", text::one_line(&f.message));
            ExitCode::from(f.code)
        }
    }
}

/// The message of an output folder that cannot be one, naming the option that gave it.
fn destination_error(message: String) -> Failure {
    fail(2, format!("--out {message}"))
}

/// An output folder that could not be created, written or replaced (exit 1): `--out
/// PATH: REASON`, from the staging's message, which names the folder as given first
/// (`pvfc_sim::output`); the folder is left as it was.
fn out_failure(message: impl std::fmt::Display) -> Failure {
    fail(1, format!("--out {message}"))
}

/// The staging folder of `out`, created before a run so that an output folder that cannot
/// be written or replaced fails at once rather than after the run; says on stderr which
/// stale staging folders (of runs killed outright) it removed, and warns when `out` holds
/// the output of another kind of command ([`provenance::Earlier::differs`]: a sweep's
/// sample files beside a sweep's, two samples' files, another scenario's copy), whose
/// files of other names would stay beside this run's without their record. `inputs` are
/// the scenario files this run copies.
fn stage(out: &Path, inputs: &[&Input]) -> Result<Staging, Failure> {
    let staging = Staging::new(out).map_err(out_failure)?;
    let copies: Vec<&str> = inputs.iter().map(|i| i.copy.as_str()).collect();
    if let (Some(before), Some(now)) = (
        provenance::Earlier::read(out),
        provenance::output_kind(&provenance::command_line()),
    ) && before.differs(&now, &copies)
    {
        say_err!(
            "pvfc: warning: --out {} holds the output of `{}` (its provenance.json): this \
             run replaces its files of the same names, provenance.json among them, and keeps \
             its files of other names, which no record then describes; give another --out \
             to keep the two apart",
            text::one_line(&out.display().to_string()),
            text::one_line(&before.command)
        );
    }
    if !staging.stale().is_empty() {
        let names: Vec<String> = staging
            .stale()
            .iter()
            .map(|p| p.display().to_string())
            .collect();
        say_err!(
            "pvfc: removed {} left by a run that was killed: {}",
            if names.len() == 1 {
                "a staging folder"
            } else {
                "staging folders"
            },
            text::one_line(&names.join(", "))
        );
    }
    Ok(staging)
}

/// Moves the staged set into place unless a signal came meanwhile. Returns the number of
/// files written.
fn commit(staging: Staging, signals: &Signals) -> Result<usize, Failure> {
    signals.check()?;
    commit_now(staging)
}

/// Moves the staged set into place, signal or not: for the finished samples of an
/// interrupted sweep, which are kept on purpose. Returns the number of files written.
fn commit_now(staging: Staging) -> Result<usize, Failure> {
    let done = staging.commit_report().map_err(out_failure)?;
    if let Some(left) = done.leftover {
        say_err!("pvfc: warning: {}", text::one_line(&left));
    }
    Ok(done.written)
}

/// Writes `files` into `staging` and moves them into place, unless a signal came meanwhile.
/// Returns the number of files written.
fn write_out(staging: Staging, files: &Files, signals: &Signals) -> Result<usize, Failure> {
    staging.write_all(files).map_err(out_failure)?;
    commit(staging, signals)
}

/// The text of output file `name` among `files` (a table also printed on stdout).
fn file_text<'a>(files: &'a Files, name: &str) -> &'a str {
    files
        .iter()
        .find(|(n, _)| n == name)
        .and_then(|(_, data)| std::str::from_utf8(data).ok())
        .unwrap_or_default()
}

fn bar(len: u64) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

/// The progress of a run on stderr: a bar on a terminal; elsewhere (a pipe, a log file),
/// where no bar is drawn, a plain line at every tenth of the run, so that a long run in a
/// log still shows that it is alive and how far it got.
struct Meter {
    bar: ProgressBar,
    /// What the plain lines call the run.
    label: String,
    /// Units of the plain lines, singular and plural (`run`, `runs`), or none for a
    /// fraction-only meter.
    unit: Option<(&'static str, &'static str)>,
    total: u64,
    done: AtomicU64,
    /// Tenths reported by plain lines so far; `None` on a terminal.
    tenths: Option<AtomicU64>,
    started: Instant,
}

impl Meter {
    fn new(
        total: u64,
        label: String,
        unit: Option<(&'static str, &'static str)>,
        message: String,
    ) -> Self {
        let bar = bar(total);
        let tenths = bar.is_hidden().then(|| AtomicU64::new(0));
        bar.set_message(message);
        Self {
            bar,
            label,
            unit,
            total: total.max(1),
            done: AtomicU64::new(0),
            tenths,
            started: Instant::now(),
        }
    }

    /// One more unit done (from any worker thread).
    fn inc(&self) {
        self.bar.inc(1);
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        self.plain(done);
    }

    /// `done` units done.
    fn set(&self, done: u64) {
        self.bar.set_position(done);
        self.done.store(done, Ordering::Relaxed);
        self.plain(done);
    }

    /// The plain line of a newly reached tenth, once per tenth.
    fn plain(&self, done: u64) {
        let Some(tenths) = &self.tenths else {
            return;
        };
        let now = (done.min(self.total) * 10 / self.total).min(10);
        if now > tenths.fetch_max(now, Ordering::Relaxed) {
            let count = match self.unit {
                Some((one, many)) => format!(
                    " ({done}/{} {})",
                    self.total,
                    text::noun(self.total as usize, one, many)
                ),
                None => String::new(),
            };
            say_err!(
                "pvfc: {}: {}%{count}, {:.1} s",
                text::one_line(&self.label),
                10 * now,
                self.started.elapsed().as_secs_f64()
            );
        }
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

fn simulate(
    path: &Path,
    overrides: Overrides,
    out: &Path,
    json: bool,
    signals: &Signals,
) -> Result<(), Failure> {
    check_destination(out).map_err(destination_error)?;
    let (scenario, input) = load_scenario(path, &overrides)?;
    if let Some(h) = overrides.horizon
        && scenario.law == LawKind::Passivity
    {
        return Err(fail(
            2,
            format!(
                "--horizon {}: the passivity law has no horizon (the law is {}); add \
                 --controller rhc or drop --horizon",
                text::num(h),
                if overrides.law.is_some() {
                    "--controller passivity"
                } else {
                    "the file's controller.law"
                }
            ),
        ));
    }
    signals.check()?;
    let staging = stage(out, &[&input])?;
    let write_err =
        |e: &dyn std::fmt::Display| out_failure(staging.file_error("timeseries.csv", e));
    let mut csv = std::fs::File::create(staging.path("timeseries.csv"))
        .map(|f| BufWriter::with_capacity(1 << 16, f))
        .map_err(|e| write_err(&e))?;
    csv.write_all(csv_header(scenario.camera.point_count()).as_bytes())
        .map_err(|e| write_err(&e))?;
    let meter = Meter::new(1000, scenario.name.clone(), None, scenario.name.clone());
    let stop = signals.stop();
    let recording = Recording {
        csv: Some(&mut csv),
        keep_every: scenario.steps().div_ceil(FIGURE_SAMPLES).max(1),
        stop: &stop,
    };
    let result = run_until_failure(&scenario, recording, &mut |f| {
        meter.set((1000.0 * f) as u64)
    });
    meter.finish();
    let Run { result: r, failure } = match result {
        Err(SimError::Interrupted { .. }) => return Err(interrupted(signals.caught())),
        Err(SimError::Write(e)) => return Err(write_err(&e)),
        Err(e) => return Err(fail(1, format!("{}: {e}", scenario.name))),
        Ok(run) => run,
    };
    // A time series that could not be written is no record of the run.
    if let Some(SimError::Write(e)) = &failure {
        return Err(write_err(e));
    }
    csv.into_inner()
        .map_err(|e| write_err(e.error()))?
        .sync_all()
        .map_err(|e| write_err(&e))?;
    let mut files = simulate_files(&scenario, &r);
    files.extend(provenance_files(vec![input], None));
    staging.write_all(&files).map_err(out_failure)?;
    let written = commit(staging, signals)?;
    let s = &r.summary;
    if json {
        let text = serde_json::to_string(s).map_err(|e| fail(1, e))?;
        say!("{text}");
    } else {
        if let Some(e) = &s.failure {
            say!(
                "{}: stopped after {} of {}: {e}",
                s.scenario,
                periods(s, &scenario),
                text::count(scenario.steps(), "period", "periods")
            );
        }
        say!(
            "{}: {} law, planner {}{}",
            s.scenario,
            s.controller,
            s.planner,
            s.horizon
                .map_or(String::new(), |h| format!(", T = {} s", text::num(h)))
        );
        say!(
            "  cost (29) over {} s: {:.4e} vs g_cd(t), {:.4e} vs g_cd_f",
            s.cost_interval.min(s.duration),
            s.cost_planned,
            s.cost_final
        );
        say!(
            "  max |eta| {:.4}, {:.3} s with a feature outside the FOV",
            s.max_abs_eta,
            s.seconds_outside_fov
        );
        say!(
            "  {} {} mm, {} deg; max |F| {:.3e}; planner {}",
            if s.failure.is_some() {
                "error when it stopped"
            } else {
                "final error"
            },
            // Four decimals, or exponent form below 1e-3, so that a converged run's 4e-6 mm
            // does not print as 0.000 mm.
            text::table_num(1e3 * s.final_position_error, 2, None),
            text::table_num(s.final_rotation_error_deg, 2, None),
            s.max_residual,
            s.planner_status
        );
        // A tour: how near each goal the camera came before the next one took over.
        for (j, leg) in s.legs.iter().enumerate() {
            say!(
                "  goal {} from t = {} s: {} mm, {} deg at t = {} s",
                j + 1,
                text::num(leg.start),
                text::table_num(1e3 * leg.position_error, 2, None),
                text::table_num(leg.rotation_error_deg, 2, None),
                text::num(leg.end)
            );
        }
        for line in not_taken(&scenario, s) {
            say!("  {line}");
        }
        say!(
            "  update (wall time) {:.1} us median, {:.1} us 99th percentile, {:.1} us max",
            s.median_update_us,
            s.p99_update_us,
            s.max_update_us
        );
        if let (Some(mean), Some(most)) = (s.mean_gmres_directions, s.max_gmres_directions) {
            say!("  GMRES directions per update {mean:.2} mean, {most} most");
        }
        say!("  outcome: {}", verdict(&scenario, s));
        say!("  wrote {} to {}", files_count(written), out.display());
    }
    match failure {
        None => Ok(()),
        Some(e) => {
            let before = match periods(s, &scenario) {
                1 => "the period before it is".to_string(),
                n => format!("the {n} periods before it are"),
            };
            Err(fail(
                1,
                format!("{}: {e}; {before} in {}", scenario.name, out.display()),
            ))
        }
    }
}

/// `N files`, `1 file`: what a command says it wrote.
fn files_count(written: usize) -> String {
    text::count(written, "file", "files")
}

/// Periods a run completed (all of them, or those before its failure).
fn periods(s: &Summary, scenario: &Scenario) -> usize {
    (s.duration / scenario.dt).round() as usize
}

/// One line for each waypoint a run never took (the last `waypoints_not_taken` of the
/// list): the first with why (its goal before never came within its tolerance, or the run
/// stopped before its time), each later one waiting for it.
fn not_taken(scenario: &Scenario, s: &Summary) -> Vec<String> {
    let all = scenario.waypoints.len();
    let first = all.saturating_sub(s.waypoints_not_taken);
    let waypoints = scenario.waypoints.iter().enumerate().skip(first);
    waypoints
        .map(|(i, w)| {
            // Goal 1 is target.g_cd, so waypoint i is goal i + 2.
            let why = match w.take_over {
                _ if i > first => format!("it comes after target.waypoints[{first}]"),
                TakeOver::Reached(tolerance) => format!(
                    "the estimate never came within {} m and {} deg of goal {}",
                    text::num(tolerance.position),
                    text::num(tolerance.rotation.to_degrees()),
                    i + 1
                ),
                TakeOver::At(at) => {
                    format!("due at t = {} s, after the run stopped", text::num(at))
                }
            };
            format!("goal {} never taken (target.waypoints[{i}]): {why}", i + 2)
        })
        .collect()
}

/// The outcome line of `simulate`: the sweep's criteria applied to the run, with the
/// tolerances it was judged by, or what could not be judged without them.
fn verdict(scenario: &Scenario, s: &Summary) -> String {
    match (s.outcome, &scenario.sweep) {
        (Some(o), _) if o.is_failure() => o.name().to_string(),
        (Some(o @ Outcome::NotConverged), _) if s.waypoints_not_taken > 0 => format!(
            "{} (in view throughout, no stall; {} never taken)",
            o.name(),
            text::count(s.waypoints_not_taken, "waypoint", "waypoints")
        ),
        (Some(o), Some(cfg)) if matches!(o, Outcome::Success | Outcome::NotConverged) => format!(
            "{} (in view throughout, no stall; final error against {} m and {} deg, the \
             file's [sweep] tolerances)",
            o.name(),
            text::num(cfg.position_tolerance),
            text::num(cfg.rotation_tolerance_deg)
        ),
        (Some(o), _) => o.name().to_string(),
        (None, _) => "in view throughout, no stall; convergence not judged (the file has \
                      no [sweep] tolerances)"
            .to_string(),
    }
}

/// The figures and the summary of a run (the CSV was streamed during the run).
fn simulate_files(sc: &Scenario, r: &RunResult) -> Files {
    let mut files = Vec::new();
    let tag = format!(
        "{} ({} law, planner {})",
        sc.name, r.summary.controller, r.summary.planner
    );
    let json = serde_json::to_string_pretty(&r.summary).unwrap_or_else(|_| "{}".into());
    files.push(("summary.json".into(), (json + "\n").into_bytes()));
    let figs = [
        (
            "state_norm.svg",
            figures::fig4(&format!("Norm of the state: {tag}"), &[("run", r)]),
        ),
        (
            "image.svg",
            figures::image(&format!("Image trajectories: {tag}"), sc.camera.fov(), r),
        ),
        (
            "pose_error.svg",
            figures::fig6(&format!("Pose error against g_cd_f: {tag}"), r),
        ),
        (
            "errors.svg",
            figures::fig8(&format!("Pose control and estimation errors: {tag}"), r),
        ),
        (
            "poses.svg",
            figures::fig9(&format!("Estimated and desired pose: {tag}"), r),
        ),
    ];
    for (name, svg) in figs {
        files.push((name.into(), svg.into_bytes()));
    }
    files
}

/// The scenarios folder of `reproduce` and why it is that one
/// ([`pvfc_sim::reproduce::scenarios_folder`]), else the build tree's.
fn scenario_dir(given: Option<&Path>) -> (PathBuf, FolderChoice) {
    scenarios_folder(given).unwrap_or_else(|| {
        (
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios"),
            FolderChoice::BuildTree,
        )
    })
}

/// `provenance.json` and the copies of the scenario files read (see
/// `pvfc_sim::provenance`), added to a command's other output files.
fn provenance_files(inputs: Vec<Input>, folder: Option<(PathBuf, FolderChoice)>) -> Files {
    Provenance { inputs, folder }.files(provenance::command_line())
}

/// Reads and checks scenario file `path`, keeping its bytes for the output's provenance
/// ([`provenance::read_scenario`]). A rejected file is a failure with exit code 2.
fn read_scenario(path: &Path, overrides: &Overrides) -> Result<(Scenario, Input), Failure> {
    provenance::read_scenario(path, overrides).map_err(|e| match shipped_instead(path) {
        Some(shipped) => fail(2, format!("{e}; the shipped file is {}", shipped.display())),
        None => fail(2, e),
    })
}

/// The shipped scenario file that a relative `path` missing from the current folder names,
/// if the build tree has it: `pvfc simulate scenarios/paper-simulation.toml` run from
/// another folder then says where the file is, rather than only that it is not here. Not
/// read in its place: which file a run reads stays the one the user named.
fn shipped_instead(path: &Path) -> Option<PathBuf> {
    if path.is_absolute() || path.exists() {
        return None;
    }
    let tree = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let shipped = tree.join(path).canonicalize().ok()?;
    let scenarios = tree.join("scenarios").canonicalize().ok()?;
    (shipped.starts_with(scenarios) && shipped.is_file()).then_some(shipped)
}

fn reproduce_all(out: &Path, scenarios: Option<&Path>, signals: &Signals) -> Result<(), Failure> {
    check_destination(out).map_err(destination_error)?;
    let (dir, choice) = scenario_dir(scenarios);
    let (scenarios, inputs): (Vec<Scenario>, Vec<Input>) = FILES
        .iter()
        .map(|name| read_scenario(&dir.join(name), &Overrides::default()))
        .collect::<Result<Vec<_>, _>>()?
        .into_iter()
        .unzip();
    check_inputs(&scenarios).map_err(|m| fail(2, format!("--scenarios {}: {m}", dir.display())))?;
    for w in scenarios.iter().flat_map(|s| &s.warnings) {
        say_err!("pvfc: warning: {}", text::one_line(w));
    }
    let [sim, exp, cop, hyb] = <[Scenario; 4]>::try_from(scenarios)
        .map_err(|_| fail(1, "internal error: four scenarios expected"))?;
    let cop = [cop, hyb];
    let staging = stage(out, &inputs.iter().collect::<Vec<_>>())?;
    let started = Instant::now();
    let pb = bar(1000);
    let hidden = pb.is_hidden();
    let mut last_run = usize::MAX;
    let stop = signals.stop();
    let result = reproduce(&sim, &exp, &cop, &stop, &mut |p: Progress<'_>| {
        let pos = (1000.0 * (p.run as f64 + p.fraction) / p.total as f64) as u64;
        pb.set_position(pos);
        if p.run != last_run {
            last_run = p.run;
            pb.set_message(format!("[{}/{}] {}", p.run + 1, p.total, p.label));
            if hidden {
                say_err!("pvfc: [{}/{}] {}", p.run + 1, p.total, p.label);
            }
        }
    });
    pb.finish_and_clear();
    signals.check()?;
    let mut rep = result.map_err(|e| fail(1, e))?;
    rep.files
        .extend(provenance_files(inputs, Some((dir, choice))));
    let written = write_out(staging, &rep.files, signals)?;
    say!("{}", rep.table1);
    say!("{}", rep.table2);
    say!(
        "pvfc: {} in {:.1} s; wrote {} to {}",
        text::count(rep.summaries.len(), "run", "runs"),
        started.elapsed().as_secs_f64(),
        files_count(written),
        out.display()
    );
    Ok(())
}

/// The numbers of `pvfc sweep`.
struct SweepArgs {
    samples: usize,
    seed: u64,
    threads: Option<u64>,
    duration: Option<f64>,
}

/// A rayon pool of `threads` workers (default: rayon's, one per core).
fn pool(threads: Option<u64>) -> Result<rayon::ThreadPool, Failure> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        b = b.num_threads(n as usize);
    }
    b.build()
        .map_err(|e| fail(1, format!("cannot start the worker threads: {e}")))
}

/// Loads a scenario file (a rejected one exits with 2) and prints its warnings; returns
/// the bytes read too, for the output's provenance.
fn load_scenario(path: &Path, overrides: &Overrides) -> Result<(Scenario, Input), Failure> {
    let (scenario, input) = read_scenario(path, overrides)?;
    for w in &scenario.warnings {
        say_err!("pvfc: warning: {}", text::one_line(w));
    }
    Ok((scenario, input))
}

fn sweep(path: &Path, args: SweepArgs, out: &Path, signals: &Signals) -> Result<(), Failure> {
    use pvfc_sim::sweep;
    check_destination(out).map_err(destination_error)?;
    let overrides = Overrides {
        duration: args.duration,
        ..Overrides::default()
    };
    let (scenario, input) = load_scenario(path, &overrides)?;
    let runs = sweep::run_count(&scenario, args.samples)
        .map_err(|e| fail(2, format!("{}: {e}", path.display())))?;
    let pool = pool(args.threads)?;
    let threads = pool.current_num_threads();
    signals.check()?;
    let staging = stage(out, &[&input])?;
    let meter = Meter::new(
        runs as u64,
        format!("{}: sweep", scenario.name),
        Some(("run", "runs")),
        format!(
            "{}: {} x {}, {}",
            scenario.name,
            text::count(args.samples, "sample", "samples"),
            text::count(runs / args.samples.max(1), "scheme", "schemes"),
            text::count(threads, "thread", "threads")
        ),
    );
    let stop = signals.stop();
    let started = Instant::now();
    let result = pool.install(|| {
        sweep::sweep_until_stopped(&scenario, args.seed, args.samples, &stop, &|| meter.inc())
    });
    let wall = started.elapsed().as_secs_f64();
    meter.finish();
    let sw = match result {
        Err(SweepError::Interrupted) => return Err(interrupted(signals.caught())),
        Err(e @ (SweepError::NotConfigured(_) | SweepError::NoValidDraw { .. })) => {
            return Err(fail(2, format!("{}: {e}", path.display())));
        }
        Ok(s) => s,
    };
    // From here on a signal does not discard the samples that finished: they are written
    // (all of them when every run had finished) and the exit code still says that a signal
    // came.
    let kept = sw.draws.samples.len();
    let kept_runs = kept * sw.schemes.len();
    let mut files = sweep::sweep_files(&sw);
    let timing = serde_json::json!({
        "wall_seconds": wall,
        "samples": kept,
        "samples_requested": args.samples,
        "runs": kept_runs,
        "threads": threads,
        "samples_per_second": kept as f64 / wall,
        "runs_per_second": kept_runs as f64 / wall,
    });
    files.push((
        "timing.json".into(),
        (serde_json::to_string_pretty(&timing).unwrap_or_default() + "\n").into_bytes(),
    ));
    files.extend(provenance_files(vec![input], None));
    staging.write_all(&files).map_err(out_failure)?;
    let written = commit_now(staging)?;
    say_text(file_text(&files, "sweep.md"));
    say!(
        "pvfc: {} ({}) in {wall:.1} s on {}: {:.1} samples/s; wrote {} to {}",
        text::count(kept, "sample", "samples"),
        text::count(kept_runs, "run", "runs"),
        text::count(threads, "thread", "threads"),
        kept as f64 / wall,
        files_count(written),
        out.display()
    );
    kept_after_signal(
        signals,
        sw.interrupted(),
        (kept, args.samples),
        ("sample", "samples"),
        out,
    )
}

/// The end of a command that keeps its finished work when a signal stops it (`sweep`,
/// `study`), after that work was written: a signal caught (or a stop seen by the runs,
/// `interrupted`) is a failure with the signal's exit code that says what was kept, `kept`
/// of `requested` units (`units`: singular and plural) in `out`; otherwise success.
fn kept_after_signal(
    signals: &Signals,
    interrupted: bool,
    (kept, requested): (usize, usize),
    units: (&str, &str),
    out: &Path,
) -> Result<(), Failure> {
    let sig = signals.caught();
    if sig != 0 || interrupted {
        return Err(Failure {
            code: signal_code(sig),
            message: format!(
                "interrupted by {}: kept the {kept} finished {} of {requested} in {}",
                signal_name(sig),
                text::noun(kept, units.0, units.1),
                out.display()
            ),
            error: false,
        });
    }
    Ok(())
}

/// `pvfc sweep --sample I`: the scenario files of sample `index`, one per scheme
/// ([`pvfc_sim::sweep::sample_files`]), with provenance.json and the copy of the file read.
fn sweep_sample(
    path: &Path,
    seed: u64,
    index: usize,
    duration: Option<f64>,
    out: &Path,
    signals: &Signals,
) -> Result<(), Failure> {
    use pvfc_sim::sweep;
    check_destination(out).map_err(destination_error)?;
    let overrides = Overrides {
        duration,
        ..Overrides::default()
    };
    let (scenario, input) = load_scenario(path, &overrides)?;
    let refused = |e: SweepError| fail(2, format!("{}: {e}", path.display()));
    let schemes = sweep::schemes(sweep::config(&scenario).map_err(refused)?);
    let d = match sweep::draw_sample(&scenario, seed, index) {
        Ok(d) => d,
        Err(SweepError::NoValidDraw { rejected, .. }) => {
            return Err(fail(
                2,
                format!(
                    "--sample {index}: {} of {} with --seed {seed}",
                    sweep::no_valid_draw(&rejected),
                    path.display()
                ),
            ));
        }
        Err(e) => return Err(refused(e)),
    };
    let shown = path.display().to_string();
    let text = std::str::from_utf8(&input.bytes).map_err(|e| fail(2, format!("{shown}: {e}")))?;
    let file = pvfc_sim::scenario::parse_file(text, &shown, &overrides).map_err(|e| fail(2, e))?;
    let args = format!(
        "{shown} --seed {seed}{}",
        duration.map_or(String::new(), |d| format!(" --duration {d}"))
    );
    let mut files =
        sweep::sample_files(&file, &d, &schemes, seed, &args).map_err(|e| fail(1, e))?;
    let names: Vec<String> = files.iter().map(|(n, _)| n.clone()).collect();
    signals.check()?;
    let staging = stage(out, &[&input])?;
    files.extend(provenance_files(vec![input], None));
    let written = write_out(staging, &files, signals)?;
    for name in &names {
        say!("{}", out.join(name).display());
    }
    say!(
        "pvfc: sample {index} of seed {seed}: {} ({}); wrote {} to {}",
        text::count(names.len(), "scenario file", "scenario files"),
        text::count(schemes.len(), "scheme", "schemes"),
        files_count(written),
        out.display()
    );
    Ok(())
}

fn assumptions(
    path: &Path,
    out: &Path,
    threads: Option<u64>,
    signals: &Signals,
) -> Result<(), Failure> {
    use pvfc_sim::assumptions as study;
    check_destination(out).map_err(destination_error)?;
    let (scenario, input) = load_scenario(path, &Overrides::default())?;
    let plan = study::plan(&scenario).map_err(|e| fail(2, format!("{}: {e}", path.display())))?;
    let pool = pool(threads)?;
    signals.check()?;
    let staging = stage(out, &[&input])?;
    let meter = Meter::new(
        plan.run_count() as u64,
        format!("{}: assumptions", scenario.name),
        Some(("run", "runs")),
        format!("{}: assumption study", scenario.name),
    );
    let started = Instant::now();
    let st = run_on_pool(&pool, &meter, signals, |stop, done| plan.run(stop, done))?;
    signals.check()?;
    let mut files = st.files();
    files.extend(provenance_files(vec![input], None));
    let written = write_out(staging, &files, signals)?;
    say_text(file_text(&files, "assumptions.md"));
    say!(
        "pvfc: {} in {:.1} s; wrote {} to {}",
        text::count(plan.run_count(), "run", "runs"),
        started.elapsed().as_secs_f64(),
        files_count(written),
        out.display()
    );
    Ok(())
}

/// Runs a study's runs on `pool`: `run` gets the question a run asks before every period
/// (has a signal come?) and the call after each run, which advances `meter`. A stop that
/// left nothing to keep is the signal's failure, any other error a failure with exit 1.
fn run_on_pool<T, R>(
    pool: &rayon::ThreadPool,
    meter: &Meter,
    signals: &Signals,
    run: R,
) -> Result<T, Failure>
where
    T: Send,
    R: FnOnce(&(dyn Fn() -> bool + Sync), &(dyn Fn() + Sync)) -> Result<T, SweepError> + Send,
{
    let stop = signals.stop();
    let result = pool.install(|| run(&stop, &|| meter.inc()));
    meter.finish();
    match result {
        Err(SweepError::Interrupted) => Err(interrupted(signals.caught())),
        Err(e) => Err(fail(1, e)),
        Ok(s) => Ok(s),
    }
}

/// The options of `pvfc study` besides the grid and the output folder.
struct StudyArgs {
    threads: Option<u64>,
    duration: Option<f64>,
}

/// `pvfc study`: every point of the grid checked ([`pvfc_sim::study::plan`]) before the
/// output folder is staged, then run as `assumptions` runs its study, with the finished
/// points kept on a signal as `sweep` keeps its samples.
fn study(
    path: &Path,
    settings: Vec<Setting>,
    args: StudyArgs,
    out: &Path,
    signals: &Signals,
) -> Result<(), Failure> {
    use pvfc_sim::study;
    check_destination(out).map_err(destination_error)?;
    let overrides = Overrides {
        duration: args.duration,
        ..Overrides::default()
    };
    let (base, input) = read_scenario(path, &overrides)?;
    let shown = path.display().to_string();
    let text = std::str::from_utf8(&input.bytes).map_err(|e| fail(2, format!("{shown}: {e}")))?;
    let plan = study::plan(&base, text, &shown, settings, &overrides).map_err(|e| fail(2, e))?;
    for w in plan.warnings() {
        say_err!("pvfc: warning: {}", text::one_line(w));
    }
    let pool = pool(args.threads)?;
    let threads = pool.current_num_threads();
    signals.check()?;
    let staging = stage(out, &[&input])?;
    let meter = Meter::new(
        plan.run_count() as u64,
        format!("{}: study", plan.scenario()),
        Some(("run", "runs")),
        format!(
            "{}: {}, {}",
            plan.scenario(),
            text::count(plan.run_count(), "point", "points"),
            text::count(threads, "thread", "threads")
        ),
    );
    let started = Instant::now();
    let st = run_on_pool(&pool, &meter, signals, |stop, done| plan.run(stop, done))?;
    // From here on a signal does not discard the points that finished (as in `sweep`).
    let mut files = st.files();
    files.extend(provenance_files(vec![input], None));
    staging.write_all(&files).map_err(out_failure)?;
    let written = commit_now(staging)?;
    say_text(file_text(&files, "study.md"));
    say!(
        "pvfc: {} in {:.1} s on {}; wrote {} to {}",
        text::count(st.finished(), "point", "points"),
        started.elapsed().as_secs_f64(),
        text::count(threads, "thread", "threads"),
        files_count(written),
        out.display()
    );
    kept_after_signal(
        signals,
        st.interrupted(),
        (st.finished(), st.requested()),
        ("point", "points"),
        out,
    )
}
