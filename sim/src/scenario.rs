//! Scenario files: the TOML schema, its parsing, and its conversion into a checked
//! [`Scenario`].
//!
//! Every number a run depends on, solver settings included, lives in the file, so that a
//! result can always be traced back to one file and its command-line overrides.
//!
//! The schema is the configuration types themselves: `[weights]` is the model's generated
//! parameter struct, `[planner]` the library's [`PlannerConfig`], `camera.fov` its [`Fov`],
//! `[sensor]` the simulated camera's [`CameraConfig`], `[plant]` the robot's
//! [`PlantConfig`], the optional `[sweep]` the sweep's [`SweepConfig`] (all through serde),
//! so a field added to one of them is a key of the file at once and the two cannot drift;
//! `[rhc]` is the solver's [`Settings`] (its `tf` is spelled `horizon`, its `dt` is
//! `time.dt`). The schema is strict: unknown keys are errors, every key is required but
//! those docs/notes/scenarios.md lists as optional, and an array with more elements than
//! its type holds is an error (serde's fixed-size arrays stop reading at their length, so
//! the parsed document is compared with what serde read).
//!
//! Errors are one line: the file, the line and column from the TOML parser's spans, the
//! full key path (from `serde_path_to_error`; a missing key is named with its table), the
//! value as written, and the reason. Numbers are printed compactly and control characters
//! escaped ([`crate::text`]). After the schema and range checks the configuration goes
//! through [`crate::validation::validate`].

use core::fmt;
use core::ops::Range;
use std::borrow::Cow;
use std::io::Read as _;
use std::path::Path;

use nalgebra::Vector3;
use serde::de::IgnoredAny;
use serde::{Deserialize, Serialize};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

use crate::model::{Model, ModelParams};
use crate::plant::PlantConfig;
use crate::sensor::{CameraConfig, MAX_PENDING_FRAMES, pending_frames};
use crate::sweep::SweepConfig;
use crate::text;
use crate::validation::{self, ProblemConfig, ValidationWarning};
use pvfc::camera::{CameraModel, Fov};
use pvfc::cgmres::{SettingValue, Settings};
use pvfc::controller::Weights;
use pvfc::loop_model::LoopModel;
use pvfc::planner::PlannerConfig;
use pvfc::se3::{Pose, PoseDistance};

/// Largest scenario file read: far beyond any real scenario (a few kB), and checked before
/// reading, so a device or a huge file cannot exhaust memory.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// Most control periods a run may have: each writes a CSV row of 1 to 2 kB, so this bounds
/// a run's output to about 2 GB and its time to minutes, whatever the file says.
const MAX_STEPS: f64 = 1e6;

/// Largest horizon step count or Krylov dimension accepted: far beyond any useful value
/// (the paper's problems need tens), small enough that a typo cannot request gigabytes.
const MAX_WORKSPACE: usize = 10_000;

/// Largest `planner.max_steps_per_advance`: five times the shipped files' budget, about a
/// second of integration (and a few seconds unoptimised) in one control period at most. A
/// stop (Ctrl-C) is seen between periods, so a budget of 2^63 - 1 let a stiff plan (`k_cd
/// = 1e15`) keep one period for minutes, deaf to it.
const MAX_PLANNER_STEPS: usize = 1_000_000;

/// Most bytes of the solver's workspace (`Settings::workspace_bytes`, on the listed model
/// that needs most): 200 MB, far beyond any useful horizon (the shipped files' is about
/// 200 kB) and a fifth of the library's own limit, since each key within
/// [`MAX_WORKSPACE`] still lets two of them together ask for gigabytes (the Krylov bases
/// and the curvature check's projections grow with the square of `rhc.init_kmax`), and the
/// time of a control period grows with the workspace as well.
const MAX_SOLVER_BYTES: usize = 200_000_000;

/// Most entries of each list of runs a file gives (`reproduce.horizons`, each list of
/// `[sweep.assumptions]`): far beyond any table (the paper's have 3 and 4 horizons, the
/// shipped study 8 values at most), small enough that the copies a command makes stay
/// small. Every run of `pvfc reproduce` and `pvfc assumptions`, and every point of `pvfc
/// study`, holds a copy of the scenario with its lists, so that a list of 150 000 entries (a
/// 600 kB file) asked for hundreds of gigabytes before the first run.
pub const MAX_LIST_ENTRIES: usize = 100;

/// Relative slack on "a whole number of control periods": `duration / dt` may differ from
/// an integer by rounding of the two decimal numbers, never by a fraction of a period.
const WHOLE_PERIODS_SLACK: f64 = 1e-6;

/// The control law of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// Passivity-based `u = K x`.
    Passivity,
    /// Receding-horizon control by C/GMRES.
    Rhc,
}

impl LawKind {
    /// The name used in files, on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Passivity => "passivity",
            LawKind::Rhc => "rhc",
        }
    }
}

/// A pose as written in a file: translation and rotation vector `xi theta`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation (m).
    pub p: [f64; 3],
    /// Rotation vector `xi theta` (rad).
    pub xi_theta: [f64; 3],
}

impl PoseSpec {
    /// The pose.
    pub fn pose(&self) -> Pose {
        Pose::from_rotation_vector(Vector3::from(self.p), Vector3::from(self.xi_theta))
    }
}

/// `[camera]`: the geometry the camera model is built from.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraGeometry {
    /// `[lx, ly]` in pixels.
    pub intrinsics: [f64; 2],
    /// Field of view (px).
    pub fov: Fov,
    /// Object points `p_oi` (m); a list, so that a wrong count is a validation error that
    /// states the generated count.
    pub points: Vec<[f64; 3]>,
}

/// `[initial]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// True relative pose `g_co(0)`.
    pub g_co: PoseSpec,
    /// Observer's initial estimate `gbar(0)`.
    pub g_bar: PoseSpec,
}

/// `[target]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// Final desired relative pose `g_cd_f`: the goal from the start, and the run's only
    /// one without waypoints.
    pub g_cd: PoseSpec,
    /// `[[target.waypoints]]`: goals that replace it during the run, in the order the run
    /// takes them; omitted: none (and left out when written, so a file without them reads and writes
    /// as before).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub waypoints: Vec<Waypoint>,
}

/// One entry of `[[target.waypoints]]`: the goal moves to `g_cd` (the loop's `set_goal`, a
/// tour of poses in one run) at time `at`, or once the goal in force is reached within
/// `reached_within`. A file gives exactly one of the two (the problem checks refuse both or
/// neither); the one omitted is left out when written, so a file reads and writes as before.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time of the move (s): after the start, before the end, on a control period.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at: Option<f64>,
    /// How near the goal in force the loop's estimate must come before the goal moves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reached_within: Option<ReachTolerance>,
    /// The new goal, a pose as `target.g_cd` is written.
    pub g_cd: PoseSpec,
}

/// `reached_within` of a waypoint as written: the two figures of a
/// [`PoseDistance`], the rotation in degrees as every angle a person states in a file
/// (the final errors are reported in degrees too).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReachTolerance {
    /// Largest distance between the positions (m).
    pub position: f64,
    /// Largest rotation angle between the two poses (degrees, at most 180).
    pub rotation_deg: f64,
}

impl ReachTolerance {
    /// The tolerance as the loop's distance states it, the rotation in radians.
    pub fn distance(&self) -> PoseDistance {
        PoseDistance {
            position: self.position,
            rotation: self.rotation_deg.to_radians(),
        }
    }
}

impl Waypoint {
    /// The entry as a run takes it. An entry that gives both `at` and `reached_within` (or
    /// neither) is refused by the problem checks, which see it here as its time (or as a
    /// goal never reached), so that its pose is still checked under its own index.
    pub fn next_goal(&self) -> NextGoal {
        let take_over = match (self.at, self.reached_within) {
            (Some(at), _) => TakeOver::At(at),
            (None, Some(r)) => TakeOver::Reached(r.distance()),
            (None, None) => TakeOver::Reached(PoseDistance {
                position: f64::NAN,
                rotation: f64::NAN,
            }),
        };
        NextGoal {
            take_over,
            g_cd: self.g_cd.pose(),
        }
    }
}

/// When a waypoint's goal takes over from the goal in force.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TakeOver {
    /// At this time (s), on a control period: the move is planned in advance.
    At(f64),
    /// At the first period at which the loop's distance to the goal in force (by its
    /// estimate, [`VisualFeedbackLoop::goal_distance`]) is within this one, the rotation
    /// in radians: the tour moves on when it gets there, however long that takes.
    ///
    /// [`VisualFeedbackLoop::goal_distance`]: pvfc::controller::VisualFeedbackLoop::goal_distance
    Reached(PoseDistance),
}

/// A goal of a tour after the first (`target.g_cd`): when it takes over, and the pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NextGoal {
    /// When the goal moves here.
    pub take_over: TakeOver,
    /// The goal from then on.
    pub g_cd: Pose,
}

/// `[time]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Control period (s).
    pub dt: f64,
    /// Simulated time (s): a whole number of periods.
    pub duration: f64,
    /// Interval `I` of the cost (29) (s).
    pub cost_interval: f64,
}

/// `[controller]`: which law and which reference run.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerChoice {
    /// The model the receding-horizon law runs, by its name in the derivations; omitted:
    /// the paper's, `visual_servo` ([`crate::model`]).
    #[serde(default)]
    pub model: Model,
    /// Law used by `pvfc simulate` unless overridden.
    pub law: LawKind,
    /// Whether `pvfc simulate` plans (the proposed scheme) or holds `g_cd_f` (ref. \[13\]).
    pub planner: bool,
    /// Passivity gain diagonal; omitted: `(rho/2) diag(r)^-1`.
    pub passivity_gain: Option<[f64; 12]>,
}

/// `[reproduce]`: the paper's table this scenario reproduces.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PaperTable {
    /// Table name, e.g. `"Table 1"`.
    pub table: String,
    /// The paper's passivity-based cost.
    pub paper_passivity_cost: f64,
    /// Horizons of the table (s).
    pub horizons: Vec<f64>,
    /// The paper's receding-horizon costs, one per horizon.
    pub paper_rhc_costs: Vec<f64>,
}

impl PaperTable {
    /// `(horizon, paper's cost)` pairs.
    pub fn rhc(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.horizons
            .iter()
            .copied()
            .zip(self.paper_rhc_costs.iter().copied())
    }
}

/// A scenario file as parsed, before any check beyond the types: `[weights]` as the
/// chosen model's parameters.
pub type ScenarioFile = ScenarioFileOf<ModelParams>;

/// A scenario file with its `[weights]` as `W`: the file is read once with the weights left
/// aside (`W` = [`IgnoredAny`]), then the weights as the parameters of the model the file
/// names (`controller.model`), since which keys `[weights]` has depends on that model.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFileOf<W> {
    /// Short name, used in outputs.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Camera geometry and target points.
    pub camera: CameraGeometry,
    /// The simulated camera: noise, frame rate, latency.
    pub sensor: CameraConfig,
    /// Initial poses.
    pub initial: Initial,
    /// Final desired pose.
    pub target: Target,
    /// Period and durations.
    pub time: Timing,
    /// Cost weights: the chosen model's generated parameter struct, field by field, so a
    /// parameter added in the derivation is a key here (required unless it has a default).
    pub weights: W,
    /// Law and reference selection.
    pub controller: ControllerChoice,
    /// C/GMRES settings: the solver's own settings type (`horizon` is its `tf`; its `dt` is
    /// `time.dt`).
    pub rhc: Settings,
    /// Planner gains and numerics: the library's planner configuration.
    pub planner: PlannerConfig,
    /// Plant (robot) model.
    pub plant: PlantConfig,
    /// Reference numbers for `pvfc reproduce`; optional.
    pub reproduce: Option<PaperTable>,
    /// Ranges, schemes and success tolerances of `pvfc sweep` (and the assumption study of
    /// `pvfc assumptions`); optional.
    pub sweep: Option<SweepConfig>,
}

impl<W> ScenarioFileOf<W> {
    /// The same file with `weights` as its `[weights]`.
    fn with_weights<V>(self, weights: V) -> ScenarioFileOf<V> {
        ScenarioFileOf {
            name: self.name,
            description: self.description,
            camera: self.camera,
            sensor: self.sensor,
            initial: self.initial,
            target: self.target,
            time: self.time,
            weights,
            controller: self.controller,
            rhc: self.rhc,
            planner: self.planner,
            plant: self.plant,
            reproduce: self.reproduce,
            sweep: self.sweep,
        }
    }
}

/// Command-line changes applied to a file before it is checked, so the checks see exactly
/// what will run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Law.
    pub law: Option<LawKind>,
    /// Planner on or off.
    pub planner: Option<bool>,
    /// RHC final horizon.
    pub horizon: Option<f64>,
    /// Simulated time; the cost interval is clipped to it (for shortened runs).
    pub duration: Option<f64>,
    /// Noise seed.
    pub seed: Option<u64>,
}

impl Overrides {
    /// Applies the overrides to a parsed file, as [`Scenario::load`] does before its checks.
    pub fn apply(&self, file: &mut ScenarioFile) {
        if let Some(l) = self.law {
            file.controller.law = l;
        }
        if let Some(p) = self.planner {
            file.controller.planner = p;
        }
        if let Some(h) = self.horizon {
            file.rhc.tf = h;
        }
        if let Some(s) = self.seed {
            file.sensor.seed = s;
        }
        if let Some(d) = self.duration {
            file.time.duration = d;
            file.time.cost_interval = file.time.cost_interval.min(d);
        }
    }

    /// `message` with `time.duration`, where a check compares a value with it (a
    /// waypoint's time), named as the flag that set it, if one did: the value compared
    /// with is then the flag's, not the file's.
    fn name_duration_flag(&self, message: &str) -> String {
        match self.flag_for("time.duration") {
            Some(flag) => {
                message.replace("time.duration = ", &format!("time.duration ({flag}) = "))
            }
            None => message.to_string(),
        }
    }

    /// The command-line flag that set `key`, if one did: an error in that value is the
    /// flag's, not the file's, so it gets no file position.
    fn flag_for(&self, key: &str) -> Option<&'static str> {
        match key {
            "rhc.horizon" if self.horizon.is_some() => Some("--horizon"),
            "time.duration" if self.duration.is_some() => Some("--duration"),
            "time.cost_interval" if self.duration.is_some() => Some("--duration"),
            _ => None,
        }
    }
}

/// A loading error, one line when displayed.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read, or is not something this program reads.
    Io {
        /// Path.
        path: String,
        /// Why.
        message: String,
    },
    /// One key (or, for a syntax error, one place) of the file is wrong.
    Key {
        /// Path of the file (or `<string>`).
        path: String,
        /// 1-based line and column in the file, when the error has a place there.
        at: Option<(usize, usize)>,
        /// Full dotted key path, when known.
        key: Option<String>,
        /// The value as written or as overridden, when there is one.
        value: Option<String>,
        /// Why it is rejected.
        reason: String,
    },
    /// The problem checks of [`validation::validate`] failed.
    Validation {
        /// Path.
        path: String,
        /// Each problem found, in the order of the checks.
        errors: Vec<Problem>,
    },
}

/// One failed problem check: the key it concerns, where that key's value is in the file,
/// and the message.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// The file key the check concerns (`weights.rho`, `camera.points[3]`).
    pub key: String,
    /// 1-based line and column of that key's value in the file, when the value came from
    /// it (not from a command-line flag or from Python).
    pub at: Option<(usize, usize)>,
    /// The one-line message, which names the key itself.
    pub message: String,
    /// The value and the reason apart, for a check of one number (`-1`, `must be
    /// positive`; [`ValidationError::value_and_reason`](crate::validation::ValidationError::value_and_reason)).
    pub value_and_reason: Option<(String, String)>,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some((line, column)) = self.at {
            write!(f, "{line}:{column}: ")?;
        }
        f.write_str(&self.message)
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let raw = match self {
            ScenarioError::Io { path, message } => format!("{path}: {message}"),
            ScenarioError::Key {
                path,
                at,
                key,
                value,
                reason,
            } => {
                let mut s = path.clone();
                if let Some((line, column)) = at {
                    s.push_str(&format!(":{line}:{column}"));
                }
                s.push_str(": ");
                if let Some(k) = key {
                    s.push_str(k);
                    if let Some(v) = value {
                        s.push_str(" = ");
                        s.push_str(v);
                    }
                    s.push_str(": ");
                }
                s.push_str(reason);
                s
            }
            // `path:LINE:COL: message` as for a key error, each further problem after `; `
            // with its own position.
            ScenarioError::Validation { path, errors } => {
                let all: Vec<String> = errors.iter().map(ToString::to_string).collect();
                let sep = if errors.first().is_some_and(|e| e.at.is_some()) {
                    ":"
                } else {
                    ": "
                };
                format!("{path}{sep}{}", all.join("; "))
            }
        };
        f.write_str(&text::one_line(&raw))
    }
}

impl std::error::Error for ScenarioError {}

impl ScenarioError {
    /// The same error without its lines and columns: for a document that is not the user's
    /// text (a file edited by `pvfc study --set` or from Python, then written out again),
    /// where they would point into the regenerated text.
    pub fn without_positions(mut self) -> Self {
        match &mut self {
            ScenarioError::Key { at, .. } => *at = None,
            ScenarioError::Validation { errors, .. } => {
                errors.iter_mut().for_each(|p| p.at = None);
            }
            ScenarioError::Io { .. } => {}
        }
        self
    }
}

/// A checked scenario, ready to run.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Geometry.
    pub camera: CameraModel,
    /// Sensor settings (noise, frame rate, latency).
    pub sensor: CameraConfig,
    /// `g_co(0)`.
    pub g_co0: Pose,
    /// `gbar(0)`.
    pub g_bar0: Pose,
    /// `g_cd_f`: the goal from the start.
    pub g_cd_f: Pose,
    /// The goals that replace it during the run (`target.waypoints`), in the order they
    /// are taken, each with its checked pose: the timed ones first, on control periods and
    /// strictly increasing, then those taken once the goal before is reached.
    pub waypoints: Vec<NextGoal>,
    /// Control period.
    pub dt: f64,
    /// Simulated time, a whole number of periods.
    pub duration: f64,
    /// Cost interval `I`.
    pub cost_interval: f64,
    /// The parameters of the model the receding-horizon law runs (`controller.model`): the
    /// file's `[weights]`.
    pub parameters: ModelParams,
    /// Law.
    pub law: LawKind,
    /// Passivity gain, when not the default.
    pub passivity_gain: Option<[f64; 12]>,
    /// C/GMRES settings (also checked when the law is passivity-based).
    pub rhc: Settings,
    /// Planner settings; `None` runs the constant-target scheme of ref. \[13\].
    pub planner: Option<PlannerConfig>,
    /// Planner settings as in the file, kept so the planner can be switched on later.
    pub planner_config: PlannerConfig,
    /// Robot model.
    pub plant: PlantConfig,
    /// The paper's numbers, when given.
    pub paper: Option<PaperTable>,
    /// The `[sweep]` table, when given.
    pub sweep: Option<SweepConfig>,
    /// Warnings of the validation (outside a theorem's assumptions, but runnable).
    pub warnings: Vec<String>,
}

/// Reads a file that must be a regular file of at most [`MAX_FILE_BYTES`]: checked before
/// reading (a device such as `/dev/zero` never ends) and again while reading (the file may
/// grow in between).
fn read_bounded(path: &Path) -> Result<String, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read: {e}"))?;
    if !meta.is_file() {
        return Err("cannot read: not a regular file (a scenario is a TOML file)".into());
    }
    let too_big = |n: u64| format!("cannot read: {n} bytes; a scenario file has at most 1 MiB");
    if meta.len() > MAX_FILE_BYTES {
        return Err(too_big(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(|e| format!("cannot read: {e}"))?;
    let mut bytes = Vec::new();
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("cannot read: {e}"))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "cannot read: not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        )
    })
}

/// Reads a scenario file's text with the checks of [`Scenario::load`] (a regular file of at
/// most [`MAX_FILE_BYTES`], UTF-8), for a reader that also wants the text itself (the Python
/// package keeps the parsed file to edit it).
pub fn read_text(path: &Path) -> Result<String, ScenarioError> {
    read_bounded(path).map_err(|message| ScenarioError::Io {
        path: path.display().to_string(),
        message,
    })
}

/// The text of a file and its parsed document, for placing an error on a line.
struct Source<'a> {
    text: &'a str,
    doc: &'a DeTable<'a>,
}

impl Source<'_> {
    /// 1-based line and column of a byte offset.
    fn line_column(&self, offset: usize) -> (usize, usize) {
        let before = text::prefix(self.text, offset);
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        (line, before[line_start..].chars().count() + 1)
    }

    /// The text under a span, as quoted in a message.
    fn snippet(&self, span: &Range<usize>) -> Option<String> {
        let s = self.text.get(span.clone())?;
        (!s.trim().is_empty()).then(|| text::snippet(s))
    }

    /// The span of the value at a dotted key path such as `camera.points[1]`.
    fn span_of(&self, key: &str) -> Option<Range<usize>> {
        let mut table = self.doc;
        let mut value: Option<&Spanned<DeValue<'_>>> = None;
        for segment in key.split('.') {
            let (name, indices) = match segment.find('[') {
                Some(i) => (&segment[..i], &segment[i..]),
                None => (segment, ""),
            };
            if let Some(v) = value {
                table = v.get_ref().as_table()?;
            }
            let mut v = table.get(name)?;
            for index in indices.split(['[', ']']).filter(|s| !s.is_empty()) {
                v = v.get_ref().as_array()?.get(index.parse::<usize>().ok()?)?;
            }
            value = Some(v);
        }
        value.map(Spanned::span)
    }
}

/// The first array of the document with more elements than the parsed value holds: serde's
/// fixed-size arrays read their length and silently leave the rest. Returns the key path,
/// the span of the first extra element, the count written and the count read.
fn extra_elements(
    doc: &DeTable<'_>,
    read: &serde_json::Map<String, serde_json::Value>,
    prefix: &str,
) -> Option<(String, Range<usize>, usize, usize)> {
    fn walk(
        key: String,
        doc: &Spanned<DeValue<'_>>,
        read: &serde_json::Value,
    ) -> Option<(String, Range<usize>, usize, usize)> {
        match (doc.get_ref(), read) {
            (DeValue::Array(a), serde_json::Value::Array(b)) => {
                if a.len() > b.len() {
                    return Some((key, a[b.len()].span(), a.len(), b.len()));
                }
                a.iter()
                    .zip(b)
                    .enumerate()
                    .find_map(|(i, (x, y))| walk(format!("{key}[{i}]"), x, y))
            }
            (DeValue::Table(t), serde_json::Value::Object(r)) => extra_elements(t, r, &key),
            _ => None,
        }
    }
    doc.iter().find_map(|(k, v)| {
        let name: &str = k.get_ref();
        let key = if prefix.is_empty() {
            name.to_string()
        } else {
            format!("{prefix}.{name}")
        };
        walk(key, v, read.get(name)?)
    })
}

/// Parses scenario text into the file's types, with every error located.
fn parse<'t>(
    text: &'t str,
    path: &str,
) -> Result<(ScenarioFile, Spanned<DeTable<'t>>), ScenarioError> {
    let doc = DeTable::parse(text).map_err(|e| {
        let placeholder = DeTable::default();
        let src = Source {
            text,
            doc: &placeholder,
        };
        let message = e.message().trim().to_string();
        // A duplicate key's span is the second definition's key (or table header name):
        // the parser's message does not say which key, the source text there does.
        let key = e
            .span()
            .filter(|_| message.starts_with("duplicate key"))
            .and_then(|s| src.snippet(&s));
        let reason = if key.is_some() {
            "duplicate key: each key and table may be defined once".to_string()
        } else {
            message
        };
        ScenarioError::Key {
            path: path.to_string(),
            at: Some(src.line_column(e.span().map_or(0, |s| s.start))),
            key,
            value: None,
            reason,
        }
    })?;
    let src = Source {
        text,
        doc: doc.get_ref(),
    };
    let deserializer = toml::de::Deserializer::from(doc.clone());
    let located = |at_key: String, e: &toml::de::Error| type_error(path, &src, at_key, e);
    let file: ScenarioFileOf<IgnoredAny> = serde_path_to_error::deserialize(deserializer)
        .map_err(|e| located(e.path().to_string(), e.inner()))?;
    // `[weights]` as the named model's parameters (a missing table was reported above).
    let mut track = serde_path_to_error::Track::new();
    let weights = doc
        .get_ref()
        .get("weights")
        .cloned()
        .ok_or_else(|| located(".".into(), &serde::de::Error::missing_field("weights")))?;
    let table = serde_path_to_error::Deserializer::new(
        toml::de::ValueDeserializer::from(weights),
        &mut track,
    );
    let model = file.controller.model;
    let params = model.read_params(table).map_err(|e| {
        let at = track.path().to_string();
        let mut error = located(
            if at == "." {
                "weights".into()
            } else {
                format!("weights.{at}")
            },
            &e,
        );
        // Which keys [weights] has is the model's: say which model a key was missing from
        // or unknown to (after the deserializer's own words, which list the names).
        if let ScenarioError::Key { reason, .. } = &mut error {
            let whose = format!("the parameters of controller.model = {}", model.name());
            if reason.starts_with("missing") {
                *reason = format!("missing: one of {whose} (docs/notes/scenarios.md)");
            } else if reason.starts_with("unknown field") {
                reason.push_str(&format!(" ({whose})"));
            }
        }
        error
    })?;
    let file = file.with_weights(params);
    // Serialized through JSON, not TOML: a TOML value holds integers up to 2^63 - 1 only,
    // while the file's unsigned keys (`sensor.seed`) read, like their flags, up to 2^64 - 1.
    let read = serde_json::to_value(&file).map_err(|e| ScenarioError::Key {
        path: path.to_string(),
        at: None,
        key: None,
        value: None,
        reason: format!("internal: the parsed file does not serialize back: {e}"),
    })?;
    let read = match read {
        serde_json::Value::Object(map) => map,
        _ => serde_json::Map::new(),
    };
    if let Some((key, span, written, held)) = extra_elements(doc.get_ref(), &read, "") {
        return Err(ScenarioError::Key {
            path: path.to_string(),
            at: Some(src.line_column(span.start)),
            value: src.span_of(&key).and_then(|s| src.snippet(&s)),
            key: Some(key),
            reason: format!("{written} elements where {held} are expected"),
        });
    }
    Ok((file, doc))
}

/// A key error of the deserializer, located: `at_key` is the path it reports (`.` for the
/// top level), `e` its error (message and span).
fn type_error(path: &str, src: &Source<'_>, at_key: String, e: &toml::de::Error) -> ScenarioError {
    let mut key = (at_key != ".").then_some(at_key);
    let message = e.message().trim().to_string();
    let span = e.span();
    let mut value = span.as_ref().and_then(|s| src.snippet(s));
    let mut reason = message.clone();
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|r| r.strip_suffix('`'))
    {
        key = Some(match key {
            Some(table) => format!("{table}.{field}"),
            None => field.to_string(),
        });
        value = None;
        reason = "missing: a required key (docs/notes/scenarios.md lists the optional ones)".into();
    } else if message.starts_with("unknown field") {
        // The span is the key itself: repeating it as a value says nothing.
        value = None;
    } else if let Some(plain) = plain_expectation(&message) {
        reason = plain.into_owned();
    }
    ScenarioError::Key {
        path: path.to_string(),
        at: span.map(|s| src.line_column(s.start)),
        key,
        value,
        reason,
    }
}

/// What a value must be, in words, for serde's `invalid type: ..., expected u64` and
/// `invalid value: ..., expected usize`: the Rust type names mean nothing to a reader of
/// the file, and serde's own account of the value given is left out, since the key and the
/// value as written are shown beside the reason (serde writes `1e300` given for a table as
/// its 301 digits). A count given as a fraction is told only that it must be whole: its
/// key's own range (`rhc.n` at least 1) is checked after parsing, so "`>= 0`" would send
/// `2.5` to `0`, which that check refuses next.
fn plain_expectation(message: &str) -> Option<Cow<'static, str>> {
    let wrong_type = message.starts_with("invalid type: ");
    if !(wrong_type || message.starts_with("invalid value: ")) {
        return None;
    }
    let (_, expected) = message.rsplit_once(", expected ")?;
    let plain = match expected {
        "f64" | "f32" => "must be a number",
        "u64" => "must be a whole number from 0 to 18446744073709551615 (2^64 - 1)",
        "usize" if wrong_type => "must be a whole number",
        "usize" => "must be a whole number >= 0",
        "u32" => "must be a whole number from 0 to 4294967295 (2^32 - 1)",
        "i64" | "isize" => "must be a whole number",
        "a boolean" | "bool" => "must be true or false",
        // The shapes, for a value of another type only: an invalid value of the right
        // type keeps serde's words, which say what is wrong with it.
        _ if !wrong_type => return None,
        "a string" => "must be a string",
        "a sequence" => "must be a list",
        _ if expected.starts_with("struct ") => "must be a table",
        _ => {
            let length = expected.strip_prefix("an array of length ")?;
            return Some(format!("must be a list of {length} values").into());
        }
    };
    Some(plain.into())
}

/// Longest scenario name, in bytes: a file name has at most 255, and `pvfc reproduce` adds
/// at most 42 to the name (`_rhc_T` with the horizon as [`text::num`] writes it, at most 23
/// characters, and `_constant.csv`).
pub const MAX_NAME_BYTES: usize = 200;

/// Longest `description` and `reproduce.table`, in bytes: a line of the outputs (the
/// shipped files' are below 100). Every run and every point of `pvfc study` holds a copy of
/// the scenario, so a description of 1 MB in a study of 10 000 points asked for 10 GB
/// before the first run.
pub const MAX_LINE_BYTES: usize = 1000;

/// Why the solver of settings `r` is too large to build, if it is: a size above 10000, or
/// sizes each within that whose workspace is above 200 MB on some listed model. The error
/// is the key that sized it (under `table`: `rhc` for a scenario file, `settings` for the
/// Python controller's), its value and why. Shared by every reader of solver settings, so
/// that one limit holds wherever a user can give them.
pub fn solver_size_problem(r: &Settings, table: &str) -> Option<(String, usize, String)> {
    for (key, v) in [
        ("n", r.n),
        ("kmax", r.kmax),
        ("init_kmax", r.init_kmax),
        ("init_max_iter", r.init_max_iter),
    ] {
        if v > MAX_WORKSPACE {
            return Some((
                format!("{table}.{key}"),
                v,
                format!("sizes a solver workspace or loop; at most {MAX_WORKSPACE}"),
            ));
        }
    }
    // Each size is at most 10000 here, so no count overflows.
    let bytes = LoopModel::all()
        .iter()
        .filter_map(|m| m.workspace_bytes(r))
        .max()
        .unwrap_or(usize::MAX);
    if bytes <= MAX_SOLVER_BYTES {
        return None;
    }
    let (key, k) = if r.init_kmax > r.kmax {
        ("init_kmax", r.init_kmax)
    } else {
        ("kmax", r.kmax)
    };
    Some((
        format!("{table}.{key}"),
        k,
        format!(
            "with {table}.n = {} the solver's workspace is {:.1} GB; at most {} MB: lower \
             {table}.{key} or {table}.n",
            r.n,
            bytes as f64 * 1e-9,
            MAX_SOLVER_BYTES / 1_000_000
        ),
    ))
}

/// Why `span` (s) is not a whole number of control periods `dt`, if it is not: `span /
/// dt` may differ from an integer by the rounding of the two decimal numbers, never by a
/// fraction of a period. `why` says what needs whole periods; the reason suggests the two
/// nearest spans that are. One rule for every time that must fall on a period
/// (`time.duration`, `target.waypoints[i].at`).
pub(crate) fn not_whole_periods(span: f64, dt: f64, why: &str) -> Option<String> {
    let periods = span / dt;
    let steps = periods.round();
    ((periods - steps).abs() > WHOLE_PERIODS_SLACK * steps.max(1.0)).then(|| {
        format!(
            "is {} control periods of time.dt = {} s, not a whole number; {why} (e.g. {} or \
             {} s)",
            text::quotient(periods),
            text::num(dt),
            text::num(periods.floor().max(1.0) * dt),
            text::num(periods.ceil() * dt)
        )
    })
}

/// The reason refusing a list of `len` entries, each of which is `what`, for more than
/// [`MAX_LIST_ENTRIES`].
pub(crate) fn list_too_long(len: usize, what: &str) -> String {
    format!(
        "has {len} entries; at most {MAX_LIST_ENTRIES} (each is {what}, and every run \
         holds a copy of the file's lists)"
    )
}

/// Why `name` cannot be a scenario's name, if it cannot: `pvfc reproduce` names its CSVs
/// `NAME_law_..._planner.csv` inside the output folder, so a name must be a plain file-name
/// stem; a `/`, `\` or `..` would write elsewhere, a control character would reach the
/// terminal in every line that prints the name, and a longer name than
/// [`MAX_NAME_BYTES`] would fail the write of the first CSV, after every run.
pub fn name_problem(name: &str) -> Option<String> {
    if name.is_empty() {
        Some("must not be empty: it is the stem of output file names".into())
    } else if name.len() > MAX_NAME_BYTES {
        Some(format!(
            "is {} bytes; at most {MAX_NAME_BYTES} (it is the stem of output file names, \
             which have at most 255)",
            name.len()
        ))
    } else if name.contains(['/', '\\']) {
        Some("must be a plain file-name stem (it names output files): no `/` or `\\`".into())
    } else if name.contains("..") {
        Some("must be a plain file-name stem (it names output files): no `..`".into())
    } else if name.chars().any(char::is_control) {
        Some(
            "must be a plain file-name stem (it names output files): no NUL or control characters"
                .into(),
        )
    } else {
        None
    }
}

/// Parses scenario text into the file's types (errors located as by
/// [`Scenario::from_toml`], which also checks the values) and applies `overrides`: the file
/// as a run with those overrides sees it, for writing a variant of it ([`to_toml`]).
pub fn parse_file(
    text: &str,
    path: &str,
    overrides: &Overrides,
) -> Result<ScenarioFile, ScenarioError> {
    let (mut file, _) = parse(text, path)?;
    overrides.apply(&mut file);
    Ok(file)
}

/// A scenario file as TOML text that reads back as the same [`ScenarioFile`]: every key
/// from the types (an omitted optional key stays omitted), numbers in the shortest form
/// that reads back bit for bit, a `u64` seed over its whole range. The text has no
/// comments.
pub fn to_toml(file: &ScenarioFile) -> Result<String, String> {
    toml::to_string(file).map_err(|e| format!("cannot write the scenario as TOML: {e}"))
}

impl Scenario {
    /// Reads, parses and checks a scenario file.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self, ScenarioError> {
        let text = read_text(path)?;
        Self::from_toml(&text, &path.display().to_string(), overrides)
    }

    /// Parses and checks scenario text; `path` only labels the errors.
    pub fn from_toml(text: &str, path: &str, overrides: &Overrides) -> Result<Self, ScenarioError> {
        let (file, doc) = parse(text, path)?;
        let src = Source {
            text,
            doc: doc.get_ref(),
        };
        Self::check(file, path, overrides, Some(&src))
    }

    /// Checks a parsed file with the overrides applied.
    pub fn from_file(
        file: ScenarioFile,
        path: &str,
        overrides: &Overrides,
    ) -> Result<Self, ScenarioError> {
        Self::check(file, path, overrides, None)
    }

    fn check(
        mut file: ScenarioFile,
        path: &str,
        overrides: &Overrides,
        src: Option<&Source<'_>>,
    ) -> Result<Self, ScenarioError> {
        overrides.apply(&mut file);
        let err = |key: &str, value: String, reason: String| {
            let flag = overrides.flag_for(key);
            ScenarioError::Key {
                path: path.to_string(),
                at: src
                    .filter(|_| flag.is_none())
                    .and_then(|s| Some(s.line_column(s.span_of(key)?.start))),
                key: Some(match flag {
                    Some(f) => format!("{key} ({f})"),
                    None => key.to_string(),
                }),
                value: Some(value),
                reason,
            }
        };
        if let Some(reason) = name_problem(&file.name) {
            return Err(err("name", format!("{:?}", file.name), reason));
        }
        let tables = file.reproduce.as_ref().map(|r| r.table.as_str());
        for (key, line) in [
            ("description", Some(file.description.as_str())),
            ("reproduce.table", tables),
        ] {
            if let Some(line) = line.filter(|l| l.len() > MAX_LINE_BYTES) {
                return Err(err(
                    key,
                    format!("\"{}\"", text::snippet(line)),
                    format!(
                        "is {} bytes; at most {MAX_LINE_BYTES} (a line of the outputs, and a copy \
                         of it goes with every run and every point of pvfc study)",
                        line.len()
                    ),
                ));
            }
        }
        let value_err =
            |key: &str, value: f64, reason: &str| err(key, text::num(value), reason.into());
        let located = |key: String, message: String| Problem {
            at: src
                .filter(|_| overrides.flag_for(&key).is_none())
                .and_then(|s| Some(s.line_column(s.span_of(&key)?.start))),
            key,
            message,
            value_and_reason: None,
        };
        let positive = |key: &str, v: f64| {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(value_err(key, v, "must be a finite number > 0"))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(value_err(key, v, "must be a finite number >= 0"))
            }
        };
        let t = &file.time;
        positive("time.dt", t.dt)?;
        positive("time.duration", t.duration)?;
        positive("time.cost_interval", t.cost_interval)?;
        if t.dt > t.duration {
            return Err(value_err(
                "time.dt",
                t.dt,
                &format!("exceeds time.duration = {}", text::num(t.duration)),
            ));
        }
        let periods = t.duration / t.dt;
        let steps = periods.round();
        if steps > MAX_STEPS {
            return Err(value_err(
                "time.duration",
                t.duration,
                &format!(
                    "needs {} control periods of {} s; at most {} are run",
                    text::num(steps),
                    text::num(t.dt),
                    text::num(MAX_STEPS)
                ),
            ));
        }
        if let Some(reason) = not_whole_periods(t.duration, t.dt, "a run covers whole periods") {
            return Err(value_err("time.duration", t.duration, &reason));
        }
        if t.cost_interval > t.duration * (1.0 + 1e-12) {
            return Err(value_err(
                "time.cost_interval",
                t.cost_interval,
                &format!("exceeds time.duration = {}", text::num(t.duration)),
            ));
        }
        let s = &file.sensor;
        non_negative("sensor.noise_std", s.noise_std)?;
        non_negative("sensor.latency", s.latency)?;
        if s.latency >= t.duration {
            return Err(value_err(
                "sensor.latency",
                s.latency,
                &format!(
                    "must be below time.duration = {} s: no frame after the first would \
                     arrive within the run",
                    text::num(t.duration)
                ),
            ));
        }
        if let Some(r) = s.frame_rate {
            positive("sensor.frame_rate", r)?;
            // At most one frame per control period can be used: the controller reads the
            // camera once a period, so faster frames would only be thrown away.
            if r * t.dt > 1.0 + 1e-9 {
                return Err(value_err(
                    "sensor.frame_rate",
                    r,
                    &format!(
                        "exceeds 1/time.dt = {} frames/s: the controller reads one frame per \
                         control period; omit the key for a frame every period",
                        text::num(1.0 / t.dt)
                    ),
                ));
            }
        }
        let pending = pending_frames(s, t.dt);
        if pending > MAX_PENDING_FRAMES {
            return Err(value_err(
                "sensor.latency",
                s.latency,
                &format!(
                    "holds {} frames in flight; at most {} (the latency buffer's bound)",
                    text::num(pending),
                    text::num(MAX_PENDING_FRAMES)
                ),
            ));
        }
        let pl = &file.plant;
        for (key, v) in [
            ("plant.max_linear_speed", pl.max_linear_speed),
            ("plant.max_angular_speed", pl.max_angular_speed),
        ] {
            if v.is_nan() || v <= 0.0 {
                return Err(value_err(key, v, "must be > 0 (omit the key for no limit)"));
            }
        }
        if let Some(v) = pl.velocity_offset.iter().find(|v| !v.is_finite()) {
            return Err(value_err(
                "plant.velocity_offset",
                *v,
                "must be finite (omit the key for no offset)",
            ));
        }
        if pl.actuated.iter().all(|a| !a) {
            return Err(err(
                "plant.actuated",
                format!("{:?}", pl.actuated),
                "no velocity component reaches the camera".into(),
            ));
        }
        let r = &file.rhc;
        if let Some((key, value, reason)) = solver_size_problem(r, "rhc") {
            return Err(err(&key, value.to_string(), reason));
        }
        let steps = file.planner.max_steps_per_advance;
        if steps > MAX_PLANNER_STEPS {
            return Err(err(
                "planner.max_steps_per_advance",
                steps.to_string(),
                format!(
                    "at most {MAX_PLANNER_STEPS}: one control period's plan may take that \
                     many integrator steps, and a stop (Ctrl-C) is seen only between periods"
                ),
            ));
        }
        let settings = Settings {
            dt: t.dt,
            ..file.rhc
        };
        if let Err(e) = settings.validate() {
            let key = match e.field {
                "tf" => "rhc.horizon".to_string(),
                "dt" => "time.dt".to_string(),
                f => format!("rhc.{f}"),
            };
            let value = match e.value {
                SettingValue::Count(n) => n.to_string(),
                SettingValue::Real(v) => text::num(v),
            };
            return Err(err(&key, value, e.requirement.into()));
        }
        if let Some(rep) = &file.reproduce {
            if rep.horizons.len() != rep.paper_rhc_costs.len() {
                return Err(err(
                    "reproduce.paper_rhc_costs",
                    text::nums(&rep.paper_rhc_costs),
                    format!(
                        "has {} but reproduce.horizons has {}",
                        text::count(rep.paper_rhc_costs.len(), "entry", "entries"),
                        rep.horizons.len()
                    ),
                ));
            }
            if rep.horizons.len() > MAX_LIST_ENTRIES {
                return Err(err(
                    "reproduce.horizons",
                    text::nums(&rep.horizons),
                    list_too_long(rep.horizons.len(), "two runs of pvfc reproduce"),
                ));
            }
            for &h in &rep.horizons {
                positive("reproduce.horizons", h)?;
            }
            // The paper's costs, printed beside the runs' and compared with them: a cost
            // (29) is finite and never negative, and a NaN would show as a paper's value.
            non_negative("reproduce.paper_passivity_cost", rep.paper_passivity_cost)?;
            for &c in &rep.paper_rhc_costs {
                non_negative("reproduce.paper_rhc_costs", c)?;
            }
        }

        if let Some(sw) = &file.sweep {
            crate::sweep::check(sw, &err)?;
        }

        let waypoints = &file.target.waypoints;
        if waypoints.len() > MAX_LIST_ENTRIES {
            return Err(err(
                "target.waypoints",
                format!("[{} tables]", waypoints.len()),
                list_too_long(waypoints.len(), "a goal the run moves to"),
            ));
        }

        let c = &file.camera;
        let problem = ProblemConfig {
            points: c.points.clone(),
            intrinsics: c.intrinsics,
            fov: c.fov,
            parameters: file.weights,
            passivity_gain: file.controller.passivity_gain,
            planner: file.controller.planner.then_some(file.planner),
            g_co0: file.initial.g_co.pose(),
            g_bar0: file.initial.g_bar.pose(),
            g_cd_f: file.target.g_cd.pose(),
            waypoints: waypoints.iter().map(Waypoint::next_goal).collect(),
            dt: t.dt,
            duration: t.duration,
        };
        // The planner's settings are checked even when it is off, so that switching it on
        // from the command line cannot meet a bad file value for the first time mid-run;
        // every one by the library's own checks (PlannerConfig::problems), under its key.
        let with_planner = ProblemConfig {
            planner: Some(file.planner),
            ..problem.clone()
        };
        let checked = validation::validate(&problem)
            .and_then(|w| validation::validate(&with_planner).map(|_| w));
        // What only the file states of each waypoint (which of `at` and `reached_within`
        // it gives, the tolerance in its degrees), listed after the problem checks.
        let entry_errors = validation::waypoint_entry_errors(waypoints);
        let checked = match checked {
            Ok(w) if entry_errors.is_empty() => Ok(w),
            Ok(_) => Err(validation::ValidationErrors(entry_errors)),
            Err(mut errs) => {
                errs.0.extend(entry_errors);
                Err(errs)
            }
        };
        let mut warnings = checked.map_err(|errs| ScenarioError::Validation {
            path: path.to_string(),
            errors: errs
                .0
                .iter()
                .map(|e| Problem {
                    value_and_reason: e
                        .value_and_reason()
                        .map(|(v, r)| (v, overrides.name_duration_flag(&r))),
                    ..located(e.key(), overrides.name_duration_flag(&e.to_string()))
                })
                .collect(),
        })?;
        // Only a run of the receding-horizon law uses the model (the passivity law is the
        // paper's, on the paper's weights).
        let model = file.weights.model();
        if !model.is_papers() && file.controller.law == LawKind::Rhc {
            warnings.push(ValidationWarning::Theorem1NotChecked {
                model: model.name(),
            });
        }
        let camera =
            CameraModel::new(&c.points, c.intrinsics[0], c.intrinsics[1], c.fov).map_err(|e| {
                ScenarioError::Validation {
                    path: path.to_string(),
                    errors: vec![located("camera".to_string(), format!("camera.points: {e}"))],
                }
            })?;
        Ok(Scenario {
            name: file.name,
            description: file.description,
            camera,
            sensor: file.sensor,
            g_co0: problem.g_co0,
            g_bar0: problem.g_bar0,
            g_cd_f: problem.g_cd_f,
            waypoints: problem.waypoints,
            dt: t.dt,
            duration: t.duration,
            cost_interval: t.cost_interval,
            parameters: file.weights,
            law: file.controller.law,
            passivity_gain: file.controller.passivity_gain,
            rhc: settings,
            planner: problem.planner,
            planner_config: file.planner,
            plant: file.plant,
            paper: file.reproduce,
            sweep: file.sweep,
            warnings: warnings.iter().map(ValidationWarning::to_string).collect(),
        })
    }

    /// The paper's weights among the model's parameters: the passivity law's default gain
    /// and the reported cost (29).
    pub fn weights(&self) -> Weights {
        self.parameters.paper_weights()
    }

    /// A copy with another law, planner setting or horizon (used by `pvfc reproduce`); the
    /// values were all checked at load time.
    pub fn variant(&self, law: LawKind, planner: bool, horizon: Option<f64>) -> Scenario {
        let mut s = self.clone();
        s.law = law;
        s.planner = planner.then_some(self.planner_config);
        if let Some(h) = horizon {
            s.rhc.tf = h;
        }
        s
    }

    /// Number of control periods simulated.
    pub fn steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::plain_expectation;

    #[test]
    fn serdes_primitive_expectations_are_said_in_words() {
        let plain = |m: &str| plain_expectation(m).map(|p| p.into_owned());
        let some = |m: &str| Some(m.to_string());
        assert_eq!(
            plain("invalid type: floating point `2.5`, expected usize"),
            some("must be a whole number")
        );
        assert_eq!(
            plain("invalid value: integer `-1`, expected usize"),
            some("must be a whole number >= 0")
        );
        assert_eq!(
            plain("invalid type: integer `18446744073709551616` as i128, expected u64"),
            some("must be a whole number from 0 to 18446744073709551615 (2^64 - 1)")
        );
        assert_eq!(
            plain("invalid type: string \"x\", expected f64"),
            some("must be a number")
        );
        // A value of another type than a table, list or string is told the shape.
        assert_eq!(
            plain("invalid type: floating point `1000000000.0`, expected struct PoseSpec"),
            some("must be a table")
        );
        assert_eq!(
            plain("invalid type: string \"x\", expected a sequence"),
            some("must be a list")
        );
        assert_eq!(
            plain("invalid type: integer `1`, expected an array of length 3"),
            some("must be a list of 3 values")
        );
        assert_eq!(
            plain("invalid type: integer `5`, expected a string"),
            some("must be a string")
        );
        // Other messages keep serde's words: a length, an invalid value of the right type.
        assert_eq!(
            plain("invalid length 2, expected an array of length 3"),
            None
        );
        assert_eq!(
            plain("invalid value: string \"x\", expected a sequence"),
            None
        );
    }
}
