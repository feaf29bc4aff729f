//! The models the control loop can run, chosen by name at run time.
//!
//! The loop builds the packed state `X = [p_ec, q_ec, p_ee, q_ee]` from poses and applies
//! `u = [u_c; u_e]`, so it can run any generated model with those states and inputs. The
//! generator lists every such model (`pvfc::kernels::visual_servo_models!`); this module
//! turns that list into [`LoopModel`]s, each able to build a C/GMRES solver behind one
//! object-safe interface, [`LoopSolver`]. A program that takes the model from a
//! configuration file or a foreign caller (the C and Python bindings, the simulator's
//! scenario files) picks it with [`LoopModel::named`] and never names a model type, so a
//! model added to the derivations reaches it after `cargo xtask regen` with no code.
//!
//! A program that knows its model at compile time keeps the monomorphic
//! [`Cgmres`], which is also a [`LoopSolver`]; the boxed form costs
//! one indirect call per update and allocates nothing more after it is built.

use alloc::boxed::Box;
use core::fmt;

use pvfc_kernels::visual_servo::{NU, NX};
use pvfc_kernels::{Domain, OcpModel};

use crate::cgmres::{Cgmres, Settings, SolverError, StartMethod, StartReport, Status};

/// A C/GMRES solver on a model of the loop's state and input layout, whatever the model:
/// the solver's interface with the parameters as a slice (their number is the model's).
/// Each method is the [`Cgmres`] method of the same name.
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
    /// Solves the initial problem at `t0` (see [`Cgmres::initialize`]).
    fn initialize(&mut self, t0: f64, x0: &[f64; NX]) -> Result<StartReport, SolverError>;
    /// One continuation update (see [`Cgmres::update`]); allocates nothing.
    fn update(&mut self, t: f64, x: &[f64; NX]) -> Result<Status, SolverError>;
    /// The input of the last successful update.
    fn u0(&self) -> &[f64; NU];
    /// The whole input sequence of the current iterate.
    fn solution(&self) -> &[[f64; NU]];
    /// Status of the last successful update.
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
    /// Forgets the iterate.
    fn reset(&mut self);
    /// An independent copy, boxed (a trait object cannot be `Clone`).
    fn boxed_clone(&self) -> Box<dyn LoopSolver>;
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

impl<M, const NP: usize> LoopSolver for Cgmres<M, NX, NU, NP>
where
    M: OcpModel<NX, NU, NP> + Clone + fmt::Debug + Send + Sync + 'static,
{
    fn model_name(&self) -> &'static str {
        M::NAME
    }
    fn parameter_names(&self) -> &'static [&'static str] {
        const { &M::PARAMETER_NAMES }
    }
    fn settings(&self) -> &Settings {
        Cgmres::settings(self)
    }
    fn set_start(&mut self, method: StartMethod, accept_saddle: bool) {
        Cgmres::set_start(self, method, accept_saddle);
    }
    fn initialize(&mut self, t0: f64, x0: &[f64; NX]) -> Result<StartReport, SolverError> {
        Cgmres::initialize(self, t0, x0)
    }
    fn update(&mut self, t: f64, x: &[f64; NX]) -> Result<Status, SolverError> {
        Cgmres::update(self, t, x)
    }
    fn u0(&self) -> &[f64; NU] {
        Cgmres::u0(self)
    }
    fn solution(&self) -> &[[f64; NU]] {
        Cgmres::solution(self)
    }
    fn status(&self) -> &Status {
        Cgmres::status(self)
    }
    fn start_report(&self) -> Option<&StartReport> {
        Cgmres::start_report(self)
    }
    fn params(&self) -> &[f64] {
        Cgmres::params(self)
    }
    fn set_params(&mut self, p: &[f64]) -> Result<(), SolverError> {
        Cgmres::set_params(self, parameter_array(M::NAME, p)?)
    }
    fn horizon(&self, t: f64) -> f64 {
        Cgmres::horizon(self, t)
    }
    fn is_initialized(&self) -> bool {
        Cgmres::is_initialized(self)
    }
    fn reset(&mut self) {
        Cgmres::reset(self);
    }
    fn boxed_clone(&self) -> Box<dyn LoopSolver> {
        Box::new(self.clone())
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
    build: BuildSolver,
}

/// How a [`LoopModel`] builds its solver from settings and a slice of parameters.
type BuildSolver = fn(Settings, &[f64]) -> Result<Box<dyn LoopSolver>, SolverError>;

impl fmt::Debug for LoopModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("LoopModel")
            .field("name", &self.name)
            .field("parameter_names", &self.parameter_names)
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

macro_rules! loop_models {
    ($($name:ident => $module:ident :: $ty:ident),* $(,)?) => {
        /// Every model of the generator's list, the paper's first.
        const LOOP_MODELS: &[LoopModel] = &[$(
            LoopModel {
                name: stringify!($name),
                parameter_names: &pvfc_kernels::$module::PARAMETER_NAMES,
                parameter_domains: &pvfc_kernels::$module::PARAMETER_DOMAINS,
                build: build::<pvfc_kernels::$module::$ty, { pvfc_kernels::$module::NP }>,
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
        let names: alloc::vec::Vec<&str> = LoopModel::all().iter().map(|m| m.name).collect();
        assert_eq!(names, ["visual_servo", "visual_servo_depth"]);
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
            "visual_servo, visual_servo_depth"
        );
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
