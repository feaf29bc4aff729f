//! Controllers of the visual motion error system (9) and the control loop that joins them
//! to the observer and the reference (docs/notes/model.md, docs/notes/observer.md).
//!
//! * [`PassivityController`]: `u = K x`, default `K = (rho/2) diag(r)^-1` (the control
//!   Lyapunov law of Theorem 1), or any positive diagonal gain.
//! * [`RecedingHorizonController`]: the C/GMRES solver on a generated model of the
//!   visual-servo state layout (the paper's `visual_servo` by default), fed with the packed
//!   state `X = [p_ec, q_ec, p_ee, q_ee]`.
//! * [`Reference`]: the desired relative pose, either constant (`g_cd = g_cd_f`, `V_cd = 0`,
//!   the scheme of ref. \[13\]) or planned by the navigation-function [`Planner`].
//! * [`camera_velocity`]: eq. (16), `V_wc = Ad_{g_cd}(u_c - V_cd)`.
//! * [`VisualFeedbackLoop`]: one control period from measured features to the camera
//!   velocity, for any [`ControlLaw`]. The plant is the caller's; a caller whose robot
//!   cannot execute every command splits the period into [`command`](VisualFeedbackLoop::command)
//!   and [`commit`](VisualFeedbackLoop::commit) and commits what the robot executed.
//!
//! Every evaluation of the cost (13), the terminal cost (14) and the error vector goes
//! through the generated kernels ([`stage_cost`], [`error_state`]), so a change of the
//! model in `derivations/` reaches the laws, the loop and the reported costs alike.

use alloc::boxed::Box;
use core::fmt;

use pvfc_kernels::visual_servo::{self, NU, NX, VisualServo};
use pvfc_kernels::{Num, OcpModel, ParameterError, Parameters};

use crate::camera::{CameraModel, DEFAULT_CAPACITY, DepthError, Features};
use crate::cgmres::{Cgmres, Settings, SolverError, StartReport, Status};
use crate::loop_model::{Augmented, LoopModel, LoopSolver};
use crate::observer::{Estimate, ObserverError, VisualMotionObserver};
use crate::planner::{Planner, PlannerError, PlannerReport};
use crate::se3::{ErrorState, PackedState, Pose, PoseDistance, PoseError, Twist};

/// The weights of the cost (13)-(14) of the paper's model: `q_pc, q_rc, q_pe, q_re`, the
/// diagonal `r` of `R` (ordered as `u = [u_c; u_e]`, each `[v; w]`) and `rho`. This is the
/// generated parameter struct of `visual_servo`: a parameter added in the derivation is a
/// new field here.
pub type Weights = visual_servo::Params;

/// The weights without a default, from which `Weights::from` builds [`Weights`] with every
/// other at its default: code that writes its weights this way keeps compiling when the
/// derivation adds a weight with a default.
pub type RequiredWeights = visual_servo::RequiredParams;

/// The error vector `x = [e(g_ec); e(g_ee)]`, `e(g) = [p; sk(R)^vee]`, of a packed state, by
/// the generated `error_vector` kernel: the one place it is computed, for the laws, the
/// observer's estimate and the simulator's records.
pub fn error_state(x: &PackedState) -> ErrorState {
    let mut e = [0.0; 12];
    visual_servo::error_vector(x, &mut e);
    ErrorState::from(e)
}

/// The stage cost (13) `l(X, u)` with the paper's weights, by the generated kernel.
pub fn stage_cost(weights: &Weights, x: &PackedState, u: &ErrorState) -> f64 {
    let u: &[f64; NU] = u.as_ref();
    VisualServo::l(x, u, &weights.to_array())
}

/// One pair `(q_k, r_j)` acting on the same block with `rho^2 < 4 q_k r_j`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Theorem1Violation {
    /// Name of the state weight (`"q_pc"`, ...).
    pub q_name: &'static str,
    /// Its value.
    pub q: f64,
    /// Index `j` of the input weight, 1-based as in the paper (`r_1..r_12`).
    pub r_index: usize,
    /// Its value.
    pub r: f64,
    /// `4 q r`.
    pub product: f64,
    /// `rho^2`.
    pub rho_squared: f64,
}

/// Theorem 1's condition per block: `rho^2 >= 4 q_pc r_j (j = 1..3)`, `4 q_rc r_j (4..6)`,
/// `4 q_pe r_j (7..9)`, `4 q_re r_j (10..12)`. Yields the failing pairs (NaN fails).
pub fn theorem1_violations(w: &Weights) -> impl Iterator<Item = Theorem1Violation> + '_ {
    let q = [
        ("q_pc", w.q_pc),
        ("q_rc", w.q_rc),
        ("q_pe", w.q_pe),
        ("q_re", w.q_re),
    ];
    let rho_squared = w.rho * w.rho;
    w.r.iter().enumerate().filter_map(move |(j, &r)| {
        let (q_name, q) = q[j / 3];
        let product = 4.0 * q * r;
        let holds = rho_squared >= product;
        (!holds).then_some(Theorem1Violation {
            q_name,
            q,
            r_index: j + 1,
            r,
            product,
            rho_squared,
        })
    })
}

/// Errors of the controllers and of the control loop.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerError {
    /// A gain or period is not finite and > 0.
    Parameter {
        /// Field name.
        field: &'static str,
        /// Index within the field (`None` for a scalar).
        index: Option<usize>,
        /// Its value.
        value: f64,
    },
    /// A weight is outside its domain (the model's `PARAMETER_DOMAINS`).
    Weight(ParameterError),
    /// A pose given to the loop is not a pose ([`Pose::check`]): the observer's initial
    /// estimate or a constant reference.
    InvalidPose {
        /// Which pose.
        which: &'static str,
        /// What is wrong with it.
        error: PoseError,
    },
    /// A pose given to the loop cannot show the whole target: a point at depth zero, or
    /// points on two sides of the image plane, or on another side than at the loop's
    /// other poses (the observer's initial estimate, the goal).
    Depth {
        /// Which pose.
        which: &'static str,
        /// What is wrong with it.
        error: DepthError,
    },
    /// The planner of a [`Reference::Planned`] was built on another camera model than the
    /// loop's (points, intrinsics or field of view): it would plan for a target the loop
    /// does not see.
    PlannerCamera,
    /// The loop's period is not the law's own.
    PeriodMismatch {
        /// The loop's period (s).
        dt: f64,
        /// The law's period (s).
        law_dt: f64,
    },
    /// The receding-horizon solver failed.
    Solver(SolverError),
    /// The observer could not extract the estimation error.
    Observer(ObserverError),
    /// The planner failed.
    Planner(PlannerError),
    /// A computed input is not finite.
    NonFiniteInput {
        /// Index in `u`.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A velocity handed to [`VisualFeedbackLoop::commit`] is not finite.
    NonFiniteVelocity {
        /// Index in `V_wc`.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A control period was asked for at a time before the previous one (or at a time that
    /// is not a number).
    TimeWentBackwards {
        /// The time given.
        t: f64,
        /// The time of the previous period.
        previous: f64,
    },
    /// [`VisualFeedbackLoop::command`] and [`VisualFeedbackLoop::commit`] were not called
    /// in turn.
    OutOfOrder {
        /// The call that was made.
        called: &'static str,
        /// The call that was due.
        expected: &'static str,
    },
}

impl fmt::Display for ControllerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerError::Parameter {
                field,
                index,
                value,
            } => {
                write!(f, "controller: `{field}")?;
                if let Some(i) = index {
                    write!(f, "[{i}]")?;
                }
                write!(f, "` = {}: must be finite and > 0", Num(*value))
            }
            ControllerError::Weight(e) => write!(f, "controller: weight {e}"),
            ControllerError::PeriodMismatch { dt, law_dt } => write!(
                f,
                "control loop: period dt = {} s differs from the law's own period {} s \
                 (the receding-horizon settings' dt): build both with the same period",
                Num(*dt),
                Num(*law_dt)
            ),
            ControllerError::InvalidPose { which, error } => {
                write!(f, "control loop: {which} {error}")
            }
            ControllerError::Depth { which, error } => {
                write!(f, "control loop: {which} {error}")
            }
            ControllerError::PlannerCamera => f.write_str(
                "control loop: the planner's camera model is not the loop's (points, intrinsics \
                 or field of view differ): build the planner with the loop's camera",
            ),
            ControllerError::Solver(e) => write!(f, "receding-horizon controller: {e}"),
            ControllerError::Observer(e) => write!(f, "{e}"),
            ControllerError::Planner(e) => write!(f, "{e}"),
            ControllerError::NonFiniteInput { index, value } => {
                write!(f, "controller: input u[{index}] = {value} is not finite")
            }
            ControllerError::NonFiniteVelocity { index, value } => {
                write!(
                    f,
                    "control loop: executed velocity V_wc[{index}] = {value} is not finite"
                )
            }
            ControllerError::TimeWentBackwards { t, .. } if !t.is_finite() => {
                write!(f, "control loop: time t = {t} s is not a finite number")
            }
            ControllerError::TimeWentBackwards { t, previous } => write!(
                f,
                "control loop: time t = {t} s is before the previous period's t = {previous} s"
            ),
            ControllerError::OutOfOrder { called, expected } => write!(
                f,
                "control loop: {called}() called where {expected}() was due (command and commit alternate)"
            ),
        }
    }
}

impl ControllerError {
    /// The time the message states, if any: the solver's or the planner's
    /// ([`SolverError::time`], [`PlannerError::time`]) or the loop's own refused time, so
    /// that a caller that reports when a period failed says it once. Exhaustive.
    pub fn time(&self) -> Option<f64> {
        match self {
            ControllerError::Solver(e) => e.time(),
            ControllerError::Planner(e) => e.time(),
            ControllerError::TimeWentBackwards { t, .. } => Some(*t),
            ControllerError::Parameter { .. }
            | ControllerError::Weight(_)
            | ControllerError::PeriodMismatch { .. }
            | ControllerError::InvalidPose { .. }
            | ControllerError::Depth { .. }
            | ControllerError::PlannerCamera
            | ControllerError::Observer(_)
            | ControllerError::NonFiniteInput { .. }
            | ControllerError::NonFiniteVelocity { .. }
            | ControllerError::OutOfOrder { .. } => None,
        }
    }
}

impl core::error::Error for ControllerError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            ControllerError::Solver(e) => Some(e),
            ControllerError::Observer(e) => Some(e),
            ControllerError::Planner(e) => Some(e),
            _ => None,
        }
    }
}

impl From<SolverError> for ControllerError {
    fn from(e: SolverError) -> Self {
        ControllerError::Solver(e)
    }
}

impl From<ObserverError> for ControllerError {
    fn from(e: ObserverError) -> Self {
        ControllerError::Observer(e)
    }
}

impl From<PlannerError> for ControllerError {
    fn from(e: PlannerError) -> Self {
        ControllerError::Planner(e)
    }
}

/// A feedback law `u = k(t, x)` for the error system (9). Implementations may keep state
/// (the receding-horizon solver does), hence `&mut self`.
pub trait ControlLaw {
    /// Input `u = [u_c; u_e]` for the current estimate at time `t`.
    fn input(&mut self, t: f64, estimate: &Estimate) -> Result<ErrorState, ControllerError> {
        self.input_with_stop(t, estimate, &|| false)
    }

    /// [`input`](Self::input), a law whose input can take long (a receding-horizon law's
    /// initial solve) asking `stop` meanwhile and ending with an error once it says so
    /// ([`SolverError::Stopped`]); a law that never takes long ignores it. Required, so
    /// that a law wrapping another cannot drop the question by forwarding `input` alone.
    fn input_with_stop(
        &mut self,
        t: f64,
        estimate: &Estimate,
        stop: &dyn Fn() -> bool,
    ) -> Result<ErrorState, ControllerError>;

    /// The optimisation's health after the last input, for laws that solve one (`None`
    /// for a static law).
    fn solver_status(&self) -> Option<&Status> {
        None
    }

    /// The control period the law was built for, for laws that predict over one (`None`
    /// for a static law): the loop refuses a law whose period is not its own, since the
    /// law's prediction would then run on a clock the loop does not keep.
    fn period(&self) -> Option<f64> {
        None
    }

    /// Forgets what the law carries from one input to the next (the receding-horizon
    /// solver's iterate), so that the next input starts afresh: after a failure, or after a
    /// jump of the state that the continuation should not follow. A static law has nothing
    /// to forget. Required, like [`input_with_stop`](Self::input_with_stop), so that a law
    /// wrapping another cannot leave the inner one unreset by a default that does nothing.
    fn reset(&mut self);
}

/// Passivity-based law `u = K x` with a positive diagonal `K`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivityController {
    gain: ErrorState,
}

impl PassivityController {
    /// `K = (rho/2) diag(r)^-1`, the law with which `rho V` is a control Lyapunov function
    /// (Theorem 1), so the receding-horizon and passivity schemes share one set of weights.
    /// The weights are checked against their domains, as the receding-horizon law's are.
    pub fn from_weights(weights: &Weights) -> Result<Self, ControllerError> {
        VisualServo::check_params(&weights.to_array()).map_err(ControllerError::Weight)?;
        Ok(Self {
            gain: ErrorState::from_fn(|i, _| 0.5 * weights.rho / weights.r[i]),
        })
    }

    /// Any positive diagonal gain: every entry finite and `> 0`, the first that is not the
    /// error (the first of [`PassivityController::gain_problems`]).
    pub fn with_gain(gain: [f64; 12]) -> Result<Self, ControllerError> {
        if let Some(e) = Self::gain_problems(&gain).next() {
            return Err(e);
        }
        Ok(Self {
            gain: ErrorState::from(gain),
        })
    }

    /// Every entry of a diagonal gain that [`PassivityController::with_gain`] would refuse,
    /// each a [`ControllerError::Parameter`] of field `gain` with its index, in order: a
    /// reader of a configuration file reports them all, so that one pass fixes the file.
    pub fn gain_problems(gain: &[f64; 12]) -> impl Iterator<Item = ControllerError> + '_ {
        gain.iter()
            .enumerate()
            .filter_map(|(i, &k)| check_positive("gain", Some(i), k).err())
    }

    /// The diagonal of `K`.
    pub fn gain(&self) -> &ErrorState {
        &self.gain
    }

    /// `u = K x`.
    pub fn apply(&self, x: &ErrorState) -> ErrorState {
        self.gain.component_mul(x)
    }
}

impl ControlLaw for PassivityController {
    fn input_with_stop(
        &mut self,
        _t: f64,
        estimate: &Estimate,
        _stop: &dyn Fn() -> bool,
    ) -> Result<ErrorState, ControllerError> {
        Ok(self.apply(&estimate.x))
    }

    fn reset(&mut self) {}
}

fn check_positive(
    field: &'static str,
    index: Option<usize>,
    value: f64,
) -> Result<(), ControllerError> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(ControllerError::Parameter {
            field,
            index,
            value,
        })
    }
}

/// The C/GMRES solver on the paper's generated model: `X` in R^14, `u` in R^12.
pub type VisualServoSolver = Cgmres<VisualServo, NX, NU, { visual_servo::NP }>;

/// Receding-horizon law: C/GMRES on a generated model with the visual-servo state and
/// input layout. `S` is the solver: the paper's `visual_servo` by default, any model
/// derived with the same `X` and `u` (e.g. one with an extra cost term) through
/// [`for_model`](RecedingHorizonController::for_model), one whose state continues after `X`
/// with states the law keeps itself (`S = Augmented<..>`, e.g. integral action), or a model
/// chosen by name at run time through [`on`](RecedingHorizonController::on)
/// (`S = dyn LoopSolver`). Each call
/// takes the packed state `X` of the estimate, advances the continuation by one period and
/// applies `u_0` of the updated input sequence.
#[derive(Debug)]
pub struct RecedingHorizonController<S: LoopSolver + ?Sized = VisualServoSolver> {
    solver: Box<S>,
    last: Status,
}

impl<S: LoopSolver + ?Sized> Clone for RecedingHorizonController<S>
where
    Box<S>: Clone,
{
    fn clone(&self) -> Self {
        Self {
            solver: self.solver.clone(),
            last: self.last,
        }
    }
}

impl RecedingHorizonController {
    /// The law on the paper's model: the solver with `settings` (horizon, period, ...) and
    /// the cost `weights`.
    pub fn new(settings: Settings, weights: &Weights) -> Result<Self, ControllerError> {
        Self::for_model(settings, weights)
    }
}

impl<M, const NP: usize> RecedingHorizonController<Cgmres<M, NX, NU, NP>>
where
    M: OcpModel<NX, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    /// The law on any model `M` of the visual-servo layout, with its named parameters
    /// (`RecedingHorizonController::<Cgmres<OtherModel, NX, NU, { other::NP }>>::for_model(..)`).
    pub fn for_model(settings: Settings, params: &M::Params) -> Result<Self, ControllerError> {
        Ok(Self::with_solver(Box::new(Cgmres::new(
            settings,
            params.to_array(),
        )?)))
    }
}

impl<M, const NXF: usize, const NP: usize> RecedingHorizonController<Augmented<M, NXF, NP>>
where
    M: OcpModel<NXF, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    /// The law on a model `M` whose state is the loop's followed by states the law keeps
    /// itself ([`Augmented`]), with its named parameters and those states at zero.
    pub fn for_model(settings: Settings, params: &M::Params) -> Result<Self, ControllerError> {
        Ok(Self::with_solver(Box::new(Augmented::new(
            settings,
            params.to_array(),
        )?)))
    }
}

impl RecedingHorizonController<dyn LoopSolver> {
    /// The law on a model chosen at run time, with its parameters in the order of
    /// [`LoopModel::parameter_names`].
    pub fn on(
        model: &LoopModel,
        settings: Settings,
        params: &[f64],
    ) -> Result<Self, ControllerError> {
        Ok(Self::with_solver(model.solver(settings, params)?))
    }
}

impl<S: LoopSolver + ?Sized> RecedingHorizonController<S> {
    /// The law on a solver already built.
    pub fn with_solver(solver: Box<S>) -> Self {
        Self {
            solver,
            last: Status::default(),
        }
    }

    /// Health of the last update; `optimality` (`|F|`) must be reported every step.
    pub fn status(&self) -> &Status {
        &self.last
    }

    /// What the initial solve found: the cost `J`, `|F|`, the smallest curvature estimate,
    /// the iterations and whether it is a local minimum (see [`StartReport`]); `None`
    /// before the first call and after a reset.
    pub fn start_report(&self) -> Option<&StartReport> {
        self.solver.start_report()
    }

    /// The underlying solver (for its settings, the full input sequence or a refine).
    pub fn solver(&self) -> &S {
        &self.solver
    }

    /// The underlying solver, mutably.
    pub fn solver_mut(&mut self) -> &mut S {
        &mut self.solver
    }

    /// Forgets the iterate, so the next call re-solves the initial problem.
    pub fn reset(&mut self) {
        self.solver.reset();
    }
}

impl<S: LoopSolver + ?Sized> ControlLaw for RecedingHorizonController<S> {
    fn input_with_stop(
        &mut self,
        t: f64,
        estimate: &Estimate,
        stop: &dyn Fn() -> bool,
    ) -> Result<ErrorState, ControllerError> {
        self.last = self.solver.update_with_stop(t, &estimate.state, stop)?;
        let u = ErrorState::from(*self.solver.u0());
        if let Some((index, &value)) = u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ControllerError::NonFiniteInput { index, value });
        }
        Ok(u)
    }

    fn period(&self) -> Option<f64> {
        Some(self.solver.settings().dt)
    }

    fn solver_status(&self) -> Option<&Status> {
        Some(&self.last)
    }

    fn reset(&mut self) {
        self.solver.reset();
    }
}

/// Camera input (16): `V_wc = Ad_{g_cd}(u_c - V_cd)`, the inverse of the definition
/// `u_c = Ad_{g_cd^-1} V_wc + V_cd` of eq. (10).
pub fn camera_velocity(g_cd: &Pose, u_c: &Twist, v_cd: &Twist) -> Twist {
    g_cd.adjoint_apply(&(u_c - v_cd))
}

/// `(u_c, u_e)` of a stacked input.
pub fn split_input(u: &ErrorState) -> (Twist, Twist) {
    (
        u.fixed_rows::<6>(0).into_owned(),
        u.fixed_rows::<6>(6).into_owned(),
    )
}

/// The desired relative pose `g_cd(t)`, for a camera of up to `P` points.
#[derive(Clone, Debug)]
pub enum Reference<const P: usize = DEFAULT_CAPACITY> {
    /// Constant target `g_cd = g_cd_f`, `V_cd = 0` (the scheme of ref. \[13\]).
    /// [`VisualFeedbackLoop::new`] refuses a pose that [`Pose::check`] refuses.
    Constant(Pose),
    /// Planned by the navigation function (the proposed scheme): `Planner::new(camera,
    /// g_bar0, g_cd_f, config)` with the loop's camera and the observer's initial estimate
    /// `g_bar0` as the start, `g_cd(0) = gbar(0)` (docs/notes/planner.md).
    /// [`VisualFeedbackLoop::new`] refuses a planner built on another camera.
    Planned(Box<Planner<P>>),
}

impl<const P: usize> Reference<P> {
    /// `g_cd` now.
    pub fn pose(&self) -> &Pose {
        match self {
            Reference::Constant(g) => g,
            Reference::Planned(p) => p.pose(),
        }
    }

    /// The goal `g_cd_f`: the constant target, or the plan's final pose.
    pub fn goal(&self) -> &Pose {
        match self {
            Reference::Constant(g) => g,
            Reference::Planned(p) => p.final_pose(),
        }
    }

    /// The planner, if any.
    pub fn planner(&self) -> Option<&Planner<P>> {
        match self {
            Reference::Constant(_) => None,
            Reference::Planned(p) => Some(p),
        }
    }

    /// Moves the reference over one period and returns the `V_cd` to hold during it: zero
    /// for a constant target; for a plan, the mean body velocity of the period
    /// ([`PlannerReport::mean_velocity`]), with which a camera that tracks the plan lands on
    /// it exactly under zero-order hold (the instantaneous eq. (24) value changes by tens of
    /// percent within one 2 ms period at the stiff start).
    pub fn advance(&mut self, dt: f64) -> Result<(Twist, Option<PlannerReport>), PlannerError> {
        match self {
            Reference::Constant(_) => Ok((Twist::zeros(), None)),
            Reference::Planned(p) => {
                let r = p.advance(dt)?;
                Ok((r.mean_velocity, Some(r)))
            }
        }
    }
}

/// What one control period produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput<const P: usize = DEFAULT_CAPACITY> {
    /// The observer's view of the errors at the start of the period.
    pub estimate: Estimate,
    /// The image the observer predicted, `fbar = f(gbar)`.
    pub f_bar: Features<P>,
    /// `g_cd` at the start of the period.
    pub g_cd: Pose,
    /// Input `u = [u_c; u_e]` of the error system.
    pub u: ErrorState,
    /// `V_cd` held over the period.
    pub v_cd: Twist,
    /// Camera velocity `V_wc` (eq. (16)) to hold over the period: the camera's body velocity
    /// `[v; w]`, linear part first, in m/s and rad/s, expressed in the camera frame
    /// (docs/notes/conventions.md). With a static target it moves the relative pose by
    /// `dg_co/dt = -V_wc^ g_co`, so a camera that executes it exactly for `dt` is at
    /// `se3::exp(&(-v_wc * dt)).compose(&g_co)` at the period's end.
    pub v_wc: Twist,
    /// The planner's report at the end of the period (planner mode only).
    pub planner: Option<PlannerReport>,
}

/// How the loop's errors name the observer's estimate.
const ESTIMATE: &str = "the observer's estimate g_bar";
/// How the loop's errors name the poses that fixed its depth sign, against which a new
/// estimate or goal is checked.
const LOOP_SIDE: &str = "the loop's initial estimate and goal";

/// The control loop minus the plant: observer, reference and a law, one period at a time.
///
/// A period is [`command`](Self::command) (estimate from the image, input, reference
/// advance, camera velocity (16)) then [`commit`](Self::commit) (the observer advanced with
/// the camera velocity the robot actually executed). [`step`](Self::step) does both with
/// the commanded velocity; [`skip`](Self::skip) stands for a period without an image,
/// [`set_estimate`](Self::set_estimate) re-initialises the observer, and
/// [`set_goal`](Self::set_goal) moves the goal between periods (a tour of waypoints). The
/// loop owns the period `dt`; times must not go backwards.
///
/// The time `t` of a period is the law's clock (the receding-horizon solver's horizon grows
/// with it from the first period's `t`) and is checked only not to go back: the observer
/// and the reference advance by `dt` at every period whatever the difference of two
/// periods' times. Call it once per period of `dt`, with `t` advancing by `dt`.
///
/// The camera has `n` points up to the capacity `P` ([`DEFAULT_CAPACITY`] unless named), so
/// one program runs targets of any count; a period allocates nothing.
#[derive(Clone, Debug)]
pub struct VisualFeedbackLoop<L: ControlLaw, const P: usize = DEFAULT_CAPACITY> {
    camera: CameraModel<P>,
    observer: VisualMotionObserver,
    reference: Reference<P>,
    law: L,
    dt: f64,
    previous: Option<f64>,
    /// `u_e` of a commanded period awaiting its commit.
    pending: Option<Twist>,
    /// The side of the image plane (-1 or 1) the target lies on at every pose the loop was
    /// given: its depth sign.
    depth_sign: f64,
}

impl<L: ControlLaw, const P: usize> VisualFeedbackLoop<L, P> {
    /// Assembles the loop for control period `dt` (finite, > 0, and the law's own period
    /// if it has one: the receding-horizon law's `Settings::dt`). Refused as well: an
    /// observer's estimate or a constant reference that is not a pose ([`Pose::check`]),
    /// a planner built on another camera than `camera`, and an estimate or a goal (the
    /// constant reference, the planner's final pose) that does not show the whole target
    /// on one side of the image plane, the same at both ([`CameraModel::depth_sign`]: a
    /// goal on the other side would be approached through the target).
    pub fn new(
        camera: CameraModel<P>,
        observer: VisualMotionObserver,
        reference: Reference<P>,
        law: L,
        dt: f64,
    ) -> Result<Self, ControllerError> {
        check_positive("dt", None, dt)?;
        let pose = |which, g: &Pose| {
            g.check()
                .map_err(|error| ControllerError::InvalidPose { which, error })
        };
        pose(ESTIMATE, observer.estimate())?;
        match &reference {
            Reference::Constant(g) => pose("the constant reference g_cd", g)?,
            Reference::Planned(planner) if *planner.camera() != camera => {
                return Err(ControllerError::PlannerCamera);
            }
            Reference::Planned(_) => {}
        }
        let depth_sign = camera
            .depth_sign(observer.estimate(), None)
            .map_err(|error| ControllerError::Depth {
                which: ESTIMATE,
                error,
            })?;
        let which = match &reference {
            Reference::Constant(_) => "the constant reference g_cd",
            Reference::Planned(_) => "the planner's final pose",
        };
        camera
            .depth_sign(
                reference.goal(),
                Some((depth_sign, "the observer's estimate")),
            )
            .map_err(|error| ControllerError::Depth { which, error })?;
        if let Some(law_dt) = law.period()
            && law_dt != dt
        {
            return Err(ControllerError::PeriodMismatch { dt, law_dt });
        }
        Ok(Self {
            camera,
            observer,
            reference,
            law,
            dt,
            previous: None,
            pending: None,
            depth_sign,
        })
    }

    /// The side of the image plane (-1 or 1) the target lies on at the loop's poses: its
    /// depth sign ([`CameraModel::depth_sign`]), which every new estimate must keep.
    pub fn depth_sign(&self) -> f64 {
        self.depth_sign
    }

    /// The control period.
    pub fn period(&self) -> f64 {
        self.dt
    }

    /// The camera model.
    pub fn camera(&self) -> &CameraModel<P> {
        &self.camera
    }

    /// The observer.
    pub fn observer(&self) -> &VisualMotionObserver {
        &self.observer
    }

    /// Replaces the observer's estimate `gbar` of `g_co` (re-initialisation after the target
    /// was lost, or after a motion that left an estimate with no image). Refused, the
    /// estimate kept: a pose that [`Pose::check`] refuses, one that does not put the whole
    /// target on the loop's side of the image plane ([`depth_sign`](Self::depth_sign)),
    /// and a call between a [`command`](Self::command) and its [`commit`](Self::commit),
    /// whose `u_e` was chosen for the estimate it would replace.
    pub fn set_estimate(&mut self, g_bar: Pose) -> Result<(), ControllerError> {
        self.between_periods("set_estimate")?;
        g_bar
            .check()
            .map_err(|error| ControllerError::InvalidPose {
                which: ESTIMATE,
                error,
            })?;
        self.camera
            .depth_sign(&g_bar, Some((self.depth_sign, LOOP_SIDE)))
            .map_err(|error| ControllerError::Depth {
                which: ESTIMATE,
                error,
            })?;
        self.observer.set_estimate(g_bar);
        Ok(())
    }

    /// Moves the goal `g_cd_f` to `goal` during a run: the next waypoint of a tour, or a
    /// target whose desired pose changed. A constant reference becomes `goal` at once, so
    /// the error state jumps by the move and the law takes it as it would a disturbance (a
    /// large move is better planned, or followed by `law_mut().reset()`, so that the next
    /// command solves afresh at the new goal). A plan is replaced by a new plan with the
    /// same camera and settings from the desired pose `g_cd` it had reached to `goal`, so
    /// the reference continues without a jump; the new plan's time and its figures (the
    /// smallest margin, the speeds seen) start afresh. The law keeps its solution. The goal
    /// in force, given again entry for entry, changes nothing (the plan goes on). Allocates
    /// nothing.
    ///
    /// Refused, the loop unchanged: a call between a [`command`](Self::command) and its
    /// [`commit`](Self::commit) (the period's `V_cd` was taken from the reference it would
    /// replace), a `goal` that [`Pose::check`] refuses or that does not put the whole target
    /// on the loop's side of the image plane ([`depth_sign`](Self::depth_sign)), and a goal
    /// the planner refuses ([`Planner::new`]: its image outside the field of view,
    /// [`PlannerError::OutsideFov`] with `which` `"new goal"`).
    pub fn set_goal(&mut self, goal: Pose) -> Result<(), ControllerError> {
        const GOAL: &str = "the new goal g_cd_f";
        self.between_periods("set_goal")?;
        // A goal republished unchanged (a node that sends it every period) is no new goal:
        // restarting the plan would restart its figures and its stiff start for nothing.
        if goal == *self.reference.goal() {
            return Ok(());
        }
        goal.check()
            .map_err(|error| ControllerError::InvalidPose { which: GOAL, error })?;
        self.camera
            .depth_sign(&goal, Some((self.depth_sign, LOOP_SIDE)))
            .map_err(|error| ControllerError::Depth { which: GOAL, error })?;
        match &mut self.reference {
            Reference::Constant(g) => *g = goal,
            // In the plan's own box: a new goal allocates nothing.
            Reference::Planned(plan) => {
                let config = *plan.config();
                **plan = Planner::new(plan.camera().clone(), *plan.pose(), goal, config)
                    // The planner's final pose is the goal just given: its message says so
                    // ("the final pose" would not tell which call's pose it was).
                    .map_err(|e| e.with_pose_names("start", "new goal"))?;
            }
        }
        Ok(())
    }

    /// How far the camera is from the goal by what the loop knows: the distance from the
    /// goal `g_cd_f` to the observer's estimate `gbar` ([`PoseDistance::between`]). Between
    /// periods the estimate is the one the next command starts from. A tour moves on
    /// ([`set_goal`](Self::set_goal)) once this is within its tolerance; the true distance
    /// is the plant's, which the loop does not see.
    pub fn goal_distance(&self) -> PoseDistance {
        PoseDistance::between(self.reference.goal(), self.observer.estimate())
    }

    /// The reference.
    pub fn reference(&self) -> &Reference<P> {
        &self.reference
    }

    /// The control law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The control law, mutably (to reset a solver, for instance).
    pub fn law_mut(&mut self) -> &mut L {
        &mut self.law
    }

    /// The first half of a period at time `t` with measured features `f` (two values per
    /// point of the camera): estimate `x` against the current `g_cd`, compute `u`, move the
    /// reference over the period and form `V_wc` by (16). The caller applies `v_wc` (or
    /// what its robot can of it) for `dt`, then calls [`commit`](Self::commit).
    pub fn command(&mut self, t: f64, f: &Features<P>) -> Result<StepOutput<P>, ControllerError> {
        self.command_with_stop(t, f, &|| false)
    }

    /// [`command`](Self::command), the law asking `stop` while its input takes long (see
    /// [`ControlLaw::input_with_stop`]: the receding-horizon law's initial solve). A stopped
    /// command changes nothing of the loop; the law is as its error says.
    pub fn command_with_stop(
        &mut self,
        t: f64,
        f: &Features<P>,
        stop: &dyn Fn() -> bool,
    ) -> Result<StepOutput<P>, ControllerError> {
        self.between_periods("command")?;
        let previous = self.previous.unwrap_or(f64::NEG_INFINITY);
        // Also false for a NaN time, which is as unusable as one in the past.
        let forward = t.is_finite() && t >= previous;
        if !forward {
            return Err(ControllerError::TimeWentBackwards { t, previous });
        }
        let g_cd = *self.reference.pose();
        let (estimate, f_bar) = self.observer.estimate_errors(&self.camera, f, &g_cd)?;
        let u = self.law.input_with_stop(t, &estimate, stop)?;
        let (v_cd, planner) = self.reference.advance(self.dt)?;
        let (u_c, u_e) = split_input(&u);
        let v_wc = camera_velocity(&g_cd, &u_c, &v_cd);
        self.previous = Some(t);
        self.pending = Some(u_e);
        Ok(StepOutput {
            estimate,
            f_bar,
            g_cd,
            u,
            v_cd,
            v_wc,
            planner,
        })
    }

    /// The second half of a period: advances the observer over `dt` with the camera
    /// velocity that was executed (the commanded one if the robot executes every command).
    pub fn commit(&mut self, v_wc_executed: &Twist) -> Result<(), ControllerError> {
        let Some(u_e) = self.pending else {
            return Err(ControllerError::OutOfOrder {
                called: "commit",
                expected: "command",
            });
        };
        self.propagate(v_wc_executed, &u_e)?;
        self.pending = None;
        Ok(())
    }

    /// A period without an image (a lost frame), in place of a command and its commit: the
    /// observer dead-reckons the camera velocity the robot executed over `dt` (its own
    /// input `u_e` zero, there being no image to correct the estimate by), while the
    /// reference and the law wait for the next image. A robot that stopped for the period
    /// passes zero, and the loop is as it was. Refused, the loop unchanged: a call between
    /// a command and its commit, and a velocity that is not finite.
    pub fn skip(&mut self, v_wc_executed: &Twist) -> Result<(), ControllerError> {
        self.between_periods("skip")?;
        self.propagate(v_wc_executed, &Twist::zeros())
    }

    /// Refuses `called`, a call that must come between a commit and the next command, while
    /// a command awaits its commit.
    fn between_periods(&self, called: &'static str) -> Result<(), ControllerError> {
        match self.pending {
            Some(_) => Err(ControllerError::OutOfOrder {
                called,
                expected: "commit",
            }),
            None => Ok(()),
        }
    }

    /// The observer advanced over `dt` by the executed velocity and its input `u_e`.
    fn propagate(&mut self, v_wc_executed: &Twist, u_e: &Twist) -> Result<(), ControllerError> {
        // The observer checks the motion and leaves its estimate on a refusal. The period
        // is checked by `new` and `u_e` is a finite input of the law's or zero, so only the
        // executed velocity can be refused here, and it is named as the loop's argument.
        self.observer
            .propagate(v_wc_executed, u_e, self.dt)
            .map_err(|e| match e {
                ObserverError::InvalidMotion {
                    what: "V_wc",
                    index,
                    value,
                } => ControllerError::NonFiniteVelocity { index, value },
                e => ControllerError::Observer(e),
            })
    }

    /// One whole period with the commanded velocity executed: [`command`](Self::command)
    /// then [`commit`](Self::commit) with its `v_wc`.
    pub fn step(&mut self, t: f64, f: &Features<P>) -> Result<StepOutput<P>, ControllerError> {
        self.step_with_stop(t, f, &|| false)
    }

    /// [`step`](Self::step), the law asking `stop` as in
    /// [`command_with_stop`](Self::command_with_stop) (a stopped period commits nothing).
    pub fn step_with_stop(
        &mut self,
        t: f64,
        f: &Features<P>,
        stop: &dyn Fn() -> bool,
    ) -> Result<StepOutput<P>, ControllerError> {
        let out = self.command_with_stop(t, f, stop)?;
        self.commit(&out.v_wc)?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;
    use crate::camera::CameraError;
    use crate::cgmres::StartMethod;

    fn weights() -> Weights {
        Weights::from(RequiredWeights {
            q_pc: 0.003,
            q_rc: 0.001,
            q_pe: 0.0003,
            q_re: 0.0001,
            r: [
                0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
            ],
            rho: 1.0,
        })
    }

    #[test]
    fn default_gain_is_half_rho_over_r() {
        let w = weights();
        let k = PassivityController::from_weights(&w).unwrap();
        for i in 0..12 {
            assert_eq!(k.gain()[i], 0.5 / w.r[i]);
        }
        let mut bad = w;
        bad.r[7] = 0.0;
        let e = PassivityController::from_weights(&bad).unwrap_err();
        assert!(
            matches!(
                e,
                ControllerError::Weight(ParameterError {
                    name: "r[7]",
                    index: 11,
                    value: 0.0,
                    ..
                })
            ),
            "{e:?}"
        );
        assert_eq!(
            e.to_string(),
            "controller: weight parameter `r[7]` (p[11]) = 0: must be finite and > 0"
        );
        let e = PassivityController::with_gain([
            1.0, 1.0, -2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
        ]);
        assert_eq!(
            e.unwrap_err().to_string(),
            "controller: `gain[2]` = -2: must be finite and > 0"
        );
        assert!(PassivityController::with_gain([1.0; 12]).is_ok());
        assert!(PassivityController::with_gain([f64::NAN; 12]).is_err());
        // Every bad entry, by index; the constructor refuses the first.
        let mut gain = [1.0; 12];
        gain[3] = 0.0;
        gain[7] = f64::NAN;
        gain[11] = f64::INFINITY;
        let bad: alloc::vec::Vec<_> = PassivityController::gain_problems(&gain)
            .map(|e| match e {
                ControllerError::Parameter {
                    field: "gain",
                    index: Some(i),
                    ..
                } => i,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(bad, [3, 7, 11]);
        assert_eq!(
            PassivityController::with_gain(gain).unwrap_err(),
            PassivityController::gain_problems(&gain).next().unwrap()
        );
        assert_eq!(PassivityController::gain_problems(&[1.0; 12]).count(), 0);
    }

    #[test]
    fn theorem1_holds_for_the_paper_weights_and_names_each_failing_pair() {
        assert_eq!(theorem1_violations(&weights()).count(), 0);
        let mut w = weights();
        // 4 q_pe r_8 = 4 * 0.0003 * 300 = 0.36 <= 1; raise q_pe until it fails for r_7, r_8.
        w.q_pe = 0.001;
        let v: alloc::vec::Vec<_> = theorem1_violations(&w).collect();
        assert_eq!(v.len(), 2, "{v:?}");
        assert_eq!((v[0].q_name, v[0].r_index), ("q_pe", 7));
        assert_eq!((v[1].q_name, v[1].r_index), ("q_pe", 8));
        w.rho = f64::NAN;
        assert_eq!(theorem1_violations(&w).count(), 12);
    }

    #[test]
    fn start_settings_and_report_reach_the_solver() {
        let mut s = Settings::new(0.04, 0.002);
        s.start = crate::cgmres::StartMethod::Newton;
        s.accept_saddle = true;
        let mut rhc = RecedingHorizonController::new(s, &weights()).unwrap();
        assert!(rhc.start_report().is_none());
        let x = crate::se3::pack_state(&Pose::identity(), &Pose::identity());
        let report = rhc.solver_mut().initialize(0.0, &x).unwrap();
        assert_eq!(rhc.start_report(), Some(&report));
        assert_eq!(report.method, crate::cgmres::StartMethod::Newton);
        rhc.reset();
        assert!(rhc.start_report().is_none());
    }

    /// An error states a time exactly when its message says `t = `, written as the time
    /// it gives: the rule the simulator relies on not to repeat the time.
    #[test]
    fn the_time_an_error_gives_is_the_one_its_message_states() {
        let t = 0.875;
        let errors = [
            ControllerError::Solver(SolverError::Diverged {
                residual: 2e6,
                bound: 1e6,
                t,
                state: None,
            }),
            ControllerError::Solver(SolverError::NonFinite {
                stage: "GMRES",
                t,
                state: None,
            }),
            ControllerError::Solver(SolverError::TimeWentBackwards { t, previous: 1.0 }),
            ControllerError::Solver(SolverError::NeedsReset),
            ControllerError::Solver(SolverError::SaddleStart {
                method: StartMethod::Newton,
                cost: 1.0,
                residual: 1e-12,
                min_eigenvalue: -1.0,
                iterations: 3,
            }),
            ControllerError::Planner(PlannerError::TooManySteps { time: t, steps: 9 }),
            ControllerError::Planner(PlannerError::StepSizeUnderflow {
                time: t,
                step: 1e-20,
            }),
            ControllerError::Planner(PlannerError::Jacobian {
                time: t,
                source: CameraError::PointCount {
                    got: 2,
                    min: 3,
                    capacity: 16,
                },
            }),
            ControllerError::Planner(PlannerError::GainCount {
                got: 3,
                expected: 8,
            }),
            ControllerError::TimeWentBackwards { t, previous: 1.0 },
            ControllerError::NonFiniteInput {
                index: 2,
                value: f64::NAN,
            },
        ];
        for e in &errors {
            let message = e.to_string();
            assert_eq!(e.time().is_some(), message.contains("t = "), "{message}");
            if let Some(time) = e.time() {
                assert!(message.contains(&alloc::format!("t = {time}")), "{message}");
            }
        }
        assert_eq!(errors.iter().filter(|e| e.time().is_some()).count(), 7);
    }
}
