//! The library's control loop closed around the simulated sensor and plant, period by
//! period.
//!
//! Each period at `t = k dt`: the sensor measures the true pose (noise, frame hold,
//! latency) -> [`VisualFeedbackLoop::command`] (observer, law, reference, camera input
//! (16)) -> the plant executes what it can of `V_wc` -> [`VisualFeedbackLoop::commit`] with
//! the velocity the scenario says the observer knows (executed or commanded) -> the plant
//! is propagated exactly under zero-order hold -> the cost (29) is accumulated with the
//! true errors. An application embedding the controller runs exactly this loop, so the
//! paper's tables come from the code an application links; the loop itself is built by
//! [`visual_loop`], the builder the Python package uses too.
//!
//! [`VisualFeedbackLoop::command`]: pvfc::controller::VisualFeedbackLoop::command
//! [`VisualFeedbackLoop::commit`]: pvfc::controller::VisualFeedbackLoop::commit

use core::fmt;
use std::io;
use std::time::Instant;

use serde::Serialize;

use pvfc::camera::{CameraModel, Features};
use pvfc::cgmres::SolverError;
use pvfc::controller::{ControlLaw, ControllerError, VisualFeedbackLoop, error_state, stage_cost};
use pvfc::planner::{Planner, PlannerError, PlannerStatus};
use pvfc::se3::{self, PackedState, Pose, PoseDistance, Twist};

use crate::control::{Law, visual_loop};
use crate::metrics::{CostIntegral, FovStats, UpdateTimes};
use crate::plant::{ObserverVelocity, Plant};
use crate::record::{Sample, write_row};
use crate::scenario::{LawKind, NextGoal, Scenario, TakeOver};
use crate::sensor::{Camera, SensorError};
use crate::sweep::{Outcome, Tolerances};
use crate::text;

/// Why a run stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// The camera failed (a point crossed the image plane).
    Camera(SensorError),
    /// The controller, observer or solver failed.
    Controller {
        /// Time of the failing period.
        time: f64,
        /// The failure.
        source: ControllerError,
    },
    /// The planner could not be built or advanced.
    Planner(PlannerError),
    /// The streamed time series could not be written.
    Write(String),
    /// The caller asked the run to stop (a signal).
    Interrupted {
        /// Time of the period at which the run stopped.
        time: f64,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Camera(e) => write!(f, "camera: {e}"),
            // The time once: the failure's own when it states one, else the period's.
            SimError::Controller { source, .. } if source.time().is_some() => write!(f, "{source}"),
            SimError::Controller { time, source } => {
                write!(f, "at t = {} s: {source}", text::num(*time))
            }
            SimError::Planner(e) => write!(f, "{e}"),
            SimError::Write(e) => write!(f, "writing the time series: {e}"),
            SimError::Interrupted { time } => write!(f, "interrupted at t = {time} s"),
        }
    }
}

impl std::error::Error for SimError {}

/// One line of per-point FOV figures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PointFov {
    /// `max |eta|` of the point.
    pub max_abs_eta: f64,
    /// Time outside the FOV (s).
    pub seconds_outside: f64,
}

/// One goal's stretch of a run with waypoints: from the time the goal took over to the
/// next move (or the run's end), and how near the camera came to it there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Leg {
    /// Time the goal took over (s): 0 for `target.g_cd`, else the period its waypoint was
    /// taken at (its `at`, or when the goal before it was reached).
    pub start: f64,
    /// Time the leg ended (s): when the next waypoint was taken, or the end of the run (or
    /// of the periods before its failure).
    pub end: f64,
    /// `|p|` of `g^-1 g_co` at the leg's end, `g` the leg's goal (m).
    pub position_error: f64,
    /// Rotation angle of `g^-1 g_co` at the leg's end (degrees).
    pub rotation_error_deg: f64,
}

/// The figures of one run (the JSON of `pvfc simulate --json`).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// `"passivity"` or `"rhc"`.
    pub controller: String,
    /// The model the receding-horizon law runs (`controller.model`; the paper's,
    /// `"visual_servo"`, unless the file names another); `null` for the passivity law.
    pub model: Option<String>,
    /// `"on"` (proposed) or `"off"` (constant target, ref. \[13\]).
    pub planner: String,
    /// RHC final horizon (s); `null` for the passivity law.
    pub horizon: Option<f64>,
    /// Cost (29) over `[0, I]` against the planned `g_cd(t)`.
    pub cost_planned: f64,
    /// Cost (29) over `[0, I]` against the task `g_cd_f` (with waypoints, the goal in force
    /// at each instant).
    pub cost_final: f64,
    /// Cost interval `I` (s).
    pub cost_interval: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// `max |eta|` over all points and times (1 on the FOV edge).
    pub max_abs_eta: f64,
    /// Time at least one point was outside the FOV (s).
    pub seconds_outside_fov: f64,
    /// Per-point FOV figures.
    pub points: Vec<PointFov>,
    /// `|p|` of `g_cd_f^-1 g_co` at the end (m); with waypoints, `g_cd_f` is the last goal
    /// the run moved to.
    pub final_position_error: f64,
    /// Rotation angle of `g_cd_f^-1 g_co` at the end (degrees).
    pub final_rotation_error_deg: f64,
    /// With waypoints, each goal's leg in order, the last one's errors the final ones: a
    /// waypoint the run passed without reaching shows here, not in the final errors.
    /// Empty (and left out of the JSON) without waypoints, whose one leg is the whole run.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub legs: Vec<Leg>,
    /// Waypoints the run never took, the last ones of the list: a goal before them never
    /// reached within its tolerance (or the run stopped before their time). Such a run is
    /// not a success, however near its last goal it ended. Left out of the JSON when 0, so
    /// the summary of a run that took every waypoint (or had none) is as it was.
    #[serde(skip_serializing_if = "is_zero")]
    pub waypoints_not_taken: usize,
    /// The receding-horizon law's initial solve: the discretised horizon cost `J` there
    /// (`null` for the passivity law).
    pub start_cost: Option<f64>,
    /// Estimate of the smallest eigenvalue of the symmetric part of `F_U` at the start
    /// (negative: a saddle of `J`).
    pub start_min_eigenvalue: Option<f64>,
    /// Whether the start is a local minimum of `J` (the curvature check).
    pub start_is_minimum: Option<bool>,
    /// Largest optimality residual `|F|` (0 for the passivity law).
    pub max_residual: f64,
    /// Mean `|F|`.
    pub mean_residual: f64,
    /// Mean GMRES directions per update (at most `rhc.kmax`; fewer with `rhc.gmres_rtol`;
    /// `null` for the passivity law).
    pub mean_gmres_directions: Option<f64>,
    /// Most GMRES directions of any update (`null` for the passivity law).
    pub max_gmres_directions: Option<usize>,
    /// Mean controller update time (µs, wall time).
    pub mean_update_us: f64,
    /// Median controller update time (µs, within 1.8 %: [`UpdateTimes`]).
    pub median_update_us: f64,
    /// 99th percentile of the controller update time (µs, within 1.8 %).
    pub p99_update_us: f64,
    /// Largest controller update time (µs, wall time: includes preemption by the OS).
    pub max_update_us: f64,
    /// Whether the planner ended at a spurious critical point.
    pub planner_stalled: bool,
    /// Planner time at which the stall was first detected (`null` if it was not).
    pub planner_stalled_since: Option<f64>,
    /// The planner's final status (`"moving"`, `"converged"`, `"stalled"`, `"off"`).
    pub planner_status: String,
    /// Final navigation function value (`null` without the planner).
    pub planner_phi: Option<f64>,
    /// `"image"` or `"hybrid"`: the potential the planner descended (`null` without it).
    pub planner_mode: Option<String>,
    /// Largest linear speed (m/s) of the camera velocity the plan asked for,
    /// `Ad_{g_cd} V_cd` at the planner's accepted steps, over every goal's plan (`null`
    /// without the planner). The planner's status, stall and `phi` are the last plan's.
    pub max_planned_speed: Option<f64>,
    /// Largest angular speed (rad/s) of the planned camera velocity (`null` without it).
    pub max_planned_angular_speed: Option<f64>,
    /// Largest `|v|` of the commanded camera velocity `V_wc` of eq. (16), before the plant's
    /// projection and limits (m/s).
    pub max_commanded_speed: f64,
    /// Largest `|w|` of the commanded `V_wc` (rad/s).
    pub max_commanded_angular_speed: f64,
    /// Pixel noise standard deviation.
    pub noise_std: f64,
    /// Noise seed.
    pub seed: u64,
    /// How the run ended, by the first criterion of a sweep's that it fails
    /// ([`Outcome`]: a failure, `fov_violation`, `stall`, `not_converged`, else `success`);
    /// convergence is judged with the scenario's `[sweep]` tolerances, so a completed run
    /// in view and without a stall has `null` here when the file has no `[sweep]` table.
    pub outcome: Option<Outcome>,
    /// The failure that stopped the run before its end, one line (`null` for a run that
    /// completed); every other figure then covers the periods before it.
    pub failure: Option<String>,
    /// Time of the period that failed (s; `null` for a run that completed).
    pub failure_time: Option<f64>,
}

/// A completed run, or the part of a run before the period that failed ([`run_until_failure`]).
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The figures.
    pub summary: Summary,
    /// The samples kept: every period with [`run`], every [`Recording::keep_every`]-th and
    /// the last with [`run_recorded`] (none with [`Recording::summary_only`]).
    pub samples: Vec<Sample>,
    /// The final desired image `f(g_cd_f)`: the last goal's, with waypoints.
    pub f_final: Features,
    /// Every goal the run had, in order: the time it took over and its image `f(g)` (one
    /// entry, `(0, f_final)`, without waypoints), for marking each in the image plots.
    pub goal_images: Vec<(f64, Features)>,
}

/// The true pose errors at one instant and their state costs (13) against the planned and
/// the final desired pose.
struct TrueErrors {
    g_ef: Pose,
    planned: PackedState,
    fin: PackedState,
}

impl TrueErrors {
    fn at(g_cd: &Pose, g_bar: &Pose, g_cd_f: &Pose, g_co: &Pose) -> Self {
        let g_ec = g_cd.inverse_compose(g_co);
        let g_ee = g_bar.inverse_compose(g_co);
        let g_ef = g_cd_f.inverse_compose(g_co);
        Self {
            planned: se3::pack_state(&g_ec, &g_ee),
            fin: se3::pack_state(&g_ef, &g_ee),
            g_ef,
        }
    }
}

/// Whether a count is 0: a field serde leaves out then.
fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// The leg of the goal `goal` that took over at `start`, ended at `end` with the camera at
/// `g_co`.
fn leg(start: f64, end: f64, goal: &Pose, g_co: &Pose) -> Leg {
    let e = PoseDistance::between(goal, g_co);
    Leg {
        start,
        end,
        position_error: e.position,
        rotation_error_deg: e.rotation.to_degrees(),
    }
}

/// A run's goals: the waypoints, the next one to take, and what the run keeps of the goals
/// it had (their legs, their images, the speeds their plans saw, which a new plan starts
/// afresh).
struct Tour {
    waypoints: Vec<NextGoal>,
    next: usize,
    dt: f64,
    legs: Vec<Leg>,
    goal_images: Vec<(f64, Features)>,
    earlier_plans: SpeedMax,
    camera: CameraModel,
}

impl Tour {
    fn new(sc: &Scenario) -> Self {
        let n = sc.waypoints.len();
        let mut goal_images = Vec::with_capacity(n + 1);
        goal_images.push((0.0, sc.camera.project(&sc.g_cd_f)));
        Self {
            waypoints: sc.waypoints.clone(),
            next: 0,
            dt: sc.dt,
            legs: Vec::with_capacity(n + 1),
            goal_images,
            earlier_plans: SpeedMax::default(),
            camera: sc.camera.clone(),
        }
    }

    /// Whether the next waypoint is due at period `k`: its time falls on it, or the loop's
    /// estimate is within its tolerance of the goal in force (between periods, as the
    /// next command will see it).
    fn due(&self, w: &NextGoal, k: usize, lp: &VisualFeedbackLoop<Law>) -> bool {
        match w.take_over {
            TakeOver::At(at) => (at / self.dt).round() as usize == k,
            TakeOver::Reached(tolerance) => lp.goal_distance().within(&tolerance),
        }
    }

    /// Moves the loop's goal if the next waypoint is due at period `k`, the camera at
    /// `g_co`, before that period's command (the goal moves between two periods, as an
    /// application moves it); whether it moved. At most one waypoint is taken a period: the
    /// one after it is looked at from the next period on, so every waypoint's goal is
    /// commanded for a period at least (`target.g_cd` for none, if the first waypoint is
    /// met at the start). Refused, the loop is unchanged and nothing is recorded: the run
    /// ends on the old goal's leg.
    fn move_goal(
        &mut self,
        k: usize,
        lp: &mut VisualFeedbackLoop<Law>,
        g_co: &Pose,
    ) -> Result<bool, ControllerError> {
        let Some(&next) = self
            .waypoints
            .get(self.next)
            .filter(|w| self.due(w, k, &*lp))
        else {
            return Ok(false);
        };
        // The time it takes over is the period's, whatever the entry says.
        let (at, goal) = (k as f64 * self.dt, next.g_cd);
        let ended = leg(self.started(), at, lp.reference().goal(), g_co);
        let mut speeds = self.earlier_plans;
        speeds.add_plan(lp.reference().planner());
        lp.set_goal(goal)?;
        self.next += 1;
        self.earlier_plans = speeds;
        self.legs.push(ended);
        self.goal_images.push((at, self.camera.project(&goal)));
        Ok(true)
    }

    /// When the goal in force took over.
    fn started(&self) -> f64 {
        self.goal_images.last().map_or(0.0, |g| g.0)
    }

    /// The legs (with the last one's, to `end` with the camera at `g_co`, when the run had
    /// waypoints), the goals' images, the speeds of the plans before the last and the
    /// number of waypoints never taken.
    fn end(mut self, lp: &VisualFeedbackLoop<Law>, g_co: &Pose, end: f64) -> TourEnd {
        if !self.waypoints.is_empty() {
            let last = leg(self.started(), end, lp.reference().goal(), g_co);
            self.legs.push(last);
        }
        TourEnd {
            legs: self.legs,
            goal_images: self.goal_images,
            earlier_plans: self.earlier_plans,
            not_taken: self.waypoints.len() - self.next,
        }
    }
}

/// What a run keeps of its tour ([`Tour::end`]).
struct TourEnd {
    legs: Vec<Leg>,
    goal_images: Vec<(f64, Features)>,
    earlier_plans: SpeedMax,
    not_taken: usize,
}

/// Largest linear and angular speed of a sequence of twists `[v; w]`.
#[derive(Clone, Copy, Debug, Default)]
struct SpeedMax {
    linear: f64,
    angular: f64,
}

impl SpeedMax {
    fn add(&mut self, v: &Twist) {
        self.linear = self.linear.max(v.fixed_rows::<3>(0).norm());
        self.angular = self.angular.max(v.fixed_rows::<3>(3).norm());
    }

    /// Takes in the speeds a plan saw, before a new goal replaces it (each plan's figures
    /// start afresh).
    fn add_plan<const P: usize>(&mut self, plan: Option<&Planner<P>>) {
        if let Some(p) = plan {
            let r = p.report();
            self.linear = self.linear.max(r.max_linear_speed_seen);
            self.angular = self.angular.max(r.max_angular_speed_seen);
        }
    }
}

fn pose6(g: &Pose) -> [f64; 6] {
    let w = se3::log_so3(&g.r);
    [g.p[0], g.p[1], g.p[2], w[0], w[1], w[2]]
}

fn arr<const N: usize>(v: &[f64]) -> [f64; N] {
    let mut a = [0.0; N];
    a.copy_from_slice(&v[..N]);
    a
}

/// What a run does with its samples besides the summary, and who may stop it.
pub struct Recording<'a> {
    /// Every sample as a CSV row, as it is produced (no header: the caller writes it).
    pub csv: Option<&'a mut dyn io::Write>,
    /// Keep every `keep_every`-th sample in memory, and the last (1: all of them; 0: none,
    /// and without a CSV no sample is even assembled: the summary alone, as a sweep needs).
    pub keep_every: usize,
    /// Asked before every period and during the receding-horizon law's initial solve;
    /// `true` stops the run with [`SimError::Interrupted`].
    pub stop: &'a dyn Fn() -> bool,
}

impl<'a> Recording<'a> {
    /// Every sample kept in memory (`keep_every = 1`), no CSV: a run whose figures are
    /// drawn from all of it.
    pub fn all(stop: &'a dyn Fn() -> bool) -> Self {
        Self {
            csv: None,
            keep_every: 1,
            stop,
        }
    }

    /// The summary only: no CSV, no samples kept (`keep_every = 0`), so a run's memory and
    /// time are those of the loop alone (used by `pvfc sweep`, which runs thousands).
    pub fn summary_only(stop: &'a dyn Fn() -> bool) -> Self {
        Self {
            csv: None,
            keep_every: 0,
            stop,
        }
    }
}

/// Streams a sample to the CSV, if there is one, and keeps it if it is every
/// `keep_every`-th (`k` its period index) or the `last`.
fn record_sample(
    recording: &mut Recording<'_>,
    samples: &mut Vec<Sample>,
    keep_every: usize,
    last: bool,
    sample: Sample,
    k: usize,
) -> Result<(), SimError> {
    if let Some(w) = recording.csv.as_deref_mut() {
        write_row(w, &sample).map_err(|e| SimError::Write(e.to_string()))?;
    }
    if keep_every > 0 && (k.is_multiple_of(keep_every) || last) {
        samples.push(sample);
    }
    Ok(())
}

/// Runs a scenario to its end, keeping every sample in memory (short runs, tests, the
/// paper's reproduction). `progress` is called with the fraction done, about every
/// hundredth of the run.
pub fn run(scenario: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<RunResult, SimError> {
    run_recorded(scenario, Recording::all(&|| false), progress)
}

/// Runs a scenario to its end, streaming its samples as [`Recording`] says; memory does not
/// grow with the duration beyond the samples it is asked to keep. A run that stops early
/// is its error alone; [`run_until_failure`] keeps what came before.
pub fn run_recorded(
    scenario: &Scenario,
    recording: Recording<'_>,
    progress: &mut dyn FnMut(f64),
) -> Result<RunResult, SimError> {
    let run = run_until_failure(scenario, recording, progress)?;
    match run.failure {
        None => Ok(run.result),
        Some(e) => Err(e),
    }
}

/// A run that went as far as it could: to its end (`failure` is `None`), or to a period
/// that failed, with the summary and samples of every period before that one (the summary
/// names the failure). A failure is often what one wants to look at, so its history is
/// not thrown away.
#[derive(Clone, Debug)]
pub struct Run {
    /// The run's figures and samples, up to its end or to the failure.
    pub result: RunResult,
    /// What stopped the run before its end.
    pub failure: Option<SimError>,
}

/// Runs a scenario as [`run_recorded`] does, but keeps the periods before a failure: the
/// error is `Err` only for a run that could not start (the law, planner, camera or loop
/// refused to be built, or the first period failed) or was interrupted by
/// [`Recording::stop`], since an interrupted run is abandoned, not looked at.
pub fn run_until_failure(
    scenario: &Scenario,
    mut recording: Recording<'_>,
    progress: &mut dyn FnMut(f64),
) -> Result<Run, SimError> {
    let sc = scenario;
    let keep_every = recording.keep_every;
    let assemble = keep_every > 0 || recording.csv.is_some();
    let model = sc.camera.clone();
    let dt = sc.dt;
    let steps = sc.steps();
    // The loop is the scenario's controller as anyone else builds it; the sensor, after it,
    // is the simulation's alone.
    let mut lp = visual_loop(sc)?;
    let mut sensor = Camera::new(model.clone(), sc.sensor, dt).map_err(SimError::Camera)?;
    let mut plant = Plant::new(sc.plant, sc.g_co0);
    let mut tour = Tour::new(sc);

    let mut samples = Vec::with_capacity(match keep_every {
        0 => 0,
        k => steps.div_ceil(k) + 1,
    });
    let mut cost_planned = CostIntegral::default();
    let mut cost_final = CostIntegral::default();
    let mut fov = FovStats::new(model.point_count());
    let mut times = Box::<UpdateTimes>::default();
    let (mut max_res, mut sum_res) = (0.0f64, 0.0);
    // GMRES directions of the receding-horizon law's updates: their sum and the most.
    let mut directions = (0usize, 0usize);
    let mut commanded = SpeedMax::default();
    let report_every = (steps / 100).max(1);
    let w = &sc.weights();

    // The true errors at the end of one period are those at the start of the next, so each
    // instant is evaluated once.
    let mut start = TrueErrors::at(
        lp.reference().pose(),
        lp.observer().estimate(),
        lp.reference().goal(),
        plant.pose(),
    );
    // Periods completed; the loop's `?` ends the periods, not the function.
    let mut periods = 0;
    let failure = (|| -> Result<(), SimError> {
        for k in 0..steps {
            let t = k as f64 * dt;
            if (recording.stop)() {
                return Err(SimError::Interrupted { time: t });
            }
            let g_co = *plant.pose();
            let ctl = |source| SimError::Controller { time: t, source };
            if tour.move_goal(k, &mut lp, &g_co).map_err(ctl)? {
                // The period starts against the new goal; the reference did not move.
                start = TrueErrors::at(
                    lp.reference().pose(),
                    lp.observer().estimate(),
                    lp.reference().goal(),
                    &g_co,
                );
            }
            let f_meas = sensor.measure(t, &g_co).map_err(SimError::Camera)?;
            let f_true = model.project(&g_co);
            let g_bar = *lp.observer().estimate();

            // The controller's work of one period, timed: observer, law, reference, (16).
            let t0 = Instant::now();
            // The stop is asked during the law's initial solve too, which a heavy start can
            // make last minutes.
            let out = lp
                .command_with_stop(t, &f_meas, recording.stop)
                .map_err(|e| match e {
                    ControllerError::Solver(SolverError::Stopped { .. }) => {
                        SimError::Interrupted { time: t }
                    }
                    e => ctl(e),
                })?;
            let update_us = t0.elapsed().as_secs_f64() * 1e6;

            commanded.add(&out.v_wc);
            let v_exec = plant.executed(&out.v_wc);
            let v_obs: Twist = match sc.plant.observer_velocity {
                ObserverVelocity::Applied => v_exec,
                ObserverVelocity::Commanded => out.v_wc,
            };
            lp.commit(&v_obs).map_err(ctl)?;
            let v_actual = plant.actual(&v_exec);
            plant.propagate(&v_actual, dt);

            // True errors at both ends of the period.
            let end = TrueErrors::at(
                lp.reference().pose(),
                lp.observer().estimate(),
                lp.reference().goal(),
                plant.pose(),
            );
            // Cost (29) of the period, the input held: l(x, u) at both ends (see metrics).
            let cost_at = |x: &PackedState| stage_cost(w, x, &out.u);
            cost_planned.add(
                t,
                dt,
                cost_at(&start.planned),
                cost_at(&end.planned),
                sc.cost_interval,
            );
            cost_final.add(
                t,
                dt,
                cost_at(&start.fin),
                cost_at(&end.fin),
                sc.cost_interval,
            );
            fov.add(model.fov(), f_true.as_slice(), dt);

            let status = lp.law().solver_status();
            let residual = status.map_or(0.0, |s| s.optimality);
            if let Some(s) = status {
                directions.0 += s.gmres_iterations;
                directions.1 = directions.1.max(s.gmres_iterations);
            }
            max_res = max_res.max(residual);
            sum_res += residual;
            times.add(update_us);
            if assemble {
                let x = error_state(&start.planned);
                record_sample(
                    &mut recording,
                    &mut samples,
                    keep_every,
                    k + 1 == steps,
                    Sample {
                        t,
                        x: arr(x.as_slice()),
                        x_est: arr(out.estimate.x.as_slice()),
                        x_norm: x.norm(),
                        u: arr(out.u.as_slice()),
                        v_wc: arr(out.v_wc.as_slice()),
                        v_applied: arr(v_actual.as_slice()),
                        f: f_true,
                        f_meas,
                        g_cd: pose6(&out.g_cd),
                        g_bar: pose6(&g_bar),
                        g_co: pose6(&g_co),
                        e_f: arr(start.g_ef.error_vector().as_slice()),
                        residual,
                        update_us,
                        phi: out.planner.map_or(f64::NAN, |r| r.phi),
                    },
                    k,
                )?;
            }
            if (k + 1) % report_every == 0 {
                progress((k + 1) as f64 / steps as f64);
            }
            start = end;
            periods = k + 1;
        }
        Ok(())
    })()
    .err();
    let failure = match failure {
        Some(e @ SimError::Interrupted { .. }) => return Err(e),
        Some(e) if periods == 0 => return Err(e),
        other => other,
    };

    let g_err = PoseDistance::between(lp.reference().goal(), plant.pose());
    let TourEnd {
        legs,
        goal_images,
        earlier_plans,
        not_taken,
    } = tour.end(&lp, plant.pose(), periods as f64 * dt);
    let (planned, planner_status, stalled_since, planner_phi) = match lp.reference().planner() {
        None => (None, "off", None, None),
        Some(p) => {
            let r = p.report();
            let mut speeds = earlier_plans;
            speeds.add_plan(Some(p));
            let planned = Some((
                p.config().mode.name().to_string(),
                speeds.linear,
                speeds.angular,
            ));
            let (status, since) = match r.status {
                PlannerStatus::Moving => ("moving", None),
                PlannerStatus::Converged => ("converged", None),
                PlannerStatus::Stalled { since, .. } => ("stalled", Some(since)),
            };
            (planned, status, since, Some(r.phi))
        }
    };
    let n = periods.max(1) as f64;
    let start_report = lp.law().start_report();
    let mut summary = Summary {
        scenario: sc.name.clone(),
        controller: sc.law.name().to_string(),
        model: (sc.law == LawKind::Rhc).then(|| sc.parameters.model().name().to_string()),
        planner: if sc.planner.is_some() { "on" } else { "off" }.to_string(),
        horizon: (sc.law == LawKind::Rhc).then_some(sc.rhc.tf),
        cost_planned: cost_planned.value,
        cost_final: cost_final.value,
        // A stopped run's cost covers only the periods before the failure.
        cost_interval: match failure {
            Some(_) => sc.cost_interval.min(periods as f64 * dt),
            None => sc.cost_interval,
        },
        duration: periods as f64 * dt,
        max_abs_eta: fov.max(),
        seconds_outside_fov: fov.seconds_any_outside,
        points: fov
            .max_abs_eta()
            .iter()
            .zip(fov.seconds_outside())
            .map(|(&max_abs_eta, &seconds_outside)| PointFov {
                max_abs_eta,
                seconds_outside,
            })
            .collect(),
        final_position_error: g_err.position,
        final_rotation_error_deg: g_err.rotation.to_degrees(),
        legs,
        waypoints_not_taken: not_taken,
        start_cost: start_report.map(|r| r.cost),
        start_min_eigenvalue: start_report.map(|r| r.min_eigenvalue),
        start_is_minimum: start_report.map(|r| r.is_minimum),
        max_residual: max_res,
        mean_residual: sum_res / n,
        mean_gmres_directions: (sc.law == LawKind::Rhc).then_some(directions.0 as f64 / n),
        max_gmres_directions: (sc.law == LawKind::Rhc).then_some(directions.1),
        mean_update_us: times.mean(),
        median_update_us: times.quantile(0.5),
        p99_update_us: times.quantile(0.99),
        max_update_us: times.max(),
        planner_stalled: stalled_since.is_some(),
        planner_stalled_since: stalled_since,
        planner_status: planner_status.to_string(),
        planner_phi,
        planner_mode: planned.as_ref().map(|p| p.0.clone()),
        max_planned_speed: planned.as_ref().map(|p| p.1),
        max_planned_angular_speed: planned.as_ref().map(|p| p.2),
        max_commanded_speed: commanded.linear,
        max_commanded_angular_speed: commanded.angular,
        noise_std: sc.sensor.noise_std,
        seed: sc.sensor.seed,
        outcome: None,
        failure: failure.as_ref().map(|e| text::one_line(&e.to_string())),
        failure_time: failure.is_some().then_some(periods as f64 * dt),
    };
    let tolerances = sc.sweep.as_ref().map(Tolerances::of);
    summary.outcome = match &failure {
        Some(e) => Some(Outcome::of_error(e)),
        None => Outcome::of_completed(&summary, tolerances),
    };
    Ok(Run {
        result: RunResult {
            summary,
            samples,
            f_final: goal_images
                .last()
                .map_or_else(|| model.project(&sc.g_cd_f), |g| g.1),
            goal_images,
        },
        failure,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pvfc::cgmres::SolverError;

    #[test]
    fn a_controller_failure_states_its_time_once() {
        let at = |source| SimError::Controller { time: 0.87, source }.to_string();
        let diverged = at(ControllerError::Solver(SolverError::Diverged {
            residual: 0.2,
            bound: 0.19,
            t: 0.87,
            state: None,
        }));
        assert_eq!(diverged.matches("t = ").count(), 1, "{diverged}");
        assert!(diverged.contains("diverged at t = 0.87"), "{diverged}");
        let planner = at(ControllerError::Planner(PlannerError::TooManySteps {
            time: 0.8712,
            steps: 3,
        }));
        assert_eq!(planner.matches("t = ").count(), 1, "{planner}");
        assert!(planner.contains("planner at t = 0.8712 s"), "{planner}");
        // A failure that does not say when: the period's time in front.
        let input = at(ControllerError::NonFiniteInput {
            index: 3,
            value: f64::NAN,
        });
        assert!(
            input.starts_with("at t = 0.87 s: controller: input u[3]"),
            "{input}"
        );
    }
}
