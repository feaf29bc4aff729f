//! Damped Newton-GMRES on `F(U, x, t) = 0`: the initial solution when
//! [`StartMethod::Newton`](super::StartMethod) is chosen, and refining a continuation
//! iterate.
//!
//! An undamped Newton start from `U = 0` on a long fixed horizon overshoots into a region
//! where the single-shooting residual is huge, and the loop never recovers. A backtracking
//! line search on `|F|` makes every accepted step decrease the residual: the inexact Newton
//! direction `d` with `|F + J d| < |F|` is a descent direction of `|F|^2`, so a small enough
//! step always satisfies the Armijo condition unless rounding (the residual floor) or a
//! wrong Jacobian prevents it, which is then reported as a stall. The search can be
//! switched off (`Settings::newton_line_search`): every step is then taken in full.
//!
//! Every stationary point of the horizon cost passes this line search, saddles included;
//! the minimising start is in `trust_region`.

use alloc::vec::Vec;

use pvfc_kernels::OcpModel;

use super::error::SolverError;
use super::gmres::{Gmres, Stop};
use super::single::{ForwardDifference, add_scaled, residual};
use super::solver::Workspace;
use super::vector::norm;

/// Restarts of the inner GMRES per Newton step; with the restart length `init_kmax` this
/// bounds the work of one step (and the trust-region start gives its conjugate gradients
/// the same budget of products).
pub(crate) const MAX_RESTARTS: usize = 20;
/// Step halvings before the line search gives up (a step of `2^-40` is no progress).
const MAX_HALVINGS: usize = 40;
/// Armijo sufficient-decrease constant on `|F|`.
const ARMIJO: f64 = 1e-4;

/// Outcome of a Newton-GMRES solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NewtonReport {
    /// Newton iterations performed.
    pub iterations: usize,
    /// Final `|F|`.
    pub residual: f64,
    /// Iterations whose full step was rejected by the line search (damped steps).
    pub damped_steps: usize,
    /// Total inner GMRES iterations.
    pub gmres_iterations: usize,
}

/// Problem data of one Newton-type solve (Newton-GMRES, or the trust-region start, which
/// ignores `line_search`).
pub(crate) struct Problem<'a, const NX: usize, const NP: usize> {
    pub(crate) p: &'a [f64; NP],
    pub(crate) x0: &'a [f64; NX],
    pub(crate) dtau: f64,
    pub(crate) h: f64,
    pub(crate) t: f64,
    pub(crate) kmax: usize,
    pub(crate) tol: f64,
    pub(crate) max_iter: usize,
    /// Backtrack on `|F|` ([`Settings::newton_line_search`](super::Settings)); `false` takes
    /// every step in full.
    pub(crate) line_search: bool,
    /// The caller's question, asked before every iteration and every inner restart: should
    /// the solve stop ([`SolverError::Stopped`])? A solve within the settings' limits can
    /// still run for minutes, and a program that is asked to end must not wait for it.
    pub(crate) stop: &'a dyn Fn() -> bool,
}

impl<const NX: usize, const NP: usize> Problem<'_, NX, NP> {
    /// [`SolverError::Stopped`] if the caller's `stop` says so.
    pub(crate) fn check_stop(&self) -> Result<(), SolverError> {
        if (self.stop)() {
            Err(self.stopped())
        } else {
            Ok(())
        }
    }

    /// The error of a solve its caller's `stop` ended.
    pub(crate) fn stopped(&self) -> SolverError {
        SolverError::Stopped { t: self.t }
    }
}

/// Inexact Newton forcing: the inner solve of a step at residual `r` stops at `min(0.1, r)
/// r`, which gives superlinear convergence without solving the early, far-from-optimal
/// steps accurately.
pub(crate) fn forcing(r: f64) -> f64 {
    r.min(0.1) * r
}

/// Runs Newton (damped unless the line search is off) from the given `u`, which holds the
/// last accepted iterate on return (also on error).
pub(crate) fn solve<M, const NX: usize, const NU: usize, const NP: usize>(
    prob: &Problem<'_, NX, NP>,
    u: &mut Vec<[f64; NU]>,
    w: &mut Workspace<NX, NU>,
    gmres: &mut Gmres,
) -> Result<NewtonReport, SolverError>
where
    M: OcpModel<NX, NU, NP>,
{
    let non_finite = |stage| SolverError::non_finite(stage, prob.t);
    residual::<M, NX, NU, NP>(prob.p, prob.x0, prob.dtau, u, &mut w.xs, &mut w.f1);
    let mut r = norm(w.f1.as_flattened());
    if !r.is_finite() {
        return Err(non_finite("the initial Newton residual"));
    }
    let mut report = NewtonReport {
        residual: r,
        ..NewtonReport::default()
    };
    while r > prob.tol {
        prob.check_stop()?;
        if report.iterations >= prob.max_iter {
            return Err(SolverError::InitialSolveFailed {
                iterations: report.iterations,
                residual: r,
                tolerance: prob.tol,
                stalled: false,
                state: None,
            });
        }
        for (bi, fi) in w.b.iter_mut().zip(w.f1.as_flattened()) {
            *bi = -fi;
        }
        w.step.iter_mut().for_each(|s| *s = 0.0);
        let target = forcing(r);
        {
            let xs = &mut w.xs_p;
            let mut op = ForwardDifference {
                h: prob.h,
                u,
                f_base: &w.f1,
                u_pert: &mut w.u_pert,
                f_pert: &mut w.f_pert,
                sweep: |u: &[[f64; NU]], f: &mut [[f64; NU]]| {
                    residual::<M, NX, NU, NP>(prob.p, prob.x0, prob.dtau, u, xs, f)
                },
            };
            for restart in 0..MAX_RESTARTS {
                if restart > 0 {
                    prob.check_stop()?;
                }
                let rep = gmres.solve(
                    &mut op,
                    &w.b,
                    &mut w.step,
                    prob.kmax,
                    Stop::absolute(target),
                );
                report.gmres_iterations += rep.iterations;
                if rep.residual.is_nan() || rep.residual <= target || rep.iterations == 0 {
                    break;
                }
            }
        }
        if !w.step.iter().all(|s| s.is_finite()) {
            return Err(non_finite("the Newton step"));
        }
        let (step, _) = w.step.as_chunks::<NU>();
        let mut s = 1.0;
        let mut accepted = false;
        for _ in 0..MAX_HALVINGS {
            for ((ut, ui), di) in w.u_try.iter_mut().zip(u.iter()).zip(step) {
                add_scaled(ut, ui, di, s);
            }
            residual::<M, NX, NU, NP>(
                prob.p,
                prob.x0,
                prob.dtau,
                &w.u_try,
                &mut w.xs,
                &mut w.f_pert,
            );
            let r_try = norm(w.f_pert.as_flattened());
            if !prob.line_search && !r_try.is_finite() {
                return Err(non_finite("the full Newton step's residual"));
            }
            if !prob.line_search || r_try <= (1.0 - ARMIJO * s) * r {
                core::mem::swap(u, &mut w.u_try);
                core::mem::swap(&mut w.f1, &mut w.f_pert);
                r = r_try;
                accepted = true;
                break;
            }
            s *= 0.5;
        }
        report.iterations += 1;
        report.residual = r;
        if !accepted {
            return Err(SolverError::InitialSolveFailed {
                iterations: report.iterations,
                residual: r,
                tolerance: prob.tol,
                stalled: true,
                state: None,
            });
        }
        if s < 1.0 {
            report.damped_steps += 1;
        }
    }
    Ok(report)
}
