//! The models the control loop can run, chosen by name at run time.
//!
//! The loop builds the packed state `X = [p_ec, q_ec, p_ee, q_ee]` from poses and applies
//! `u = [u_c; u_e]`, so it can run any generated model whose state begins with those 14
//! values and whose input is that `u`. The generator lists every such model
//! (`pvfc::kernels::visual_servo_models!`); this module turns that list into
//! [`LoopModel`]s, each able to build a C/GMRES solver behind one object-safe interface,
//! [`LoopSolver`]. A program that takes the model from a configuration file or a foreign
//! caller (the C and Python bindings, the simulator's scenario files) picks it with
//! [`LoopModel::named`] and never names a model type, so a model added to the derivations
//! reaches it after `cargo xtask regen` with no code.
//!
//! # States the loop does not measure
//!
//! A model may append `k > 0` states after the loop's 14 (the integral of the position
//! error in `visual_servo_integral`, for integral action). Nothing measures them, so the
//! law keeps them itself: [`Augmented`] wraps the solver on the whole state, hands it the
//! measured 14 values followed by its own `k`, and between updates advances those `k` by
//! the model's generated rate `f` (its last `k` components) with the input it applied held,
//! one explicit Euler step over the elapsed time. That is the solver's own prediction of
//! the first stage (its forward sweep is `x_{i+1} = x_i + f(x_i, u_i) dtau`), so the law
//! keeps them exactly as the plan it optimised assumed; no dynamics are written by hand,
//! and a change of the model's rate reaches the loop on regeneration. They start at zero
//! unless the caller sets them ([`LoopSolver::set_extra_state`]) and return to zero on
//! [`reset`](LoopSolver::reset).
//!
//! A model that inserts a state block before the loop's, or changes the input, is not
//! listed: the loop would measure or apply the wrong values, and running it needs code that
//! builds its state.
//!
//! A program that knows its model at compile time keeps the monomorphic
//! [`Cgmres`] (or [`Augmented`]), which is also a [`LoopSolver`]; the boxed form costs
//! one indirect call per update and allocates nothing more after it is built.

use alloc::boxed::Box;
use core::fmt;

use pvfc_kernels::visual_servo::{NU, NX};
use pvfc_kernels::{Domain, OcpModel};

use crate::cgmres::{
    Cgmres, Settings, SolverError, StartMethod, StartReport, Status, axpy, check_finite,
};

/// A C/GMRES solver on a model of the loop's state and input layout, whatever the model:
/// the solver's interface with the parameters as a slice (their number is the model's).
/// Each method is the [`Cgmres`] method of the same name; `x` is always the loop's 14
/// measured states (see [`extra_state`](Self::extra_state) for a model of more).
pub trait LoopSolver: Send + Sync + fmt::Debug {
    /// The model's name in the derivations (`"visual_servo"`, ...).
    fn model_name(&self) -> &'static str;
    /// The names of the model's parameters, one per scalar, in the order of
    /// [`params`](Self::params).
    fn parameter_names(&self) -> &'static [&'static str];
    /// The settings the solver was built with.
    fn settings(&self) -> &Settings;
    /// How the next initial solve is done (see [`Cgmres::set_start`]).
    fn set_start(&mut self, method: StartMethod, accept_saddle: bool);
    /// Solves the initial problem at `t0` (see [`Cgmres::initialize`]), with the extra
    /// states at their current value.
    fn initialize(&mut self, t0: f64, x0: &[f64; NX]) -> Result<StartReport, SolverError> {
        self.initialize_with_stop(t0, x0, &|| false)
    }
    /// [`initialize`](Self::initialize), ending early with [`SolverError::Stopped`] once
    /// `stop` returns `true` (see [`Cgmres::initialize_with_stop`]); the extra states are
    /// then kept as they were.
    fn initialize_with_stop(
        &mut self,
        t0: f64,
        x0: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<StartReport, SolverError>;
    /// One continuation update (see [`Cgmres::update`]); allocates nothing. A time that is
    /// not finite or before the previous update's, or a state the model refuses, is an
    /// error that changes nothing (the extra states included).
    fn update(&mut self, t: f64, x: &[f64; NX]) -> Result<Status, SolverError> {
        self.update_with_stop(t, x, &|| false)
    }
    /// [`update`](Self::update), its initial solve (if it runs one) asking `stop` (see
    /// [`Cgmres::update_with_stop`]).
    fn update_with_stop(
        &mut self,
        t: f64,
        x: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<Status, SolverError>;
    /// The input of the last successful update.
    fn u0(&self) -> &[f64; NU];
    /// The whole input sequence of the current iterate.
    fn solution(&self) -> &[[f64; NU]];
    /// Writes to `out` (`N + 1` states) the loop's 14 states of the trajectory the current
    /// input sequence predicts from the measured `x` at `t` (see
    /// [`Cgmres::predicted_states`]; a model's extra states are advanced to `t` as an update
    /// would advance them, and left out). Another length of `out` is
    /// [`SolverError::InvalidArgument`]; that and a refused `t` or `x` write nothing.
    fn predicted_states(
        &mut self,
        t: f64,
        x: &[f64; NX],
        out: &mut [[f64; NX]],
    ) -> Result<(), SolverError>;
    /// Sets the input sequence later initial solves start from (see
    /// [`Cgmres::set_initial_guess`]: one input for every stage, or one per stage).
    fn set_initial_guess(&mut self, u: &[[f64; NU]]) -> Result<(), SolverError>;
    /// The input sequence initial solves start from (see [`Cgmres::initial_guess`]).
    fn initial_guess(&self) -> &[[f64; NU]];
    /// Status of the last successful update. Before the first (and after a reset) it is
    /// all zero, `optimality` 0 included, which is no solve's: ask
    /// [`is_initialized`](Self::is_initialized) first.
    fn status(&self) -> &Status;
    /// What the last initial solve found.
    fn start_report(&self) -> Option<&StartReport>;
    /// The model's parameters, in the order of [`parameter_names`](Self::parameter_names).
    fn params(&self) -> &[f64];
    /// Changes the parameters between updates. A slice of another length than the model's
    /// parameters is [`SolverError::ParameterCount`]; a value outside its domain is
    /// [`SolverError::InvalidParameter`]; either leaves the old parameters.
    fn set_params(&mut self, p: &[f64]) -> Result<(), SolverError>;
    /// The horizon length `T(t)`.
    fn horizon(&self, t: f64) -> f64;
    /// Whether an initial solution exists and updates continue from it.
    fn is_initialized(&self) -> bool;
    /// Forgets the iterate (and sets the extra states to zero).
    fn reset(&mut self);
    /// An independent copy, boxed (a trait object cannot be `Clone`).
    fn boxed_clone(&self) -> Box<dyn LoopSolver>;
    /// The model's states after the loop's 14, which the solver keeps itself (see the
    /// [module documentation](self)), as of the last update: empty for a model of the
    /// loop's states.
    fn extra_state(&self) -> &[f64] {
        &[]
    }
    /// Sets the extra states (one value each, finite), from which the next update advances
    /// them. A slice of another length is [`SolverError::InvalidArgument`], a non-finite
    /// value [`SolverError::NonFiniteInput`]; either leaves them as they were.
    fn set_extra_state(&mut self, z: &[f64]) -> Result<(), SolverError> {
        check_extra_state(0, z)
    }
}

/// Refuses extra states of another length than `expected` or with a non-finite value.
fn check_extra_state(expected: usize, z: &[f64]) -> Result<(), SolverError> {
    if z.len() != expected {
        return Err(SolverError::InvalidArgument {
            name: "extra_state (its length)",
            value: z.len() as f64,
            requirement: "must hold one value per state of the model after the loop's 14 \
                          measured ones",
        });
    }
    check_finite("extra_state", z)
}

/// Refuses a buffer for a predicted trajectory of another length than `n + 1` states.
fn check_prediction_length(n: usize, len: usize) -> Result<(), SolverError> {
    if len == n + 1 {
        Ok(())
    } else {
        Err(SolverError::InvalidArgument {
            name: "out (its states)",
            value: len as f64,
            requirement: "must hold N + 1 states, one per point of the horizon (Settings::n + 1)",
        })
    }
}

/// The parameters of a slice as the model's array, or the error naming both lengths.
fn parameter_array<'a, const NP: usize>(
    model: &'static str,
    p: &'a [f64],
) -> Result<&'a [f64; NP], SolverError> {
    p.try_into().map_err(|_| SolverError::ParameterCount {
        model,
        expected: NP,
        given: p.len(),
    })
}

/// The [`LoopSolver`] methods that are the solver's own on either form, given `$inner`, a
/// path to the function that gives the [`Cgmres`] (`&self` to `&Cgmres`) and `$inner_mut`
/// its mutable twin.
macro_rules! solver_methods {
    ($inner:path, $inner_mut:path) => {
        fn model_name(&self) -> &'static str {
            M::NAME
        }
        fn parameter_names(&self) -> &'static [&'static str] {
            const { &M::PARAMETER_NAMES }
        }
        fn settings(&self) -> &Settings {
            $inner(self).settings()
        }
        fn set_start(&mut self, method: StartMethod, accept_saddle: bool) {
            $inner_mut(self).set_start(method, accept_saddle);
        }
        fn u0(&self) -> &[f64; NU] {
            $inner(self).u0()
        }
        fn solution(&self) -> &[[f64; NU]] {
            $inner(self).solution()
        }
        fn set_initial_guess(&mut self, u: &[[f64; NU]]) -> Result<(), SolverError> {
            $inner_mut(self).set_initial_guess(u)
        }
        fn initial_guess(&self) -> &[[f64; NU]] {
            $inner(self).initial_guess()
        }
        fn status(&self) -> &Status {
            $inner(self).status()
        }
        fn start_report(&self) -> Option<&StartReport> {
            $inner(self).start_report()
        }
        fn params(&self) -> &[f64] {
            $inner(self).params()
        }
        fn set_params(&mut self, p: &[f64]) -> Result<(), SolverError> {
            $inner_mut(self).set_params(parameter_array(M::NAME, p)?)
        }
        fn horizon(&self, t: f64) -> f64 {
            $inner(self).horizon(t)
        }
        fn is_initialized(&self) -> bool {
            $inner(self).is_initialized()
        }
        fn boxed_clone(&self) -> Box<dyn LoopSolver> {
            Box::new(self.clone())
        }
    };
}

impl<M, const NP: usize> LoopSolver for Cgmres<M, NX, NU, NP>
where
    M: OcpModel<NX, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    solver_methods!(core::convert::identity, core::convert::identity);

    fn initialize_with_stop(
        &mut self,
        t0: f64,
        x0: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<StartReport, SolverError> {
        Cgmres::initialize_with_stop(self, t0, x0, stop)
    }
    fn update_with_stop(
        &mut self,
        t: f64,
        x: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<Status, SolverError> {
        Cgmres::update_with_stop(self, t, x, stop)
    }
    fn reset(&mut self) {
        Cgmres::reset(self);
    }
    fn predicted_states(
        &mut self,
        t: f64,
        x: &[f64; NX],
        out: &mut [[f64; NX]],
    ) -> Result<(), SolverError> {
        check_prediction_length(self.settings().n, out.len())?;
        out.copy_from_slice(Cgmres::predicted_states(self, t, x)?);
        Ok(())
    }
}

/// The solver on a model whose state is the loop's 14 measured values followed by
/// `NXF - 14` it keeps itself (see the [module documentation](self)): a [`LoopSolver`]
/// like [`Cgmres`] on a model of the loop's states, so that the law, the simulator and the
/// bindings run such a model by name.
#[derive(Debug, Clone)]
pub struct Augmented<M, const NXF: usize, const NP: usize> {
    solver: Cgmres<M, NXF, NU, NP>,
    /// The model's state of the last initial solve or update: the measured values given
    /// then and the extra states now (zero after construction and reset).
    x: [f64; NXF],
    /// The time of the last initial solve or update and the input it made available,
    /// which the extra states are advanced with to the next update; `None` before the
    /// first.
    held: Option<(f64, [f64; NU])>,
}

impl<M, const NXF: usize, const NP: usize> Augmented<M, NXF, NP>
where
    M: OcpModel<NXF, NU, NP>,
{
    /// Validates the settings and parameters and builds the solver, with the extra states
    /// at zero. A model of no more states than the loop's does not compile.
    pub fn new(settings: Settings, p: [f64; NP]) -> Result<Self, SolverError> {
        const { assert!(NXF > NX, "an augmented model has states after the loop's") };
        Ok(Self {
            solver: Cgmres::new(settings, p)?,
            x: [0.0; NXF],
            held: None,
        })
    }

    /// The solver on the whole state.
    pub fn solver(&self) -> &Cgmres<M, NXF, NU, NP> {
        &self.solver
    }

    fn solver_mut(&mut self) -> &mut Cgmres<M, NXF, NU, NP> {
        &mut self.solver
    }

    /// The model's whole state at the last initial solve or update: the measured values
    /// then, followed by the extra states now.
    pub fn state(&self) -> &[f64; NXF] {
        &self.x
    }

    /// The model's state at `t` from the measured `x`: the extra states advanced from the
    /// last update by one Euler step of the model's rate with the input then made
    /// available, held over `t - t_prev` (the solver's own prediction of its first stage).
    /// A refused `t` gives a state the solver then refuses or never sees.
    fn state_at(&self, t: f64, x: &[f64; NX]) -> [f64; NXF] {
        let mut full = self.x;
        if let Some((t_prev, u)) = &self.held {
            let mut rate = [0.0; NXF];
            M::f(&self.x, u, self.solver.params(), &mut rate);
            axpy(t - t_prev, &rate[NX..], &mut full[NX..]);
        }
        full[..NX].copy_from_slice(x);
        full
    }

    /// Keeps the state the solver accepted at `t` and the input it made available.
    fn adopt(&mut self, t: f64, full: [f64; NXF]) {
        self.x = full;
        self.held = Some((t, *self.solver.u0()));
    }
}

impl<M, const NXF: usize, const NP: usize> LoopSolver for Augmented<M, NXF, NP>
where
    M: OcpModel<NXF, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    solver_methods!(Self::solver, Self::solver_mut);

    fn initialize_with_stop(
        &mut self,
        t0: f64,
        x0: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<StartReport, SolverError> {
        let mut full = self.x;
        full[..NX].copy_from_slice(x0);
        let report = self.solver.initialize_with_stop(t0, &full, stop)?;
        self.adopt(t0, full);
        Ok(report)
    }
    fn update_with_stop(
        &mut self,
        t: f64,
        x: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<Status, SolverError> {
        // The solver checks the time and the whole state before it changes anything, and
        // nothing here changes before it accepts them.
        let full = self.state_at(t, x);
        let status = self.solver.update_with_stop(t, &full, stop)?;
        self.adopt(t, full);
        Ok(status)
    }
    fn reset(&mut self) {
        self.solver.reset();
        self.x = [0.0; NXF];
        self.held = None;
    }
    fn predicted_states(
        &mut self,
        t: f64,
        x: &[f64; NX],
        out: &mut [[f64; NX]],
    ) -> Result<(), SolverError> {
        check_prediction_length(self.solver.settings().n, out.len())?;
        let full = self.state_at(t, x);
        let states = self.solver.predicted_states(t, &full)?;
        for (o, s) in out.iter_mut().zip(states) {
            o.copy_from_slice(&s[..NX]);
        }
        Ok(())
    }
    fn extra_state(&self) -> &[f64] {
        &self.x[NX..]
    }
    fn set_extra_state(&mut self, z: &[f64]) -> Result<(), SolverError> {
        check_extra_state(NXF - NX, z)?;
        self.x[NX..].copy_from_slice(z);
        Ok(())
    }
}

impl Clone for Box<dyn LoopSolver> {
    fn clone(&self) -> Self {
        self.boxed_clone()
    }
}

/// A model the control loop can run: its name, its parameters, and how to build a solver
/// on it.
pub struct LoopModel {
    /// The model's name in the derivations, which configuration files and bindings give.
    pub name: &'static str,
    /// The names of its parameters, one per scalar (`"r[0]"` for a block's first).
    pub parameter_names: &'static [&'static str],
    /// The values each parameter may take, in the same order.
    pub parameter_domains: &'static [Domain],
    /// Each parameter's value when a configuration omits it, in the same order; `None` for
    /// one every caller must give.
    pub parameter_defaults: &'static [Option<f64>],
    /// The names of its states after the loop's 14, which its solver keeps itself
    /// ([`LoopSolver::extra_state`]; empty for a model of the loop's states).
    pub extra_state_names: &'static [&'static str],
    build: BuildSolver,
    /// All its states (the loop's and the extra ones) and its stored Hessian nonzeros per
    /// stage ([`OcpModel::NH`]): what, with the settings, sizes its solver's workspace.
    states: usize,
    hessian_nonzeros: usize,
}

/// How a [`LoopModel`] builds its solver from settings and a slice of parameters.
type BuildSolver = fn(Settings, &[f64]) -> Result<Box<dyn LoopSolver>, SolverError>;

impl fmt::Debug for LoopModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LoopModel")
            .field("name", &self.name)
            .field("parameter_names", &self.parameter_names)
            .field("extra_state_names", &self.extra_state_names)
            .finish_non_exhaustive()
    }
}

/// Builds the solver of model `M` from a slice of parameters.
fn build<M, const NP: usize>(
    settings: Settings,
    p: &[f64],
) -> Result<Box<dyn LoopSolver>, SolverError>
where
    M: OcpModel<NX, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    let p = parameter_array::<NP>(M::NAME, p)?;
    Ok(Box::new(Cgmres::<M, NX, NU, NP>::new(settings, *p)?))
}

/// Builds the [`Augmented`] solver of model `M`, of `NXF` states, from a slice of
/// parameters.
fn build_augmented<M, const NXF: usize, const NP: usize>(
    settings: Settings,
    p: &[f64],
) -> Result<Box<dyn LoopSolver>, SolverError>
where
    M: OcpModel<NXF, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    let p = parameter_array::<NP>(M::NAME, p)?;
    Ok(Box::new(Augmented::<M, NXF, NP>::new(settings, *p)?))
}

/// The builder of a listed model: [`build`] for one of the loop's states (`0` extra),
/// [`build_augmented`] for one of more.
macro_rules! builder {
    ($module:ident :: $ty:ident [0]) => {
        build::<pvfc_kernels::$module::$ty, { pvfc_kernels::$module::NP }>
    };
    ($module:ident :: $ty:ident [$extra:literal]) => {
        build_augmented::<
            pvfc_kernels::$module::$ty,
            { pvfc_kernels::$module::NX },
            { pvfc_kernels::$module::NP },
        >
    };
}

// The count is taken as a token tree, not a literal: a forwarded `literal` fragment is
// opaque, and `builder!` could not tell `0` from another count.
macro_rules! loop_models {
    ($($name:ident => $module:ident :: $ty:ident [$extra:tt]),* $(,)?) => {
        /// Every model of the generator's list, the paper's first.
        const LOOP_MODELS: &[LoopModel] = &[$(
            LoopModel {
                name: stringify!($name),
                parameter_names: &pvfc_kernels::$module::PARAMETER_NAMES,
                parameter_domains: &pvfc_kernels::$module::PARAMETER_DOMAINS,
                parameter_defaults: &pvfc_kernels::$module::PARAMETER_DEFAULTS,
                extra_state_names: pvfc_kernels::$module::STATE_NAMES
                    .as_slice()
                    .split_at(NX)
                    .1,
                build: builder!($module :: $ty [$extra]),
                states: pvfc_kernels::$module::NX,
                hessian_nonzeros: <pvfc_kernels::$module::$ty as OcpModel<
                    { pvfc_kernels::$module::NX },
                    { pvfc_kernels::$module::NU },
                    { pvfc_kernels::$module::NP },
                >>::NH,
            },
        )*];
    };
}

pvfc_kernels::visual_servo_models!(loop_models);

impl LoopModel {
    /// Every model the loop can run, the paper's (`visual_servo`) first.
    pub fn all() -> &'static [LoopModel] {
        LOOP_MODELS
    }

    /// The model of that name, if the loop can run it.
    pub fn named(name: &str) -> Option<&'static LoopModel> {
        LOOP_MODELS.iter().find(|m| m.name == name)
    }

    /// The paper's model, `visual_servo`.
    pub fn paper() -> &'static LoopModel {
        &LOOP_MODELS[0]
    }

    /// The number of its parameters.
    pub fn parameter_count(&self) -> usize {
        self.parameter_names.len()
    }

    /// The bytes its solver with `settings` allocates
    /// ([`Settings::workspace_bytes`](crate::cgmres::Settings::workspace_bytes) on its
    /// dimensions): [`solver`](Self::solver) refuses settings above
    /// [`MAX_WORKSPACE_BYTES`](crate::cgmres::MAX_WORKSPACE_BYTES).
    pub fn workspace_bytes(&self, settings: &Settings) -> Option<usize> {
        settings.workspace_bytes(self.states, NU, self.hessian_nonzeros)
    }

    /// Validates the settings and the parameters (one per
    /// [`parameter_names`](Self::parameter_names) entry, each in its domain) and builds a
    /// solver with every buffer it will use.
    pub fn solver(
        &self,
        settings: Settings,
        params: &[f64],
    ) -> Result<Box<dyn LoopSolver>, SolverError> {
        (self.build)(settings, params)
    }

    /// A name given for a model, as an error message shows it: quoted and escaped, so that
    /// a newline or a quote stays inside the one line, and cut after 64 characters with
    /// its length, so that the reason and the list of names follow a name of any length.
    pub fn shown_name(name: &str) -> impl fmt::Display + '_ {
        /// The characters of a name the message shows.
        const SHOWN: usize = 64;
        struct Shown<'a>(&'a str);
        impl fmt::Display for Shown<'_> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                let name = self.0;
                match name.char_indices().nth(SHOWN) {
                    Some((cut, _)) => write!(
                        f,
                        "{:?}... ({} characters)",
                        &name[..cut],
                        name.chars().count()
                    ),
                    None => write!(f, "{name:?}"),
                }
            }
        }
        Shown(name)
    }

    /// The names of every model, for an error that lists the choices (`"visual_servo,
    /// visual_servo_depth"`).
    pub fn names() -> impl fmt::Display {
        struct Names;
        impl fmt::Display for Names {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                for (i, m) in LOOP_MODELS.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    f.write_str(m.name)?;
                }
                Ok(())
            }
        }
        Names
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pvfc_kernels::visual_servo::{self, VisualServo};
    use pvfc_kernels::visual_servo_depth::{self, VisualServoDepth};

    #[test]
    fn the_list_is_the_generators_with_the_papers_first() {
        // The shipped models in their order, the paper's first, each name once; a model
        // added to the derivations joins the list without an edit here (the generator's
        // own test checks which layouts are listed).
        let names: alloc::vec::Vec<&str> = LoopModel::all().iter().map(|m| m.name).collect();
        let shipped = [
            "visual_servo",
            "visual_servo_depth",
            "visual_servo_integral",
        ];
        let positions = shipped.map(|s| names.iter().position(|n| *n == s));
        assert_eq!(positions[0], Some(0), "{names:?}");
        assert!(
            positions.is_sorted() && positions.iter().all(Option::is_some),
            "{names:?}"
        );
        for (i, n) in names.iter().enumerate() {
            assert!(!names[..i].contains(n), "{n} twice in {names:?}");
            assert_eq!(LoopModel::named(n).map(|m| m.name), Some(*n));
        }
        assert_eq!(LoopModel::paper().name, VisualServo::NAME);
        let depth = LoopModel::named("visual_servo_depth").unwrap();
        assert_eq!(depth.parameter_count(), visual_servo_depth::NP);
        assert_eq!(depth.parameter_names, VisualServoDepth::PARAMETER_NAMES);
        assert!(LoopModel::named("lq").is_none(), "lq has another state");
        assert_eq!(
            alloc::format!("{}", LoopModel::shown_name("a\nb\"")),
            "\"a\\nb\\\"\""
        );
        let long = "x".repeat(100);
        let shown = alloc::format!("{}", LoopModel::shown_name(&long));
        assert_eq!(
            shown,
            alloc::format!("{:?}... (100 characters)", &long[..64])
        );
        assert_eq!(
            alloc::format!("{}", LoopModel::names()),
            names.join(", "),
            "the list as messages show it"
        );
        assert!(depth.extra_state_names.is_empty());
        let integral = LoopModel::named("visual_servo_integral").unwrap();
        assert_eq!(integral.extra_state_names, ["z[0]", "z[1]", "z[2]"]);
    }

    #[test]
    fn a_slice_of_another_length_is_refused_by_name_and_count() {
        let settings = Settings::new(0.04, 0.002);
        let p = [1.0; visual_servo::NP + 1];
        let e = LoopModel::paper().solver(settings, &p).unwrap_err();
        assert_eq!(
            e,
            SolverError::ParameterCount {
                model: "visual_servo",
                expected: visual_servo::NP,
                given: visual_servo::NP + 1,
            }
        );
        let mut s = LoopModel::paper()
            .solver(settings, &[1.0; visual_servo::NP])
            .unwrap();
        let before = s.params().to_vec();
        assert!(matches!(
            s.set_params(&[2.0; 3]),
            Err(SolverError::ParameterCount { given: 3, .. })
        ));
        assert_eq!(
            s.params(),
            &before[..],
            "a refused change keeps the old values"
        );
    }
}
