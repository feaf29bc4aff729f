//! Trust-region Newton-CG (Steihaug 1983, Toint 1981) on the merit of the horizon cost:
//! the initial solve that minimises the discretised cost instead of merely zeroing its
//! gradient.
//!
//! Newton on `F = 0` finds stationary points of every kind, and a line search on `|F|`
//! accepts any of them: on a long fixed horizon the damped Newton start from `U = 0` ends at
//! a saddle, which the continuation then tracks. Here every accepted step decreases the
//! merit `M` of [`single::merit`](super::single::merit), whose gradient is `F` and whose
//! minimisers are those of the cost, and the steps come from conjugate gradients on the
//! quadratic model `g.s + s.Hs/2` inside a ball (`H = F_U`, by forward differences of
//! `F`). CG follows a direction of negative curvature to the boundary of the ball rather
//! than stopping or turning around, so the iteration moves away from saddles and maxima
//! and, near a minimum, takes inexact Newton steps (superlinear convergence in `|F|`).
//!
//! Near convergence the merit's decrease falls below its own rounding error (`M` is a sum
//! of terms of order one, its decrease of order `|F|^2`); the ratio of actual to predicted
//! decrease is then noise, and a step is accepted when it decreases `|F|` instead, as a
//! Newton step does there.

use alloc::vec::Vec;

use pvfc_kernels::OcpModel;
use pvfc_kernels::math::sqrt;

use super::buffer::filled;
use super::error::SolverError;
use super::gmres::LinearOperator;
use super::newton::{MAX_RESTARTS, Problem, forcing};
use super::single::{ForwardDifference, Merit, add_scaled_slice, merit, residual};
use super::solver::Workspace;
use super::vector::{axpy, dot, norm, unscale};

/// Least ratio of actual to predicted merit decrease for accepting a step.
const ACCEPT: f64 = 1e-4;
/// Ratio below which the radius shrinks to a quarter of the step.
const SHRINK_BELOW: f64 = 0.25;
/// Ratio above which a step that reached the boundary doubles the radius.
const EXPAND_ABOVE: f64 = 0.75;
/// Consecutive rejected steps before the solve reports a stall (the radius is then below
/// `4^-30 ~ 1e-18` of a step that was rejected: no progress is possible).
const MAX_REJECTIONS: usize = 30;
/// Merit changes below `NOISE * eps * scale` are rounding: `scale` sums the magnitudes of
/// the merit's terms, each of which carries a few rounding errors of its own and of the
/// states it is evaluated at.
const NOISE: f64 = 1e3;

/// Conjugate-gradient vectors of the trust-region steps, allocated with the solver.
#[derive(Debug, Clone)]
pub(crate) struct CgWork {
    r: Vec<f64>,
    d: Vec<f64>,
    hd: Vec<f64>,
    unit: Vec<f64>,
}

impl CgWork {
    pub(crate) fn new(dim: usize) -> Result<Self, SolverError> {
        Ok(Self {
            r: filled(dim, 0.0)?,
            d: filled(dim, 0.0)?,
            hd: filled(dim, 0.0)?,
            unit: filled(dim, 0.0)?,
        })
    }
}

/// Outcome of a trust-region solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct TrustRegionReport {
    /// Trial steps taken (accepted or not).
    pub(crate) iterations: usize,
    /// Trial steps rejected (the radius shrank).
    pub(crate) rejected_steps: usize,
    /// Conjugate-gradient iterations (Hessian products) over all steps.
    pub(crate) cg_iterations: usize,
    /// Final `|F|`.
    pub(crate) residual: f64,
    /// Final trust radius (0 when no step was needed).
    pub(crate) radius: f64,
}

/// Minimises the merit from the given `u` until `|F| <= tol`; `u` holds the last accepted
/// iterate on return (also on error), `w.f1` its residual.
pub(crate) fn solve<M, const NX: usize, const NU: usize, const NP: usize>(
    prob: &Problem<'_, NX, NP>,
    u: &mut Vec<[f64; NU]>,
    w: &mut Workspace<NX, NU>,
    cg: &mut CgWork,
) -> Result<TrustRegionReport, SolverError>
where
    M: OcpModel<NX, NU, NP>,
{
    let non_finite = |stage| SolverError::non_finite(stage, prob.t);
    residual::<M, NX, NU, NP>(prob.p, prob.x0, prob.dtau, u, &mut w.xs, &mut w.f1);
    let mut r = norm(w.f1.as_flattened());
    let mut m = merit::<M, NX, NU, NP>(prob.p, prob.dtau, u, &w.xs);
    if !r.is_finite() || !m.value.is_finite() {
        return Err(non_finite("the initial trust-region residual"));
    }
    let mut report = TrustRegionReport {
        residual: r,
        ..TrustRegionReport::default()
    };
    let mut radius = None;
    let mut rejections = 0;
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
        let (step, delta) = {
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
            let g = w.f1.as_flattened();
            let delta = match radius {
                Some(d) => d,
                None => initial_radius(&mut op, g, r, cg)
                    .ok_or_else(|| non_finite("the trust-region Hessian product"))?,
            };
            let budget = MAX_RESTARTS * prob.kmax;
            let step = steihaug(
                &mut op,
                g,
                delta,
                forcing(r),
                budget,
                &mut w.step,
                cg,
                prob.stop,
            )
            .ok_or_else(|| non_finite("the trust-region Hessian product"))?;
            (step, delta)
        };
        if step.stopped {
            return Err(prob.stopped());
        }
        report.cg_iterations += step.iterations;
        report.iterations += 1;

        add_scaled_slice(w.u_try.as_flattened_mut(), u.as_flattened(), &w.step, 1.0);
        residual::<M, NX, NU, NP>(
            prob.p,
            prob.x0,
            prob.dtau,
            &w.u_try,
            &mut w.xs,
            &mut w.f_base,
        );
        let r_try = norm(w.f_base.as_flattened());
        let m_try = merit::<M, NX, NU, NP>(prob.p, prob.dtau, &w.u_try, &w.xs);
        let verdict = judge(&m, &m_try, step.pred, r, r_try);
        let s_norm = norm(&w.step);
        radius = Some(match verdict.ratio {
            Some(q) if q > EXPAND_ABOVE && step.boundary => 2.0 * delta,
            Some(q) if q >= SHRINK_BELOW => delta,
            None if verdict.accept => delta,
            _ => SHRINK_BELOW * s_norm.min(delta),
        });
        if verdict.accept {
            core::mem::swap(u, &mut w.u_try);
            core::mem::swap(&mut w.f1, &mut w.f_base);
            (r, m) = (r_try, m_try);
            rejections = 0;
        } else {
            report.rejected_steps += 1;
            rejections += 1;
            if rejections >= MAX_REJECTIONS || s_norm == 0.0 {
                return Err(SolverError::InitialSolveFailed {
                    iterations: report.iterations,
                    residual: r,
                    tolerance: prob.tol,
                    stalled: true,
                    state: None,
                });
            }
        }
        report.residual = r;
    }
    report.radius = radius.unwrap_or(0.0);
    Ok(report)
}

/// Moves `u` along `direction` (a unit vector of negative curvature `curvature < 0`, e.g. a
/// Ritz vector from the curvature check) far enough to decrease the merit measurably,
/// trying `length`, then quarters of it. Returns whether a step was taken; `w.f1` holds the
/// residual of `u` on return.
///
/// At a saddle the gradient vanishes and the model decrease along `direction` is
/// `|curvature| s^2 / 2`: a trust-region solve restarted from there moves downhill, while
/// from the saddle itself it would stop at once (`|F|` is already below the tolerance).
pub(crate) fn escape<M, const NX: usize, const NU: usize, const NP: usize>(
    prob: &Problem<'_, NX, NP>,
    u: &mut Vec<[f64; NU]>,
    w: &mut Workspace<NX, NU>,
    direction: &[f64],
    curvature: f64,
    length: f64,
) -> bool
where
    M: OcpModel<NX, NU, NP>,
{
    residual::<M, NX, NU, NP>(prob.p, prob.x0, prob.dtau, u, &mut w.xs, &mut w.f1);
    let m = merit::<M, NX, NU, NP>(prob.p, prob.dtau, u, &w.xs);
    let slope = dot(w.f1.as_flattened(), direction);
    // Downhill to first order too (the gradient is small, not zero).
    let sign = if slope > 0.0 { -1.0 } else { 1.0 };
    let mut s = length;
    for _ in 0..MAX_REJECTIONS {
        let pred = -(sign * s * slope + 0.5 * curvature * s * s);
        // A decrease that rounding would hide cannot be confirmed.
        if pred.is_nan() || pred <= NOISE * f64::EPSILON * m.scale {
            break;
        }
        add_scaled_slice(
            w.u_try.as_flattened_mut(),
            u.as_flattened(),
            direction,
            sign * s,
        );
        residual::<M, NX, NU, NP>(
            prob.p,
            prob.x0,
            prob.dtau,
            &w.u_try,
            &mut w.xs,
            &mut w.f_base,
        );
        let m_try = merit::<M, NX, NU, NP>(prob.p, prob.dtau, &w.u_try, &w.xs);
        if m.value - m_try.value >= ACCEPT * pred {
            core::mem::swap(u, &mut w.u_try);
            core::mem::swap(&mut w.f1, &mut w.f_base);
            return true;
        }
        s *= SHRINK_BELOW;
    }
    false
}

/// Accept or reject a trial step, and the ratio of actual to predicted decrease when it is
/// meaningful (not rounding).
struct Verdict {
    accept: bool,
    ratio: Option<f64>,
}

fn judge(m: &Merit, m_try: &Merit, pred: f64, r: f64, r_try: f64) -> Verdict {
    if !(r_try.is_finite() && m_try.value.is_finite()) {
        return Verdict {
            accept: false,
            ratio: None,
        };
    }
    if pred <= NOISE * f64::EPSILON * (m.scale + m_try.scale) {
        return Verdict {
            accept: r_try < r,
            ratio: None,
        };
    }
    let ratio = (m.value - m_try.value) / pred;
    Verdict {
        accept: ratio >= ACCEPT,
        ratio: Some(ratio),
    }
}

/// The first radius: the length `|g| / |H g^|` of a Newton step along the gradient, scaled
/// by the curvature there (the Cauchy step's length when `g` is an eigenvector), so that
/// the radius starts in the problem's own units.
fn initial_radius<A: LinearOperator>(
    op: &mut A,
    g: &[f64],
    g_norm: f64,
    cg: &mut CgWork,
) -> Option<f64> {
    cg.unit.copy_from_slice(g);
    unscale(&mut cg.unit, g_norm);
    op.apply(&cg.unit, &mut cg.hd);
    let hg = norm(&cg.hd);
    if !hg.is_finite() {
        return None;
    }
    Some(if hg > 0.0 { g_norm / hg } else { g_norm })
}

/// One Steihaug-Toint step.
struct CgStep {
    /// Predicted decrease `-(g.s + s.Hs/2)` of the quadratic model (> 0).
    pred: f64,
    /// Whether the step ends on the boundary (negative curvature or a long step).
    boundary: bool,
    /// CG iterations (products) used.
    iterations: usize,
    /// Whether the caller's `stop` ended it.
    stopped: bool,
}

/// Conjugate gradients on `min g.s + s.Hs/2` over `|s| <= radius` from `s = 0`, into `s`:
/// stops at the boundary (crossed by a CG step, or reached along a direction of
/// non-positive curvature), at `|g + H s| <= tol`, after `max_iter` products, or when
/// `stop` says so after a product (`stopped`). `None` when a product is not finite.
///
/// Products are taken on unit vectors and scaled, so that the difference step `h` always
/// moves the inputs by `h`: the CG directions' lengths range over orders of magnitude.
#[allow(clippy::too_many_arguments)]
fn steihaug<A: LinearOperator>(
    op: &mut A,
    g: &[f64],
    radius: f64,
    tol: f64,
    max_iter: usize,
    s: &mut [f64],
    cg: &mut CgWork,
    stop: &dyn Fn() -> bool,
) -> Option<CgStep> {
    let CgWork { r, d, hd, unit } = cg;
    s.iter_mut().for_each(|x| *x = 0.0);
    r.copy_from_slice(g);
    for (di, gi) in d.iter_mut().zip(g) {
        *di = -gi;
    }
    let mut rr = dot(r, r);
    let (mut ss, mut sd, mut dd) = (0.0, 0.0, rr);
    let mut model = 0.0;
    let max_iter = max_iter.max(1);
    for k in 0..max_iter {
        let d_norm = sqrt(dd);
        unit.copy_from_slice(d);
        unscale(unit, d_norm);
        op.apply(unit, hd);
        hd.iter_mut().for_each(|x| *x *= d_norm);
        let kappa = dot(d, hd);
        if !kappa.is_finite() {
            return None;
        }
        let rd = dot(r, d);
        let alpha = rr / kappa;
        let inside = kappa > 0.0 && ss + alpha * (2.0 * sd + alpha * dd) < radius * radius;
        if !inside {
            let tau = to_boundary(ss, sd, dd, radius);
            axpy(tau, d, s);
            model += tau * rd + 0.5 * tau * tau * kappa;
            return Some(CgStep {
                pred: -model,
                boundary: true,
                iterations: k + 1,
                stopped: false,
            });
        }
        axpy(alpha, d, s);
        axpy(alpha, hd, r);
        model += alpha * rd + 0.5 * alpha * alpha * kappa;
        let rr_new = dot(r, r);
        let done = sqrt(rr_new) <= tol || k + 1 == max_iter;
        let stopped = !done && stop();
        if done || stopped {
            return Some(CgStep {
                pred: -model,
                boundary: false,
                iterations: k + 1,
                stopped,
            });
        }
        let beta = rr_new / rr;
        for (di, ri) in d.iter_mut().zip(r.iter()) {
            *di = beta * *di - ri;
        }
        rr = rr_new;
        (ss, sd, dd) = (dot(s, s), dot(s, d), dot(d, d));
    }
    None
}

/// The `tau >= 0` with `|s + tau d| = radius` for `|s| <= radius`, from `ss = s.s`,
/// `sd = s.d`, `dd = d.d`, by the root formula that does not cancel.
fn to_boundary(ss: f64, sd: f64, dd: f64, radius: f64) -> f64 {
    let c = (ss - radius * radius).min(0.0);
    let sq = sqrt(sd * sd - dd * c);
    let tau = if sd >= 0.0 {
        let den = sd + sq;
        if den > 0.0 { -c / den } else { 0.0 }
    } else {
        (sq - sd) / dd
    };
    tau.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dense matrix as an operator.
    struct Dense<'a> {
        a: &'a [f64],
        n: usize,
    }

    impl LinearOperator for Dense<'_> {
        fn apply(&mut self, v: &[f64], out: &mut [f64]) {
            for (i, o) in out.iter_mut().enumerate() {
                *o = dot(&self.a[i * self.n..(i + 1) * self.n], v);
            }
        }
    }

    #[test]
    fn interior_step_is_the_newton_step() {
        let a = [4.0, 1.0, 1.0, 3.0];
        let g = [1.0, 2.0];
        let mut s = [0.0; 2];
        let mut cg = CgWork::new(2).unwrap();
        let st = steihaug(
            &mut Dense { a: &a, n: 2 },
            &g,
            10.0,
            0.0,
            10,
            &mut s,
            &mut cg,
            &|| false,
        )
        .unwrap();
        // H s = -g: s = -(1/11) [3 -1; -1 4] [1; 2] = (-1/11, -7/11).
        assert!((s[0] + 1.0 / 11.0).abs() < 1e-15 && (s[1] + 7.0 / 11.0).abs() < 1e-15);
        assert!(!st.boundary);
        // Predicted decrease g^T H^-1 g / 2 = (1 + 14) / 22.
        assert!((st.pred - 15.0 / 22.0).abs() < 1e-15, "{}", st.pred);
    }

    #[test]
    fn negative_curvature_is_followed_to_the_boundary() {
        // Indefinite: along the gradient the curvature is -1; CG must go to the boundary.
        let a = [-1.0, 0.0, 0.0, 2.0];
        let g = [1.0, 0.0];
        let mut s = [0.0; 2];
        let mut cg = CgWork::new(2).unwrap();
        let st = steihaug(
            &mut Dense { a: &a, n: 2 },
            &g,
            0.5,
            0.0,
            10,
            &mut s,
            &mut cg,
            &|| false,
        )
        .unwrap();
        assert!(st.boundary);
        assert!((s[0] + 0.5).abs() < 1e-15 && s[1] == 0.0, "{s:?}");
        // g.s + s.Hs/2 = -0.5 - 0.125.
        assert!((st.pred - 0.625).abs() < 1e-15);
    }

    #[test]
    fn boundary_root_is_exact_and_nonnegative() {
        // s = (0.6, 0), d = (0, 1), radius 1: tau = 0.8.
        assert!((to_boundary(0.36, 0.0, 1.0, 1.0) - 0.8).abs() < 1e-15);
        // On the boundary already.
        assert_eq!(to_boundary(1.0, 0.0, 1.0, 1.0), 0.0);
        // Pointing inwards: the positive root beyond the centre.
        assert!((to_boundary(0.25, -0.5, 1.0, 1.0) - 1.5).abs() < 1e-15);
    }
}
