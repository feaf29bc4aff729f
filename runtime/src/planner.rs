//! Image-space navigation-function path planner (paper Section 3 and Appendix;
//! docs/notes/planner.md).
//!
//! The planner flows the desired pose along `dg_cd/dt = g_cd V_cd^` with
//! `V_cd = -k_cd J_L(g_cd)^+ grad phi(f(g_cd))` (eq. (24)). The flow is integrated on the group
//! by a Runge-Kutta-Munthe-Kaas method built on the Dormand-Prince 5(4) pair with adaptive
//! steps: the stages live in the Lie algebra (`g = g0 exp(Theta^)`, `Theta' =
//! dexp^-1_{-Theta}(V)`), so every accepted pose is exactly a rigid motion and the local error
//! estimate controls the step through the very fast start (`k_cd = 6e6` gives tens of rad/s in
//! the first milliseconds) and the slow approach alike. Steps are not cut at the control
//! periods' ends: a period's end inside a step is served from the pair's continuous extension
//! (module `dormand_prince`).
//!
//! A stage that would put a feature on or beyond the FOV boundary (where the navigation
//! function is undefined) is treated as a rejected step; Theorem 2 guarantees the exact flow
//! never gets there.
//!
//! Stall detection: along the flow `dphi/dt = (J^T grad phi) . V_cd <= 0`. Near the true
//! minimum `phi` decays exponentially, so the relative rate `-phi'/phi` tends to a positive
//! constant; at a spurious critical point (`J_L^T grad phi = 0` with `phi > 0`, e.g. the
//! planar-pose ambiguity of a coplanar target) `phi` stays put and the rate tends to zero.
//! The planner reports [`PlannerStatus::Stalled`] when the rate falls below
//! [`PlannerConfig::stall_rate`] while `phi` is above [`PlannerConfig::converged_phi`].
//!
//! Two potentials ([`PlannerMode`]): the paper's image-space `phi` (the default), and a
//! hybrid one that adds the pose energy of `g_cd_f^-1 g_cd` before the barrier map
//! (`phibar' = s^T K_s s / 2 + beta E`, `phi' = phibar' / (1 + phibar')`), whose pose
//! gradient does not vanish at the planar-pose ambiguity's spurious critical point. Both keep
//! the features in view for the same reason: the flow never increases a potential that tends
//! to 1 on the FOV boundary. The velocity is `V_cd = -k_cd (J_L^T J_L)^-1 grad_V phi` in
//! either mode (for the image mode `grad_V phi = J_L^T grad_f phi`, which is eq. (24)).
//!
//! Optional camera speed limits act by time scaling: the field is multiplied by
//! `sigma = min(1, v_max / |v_c|, w_max / |w_c|) > 0` for the camera velocity
//! `[v_c; w_c] = Ad_{g_cd} V_cd` the plan asks for, so the path is the same and only its speed
//! is limited (the FOV argument needs only `dphi/dt <= 0`, which `sigma > 0` keeps).
//! docs/notes/planner.md has the derivations and the measurements. The potentials are
//! evaluated for any number of points by [`crate::navigation`].

use core::fmt;

use nalgebra::Matrix6;
use pvfc_kernels::math;

use crate::camera::{
    CameraError, CameraModel, DEFAULT_CAPACITY, Features, ImageJacobian, normal_solve,
};
use crate::navigation::{HybridNavigation, NavigationFunction};
use crate::se3::{self, Pose, PoseError, Twist};

mod dormand_prince;

use dormand_prince::{A, DenseStep, E};

/// The diagonal of `K_s` in eq. (33): one gain for every image coordinate, or one per
/// coordinate. In a configuration file a number is [`Gains::Uniform`] and an array of
/// `2n` numbers [`Gains::PerFeature`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gains<const P: usize = DEFAULT_CAPACITY> {
    /// `K_s = k I` for any number of points.
    Uniform(f64),
    /// `[k_x1, k_y1, k_x2, ...]`: two gains per point, as many as the camera has points.
    PerFeature(Features<P>),
}

impl<const P: usize> Gains<P> {
    /// The `2n` gains for `n` points; an error naming the count when per-feature gains are
    /// not two per point, or when `n` is above the capacity `P` (a uniform gain has no
    /// count of its own to check).
    pub fn for_points(&self, points: usize) -> Result<Features<P>, PlannerError> {
        match self {
            Gains::Uniform(_) if points > P => Err(PlannerError::Parameter {
                field: "points",
                value: points as f64,
                requirement: "must be at most the gains' capacity P",
            }),
            Gains::Uniform(k) => Ok(Features::repeat(points, *k)),
            Gains::PerFeature(f) if f.points() == points => Ok(*f),
            Gains::PerFeature(f) => Err(PlannerError::GainCount {
                got: f.len(),
                expected: 2 * points,
            }),
        }
    }

    /// Every gain given (one for [`Gains::Uniform`]).
    pub fn values(&self) -> &[f64] {
        match self {
            Gains::Uniform(k) => core::slice::from_ref(k),
            Gains::PerFeature(f) => f,
        }
    }
}

#[cfg(feature = "serde")]
impl<const P: usize> serde::Serialize for Gains<P> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Gains::Uniform(k) => s.serialize_f64(*k),
            Gains::PerFeature(f) => f.serialize(s),
        }
    }
}

#[cfg(feature = "serde")]
impl<'de, const P: usize> serde::Deserialize<'de> for Gains<P> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor<const P: usize>;
        impl<'de, const P: usize> serde::de::Visitor<'de> for Visitor<P> {
            type Value = Gains<P>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "a number (the same gain for every coordinate) or an array of two gains per \
                     point, at most {} ({P} points, the controller's capacity)",
                    2 * P
                )
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Self::Value, E> {
                Ok(Gains::Uniform(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Self::Value, E> {
                Ok(Gains::Uniform(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Self::Value, E> {
                Ok(Gains::Uniform(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                seq: A,
            ) -> Result<Self::Value, A::Error> {
                crate::camera::FeaturesVisitor::<P>
                    .visit_seq(seq)
                    .map(Gains::PerFeature)
            }
        }
        d.deserialize_any(Visitor::<P>)
    }
}

/// The potential the planned flow descends.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize, serde::Serialize),
    serde(rename_all = "lowercase")
)]
pub enum PlannerMode {
    /// The paper's image-space navigation function `phi` of eq. (34) (Section 3, Appendix).
    /// Converges when Theorem 2's assumption holds; stalls on coplanar targets.
    #[default]
    Image,
    /// `phi' = phibar' / (1 + phibar')`, `phibar' = s^T K_s s / 2 + beta E(g_cd_f^-1 g_cd)`
    /// with `beta` = [`PlannerConfig::pose_weight`]: converges on coplanar targets too.
    Hybrid,
}

impl PlannerMode {
    /// The name used in scenario files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            PlannerMode::Image => "image",
            PlannerMode::Hybrid => "hybrid",
        }
    }
}

/// Gains and numerical settings of the planner.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct PlannerConfig<const P: usize = DEFAULT_CAPACITY> {
    /// `k_cd` of eq. (24).
    pub k_cd: f64,
    /// `kappa` of eq. (31).
    pub kappa: f64,
    /// Diagonal of `K_s` in eq. (33): one gain, or two per point of the camera.
    #[cfg_attr(feature = "serde", serde(rename = "ks"))]
    pub gains: Gains<P>,
    /// Relative tolerance of the local error per step (on the Lie-algebra increment).
    pub rtol: f64,
    /// Absolute tolerance of the local error per step (metres / radians).
    pub atol: f64,
    /// Largest number of accepted plus rejected steps within one [`Planner::advance`].
    pub max_steps_per_advance: usize,
    /// `phi` below which the plan counts as converged (1e-12 keeps the image within ~1e-3 px
    /// of the final one for `K_s = 0.1 I` on a 480 px wide FOV).
    pub converged_phi: f64,
    /// Relative decay rate `-phi'/phi` (1/s) below which a non-converged plan counts as
    /// stalled: at 1e-3 /s halving `phi` would take ~700 s, i.e. the planned motion has stopped.
    pub stall_rate: f64,
    /// Which potential the flow descends; default [`PlannerMode::Image`], the paper's.
    #[cfg_attr(feature = "serde", serde(default))]
    pub mode: PlannerMode,
    /// `beta`, the weight of the pose energy `E = |p|^2/2 + (1 - cos theta)` (`E` in m^2 on
    /// the position part, dimensionless on the rotation part) in [`PlannerMode::Hybrid`];
    /// unused in the image mode. Default 0.01: at the coplanar square's spurious point (31
    /// degrees of tilt) `beta E ~ 1.4e-3` dwarfs the image term (`~2e-6`); every value from
    /// 3e-4 to 0.3 converged on 100 seeded coplanar pairs, and larger values stiffen the flow
    /// (more integrator steps; 0.01 stays within twice the paper's planner's,
    /// docs/notes/planner.md).
    #[cfg_attr(feature = "serde", serde(default = "default_pose_weight"))]
    pub pose_weight: f64,
    /// Largest linear speed (m/s) of the camera velocity the plan asks for,
    /// `|R_cd v + p_cd x R_cd w|` of `Ad_{g_cd} V_cd`; `None` (default): unlimited.
    #[cfg_attr(feature = "serde", serde(default))]
    pub max_linear_speed: Option<f64>,
    /// Largest angular speed (rad/s) of the planned camera velocity, `|w|`; `None`
    /// (default): unlimited.
    #[cfg_attr(feature = "serde", serde(default))]
    pub max_angular_speed: Option<f64>,
}

impl<const P: usize> PlannerConfig<P> {
    /// Checks every value, reporting the first one out of range by its field name (the gain
    /// count against a camera is checked by [`Planner::new`], which knows the camera): the
    /// first of [`PlannerConfig::problems`], whose docs say what each value must satisfy.
    pub fn validate(&self) -> Result<(), PlannerError> {
        self.problems()
            .next()
            .map_or(Ok(()), |p| Err(PlannerError::from(p)))
    }

    /// Every value out of range, in the order of the fields (`k_cd`, `kappa`, each gain of
    /// `ks`, `rtol`, `atol`, `max_steps_per_advance`, `converged_phi`, `stall_rate`,
    /// `pose_weight`, the speed limits): [`PlannerConfig::validate`] refuses the first, a
    /// reader of a configuration file reports them all, so that one pass fixes the file.
    /// Every gain, tolerance and rate must be finite and `> 0`; so must `pose_weight` in
    /// either mode (in the hybrid mode `beta = 0` would be the image mode under another
    /// name, and a configuration is meant to stay valid when its mode is switched); the
    /// speed limits, when given; and an advance needs at least one step.
    pub fn problems(&self) -> impl Iterator<Item = ParameterProblem> + '_ {
        let gain_index = |i| match self.gains {
            Gains::Uniform(_) => None,
            Gains::PerFeature(_) => Some(i),
        };
        let gains = self
            .gains
            .values()
            .iter()
            .enumerate()
            .filter_map(move |(i, &g)| positive("ks", gain_index(i), g));
        let steps = (self.max_steps_per_advance == 0).then_some(ParameterProblem {
            field: "max_steps_per_advance",
            index: None,
            value: 0.0,
            requirement: "must be at least 1",
        });
        [("k_cd", self.k_cd), ("kappa", self.kappa)]
            .into_iter()
            .filter_map(|(field, v)| positive(field, None, v))
            .chain(gains)
            .chain(
                [("rtol", self.rtol), ("atol", self.atol)]
                    .into_iter()
                    .filter_map(|(field, v)| positive(field, None, v)),
            )
            .chain(steps)
            .chain(
                [
                    ("converged_phi", Some(self.converged_phi)),
                    ("stall_rate", Some(self.stall_rate)),
                    ("pose_weight", Some(self.pose_weight)),
                    ("max_linear_speed", self.max_linear_speed),
                    ("max_angular_speed", self.max_angular_speed),
                ]
                .into_iter()
                .filter_map(|(field, v)| positive(field, None, v?)),
            )
    }

    /// The paper's simulation gains (Section 4): `k_cd = 6e6`, `K_s = 0.1 I`, `kappa = 2`,
    /// for any number of points.
    pub fn paper_simulation() -> Self {
        Self {
            k_cd: 6e6,
            kappa: 2.0,
            gains: Gains::Uniform(0.1),
            ..Self::default()
        }
    }
}

/// A value of a [`PlannerConfig`] out of range, as [`PlannerConfig::problems`] names it:
/// the field of [`PlannerError::Parameter`] and, for per-feature gains, which one, so that
/// a configuration file's reader can point at the very element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParameterProblem {
    /// Field name (`ks` for the gains).
    pub field: &'static str,
    /// Which of [`Gains::PerFeature`]'s gains; `None` for a scalar field and for a
    /// [`Gains::Uniform`] gain.
    pub index: Option<usize>,
    /// Its value (a count as a number).
    pub value: f64,
    /// What the field must satisfy.
    pub requirement: &'static str,
}

/// The error [`PlannerConfig::validate`] returns for a problem: the field without the index
/// (a per-feature gain is `ks`, as the error and its message have always named it).
impl From<ParameterProblem> for PlannerError {
    fn from(p: ParameterProblem) -> Self {
        PlannerError::Parameter {
            field: p.field,
            value: p.value,
            requirement: p.requirement,
        }
    }
}

/// `Some` problem unless `value` is finite and `> 0`.
fn positive(field: &'static str, index: Option<usize>, value: f64) -> Option<ParameterProblem> {
    (!(value > 0.0 && value.is_finite())).then_some(ParameterProblem {
        field,
        index,
        value,
        requirement: "must be finite and > 0",
    })
}

/// Default `beta` of the hybrid mode: every value from 3e-4 to 0.3 converged on 100 seeded
/// coplanar pairs; larger values make the flow stiffer (more integrator steps), and 0.01
/// sits 30 times above the smallest that worked at about twice the paper planner's cost.
pub const DEFAULT_POSE_WEIGHT: f64 = 0.01;

#[cfg(feature = "serde")]
fn default_pose_weight() -> f64 {
    DEFAULT_POSE_WEIGHT
}

impl<const P: usize> Default for PlannerConfig<P> {
    fn default() -> Self {
        Self {
            k_cd: 6e6,
            kappa: 2.0,
            gains: Gains::Uniform(0.1),
            rtol: 1e-8,
            atol: 1e-10,
            max_steps_per_advance: 200_000,
            converged_phi: 1e-12,
            stall_rate: 1e-3,
            mode: PlannerMode::Image,
            pose_weight: DEFAULT_POSE_WEIGHT,
            max_linear_speed: None,
            max_angular_speed: None,
        }
    }
}

/// Where the plan stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlannerStatus {
    /// Still descending the navigation function.
    Moving,
    /// `phi` is below [`PlannerConfig::converged_phi`]: `f(g_cd) = f(g_cd_f)` to tolerance.
    Converged,
    /// A spurious critical point: the gradient has vanished while `phi` has not, so the plan
    /// will not reach `g_cd_f` (Theorem 2's assumption fails, e.g. a coplanar target).
    Stalled {
        /// `phi` where the flow stopped.
        phi: f64,
        /// `|J_L^T grad phi|` there.
        gradient_norm: f64,
        /// Time the stall was first detected.
        since: f64,
    },
}

/// Snapshot of the planner, reported after every advance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerReport {
    /// Planner time.
    pub time: f64,
    /// The potential the flow descends: `phi(f(g_cd))` of eq. (34) in the image mode,
    /// `phi'` in the hybrid mode.
    pub phi: f64,
    /// `|grad_V phi|` over body twists (`|J_L^T grad phi|` in the image mode), which vanishes
    /// exactly at critical points.
    pub gradient_norm: f64,
    /// Relative decay rate `-phi'/phi` in 1/s of the flow before time scaling (see the
    /// module docs): the speed limits slow the plan down, they do not make it stall.
    pub decay_rate: f64,
    /// Smallest distance in pixels from a planned feature to the FOV edge (negative outside).
    pub fov_margin: f64,
    /// `max |eta|` of the planned features (1 on the FOV edge).
    pub max_abs_eta: f64,
    /// Smallest FOV margin seen so far at the accepted steps and period ends the plan has
    /// reached.
    pub min_fov_margin: f64,
    /// Largest `max |eta|` seen so far at the accepted steps and period ends the plan has
    /// reached.
    pub max_abs_eta_seen: f64,
    /// Status derived from the above.
    pub status: PlannerStatus,
    /// `V_cd` of eq. (24) at the current pose (after time scaling).
    pub velocity: Twist,
    /// Time scaling `sigma` in `(0, 1]` applied to the field at the current pose (1 without
    /// speed limits, or where the plan is slower than them).
    pub time_scale: f64,
    /// Largest linear speed of the planned camera velocity `Ad_{g_cd} V_cd` so far (m/s), after
    /// time scaling, at the points `max_abs_eta_seen` covers.
    pub max_linear_speed_seen: f64,
    /// Largest angular speed of the planned camera velocity so far (rad/s), after time
    /// scaling, at the points `max_abs_eta_seen` covers.
    pub max_angular_speed_seen: f64,
    /// Constant body velocity that moves `g_cd` exactly from its pose at the start of the
    /// last advance to its pose at the end: `log(g_start^-1 g_end) / dt`. A camera driven by
    /// this velocity under zero-order hold lands exactly on the plan.
    pub mean_velocity: Twist,
    /// Steps taken (accepted and rejected) in the last advance: zero where the period's end
    /// lies inside a step taken before.
    pub steps: usize,
}

/// Errors of the planner.
#[derive(Clone, Debug, PartialEq)]
pub enum PlannerError {
    /// The starting or final pose is not a pose ([`Pose::check`]): an entry not finite, or a
    /// rotation part that is not a rotation.
    InvalidPose {
        /// Which pose (`"start"` or `"final"`).
        which: &'static str,
        /// What is wrong with it.
        error: PoseError,
    },
    /// The starting or final pose puts a feature on or outside the FOV, where the navigation
    /// function is not defined.
    OutsideFov {
        /// Which pose: `"start"` or `"final"` ([`Planner::new`]), `"queried"`
        /// ([`Planner::velocity_at`]), `"new goal"` (the goal
        /// [`VisualFeedbackLoop::set_goal`](crate::controller::VisualFeedbackLoop::set_goal)
        /// was given).
        which: &'static str,
        /// Its FOV margin in pixels.
        margin: f64,
    },
    /// `J_L(g_cd)` is rank deficient.
    Jacobian {
        /// Planner time.
        time: f64,
        /// The underlying error.
        source: CameraError,
    },
    /// The step size collapsed: no step, however small, kept the features inside the FOV
    /// and within tolerance.
    StepSizeUnderflow {
        /// Planner time.
        time: f64,
        /// The last step size tried.
        step: f64,
    },
    /// The step budget of one advance was exhausted.
    TooManySteps {
        /// Planner time reached.
        time: f64,
        /// The budget.
        steps: usize,
    },
    /// A configuration value is out of range.
    Parameter {
        /// Field name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What the field must satisfy.
        requirement: &'static str,
    },
    /// The per-feature gains `K_s` are not two per point of the camera.
    GainCount {
        /// Gains given.
        got: usize,
        /// `2n`.
        expected: usize,
    },
}

impl PlannerError {
    /// The error with its start and final poses named as the caller knows them (the
    /// arguments of a C call, a new goal): [`InvalidPose`](Self::InvalidPose) and
    /// [`OutsideFov`](Self::OutsideFov) of [`Planner::new`] say `"start"` and `"final"`.
    pub fn with_pose_names(self, start: &'static str, last: &'static str) -> Self {
        let name = |which| match which {
            "start" => start,
            "final" => last,
            other => other,
        };
        match self {
            Self::InvalidPose { which, error } => Self::InvalidPose {
                which: name(which),
                error,
            },
            Self::OutsideFov { which, margin } => Self::OutsideFov {
                which: name(which),
                margin,
            },
            e => e,
        }
    }

    /// The planner time the message states (`planner at t = 0.0012 s: ...`), which lies
    /// inside the control period that failed. Exhaustive, as the message's cases.
    pub fn time(&self) -> Option<f64> {
        match self {
            PlannerError::Jacobian { time, .. }
            | PlannerError::StepSizeUnderflow { time, .. }
            | PlannerError::TooManySteps { time, .. } => Some(*time),
            PlannerError::InvalidPose { .. }
            | PlannerError::OutsideFov { .. }
            | PlannerError::Parameter { .. }
            | PlannerError::GainCount { .. } => None,
        }
    }
}

impl fmt::Display for PlannerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlannerError::InvalidPose { which, error } => {
                write!(f, "planner: the {which} pose {error}")
            }
            // A feature that is not a number (a point on the camera's plane) is outside
            // by an infinite margin.
            PlannerError::OutsideFov { which, margin } if margin.is_finite() => write!(
                f,
                "planner: the {which} pose has a feature {:.3} px outside the field of view",
                -margin
            ),
            PlannerError::OutsideFov { which, .. } => write!(
                f,
                "planner: the {which} pose has a feature that is not a finite position in the \
                 image (a point in the camera's plane), outside the field of view"
            ),
            PlannerError::Jacobian { time, source } => {
                write!(f, "planner at t = {time} s: {source}")
            }
            PlannerError::StepSizeUnderflow { time, step } => write!(
                f,
                "planner at t = {time} s: step size fell to {step:e} s without an acceptable step"
            ),
            PlannerError::TooManySteps { time, steps } => write!(
                f,
                "planner at t = {time} s: {steps} step{} within one advance without reaching the period's end",
                if *steps == 1 { "" } else { "s" }
            ),
            PlannerError::Parameter {
                field,
                value,
                requirement,
            } => write!(f, "planner: {field} = {value}: {requirement}"),
            PlannerError::GainCount { got, expected } => write!(
                f,
                "planner: K_s has {got} gains, {expected} expected (two per point)"
            ),
        }
    }
}

impl core::error::Error for PlannerError {}

/// Everything the flow needs at one pose.
#[derive(Clone, Copy, Debug)]
struct Point<const P: usize> {
    /// `V_cd` after time scaling: the field the integrator sees.
    velocity: Twist,
    phi: f64,
    gradient_norm: f64,
    /// `dphi/dt = grad_V phi . V` along the field before time scaling.
    dphi: f64,
    /// `sigma` of the time scaling.
    time_scale: f64,
    /// `(|v_c|, |w_c|)` of the planned camera velocity `Ad_{g_cd} V_cd` (scaled).
    camera_speeds: (f64, f64),
    features: Features<P>,
}

/// Why a stage evaluation failed.
enum EvalFailure {
    /// A feature on or beyond the FOV edge, or a non-finite value: shrink the step.
    Outside,
    /// Rank-deficient Jacobian.
    Singular(CameraError),
}

/// The potential the flow descends, for the configured mode.
#[derive(Clone, Copy, Debug)]
enum Potential<const P: usize> {
    Image(NavigationFunction<P>),
    Hybrid(HybridNavigation<P>),
}

/// The integrator's own state: the end of the last accepted step, at or after the plan's
/// output time (steps are not shortened to land on period ends).
#[derive(Clone, Copy, Debug)]
struct StepEnd<const P: usize> {
    g: Pose,
    time: f64,
    point: Point<P>,
    /// Whether the figures (margin, |eta|, speeds) have seen this point: only once the plan's
    /// time has reached it.
    recorded: bool,
}

/// The last accepted step, from which period ends inside it are interpolated.
#[derive(Clone, Copy, Debug)]
struct LastStep<const P: usize> {
    start: StepEnd<P>,
    h: f64,
    dense: DenseStep,
}

/// One step attempt's result.
struct Attempt<const P: usize> {
    g: Pose,
    point: Point<P>,
    /// Scaled local error norm: accepted at most 1.
    error: f64,
    /// The stage derivatives and the increment, for the continuous extension of an accepted
    /// step.
    stages: [Twist; 7],
    theta: Twist,
}

/// The navigation-function planner for up to `P` points. Allocation free after
/// construction.
#[derive(Clone, Debug)]
pub struct Planner<const P: usize = DEFAULT_CAPACITY> {
    camera: CameraModel<P>,
    config: PlannerConfig<P>,
    potential: Potential<P>,
    /// `g_cd` at `time`, the end of the last [`Planner::advance`].
    g: Pose,
    g_final: Pose,
    time: f64,
    /// The step size the error control proposes next.
    step: f64,
    /// The evaluation at `g`.
    current: Point<P>,
    ahead: StepEnd<P>,
    last: Option<LastStep<P>>,
    min_margin: f64,
    max_eta: f64,
    /// Largest `(|v_c|, |w_c|)` of the planned camera velocity at accepted steps and period
    /// ends.
    max_speeds: (f64, f64),
    stalled_since: Option<f64>,
    mean_velocity: Twist,
    last_steps: usize,
}

/// `(|v_c|, |w_c|)` of the camera velocity `[v_c; w_c] = Ad_{g_cd} V_cd` that tracks the plan
/// (eq. (16) with `u_c = 0`, up to the sign): `V_cd` is a body velocity of `g_cd` expressed at
/// the object, so the camera's linear speed carries the lever arm `p_cd x R_cd w`.
fn camera_speeds(g: &Pose, v: &Twist) -> (f64, f64) {
    let c = g.adjoint_apply(v);
    (c.fixed_rows::<3>(0).norm(), c.fixed_rows::<3>(3).norm())
}

/// `dexp^-1_{-Theta}(V) = V + ad_Theta V / 2 + ad_Theta^2 V / 12 - ad_Theta^4 V / 720`: the
/// Bernoulli series through the fourth power, which is all a fifth-order method needs (the
/// third-power coefficient is zero).
fn dexpinv(theta: &Twist, v: &Twist) -> Twist {
    let a: Matrix6<f64> = se3::ad(theta);
    let a1 = a * v;
    let a2 = a * a1;
    let a4 = a * (a * a2);
    v + a1 * 0.5 + a2 * (1.0 / 12.0) - a4 * (1.0 / 720.0)
}

impl<const P: usize> Planner<P> {
    /// Starts a plan at `g_start` (the estimated pose at the start) towards `g_final`.
    pub fn new(
        camera: CameraModel<P>,
        g_start: Pose,
        g_final: Pose,
        config: PlannerConfig<P>,
    ) -> Result<Self, PlannerError> {
        config.validate()?;
        for (which, g) in [("start", &g_start), ("final", &g_final)] {
            g.check()
                .map_err(|error| PlannerError::InvalidPose { which, error })?;
        }
        let gains = config.gains.for_points(camera.point_count())?;
        let f_final = camera.project(&g_final);
        // `for_points` gave the gains the camera's count, the count of its final image.
        const SIZED: &str = "gains sized by Gains::for_points";
        let image =
            NavigationFunction::new(*camera.fov(), config.kappa, gains, f_final).expect(SIZED);
        let potential = match config.mode {
            PlannerMode::Image => Potential::Image(image),
            PlannerMode::Hybrid => {
                Potential::Hybrid(HybridNavigation::new(image, &g_final, config.pose_weight))
            }
        };
        let final_margin = camera.fov().margin(&f_final);
        if final_margin.is_nan() || final_margin <= 0.0 {
            return Err(PlannerError::OutsideFov {
                which: "final",
                margin: final_margin,
            });
        }
        let f_start = camera.project(&g_start);
        let start_margin = camera.fov().margin(&f_start);
        if start_margin.is_nan() || start_margin <= 0.0 {
            return Err(PlannerError::OutsideFov {
                which: "start",
                margin: start_margin,
            });
        }
        // Replaced by the evaluation at the start below, which needs the planner.
        let unevaluated = Point {
            velocity: Twist::zeros(),
            phi: 0.0,
            gradient_norm: 0.0,
            dphi: 0.0,
            time_scale: 1.0,
            camera_speeds: (0.0, 0.0),
            features: f_start,
        };
        let mut planner = Self {
            camera,
            config,
            potential,
            g: g_start,
            g_final,
            time: 0.0,
            step: 0.0,
            current: unevaluated,
            ahead: StepEnd {
                g: g_start,
                time: 0.0,
                point: unevaluated,
                recorded: true,
            },
            last: None,
            // The figures start from the start's evaluation (`record` below).
            min_margin: f64::INFINITY,
            max_eta: 0.0,
            max_speeds: (0.0, 0.0),
            stalled_since: None,
            mean_velocity: Twist::zeros(),
            last_steps: 0,
        };
        planner.current = match planner.evaluate_at(&g_start) {
            Ok(p) => p,
            Err(EvalFailure::Outside) => {
                return Err(PlannerError::OutsideFov {
                    which: "start",
                    margin: start_margin,
                });
            }
            Err(EvalFailure::Singular(source)) => {
                return Err(PlannerError::Jacobian { time: 0.0, source });
            }
        };
        planner.ahead.point = planner.current;
        let start = planner.current;
        planner.record(&start);
        // First step from the local time scale |phi / phi'|, capped so the error controller
        // starts from a sensible size either way.
        let scale = (planner.current.phi / planner.current.dphi.abs().max(1e-300)).abs();
        planner.step = (0.01 * scale).clamp(1e-9, 1e-3);
        planner.update_status();
        Ok(planner)
    }

    /// The camera model the planner plans for.
    pub fn camera(&self) -> &CameraModel<P> {
        &self.camera
    }

    /// Desired pose `g_cd(t)`.
    pub fn pose(&self) -> &Pose {
        &self.g
    }

    /// Final desired pose `g_cd_f`.
    pub fn final_pose(&self) -> &Pose {
        &self.g_final
    }

    /// Final features `f(g_cd_f)`.
    pub fn final_features(&self) -> &Features<P> {
        match &self.potential {
            Potential::Image(nav) => nav.final_features(),
            Potential::Hybrid(nav) => nav.image().final_features(),
        }
    }

    /// Planned features `f(g_cd(t))`.
    pub fn features(&self) -> &Features<P> {
        &self.current.features
    }

    /// Planner time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Configuration in use.
    pub fn config(&self) -> &PlannerConfig<P> {
        &self.config
    }

    /// `V_cd` of eq. (24) at the current desired pose.
    pub fn velocity(&self) -> Twist {
        self.current.velocity
    }

    /// `V_cd` (after time scaling) and the potential at an arbitrary pose (for analysis and
    /// tests).
    pub fn velocity_at(&self, g: &Pose) -> Result<(Twist, f64), PlannerError> {
        match self.evaluate_at(g) {
            Ok(p) => Ok((p.velocity, p.phi)),
            Err(EvalFailure::Outside) => Err(PlannerError::OutsideFov {
                which: "queried",
                margin: self.camera.fov().margin(&self.camera.project(g)),
            }),
            Err(EvalFailure::Singular(source)) => Err(PlannerError::Jacobian {
                time: self.time,
                source,
            }),
        }
    }

    /// The potential and its gradient over body twists at `g` (image `f`, image Jacobian
    /// `j`), in the configured mode.
    fn potential(&self, g: &Pose, f: &Features<P>, j: &ImageJacobian<P>) -> (f64, Twist) {
        match &self.potential {
            Potential::Image(nav) => {
                let (phi, grad) = nav.potential_and_gradient(f);
                // The chain rule through the body-frame derivative J_L of the image.
                (phi, j.tr_mul(&grad))
            }
            Potential::Hybrid(nav) => nav.potential_and_gradient(g, f, j),
        }
    }

    /// Time scaling `sigma = min(1, v_max / |v_c|, w_max / |w_c|)` for the planned camera
    /// velocity `(|v_c|, |w_c|)`; exactly 1 without limits, so an unlimited plan is the
    /// unscaled one to the bit.
    fn time_scale(&self, speeds: (f64, f64)) -> f64 {
        let mut sigma = 1.0f64;
        if let Some(v_max) = self.config.max_linear_speed
            && speeds.0 > v_max
        {
            sigma = sigma.min(v_max / speeds.0);
        }
        if let Some(w_max) = self.config.max_angular_speed
            && speeds.1 > w_max
        {
            sigma = sigma.min(w_max / speeds.1);
        }
        sigma
    }

    fn evaluate_at(&self, g: &Pose) -> Result<Point<P>, EvalFailure> {
        let f = self.camera.project(g);
        if !self.camera.fov().etas(&f).all(|e| e.abs() < 1.0) {
            return Err(EvalFailure::Outside);
        }
        let j = self.camera.jacobian(g);
        let (phi, b) = self.potential(g, &f, &j);
        // V = -k_cd (J^T J)^-1 grad_V phi, the paper's metric (eq. (24) in the image mode).
        let v = -normal_solve(&j, &b).map_err(EvalFailure::Singular)? * self.config.k_cd;
        if !(phi.is_finite() && v.iter().all(|x| x.is_finite())) {
            return Err(EvalFailure::Outside);
        }
        let speeds = camera_speeds(g, &v);
        let sigma = self.time_scale(speeds);
        Ok(Point {
            velocity: v * sigma,
            phi,
            gradient_norm: b.norm(),
            dphi: b.dot(&v),
            time_scale: sigma,
            camera_speeds: (speeds.0 * sigma, speeds.1 * sigma),
            features: f,
        })
    }

    /// One RKMK-DP5(4) attempt of size `h` from `from`.
    fn attempt(&self, from: &StepEnd<P>, h: f64) -> Result<Attempt<P>, EvalFailure> {
        let mut k = [Twist::zeros(); 7];
        k[0] = from.point.velocity;
        let mut last = from.point;
        let mut theta = Twist::zeros();
        let mut g = from.g;
        for i in 1..7 {
            theta = Twist::zeros();
            for (kj, aij) in k.iter().zip(A[i].iter()).take(i) {
                theta += kj * (aij * h);
            }
            g = from.g.compose(&se3::exp(&theta));
            last = self.evaluate_at(&g)?;
            k[i] = dexpinv(&theta, &last.velocity);
        }
        // Stage 7 sits at the fifth-order solution (A[6] are the fifth-order weights).
        let mut err = Twist::zeros();
        for (ki, ei) in k.iter().zip(E.iter()) {
            err += ki * (ei * h);
        }
        let mut norm = 0.0f64;
        for (e, t) in err.iter().zip(theta.iter()) {
            norm = norm.max(e.abs() / (self.config.atol + self.config.rtol * t.abs()));
        }
        // The last stage's pose is the new solution.
        Ok(Attempt {
            g,
            point: last,
            error: norm,
            stages: k,
            theta,
        })
    }

    /// Folds a point of the plan into the run's figures.
    fn record(&mut self, point: &Point<P>) {
        let margin = self.camera.fov().margin(&point.features);
        self.min_margin = self.min_margin.min(margin);
        self.max_eta = self
            .max_eta
            .max(self.camera.fov().max_abs_eta(&point.features));
        self.max_speeds.0 = self.max_speeds.0.max(point.camera_speeds.0);
        self.max_speeds.1 = self.max_speeds.1.max(point.camera_speeds.1);
    }

    /// Steps the integrator until its step end reaches `t_end`: with `clip`, the last step is
    /// shortened to end on `t_end` exactly; without, it may end beyond it.
    fn integrate_to(
        &mut self,
        t_end: f64,
        clip: bool,
        steps: &mut usize,
    ) -> Result<(), PlannerError> {
        loop {
            if !self.ahead.recorded && self.ahead.time <= t_end {
                let point = self.ahead.point;
                self.record(&point);
                self.ahead.recorded = true;
            }
            if self.ahead.time >= t_end {
                return Ok(());
            }
            if *steps >= self.config.max_steps_per_advance {
                return Err(PlannerError::TooManySteps {
                    time: self.ahead.time,
                    steps: *steps,
                });
            }
            *steps += 1;
            let remaining = t_end - self.ahead.time;
            let clipped = clip && self.step >= remaining;
            let h = if clipped { remaining } else { self.step };
            match self.attempt(&self.ahead, h) {
                Ok(step) if step.error <= 1.0 => {
                    let start = self.ahead;
                    let mut g = step.g;
                    g.renormalize();
                    self.ahead = StepEnd {
                        g,
                        time: if clipped { t_end } else { start.time + h },
                        point: step.point,
                        recorded: false,
                    };
                    self.last = Some(LastStep {
                        start,
                        h,
                        dense: DenseStep::new(&step.stages, h, &step.theta),
                    });
                    let grow = if step.error > 0.0 {
                        (0.9 * math::pow(step.error, -0.2)).clamp(0.2, 5.0)
                    } else {
                        5.0
                    };
                    // A step shortened to hit t_end says nothing about the natural size.
                    if !clipped || h * grow > self.step {
                        self.step = h * grow;
                    }
                }
                Ok(step) => {
                    self.step = h * (0.9 * math::pow(step.error, -0.2)).clamp(0.1, 0.9);
                }
                Err(EvalFailure::Outside) => {
                    self.step = h * 0.25;
                }
                Err(EvalFailure::Singular(source)) => {
                    return Err(PlannerError::Jacobian {
                        time: self.ahead.time,
                        source,
                    });
                }
            }
            if self.step < 1e-14 * (1.0 + self.ahead.time) {
                return Err(PlannerError::StepSizeUnderflow {
                    time: self.ahead.time,
                    step: self.step,
                });
            }
        }
    }

    /// Integrates the plan over `dt`. The error control chooses the steps; the end of the
    /// period is served from the continuous extension of the step that contains it (one
    /// evaluation of the field there, for the image, the velocity and the FOV check). Should
    /// that pose fail the check (the interpolant is not the flow, and the flow keeps the
    /// features in view, not the interpolant), the step is taken again shortened to end on the
    /// period end, as the stages of every step are checked.
    pub fn advance(&mut self, dt: f64) -> Result<PlannerReport, PlannerError> {
        if !(dt >= 0.0 && dt.is_finite()) {
            return Err(PlannerError::Parameter {
                field: "dt",
                value: dt,
                requirement: "must be finite and >= 0",
            });
        }
        let g_start = self.g;
        let t_end = self.time + dt;
        let mut steps = 0usize;
        self.integrate_to(t_end, false, &mut steps)?;
        let (g, point) = self.serve(t_end, &mut steps)?;
        self.g = g;
        self.current = point;
        self.time = t_end;
        self.mean_velocity = if dt > 0.0 {
            se3::log(&g_start.inverse_compose(&self.g)) / dt
        } else {
            self.current.velocity
        };
        self.last_steps = steps;
        self.update_status();
        Ok(self.report())
    }

    /// The pose and evaluation at `t_end`, once the integrator has reached it: its step end,
    /// or inside the last step the continuous extension; should that pose fail the check, the
    /// step taken again cut short to end on `t_end`.
    fn serve(&mut self, t_end: f64, steps: &mut usize) -> Result<(Pose, Point<P>), PlannerError> {
        if self.ahead.time > t_end
            && let Some(last) = &self.last
        {
            let s = (t_end - last.start.time) / last.h;
            let mut g = last.start.g.compose(&se3::exp(&last.dense.at(s)));
            g.renormalize();
            if let Ok(point) = self.evaluate_at(&g) {
                self.record(&point);
                return Ok((g, point));
            }
            let last = *last;
            self.retake_cut(last, t_end, steps)?;
        }
        Ok((self.ahead.g, self.ahead.point))
    }

    /// Rewinds the integrator to the start of `last` and steps to `t_end`, the last step cut
    /// short to end on it: how every period ended before the continuous extension.
    fn retake_cut(
        &mut self,
        last: LastStep<P>,
        t_end: f64,
        steps: &mut usize,
    ) -> Result<(), PlannerError> {
        self.ahead = last.start;
        self.ahead.recorded = true;
        self.last = None;
        self.integrate_to(t_end, true, steps)
    }

    fn update_status(&mut self) {
        let p = &self.current;
        let rate = self.decay_rate();
        if p.phi < self.config.converged_phi || rate >= self.config.stall_rate {
            self.stalled_since = None;
        } else if self.stalled_since.is_none() {
            self.stalled_since = Some(self.time);
        }
    }

    fn decay_rate(&self) -> f64 {
        let p = &self.current;
        if p.phi > 0.0 {
            -p.dphi / p.phi
        } else {
            f64::INFINITY
        }
    }

    /// Current status and figures.
    pub fn report(&self) -> PlannerReport {
        let p = &self.current;
        let status = if p.phi < self.config.converged_phi {
            PlannerStatus::Converged
        } else if let Some(since) = self.stalled_since {
            PlannerStatus::Stalled {
                phi: p.phi,
                gradient_norm: p.gradient_norm,
                since,
            }
        } else {
            PlannerStatus::Moving
        };
        PlannerReport {
            time: self.time,
            phi: p.phi,
            gradient_norm: p.gradient_norm,
            decay_rate: self.decay_rate(),
            fov_margin: self.camera.fov().margin(&p.features),
            max_abs_eta: self.camera.fov().max_abs_eta(&p.features),
            min_fov_margin: self.min_margin,
            max_abs_eta_seen: self.max_eta,
            status,
            velocity: p.velocity,
            time_scale: p.time_scale,
            max_linear_speed_seen: self.max_speeds.0,
            max_angular_speed_seen: self.max_speeds.1,
            mean_velocity: self.mean_velocity,
            steps: self.last_steps,
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::camera::Fov;

    #[test]
    fn gains_for_more_points_than_their_capacity_are_an_error_not_a_panic() {
        let uniform = Gains::<4>::Uniform(0.1);
        assert_eq!(uniform.for_points(4).map(|f| f.len()), Ok(8));
        assert!(matches!(
            uniform.for_points(5),
            Err(PlannerError::Parameter {
                field: "points",
                ..
            })
        ));
        assert!(uniform.for_points(usize::MAX).is_err());
        let per_feature = Gains::<4>::PerFeature(Features::repeat(3, 0.1));
        assert!(matches!(
            per_feature.for_points(5),
            Err(PlannerError::GainCount {
                got: 6,
                expected: 10
            })
        ));
    }

    #[test]
    fn problems_names_every_value_out_of_range_and_validate_the_first() {
        extern crate std;
        use std::string::ToString;
        use std::vec::Vec;
        let mut gains = Features::<4>::repeat(3, 0.1);
        gains[1] = 0.0;
        gains[4] = f64::NAN;
        let config = PlannerConfig::<4> {
            kappa: -2.0,
            gains: Gains::PerFeature(gains),
            atol: f64::INFINITY,
            max_steps_per_advance: 0,
            stall_rate: 0.0,
            max_angular_speed: Some(-1.0),
            ..PlannerConfig::default()
        };
        let named = |p: &ParameterProblem| (p.field, p.index, p.requirement);
        let all: Vec<_> = config.problems().collect();
        let positive = "must be finite and > 0";
        assert_eq!(
            all.iter().map(named).collect::<Vec<_>>(),
            [
                ("kappa", None, positive),
                ("ks", Some(1), positive),
                ("ks", Some(4), positive),
                ("atol", None, positive),
                ("max_steps_per_advance", None, "must be at least 1"),
                ("stall_rate", None, positive),
                ("max_angular_speed", None, positive),
            ]
        );
        assert_eq!(all[0].value, -2.0);
        assert!(all[2].value.is_nan());
        assert_eq!(all[3].value, f64::INFINITY);
        assert_eq!(
            config.validate(),
            Err(PlannerError::Parameter {
                field: "kappa",
                value: -2.0,
                requirement: positive,
            })
        );
        // A uniform gain has no index; the error names the field as it always has.
        let uniform = PlannerConfig::<4> {
            gains: Gains::Uniform(-0.1),
            ..config
        };
        let mut it = uniform.problems().skip(1);
        assert_eq!(it.next().map(|p| named(&p)), Some(("ks", None, positive)));
        let fixed = PlannerConfig::<4> {
            kappa: 2.0,
            ..uniform
        };
        assert_eq!(
            fixed.validate().unwrap_err().to_string(),
            "planner: ks = -0.1: must be finite and > 0"
        );
        assert_eq!(PlannerConfig::<4>::default().problems().count(), 0);
        assert_eq!(PlannerConfig::<4>::default().validate(), Ok(()));
    }

    /// The paper's simulation: its lifted square, lx = ly = 1000 px, start and goal.
    fn paper_planner() -> Planner {
        let points = [
            [0.05, 0.05, 0.0],
            [-0.05, 0.05, 0.0],
            [-0.05, -0.05, 0.0],
            [0.05, -0.05, 0.05],
        ];
        let fov = Fov {
            x_min: -240.0,
            x_max: 240.0,
            y_min: -320.0,
            y_max: 320.0,
        };
        let camera = CameraModel::new(&points, 1000.0, 1000.0, fov).unwrap();
        let start = Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
        let goal = Pose::from_rotation_vector(
            Vector3::new(-0.22, -0.31, -1.35),
            Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2),
        );
        Planner::new(camera, start, goal, PlannerConfig::paper_simulation()).unwrap()
    }

    #[test]
    fn a_step_budget_is_reported_in_words_that_fit_its_count() {
        extern crate std;
        use std::string::ToString;
        let one = PlannerError::TooManySteps {
            time: 0.5,
            steps: 1,
        }
        .to_string();
        assert_eq!(
            one,
            "planner at t = 0.5 s: 1 step within one advance without reaching the period's end"
        );
        let many = PlannerError::TooManySteps {
            time: 0.5,
            steps: 200000,
        }
        .to_string();
        assert!(many.contains(": 200000 steps within"), "{many}");
    }

    #[test]
    fn a_period_end_retaken_by_cut_steps_lands_on_the_interpolated_plan() {
        // The fallback for an interpolated pose that fails the FOV check: rewound to the
        // step's start and stepped again, cut at the period's end, the plan lands where the
        // continuous extension put it (to the tolerance, 1e-8 relative; measured 1.2e-11 after
        // 0.2 s, in a step of 4.6 ms) and goes on from there.
        let mut planner = paper_planner();
        for _ in 0..100 {
            planner.advance(0.002).unwrap();
        }
        let t_end = planner.time + 0.002;
        let mut steps = 0;
        planner.integrate_to(t_end, false, &mut steps).unwrap();
        let last = planner.last.unwrap();
        assert!(
            planner.ahead.time > t_end && last.start.time < t_end,
            "the period end lies inside the last step"
        );
        let mut cut = planner.clone();
        let (interpolated, _) = planner.serve(t_end, &mut steps).unwrap();
        cut.retake_cut(last, t_end, &mut steps).unwrap();
        assert_eq!(cut.ahead.time, t_end);
        assert!(cut.ahead.recorded);
        let (retaken, point) = cut.serve(t_end, &mut steps).unwrap();
        let d = se3::log(&interpolated.inverse_compose(&retaken));
        assert!(d.amax() < 1e-9, "{d}");
        assert!(point.phi > 0.0 && point.phi < 1.0);
        for _ in 0..100 {
            let (a, b) = (planner.advance(0.002).unwrap(), cut.advance(0.002).unwrap());
            assert!(
                (a.phi - b.phi).abs() < 1e-9 * a.phi,
                "{} against {}",
                a.phi,
                b.phi
            );
        }
    }
}
