//! The wire format: a request line read into a [`Request`], a reply written as one line,
//! and the kinds of error a reply can carry ([`ErrorKind`]).
//!
//! A request is read as JSON (`serde_json::Value`) and then taken apart by hand, so that
//! every refusal names the field (`step.features[3]`), the value found and why it is
//! refused, in one line.

use core::fmt;
use std::borrow::Cow;

use pvfc::camera::{CameraError, DEFAULT_CAPACITY, Features};
use pvfc::controller::ControllerError;
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::se3::{Pose, Twist};
use pvfc_capi::PvfcStatus;
use pvfc_sim::scenario::PoseSpec;
use serde::Serialize;
use serde_json::{Map, Value};

/// The protocol's version, reported by `{"info": null}`. It changes when a request or a
/// reply changes shape; fields added to a reply do not change it.
pub const PROTOCOL_VERSION: u32 = 1;

/// The request names, in the order the documentation lists them.
pub const REQUESTS: [&str; 11] = [
    "command",
    "commit",
    "step",
    "skip",
    "set_estimate",
    "set_goal",
    "goal",
    "estimate",
    "goal_distance",
    "reset",
    "info",
];

/// The most characters of a client's value a message quotes.
const SHOWN_CHARS: usize = 40;

/// One request, its arguments checked for shape (the loop checks their values).
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// `{"command": {"t": s, "features": [..]}}`: the first half of a period.
    Command {
        /// The period's time (s).
        t: f64,
        /// The measured image, two values per point (px).
        features: Features,
    },
    /// `{"commit": {"v_wc": [6]}}`: the second half, with the executed velocity.
    Commit {
        /// The camera velocity the robot executed.
        v_wc: Twist,
    },
    /// `{"step": {"t": s, "features": [..]}}`: a command and its commit with the commanded
    /// velocity.
    Step {
        /// The period's time (s).
        t: f64,
        /// The measured image.
        features: Features,
    },
    /// `{"skip": {"v_wc": [6]}}`: a period without an image.
    Skip {
        /// The camera velocity the robot executed.
        v_wc: Twist,
    },
    /// `{"set_estimate": POSE}`: re-initialises the observer.
    SetEstimate(Pose),
    /// `{"set_goal": POSE}`: moves the goal.
    SetGoal(Pose),
    /// `{"goal": null}`: reads the goal.
    Goal,
    /// `{"estimate": null}`: reads the observer's estimate.
    Estimate,
    /// `{"goal_distance": null}`: how far the estimate is from the goal.
    GoalDistance,
    /// `{"reset": null}`: the law's reset.
    Reset,
    /// `{"info": null}`: the scenario and the server.
    Info,
}

/// What went wrong, as a reply's `error.kind` names it.
///
/// The protocol's own kinds, and the library's refusals classified as the C interface
/// classifies them ([`PvfcStatus::of_loop`]), named by its status codes in lower case
/// (`out_of_order` is `PVFC_STATUS_OUT_OF_ORDER`): one classification for both layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// The line is not JSON (or holds a number beyond `f64`, or nesting deeper than 128).
    InvalidJson,
    /// JSON, but not a request: not an object of one key, an unknown name, a missing,
    /// unknown or mistyped field, an array of the wrong length.
    InvalidRequest,
    /// A line longer than the server's limit; the connection is closed.
    LineTooLong,
    /// The client closed its side in the middle of a line; the connection is closed.
    IncompleteLine,
    /// No complete line within the idle timeout; the connection is closed.
    Timeout,
    /// The server is stopping (SIGINT, SIGTERM); the connection is closed.
    Shutdown,
    /// A bug: the server caught a panic. The connection is closed; the server goes on.
    Internal,
    /// A refusal of the library's: out of order, a time going back, a pose it refuses, a
    /// solver, observer or planner failure, ...
    Library(PvfcStatus),
}

impl ErrorKind {
    /// The name in replies.
    pub fn name(self) -> Cow<'static, str> {
        Cow::Borrowed(match self {
            ErrorKind::InvalidJson => "invalid_json",
            ErrorKind::InvalidRequest => "invalid_request",
            ErrorKind::LineTooLong => "line_too_long",
            ErrorKind::IncompleteLine => "incomplete_line",
            ErrorKind::Timeout => "timeout",
            ErrorKind::Shutdown => "shutdown",
            ErrorKind::Internal => "internal",
            ErrorKind::Library(status) => {
                let name = status.name().to_str().unwrap_or("PVFC_STATUS_UNNAMED");
                let name = name.strip_prefix("PVFC_STATUS_").unwrap_or(name);
                return Cow::Owned(name.to_ascii_lowercase());
            }
        })
    }

    /// The kind of a loop's refusal.
    pub fn of(e: &ControllerError) -> Self {
        ErrorKind::Library(PvfcStatus::of_loop(e))
    }
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// A refused request: the reply `{"error": {"kind": .., "message": ..}}`.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    /// What went wrong.
    pub kind: ErrorKind,
    /// One line naming the field, the value and why.
    pub message: String,
}

impl Refusal {
    /// A refusal of `kind` with `message`.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            message: message.into(),
        }
    }

    fn request(message: String) -> Self {
        Self::new(ErrorKind::InvalidRequest, message)
    }
}

impl From<&ControllerError> for Refusal {
    fn from(e: &ControllerError) -> Self {
        Self::new(ErrorKind::of(e), e.to_string())
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.kind, self.message)
    }
}

impl std::error::Error for Refusal {}

/// A value as a message quotes it: compact JSON, cut after [`SHOWN_CHARS`] characters.
fn shown(v: &Value) -> String {
    let text = v.to_string();
    cut(&text)
}

/// A client's text cut after [`SHOWN_CHARS`] characters (with `...`).
fn cut(text: &str) -> String {
    match text.char_indices().nth(SHOWN_CHARS) {
        Some((at, _)) => format!("{}...", &text[..at]),
        None => text.to_owned(),
    }
}

/// What a value is, for "X is a string, not a number".
fn what(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// A value refused as not what `wanted` says, at `path`.
fn not(path: &dyn fmt::Display, v: &Value, wanted: &str) -> Refusal {
    Refusal::request(format!("{path}: {} is {}, not {wanted}", shown(v), what(v)))
}

/// A number (serde_json reads only finite numbers: `NaN`, `Infinity` and `1e999` are not
/// JSON and refused before this).
fn number(path: &dyn fmt::Display, v: &Value) -> Result<f64, Refusal> {
    match v.as_f64() {
        Some(x) => Ok(x),
        None => Err(not(path, v, "a number")),
    }
}

/// A field path `request.field`, or `request.field[i]`, `request.field[i][j]`.
struct Path<'a> {
    request: &'a str,
    field: &'a str,
    index: [Option<usize>; 2],
}

impl<'a> Path<'a> {
    fn new(request: &'a str, field: &'a str) -> Self {
        Self {
            request,
            field,
            index: [None, None],
        }
    }

    fn at(&self, i: usize) -> Self {
        let index = match self.index {
            [None, _] => [Some(i), None],
            [first, _] => [first, Some(i)],
        };
        Self { index, ..*self }
    }
}

impl fmt::Display for Path<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.request)?;
        if !self.field.is_empty() {
            write!(f, ".{}", self.field)?;
        }
        for i in self.index.iter().flatten() {
            write!(f, "[{i}]")?;
        }
        Ok(())
    }
}

/// An array of numbers into `out`, which fixes the length, `unit` saying what they are.
fn numbers(path: &Path, v: &Value, out: &mut [f64], what_: &str) -> Result<(), Refusal> {
    let Value::Array(items) = v else {
        return Err(not(
            path,
            v,
            &format!("an array of {} numbers ({what_})", out.len()),
        ));
    };
    if items.len() != out.len() {
        return Err(Refusal::request(format!(
            "{path}: {} values, not {} ({what_})",
            items.len(),
            out.len()
        )));
    }
    for (i, (x, item)) in out.iter_mut().zip(items).enumerate() {
        *x = number(&path.at(i), item)?;
    }
    Ok(())
}

/// The fields of an object argument, each taken once; what is left is refused.
struct Fields<'a> {
    request: &'a str,
    map: &'a Map<String, Value>,
    /// The fields this argument has, for the messages.
    known: &'a str,
}

impl<'a> Fields<'a> {
    /// The argument of `request` as an object with the fields `known` (for the messages:
    /// `"t" (s) and "features" (px)`), `shape` showing the whole argument.
    fn of(request: &'a str, v: &'a Value, known: &'a str, shape: &str) -> Result<Self, Refusal> {
        match v {
            Value::Object(map) => Ok(Self {
                request,
                map,
                known,
            }),
            _ => Err(not(&request, v, &format!("an object {shape}"))),
        }
    }

    fn get(&self, name: &str) -> Option<&'a Value> {
        self.map.get(name)
    }

    fn required(&self, name: &str, about: &str) -> Result<&'a Value, Refusal> {
        self.get(name).ok_or_else(|| {
            Refusal::request(format!(
                "{}: no field \"{name}\" ({about}); {} has {}",
                self.request, self.request, self.known
            ))
        })
    }

    /// Refuses a field not in `names`.
    fn only(&self, names: &[&str]) -> Result<(), Refusal> {
        match self.map.keys().find(|k| !names.contains(&k.as_str())) {
            Some(k) => Err(Refusal::request(format!(
                "{}: unknown field {}; {} has {}",
                self.request,
                shown(&Value::String(k.clone())),
                self.request,
                self.known
            ))),
            None => Ok(()),
        }
    }
}

/// Reads one request line (without its newline) for a camera of `points` points.
pub fn parse(line: &[u8], points: usize) -> Result<Request, Refusal> {
    let value: Value = serde_json::from_slice(line)
        .map_err(|e| Refusal::new(ErrorKind::InvalidJson, format!("not JSON: {e}")))?;
    let Value::Object(map) = &value else {
        return Err(Refusal::request(format!(
            "a request is an object of one key, its name ({{\"info\": null}}); got {} ({})",
            shown(&value),
            what(&value)
        )));
    };
    let mut entries = map.iter();
    let (Some((name, arg)), None) = (entries.next(), entries.next()) else {
        return Err(Refusal::request(format!(
            "a request is an object of one key, its name ({{\"info\": null}}); got {} keys",
            map.len()
        )));
    };
    match name.as_str() {
        "command" => {
            period("command", arg, points).map(|(t, features)| Request::Command { t, features })
        }
        "step" => period("step", arg, points).map(|(t, features)| Request::Step { t, features }),
        "commit" => velocity("commit", arg).map(|v_wc| Request::Commit { v_wc }),
        "skip" => velocity("skip", arg).map(|v_wc| Request::Skip { v_wc }),
        "set_estimate" => pose("set_estimate", arg).map(Request::SetEstimate),
        "set_goal" => pose("set_goal", arg).map(Request::SetGoal),
        "goal" => nothing("goal", arg).map(|()| Request::Goal),
        "estimate" => nothing("estimate", arg).map(|()| Request::Estimate),
        "goal_distance" => nothing("goal_distance", arg).map(|()| Request::GoalDistance),
        "reset" => nothing("reset", arg).map(|()| Request::Reset),
        "info" => nothing("info", arg).map(|()| Request::Info),
        _ => Err(Refusal::request(format!(
            "unknown request {}; the requests are {}",
            shown(&Value::String(name.clone())),
            REQUESTS.join(", ")
        ))),
    }
}

/// `{"t": s, "features": [2n values]}`.
fn period(request: &str, arg: &Value, points: usize) -> Result<(f64, Features), Refusal> {
    const KNOWN: &str = "\"t\" (s) and \"features\" (x, y per point, px)";
    let fields = Fields::of(
        request,
        arg,
        KNOWN,
        "{\"t\": s, \"features\": [x, y per point, px]}",
    )?;
    fields.only(&["t", "features"])?;
    let t = number(
        &Path::new(request, "t"),
        fields.required("t", "the period's time, s")?,
    )?;
    let v = fields.required("features", "the measured image, x, y per point, px")?;
    let mut values = [0.0; 2 * DEFAULT_CAPACITY];
    let out = &mut values[..2 * points];
    numbers(
        &Path::new(request, "features"),
        v,
        out,
        &format!("x, y for each of the camera's {points} points, px"),
    )?;
    let features = Features::from_slice(out).map_err(|e: CameraError| {
        // The count was checked against the camera, whose count fits the capacity.
        Refusal::new(ErrorKind::Internal, format!("{request}.features: {e}"))
    })?;
    Ok((t, features))
}

/// `{"v_wc": [6]}`.
fn velocity(request: &str, arg: &Value) -> Result<Twist, Refusal> {
    const KNOWN: &str = "\"v_wc\" (the executed camera velocity [v; w], m/s and rad/s)";
    let fields = Fields::of(request, arg, KNOWN, "{\"v_wc\": [v; w]}")?;
    fields.only(&["v_wc"])?;
    let v = fields.required("v_wc", "the executed camera velocity")?;
    let mut out = [0.0; 6];
    numbers(
        &Path::new(request, "v_wc"),
        v,
        &mut out,
        "the camera's body velocity [v; w], m/s and rad/s",
    )?;
    Ok(Twist::from(out))
}

/// `{"p": [3], "r": [[3], [3], [3]]}` or `{"p": [3], "xi_theta": [3]}`.
fn pose(request: &str, arg: &Value) -> Result<Pose, Refusal> {
    const KNOWN: &str = "\"p\" (m) and one of \"r\" (3 rows of 3) or \"xi_theta\" (rad)";
    let fields = Fields::of(
        request,
        arg,
        KNOWN,
        "{\"p\": [3], \"r\": [[3], [3], [3]]} or {\"p\": [3], \"xi_theta\": [3]}",
    )?;
    fields.only(&["p", "r", "xi_theta"])?;
    let mut p = [0.0; 3];
    numbers(
        &Path::new(request, "p"),
        fields.required("p", "the translation, m")?,
        &mut p,
        "the translation, m",
    )?;
    match (fields.get("r"), fields.get("xi_theta")) {
        (Some(_), Some(_)) => Err(Refusal::request(format!(
            "{request}: both \"r\" and \"xi_theta\": give the rotation one way"
        ))),
        (None, None) => Err(Refusal::request(format!(
            "{request}: no rotation: give \"r\" (the rotation matrix, 3 rows of 3) or \
             \"xi_theta\" (the rotation vector, rad)"
        ))),
        (None, Some(v)) => {
            let mut xi_theta = [0.0; 3];
            numbers(
                &Path::new(request, "xi_theta"),
                v,
                &mut xi_theta,
                "the rotation vector, rad",
            )?;
            // As the scenario reader turns a file's pose into one.
            Ok(PoseSpec { p, xi_theta }.pose())
        }
        (Some(v), None) => {
            let path = Path::new(request, "r");
            let rows = match v {
                Value::Array(rows) if rows.len() == 3 => rows,
                Value::Array(rows) => {
                    return Err(Refusal::request(format!(
                        "{path}: {} rows, not 3 (the rotation matrix, row by row)",
                        rows.len()
                    )));
                }
                _ => return Err(not(&path, v, "an array of 3 rows of 3 numbers")),
            };
            let mut r = Matrix3::zeros();
            for (i, row) in rows.iter().enumerate() {
                let mut values = [0.0; 3];
                numbers(
                    &path.at(i),
                    row,
                    &mut values,
                    "a row of the rotation matrix",
                )?;
                for (j, x) in values.into_iter().enumerate() {
                    r[(i, j)] = x;
                }
            }
            Ok(Pose::new(r, Vector3::from(p)))
        }
    }
}

/// The argument of a request that takes none: `null` (or `{}`).
fn nothing(request: &str, arg: &Value) -> Result<(), Refusal> {
    match arg {
        Value::Null => Ok(()),
        Value::Object(map) if map.is_empty() => Ok(()),
        _ => Err(not(
            &request,
            arg,
            &format!("null ({request} takes no argument: {{\"{request}\": null}})"),
        )),
    }
}

/// A pose in replies: the rotation matrix row by row and the translation, exactly (a
/// rotation vector would round).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseOut {
    /// `R`, row by row.
    pub r: [[f64; 3]; 3],
    /// `p` (m).
    pub p: [f64; 3],
}

impl From<&Pose> for PoseOut {
    fn from(g: &Pose) -> Self {
        let row = |i: usize| [g.r[(i, 0)], g.r[(i, 1)], g.r[(i, 2)]];
        Self {
            r: [row(0), row(1), row(2)],
            p: [g.p[0], g.p[1], g.p[2]],
        }
    }
}

/// Writes `{"ok": payload}` and a newline.
pub fn write_ok<T: Serialize + ?Sized>(out: &mut Vec<u8>, payload: &T) {
    #[derive(Serialize)]
    struct Ok<'a, T: ?Sized> {
        ok: &'a T,
    }
    write_line(out, &Ok { ok: payload });
}

/// Writes `{"error": {"kind": .., "message": ..}}` and a newline.
pub fn write_error(out: &mut Vec<u8>, refusal: &Refusal) {
    #[derive(Serialize)]
    struct Body<'a> {
        kind: Cow<'static, str>,
        message: &'a str,
    }
    #[derive(Serialize)]
    struct Error<'a> {
        error: Body<'a>,
    }
    write_line(
        out,
        &Error {
            error: Body {
                kind: refusal.kind.name(),
                message: &refusal.message,
            },
        },
    );
}

fn write_line<T: Serialize>(out: &mut Vec<u8>, value: &T) {
    // Serialising into a Vec fails only on a map with non-string keys, which no reply has;
    // a failure would still leave one line, that of the error.
    let start = out.len();
    if let Err(e) = serde_json::to_writer(&mut *out, value) {
        out.truncate(start);
        let message = Value::String(format!("cannot write the reply: {e}"));
        out.extend_from_slice(b"{\"error\":{\"kind\":\"internal\",\"message\":");
        out.extend_from_slice(message.to_string().as_bytes());
        out.extend_from_slice(b"}}");
    }
    out.push(b'\n');
}
