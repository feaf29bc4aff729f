//! Continuation/GMRES receding-horizon solver (Ohtsuka, Automatica 40(4), 2004).
//!
//! Instead of solving the horizon's optimal control problem from scratch every period,
//! C/GMRES tracks its solution `U(t)` by integrating `dF/dt = -zeta F`, where `F(U, x, t)` is
//! the optimality residual of the discretised problem: one small linear solve (matrix-free
//! GMRES on forward differences, or on exact products by tangent sweeps,
//! [`Settings::products`]) per period instead of a Newton iteration. The solver is
//! generic over any [`pvfc_kernels::OcpModel`], so each model's kernels are inlined.
//!
//! Which input a period applies: each [`Cgmres::update`] at `(t, x)` computes the rate `dU`,
//! advances `U <- U + dU dt`, and the input to hold over `[t, t + dt)` is `u_0` of that
//! updated sequence ([`Cgmres::u0`]), as autogenu does; the very first update applies `u_0`
//! of the initial solution advanced once in the same way.
//!
//! Only the stationary point the continuation starts from is tracked, so the initial solve
//! must find a minimum of the horizon cost, not just a zero of `F`: by default it minimises
//! the cost and then checks the curvature there ([`Settings::start`], [`StartReport`]).
//!
//! Modules, one job each: [`settings`](Settings) (validated configuration), `gmres`
//! (matrix-free GMRES with breakdown handling), `single` and `multiple` (the two shooting
//! discretisations of `F` and their forward-difference Jacobian products; `single` also the
//! cost), `exact` (the exact products and right-hand side by tangent sweeps), `start`
//! (the initial solve and its report), `trust_region` (the minimising start), `newton`
//! (damped Newton-GMRES: the other start, and refining), `lanczos` (the curvature check),
//! `solver` (the [`Cgmres`] type that owns all buffers), `error`, `vector` (GMRES's vector
//! kernels, with summation orders fixed for every CPU target).
//!
//! ```
//! use pvfc_kernels::lq::Lq;
//! use pvfc::cgmres::{Cgmres, Settings};
//!
//! // Double integrator, weights [q1, q2, r, s1, s2]; 1 s horizon, 10 ms period.
//! let mut solver = Cgmres::<Lq, 2, 1, 5>::new(Settings::new(1.0, 0.01), [1.0, 1.0, 0.1, 1.0, 1.0])?;
//! let mut x = [1.0, 0.0];
//! for k in 0..100 {
//!     // Err on divergence or non-finite values; `status.optimality` is the health to log.
//!     let _status = solver.update(k as f64 * 0.01, &x)?;
//!     let u = solver.u0()[0];
//!     x = [x[0] + 0.01 * x[1], x[1] + 0.01 * u]; // the plant, one Euler step
//! }
//! assert!(x[0].abs() < 1.0);
//! # Ok::<(), pvfc::cgmres::SolverError>(())
//! ```

mod buffer;
mod error;
mod exact;
mod gmres;
mod lanczos;
mod multiple;
mod newton;
mod settings;
mod single;
mod solver;
mod start;
mod trust_region;
mod vector;

pub use error::{LargestState, SolverError};
pub use newton::NewtonReport;
pub use settings::{
    JacobianPoint, MAX_WORKSPACE_BYTES, Products, SettingValue, Settings, SettingsError, Shooting,
};
pub(crate) use solver::check_finite;
pub use solver::{Cgmres, Status};
pub use start::{StartMethod, StartReport};
pub(crate) use vector::axpy;
