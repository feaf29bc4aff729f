//! `pvfc.VisualFeedbackLoop`: the library's whole control loop minus the plant (observer,
//! navigation-function planner or constant target, law, camera velocity (16)) for a
//! camera of one's own, real or simulated, one period at a time.
//!
//! The loop is the one the simulator runs, built by the same function
//! ([`pvfc_sim::control::visual_loop`]), so a user's loop around a plant that moves as the
//! simulator's does commands the velocities `pvfc.run` records. This module only turns
//! Python arguments into the loop's and its results and errors back.

use std::panic::{AssertUnwindSafe, catch_unwind};

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use pvfc::camera::Features;
use pvfc::cgmres::{SolverError as RustSolverError, Status};
use pvfc::controller::{ControlLaw, ControllerError, StepOutput, VisualFeedbackLoop};
use pvfc::observer::ObserverError;
use pvfc::planner::{PlannerError, PlannerReport, PlannerStatus};
use pvfc::se3::{Pose, Twist};
use pvfc_sim::control::{Law, visual_loop};
use pvfc_sim::simulator::SimError;

use crate::args::{self, num};
use crate::controller::{PyStatus, pose_from, start_report_to_py};
use crate::errors::{internal_error, runtime_error, simulation_error, solver_error, value_error};
use crate::scenario::scenario_argument;
use crate::signals::SignalWatch;

/// A pose as a 4 x 4 homogeneous transform `[[R, p], [0, 0, 0, 1]]`, the form
/// `pvfc.pack_state` and `project` take.
fn pose_array<'py>(py: Python<'py>, g: &Pose) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut m = [0.0; 16];
    for i in 0..3 {
        for j in 0..3 {
            m[4 * i + j] = g.r[(i, j)];
        }
        m[4 * i + 3] = g.p[i];
    }
    m[15] = 1.0;
    PyArray1::from_slice(py, &m).reshape([4, 4])
}

/// An image as `(n, 2)` pixels, `[i, 0]` the `f_x` of point `i + 1`, as
/// `SimulationResult.f` holds one per period.
fn image_array<'py>(py: Python<'py>, f: &Features) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_slice(py, f.as_slice()).reshape([f.points(), 2])
}

fn vector<'py>(py: Python<'py>, v: &[f64]) -> Py<PyArray1<f64>> {
    PyArray1::from_slice(py, v).unbind()
}

/// The planner's snapshot as a dict, by the library's field names, plus `converged` and
/// `stalled_since` from its status (what a user's stop condition looks at).
fn planner_report_to_py<'py>(py: Python<'py>, r: &PlannerReport) -> PyResult<Bound<'py, PyDict>> {
    // No `..`: a field added to the report is a compile error here.
    let &PlannerReport {
        time,
        phi,
        gradient_norm,
        decay_rate,
        fov_margin,
        max_abs_eta,
        min_fov_margin,
        max_abs_eta_seen,
        status,
        velocity,
        time_scale,
        max_linear_speed_seen,
        max_angular_speed_seen,
        mean_velocity,
        steps,
    } = r;
    let d = PyDict::new(py);
    let (name, since) = match status {
        PlannerStatus::Moving => ("moving", None),
        PlannerStatus::Converged => ("converged", None),
        PlannerStatus::Stalled { since, .. } => ("stalled", Some(since)),
    };
    d.set_item("time", time)?;
    d.set_item("phi", phi)?;
    d.set_item("status", name)?;
    d.set_item("converged", status == PlannerStatus::Converged)?;
    d.set_item("stalled_since", since)?;
    d.set_item("gradient_norm", gradient_norm)?;
    d.set_item("decay_rate", decay_rate)?;
    d.set_item("fov_margin", fov_margin)?;
    d.set_item("max_abs_eta", max_abs_eta)?;
    d.set_item("min_fov_margin", min_fov_margin)?;
    d.set_item("max_abs_eta_seen", max_abs_eta_seen)?;
    d.set_item("velocity", vector(py, velocity.as_slice()))?;
    d.set_item("mean_velocity", vector(py, mean_velocity.as_slice()))?;
    d.set_item("time_scale", time_scale)?;
    d.set_item("max_linear_speed_seen", max_linear_speed_seen)?;
    d.set_item("max_angular_speed_seen", max_angular_speed_seen)?;
    d.set_item("steps", steps)?;
    Ok(d)
}

/// What one control period produced (`VisualFeedbackLoop.command` and `step`): the
/// camera velocity to execute and how the loop came to it. Arrays are NumPy `float64`,
/// the units those of `pvfc.SimulationResult` (m, rad, m/s, rad/s, px).
#[pyclass(module = "pvfc", name = "LoopOutput", frozen, get_all)]
pub struct LoopOutput {
    /// Time of the period (s).
    t: f64,
    /// Camera velocity `V_wc = Ad_{g_cd}(u_c - V_cd)` of eq. (16) to hold over the period,
    /// `[v; w]` in the camera frame, shape (6,).
    v_wc: Py<PyArray1<f64>>,
    /// Input `u = [u_c; u_e]` of the error system, shape (12,).
    u: Py<PyArray1<f64>>,
    /// `V_cd` of the reference held over the period (zero for a constant target), (6,).
    v_cd: Py<PyArray1<f64>>,
    /// The reference pose `g_cd` at the period's start, 4 x 4.
    g_cd: Py<PyArray2<f64>>,
    /// The packed state `X = [p_ec, q_ec, p_ee, q_ee]` the law saw, shape (14,).
    #[pyo3(name = "X")]
    state: Py<PyArray1<f64>>,
    /// Its error vector `x = [e(g_ec); e(g_ee)]`, shape (12,).
    x: Py<PyArray1<f64>>,
    /// The estimated control error `g_ec = g_cd^-1 g_co`, 4 x 4.
    g_ec: Py<PyArray2<f64>>,
    /// The estimated estimation error `g_ee = gbar^-1 g_co`, 4 x 4.
    g_ee: Py<PyArray2<f64>>,
    /// The image the observer predicted, `fbar = f(gbar)`, shape (n, 2).
    f_bar: Py<PyArray2<f64>>,
    /// The planner's report at the period's end (a dict: `phi`, `converged`, `status`,
    /// `fov_margin`, ...), None for a constant target.
    planner: Option<Py<PyDict>>,
    /// The solver's status of this period's update, None for the passivity law.
    status: Option<PyStatus>,
}

impl LoopOutput {
    fn new(py: Python<'_>, t: f64, o: &StepOutput, status: Option<&Status>) -> PyResult<Self> {
        Ok(Self {
            t,
            v_wc: vector(py, o.v_wc.as_slice()),
            u: vector(py, o.u.as_slice()),
            v_cd: vector(py, o.v_cd.as_slice()),
            g_cd: pose_array(py, &o.g_cd)?.unbind(),
            state: vector(py, &o.estimate.state),
            x: vector(py, o.estimate.x.as_slice()),
            g_ec: pose_array(py, &o.estimate.g_ec)?.unbind(),
            g_ee: pose_array(py, &o.estimate.g_ee)?.unbind(),
            f_bar: image_array(py, &o.f_bar)?.unbind(),
            planner: o
                .planner
                .as_ref()
                .map(|r| planner_report_to_py(py, r).map(Bound::unbind))
                .transpose()?,
            status: status.map(PyStatus::from),
        })
    }
}

#[pymethods]
impl LoopOutput {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let v: Vec<f64> = self.v_wc.bind(py).to_vec()?;
        Ok(format!(
            "LoopOutput(t={}, v_wc=[{}])",
            num(self.t),
            v.iter()
                .map(|x| format!("{x:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }
}

/// The control loop of a scenario minus its plant: from the image of the camera's points
/// to the camera velocity, one period at a time (`pvfc.VisualFeedbackLoop.from_scenario`).
///
/// Each period: `command(t, features)` estimates the pose from the measured image (the
/// visual motion observer), computes the input (the receding-horizon or passivity law),
/// moves the reference (the navigation-function planner or the constant target) and
/// returns the camera velocity `v_wc` of eq. (16); the robot executes it, or what it can
/// of it, for `dt`; `commit(v_wc_executed)` advances the observer with what was executed.
/// `step(t, features)` does both when the robot executes every command. Call once per
/// period with `t` advancing by `dt` (the observer and the reference move by `dt` each
/// period; `t` is the law's clock and may not go back).
///
/// Refused, each with a one-line exception and the loop left as it was: features of
/// another shape than the camera's points (`ValueError`), not real (`TypeError`) or not
/// finite (`ValueError`); a time before the previous period's or not finite
/// (`ValueError`); a velocity of another shape or not finite (`ValueError`); `command`
/// twice or `commit` before `command` (`RuntimeError`). A failure of the period itself
/// raises `pvfc.SolverError` (the solver diverged, ...: hold the robot, then `reset()` so
/// that the next command solves afresh, or build a new loop) or `pvfc.SimulationError` of
/// kind `"controller"` (the observer's or planner's failure, the message the `pvfc` program
/// prints for it). Other Python threads run while the loop works; Ctrl-C during the
/// receding-horizon law's initial solve raises `KeyboardInterrupt` within a few
/// milliseconds and changes nothing of the loop.
#[pyclass(module = "pvfc", name = "VisualFeedbackLoop")]
pub struct PyVisualLoop {
    inner: VisualFeedbackLoop<Law>,
    /// The scenario's name, which the messages of a failed period begin with (as the
    /// program's do).
    name: String,
    /// The solver's status after the last successful period (None before the first and for
    /// the passivity law); the law's own is all zero before its first update.
    last_status: Option<Status>,
}

impl PyVisualLoop {
    /// The measured image from a `(2n,)` or `(n, 2)` real array of the camera's `n` points.
    fn features(&self, obj: &Bound<'_, PyAny>) -> PyResult<Features> {
        let n = self.inner.camera().point_count();
        let expected = format!(
            "the image of the camera's {n} points in pixels, shape ({},) ordered [f_x1, f_y1, \
             f_x2, ...] or shape ({n}, 2)",
            2 * n
        );
        // Two dimensions mean one row per point; anything else is read as the flat
        // vector, whose shape check then names what was given.
        let ndim = obj.py().import("numpy")?.call_method1("ndim", (obj,));
        let rows = ndim.and_then(|d| d.extract::<usize>()).ok() == Some(2);
        let shape: &[usize] = if rows { &[n, 2] } else { &[2 * n] };
        let a = args::real_array(obj, "features", shape, &expected)?;
        // `iter` walks the values in logical order, whatever the strides.
        let values: Vec<f64> = a.try_readonly()?.as_array().iter().copied().collect();
        Features::from_slice(&values).map_err(|e| value_error(format!("features: {e}")))
    }

    /// `apply` (a commit or a skip) with the executed velocity `v_wc` (6 real values).
    fn executed(
        &mut self,
        v_wc: &Bound<'_, PyAny>,
        apply: fn(&mut VisualFeedbackLoop<Law>, &Twist) -> Result<(), ControllerError>,
    ) -> PyResult<()> {
        let v = args::real_vector::<6>(
            v_wc,
            "v_wc",
            "the camera velocity [v; w] the robot executed, 6 real values (m/s, rad/s), \
             shape (6,)",
        )?;
        self.between_periods(v_wc.py(), |lp| apply(lp, &Twist::from(v)))
    }

    /// A call of the loop between two commands (a commit, a skip, a new estimate or goal),
    /// its refusal as the package's exception and a panic as an internal error, never
    /// unwinding into Python.
    fn between_periods(
        &mut self,
        py: Python<'_>,
        call: impl FnOnce(&mut VisualFeedbackLoop<Law>) -> Result<(), ControllerError>,
    ) -> PyResult<()> {
        let lp = &mut self.inner;
        match catch_unwind(AssertUnwindSafe(|| call(lp))) {
            Ok(Ok(())) => Ok(()),
            // The time is only that of a failure no such call can have (see `error`).
            Ok(Err(e)) => Err(self.error(py, f64::NAN, e, None)),
            Err(p) => Err(internal_error("the visual feedback loop", p)),
        }
    }

    /// A refused or failed period as the package's exception (see the class's docs).
    /// `raised`: what a signal handler raised while the law's initial solve asked to stop.
    fn error(&self, py: Python<'_>, t: f64, e: ControllerError, raised: Option<PyErr>) -> PyErr {
        match (e, raised) {
            (ControllerError::Solver(RustSolverError::Stopped { .. }), Some(raised)) => raised,
            (ControllerError::Solver(e), _) => solver_error(py, &e),
            (e @ ControllerError::OutOfOrder { .. }, _) => runtime_error(e.to_string()),
            (
                e @ (ControllerError::TimeWentBackwards { .. }
                | ControllerError::NonFiniteVelocity { .. }
                | ControllerError::Depth { .. }
                | ControllerError::Planner(PlannerError::OutsideFov { .. })),
                _,
            ) => value_error(e.to_string()),
            (ControllerError::Observer(e @ ObserverError::NonFiniteFeature { .. }), _) => {
                value_error(format!("features: {e}"))
            }
            (source, _) => {
                simulation_error(py, &self.name, &SimError::Controller { time: t, source })
            }
        }
    }

    /// The first half of a period, with the interpreter released and the law's initial
    /// solve asking Python's signal handlers whether to stop; `commit` too when `step`.
    fn run_period(
        &mut self,
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        features: &Bound<'_, PyAny>,
        step: bool,
    ) -> PyResult<LoopOutput> {
        // A NaN or infinite `t` is the loop's to refuse, with its message.
        let t = args::real(t, "t", " (s)")?;
        let f = self.features(features)?;
        let lp = &mut self.inner;
        let (out, raised) = py.detach(|| {
            let watch = SignalWatch::new();
            let out = catch_unwind(AssertUnwindSafe(|| {
                let stop = || watch.stop();
                if step {
                    lp.step_with_stop(t, &f, &stop)
                } else {
                    lp.command_with_stop(t, &f, &stop)
                }
            }));
            (out, watch.into_raised())
        });
        let out = match out {
            Ok(Ok(out)) => out,
            Ok(Err(e)) => return Err(self.error(py, t, e, raised)),
            Err(p) => return Err(internal_error("the visual feedback loop", p)),
        };
        self.last_status = self.inner.law().solver_status().copied();
        LoopOutput::new(py, t, &out, self.last_status.as_ref())
    }
}

#[pymethods]
impl PyVisualLoop {
    /// The loop a scenario's simulation runs, built as `pvfc.run` builds it: the camera
    /// (`[camera]`: points, intrinsics, field of view), the observer started at
    /// `initial.g_bar`, the reference (the planner of `[planner]` from `g_bar(0)` to
    /// `target.g_cd` when `controller.planner`, else that target held), the law
    /// (`controller.law`: receding horizon on `controller.model` with `[weights]` and
    /// `[rhc]`, or passivity) and `time.dt`. The scenario's true pose, sensor and plant are
    /// not part of the loop. A loop the library refuses raises `pvfc.SimulationError`
    /// with the program's message.
    #[staticmethod]
    fn from_scenario(py: Python<'_>, scenario: &Bound<'_, PyAny>) -> PyResult<Self> {
        let scenario = scenario_argument(scenario, "scenario")?;
        let sc = &scenario.borrow().checked;
        let inner = catch_unwind(AssertUnwindSafe(|| visual_loop(sc)))
            .map_err(|p| internal_error("building the visual feedback loop", p))?
            .map_err(|e| simulation_error(py, &sc.name, &e))?;
        Ok(Self {
            inner,
            name: sc.name.clone(),
            last_status: None,
        })
    }

    /// The first half of a period at time `t` (s) with the measured image `features`
    /// (pixels, shape `(2n,)` or `(n, 2)`): returns a `LoopOutput` whose `v_wc` the robot
    /// is to hold for `dt`; then call `commit` with what it executed.
    fn command(
        &mut self,
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        features: &Bound<'_, PyAny>,
    ) -> PyResult<LoopOutput> {
        self.run_period(py, t, features, false)
    }

    /// The second half of a period: advances the observer over `dt` with the camera
    /// velocity `v_wc` (6 values, m/s and rad/s) the robot executed.
    fn commit(&mut self, v_wc: &Bound<'_, PyAny>) -> PyResult<()> {
        self.executed(v_wc, VisualFeedbackLoop::commit)
    }

    /// A period without an image (a lost frame), in place of `command` and `commit`: the
    /// observer dead-reckons the camera velocity `v_wc` (6 values) the robot executed over
    /// `dt`, with no image to correct it by; the reference and the law wait for the next
    /// image. Zero for a robot that stopped leaves the loop as it was. Refused between a
    /// `command` and its `commit` (`RuntimeError`).
    fn skip(&mut self, v_wc: &Bound<'_, PyAny>) -> PyResult<()> {
        self.executed(v_wc, VisualFeedbackLoop::skip)
    }

    /// A whole period with the commanded velocity executed: `command(t, features)` then
    /// `commit` with its `v_wc`.
    fn step(
        &mut self,
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        features: &Bound<'_, PyAny>,
    ) -> PyResult<LoopOutput> {
        self.run_period(py, t, features, true)
    }

    /// Makes the law forget its solution, so that the next `command` runs the
    /// receding-horizon law's initial solve again: after a `pvfc.SolverError`, which
    /// leaves the law refusing every later command until it is reset, or after a jump the
    /// continuation should not follow. The observer's estimate and the plan are kept, and
    /// `start_report` is None until the next command. The passivity law has nothing to
    /// forget. A command awaiting its commit keeps its input for the commit.
    fn reset(&mut self) {
        self.inner.law_mut().reset();
    }

    /// The image `f(g_co)` (eq. (4)) of the camera's points at the relative pose `g_co`
    /// (4 x 4 homogeneous transform), shape `(n, 2)` pixels: the features a simulated
    /// camera at that pose measures. A point on the camera's plane (depth 0) is refused.
    fn project<'py>(
        &self,
        py: Python<'py>,
        g_co: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = pose_from(g_co, "g_co")?;
        let camera = self.inner.camera();
        if let Some((point, depth)) = camera.point_without_image(&g) {
            return Err(value_error(format!(
                "g_co: point {point} is at depth {depth:e} m, on the camera's plane: it has no \
                 image"
            )));
        }
        image_array(py, &camera.project(&g))
    }

    /// The observer's estimate `gbar` of the relative pose `g_co`, 4 x 4. Set it to
    /// re-initialise the observer (after the target was lost, or after a motion that left
    /// an estimate with no image); refused between a `command` and its `commit`
    /// (`RuntimeError`: the input commanded was chosen for the old estimate), and, as a
    /// `ValueError`, a pose that puts a point at depth zero or on the other side of the
    /// image plane than the loop's initial estimate and goal.
    #[getter]
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        pose_array(py, self.inner.observer().estimate())
    }

    #[setter]
    fn set_estimate(&mut self, py: Python<'_>, g_bar: &Bound<'_, PyAny>) -> PyResult<()> {
        // The pose is checked here (finite, a rotation), so only the order can be refused.
        let g = pose_from(g_bar, "estimate")?;
        self.between_periods(py, |lp| lp.set_estimate(g))
    }

    /// The goal `g_cd_f`, 4 x 4: the constant target, or the plan's final pose. Set it to
    /// move the goal during a run (the next waypoint of a tour): a constant target becomes
    /// the new goal at once (after a large move, `reset()` makes the next command solve
    /// afresh there), and a plan is replaced by a new plan with the same settings from the
    /// reference pose `g_cd` it had reached, so the reference does not jump. The law keeps
    /// its solution; the goal in force, set again unchanged, changes nothing. Refused, the
    /// loop unchanged: between a `command` and its `commit` (`RuntimeError`), and, as a
    /// `ValueError`, a pose that puts a point at depth zero or on the other side of the
    /// image plane than the loop's poses, or (with a planner) whose image leaves the field
    /// of view.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        pose_array(py, self.inner.reference().goal())
    }

    #[setter]
    fn set_goal(&mut self, py: Python<'_>, goal: &Bound<'_, PyAny>) -> PyResult<()> {
        let g = pose_from(goal, "goal")?;
        self.between_periods(py, |lp| lp.set_goal(g))
    }

    /// How far the camera is from the goal by what the loop knows: `(position, rotation)`,
    /// the translation norm (m) and rotation angle (rad) of `goal^-1 estimate`. Between
    /// periods the estimate is the one the next command starts from, so a tour sets the
    /// next `goal` once both are within its tolerance.
    #[getter]
    fn goal_distance(&self) -> (f64, f64) {
        let d = self.inner.goal_distance();
        (d.position, d.rotation)
    }

    /// The reference pose `g_cd` now (the next period's), 4 x 4.
    #[getter]
    fn g_cd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        pose_array(py, self.inner.reference().pose())
    }

    /// The planner's report as of its last advance (a dict, as `LoopOutput.planner`), or as
    /// of its start after a new `goal` (time 0, its figures from the start alone); None for
    /// a constant target.
    #[getter]
    fn planner<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner
            .reference()
            .planner()
            .map(|p| planner_report_to_py(py, &p.report()))
            .transpose()
    }

    /// The solver's status of the last successful period, None before the first and for
    /// the passivity law.
    #[getter]
    fn status(&self) -> Option<PyStatus> {
        self.last_status.as_ref().map(PyStatus::from)
    }

    /// What the receding-horizon law's initial solve found (as `Controller.start_report`),
    /// None before the first period and for the passivity law.
    #[getter]
    fn start_report<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.inner
            .law()
            .start_report()
            .map(|r| start_report_to_py(py, r))
            .transpose()
    }

    /// `"rhc"` or `"passivity"`.
    #[getter]
    fn law(&self) -> &'static str {
        match self.inner.law() {
            Law::Passivity(_) => "passivity",
            Law::Rhc(_) => "rhc",
        }
    }

    /// Control period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.period()
    }

    /// The object points `p_oi` (m), shape `(n, 3)`.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let p = self.inner.camera().points();
        PyArray1::from_slice(py, p.as_flattened()).reshape([p.len(), 3])
    }

    /// The intrinsics `(l_x, l_y)` (px).
    #[getter]
    fn intrinsics(&self) -> (f64, f64) {
        let [lx, ly] = self.inner.camera().intrinsics();
        (lx, ly)
    }

    /// The field of view `(x_min, x_max, y_min, y_max)` (px), an open rectangle.
    #[getter]
    fn fov(&self) -> (f64, f64, f64, f64) {
        let f = self.inner.camera().fov();
        (f.x_min, f.x_max, f.y_min, f.y_max)
    }

    /// An independent copy: same estimate, reference, solver iterate and period state.
    fn copy(&self) -> Self {
        Self {
            inner: self.inner.clone(),
            name: self.name.clone(),
            last_status: self.last_status,
        }
    }

    fn __copy__(&self) -> Self {
        self.copy()
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.copy()
    }

    fn __repr__(&self) -> String {
        format!(
            "<pvfc.VisualFeedbackLoop scenario={}, law={}, planner={}, points={}, dt={} s>",
            pvfc_sim::text::escape(&self.name),
            self.law(),
            if self.inner.reference().planner().is_some() {
                "on"
            } else {
                "off"
            },
            self.inner.camera().point_count(),
            num(self.inner.period())
        )
    }
}
