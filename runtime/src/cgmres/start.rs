//! The initial solution of the horizon problem, and the check that it is a minimum.
//!
//! The continuation only tracks the stationary point it starts from. On a long fixed
//! horizon the discretised cost has saddles as well as minima, and the damped Newton
//! solve of `F = 0` from `U = 0` can end at one with a tiny residual: the loop then
//! follows the saddle branch, with a healthy residual, and steers the plant the wrong way.
//! So the default start minimises the cost (trust-region Newton-CG, `trust_region`),
//! and every start, whichever method found it, ends with a curvature check (Lanczos on the
//! central-difference `F_U`, `lanczos`) whose verdict is reported and, for a saddle, turned
//! into an error unless the caller accepts it.

use alloc::vec::Vec;
use core::fmt;

use pvfc_kernels::OcpModel;

use super::buffer::filled;
use super::error::SolverError;
use super::gmres::Gmres;
use super::lanczos::{Curvature, Lanczos, LanczosEnd};
use super::newton::{self, Problem};
use super::single::{CentralDifference, merit, residual};
use super::solver::Workspace;
use super::trust_region::{self, CgWork};
use super::vector::norm;

/// An eigenvalue of the symmetric part of `F_U` counts as negative only below
/// `-CURVATURE_RTOL` times the largest one in magnitude. About `sqrt(eps)`: the relative
/// accuracy of a forward-difference product at its best step, which bounds the error of the
/// central differences used here (their error is smaller), so that a minimum with flat
/// directions (an eigenvalue zero to rounding) is not reported as a saddle, while the
/// saddle this check exists for (about `-1e-4` relative) is far beyond it.
const CURVATURE_RTOL: f64 = 1.5e-8;

/// Negative-curvature escapes the minimising start attempts (each followed by a new
/// trust-region solve) before it reports a saddle. One suffices in the cases tested; more
/// only guard against a second saddle on the way down.
const MAX_ESCAPES: usize = 3;

/// How the initial problem `F(U, x(t0), t0) = 0` is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum StartMethod {
    /// Minimise the discretised cost `J(U) = sum_i l(x_i, u_i) dtau + F(x_N)` by a
    /// trust-region Newton-CG (Steihaug-Toint), which follows directions of negative
    /// curvature and so never settles at a saddle it can move away from; if the curvature
    /// check still finds one (the iteration started on it), it steps along the negative
    /// curvature and minimises again. The default.
    #[default]
    Minimize,
    /// Damped Newton-GMRES on `|F|` (with the line search set by
    /// [`Settings::newton_line_search`](super::Settings::newton_line_search)): finds the
    /// stationary point nearest in the Newton sense, which on long fixed horizons can be a
    /// saddle (the curvature check then reports it).
    Newton,
}

impl fmt::Display for StartMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Minimize => "trust-region minimisation",
            Self::Newton => "damped Newton",
        })
    }
}

/// What the initial solve found: the cost and residual there, and whether it is a local
/// minimum of the discretised cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartReport {
    /// The method that produced it.
    pub method: StartMethod,
    /// Horizon length `T` of the initial problem (0 at the start of a growing horizon).
    pub horizon: f64,
    /// The discretised cost `J = sum_i l(x_i, u_i) dtau + F(x_N)` at the solution, from the
    /// model's stage and terminal cost kernels (`F(x_0)` for a zero horizon).
    pub cost: f64,
    /// `|F|` at the solution.
    pub residual: f64,
    /// Estimate of the smallest eigenvalue of the symmetric part of `F_U` (the Hessian of
    /// the cost divided by `dtau`; at a zero horizon that of the stage Hamiltonians): the
    /// smallest Rayleigh-Ritz value on a Krylov space of `lanczos_steps` directions, an
    /// upper bound that is exact when that space is the whole input space.
    pub min_eigenvalue: f64,
    /// Largest Ritz value in magnitude: the curvature scale the tolerance is relative to.
    pub max_abs_eigenvalue: f64,
    /// `min_eigenvalue` below `-curvature_tolerance` means a saddle.
    pub curvature_tolerance: f64,
    /// Whether the solution is a local minimum: no eigenvalue clearly negative.
    pub is_minimum: bool,
    /// Iterations of the method: Newton steps, or trust-region trial steps, over all
    /// minimisations when a saddle was escaped.
    pub iterations: usize,
    /// Newton steps the line search shortened, or trust-region steps rejected.
    pub damped_steps: usize,
    /// Inner Krylov iterations (Jacobian or Hessian products): GMRES for Newton, conjugate
    /// gradients for the trust region.
    pub inner_iterations: usize,
    /// Krylov directions of the curvature check.
    pub lanczos_steps: usize,
    /// Steps along negative curvature out of a saddle (minimising start only).
    pub saddle_escapes: usize,
}

impl StartReport {
    /// The error for a start that is not a minimum.
    pub(crate) fn saddle_error(&self) -> SolverError {
        SolverError::SaddleStart {
            method: self.method,
            cost: self.cost,
            residual: self.residual,
            min_eigenvalue: self.min_eigenvalue,
            iterations: self.iterations,
        }
    }
}

/// Buffers of the initial solve beyond the shared workspace, allocated with the solver.
#[derive(Debug, Clone)]
pub(crate) struct StartWork<const NU: usize> {
    cg: CgWork,
    lanczos: Lanczos,
    f_minus: Vec<[f64; NU]>,
    ritz: Vec<f64>,
}

impl<const NU: usize> StartWork<NU> {
    /// For `n` stages and curvature checks of up to `kmax` directions.
    pub(crate) fn new(n: usize, kmax: usize) -> Result<Self, SolverError> {
        // The Lanczos basis, the largest buffer here, first: an allocation that fails
        // should fail before the smaller ones have been zeroed.
        let lanczos = Lanczos::new(n * NU, kmax)?;
        Ok(Self {
            lanczos,
            cg: CgWork::new(n * NU)?,
            f_minus: filled(n, [0.0; NU])?,
            ritz: filled(n * NU, 0.0)?,
        })
    }
}

/// Solves the initial problem from the given `u` by `method`, checks the curvature there
/// and reports. `u` holds the last accepted iterate on return (also on error), and `w.xs`
/// its predicted states.
pub(crate) fn solve<M, const NX: usize, const NU: usize, const NP: usize>(
    prob: &Problem<'_, NX, NP>,
    method: StartMethod,
    u: &mut Vec<[f64; NU]>,
    w: &mut Workspace<NX, NU>,
    gmres: &mut Gmres,
    sw: &mut StartWork<NU>,
) -> Result<StartReport, SolverError>
where
    M: OcpModel<NX, NU, NP>,
{
    let (mut iterations, mut damped_steps, mut inner_iterations, mut saddle_escapes) = (0, 0, 0, 0);
    let curv = match method {
        StartMethod::Newton => {
            let rep = newton::solve::<M, NX, NU, NP>(prob, u, w, gmres)?;
            (iterations, damped_steps, inner_iterations) =
                (rep.iterations, rep.damped_steps, rep.gmres_iterations);
            curvature::<M, NX, NU, NP>(prob, u, w, sw)?
        }
        StartMethod::Minimize => loop {
            let rep = trust_region::solve::<M, NX, NU, NP>(prob, u, w, &mut sw.cg)?;
            iterations += rep.iterations;
            damped_steps += rep.rejected_steps;
            inner_iterations += rep.cg_iterations;
            let curv = curvature::<M, NX, NU, NP>(prob, u, w, sw)?;
            if is_minimum(&curv) || saddle_escapes == MAX_ESCAPES {
                break curv;
            }
            // From the saddle itself the trust region stops at once; leave it by at least
            // the last radius, or the size of the inputs.
            let mut length = rep.radius.max(norm(u.as_flattened()));
            if length == 0.0 {
                length = 1.0;
            }
            if !trust_region::escape::<M, NX, NU, NP>(prob, u, w, &sw.ritz, curv.min, length) {
                break curv;
            }
            saddle_escapes += 1;
        },
    };
    residual::<M, NX, NU, NP>(prob.p, prob.x0, prob.dtau, u, &mut w.xs, &mut w.f1);
    let residual = norm(w.f1.as_flattened());
    let cost = merit::<M, NX, NU, NP>(prob.p, prob.dtau, u, &w.xs).cost;
    if !residual.is_finite() || !cost.is_finite() {
        return Err(SolverError::non_finite(
            "the initial solution's cost",
            prob.t,
        ));
    }
    Ok(StartReport {
        method,
        horizon: prob.dtau * u.len() as f64,
        cost,
        residual,
        min_eigenvalue: curv.min,
        max_abs_eigenvalue: curv.max_abs,
        curvature_tolerance: tolerance(&curv),
        is_minimum: is_minimum(&curv),
        iterations,
        damped_steps,
        inner_iterations,
        lanczos_steps: curv.steps,
        saddle_escapes,
    })
}

fn tolerance(c: &Curvature) -> f64 {
    CURVATURE_RTOL * c.max_abs
}

fn is_minimum(c: &Curvature) -> bool {
    c.min >= -tolerance(c)
}

/// Lanczos on the central-difference `F_U` at `u`, the Ritz vector of the smallest value
/// into `sw.ritz`.
fn curvature<M, const NX: usize, const NU: usize, const NP: usize>(
    prob: &Problem<'_, NX, NP>,
    u: &[[f64; NU]],
    w: &mut Workspace<NX, NU>,
    sw: &mut StartWork<NU>,
) -> Result<Curvature, SolverError>
where
    M: OcpModel<NX, NU, NP>,
{
    let xs = &mut w.xs_p;
    let mut op = CentralDifference {
        h: prob.h,
        u,
        u_pert: &mut w.u_pert,
        f_plus: &mut w.f_pert,
        f_minus: &mut sw.f_minus,
        sweep: |u: &[[f64; NU]], f: &mut [[f64; NU]]| {
            residual::<M, NX, NU, NP>(prob.p, prob.x0, prob.dtau, u, xs, f)
        },
    };
    sw.lanczos
        .smallest(&mut op, prob.kmax, &mut sw.ritz, prob.stop)
        .map_err(|end| match end {
            LanczosEnd::NonFinite => SolverError::non_finite("the curvature check", prob.t),
            LanczosEnd::Stopped => prob.stopped(),
        })
}
