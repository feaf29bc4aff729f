//! The C/GMRES solver type: owns the iterate and every buffer, so an update only reads and
//! writes memory allocated by the constructor.

use alloc::vec::Vec;
use core::marker::PhantomData;

use pvfc_kernels::{OcpModel, Parameters, math};

use super::buffer::filled;
use super::error::{LargestState, SolverError};
use super::exact::{self, Base, Injection, Tangent};
use super::gmres::{Gmres, GmresReport, Stop};
use super::multiple;
use super::newton::{self, NewtonReport, Problem};
use super::settings::{JacobianPoint, MAX_WORKSPACE_BYTES, Products, Settings, Shooting};
use super::single::{self, ForwardDifference, add_scaled};
use super::start::{self, StartMethod, StartReport, StartWork};
use super::vector::norm;

/// Health of one continuation update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Status {
    /// Time of the update.
    pub t: f64,
    /// Horizon length `T(t)` used.
    pub horizon: f64,
    /// Optimality residual `|F(U, x, t)|` of the iterate at the measured state, before the
    /// step: the continuation's tracking error, and the solver's health.
    pub optimality: f64,
    /// Norm of the state and costate defects (multiple shooting; always 0 for single).
    pub defect: f64,
    /// Norm of the whole residual, `hypot(optimality, defect)`: the quantity checked against
    /// the divergence bound (equal to `optimality` for single shooting).
    pub residual: f64,
    /// Residual of the linear system left by GMRES.
    pub gmres_residual: f64,
    /// Krylov directions GMRES used (fewer than `kmax` after a breakdown or once
    /// [`Settings::gmres_rtol`] is met, 0 when the right-hand side was already solved, as at
    /// an exact equilibrium).
    pub gmres_iterations: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Uninitialized,
    Running,
    Failed,
}

/// Scratch buffers shared by the shooting sweeps, the continuation and Newton.
#[derive(Debug, Clone)]
pub(crate) struct Workspace<const NX: usize, const NU: usize> {
    pub(crate) xs: Vec<[f64; NX]>,
    pub(crate) xs_p: Vec<[f64; NX]>,
    pub(crate) lmds_p: Vec<[f64; NX]>,
    pub(crate) u_pert: Vec<[f64; NU]>,
    pub(crate) u_try: Vec<[f64; NU]>,
    pub(crate) f1: Vec<[f64; NU]>,
    pub(crate) f_base: Vec<[f64; NU]>,
    pub(crate) f_pert: Vec<[f64; NU]>,
    pub(crate) b: Vec<f64>,
    pub(crate) step: Vec<f64>,
    /// Each stage's `f` and `H_x` at the linearisation point, and the state and costate
    /// tangents: the exact products' sweeps.
    pub(crate) fs: Vec<[f64; NX]>,
    pub(crate) hxs: Vec<[f64; NX]>,
    pub(crate) dxs: Vec<[f64; NX]>,
    pub(crate) dlmds: Vec<[f64; NX]>,
    /// Each stage's stored Hessian nonzeros (`OcpModel::NH` per stage).
    pub(crate) hzz: Vec<f64>,
}

impl<const NX: usize, const NU: usize> Workspace<NX, NU> {
    /// For `n` stages of a model with `nh` stored Hessian nonzeros per stage.
    fn new(n: usize, nh: usize) -> Result<Self, SolverError> {
        Ok(Self {
            xs: filled(n + 1, [0.0; NX])?,
            xs_p: filled(n + 1, [0.0; NX])?,
            lmds_p: filled(n + 1, [0.0; NX])?,
            u_pert: filled(n, [0.0; NU])?,
            u_try: filled(n, [0.0; NU])?,
            f1: filled(n, [0.0; NU])?,
            f_base: filled(n, [0.0; NU])?,
            f_pert: filled(n, [0.0; NU])?,
            b: filled(n * NU, 0.0)?,
            step: filled(n * NU, 0.0)?,
            fs: filled(n, [0.0; NX])?,
            hxs: filled(n, [0.0; NX])?,
            dxs: filled(n + 1, [0.0; NX])?,
            dlmds: filled(n + 1, [0.0; NX])?,
            hzz: filled(n.saturating_mul(nh), 0.0)?,
        })
    }
}

/// Continuation/GMRES receding-horizon solver (Ohtsuka 2004) for a model `M`.
///
/// Lifecycle: [`new`](Self::new) allocates everything; the first [`update`](Self::update)
/// (or an explicit [`initialize`](Self::initialize)) solves the initial problem, by default
/// minimising the horizon cost ([`Settings::start`]), and checks that the result is a
/// minimum; each further update advances the iterate by one control period. Neither the
/// initial solve nor any update allocates. Any failure leaves the solver refusing updates
/// until [`reset`](Self::reset).
#[derive(Debug, Clone)]
pub struct Cgmres<M, const NX: usize, const NU: usize, const NP: usize> {
    settings: Settings,
    p: [f64; NP],
    phase: Phase,
    t0: f64,
    /// Time of the last initial solve or update (`-inf` before the first): updates must not
    /// go back before it.
    last_t: f64,
    u: Vec<[f64; NU]>,
    du: Vec<[f64; NU]>,
    /// Where every initial solve starts from: zero unless
    /// [`set_initial_guess`](Self::set_initial_guess) gave one.
    guess: Vec<[f64; NU]>,
    xs: Vec<[f64; NX]>,
    lmds: Vec<[f64; NX]>,
    ex: Vec<[f64; NX]>,
    el: Vec<[f64; NX]>,
    work: Workspace<NX, NU>,
    gmres: Gmres,
    start_work: StartWork<NU>,
    start_report: Option<StartReport>,
    u0: [f64; NU],
    status: Status,
    model: PhantomData<fn() -> M>,
}

impl<M, const NX: usize, const NU: usize, const NP: usize> Cgmres<M, NX, NU, NP>
where
    M: OcpModel<NX, NU, NP>,
{
    /// Validates the settings and parameters and allocates every buffer the solver will
    /// ever use.
    pub fn new(settings: Settings, p: [f64; NP]) -> Result<Self, SolverError> {
        settings.validate()?;
        if NX == 0 || NU == 0 {
            return Err(SolverError::EmptyModel { nx: NX, nu: NU });
        }
        match settings.workspace_bytes(NX, NU, M::NH) {
            Some(bytes) if bytes <= MAX_WORKSPACE_BYTES => {}
            bytes => {
                return Err(SolverError::Workspace {
                    n: settings.n,
                    kmax: settings.kmax,
                    init_kmax: settings.init_kmax,
                    bytes,
                });
            }
        }
        M::check_params(&p)?;
        let n = settings.n;
        // The Krylov bases are by far the largest buffers ((init_)kmax + 1 vectors of
        // N NU): they are requested first, so that settings too large for the machine fail
        // before anything else has been allocated and zeroed.
        let gmres = Gmres::new(n * NU, settings.kmax.max(settings.init_kmax))?;
        let start_work = StartWork::new(n, settings.init_kmax)?;
        Ok(Self {
            settings,
            p,
            phase: Phase::Uninitialized,
            t0: 0.0,
            last_t: f64::NEG_INFINITY,
            u: filled(n, [0.0; NU])?,
            du: filled(n, [0.0; NU])?,
            guess: filled(n, [0.0; NU])?,
            xs: filled(n + 1, [0.0; NX])?,
            lmds: filled(n + 1, [0.0; NX])?,
            ex: filled(n + 1, [0.0; NX])?,
            el: filled(n + 1, [0.0; NX])?,
            work: Workspace::new(n, M::NH)?,
            gmres,
            start_work,
            start_report: None,
            u0: [0.0; NU],
            status: Status::default(),
            model: PhantomData,
        })
    }

    /// [`new`](Self::new) with the model's named parameters (its generated `Params`, e.g.
    /// the paper's [`Weights`](crate::controller::Weights)), so that a caller need not
    /// import the `Parameters` trait for `to_array`.
    pub fn with_params(settings: Settings, params: &M::Params) -> Result<Self, SolverError> {
        Self::new(settings, params.to_array())
    }

    /// The settings the solver was built with (fixed: they size the workspace).
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Changes how the next initial solve (the first update, or the first after a
    /// [`reset`](Self::reset)) is done: [`Settings::start`] and [`Settings::accept_saddle`],
    /// the only settings that size nothing and so may change on a built solver.
    pub fn set_start(&mut self, method: StartMethod, accept_saddle: bool) {
        self.settings.start = method;
        self.settings.accept_saddle = accept_saddle;
    }

    /// What the last initial solve found (cost, residual, curvature, iterations, whether it
    /// is a minimum); `None` before the first and after a [`reset`](Self::reset). Also
    /// set when the start was rejected as a saddle.
    pub fn start_report(&self) -> Option<&StartReport> {
        self.start_report.as_ref()
    }

    /// Current model parameters.
    pub fn params(&self) -> &[f64; NP] {
        &self.p
    }

    /// Changes the model parameters (e.g. weights) between updates; the continuation then
    /// tracks the new optimum. Rejects values outside their domains (the model's
    /// `PARAMETER_DOMAINS`: finite, and of the sign its derivation declares), leaving the old
    /// ones in place.
    pub fn set_params(&mut self, p: &[f64; NP]) -> Result<(), SolverError> {
        M::check_params(p)?;
        self.p = *p;
        Ok(())
    }

    /// Horizon length `T(t)`; time is measured from the initial solve.
    pub fn horizon(&self, t: f64) -> f64 {
        let s = &self.settings;
        if s.alpha > 0.0 {
            let elapsed = (t - self.t0).max(0.0);
            -s.tf * math::expm1(-s.alpha * elapsed)
        } else {
            s.tf
        }
    }

    /// `dT/dt`, the horizon's growth rate (from the right at `t0`); zero for a fixed
    /// horizon.
    fn horizon_rate(&self, t: f64) -> f64 {
        let s = &self.settings;
        if s.alpha > 0.0 {
            let elapsed = (t - self.t0).max(0.0);
            s.tf * s.alpha * math::exp(-s.alpha * elapsed)
        } else {
            0.0
        }
    }

    /// Whether an initial solution exists and updates continue from it.
    pub fn is_initialized(&self) -> bool {
        self.phase == Phase::Running
    }

    /// Input `u_0` to apply over the coming period: the first element of the sequence `U`
    /// as updated by the last successful update, i.e. after `U <- U + dU dt` (as autogenu
    /// does), not of the sequence the update started from; zero before the first update,
    /// also after a first update whose step failed once its initial solve had converged
    /// (an explicit [`initialize`](Self::initialize) sets it to the initial solve's input).
    /// Errors never overwrite it with a non-finite value.
    pub fn u0(&self) -> &[f64; NU] {
        &self.u0
    }

    /// The whole input sequence `U = (u_0 .. u_{N-1})` of the current iterate.
    pub fn solution(&self) -> &[[f64; NU]] {
        &self.u
    }

    /// Status of the last successful update. Before the first (and after a reset) it is
    /// all zero, `optimality` 0 included, which is no solve's: ask
    /// [`is_initialized`](Self::is_initialized) first.
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// Sets the input sequence every later initial solve starts from, in place of zero:
    /// one input for every stage (`u.len() == 1`) or one per stage (`u.len() == N`). A
    /// solve started near the solution wanted (a previous run's [`solution`](Self::solution),
    /// an offline plan) needs fewer iterations, and may reach a minimum that a start from
    /// zero does not. Before the first update the iterate becomes the guess at once; on a
    /// running solver the guess waits for the next start, after [`reset`](Self::reset),
    /// and the running iterate is left alone. The guess is kept through resets (setting
    /// it to zero restores the default). Never allocates.
    ///
    /// # Errors
    ///
    /// [`SolverError::InvalidArgument`] when `u` has neither 1 nor `N` stages, and
    /// [`SolverError::NonFiniteInput`] naming the first value that is not finite (as
    /// `initial_guess[k]`, counting stage by stage); either leaves the solver unchanged.
    pub fn set_initial_guess(&mut self, u: &[[f64; NU]]) -> Result<(), SolverError> {
        let n = self.settings.n;
        if u.len() != 1 && u.len() != n {
            return Err(SolverError::InvalidArgument {
                name: "initial_guess (its stages)",
                value: u.len() as f64,
                requirement: "must hold one input for every stage or one per stage \
                              (Settings::n)",
            });
        }
        check_finite("initial_guess", u.as_flattened())?;
        if let [one] = u {
            self.guess.iter_mut().for_each(|a| *a = *one);
        } else {
            self.guess.copy_from_slice(u);
        }
        if self.phase == Phase::Uninitialized {
            self.u.copy_from_slice(&self.guess);
        }
        Ok(())
    }

    /// The input sequence initial solves start from (`N` stages): zero unless
    /// [`set_initial_guess`](Self::set_initial_guess) gave one.
    pub fn initial_guess(&self) -> &[[f64; NU]] {
        &self.guess
    }

    /// Forgets the iterate, its rate and every defect, so that nothing from a failed or
    /// finished run can leak into the next; the next update solves the initial problem again,
    /// from the [initial guess](Self::set_initial_guess) (zero unless one was set).
    pub fn reset(&mut self) {
        let zero_x = |v: &mut Vec<[f64; NX]>| v.iter_mut().for_each(|a| *a = [0.0; NX]);
        self.u.copy_from_slice(&self.guess);
        self.du.iter_mut().for_each(|a| *a = [0.0; NU]);
        zero_x(&mut self.xs);
        zero_x(&mut self.lmds);
        zero_x(&mut self.ex);
        zero_x(&mut self.el);
        self.u0 = [0.0; NU];
        self.status = Status::default();
        self.start_report = None;
        self.t0 = 0.0;
        self.last_t = f64::NEG_INFINITY;
        self.phase = Phase::Uninitialized;
    }

    /// Solves `F(U, x0, t0) = 0` from the current `U` (after construction or reset, the
    /// [initial guess](Self::set_initial_guess), zero unless one was set)
    /// by the method of [`Settings::start`], checks the curvature there, and makes `t0` the
    /// origin of the horizon growth. With `alpha > 0` the horizon at `t0` is zero and this
    /// is the pointwise problem `H_u(x0, u, F_x(x0)) = 0` at every stage (the minimising
    /// start minimises each stage's Hamiltonian `H(x0, u, F_x(x0))`). The report is also kept for
    /// [`start_report`](Self::start_report). A start at a saddle is
    /// [`SolverError::SaddleStart`] unless [`Settings::accept_saddle`] is set.
    pub fn initialize(&mut self, t0: f64, x0: &[f64; NX]) -> Result<StartReport, SolverError> {
        self.initialize_with_stop(t0, x0, &|| false)
    }

    /// [`initialize`](Self::initialize), asking `stop` before every iteration of the solve
    /// (and every inner restart or conjugate-gradient product): once it returns `true` the
    /// solve ends with [`SolverError::Stopped`] and the solver is left as
    /// [`reset`](Self::reset) leaves it. An initial solve within the settings' limits can
    /// take minutes (thousands of iterations on a long horizon); this is how a program that
    /// is asked to end (a signal, a deadline) ends it. `stop` is asked only by the initial
    /// solve.
    pub fn initialize_with_stop(
        &mut self,
        t0: f64,
        x0: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<StartReport, SolverError> {
        check_finite("t", &[t0])?;
        M::check_state(x0)?;
        self.t0 = t0;
        self.last_t = t0;
        let dtau = self.horizon(t0) / self.settings.n as f64;
        let s = self.settings;
        let prob = problem::<NX, NU, NP>(
            &s,
            &self.p,
            x0,
            dtau,
            t0,
            (s.init_tol, s.init_max_iter),
            stop,
        );
        let result = start::solve::<M, NX, NU, NP>(
            &prob,
            self.settings.start,
            &mut self.u,
            &mut self.work,
            &mut self.gmres,
            &mut self.start_work,
        );
        let report = match self.adopt(result, x0, dtau) {
            Ok(report) => report,
            Err(e @ SolverError::Stopped { .. }) => {
                // Asked for, not a failure: nothing half-solved is kept.
                self.reset();
                return Err(e);
            }
            Err(e) => return Err(e.at_state(largest::<M, NX, NU, NP>(x0))),
        };
        self.start_report = Some(report);
        if !report.is_minimum && !self.settings.accept_saddle {
            self.phase = Phase::Failed;
            return Err(report.saddle_error());
        }
        self.du.iter_mut().for_each(|a| *a = [0.0; NU]);
        self.u0 = self.u[0];
        self.phase = Phase::Running;
        Ok(report)
    }

    /// Runs damped Newton-GMRES at `(t, x)` from the current iterate without moving the
    /// horizon origin: a check that the continuation tracks the true optimum (it should
    /// converge in a few full steps), or a way to re-converge after a disturbance. Like the
    /// initial solve, a failure leaves the solver needing [`reset`](Self::reset); a refused
    /// argument (`tol` negative or NaN, `max_iter` zero, a bad time or state) leaves it as
    /// it was.
    pub fn refine(
        &mut self,
        t: f64,
        x: &[f64; NX],
        tol: f64,
        max_iter: usize,
    ) -> Result<NewtonReport, SolverError> {
        if self.phase == Phase::Failed {
            return Err(SolverError::NeedsReset);
        }
        check_finite("t", &[t])?;
        M::check_state(x)?;
        if tol.is_nan() || tol < 0.0 {
            return Err(SolverError::InvalidArgument {
                name: "tol",
                value: tol,
                requirement: "must be >= 0",
            });
        }
        if max_iter == 0 {
            // Zero iterations would report a failed convergence that never ran, and leave
            // the solver needing a reset for it.
            return Err(SolverError::InvalidArgument {
                name: "max_iter",
                value: 0.0,
                requirement: "must be at least 1",
            });
        }
        self.newton(t, x, tol, max_iter)
    }

    fn newton(
        &mut self,
        t: f64,
        x: &[f64; NX],
        tol: f64,
        max_iter: usize,
    ) -> Result<NewtonReport, SolverError> {
        let dtau = self.horizon(t) / self.settings.n as f64;
        let prob = problem::<NX, NU, NP>(
            &self.settings,
            &self.p,
            x,
            dtau,
            t,
            (tol, max_iter),
            &|| false,
        );
        let result =
            newton::solve::<M, NX, NU, NP>(&prob, &mut self.u, &mut self.work, &mut self.gmres);
        self.adopt(result, x, dtau)
            .map_err(|e| e.at_state(largest::<M, NX, NU, NP>(x)))
    }

    /// Ends a solve at `(x, dtau)` that left its inputs in `self.u`: on success, gives
    /// multiple shooting the trajectory that goes with them; on failure, leaves the solver
    /// needing a reset.
    fn adopt<R>(
        &mut self,
        result: Result<R, SolverError>,
        x: &[f64; NX],
        dtau: f64,
    ) -> Result<R, SolverError> {
        match result {
            Ok(report) => {
                // Multiple shooting starts from the consistent trajectory of U (zero
                // defects): its own sweep, injecting nothing. Single shooting keeps no
                // trajectory between updates.
                if self.settings.shooting == Shooting::Multiple {
                    self.ex.iter_mut().for_each(|a| *a = [0.0; NX]);
                    self.el.iter_mut().for_each(|a| *a = [0.0; NX]);
                    multiple::sweep::<M, NX, NU, NP>(
                        &self.p,
                        x,
                        dtau,
                        &self.u,
                        &self.ex,
                        &self.el,
                        0.0,
                        &mut self.xs,
                        Some(&mut self.lmds),
                        &mut self.work.f1,
                    );
                }
                Ok(report)
            }
            Err(e) => {
                self.phase = Phase::Failed;
                Err(e)
            }
        }
    }

    /// `|F(U, x, t)|` of the current iterate by single shooting, whatever the method: the
    /// true optimality of the inputs, for monitoring and tests.
    pub fn optimality_at(&mut self, t: f64, x: &[f64; NX]) -> Result<f64, SolverError> {
        self.sweep_at(t, x)?;
        Ok(norm(self.work.f1.as_flattened()))
    }

    /// The states the current input sequence predicts over the horizon from `(t, x)`: `N +
    /// 1` states, `x_0 = x` and `x_{i+1} = x_i + f(x_i, u_i) dtau` with `dtau = T(t) / N`,
    /// the forward sweep of single shooting, which is the model the solver optimises. After
    /// an update at `t` the sequence is the one advanced for the next period (see
    /// [`u0`](Self::u0)). For looking ahead: where the plan takes the state, whether a
    /// constraint the cost only discourages (the camera's field of view) holds along it.
    /// Never allocates; the slice borrows the solver's workspace until its next call.
    ///
    /// # Errors
    ///
    /// A non-finite `t` or a state the model refuses; the solver is left unchanged.
    pub fn predicted_states(&mut self, t: f64, x: &[f64; NX]) -> Result<&[[f64; NX]], SolverError> {
        self.sweep_at(t, x)?;
        Ok(&self.work.xs)
    }

    /// Single shooting's sweep of the current iterate from `(t, x)`, after the checks of
    /// `t` and `x`: the states in `work.xs`, the residual in `work.f1`.
    fn sweep_at(&mut self, t: f64, x: &[f64; NX]) -> Result<(), SolverError> {
        check_finite("t", &[t])?;
        M::check_state(x)?;
        let dtau = self.horizon(t) / self.settings.n as f64;
        let w = &mut self.work;
        single::residual::<M, NX, NU, NP>(&self.p, x, dtau, &self.u, &mut w.xs, &mut w.f1);
        Ok(())
    }

    /// The residual the update drives to zero, of any input sequence `u` (`N` stages) at
    /// `(t, x)`, into `out`: by single shooting `F(U, x, t)`; by multiple shooting the
    /// condensed `F~(U)`, the optimality residual after a sweep from `x` that injects the
    /// defects the current unknowns have at `(t, x)` (so that `F~` of the current iterate
    /// is `F` at the unknowns, and its derivative is the condensed Jacobian). For checking
    /// [`jacobian_product`](Self::jacobian_product) against differences; never allocates.
    ///
    /// # Errors
    ///
    /// [`SolverError::InvalidArgument`] when `u` or `out` does not have `N` stages, and
    /// the errors of a non-finite `t` or an invalid state; the solver is left unchanged.
    pub fn residual_of(
        &mut self,
        t: f64,
        x: &[f64; NX],
        u: &[[f64; NU]],
        out: &mut [[f64; NU]],
    ) -> Result<(), SolverError> {
        let dtau = self.probe_step("u", t, x, u.len(), out.len())?;
        let w = &mut self.work;
        match self.settings.shooting {
            Shooting::Single => {
                single::residual::<M, NX, NU, NP>(&self.p, x, dtau, u, &mut w.xs, out)
            }
            Shooting::Multiple => {
                multiple::defects::<M, NX, NU, NP>(
                    &self.p,
                    x,
                    dtau,
                    &self.u,
                    &self.xs,
                    &self.lmds,
                    &mut self.ex,
                    &mut self.el,
                    &mut w.f1,
                    None,
                );
                multiple::sweep::<M, NX, NU, NP>(
                    &self.p,
                    x,
                    dtau,
                    u,
                    &self.ex,
                    &self.el,
                    1.0,
                    &mut w.xs_p,
                    None,
                    out,
                );
            }
        }
        Ok(())
    }

    /// The shared checks of the probes [`residual_of`](Self::residual_of) and
    /// [`jacobian_product`](Self::jacobian_product): both slices have `N` stages (else an
    /// error naming the slice, `input` or `out`), `t` is finite and the state passes the
    /// model's check; gives the stage length `dtau` at `t`.
    fn probe_step(
        &self,
        input: &'static str,
        t: f64,
        x: &[f64; NX],
        input_len: usize,
        out_len: usize,
    ) -> Result<f64, SolverError> {
        let n = self.settings.n;
        for (name, len) in [(input, input_len), ("out", out_len)] {
            if len != n {
                return Err(SolverError::InvalidArgument {
                    name,
                    value: len as f64,
                    requirement: "must have as many stages as the horizon (Settings::n)",
                });
            }
        }
        check_finite("t", &[t])?;
        M::check_state(x)?;
        Ok(self.horizon(t) / n as f64)
    }

    /// The exact Jacobian product `F_U W` of the current iterate at `(t, x)` into `out`, as
    /// the update forms it with [`Products::Exact`] (whatever [`Settings::products`] is):
    /// a tangent sweep linearised about single shooting's sweep of the iterate, or about
    /// multiple shooting's unknowns. It is the derivative of
    /// [`residual_of`](Self::residual_of) at the current iterate. Never allocates.
    ///
    /// # Errors
    ///
    /// As [`residual_of`](Self::residual_of), for `w` and `out`.
    pub fn jacobian_product(
        &mut self,
        t: f64,
        x: &[f64; NX],
        w: &[[f64; NU]],
        out: &mut [[f64; NU]],
    ) -> Result<(), SolverError> {
        let dtau = self.probe_step("w", t, x, w.len(), out.len())?;
        // For multiple shooting the defects it also writes are recomputed by every update
        // before use.
        self.linearise(x, dtau);
        let work = &mut self.work;
        let multiple = self.settings.shooting == Shooting::Multiple;
        let xs = if multiple { &self.xs } else { &work.xs };
        let base = Base {
            p: &self.p,
            dtau,
            u: &self.u,
            xs,
            hzz: &work.hzz,
        };
        exact::product::<M, NX, NU, NP>(&base, w, &mut work.dxs, out);
        Ok(())
    }

    /// Fixes the exact products' linearisation point at `(x, dtau)`: multiple shooting's
    /// defect pass at the unknowns (the measured state first), or single shooting's sweep,
    /// either keeping each stage's `f`, `H_x` and stored Hessian in the workspace (module
    /// `exact`); `F` into `work.f1`. Returns the defect norm (0 for single shooting).
    fn linearise(&mut self, x: &[f64; NX], dtau: f64) -> f64 {
        let w = &mut self.work;
        if self.settings.shooting == Shooting::Multiple {
            self.xs[0] = *x;
            multiple::defects::<M, NX, NU, NP>(
                &self.p,
                x,
                dtau,
                &self.u,
                &self.xs,
                &self.lmds,
                &mut self.ex,
                &mut self.el,
                &mut w.f1,
                Some((&mut w.fs, &mut w.hxs, &mut w.hzz)),
            );
            math::hypot(norm(self.ex.as_flattened()), norm(self.el.as_flattened()))
        } else {
            exact::primal::<M, NX, NU, NP>(
                &self.p, x, dtau, &self.u, &mut w.xs, &mut w.fs, &mut w.hxs, &mut w.hzz, &mut w.f1,
            );
            0.0
        }
    }

    /// One control period: measures the residual at `(t, x)`, solves
    /// `F_U dU = -zeta F - (F_x xdot + F_t)` by matrix-free GMRES warm-started from the last
    /// `dU`, advances `U <- U + dU dt` and makes the new `u_0` available from
    /// [`u0`](Self::u0). Solves the initial problem first if needed. Never allocates.
    ///
    /// Rejected without touching the solver: a time that is not finite or earlier than the
    /// previous update's ([`SolverError::TimeWentBackwards`]), and a state the model's
    /// check refuses ([`SolverError::InvalidState`]: a non-finite component or a zero
    /// quaternion, named).
    pub fn update(&mut self, t: f64, x: &[f64; NX]) -> Result<Status, SolverError> {
        self.update_with_stop(t, x, &|| false)
    }

    /// [`update`](Self::update), with the initial solve it may run first asking `stop`
    /// as [`initialize_with_stop`](Self::initialize_with_stop) does; the continuation step
    /// itself (a fixed amount of work) never asks it.
    pub fn update_with_stop(
        &mut self,
        t: f64,
        x: &[f64; NX],
        stop: &dyn Fn() -> bool,
    ) -> Result<Status, SolverError> {
        if self.phase == Phase::Failed {
            return Err(SolverError::NeedsReset);
        }
        check_finite("t", &[t])?;
        if t < self.last_t {
            return Err(SolverError::TimeWentBackwards {
                t,
                previous: self.last_t,
            });
        }
        M::check_state(x)?;
        if self.phase == Phase::Uninitialized {
            // The initial solve sets `u0` to its own input, but no update has succeeded
            // until the step below does (which alone writes `u0`): a step that fails or
            // panics after it leaves `u0` zero.
            let u0_before = self.u0;
            self.initialize_with_stop(t, x, stop)?;
            self.u0 = u0_before;
        }
        // Failed until the step completes: a step that fails, or panics half-way through the
        // iterate (a binding may catch the panic and call again), leaves a solver that asks
        // for a reset.
        self.phase = Phase::Failed;
        let status = self
            .step(t, x)
            .map_err(|e| e.at_state(largest::<M, NX, NU, NP>(x)))?;
        self.phase = Phase::Running;
        self.status = status;
        self.last_t = t;
        Ok(status)
    }

    fn step(&mut self, t: f64, x: &[f64; NX]) -> Result<Status, SolverError> {
        if self.settings.products == Products::Exact {
            return self.step_exact(t, x);
        }
        let s = self.settings;
        let n = s.n as f64;
        let horizon = self.horizon(t);
        let dtau = horizon / n;
        let dtau_h = self.horizon(t + s.h) / n;
        let mut xdot = [0.0; NX];
        M::f(x, &self.u[0], &self.p, &mut xdot);
        let mut x_h = [0.0; NX];
        add_scaled(&mut x_h, x, &xdot, s.h);
        // Defect decay over the difference step: a sweep injecting (1 - h zeta) E moves the
        // defects at rate -zeta E.
        let keep = 1.0 - s.h * s.zeta;
        let w = &mut self.work;

        // The products at the current point need F(U + h dU, x + h xdot, t + h) with the
        // warm start dU; at the shifted point, F(U, x + h xdot, t + h) (for multiple
        // shooting, the condensed F~ injecting (1 - h zeta) E at either).
        let current = s.jacobian_at == JacobianPoint::Current;
        let shifted_inputs = if current {
            perturb(&mut w.u_pert, &self.u, &self.du, s.h);
            &w.u_pert
        } else {
            &self.u
        };
        let defect = match s.shooting {
            Shooting::Single => {
                single::residual::<M, NX, NU, NP>(&self.p, x, dtau, &self.u, &mut w.xs, &mut w.f1);
                single::residual::<M, NX, NU, NP>(
                    &self.p,
                    &x_h,
                    dtau_h,
                    shifted_inputs,
                    &mut w.xs,
                    &mut w.f_base,
                );
                0.0
            }
            Shooting::Multiple => {
                multiple::defects::<M, NX, NU, NP>(
                    &self.p,
                    x,
                    dtau,
                    &self.u,
                    &self.xs,
                    &self.lmds,
                    &mut self.ex,
                    &mut self.el,
                    &mut w.f1,
                    None,
                );
                multiple::sweep::<M, NX, NU, NP>(
                    &self.p,
                    &x_h,
                    dtau_h,
                    shifted_inputs,
                    &self.ex,
                    &self.el,
                    keep,
                    &mut w.xs,
                    None,
                    &mut w.f_base,
                );
                math::hypot(norm(self.ex.as_flattened()), norm(self.el.as_flattened()))
            }
        };
        let (optimality, total) = checked_residual(&s, &w.f1, defect, t)?;
        let inv_h = 1.0 / s.h;
        // -zeta F1 - (F~ - F1) / h with F1 = F(U, x, t) and F~ the sweep at (x + h xdot,
        // t + h) in w.f_base. With F~ at the same U (shifted point) this
        // is the right-hand side b of F_U dU = b; with F~ at U + h dU (current point) it is
        // already the initial residual b - F_U dU of the warm start.
        let continuation_rhs = |b: &mut [f64], f1: &[f64], f_shifted: &[f64]| {
            for ((bi, f1), fs) in b.iter_mut().zip(f1).zip(f_shifted) {
                *bi = -s.zeta * f1 - (fs - f1) * inv_h;
            }
        };

        // The Jacobian products' base point: F(U, x, t) itself (current point) or the sweep
        // at (x + h xdot, t + h) (shifted point). For multiple shooting at the current point
        // the products difference the condensed F~(U, x, t) injecting the defects E
        // themselves, which reproduces the unknowns, so its base is F at the unknowns (the
        // defect pass's F1, equal to rounding); at the shifted point, F~ at (x + h xdot,
        // t + h) injecting (1 - h zeta) E.
        let (f1, f_shifted) = (&w.f1, &w.f_base);
        let (x0, dtau0, scale, f_base) = if current {
            (x, dtau, 1.0, f1)
        } else {
            (&x_h, dtau_h, keep, f_shifted)
        };
        let (f1, f_shifted) = (f1.as_flattened(), f_shifted.as_flattened());
        let rhs = |b: &mut [f64]| continuation_rhs(b, f1, f_shifted);
        let (p, u, ex, el) = (&self.p, &self.u, &self.ex, &self.el);
        let (gmres, du, xs) = (&mut self.gmres, self.du.as_flattened_mut(), &mut w.xs_p);
        let (u_pert, f_pert, b) = (&mut w.u_pert, &mut w.f_pert, &mut w.b[..]);
        let rep = match s.shooting {
            Shooting::Single => {
                let op = ForwardDifference {
                    h: s.h,
                    u,
                    f_base,
                    u_pert,
                    f_pert,
                    sweep: |u: &[[f64; NU]], f: &mut [[f64; NU]]| {
                        single::residual::<M, NX, NU, NP>(p, x0, dtau0, u, xs, f)
                    },
                };
                forward_difference_solve(gmres, op, current, rhs, b, du, &s)
            }
            Shooting::Multiple => {
                let op = ForwardDifference {
                    h: s.h,
                    u,
                    f_base,
                    u_pert,
                    f_pert,
                    sweep: |u: &[[f64; NU]], f: &mut [[f64; NU]]| {
                        multiple::sweep::<M, NX, NU, NP>(
                            p, x0, dtau0, u, ex, el, scale, xs, None, f,
                        )
                    },
                };
                forward_difference_solve(gmres, op, current, rhs, b, du, &s)
            }
        };
        // New iterate into scratch, committed only once everything is finite.
        let w = &mut self.work;
        checked_inputs(&rep, &self.u, &self.du, s.dt, &mut w.u_try, t)?;
        if s.shooting == Shooting::Multiple {
            // X' = [X~(U + h dU, (1 - h zeta) E) - X] / h, likewise for the costates.
            perturb(&mut w.u_pert, &self.u, &self.du, s.h);
            multiple::sweep::<M, NX, NU, NP>(
                &self.p,
                &x_h,
                dtau_h,
                &w.u_pert,
                &self.ex,
                &self.el,
                keep,
                &mut w.xs_p,
                Some(&mut w.lmds_p),
                &mut w.f_pert,
            );
            let rate = s.dt * inv_h;
            let advance = |new: &mut Vec<[f64; NX]>, old: &Vec<[f64; NX]>| {
                for (a, o) in new.iter_mut().zip(old).skip(1) {
                    for (ak, ok) in a.iter_mut().zip(o) {
                        *ak = ok + rate * (*ak - ok);
                    }
                }
            };
            advance(&mut w.xs_p, &self.xs);
            advance(&mut w.lmds_p, &self.lmds);
        }
        self.commit(Status {
            t,
            horizon,
            optimality,
            defect,
            residual: total,
            gmres_residual: rep.residual,
            gmres_iterations: rep.iterations,
        })
    }

    /// Commits the update the work buffers hold: the inputs `work.u_try` and, for multiple
    /// shooting, the states and costates `work.xs_p`, `work.lmds_p`, once they are checked
    /// finite. Returns `status`.
    fn commit(&mut self, status: Status) -> Result<Status, SolverError> {
        let w = &mut self.work;
        if self.settings.shooting == Shooting::Multiple {
            let finite = |v: &Vec<[f64; NX]>| v.as_flattened().iter().all(|a| a.is_finite());
            if !finite(&w.xs_p) || !finite(&w.lmds_p) {
                return Err(SolverError::non_finite(
                    "the updated states and costates",
                    status.t,
                ));
            }
            core::mem::swap(&mut self.xs, &mut w.xs_p);
            core::mem::swap(&mut self.lmds, &mut w.lmds_p);
        }
        core::mem::swap(&mut self.u, &mut w.u_try);
        self.u0 = self.u[0];
        Ok(status)
    }

    /// [`step`](Self::step) with exact products ([`Products::Exact`], module `exact`):
    /// one residual evaluation that keeps its linearisation point (single shooting's
    /// sweep, or multiple shooting's defect pass at the unknowns), one tangent sweep along
    /// `(xdot, dU0, dtau')` for GMRES's initial residual `-zeta F - (F_x xdot + F_t + F_U
    /// dU0)`, `kmax` tangent sweeps for the products and, for multiple shooting, one more
    /// tangent sweep for the rates of the states and costates.
    fn step_exact(&mut self, t: f64, x: &[f64; NX]) -> Result<Status, SolverError> {
        let s = self.settings;
        let n = s.n as f64;
        let horizon = self.horizon(t);
        let dtau = horizon / n;
        let ddtau = self.horizon_rate(t) / n;
        let multiple = s.shooting == Shooting::Multiple;
        let defect = self.linearise(x, dtau);
        let w = &mut self.work;
        let (optimality, total) = checked_residual(&s, &w.f1, defect, t)?;

        // xdot = f(x, u_0) is stage 0's f. The defects decay as -zeta E.
        let xdot = w.fs[0];
        let injection = Injection {
            ex: &self.ex,
            el: &self.el,
            scale: -s.zeta,
        };
        let inject = multiple.then_some(&injection);
        let xs = if multiple { &self.xs } else { &w.xs };
        let base = Base {
            p: &self.p,
            dtau,
            u: &self.u,
            xs,
            hzz: &w.hzz,
        };
        // GMRES's initial residual b - F_U dU0 = -zeta F - (F_x xdot + F_t + F_U dU0): the
        // bracket is one tangent sweep, linear in its direction.
        {
            let (r0, _) = w.b.as_chunks_mut::<NU>();
            exact::affine::<M, NX, NU, NP>(
                &base, &xdot, &self.du, ddtau, &w.fs, &w.hxs, inject, &mut w.dxs, None, r0,
            );
        }
        for (bi, fi) in w.b.iter_mut().zip(w.f1.as_flattened()) {
            *bi = -s.zeta * fi - *bi;
        }
        let du = self.du.as_flattened_mut();
        let r0 = &w.b;
        let mut op = Tangent::<M, NX, NU, NP> {
            base,
            dxs: &mut w.dxs,
            model: PhantomData,
        };
        let rep = self.gmres.solve_from_residual(
            &mut op,
            |v0: &mut [f64]| v0.copy_from_slice(r0),
            du,
            s.kmax,
            update_stop(&s),
        );
        checked_inputs(&rep, &self.u, &self.du, s.dt, &mut w.u_try, t)?;
        if multiple {
            // The rates of the unknowns: the tangent sweep along (xdot, dU, dtau') with the
            // defect decay injected; X <- X + dt X', Lambda <- Lambda + dt Lambda'.
            exact::affine::<M, NX, NU, NP>(
                &base,
                &xdot,
                &self.du,
                ddtau,
                &w.fs,
                &w.hxs,
                inject,
                &mut w.dxs,
                Some(&mut w.dlmds),
                &mut w.f_pert,
            );
            let advance = |new: &mut [[f64; NX]], old: &[[f64; NX]], rate: &[[f64; NX]]| {
                for ((a, o), r) in new.iter_mut().zip(old).zip(rate).skip(1) {
                    add_scaled(a, o, r, s.dt);
                }
            };
            advance(&mut w.xs_p, &self.xs, &w.dxs);
            advance(&mut w.lmds_p, &self.lmds, &w.dlmds);
            w.xs_p[0] = *x;
        }
        self.commit(Status {
            t,
            horizon,
            optimality,
            defect,
            residual: total,
            gmres_residual: rep.residual,
            gmres_iterations: rep.iterations,
        })
    }
}

/// Checks GMRES's step `du` (report `rep`) and forms the updated inputs `u + dt du` in
/// `u_try`, checked finite too.
fn checked_inputs<const NU: usize>(
    rep: &GmresReport,
    u: &[[f64; NU]],
    du: &[[f64; NU]],
    dt: f64,
    u_try: &mut [[f64; NU]],
    t: f64,
) -> Result<(), SolverError> {
    let non_finite = |stage| SolverError::non_finite(stage, t);
    if !rep.residual.is_finite() || !du.as_flattened().iter().all(|d| d.is_finite()) {
        return Err(non_finite("the GMRES step"));
    }
    perturb(u_try, u, du, dt);
    if !u_try.as_flattened().iter().all(|v| v.is_finite()) {
        return Err(non_finite("the updated inputs"));
    }
    Ok(())
}

/// GMRES on forward-difference products `op`: from the initial residual `rhs` writes at the
/// current point (there it is already `b - F_U dU` of the warm start), or on the right-hand
/// side `rhs` writes into `b` at the shifted point; at most `kmax` directions, fewer once the
/// residual has fallen by `gmres_rtol`.
fn forward_difference_solve<const NU: usize, S>(
    gmres: &mut Gmres,
    mut op: ForwardDifference<'_, NU, S>,
    current: bool,
    rhs: impl Fn(&mut [f64]),
    b: &mut [f64],
    du: &mut [f64],
    s: &Settings,
) -> GmresReport
where
    S: FnMut(&[[f64; NU]], &mut [[f64; NU]]),
{
    if current {
        gmres.solve_from_residual(&mut op, rhs, du, s.kmax, update_stop(s))
    } else {
        rhs(b);
        gmres.solve(&mut op, b, du, s.kmax, update_stop(s))
    }
}

/// When an update's GMRES stops before `kmax` directions: at `gmres_rtol` (both product
/// kinds).
fn update_stop(s: &Settings) -> Stop {
    Stop::relative(s.gmres_rtol)
}

/// `|F|` of the residual in `f1` and the whole residual with the defect norm, checked to be
/// finite and within the divergence bound.
fn checked_residual<const NU: usize>(
    s: &Settings,
    f1: &[[f64; NU]],
    defect: f64,
    t: f64,
) -> Result<(f64, f64), SolverError> {
    let optimality = norm(f1.as_flattened());
    // hypot(x, 0) = |x| exactly; skipping the library call matters at small horizons.
    let total = if defect == 0.0 {
        optimality
    } else {
        math::hypot(optimality, defect)
    };
    if !total.is_finite() {
        return Err(SolverError::non_finite("the residual", t));
    }
    if total > s.divergence_bound {
        return Err(SolverError::Diverged {
            residual: total,
            bound: s.divergence_bound,
            t,
            state: None,
        });
    }
    Ok((optimality, total))
}

/// The data of a Newton-type solve at `(t, x)` with the given tolerance and iteration limit,
/// asking `stop` between iterations. `init_kmax` is capped at the `N NU` unknowns, as the
/// workspace is sized ([`Settings::init_kmax`]), so that no budget computed from it
/// overflows.
fn problem<'a, const NX: usize, const NU: usize, const NP: usize>(
    s: &Settings,
    p: &'a [f64; NP],
    x: &'a [f64; NX],
    dtau: f64,
    t: f64,
    (tol, max_iter): (f64, usize),
    stop: &'a dyn Fn() -> bool,
) -> Problem<'a, NX, NP> {
    Problem {
        p,
        x0: x,
        dtau,
        h: s.h,
        t,
        kmax: s.init_kmax.min(s.n * NU),
        tol,
        max_iter,
        line_search: s.newton_line_search,
        stop,
    }
}

/// The largest component of the state `x` of model `M`, which a failure's message names.
fn largest<M, const NX: usize, const NU: usize, const NP: usize>(
    x: &[f64; NX],
) -> Option<LargestState>
where
    M: OcpModel<NX, NU, NP>,
{
    LargestState::of(x, &M::STATE_NAMES)
}

/// `out = u + s du` over a whole input sequence.
fn perturb<const NU: usize>(out: &mut [[f64; NU]], u: &[[f64; NU]], du: &[[f64; NU]], s: f64) {
    single::add_scaled_slice(
        out.as_flattened_mut(),
        u.as_flattened(),
        du.as_flattened(),
        s,
    );
}

pub(crate) fn check_finite(what: &'static str, v: &[f64]) -> Result<(), SolverError> {
    match v.iter().position(|a| !a.is_finite()) {
        Some(index) => Err(SolverError::NonFiniteInput {
            what,
            index,
            value: v[index],
        }),
        None => Ok(()),
    }
}
