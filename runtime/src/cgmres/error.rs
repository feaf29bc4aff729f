//! Errors of the C/GMRES solver.

use core::fmt;

use pvfc_kernels::{Num, ParameterError, StateError};

use super::settings::{MAX_WORKSPACE_BYTES, SettingsError};
use super::start::StartMethod;

/// Why a solver could not be built or an update could not produce an input.
///
/// After [`Diverged`](SolverError::Diverged), [`NonFinite`](SolverError::NonFinite),
/// [`InitialSolveFailed`](SolverError::InitialSolveFailed) or
/// [`SaddleStart`](SolverError::SaddleStart) the solver refuses further updates with
/// [`NeedsReset`](SolverError::NeedsReset) until [`reset`](super::Cgmres::reset) is called,
/// so that no poisoned iterate is ever continued silently.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverError {
    /// A setting is out of range.
    InvalidSettings(SettingsError),
    /// The model has a zero state or input dimension, which leaves nothing to solve.
    EmptyModel {
        /// State dimension of the model.
        nx: usize,
        /// Input dimension of the model.
        nu: usize,
    },
    /// A caller-supplied time or state is NaN or infinite. The solver's state is left
    /// untouched.
    NonFiniteInput {
        /// Which argument: `"t"` or `"x"`.
        what: &'static str,
        /// Index of the bad component (0 for a scalar).
        index: usize,
        /// The bad value.
        value: f64,
    },
    /// An argument of a call is out of its range (`refine`'s `tol` or `max_iter`, a slice
    /// of `residual_of` or `jacobian_product` with another number of stages than the
    /// horizon's). The solver's state is left untouched.
    InvalidArgument {
        /// The argument's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// A model parameter (a weight) is outside its domain: not finite, or of a sign the
    /// model's derivation forbids (a negative cost weight, a zero input weight), named by
    /// the model's `PARAMETER_NAMES` ([`OcpModel::check_params`](pvfc_kernels::OcpModel::check_params)).
    /// The solver's parameters are left untouched.
    InvalidParameter(ParameterError),
    /// A slice of parameters for a model chosen at run time
    /// ([`LoopSolver`](crate::loop_model::LoopSolver)) holds another number of values than
    /// the model has parameters. Nothing was built or changed.
    ParameterCount {
        /// The model's name.
        model: &'static str,
        /// How many parameters it has.
        expected: usize,
        /// How many were given.
        given: usize,
    },
    /// A state the model refuses ([`OcpModel::check_state`](pvfc_kernels::OcpModel::check_state)):
    /// a non-finite component or a unit quaternion that is (nearly) zero, named. The
    /// solver's state is left untouched.
    InvalidState(StateError),
    /// An update was asked for at a time before the previous update's. The solver's state
    /// is left untouched.
    TimeWentBackwards {
        /// The time given.
        t: f64,
        /// The previous update's time.
        previous: f64,
    },
    /// The settings' workspace ([`Settings::workspace_bytes`](super::Settings::workspace_bytes))
    /// is above [`MAX_WORKSPACE_BYTES`](super::MAX_WORKSPACE_BYTES); nothing was allocated.
    Workspace {
        /// Horizon steps.
        n: usize,
        /// Krylov dimension of the continuation.
        kmax: usize,
        /// Krylov dimension of the initial solve.
        init_kmax: usize,
        /// The workspace's bytes (`None`: more than a `usize` counts).
        bytes: Option<usize>,
    },
    /// A workspace buffer could not be allocated (settings too large for the machine).
    Allocation {
        /// Bytes of the buffer that failed.
        bytes: usize,
    },
    /// The iteration produced a NaN or infinity.
    NonFinite {
        /// Where it was detected.
        stage: &'static str,
        /// Time of the update.
        t: f64,
        /// The state's largest component (see [`LargestState`]).
        state: Option<LargestState>,
    },
    /// The residual exceeded [`Settings::divergence_bound`](super::Settings::divergence_bound).
    Diverged {
        /// Residual norm reached.
        residual: f64,
        /// The configured bound.
        bound: f64,
        /// Time of the update.
        t: f64,
        /// The state's largest component (see [`LargestState`]).
        state: Option<LargestState>,
    },
    /// The initial solve (either start method) or a refine did not reach its tolerance.
    InitialSolveFailed {
        /// Iterations performed (Newton steps or trust-region trial steps).
        iterations: usize,
        /// Final `|F|`.
        residual: f64,
        /// Requested tolerance.
        tolerance: f64,
        /// True when no step could decrease the residual (Newton's line search) or the
        /// merit (the trust region shrank to nothing), rather than running out of
        /// iterations.
        stalled: bool,
        /// The state's largest component (see [`LargestState`]).
        state: Option<LargestState>,
    },
    /// The initial solve converged, but to a saddle of the discretised cost, not a
    /// minimum: the symmetric part of `F_U` has a clearly negative eigenvalue. The
    /// continuation would track the saddle (and steer the wrong way with a healthy
    /// residual), so the solver stops unless
    /// [`Settings::accept_saddle`](super::Settings::accept_saddle) is set. The
    /// full [`StartReport`](super::StartReport) is available from
    /// [`Cgmres::start_report`](super::Cgmres::start_report).
    SaddleStart {
        /// The start method that converged there.
        method: StartMethod,
        /// Discretised cost `J` at the saddle.
        cost: f64,
        /// `|F|` there.
        residual: f64,
        /// Estimated smallest eigenvalue of the symmetric part of `F_U` (negative).
        min_eigenvalue: f64,
        /// Iterations of the start.
        iterations: usize,
    },
    /// The caller's `stop` ([`Cgmres::update_with_stop`](super::Cgmres::update_with_stop),
    /// [`Cgmres::initialize_with_stop`](super::Cgmres::initialize_with_stop)) asked the
    /// initial solve to end before it had finished. Not a failure of the solve: the solver
    /// is left as [`reset`](super::Cgmres::reset) leaves it (the parameters kept), so the
    /// next update solves the initial problem again.
    Stopped {
        /// Time of the initial solve.
        t: f64,
    },
    /// A previous update failed; call [`reset`](super::Cgmres::reset) first.
    NeedsReset,
}

/// The component of the largest magnitude of the state a solve failed at, which the
/// messages of [`SolverError::NonFinite`], [`SolverError::Diverged`] and
/// [`SolverError::InitialSolveFailed`] name: a state far outside the model's range (a
/// position of 1e20 m, a sensor's glitch) passes the state check, being finite, and fails
/// only in the solve, and this is what says so. Set by the solver's public calls (`None` in
/// an error built elsewhere).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LargestState {
    /// The component's name, e.g. `"p_ec[0]"`.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
}

impl LargestState {
    /// The component of `x` of the largest magnitude (the first of equals), named by
    /// `names`; `None` for an empty state.
    pub fn of<const NX: usize>(x: &[f64; NX], names: &[&'static str; NX]) -> Option<Self> {
        let i = (0..NX).reduce(|best, i| if x[i].abs() > x[best].abs() { i } else { best })?;
        Some(Self {
            name: names[i],
            value: x[i],
        })
    }
}

impl SolverError {
    /// [`NonFinite`](Self::NonFinite) at `stage` of the solve at `t`, its state named later
    /// by [`at_state`](Self::at_state).
    pub(crate) fn non_finite(stage: &'static str, t: f64) -> Self {
        Self::NonFinite {
            stage,
            t,
            state: None,
        }
    }

    /// This error with `state` as the state it failed at, if it is one of the failures
    /// that name it ([`LargestState`]) and has none yet.
    pub(crate) fn at_state(mut self, state: Option<LargestState>) -> Self {
        match &mut self {
            Self::NonFinite { state: s, .. }
            | Self::Diverged { state: s, .. }
            | Self::InitialSolveFailed { state: s, .. }
                if s.is_none() =>
            {
                *s = state;
            }
            _ => {}
        }
        self
    }

    /// The time of the update that failed, where the message states it (`C/GMRES diverged
    /// at t = 0.87: ...`), so that a caller that reports the time itself does not repeat
    /// it. Exhaustive: a new kind of error decides here, beside its message.
    pub fn time(&self) -> Option<f64> {
        match self {
            Self::TimeWentBackwards { t, .. }
            | Self::NonFinite { t, .. }
            | Self::Diverged { t, .. }
            | Self::Stopped { t } => Some(*t),
            Self::InvalidSettings(_)
            | Self::EmptyModel { .. }
            | Self::NonFiniteInput { .. }
            | Self::InvalidArgument { .. }
            | Self::InvalidParameter(_)
            | Self::ParameterCount { .. }
            | Self::InvalidState(_)
            | Self::Workspace { .. }
            | Self::Allocation { .. }
            | Self::InitialSolveFailed { .. }
            | Self::SaddleStart { .. }
            | Self::NeedsReset => None,
        }
    }
}

impl fmt::Display for SolverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidSettings(e) => write!(f, "{e}"),
            Self::EmptyModel { nx, nu } => write!(
                f,
                "C/GMRES needs at least one state and one input, model has NX = {nx}, NU = {nu}"
            ),
            // A scalar input (the time) is named without an index.
            Self::NonFiniteInput {
                what: "t", value, ..
            } => write!(f, "C/GMRES input `t` = {} is not finite", Num(*value)),
            Self::NonFiniteInput { what, index, value } => write!(
                f,
                "C/GMRES input `{what}[{index}]` = {} is not finite",
                Num(*value)
            ),
            Self::InvalidArgument {
                name,
                value,
                requirement,
            } => write!(
                f,
                "C/GMRES argument `{name}` = {}: {requirement}",
                Num(*value)
            ),
            Self::InvalidParameter(e) => write!(f, "C/GMRES {e}"),
            Self::ParameterCount {
                model,
                expected,
                given,
            } => write!(
                f,
                "C/GMRES parameters: {given} values given, the model `{model}` has {expected}, \
                 one per name of its parameter list, in that order"
            ),
            Self::InvalidState(e) => write!(f, "C/GMRES: {e}"),
            Self::TimeWentBackwards { t, previous } => write!(
                f,
                "C/GMRES update at t = {} s is before the previous one at t = {} s",
                Num(*t),
                Num(*previous)
            ),
            Self::Workspace {
                n,
                kmax,
                init_kmax,
                bytes,
            } => {
                write!(
                    f,
                    "invalid C/GMRES settings `n` = {n}, `kmax` = {kmax}, `init_kmax` = \
                     {init_kmax}: the workspace would take "
                )?;
                match bytes {
                    Some(b) => write!(f, "{b} bytes")?,
                    None => f.write_str("more bytes than a usize counts")?,
                }
                write!(
                    f,
                    ", above the limit of {MAX_WORKSPACE_BYTES} bytes (1 GiB, MAX_WORKSPACE_BYTES): reduce n, \
                     or kmax and init_kmax"
                )
            }
            Self::Allocation { bytes } => write!(
                f,
                "C/GMRES workspace: cannot allocate a buffer of {bytes} bytes (reduce n, kmax or init_kmax)"
            ),
            Self::NonFinite { stage, t, state } => {
                write!(
                    f,
                    "C/GMRES produced a non-finite value in {stage} at t = {}",
                    Num(*t)
                )?;
                write_state(f, state)
            }
            Self::Diverged {
                residual,
                bound,
                t,
                state,
            } => {
                write!(
                    f,
                    "C/GMRES diverged at t = {}: residual |F| = {residual:e} exceeds the bound \
                     {bound:e}",
                    Num(*t)
                )?;
                write_state(f, state)
            }
            Self::InitialSolveFailed {
                iterations,
                residual,
                tolerance,
                stalled,
                state,
            } => {
                write!(
                    f,
                    "C/GMRES initial solve did not converge: |F| = {residual:e} after \
                     {iterations} iterations (tolerance {tolerance:e})"
                )?;
                if *stalled {
                    write!(f, "; no step decreased it any further")?;
                }
                write_state(f, state)
            }
            Self::SaddleStart {
                method,
                cost,
                residual,
                min_eigenvalue,
                iterations,
            } => write!(
                f,
                "C/GMRES initial solve ({method}) converged to a saddle of the horizon cost, \
                 not a minimum: J = {cost:e}, |F| = {residual:e}, smallest eigenvalue of the \
                 symmetric part of F_U {min_eigenvalue:e}, after {iterations} iterations; the \
                 continuation would track the saddle (setting accept_saddle runs it anyway)"
            ),
            Self::Stopped { t } => write!(
                f,
                "C/GMRES initial solve at t = {} stopped by its caller before it finished; the \
                 solver is reset, so the next update solves the initial problem again",
                Num(*t)
            ),
            Self::NeedsReset => write!(
                f,
                "C/GMRES solver is in a failed state; call reset() before updating again"
            ),
        }
    }
}

/// The end of a failure's message that names the state's largest component.
fn write_state(f: &mut fmt::Formatter<'_>, state: &Option<LargestState>) -> fmt::Result {
    match state {
        Some(LargestState { name, value }) => write!(
            f,
            "; the state's largest component is {name} = {}",
            Num(*value)
        ),
        None => Ok(()),
    }
}

impl core::error::Error for SolverError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::InvalidSettings(e) => Some(e),
            Self::InvalidState(e) => Some(e),
            Self::InvalidParameter(e) => Some(e),
            _ => None,
        }
    }
}

impl From<SettingsError> for SolverError {
    fn from(e: SettingsError) -> Self {
        Self::InvalidSettings(e)
    }
}

impl From<ParameterError> for SolverError {
    fn from(e: ParameterError) -> Self {
        Self::InvalidParameter(e)
    }
}

impl From<StateError> for SolverError {
    fn from(e: StateError) -> Self {
        Self::InvalidState(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_largest_component_is_the_first_of_the_largest_magnitude() {
        let names = ["a", "b", "c", "d"];
        let of = |x: [f64; 4]| LargestState::of(&x, &names).map(|l| (l.name, l.value));
        assert_eq!(of([1.0, -3.0, 2.0, 3.0]), Some(("b", -3.0)));
        assert_eq!(of([0.0; 4]), Some(("a", 0.0)));
        assert_eq!(LargestState::of(&[], &[]), None);
        // Named only by the failures caused at a state, and only once.
        let e = SolverError::NeedsReset.at_state(of_state());
        assert_eq!(e, SolverError::NeedsReset);
        let first = Some(LargestState {
            name: "a",
            value: 1.0,
        });
        let e = SolverError::Diverged {
            residual: 2.0,
            bound: 1.0,
            t: 0.5,
            state: None,
        }
        .at_state(first)
        .at_state(of_state());
        assert!(matches!(e, SolverError::Diverged { state, .. } if state == first));
    }

    fn of_state() -> Option<LargestState> {
        Some(LargestState {
            name: "z",
            value: 9.0,
        })
    }
}
