//! Controllers of the visual motion error system (9) and the camera input (16).
//!
//! * [`PassivityController`]: `u = K x`, default `K = (rho/2) diag(r)^-1` (the control
//!   Lyapunov law of Theorem 1), or any positive diagonal gain.
//! * [`RecedingHorizonController`]: the C/GMRES solver on the generated `visual_servo`
//!   model (SPEC sections 3-4), fed with the packed state `X = [p_ec, q_ec, p_ee, q_ee]`.
//! * [`Reference`]: the desired relative pose, either constant (`g_cd = g_cd_f`, `V_cd = 0`,
//!   the scheme of ref. \[13\]) or planned by the navigation-function [`Planner`].
//! * [`camera_velocity`]: eq. (16), `V_wc = Ad_{g_cd}(u_c - V_cd)`.
//! * [`VisualFeedbackLoop`]: one control period of SPEC section 7 from measured features to
//!   the camera velocity, for any [`ControlLaw`]; the plant is the caller's.

use core::fmt;

use generated::visual_servo::{NP, NU, NX, VisualServo};

use crate::camera::{CameraModel, Features};
use crate::cgmres::{Cgmres, Settings, SolverError, StartReport, StartSettings, Status};
use crate::observer::{Estimate, ObserverError, VisualMotionObserver};
use crate::planner::{Planner, PlannerError, PlannerReport};
use crate::se3::{self, ErrorState, Pose, Twist};

/// Weights of the cost (13)-(14): `q = [q_pc, q_rc, q_pe, q_re]`, `r` the diagonal of `R`
/// (ordered as `u = [u_c; u_e]`, each `[v; w]`) and `rho`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// `[q_pc, q_rc, q_pe, q_re]`.
    pub q: [f64; 4],
    /// Diagonal of `R`.
    pub r: [f64; 12],
    /// Terminal weight `rho`.
    pub rho: f64,
}

impl Weights {
    /// The paper's simulation weights (Section 4).
    pub fn paper_simulation() -> Self {
        Self {
            q: [0.003, 0.001, 0.0003, 0.0001],
            r: [
                0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0,
            ],
            rho: 1.0,
        }
    }

    /// The parameter vector of the generated model, `[q_pc, q_rc, q_pe, q_re, r_1..r_12, rho]`.
    pub fn model_parameters(&self) -> [f64; NP] {
        let mut p = [0.0; NP];
        p[..4].copy_from_slice(&self.q);
        p[4..16].copy_from_slice(&self.r);
        p[16] = self.rho;
        p
    }

    /// Stage cost (13) at the error poses and input, with `phi` on the rotation matrices.
    pub fn stage_cost(&self, g_ec: &Pose, g_ee: &Pose, u: &ErrorState) -> f64 {
        let q = &self.q;
        let mut l = q[0] * g_ec.p.norm_squared()
            + q[1] * g_ec.phi()
            + q[2] * g_ee.p.norm_squared()
            + q[3] * g_ee.phi();
        for (ui, ri) in u.iter().zip(&self.r) {
            l += ri * ui * ui;
        }
        l
    }
}

/// Errors of the controllers and of the control loop.
#[derive(Clone, Debug, PartialEq)]
pub enum ControllerError {
    /// A gain or weight is out of range.
    Parameter {
        /// Field name (with index).
        field: &'static str,
        /// Index within the field (0 for scalars).
        index: usize,
        /// Its value.
        value: f64,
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
}

impl fmt::Display for ControllerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ControllerError::Parameter {
                field,
                index,
                value,
            } => write!(f, "controller: {field}[{index}] = {value} is out of range"),
            ControllerError::Solver(e) => write!(f, "receding-horizon controller: {e}"),
            ControllerError::Observer(e) => write!(f, "{e}"),
            ControllerError::Planner(e) => write!(f, "{e}"),
            ControllerError::NonFiniteInput { index, value } => {
                write!(f, "controller: input u[{index}] = {value} is not finite")
            }
        }
    }
}

impl std::error::Error for ControllerError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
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
    fn input(&mut self, t: f64, estimate: &Estimate) -> Result<ErrorState, ControllerError>;
}

/// Passivity-based law `u = K x` with a positive diagonal `K`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassivityController {
    gain: ErrorState,
}

impl PassivityController {
    /// `K = (rho/2) diag(r)^-1`, the law with which `rho V` is a control Lyapunov function
    /// (Theorem 1), so the receding-horizon and passivity schemes share one set of weights.
    pub fn from_weights(weights: &Weights) -> Result<Self, ControllerError> {
        check_positive("rho", 0, weights.rho)?;
        for (i, &r) in weights.r.iter().enumerate() {
            check_positive("r", i, r)?;
        }
        Ok(Self {
            gain: ErrorState::from_fn(|i, _| 0.5 * weights.rho / weights.r[i]),
        })
    }

    /// Any positive diagonal gain.
    pub fn with_gain(gain: [f64; 12]) -> Result<Self, ControllerError> {
        for (i, &k) in gain.iter().enumerate() {
            check_positive("gain", i, k)?;
        }
        Ok(Self {
            gain: ErrorState::from(gain),
        })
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
    fn input(&mut self, _t: f64, estimate: &Estimate) -> Result<ErrorState, ControllerError> {
        Ok(self.apply(&estimate.x))
    }
}

fn check_positive(field: &'static str, index: usize, value: f64) -> Result<(), ControllerError> {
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

/// The generated prediction model with its dimensions: `X` in R^14, `u` in R^12.
pub type VisualServoSolver = Cgmres<VisualServo, NX, NU, NP>;

/// Receding-horizon law: C/GMRES on the generated visual-motion model. Each call packs
/// `(g_ec, g_ee)` into `X`, advances the continuation by one period and applies `u_0`.
#[derive(Clone, Debug)]
pub struct RecedingHorizonController {
    solver: VisualServoSolver,
    last: Status,
}

impl RecedingHorizonController {
    /// Builds the solver with `settings` (horizon, period, ...) and the cost `weights`.
    pub fn new(settings: Settings, weights: &Weights) -> Result<Self, ControllerError> {
        Ok(Self {
            solver: Cgmres::new(settings, weights.model_parameters())?,
            last: Status::default(),
        })
    }

    /// Health of the last update; `optimality` (`|F|`) must be reported every step.
    pub fn status(&self) -> &Status {
        &self.last
    }

    /// How the horizon problem is first solved ([`StartSettings`]: by default minimising the
    /// cost, with a saddle start an error); applies to the next initial solve, i.e. the
    /// first call or the first after a [`reset`](Self::reset).
    pub fn set_start(&mut self, start: StartSettings) {
        self.solver.set_start(start);
    }

    /// What the initial solve found: the cost `J`, `|F|`, the smallest curvature estimate,
    /// the iterations and whether it is a local minimum (see [`StartReport`]); `None`
    /// before the first call and after a reset.
    pub fn start_report(&self) -> Option<&StartReport> {
        self.solver.start_report()
    }

    /// The underlying solver (for its settings, full input sequence or a refine).
    pub fn solver_mut(&mut self) -> &mut VisualServoSolver {
        &mut self.solver
    }

    /// Forgets the iterate, so the next call re-solves the initial problem.
    pub fn reset(&mut self) {
        self.solver.reset();
    }
}

impl ControlLaw for RecedingHorizonController {
    fn input(&mut self, t: f64, estimate: &Estimate) -> Result<ErrorState, ControllerError> {
        let x = se3::pack_state(&estimate.g_ec, &estimate.g_ee);
        self.last = self.solver.update(t, &x)?;
        let u = ErrorState::from(*self.solver.u0());
        if let Some((index, &value)) = u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ControllerError::NonFiniteInput { index, value });
        }
        Ok(u)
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

/// The desired relative pose `g_cd(t)`.
#[derive(Clone, Debug)]
pub enum Reference {
    /// Constant target `g_cd = g_cd_f`, `V_cd = 0` (the scheme of ref. \[13\]).
    Constant(Pose),
    /// Planned by the navigation function (the proposed scheme).
    Planned(Box<Planner>),
}

impl Reference {
    /// `g_cd` now.
    pub fn pose(&self) -> &Pose {
        match self {
            Reference::Constant(g) => g,
            Reference::Planned(p) => p.pose(),
        }
    }

    /// The planner, if any.
    pub fn planner(&self) -> Option<&Planner> {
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
pub struct StepOutput {
    /// The observer's view of the errors at the start of the period.
    pub estimate: Estimate,
    /// `g_cd` at the start of the period.
    pub g_cd: Pose,
    /// Input `u = [u_c; u_e]` of the error system.
    pub u: ErrorState,
    /// `V_cd` held over the period.
    pub v_cd: Twist,
    /// Camera velocity `V_wc` (eq. (16)) to hold over the period.
    pub v_wc: Twist,
    /// The planner's report at the end of the period (planner mode only).
    pub planner: Option<PlannerReport>,
}

/// One control loop of SPEC section 7 minus the plant: observer, reference and a law.
#[derive(Clone, Debug)]
pub struct VisualFeedbackLoop<L: ControlLaw> {
    camera: CameraModel,
    observer: VisualMotionObserver,
    reference: Reference,
    law: L,
}

impl<L: ControlLaw> VisualFeedbackLoop<L> {
    /// Assembles the loop.
    pub fn new(
        camera: CameraModel,
        observer: VisualMotionObserver,
        reference: Reference,
        law: L,
    ) -> Self {
        Self {
            camera,
            observer,
            reference,
            law,
        }
    }

    /// The observer.
    pub fn observer(&self) -> &VisualMotionObserver {
        &self.observer
    }

    /// The reference.
    pub fn reference(&self) -> &Reference {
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

    /// One period at time `t` with measured features `f`: estimate `x`, compute `u`, move the
    /// reference, form `V_wc` by (16) and propagate the observer over `dt`. The caller
    /// applies `v_wc` to the plant for `dt`.
    pub fn step(&mut self, t: f64, f: &Features, dt: f64) -> Result<StepOutput, ControllerError> {
        let g_cd = *self.reference.pose();
        let estimate = self.observer.estimate_errors(&self.camera, f, &g_cd)?;
        let u = self.law.input(t, &estimate)?;
        let (v_cd, planner) = self.reference.advance(dt)?;
        let (u_c, u_e) = split_input(&u);
        let v_wc = camera_velocity(&g_cd, &u_c, &v_cd);
        self.observer.propagate(&v_wc, &u_e, dt);
        Ok(StepOutput {
            estimate,
            g_cd,
            u,
            v_cd,
            v_wc,
            planner,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_gain_is_half_rho_over_r() {
        let w = Weights::paper_simulation();
        let k = PassivityController::from_weights(&w).unwrap();
        for i in 0..12 {
            assert_eq!(k.gain()[i], 0.5 / w.r[i]);
        }
        let mut bad = w;
        bad.r[7] = 0.0;
        assert_eq!(
            PassivityController::from_weights(&bad),
            Err(ControllerError::Parameter {
                field: "r",
                index: 7,
                value: 0.0
            })
        );
        assert!(PassivityController::with_gain([1.0; 12]).is_ok());
        assert!(PassivityController::with_gain([f64::NAN; 12]).is_err());
    }

    #[test]
    fn start_settings_and_report_reach_the_solver() {
        let mut rhc = RecedingHorizonController::new(
            Settings::new(0.04, 0.002),
            &Weights::paper_simulation(),
        )
        .unwrap();
        assert!(rhc.start_report().is_none());
        let start = StartSettings {
            method: crate::cgmres::StartMethod::Newton,
            accept_saddle: true,
        };
        rhc.set_start(start);
        assert_eq!(rhc.solver_mut().start_settings(), &start);
        let x = se3::pack_state(&Pose::identity(), &Pose::identity());
        let report = rhc.solver_mut().initialize(0.0, &x).unwrap();
        assert_eq!(rhc.start_report(), Some(&report));
        assert_eq!(report.method, crate::cgmres::StartMethod::Newton);
        rhc.reset();
        assert!(rhc.start_report().is_none());
    }

    #[test]
    fn model_parameter_layout() {
        let p = Weights::paper_simulation().model_parameters();
        assert_eq!(p[0], 0.003);
        assert_eq!(p[3], 0.0001);
        assert_eq!(p[4], 0.105);
        assert_eq!(p[15], 300.0);
        assert_eq!(p[16], 1.0);
    }
}
