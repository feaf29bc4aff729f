//! One client's control loop: a request line in, one reply line out.

use pvfc::camera::Fov;
use pvfc::cgmres::Status;
use pvfc::controller::{ControlLaw, ControllerError, StepOutput, VisualFeedbackLoop};
use pvfc::planner::{PlannerReport, PlannerStatus};
use pvfc::se3::PoseDistance;
use pvfc_sim::control::{Law, visual_loop};
use pvfc_sim::scenario::TakeOver;
use pvfc_sim::{Scenario, SimError};
use serde::Serialize;

use crate::protocol::{
    self, ErrorKind, PROTOCOL_VERSION, PoseOut, Refusal, Request, write_error, write_ok,
};
use crate::server::Limits;

/// What `{"info": null}` answers: the scenario's loop and the server's limits, built once
/// per server.
#[derive(Clone, Debug, Serialize)]
pub struct Info {
    /// [`PROTOCOL_VERSION`].
    pub protocol: u32,
    /// The scenario's `name`.
    pub name: String,
    /// The scenario's `description`.
    pub description: String,
    /// The control period (s): one command and one commit (or one step or skip) per period,
    /// with `t` advancing by it.
    pub dt: f64,
    /// The number of target points; a command's `features` has twice as many values.
    pub points: usize,
    /// `"rhc"` or `"passivity"`.
    pub law: &'static str,
    /// The receding-horizon law's model (`controller.model`).
    pub model: &'static str,
    /// Whether the reference is the navigation-function planner (else the constant goal).
    pub planner: bool,
    /// The camera model, for a client that projects its own image.
    pub camera: CameraInfo,
    /// The observer's initial estimate (`initial.g_bar`).
    pub g_bar0: PoseOut,
    /// The goal at the start (`target.g_cd`).
    pub g_cd_f: PoseOut,
    /// The scenario's later goals (`target.waypoints`). The server does not apply them: a
    /// client moves the goal with `set_goal`.
    pub waypoints: Vec<WaypointInfo>,
    /// For a client that simulates the camera as `pvfc simulate` does: the true start
    /// (`initial.g_co`), which the loop does not know.
    pub g_co0: PoseOut,
    /// The scenario's `time.duration` (s).
    pub duration: f64,
    /// Its periods, `duration / dt`.
    pub steps: usize,
    /// The longest request line the server reads (bytes, without the newline).
    pub max_line_bytes: usize,
    /// How long the server waits for a complete request line (s) before it closes the
    /// connection.
    pub idle_timeout: f64,
}

/// The camera model of [`Info`].
#[derive(Clone, Debug, Serialize)]
pub struct CameraInfo {
    /// `[lx, ly]` (px).
    pub intrinsics: [f64; 2],
    /// The field of view (px).
    pub fov: FovInfo,
    /// The target points in the object frame (m).
    pub points: Vec<[f64; 3]>,
}

/// A field of view, `x_min < fx < x_max`, `y_min < fy < y_max` (px).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FovInfo {
    /// Smallest visible `fx`.
    pub x_min: f64,
    /// Largest visible `fx`.
    pub x_max: f64,
    /// Smallest visible `fy`.
    pub y_min: f64,
    /// Largest visible `fy`.
    pub y_max: f64,
}

impl From<&Fov> for FovInfo {
    fn from(f: &Fov) -> Self {
        Self {
            x_min: f.x_min,
            x_max: f.x_max,
            y_min: f.y_min,
            y_max: f.y_max,
        }
    }
}

/// One of the scenario's later goals.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct WaypointInfo {
    /// When the simulator moves the goal (s), for a timed waypoint.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at: Option<f64>,
    /// For a waypoint the simulator takes once the goal before it is reached: how near the
    /// loop's `goal_distance` must come (`position` in m, `rotation` in rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reached_within: Option<PoseDistance>,
    /// The goal.
    pub g_cd: PoseOut,
}

impl Info {
    /// The scenario's figures with the server's limits.
    pub fn new(sc: &Scenario, limits: &Limits) -> Self {
        let [lx, ly] = sc.camera.intrinsics();
        Self {
            protocol: PROTOCOL_VERSION,
            name: sc.name.clone(),
            description: sc.description.clone(),
            dt: sc.dt,
            points: sc.camera.point_count(),
            law: sc.law.name(),
            model: sc.parameters.model().name(),
            planner: sc.planner.is_some(),
            camera: CameraInfo {
                intrinsics: [lx, ly],
                fov: sc.camera.fov().into(),
                points: sc.camera.points().to_vec(),
            },
            g_bar0: (&sc.g_bar0).into(),
            g_cd_f: (&sc.g_cd_f).into(),
            waypoints: sc
                .waypoints
                .iter()
                .map(|w| {
                    let (at, reached_within) = match w.take_over {
                        TakeOver::At(at) => (Some(at), None),
                        TakeOver::Reached(tolerance) => (None, Some(tolerance)),
                    };
                    WaypointInfo {
                        at,
                        reached_within,
                        g_cd: (&w.g_cd).into(),
                    }
                })
                .collect(),
            g_co0: (&sc.g_co0).into(),
            duration: sc.duration,
            steps: sc.steps(),
            max_line_bytes: limits.max_line_bytes,
            idle_timeout: limits.idle_timeout.as_secs_f64(),
        }
    }
}

/// The reply to a command or a step: what the period produced.
#[derive(Serialize)]
struct PeriodOut<'a> {
    /// The camera velocity `V_wc` to hold over the period, `[v; w]` (m/s, rad/s).
    v_wc: &'a [f64],
    /// The input `u = [u_c; u_e]` of the error system.
    u: &'a [f64],
    /// `V_cd` held over the period.
    v_cd: &'a [f64],
    /// `g_cd` at the start of the period.
    g_cd: PoseOut,
    /// The image the observer predicted (px).
    f_bar: &'a [f64],
    /// The receding-horizon solver's health (`null` for the passivity law).
    solver: Option<SolverOut>,
    /// The planner's report at the end of the period (`null` without a planner).
    planner: Option<PlannerOut>,
}

#[derive(Serialize)]
struct SolverOut {
    t: f64,
    horizon: f64,
    optimality: f64,
    residual: f64,
    gmres_residual: f64,
    gmres_iterations: usize,
}

impl From<&Status> for SolverOut {
    fn from(s: &Status) -> Self {
        Self {
            t: s.t,
            horizon: s.horizon,
            optimality: s.optimality,
            residual: s.residual,
            gmres_residual: s.gmres_residual,
            gmres_iterations: s.gmres_iterations,
        }
    }
}

#[derive(Serialize)]
struct PlannerOut {
    status: &'static str,
    time: f64,
    phi: f64,
    gradient_norm: f64,
    fov_margin: f64,
    min_fov_margin: f64,
    max_abs_eta: f64,
    /// When the plan stalled (`null` unless `status` is `"stalled"`).
    stalled_since: Option<f64>,
}

impl From<&PlannerReport> for PlannerOut {
    fn from(r: &PlannerReport) -> Self {
        let (status, stalled_since) = match r.status {
            PlannerStatus::Moving => ("moving", None),
            PlannerStatus::Converged => ("converged", None),
            PlannerStatus::Stalled { since, .. } => ("stalled", Some(since)),
        };
        Self {
            status,
            time: r.time,
            phi: r.phi,
            gradient_norm: r.gradient_norm,
            fov_margin: r.fov_margin,
            min_fov_margin: r.min_fov_margin,
            max_abs_eta: r.max_abs_eta,
            stalled_since,
        }
    }
}

/// One client's loop, built afresh from the scenario, as `pvfc simulate` builds it
/// ([`visual_loop`]).
pub struct Session<'a> {
    lp: VisualFeedbackLoop<Law>,
    info: &'a Info,
}

impl<'a> Session<'a> {
    /// A new loop for the scenario `sc`, whose [`Info`] is `info`.
    pub fn new(sc: &Scenario, info: &'a Info) -> Result<Self, SimError> {
        Ok(Self {
            lp: visual_loop(sc)?,
            info,
        })
    }

    /// The loop (for a program that embeds the session).
    pub fn visual_loop(&self) -> &VisualFeedbackLoop<Law> {
        &self.lp
    }

    /// Answers one request line (without its newline), appending one reply line (with its
    /// newline) to `out`. `stop` is asked during a long initial solve (the first command),
    /// which it ends with the kind `stopped`. Never panics on any input.
    pub fn handle(&mut self, line: &[u8], stop: &dyn Fn() -> bool, out: &mut Vec<u8>) {
        match protocol::parse(line, self.info.points) {
            Ok(request) => self.run(&request, stop, out),
            Err(refusal) => write_error(out, &refusal),
        }
    }

    /// Runs one parsed request, appending its reply to `out`.
    pub fn run(&mut self, request: &Request, stop: &dyn Fn() -> bool, out: &mut Vec<u8>) {
        let refused = |out: &mut Vec<u8>, e: ControllerError| write_error(out, &(&e).into());
        let done = |out: &mut Vec<u8>, r: Result<(), ControllerError>| match r {
            Ok(()) => write_ok(out, &()),
            Err(e) => refused(out, e),
        };
        match request {
            Request::Command { t, features } => match self.lp.command_with_stop(*t, features, stop)
            {
                Ok(period) => self.write_period(out, &period),
                Err(e) => refused(out, e),
            },
            Request::Step { t, features } => match self.lp.step_with_stop(*t, features, stop) {
                Ok(period) => self.write_period(out, &period),
                Err(e) => refused(out, e),
            },
            Request::Commit { v_wc } => done(out, self.lp.commit(v_wc)),
            Request::Skip { v_wc } => done(out, self.lp.skip(v_wc)),
            Request::SetEstimate(g) => done(out, self.lp.set_estimate(*g)),
            Request::SetGoal(g) => done(out, self.lp.set_goal(*g)),
            Request::Goal => write_ok(out, &PoseOut::from(self.lp.reference().goal())),
            Request::Estimate => write_ok(out, &PoseOut::from(self.lp.observer().estimate())),
            Request::GoalDistance => write_ok(out, &self.lp.goal_distance()),
            Request::Reset => {
                self.lp.law_mut().reset();
                write_ok(out, &());
            }
            Request::Info => write_ok(out, self.info),
        }
    }

    fn write_period(&self, out: &mut Vec<u8>, p: &StepOutput) {
        write_ok(
            out,
            &PeriodOut {
                v_wc: p.v_wc.as_slice(),
                u: p.u.as_slice(),
                v_cd: p.v_cd.as_slice(),
                g_cd: (&p.g_cd).into(),
                f_bar: &p.f_bar,
                solver: self.lp.law().solver_status().map(SolverOut::from),
                planner: p.planner.as_ref().map(PlannerOut::from),
            },
        );
    }
}

/// A refusal that ends a connection, as a reply line.
pub(crate) fn closing(out: &mut Vec<u8>, kind: ErrorKind, message: String) {
    write_error(out, &Refusal::new(kind, message));
}
