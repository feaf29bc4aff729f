//! Checks of a problem configuration at load time, before anything runs.
//!
//! [`validate`] collects every error (not just the first) so a user fixes a file in one go;
//! each names the offending field by its scenario-file key (`camera.points[3]`,
//! `planner.ks[2]`, `initial.g_bar`) and its value. Conditions that void a guarantee without
//! making the run meaningless (|theta| > pi/2 at the start, outside Theorem 1's assumption)
//! are warnings.
//!
//! The rules the library has for a part of the configuration (the camera, the weights, the
//! passivity gain, the planner settings) are the library's, applied through the functions
//! that list every problem of that part (`problems`) rather than refuse the first; this
//! module only names each problem by its key. The rest is the scenario's own.
//!
//! Depth sign: every point must lie on one side of the image plane, the side of
//! `camera.points[0]` at `initial.g_co`, at every pose the configuration defines (the start
//! `initial.g_co`, the estimate `initial.g_bar`, the target `target.g_cd`, every waypoint
//! `target.waypoints[i].g_cd`). A point behind the camera cannot be seen, and the
//! observer, the planner and the law all project every point, so a mixed-sign target is
//! meaningless. Which side is free: the projection, the image Jacobian and the navigation
//! function hold for either sign (the paper's scenarios put the target at negative depth,
//! docs/notes/conventions.md).

use core::f64::consts::FRAC_PI_2;
use core::fmt;

use pvfc::camera::{CameraError, CameraModel, DEFAULT_CAPACITY, Fov};
use pvfc::controller::{
    ControllerError, PassivityController, Theorem1Violation, theorem1_violations,
};
use pvfc::kernels::{Domain, ParameterError, Parameters};
use pvfc::planner::{Gains, ParameterProblem, PlannerConfig};
use pvfc::se3::{Pose, PoseError};

use crate::model::ModelParams;
use crate::scenario::{NextGoal, TakeOver, Waypoint, not_whole_periods};
use crate::text::{self, num};

/// The parts of a configuration the components depend on. Sizes are dynamic here because the
/// numbers come from a file: a wrong count is a validation error, not a type error.
#[derive(Clone, Debug, PartialEq)]
pub struct ProblemConfig {
    /// Object points `p_oi` (m); from [`MIN_POINTS`](pvfc::camera::MIN_POINTS) to
    /// [`DEFAULT_CAPACITY`] of them.
    pub points: Vec<[f64; 3]>,
    /// `[lx, ly]` in pixels.
    pub intrinsics: [f64; 2],
    /// Field of view.
    pub fov: Fov,
    /// The cost weights: the parameters of the model the receding-horizon law runs, every
    /// one checked against its derivation's domain (and Theorem 1 for the paper's model).
    pub parameters: ModelParams,
    /// Passivity gain diagonal, when not the default `(rho/2) diag(r)^-1`.
    pub passivity_gain: Option<[f64; 12]>,
    /// Planner settings, when the planner is used (otherwise the constant-target scheme).
    pub planner: Option<PlannerConfig>,
    /// True initial relative pose `g_co(0)`.
    pub g_co0: Pose,
    /// Initial estimate `gbar(0)`.
    pub g_bar0: Pose,
    /// Final desired pose `g_cd_f`.
    pub g_cd_f: Pose,
    /// The goals that replace `g_cd_f` during the run (`target.waypoints`), each with when
    /// it takes over: every pose checked as `g_cd_f` is, every time against the run's
    /// periods.
    pub waypoints: Vec<NextGoal>,
    /// Control period (s).
    pub dt: f64,
    /// Simulated time (s), which every waypoint's time must be below.
    pub duration: f64,
}

/// A configuration error.
#[derive(Clone, Debug, PartialEq)]
pub enum ValidationError {
    /// NaN or infinity.
    NonFinite {
        /// Field.
        field: String,
        /// Value.
        value: f64,
    },
    /// Must be > 0.
    NotPositive {
        /// Field.
        field: String,
        /// Value.
        value: f64,
    },
    /// Must be >= 0.
    Negative {
        /// Field.
        field: String,
        /// Value.
        value: f64,
    },
    /// A time that does not fit the run's periods (a waypoint's `at` at or after the end,
    /// between two periods, or not after the one before it).
    Time {
        /// Field.
        field: String,
        /// Value (s).
        value: f64,
        /// What it must satisfy, with the values it is compared with.
        requirement: String,
    },
    /// A value above the largest it may have (a waypoint's `reached_within.rotation_deg`
    /// beyond a half turn).
    TooLarge {
        /// Field.
        field: String,
        /// Value.
        value: f64,
        /// What it must satisfy, and why.
        requirement: &'static str,
    },
    /// A waypoint that gives both `at` and `reached_within`, or neither: it must say in one
    /// way when its goal takes over.
    WaypointWhen {
        /// Its index in `target.waypoints`.
        index: usize,
        /// Both given (else neither).
        both: bool,
    },
    /// A planner setting out of range, in the library's words (`must be finite and > 0`,
    /// `must be at least 1`).
    Parameter {
        /// Field.
        field: String,
        /// Value (a count as a number).
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A problem the library names that has no wording of its own here, in the library's
    /// words (none of its checks gives one today; a new one would show up so).
    Other {
        /// The key it concerns.
        key: String,
        /// The library's message.
        message: String,
    },
    /// A number of points outside what the controller supports.
    PointCount {
        /// Field.
        field: &'static str,
        /// Given count.
        got: usize,
        /// Fewest supported ([`MIN_POINTS`](pvfc::camera::MIN_POINTS)).
        min: usize,
        /// Most supported (the controller's capacity, [`DEFAULT_CAPACITY`]).
        max: usize,
    },
    /// Per-feature gains that are not two per point.
    GainCount {
        /// Field.
        field: &'static str,
        /// Required count, twice the number of points.
        expected: usize,
        /// Given count.
        got: usize,
    },
    /// `min >= max` on an FOV axis.
    EmptyFov {
        /// `"fov.x"` or `"fov.y"`.
        field: &'static str,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A pose whose rotation part is not a rotation.
    NotARotation {
        /// Field.
        field: String,
        /// `max |R^T R - I| + |det R - 1|`.
        defect: f64,
    },
    /// Theorem 1's condition `rho^2 >= 4 q r` fails for these pairs.
    Theorem1 {
        /// Every failing pair.
        violations: Vec<Theorem1Violation>,
    },
    /// Fewer than three non-collinear points: the pose is not observable from the image.
    CollinearPoints {
        /// Largest triangle area over the squared largest point distance (0 for collinear).
        spread: f64,
    },
    /// A point on the image plane, or on the other side of it than `camera.points[0]` at
    /// the start.
    Depth {
        /// Pose key.
        pose: String,
        /// Point index.
        point: usize,
        /// Depth `z` (m).
        depth: f64,
        /// Depth of `camera.points[0]` at `initial.g_co`, whose sign every point must share.
        reference: f64,
    },
    /// A point's feature outside the field of view.
    OutsideFov {
        /// Pose field.
        pose: String,
        /// Point index.
        point: usize,
        /// Feature `fx`.
        fx: f64,
        /// Feature `fy`.
        fy: f64,
    },
}

impl fmt::Display for ValidationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use ValidationError as E;
        match self {
            E::NonFinite { field, .. }
            | E::NotPositive { field, .. }
            | E::Negative { field, .. }
            | E::Time { field, .. }
            | E::TooLarge { field, .. }
            | E::Parameter { field, .. } => {
                let (value, reason) = self.value_and_reason().unwrap_or_default();
                write!(f, "{field} = {value}: {reason}")
            }
            E::WaypointWhen { index, both: true } => write!(
                f,
                "target.waypoints[{index}]: gives both at and reached_within; a waypoint is \
                 taken at its time or once the goal before it is reached, so give one of them"
            ),
            E::WaypointWhen { index, both: false } => write!(
                f,
                "target.waypoints[{index}]: gives neither at nor reached_within; give the time \
                 the goal moves (at = S) or how near the goal before it the loop's estimate \
                 must come (reached_within = {{ position = M, rotation_deg = DEG }})"
            ),
            E::Other { message, .. } => f.write_str(message),
            E::PointCount {
                field,
                got,
                min,
                max,
            } => write!(
                f,
                "{field} has {}; {min} to {max} are supported ({min}: the fewest \
                 that fix a pose; {max}: the controller's capacity)",
                text::count(*got, "entry", "entries")
            ),
            E::GainCount {
                field,
                expected,
                got,
            } => write!(
                f,
                "{field} has {}, {expected} required (two per point of \
                 camera.points; or one number for every coordinate)",
                text::count(*got, "entry", "entries")
            ),
            E::EmptyFov { field, min, max } => {
                write!(
                    f,
                    "{field}: minimum {} is not below maximum {}",
                    num(*min),
                    num(*max)
                )
            }
            E::NotARotation { field, defect } => write!(
                f,
                "{field}: rotation part is not a rotation matrix (defect {defect:e})"
            ),
            E::Theorem1 { violations } => {
                write!(f, "Theorem 1 condition rho^2 >= 4 q r fails for")?;
                for (i, v) in violations.iter().enumerate() {
                    // Products of the file's values: shown without their rounding digits.
                    let (product, rho_squared) = text::compared(v.product, v.rho_squared);
                    write!(
                        f,
                        "{}({} = {}, r_{} = {}): 4 q r = {product} > rho^2 = {rho_squared}",
                        if i == 0 { " " } else { "; " },
                        v.q_name,
                        num(v.q),
                        v.r_index,
                        num(v.r),
                    )?;
                }
                Ok(())
            }
            E::CollinearPoints { spread } => write!(
                f,
                "camera.points: fewer than three non-collinear points (spread {spread:e})"
            ),
            E::Depth {
                pose,
                point,
                depth: 0.0,
                ..
            } => write!(
                f,
                "{pose}: camera.points[{point}] has depth 0 m: on the image plane"
            ),
            E::Depth {
                pose,
                point,
                depth,
                reference,
            } => write!(
                f,
                "{pose}: camera.points[{point}] has depth {} m there, on the other side of the \
                 image plane than camera.points[0] at the start (depth {} m at initial.g_co): \
                 every point must stay on one side at every pose",
                num(*depth),
                num(*reference)
            ),
            E::OutsideFov {
                pose,
                point,
                fx,
                fy,
            } => write!(
                f,
                "{pose}: camera.points[{point}] projects to ({}, {}) px, outside the field of view",
                pixels(*fx),
                pixels(*fy)
            ),
        }
    }
}

impl std::error::Error for ValidationError {}

impl ValidationError {
    /// The value and the reason of an error about one number (`-1`, `must be positive`),
    /// as its message gives them after the key: the parts a binding reports apart.
    /// `None` for the errors about points, poses or several values.
    pub fn value_and_reason(&self) -> Option<(String, String)> {
        use ValidationError as E;
        let (value, reason) = match self {
            E::NonFinite { value, .. } => (value, "not a finite number"),
            E::NotPositive { value, .. } => (value, "must be positive"),
            E::Negative { value, .. } => (value, "must not be negative"),
            E::Parameter {
                value, requirement, ..
            }
            | E::TooLarge {
                value, requirement, ..
            } => (value, *requirement),
            E::Time {
                value, requirement, ..
            } => (value, requirement.as_str()),
            _ => return None,
        };
        Some((num(*value), reason.to_string()))
    }

    /// The scenario-file key whose value the error is about, for its line and column:
    /// the field itself, or for the geometry checks the point or table concerned.
    pub fn key(&self) -> String {
        use ValidationError as E;
        match self {
            // Positive checks name the intrinsics as `camera.intrinsics[0] (lx)`.
            E::NonFinite { field, .. }
            | E::NotPositive { field, .. }
            | E::Negative { field, .. } => field.split(' ').next().unwrap_or(field).to_string(),
            E::Parameter { field, .. } | E::Time { field, .. } | E::TooLarge { field, .. } => {
                field.clone()
            }
            E::WaypointWhen { index, .. } => format!("target.waypoints[{index}]"),
            E::Other { key, .. } => key.clone(),
            E::PointCount { field, .. } | E::GainCount { field, .. } => (*field).to_string(),
            E::EmptyFov { field, .. } => format!("{field}_min"),
            E::NotARotation { field, .. } => field.clone(),
            E::Theorem1 { .. } => "weights.rho".to_string(),
            E::CollinearPoints { .. } => "camera.points".to_string(),
            E::Depth { point, .. } | E::OutsideFov { point, .. } => {
                format!("camera.points[{point}]")
            }
        }
    }
}

/// A pixel coordinate: two decimals in the range of any real image, the compact form
/// beyond it (a huge intrinsic projects to numbers of hundreds of digits).
fn pixels(v: f64) -> String {
    if v.abs() < 1e6 {
        format!("{v:.2}")
    } else {
        num(v)
    }
}

/// Every error found in one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidationErrors(pub Vec<ValidationError>);

impl fmt::Display for ValidationErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} configuration error(s):", self.0.len())?;
        for e in &self.0 {
            write!(f, "\n  - {e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ValidationErrors {}

/// A condition outside a theorem's assumptions that does not stop the run.
#[derive(Clone, Debug, PartialEq)]
pub enum ValidationWarning {
    /// An initial error rotation beyond pi/2, outside Theorem 1's assumption.
    LargeInitialRotation {
        /// `"theta_ec(0)"` or `"theta_ee(0)"`.
        field: &'static str,
        /// The angle in radians.
        theta: f64,
    },
    /// The receding-horizon law on a model other than the paper's: Theorem 1's condition on
    /// the weights is the paper cost's, so it is not checked for this one (a scenario's
    /// check adds this when its law is the receding-horizon one).
    Theorem1NotChecked {
        /// The model's name.
        model: &'static str,
    },
}

impl fmt::Display for ValidationWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ValidationWarning::LargeInitialRotation { field, theta } => write!(
                f,
                "{field} = {theta} rad exceeds pi/2: Theorem 1 does not guarantee stability"
            ),
            ValidationWarning::Theorem1NotChecked { model } => write!(
                f,
                "controller.model = {model}: Theorem 1's condition on the weights is for the \
                 paper's cost (visual_servo) and is not checked for this model; its \
                 stability is the model's to show"
            ),
        }
    }
}

/// Slack on `|theta| <= pi/2`: the paper's own constant-target start has exactly pi/2.
const ANGLE_SLACK: f64 = 1e-9;

/// Checks a configuration; on success returns the warnings.
///
/// The camera, the weights, the passivity gain and the planner settings are checked by the
/// library's own rules ([`CameraModel::problems`],
/// [`parameter_problems`](pvfc::kernels::parameter_problems),
/// [`PassivityController::gain_problems`], [`PlannerConfig::problems`]), every problem they
/// name mapped to its scenario-file key, so a rule changed there is changed here. What only
/// a scenario has is checked here: the poses, the control period, the gain count against
/// the points, Theorem 1, and the depth and field of view of every point at every pose.
pub fn validate(c: &ProblemConfig) -> Result<Vec<ValidationWarning>, ValidationErrors> {
    let mut errors: Vec<ValidationError> = CameraModel::<DEFAULT_CAPACITY>::problems(
        &c.points,
        c.intrinsics[0],
        c.intrinsics[1],
        c.fov,
    )
    .flat_map(camera_error)
    .collect();
    // Every weight against the domain its derivation declares, so a weight added to the
    // model is checked here with no change to this file.
    errors.extend(c.parameters.problems().into_iter().map(weight_error));
    if let Some(k) = &c.passivity_gain {
        errors.extend(PassivityController::gain_problems(k).map(passivity_error));
    }
    let n = c.points.len();
    if let Some(p) = &c.planner {
        errors.extend(p.problems().map(planner_error));
        if let Gains::PerFeature(k) = &p.gains
            && k.len() != 2 * n
        {
            errors.push(ValidationError::GainCount {
                field: "planner.ks",
                expected: 2 * n,
                got: k.len(),
            });
        }
    }
    let fixed = [
        ("initial.g_co", &c.g_co0),
        ("initial.g_bar", &c.g_bar0),
        ("target.g_cd", &c.g_cd_f),
    ];
    let waypoints = c.waypoints.iter().enumerate();
    let poses: Vec<(String, &Pose)> = fixed
        .into_iter()
        .map(|(name, g)| (name.to_string(), g))
        .chain(waypoints.map(|(i, w)| (format!("target.waypoints[{i}].g_cd"), &w.g_cd)))
        .collect();
    let mut poses_ok = true;
    for (name, g) in &poses {
        let rotation = g.r.iter().enumerate();
        for (i, &value) in rotation.filter(|(_, v)| !v.is_finite()) {
            let field = format!("{name}.r[{}][{}]", i % 3, i / 3);
            errors.push(ValidationError::NonFinite { field, value });
            poses_ok = false;
        }
        for (i, &value) in g.p.iter().enumerate().filter(|(_, v)| !v.is_finite()) {
            let field = format!("{name}.p[{i}]");
            errors.push(ValidationError::NonFinite { field, value });
            poses_ok = false;
        }
    }
    if !(c.dt.is_finite() && c.dt > 0.0) {
        errors.push(not_positive("time.dt".into(), c.dt));
    }
    errors.extend(waypoint_time_errors(&c.waypoints, c.dt, c.duration));
    // Theorem 1 is the paper's, on the paper's cost: another model's is its own to show.
    if let ModelParams::visual_servo(w) = &c.parameters
        && w.to_array().iter().all(|v| v.is_finite())
    {
        let violations: Vec<Theorem1Violation> = theorem1_violations(w).collect();
        if !violations.is_empty() {
            errors.push(ValidationError::Theorem1 { violations });
        }
    }
    if poses_ok {
        // The library's test of a pose; its entries are finite here, so only the rotation
        // can fail it.
        for (name, g) in &poses {
            if let Err(PoseError::NotARotation { defect }) = g.check() {
                errors.push(ValidationError::NotARotation {
                    field: name.clone(),
                    defect,
                });
                poses_ok = false;
            }
        }
    }

    // Geometry checks need a usable camera model: one the camera checks above passed.
    if poses_ok
        && let Ok(camera) = CameraModel::new(&c.points, c.intrinsics[0], c.intrinsics[1], c.fov)
    {
        // Every pose is checked, the estimate too: the observer projects every point from
        // the first period on, and the plan starts there.
        let reference = camera.depth(&c.g_co0, 0);
        for (pose, g) in &poses {
            let mut depth_ok = true;
            for (point, depth) in camera.depths(g).enumerate() {
                if depth == 0.0 || depth.signum() != reference.signum() || reference == 0.0 {
                    errors.push(ValidationError::Depth {
                        pose: pose.clone(),
                        point,
                        depth,
                        reference,
                    });
                    depth_ok = false;
                }
            }
            if !depth_ok {
                continue;
            }
            let f = camera.project(g);
            for point in 0..n {
                let (fx, fy) = (f[2 * point], f[2 * point + 1]);
                let margin = c.fov.point_margin(fx, fy);
                if margin.is_nan() || margin <= 0.0 {
                    errors.push(ValidationError::OutsideFov {
                        pose: pose.clone(),
                        point,
                        fx,
                        fy,
                    });
                }
            }
        }
    }

    if !errors.is_empty() {
        return Err(ValidationErrors(errors));
    }
    let mut warnings = Vec::new();
    let g_cd0 = if c.planner.is_some() {
        &c.g_bar0
    } else {
        &c.g_cd_f
    };
    let theta_ec = g_cd0.inverse_compose(&c.g_co0).rotation_angle();
    let theta_ee = c.g_bar0.inverse_compose(&c.g_co0).rotation_angle();
    for (field, theta) in [("theta_ec(0)", theta_ec), ("theta_ee(0)", theta_ee)] {
        if theta > FRAC_PI_2 + ANGLE_SLACK {
            warnings.push(ValidationWarning::LargeInitialRotation { field, theta });
        }
    }
    Ok(warnings)
}

/// The problems of the waypoints' times, under `target.waypoints[i].at`: each must be
/// finite and positive (a goal at the start is `target.g_cd`), below `duration` (a move
/// at the end would never act), on a control period of `dt` (the loop moves the goal
/// between two periods), and after the timed one before it (the list is the tour's order).
/// A waypoint taken when reached has no time to check.
fn waypoint_time_errors(waypoints: &[NextGoal], dt: f64, duration: f64) -> Vec<ValidationError> {
    let mut errors = Vec::new();
    // The last finite time and its index: a non-finite one is refused by itself.
    let mut before: Option<(usize, f64)> = None;
    let times = waypoints
        .iter()
        .enumerate()
        .filter_map(|(i, w)| match w.take_over {
            TakeOver::At(at) => Some((i, at)),
            TakeOver::Reached(_) => None,
        });
    for (i, at) in times {
        let field = format!("target.waypoints[{i}].at");
        let time = |requirement: String| ValidationError::Time {
            field: field.clone(),
            value: at,
            requirement,
        };
        if !(at.is_finite() && at > 0.0) {
            errors.push(not_positive(field.clone(), at));
        } else if at >= duration {
            errors.push(time(format!(
                "must be below time.duration = {} s: the goal would move after the run",
                num(duration)
            )));
        } else if let Some(reason) = (dt.is_finite() && dt > 0.0)
            .then(|| not_whole_periods(at, dt, "the goal moves at the start of a period"))
            .flatten()
        {
            errors.push(time(reason));
        }
        if let Some((j, b)) = before.filter(|&(_, b)| at <= b) {
            errors.push(time(format!(
                "must be after target.waypoints[{j}].at = {} s: the waypoints are listed in \
                 the order the run reaches them",
                num(b)
            )));
        }
        if at.is_finite() {
            before = Some((i, at));
        }
    }
    errors
}

/// The problems only a scenario file's waypoints can have, in the file's own terms (a
/// [`NextGoal`] cannot state them): an entry that gives both `at` and `reached_within` or
/// neither; a `reached_within` figure that is not finite and positive, or a rotation beyond
/// 180 degrees (no two poses are farther apart); and an `at` after a `reached_within`
/// entry, whose time could come before that entry is taken (the tour takes its entries in
/// order).
pub(crate) fn waypoint_entry_errors(waypoints: &[Waypoint]) -> Vec<ValidationError> {
    let mut errors = Vec::new();
    // The first entry taken when reached (given without a time).
    let mut first_reached: Option<usize> = None;
    for (i, w) in waypoints.iter().enumerate() {
        match (w.at, w.reached_within) {
            (Some(_), Some(_)) | (None, None) => errors.push(ValidationError::WaypointWhen {
                index: i,
                both: w.at.is_some(),
            }),
            (Some(at), None) => {
                if let Some(j) = first_reached {
                    errors.push(ValidationError::Time {
                        field: format!("target.waypoints[{i}].at"),
                        value: at,
                        requirement: format!(
                            "comes after target.waypoints[{j}].reached_within, and this time \
                             could come before that waypoint is taken: list the timed \
                             waypoints before every reached_within one"
                        ),
                    });
                }
            }
            (None, Some(_)) => {
                first_reached.get_or_insert(i);
            }
        }
        if let Some(r) = w.reached_within {
            let field = |name: &str| format!("target.waypoints[{i}].reached_within.{name}");
            if !(r.position.is_finite() && r.position > 0.0) {
                errors.push(not_positive(field("position"), r.position));
            }
            if !(r.rotation_deg.is_finite() && r.rotation_deg > 0.0) {
                errors.push(not_positive(field("rotation_deg"), r.rotation_deg));
            } else if r.rotation_deg > 180.0 {
                errors.push(ValidationError::TooLarge {
                    field: field("rotation_deg"),
                    value: r.rotation_deg,
                    requirement: "must be at most 180: no rotation is farther than a half turn",
                });
            }
        }
    }
    errors
}

/// A value that must be finite and `> 0` and is not, in the problem checks' words: not a
/// finite number, or not positive.
fn not_positive(field: String, value: f64) -> ValidationError {
    if value.is_finite() {
        ValidationError::NotPositive { field, value }
    } else {
        ValidationError::NonFinite { field, value }
    }
}

/// A camera problem under its keys: `camera.points` for the count and the spread,
/// `camera.points[i][k]` for a coordinate, `camera.intrinsics[i]` for `lx`, `ly`, and
/// `camera.fov.x_min` ... for the field of view (a non-finite bound by itself, finite bounds
/// out of order as the axis).
fn camera_error(e: CameraError) -> Vec<ValidationError> {
    let error = match e {
        CameraError::PointCount { got, min, capacity } => ValidationError::PointCount {
            field: "camera.points",
            got,
            min,
            max: capacity,
        },
        CameraError::NonFinitePoint {
            point,
            coordinate,
            value,
        } => ValidationError::NonFinite {
            field: format!("camera.points[{point}][{coordinate}]"),
            value,
        },
        CameraError::Intrinsic { name, value } => {
            // The file's `camera.intrinsics = [lx, ly]`.
            let i = usize::from(name == "ly");
            if value.is_finite() {
                ValidationError::NotPositive {
                    field: format!("camera.intrinsics[{i}] ({name})"),
                    value,
                }
            } else {
                ValidationError::NonFinite {
                    field: format!("camera.intrinsics[{i}]"),
                    value,
                }
            }
        }
        CameraError::Fov { axis, min, max } if min.is_finite() && max.is_finite() => {
            ValidationError::EmptyFov {
                field: if axis == "x" {
                    "camera.fov.x"
                } else {
                    "camera.fov.y"
                },
                min,
                max,
            }
        }
        CameraError::Fov { axis, min, max } => {
            return [("min", min), ("max", max)]
                .into_iter()
                .filter(|(_, v)| !v.is_finite())
                .map(|(end, value)| ValidationError::NonFinite {
                    field: format!("camera.fov.{axis}_{end}"),
                    value,
                })
                .collect();
        }
        CameraError::CollinearPoints { spread } => ValidationError::CollinearPoints { spread },
        other => ValidationError::Other {
            key: "camera".into(),
            message: other.to_string(),
        },
    };
    vec![error]
}

/// A weight outside its domain under `weights.NAME`: negative for a nonnegative one,
/// otherwise not finite or (a positive one) not positive. A real weight is outside its
/// domain only when it is not finite.
fn weight_error(e: ParameterError) -> ValidationError {
    let field = format!("weights.{}", e.name);
    match e.domain {
        Domain::NonNegative if e.value.is_finite() => ValidationError::Negative {
            field,
            value: e.value,
        },
        _ => not_positive(field, e.value),
    }
}

/// A passivity gain entry under `controller.passivity_gain[i]`.
fn passivity_error(e: ControllerError) -> ValidationError {
    match e {
        ControllerError::Parameter {
            index: Some(i),
            value,
            ..
        } => not_positive(format!("controller.passivity_gain[{i}]"), value),
        other => ValidationError::Other {
            key: "controller.passivity_gain".into(),
            message: other.to_string(),
        },
    }
}

/// A planner setting under `planner.FIELD`, a per-feature gain under `planner.ks[i]`. The
/// gains `k_cd`, `kappa` and `ks`, checked with the weights since the first scenario files,
/// keep those checks' words (`must be positive`); the numerical settings keep the library's
/// requirement, as the scenario reader has always shown it (`must be finite and > 0`).
fn planner_error(p: ParameterProblem) -> ValidationError {
    let field = match p.index {
        Some(i) => format!("planner.{}[{i}]", p.field),
        None => format!("planner.{}", p.field),
    };
    match p.field {
        "k_cd" | "kappa" | "ks" => not_positive(field, p.value),
        _ => ValidationError::Parameter {
            field,
            value: p.value,
            requirement: p.requirement,
        },
    }
}
