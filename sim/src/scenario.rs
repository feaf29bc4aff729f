//! Scenario files: the TOML schema, its parsing, and its conversion into a checked
//! [`Scenario`].
//!
//! Every number a run depends on, solver settings included, lives in the file, so that a
//! result can always be traced back to one file and its command-line overrides. The schema
//! is strict (`deny_unknown_fields`, no defaults except for the few genuinely optional
//! limits): a misspelt key is an error rather than a silently ignored setting. Errors are
//! one line and name the key, the value and the reason; after the schema checks the
//! configuration goes through [`crate::validation::validate`].

use core::fmt;
use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;

use crate::sensor::CameraConfig;
use crate::validation::{self, PlannerGains, ProblemConfig, ValidationWarning};
use pvfc::camera::{CameraModel, Fov, N_FEATURES};
use pvfc::cgmres::{JacobianPoint, Products, Settings, Shooting, StartMethod};
use pvfc::controller::Weights;
use pvfc::planner::PlannerConfig;
use pvfc::se3::Pose;

/// Most control periods a run may have: every period is recorded (~1 kB a sample), so this
/// bounds a run's memory to about 1 GB whatever the file says.
const MAX_STEPS: f64 = 1e6;

/// Largest horizon step count or Krylov dimension accepted: far beyond any useful value
/// (the paper's problems need tens), small enough that a typo cannot request gigabytes.
const MAX_WORKSPACE: usize = 10_000;

/// The control law of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, serde::Serialize)]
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

/// Which camera velocity the observer is propagated with when the plant cannot execute the
/// commanded one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObserverVelocity {
    /// The velocity after the plant's projection and limits: the controller knows what it
    /// sent to the robot.
    Applied,
    /// The velocity the law asked for: the loss is unmodelled.
    Commanded,
}

/// Shooting scheme as spelled in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum ShootingName {
    Single,
    Multiple,
}

/// The initial solve's method, as spelled in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum StartName {
    Minimize,
    Newton,
}

/// Where single shooting takes its Jacobian products, as spelled in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum JacobianName {
    Current,
    Shifted,
}

/// How the update forms its Jacobian products, as spelled in files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum ProductsName {
    ForwardDifference,
    Exact,
}

/// A pose as written in a file: translation and rotation vector `xi theta`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Translation (m).
    pub p: [f64; 3],
    /// Rotation vector `xi theta` (rad).
    pub xi_theta: [f64; 3],
}

impl PoseSpec {
    fn pose(&self) -> Pose {
        Pose::from_rotation_vector(Vector3::from(self.p), Vector3::from(self.xi_theta))
    }
}

/// `[camera]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSection {
    /// `[lx, ly]` in pixels.
    pub intrinsics: [f64; 2],
    /// `[f_xm, f_xM]` in pixels.
    pub fov_x: [f64; 2],
    /// `[f_ym, f_yM]` in pixels.
    pub fov_y: [f64; 2],
    /// Object points `p_oi` (m).
    pub points: Vec<[f64; 3]>,
    /// Standard deviation of the pixel noise.
    pub noise_std: f64,
    /// Seed of the pixel noise.
    pub seed: u64,
    /// Frames per second; omitted: a frame at every control period.
    pub frame_rate: Option<f64>,
    /// Delay from exposure to use (s).
    pub latency: f64,
}

/// `[initial]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// True relative pose `g_co(0)`.
    pub g_co: PoseSpec,
    /// Observer's initial estimate `gbar(0)`.
    pub g_bar: PoseSpec,
}

/// `[target]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSection {
    /// Final desired relative pose `g_cd_f`.
    pub g_cd: PoseSpec,
}

/// `[time]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// Control period (s).
    pub dt: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// Interval `I` of the cost (29) (s).
    pub cost_interval: f64,
}

/// `[controller]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    /// Law used by `pvfc simulate` unless overridden.
    pub law: LawKind,
    /// Passivity gain diagonal; omitted: `(rho/2) diag(r)^-1`.
    pub passivity_gain: Option<[f64; 12]>,
}

/// `[rhc]`: C/GMRES settings (docs/notes/cgmres.md).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RhcSection {
    /// Final horizon `T_f` (s).
    pub horizon: f64,
    /// Steps `N` over the horizon.
    pub n: usize,
    /// Horizon growth rate `alpha` (1/s).
    pub alpha: f64,
    /// Residual decay rate `zeta` (1/s).
    pub zeta: f64,
    /// Forward-difference step `h`.
    pub h: f64,
    /// Krylov dimension of the continuation.
    pub kmax: usize,
    /// Tolerance of the initial Newton solve.
    pub init_tol: f64,
    /// Newton iteration limit.
    pub init_max_iter: usize,
    /// Krylov dimension inside Newton.
    pub init_kmax: usize,
    /// `|F|` beyond which the run fails as diverged.
    pub divergence_bound: f64,
    /// `"single"` or `"multiple"`.
    shooting: ShootingName,
    /// `"current"` or `"shifted"`: where single shooting takes its Jacobian products.
    jacobian_at: JacobianName,
    /// `"forward-difference"` or `"exact"`: the update's Jacobian products.
    products: ProductsName,
    /// Backtracking line search in the Newton solves (`false`: full steps).
    pub newton_line_search: bool,
    /// `"minimize"` (the horizon cost, the default) or `"newton"` (`|F| = 0` only).
    start: StartName,
    /// Whether a start at a saddle of the horizon cost is run anyway.
    pub accept_saddle: bool,
}

/// `[planner]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSection {
    /// Whether `pvfc simulate` plans (the proposed scheme) or holds `g_cd_f` (ref. \[13\]).
    pub enabled: bool,
    /// `k_cd`.
    pub k_cd: f64,
    /// `kappa`.
    pub kappa: f64,
    /// Diagonal of `K_s`.
    pub ks: Vec<f64>,
    /// Relative tolerance of the integrator.
    pub rtol: f64,
    /// Absolute tolerance of the integrator.
    pub atol: f64,
    /// Step budget per control period.
    pub max_steps_per_advance: usize,
    /// `phi` counted as converged.
    pub converged_phi: f64,
    /// Decay rate below which the plan counts as stalled (1/s).
    pub stall_rate: f64,
}

/// `[plant]`: what of `V_wc` the robot executes.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantSection {
    /// Which of `[v_x, v_y, v_z, w_x, w_y, w_z]` reach the camera; the others are lost.
    pub actuated: [bool; 6],
    /// Largest linear speed (m/s); omitted: unlimited.
    pub max_linear_speed: Option<f64>,
    /// Largest angular speed per axis (rad/s); omitted: unlimited.
    pub max_angular_speed: Option<f64>,
    /// Velocity the observer is propagated with.
    pub observer_velocity: ObserverVelocity,
}

/// `[reproduce]`: the paper's table this scenario reproduces.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReproduceSection {
    /// Table name, e.g. `"Table 1"`.
    pub table: String,
    /// The paper's passivity-based cost.
    pub paper_passivity_cost: f64,
    /// Horizons of the table (s).
    pub horizons: Vec<f64>,
    /// The paper's receding-horizon costs, one per horizon.
    pub paper_rhc_costs: Vec<f64>,
}

/// A scenario file as parsed, before any check beyond the types.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name, used in outputs.
    pub name: String,
    /// One-line description.
    pub description: String,
    /// Camera and target geometry, sensor.
    pub camera: CameraSection,
    /// Initial poses.
    pub initial: InitialSection,
    /// Final desired pose.
    pub target: TargetSection,
    /// Period and durations.
    pub time: TimeSection,
    /// Cost weights: the paper model's generated parameter struct, field by field, so a
    /// parameter added in the derivation is a key here (required unless it has a default).
    pub weights: Weights,
    /// Law selection.
    pub controller: ControllerSection,
    /// C/GMRES settings.
    pub rhc: RhcSection,
    /// Planner gains and numerics.
    pub planner: PlannerSection,
    /// Plant (robot) model.
    pub plant: PlantSection,
    /// Reference numbers for `pvfc reproduce`; optional.
    pub reproduce: Option<ReproduceSection>,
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

/// A loading error, one line when displayed.
#[derive(Clone, Debug, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    Io {
        /// Path.
        path: String,
        /// OS message.
        message: String,
    },
    /// TOML syntax or a type error.
    Parse {
        /// Path (or `<string>`).
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Dotted key where the error sits, when it could be located.
        key: Option<String>,
        /// Source text at the error, when located.
        value: Option<String>,
        /// The parser's reason.
        reason: String,
    },
    /// A value outside its range.
    Value {
        /// Path.
        path: String,
        /// Dotted key.
        key: String,
        /// The value.
        value: String,
        /// Why it is rejected.
        reason: String,
    },
    /// The problem checks of [`validation::validate`] failed.
    Validation {
        /// Path.
        path: String,
        /// Each error, one line each.
        errors: Vec<String>,
    },
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io { path, message } => write!(f, "{path}: cannot read: {message}"),
            ScenarioError::Parse {
                path,
                line,
                column,
                key,
                value,
                reason,
            } => {
                write!(f, "{path}:{line}:{column}: ")?;
                if let Some(k) = key {
                    write!(f, "key `{k}`")?;
                    if let Some(v) = value {
                        write!(f, " = {v}")?;
                    }
                    write!(f, ": ")?;
                }
                write!(f, "{reason}")
            }
            ScenarioError::Value {
                path,
                key,
                value,
                reason,
            } => write!(f, "{path}: key `{key}` = {value}: {reason}"),
            ScenarioError::Validation { path, errors } => {
                write!(f, "{path}: {}", errors.join("; "))
            }
        }
    }
}

impl std::error::Error for ScenarioError {}

/// Robot model: which components of the camera velocity are executed, and the limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantConfig {
    /// Executed components of `[v; w]`.
    pub actuated: [bool; 6],
    /// Linear speed limit (m/s), `INFINITY` for none.
    pub max_linear_speed: f64,
    /// Angular speed limit per axis (rad/s), `INFINITY` for none.
    pub max_angular_speed: f64,
    /// Velocity fed to the observer.
    pub observer_velocity: ObserverVelocity,
}

/// The paper's table for this scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperTable {
    /// Table name.
    pub table: String,
    /// Passivity-based cost.
    pub passivity_cost: f64,
    /// `(horizon, cost)` pairs.
    pub rhc: Vec<(f64, f64)>,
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
    /// `g_cd_f`.
    pub g_cd_f: Pose,
    /// Control period.
    pub dt: f64,
    /// Simulated time.
    pub duration: f64,
    /// Cost interval `I`.
    pub cost_interval: f64,
    /// Weights.
    pub weights: Weights,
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
    /// Warnings of the validation (outside a theorem's assumptions, but runnable).
    pub warnings: Vec<String>,
}

impl Scenario {
    /// Reads, parses and checks a scenario file.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self, ScenarioError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: name.clone(),
            message: e.to_string(),
        })?;
        Self::from_toml(&text, &name, overrides)
    }

    /// Parses and checks scenario text; `path` only labels the errors.
    pub fn from_toml(text: &str, path: &str, overrides: &Overrides) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| parse_error(&e, text, path))?;
        Self::from_file(file, path, overrides)
    }

    /// Checks a parsed file with the overrides applied.
    pub fn from_file(
        mut file: ScenarioFile,
        path: &str,
        overrides: &Overrides,
    ) -> Result<Self, ScenarioError> {
        if let Some(l) = overrides.law {
            file.controller.law = l;
        }
        if let Some(p) = overrides.planner {
            file.planner.enabled = p;
        }
        if let Some(h) = overrides.horizon {
            file.rhc.horizon = h;
        }
        if let Some(s) = overrides.seed {
            file.camera.seed = s;
        }
        if let Some(d) = overrides.duration {
            file.time.duration = d;
            file.time.cost_interval = file.time.cost_interval.min(d);
        }
        let value_err = |key: &str, value: f64, reason: &str| ScenarioError::Value {
            path: path.to_string(),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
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
        if t.cost_interval > t.duration * (1.0 + 1e-12) {
            return Err(value_err(
                "time.cost_interval",
                t.cost_interval,
                &format!("exceeds time.duration = {}", t.duration),
            ));
        }
        if t.dt > t.duration {
            return Err(value_err(
                "time.dt",
                t.dt,
                &format!("exceeds time.duration = {}", t.duration),
            ));
        }
        let steps = (t.duration / t.dt).round();
        if steps > MAX_STEPS {
            return Err(value_err(
                "time.duration",
                t.duration,
                &format!(
                    "needs {steps:e} control periods of {} s; at most {MAX_STEPS:e} are recorded",
                    t.dt
                ),
            ));
        }
        let c = &file.camera;
        non_negative("camera.noise_std", c.noise_std)?;
        non_negative("camera.latency", c.latency)?;
        if let Some(r) = c.frame_rate {
            positive("camera.frame_rate", r)?;
        }
        let pl = &file.plant;
        if let Some(v) = pl.max_linear_speed {
            positive("plant.max_linear_speed", v)?;
        }
        if let Some(v) = pl.max_angular_speed {
            positive("plant.max_angular_speed", v)?;
        }
        if pl.actuated.iter().all(|a| !a) {
            return Err(ScenarioError::Value {
                path: path.to_string(),
                key: "plant.actuated".into(),
                value: format!("{:?}", pl.actuated),
                reason: "no velocity component reaches the camera".into(),
            });
        }
        let p = &file.planner;
        positive("planner.rtol", p.rtol)?;
        positive("planner.atol", p.atol)?;
        positive("planner.converged_phi", p.converged_phi)?;
        positive("planner.stall_rate", p.stall_rate)?;
        if p.max_steps_per_advance == 0 {
            return Err(value_err(
                "planner.max_steps_per_advance",
                0.0,
                "must be at least 1",
            ));
        }
        let r = &file.rhc;
        for (key, v) in [
            ("rhc.n", r.n),
            ("rhc.kmax", r.kmax),
            ("rhc.init_kmax", r.init_kmax),
        ] {
            if v > MAX_WORKSPACE {
                return Err(value_err(
                    key,
                    v as f64,
                    &format!("sizes a solver workspace; at most {MAX_WORKSPACE}"),
                ));
            }
        }
        let settings = Settings {
            n: r.n,
            tf: r.horizon,
            alpha: r.alpha,
            dt: t.dt,
            zeta: r.zeta,
            h: r.h,
            kmax: r.kmax,
            init_tol: r.init_tol,
            init_max_iter: r.init_max_iter,
            init_kmax: r.init_kmax,
            divergence_bound: r.divergence_bound,
            shooting: match r.shooting {
                ShootingName::Single => Shooting::Single,
                ShootingName::Multiple => Shooting::Multiple,
            },
            jacobian_at: match r.jacobian_at {
                JacobianName::Current => JacobianPoint::Current,
                JacobianName::Shifted => JacobianPoint::Shifted,
            },
            products: match r.products {
                ProductsName::ForwardDifference => Products::ForwardDifference,
                ProductsName::Exact => Products::Exact,
            },
            newton_line_search: r.newton_line_search,
            start: match r.start {
                StartName::Minimize => StartMethod::Minimize,
                StartName::Newton => StartMethod::Newton,
            },
            accept_saddle: r.accept_saddle,
        };
        if let Err(e) = settings.validate() {
            let key = match e.field {
                "tf" => "rhc.horizon".to_string(),
                "dt" => "time.dt".to_string(),
                f => format!("rhc.{f}"),
            };
            return Err(value_err(&key, e.value, e.requirement));
        }
        if let Some(rep) = &file.reproduce {
            if rep.horizons.len() != rep.paper_rhc_costs.len() {
                return Err(ScenarioError::Value {
                    path: path.to_string(),
                    key: "reproduce.paper_rhc_costs".into(),
                    value: format!("{:?}", rep.paper_rhc_costs),
                    reason: format!(
                        "has {} entries but reproduce.horizons has {}",
                        rep.paper_rhc_costs.len(),
                        rep.horizons.len()
                    ),
                });
            }
            for &h in &rep.horizons {
                positive("reproduce.horizons", h)?;
            }
        }

        let weights = file.weights;
        let fov = Fov {
            x_min: c.fov_x[0],
            x_max: c.fov_x[1],
            y_min: c.fov_y[0],
            y_max: c.fov_y[1],
        };
        let problem = ProblemConfig {
            points: c.points.clone(),
            intrinsics: c.intrinsics,
            fov,
            weights,
            passivity_gain: file.controller.passivity_gain,
            planner: file.planner.enabled.then(|| PlannerGains {
                k_cd: p.k_cd,
                kappa: p.kappa,
                ks: p.ks.clone(),
            }),
            g_co0: file.initial.g_co.pose(),
            g_bar0: file.initial.g_bar.pose(),
            g_cd_f: file.target.g_cd.pose(),
            dt: t.dt,
        };
        // The planner's gains are checked even when it is off, so that switching it on from
        // the command line cannot meet a bad file value for the first time mid-run.
        let mut with_planner = problem.clone();
        with_planner.planner = Some(PlannerGains {
            k_cd: p.k_cd,
            kappa: p.kappa,
            ks: p.ks.clone(),
        });
        let warnings = validation::validate(&problem)
            .and_then(|w| validation::validate(&with_planner).map(|_| w))
            .map_err(|errs| ScenarioError::Validation {
                path: path.to_string(),
                errors: errs
                    .0
                    .iter()
                    .map(|e| rename_fields(&e.to_string()))
                    .collect(),
            })?;
        let camera =
            CameraModel::new(&c.points, c.intrinsics[0], c.intrinsics[1], fov).map_err(|e| {
                ScenarioError::Validation {
                    path: path.to_string(),
                    errors: vec![format!("camera.points: {e}")],
                }
            })?;
        let mut gains = [0.0; N_FEATURES];
        gains.copy_from_slice(&p.ks);
        let planner_config = PlannerConfig {
            k_cd: p.k_cd,
            kappa: p.kappa,
            gains,
            rtol: p.rtol,
            atol: p.atol,
            max_steps_per_advance: p.max_steps_per_advance,
            converged_phi: p.converged_phi,
            stall_rate: p.stall_rate,
        };
        Ok(Scenario {
            name: file.name,
            description: file.description,
            camera,
            sensor: CameraConfig {
                noise_std: c.noise_std,
                seed: c.seed,
                frame_period: c.frame_rate.map(|r| 1.0 / r),
                latency: c.latency,
            },
            g_co0: problem.g_co0,
            g_bar0: problem.g_bar0,
            g_cd_f: problem.g_cd_f,
            dt: t.dt,
            duration: t.duration,
            cost_interval: t.cost_interval,
            weights,
            law: file.controller.law,
            passivity_gain: file.controller.passivity_gain,
            rhc: settings,
            planner: file.planner.enabled.then_some(planner_config),
            planner_config,
            plant: PlantConfig {
                actuated: pl.actuated,
                max_linear_speed: pl.max_linear_speed.unwrap_or(f64::INFINITY),
                max_angular_speed: pl.max_angular_speed.unwrap_or(f64::INFINITY),
                observer_velocity: pl.observer_velocity,
            },
            paper: file.reproduce.map(|r| PaperTable {
                table: r.table,
                passivity_cost: r.paper_passivity_cost,
                rhc: r.horizons.into_iter().zip(r.paper_rhc_costs).collect(),
            }),
            warnings: warnings.iter().map(ValidationWarning::to_string).collect(),
        })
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

/// Maps the validation module's field names onto the file's keys.
fn rename_fields(message: &str) -> String {
    const MAP: [(&str, &str); 10] = [
        ("points", "camera.points"),
        ("intrinsics", "camera.intrinsics"),
        ("fov.x_min", "camera.fov_x[0]"),
        ("fov.x_max", "camera.fov_x[1]"),
        ("fov.y_min", "camera.fov_y[0]"),
        ("fov.y_max", "camera.fov_y[1]"),
        ("passivity_gain", "controller.passivity_gain"),
        ("g_co0", "initial.g_co"),
        ("g_bar0", "initial.g_bar"),
        ("g_cd_f", "target.g_cd"),
    ];
    for (from, to) in MAP {
        if let Some(rest) = message.strip_prefix(from) {
            return format!("{to}{rest}");
        }
    }
    if let Some(rest) = message.strip_prefix("fov.") {
        return format!("camera.fov_{rest}");
    }
    if let Some(rest) = message.strip_prefix("dt ") {
        return format!("time.dt {rest}");
    }
    message.to_string()
}

/// Turns a TOML error into one line naming the key and the offending text.
fn parse_error(e: &toml::de::Error, text: &str, path: &str) -> ScenarioError {
    let reason = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else {
        return ScenarioError::Parse {
            path: path.to_string(),
            line: 1,
            column: 1,
            key: None,
            value: None,
            reason,
        };
    };
    let start = span.start.min(text.len());
    let end = span.end.clamp(start, text.len());
    let before = &text[..start];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    let snippet: String = text[start..end].chars().take(80).collect();
    let snippet = snippet.split_whitespace().collect::<Vec<_>>().join(" ");
    let key = locate_key(text, line_start);
    // For an unknown key the span is the key itself: repeating it as a value says nothing.
    let value = (!snippet.is_empty() && !reason.starts_with("unknown field")).then_some(snippet);
    ScenarioError::Parse {
        path: path.to_string(),
        line,
        column,
        key,
        value,
        reason,
    }
}

/// The dotted key of the assignment on or above the line starting at `line_start`: the last
/// `[table]` header above it plus the key of the last `key =` line within that table.
fn locate_key(text: &str, line_start: usize) -> Option<String> {
    let mut key: Option<String> = None;
    let mut table: Option<String> = None;
    // Walk lines backwards from the error's line.
    let upto = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    for l in text[..upto].lines().rev() {
        let l = l.trim();
        if l.starts_with('#') || l.is_empty() {
            continue;
        }
        if l.starts_with('[') {
            let name = l.trim_start_matches('[').split(']').next().unwrap_or("");
            table = Some(name.trim().to_string());
            break;
        }
        if key.is_none()
            && let Some((k, _)) = l.split_once('=')
        {
            let k = k.trim();
            if !k.is_empty()
                && k.chars()
                    .all(|ch| ch.is_alphanumeric() || "_-.".contains(ch))
            {
                key = Some(k.to_string());
            }
        }
    }
    match (table, key) {
        (Some(t), Some(k)) => Some(format!("{t}.{k}")),
        (None, Some(k)) => Some(k),
        (Some(t), None) => Some(t),
        (None, None) => None,
    }
}
