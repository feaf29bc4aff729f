//! The visual feedback loop through C: the observer, the reference (the navigation-function
//! planner or a constant target), a controller's receding-horizon law and the camera
//! velocity (16), one control period at a time, from the measured image to the velocity to
//! command (the Rust `pvfc::controller::VisualFeedbackLoop`). A C program that has a camera
//! and a robot needs nothing else of the method: it measures the features, calls
//! `pvfc_loop_command`, has the robot execute `v_wc` for a period and reports what it did
//! execute with `pvfc_loop_commit`.
//!
//! The loop takes over a controller made by `pvfc_controller_new` or
//! `pvfc_controller_new_model`, whose settings give the control period; the controller
//! stays reachable through `pvfc_loop_controller` for everything it reports (status,
//! start report, input sequence, predicted states) and for a reset.

use std::ptr;

use pvfc::camera::{
    CameraError, CameraModel, DEFAULT_CAPACITY, DepthError, Features, Fov, MIN_POINTS,
};
use pvfc::cgmres::{SolverError, Status};
use pvfc::controller::{ControlLaw, ControllerError, Reference, StepOutput, VisualFeedbackLoop};
use pvfc::kernels::visual_servo::{NU, NX};
use pvfc::nalgebra::{Matrix3, Vector3};
use pvfc::observer::{Estimate, VisualMotionObserver};
use pvfc::planner::{Gains, Planner, PlannerConfig, PlannerMode, PlannerStatus};
use pvfc::se3::{ErrorState, Pose, PoseDistance, Twist};

use crate::{CEnum, Failure, PvfcController, PvfcSolverStatus, PvfcStatus, guard, read};

/// The most feature points a camera of the loop may have (its fewest is 3).
pub const PVFC_MAX_POINTS: usize = 16;
const _: () = assert!(PVFC_MAX_POINTS == DEFAULT_CAPACITY);

/// The most feature values an image holds: two per point, `(f_x, f_y)` in pixels.
pub const PVFC_MAX_FEATURES: usize = 32;
const _: () = assert!(PVFC_MAX_FEATURES == 2 * PVFC_MAX_POINTS);

/// A rigid pose `g = (R, p)`, acting on a point `q` as `R q + p`: `g_ab` maps coordinates in
/// frame `b` to frame `a` (`g_co`: the object seen from the camera).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcPose {
    /// The rotation matrix `R`, row by row: `rotation[i][j]` is `R_ij`. Refused unless
    /// `|R^T R - I| + |det R - 1|` is at most 1e-9.
    pub rotation: [[f64; 3]; 3],
    /// The translation `p` in m.
    pub position: [f64; 3],
}

impl PvfcPose {
    /// The pose, checked as every pose the library is given.
    fn checked(&self, argument: &'static str) -> Result<Pose, Failure> {
        let r = Matrix3::from_fn(|i, j| self.rotation[i][j]);
        let pose = Pose::new(r, Vector3::from(self.position));
        pose.check()
            .map_err(|error| Failure::Pose { argument, error })?;
        Ok(pose)
    }
}

impl From<&Pose> for PvfcPose {
    fn from(g: &Pose) -> Self {
        Self {
            rotation: std::array::from_fn(|i| std::array::from_fn(|j| g.r[(i, j)])),
            position: g.p.into(),
        }
    }
}

/// How far one pose is from another: the translation norm and the rotation angle of `a^-1
/// b` (`pvfc_loop_goal_distance`: from the goal to the loop's estimate).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcPoseDistance {
    /// `|p|` of `a^-1 b`, in m.
    pub position: f64,
    /// The rotation angle of `a^-1 b`, in rad (0 to pi).
    pub rotation: f64,
}

impl From<PoseDistance> for PvfcPoseDistance {
    fn from(d: PoseDistance) -> Self {
        Self {
            position: d.position,
            rotation: d.rotation,
        }
    }
}

/// The field of view: the open rectangle `x_min < f_x < x_max`, `y_min < f_y < y_max` in
/// pixels.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcFov {
    /// Smallest visible `f_x`.
    pub x_min: f64,
    /// Largest visible `f_x`.
    pub x_max: f64,
    /// Smallest visible `f_y`.
    pub y_min: f64,
    /// Largest visible `f_y`.
    pub y_max: f64,
}

/// The camera and its target: the pinhole projection `f_i = (lx x_i / z_i, ly y_i / z_i)`
/// of the points `g_co p_oi = (x_i, y_i, z_i)` (eq. (4)), and the field of view the planner
/// keeps them in. The paper's simulation: 4 points (a 10 cm square with one corner lifted 5
/// cm), `lx = ly = 1000` px, the view `(-240, 240) x (-320, 320)` px.
///
/// Image coordinates are centred on the optical axis, with no principal point, skew or
/// distortion: a calibrated camera's pixel `(u, v)`, undistorted, with principal point
/// `(c_x, c_y)` and focal lengths `f_x, f_y` in pixels, is `f = (u - c_x, v - c_y)` with
/// `lx = f_x`, `ly = f_y`; a `W x H` image's view is `(-c_x, W - c_x) x (-c_y, H - c_y)`.
/// The depth `z_i` may be positive (the usual camera frame: `z` along the optical axis
/// towards the scene) or negative (the paper's frame: its target at `z = -1.35` m, where a
/// point at positive `x` is imaged at negative `f_x`), one sign for the whole target at
/// every pose (docs/notes/conventions.md).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcCamera {
    /// The number of points `n`, 3 to `PVFC_MAX_POINTS`: the first `n` of `points` are
    /// read, the others ignored.
    pub point_count: usize,
    /// The points `p_oi` in the object frame, in m: finite and not (nearly) on one line.
    pub points: [[f64; 3]; PVFC_MAX_POINTS],
    /// The horizontal intrinsic `lx` (focal length times pixel density, px), finite > 0.
    pub lx: f64,
    /// The vertical intrinsic `ly` (px), finite > 0.
    pub ly: f64,
    /// The field of view: finite, `min < max` on each axis.
    pub fov: PvfcFov,
}

impl PvfcCamera {
    /// The camera model, with the camera module's own checks (the first refusal named).
    fn model(&self) -> Result<CameraModel, Failure> {
        let n = self.point_count;
        if n > PVFC_MAX_POINTS {
            return Err(Failure::Camera(CameraError::PointCount {
                got: n,
                min: MIN_POINTS,
                capacity: PVFC_MAX_POINTS,
            }));
        }
        CameraModel::new(&self.points[..n], self.lx, self.ly, self.fov()).map_err(Failure::Camera)
    }

    fn fov(&self) -> Fov {
        let PvfcFov {
            x_min,
            x_max,
            y_min,
            y_max,
        } = self.fov;
        Fov {
            x_min,
            x_max,
            y_min,
            y_max,
        }
    }
}

/// Which potential the planner descends (the Rust `pvfc::planner::PlannerMode`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcPlannerMode {
    /// The paper's image-space navigation function. The default. Stalls on a coplanar
    /// target.
    Image = 0,
    /// The image potential plus `pose_weight` times the pose energy: converges on coplanar
    /// targets too.
    Hybrid = 1,
}

const _: () = assert!(size_of::<PvfcPlannerMode>() == size_of::<u32>());

mirror_enum!(PvfcPlannerMode <=> PlannerMode {
    Image = "PVFC_PLANNER_MODE_IMAGE",
    Hybrid = "PVFC_PLANNER_MODE_HYBRID",
});

/// Gains and numerical settings of the navigation-function planner (the Rust
/// `pvfc::planner::PlannerConfig`). Fill it with
/// `pvfc_planner_settings_default`, then change fields; `pvfc_loop_new` checks every field
/// and names the first bad one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcPlannerSettings {
    /// `k_cd` of eq. (24), the plan's gain (> 0). Default 6e6, the paper's.
    pub k_cd: f64,
    /// `kappa` of eq. (31), the navigation function's exponent (> 0). Default 2.
    pub kappa: f64,
    /// `K_s = ks I` of eq. (33), the image error's weight (> 0), when `ks_count` is 0.
    /// Default 0.1.
    pub ks: f64,
    /// 0 (the default) for `ks` on every image coordinate; otherwise `2 n`, the number of
    /// `ks_per_feature` values read, `n` the camera's points.
    pub ks_count: usize,
    /// The diagonal of `K_s` coordinate by coordinate, `(k_x1, k_y1, k_x2, ...)`, each > 0;
    /// read only where `ks_count` says.
    pub ks_per_feature: [f64; PVFC_MAX_FEATURES],
    /// Relative tolerance of the integrator's local error per step (> 0). Default 1e-8.
    pub rtol: f64,
    /// Absolute tolerance of the local error per step, m and rad (> 0). Default 1e-10.
    pub atol: f64,
    /// Most integrator steps within one period (>= 1). Default 200000.
    pub max_steps_per_advance: usize,
    /// `phi` below which the plan counts as converged (> 0). Default 1e-12.
    pub converged_phi: f64,
    /// Relative decay rate `-phi'/phi` (1/s) below which a plan that has not converged
    /// counts as stalled (> 0). Default 1e-3.
    pub stall_rate: f64,
    /// The potential. Default `PVFC_PLANNER_MODE_IMAGE`.
    pub mode: PvfcPlannerMode,
    /// `beta`, the pose energy's weight in the hybrid mode (> 0, read in either mode).
    /// Default 0.01.
    pub pose_weight: f64,
    /// Largest linear speed (m/s) of the camera velocity the plan asks for (> 0);
    /// `INFINITY`, the default, for none.
    pub max_linear_speed: f64,
    /// Largest angular speed (rad/s) of the planned camera velocity (> 0); `INFINITY`, the
    /// default, for none.
    pub max_angular_speed: f64,
}

impl From<PlannerConfig> for PvfcPlannerSettings {
    fn from(c: PlannerConfig) -> Self {
        let limit = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
        let mut ks_per_feature = [0.0; PVFC_MAX_FEATURES];
        let (ks, ks_count) = match c.gains {
            Gains::Uniform(k) => (k, 0),
            Gains::PerFeature(k) => {
                ks_per_feature[..k.len()].copy_from_slice(&k);
                (0.0, k.len())
            }
        };
        Self {
            k_cd: c.k_cd,
            kappa: c.kappa,
            ks,
            ks_count,
            ks_per_feature,
            rtol: c.rtol,
            atol: c.atol,
            max_steps_per_advance: c.max_steps_per_advance,
            converged_phi: c.converged_phi,
            stall_rate: c.stall_rate,
            mode: c.mode.into(),
            pose_weight: c.pose_weight,
            max_linear_speed: limit(c.max_linear_speed),
            max_angular_speed: limit(c.max_angular_speed),
        }
    }
}

/// Reads a planner settings struct written by C for a camera of `points` points, field by
/// field (its `mode` may hold any integer), and checks it: the first value out of range
/// (the planner's own checks, named by the struct's fields) or a count of per-feature gains
/// that is not the camera's.
///
/// # Safety
///
/// `s` is non-NULL, aligned and valid for reads of a `PvfcPlannerSettings` (any bytes).
unsafe fn read_planner_settings(
    s: *const PvfcPlannerSettings,
    points: usize,
) -> Result<PlannerConfig, Failure> {
    let limit = |v: f64| (v != f64::INFINITY).then_some(v);
    let gains = match number!(s, ks_count) {
        0 => Gains::Uniform(number!(s, ks)),
        n if n == 2 * points => {
            let values: [f64; PVFC_MAX_FEATURES] = number!(s, ks_per_feature);
            let gains = Features::from_slice(&values[..n]).map_err(Failure::Camera)?;
            Gains::PerFeature(gains)
        }
        given => {
            return Err(Failure::GainCount {
                given,
                expected: 2 * points,
            });
        }
    };
    let config = PlannerConfig {
        k_cd: number!(s, k_cd),
        kappa: number!(s, kappa),
        gains,
        rtol: number!(s, rtol),
        atol: number!(s, atol),
        max_steps_per_advance: number!(s, max_steps_per_advance),
        converged_phi: number!(s, converged_phi),
        stall_rate: number!(s, stall_rate),
        // Refused as a planner setting (`PVFC_STATUS_INVALID_PLANNER_SETTINGS`), as the
        // struct's other fields are.
        mode: choice!(s, mode, PvfcPlannerMode, PlannerChoice),
        pose_weight: number!(s, pose_weight),
        max_linear_speed: limit(number!(s, max_linear_speed)),
        max_angular_speed: limit(number!(s, max_angular_speed)),
    };
    match config.problems().next() {
        Some(problem) => Err(Failure::PlannerSetting(problem)),
        None => Ok(config),
    }
}

/// Where the plan stands after a period.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcPlanStatus {
    /// No plan: the loop's reference is the constant target.
    None = 0,
    /// Still descending the navigation function.
    Moving = 1,
    /// `phi` is below `converged_phi`: the planned image is the final one to tolerance.
    Converged = 2,
    /// The plan has stopped at a spurious critical point and will not reach the goal
    /// (a coplanar target in the image mode): use `PVFC_PLANNER_MODE_HYBRID`.
    Stalled = 3,
}

/// What one control period produced (the Rust `pvfc::controller::StepOutput`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcLoopOutput {
    /// The camera velocity `V_wc` (eq. (16)) to hold over the period: the camera's body
    /// velocity `(v, w)`, m/s and rad/s, in the camera frame. With a static target, a
    /// camera that executes it for `dt` moves the relative pose to `exp(-V_wc^ dt) g_co`.
    pub v_wc: [f64; 6],
    /// The error system's input `u = [u_c; u_e]` the law chose.
    pub u: [f64; NU],
    /// The planned velocity `V_cd` held over the period (zero for a constant target).
    pub v_cd: [f64; 6],
    /// The desired relative pose `g_cd` at the period's start.
    pub g_cd: PvfcPose,
    /// The observer's estimate `gbar` of `g_co` at the period's start.
    pub g_bar: PvfcPose,
    /// The state `X` the law predicted from, `[p_ec, q_ec, p_ee, q_ee]`, as
    /// `pvfc_controller_update` takes it.
    pub state: [f64; NX],
    /// The image `fbar = f(gbar)` the observer predicted, two values per point (the first
    /// `2 n` are set, the rest zero).
    pub f_bar: [f64; PVFC_MAX_FEATURES],
    /// The health of the solver's update.
    pub status: PvfcSolverStatus,
    /// Where the plan stands at the period's end.
    pub plan: PvfcPlanStatus,
    /// The plan's navigation function `phi` at the period's end (0 without a plan).
    pub plan_phi: f64,
    /// The smallest distance in pixels from a planned feature to the edge of the view, at
    /// the period's end (negative outside; `INFINITY` without a plan).
    pub plan_fov_margin: f64,
}

impl PvfcLoopOutput {
    fn of(out: &StepOutput, g_bar: &Pose, status: &Status) -> Self {
        let mut f_bar = [0.0; PVFC_MAX_FEATURES];
        f_bar[..out.f_bar.len()].copy_from_slice(&out.f_bar);
        let (plan, plan_phi, plan_fov_margin) = match &out.planner {
            None => (PvfcPlanStatus::None, 0.0, f64::INFINITY),
            Some(r) => (
                match r.status {
                    PlannerStatus::Moving => PvfcPlanStatus::Moving,
                    PlannerStatus::Converged => PvfcPlanStatus::Converged,
                    PlannerStatus::Stalled { .. } => PvfcPlanStatus::Stalled,
                },
                r.phi,
                r.fov_margin,
            ),
        };
        Self {
            v_wc: out.v_wc.into(),
            u: out.u.into(),
            v_cd: out.v_cd.into(),
            g_cd: (&out.g_cd).into(),
            g_bar: g_bar.into(),
            state: out.estimate.state,
            f_bar,
            status: (*status).into(),
            plan,
            plan_phi,
            plan_fov_margin,
        }
    }
}

/// The controller as the loop's law: its receding-horizon law, asked with the controller's
/// own stop function beside the loop's, and refused while a caught panic has poisoned it,
/// as `pvfc_controller_update` refuses it.
struct LoopLaw(Box<PvfcController>);

impl ControlLaw for LoopLaw {
    fn input_with_stop(
        &mut self,
        t: f64,
        estimate: &Estimate,
        stop: &dyn Fn() -> bool,
    ) -> Result<ErrorState, ControllerError> {
        let ctrl = &mut *self.0;
        if ctrl.poisoned {
            return Err(ControllerError::Solver(SolverError::NeedsReset));
        }
        let own = ctrl.stop;
        // SAFETY: the caller's function, called with its own data as
        // `pvfc_controller_set_stop` documents.
        let asked = || stop() || own.is_some_and(|(f, data)| unsafe { f(data) } != 0);
        ctrl.law.input_with_stop(t, estimate, &asked)
    }

    fn solver_status(&self) -> Option<&Status> {
        self.0.law.solver_status()
    }

    fn period(&self) -> Option<f64> {
        self.0.law.period()
    }

    fn reset(&mut self) {
        self.0.reset();
    }
}

/// A visual feedback loop: camera, observer, reference and the controller it took over.
/// Opaque; created by `pvfc_loop_new`, released by `pvfc_loop_free`.
pub struct PvfcLoop {
    inner: VisualFeedbackLoop<LoopLaw>,
}

impl PvfcLoop {
    /// Refuses a new pose `argument` that does not put the target on the loop's side of the
    /// image plane. The loop checks it too, naming it as Rust does; here it is named as the
    /// C argument.
    fn checked_side(&self, g: &Pose, argument: &'static str) -> Result<(), Failure> {
        let against = "the loop's `g_bar0` and `g_cd_final` put the target";
        self.inner
            .camera()
            .depth_sign(g, Some((self.inner.depth_sign(), against)))
            .map(|_| ())
            .map_err(|error| Failure::Depth { argument, error })
    }
}

/// Fills `*out` with the default planner settings, the paper's simulation's: `k_cd = 6e6`,
/// `kappa = 2`, `ks = 0.1`, the image mode, no speed limits (each field's comment gives its
/// default).
///
/// # Safety
///
/// `out` is NULL or valid for writes of a `PvfcPlannerSettings`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_planner_settings_default(
    out: *mut PvfcPlannerSettings,
) -> PvfcStatus {
    guard("pvfc_planner_settings_default", || {
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(PlannerConfig::default().into()) };
        Ok(())
    })
}

/// Writes to `features` (`n = 2 * camera->point_count` doubles: `f_x, f_y` of each point in
/// turn, px) the image of the target at the relative pose `g_co` (the object seen from the
/// camera): what a simulated camera measures. Allocates nothing.
///
/// Fails, with `features` untouched, with `PVFC_STATUS_INVALID_CAMERA` (the camera refused,
/// as by `pvfc_loop_new`), `PVFC_STATUS_INVALID_POSE` (`g_co` not a pose, or one that puts
/// a point at depth zero, where it has no image), or `PVFC_STATUS_INVALID_ARGUMENT` (`n`
/// not twice the point count). Any thread may call it.
///
/// # Safety
///
/// `camera` and `g_co` are NULL or valid for reads of their structs; `features` is NULL or
/// valid for writes of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_camera_project(
    camera: *const PvfcCamera,
    g_co: *const PvfcPose,
    features: *mut f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_camera_project", || {
        // SAFETY: NULL or valid for reads; plain numbers (caller's guarantee).
        let model = unsafe { read(camera, "camera") }?.model()?;
        // SAFETY: as above.
        let g_co = unsafe { read(g_co, "g_co") }?.checked("g_co")?;
        if features.is_null() {
            return Err(Failure::Null("features"));
        }
        feature_count(&model, n)?;
        if let Some((point, depth)) = model.point_without_image(&g_co) {
            return Err(Failure::Depth {
                argument: "g_co",
                error: DepthError::NoImage { point, depth },
            });
        }
        let f = model.project(&g_co);
        // SAFETY: non-NULL, valid for writes of `n` doubles (caller's guarantee), and `n`
        // is the image's length (checked).
        unsafe { ptr::copy_nonoverlapping(f.as_ptr(), features, n) };
        Ok(())
    })
}

/// `n` must be the camera's feature count, two per point.
fn feature_count(camera: &CameraModel, n: usize) -> Result<(), Failure> {
    let expected = 2 * camera.point_count();
    if n != expected {
        return Err(Failure::Count {
            name: "n",
            given: n,
            expected,
            what: "two feature values per point of the camera",
        });
    }
    Ok(())
}

/// Creates a visual feedback loop and stores it in `*out` (NULL on failure):
/// - `camera`: the camera and its target's points;
/// - `g_bar0`: the observer's initial estimate of `g_co` (where the program believes the
///   target is, seen from the camera);
/// - `g_cd_final`: the goal, the relative pose the camera should reach;
/// - `planner`: NULL for the constant target `g_cd = g_cd_final` (the paper's scheme of
///   ref. 13); otherwise the navigation-function planner with these settings, which
///   plans `g_cd(t)` from `g_bar0` to `g_cd_final` with every feature in the view (the
///   paper's proposed scheme; both poses' images must lie inside the view);
/// - `ctrl`: a controller from `pvfc_controller_new` or `pvfc_controller_new_model`, on a
///   model of any kind the library lists; its settings' `dt` is the loop's period.
///
/// On success the loop owns `ctrl`: `pvfc_loop_free` frees it, and it must not be freed
/// alone. It stays at its address, which `pvfc_loop_controller` returns, for the calls
/// that read it (`pvfc_controller_status`, `pvfc_controller_solution`, ...) and for
/// `pvfc_controller_reset`; updating it other than through the loop would move the
/// solver's clock past the loop's. The camera, poses and settings are copied.
///
/// The depth sign: the target's points may lie at negative camera `z` (the paper's
/// convention: its target at `z = -1.35` m) or at positive `z` (the common one), but on one
/// side for the whole target, at `g_bar0` and at `g_cd_final` alike (a goal on the other
/// side would put the target behind the camera, reached through it).
///
/// Fails, with `*out` NULL and `ctrl` still the caller's, unchanged, with
/// `PVFC_STATUS_NULL_POINTER`, `PVFC_STATUS_INVALID_CAMERA`, `PVFC_STATUS_INVALID_POSE`
/// (naming the pose: not a pose, a point at depth zero, points on both sides of the image
/// plane or on the other side than at `g_bar0`, or a planner's start or goal whose image
/// leaves the view), `PVFC_STATUS_INVALID_PLANNER_SETTINGS` (naming the field) or
/// `PVFC_STATUS_ALLOCATION`.
///
/// # Safety
///
/// `camera`, `g_bar0`, `g_cd_final` and `planner` are NULL or valid for reads of their
/// structs; `ctrl` is NULL or a live controller not owned by a loop, used by no other
/// thread meanwhile; `out` is NULL or valid for a write of a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_new(
    camera: *const PvfcCamera,
    g_bar0: *const PvfcPose,
    g_cd_final: *const PvfcPose,
    planner: *const PvfcPlannerSettings,
    ctrl: *mut PvfcController,
    out: *mut *mut PvfcLoop,
) -> PvfcStatus {
    guard("pvfc_loop_new", || {
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(ptr::null_mut()) };
        // SAFETY: NULL or valid for reads; plain numbers (caller's guarantee).
        let model = unsafe { read(camera, "camera") }?.model()?;
        // SAFETY: as above.
        let g_bar0 = unsafe { read(g_bar0, "g_bar0") }?.checked("g_bar0")?;
        // SAFETY: as above.
        let g_cd_final = unsafe { read(g_cd_final, "g_cd_final") }?.checked("g_cd_final")?;
        // The target on one side of the image plane at the estimate, and on the same side at
        // the goal: a goal behind the camera would be approached through the target.
        // The loop checks both too, naming them as Rust does; C's names are the arguments'.
        let depth = |argument| move |error| Failure::Depth { argument, error };
        let sign = model.depth_sign(&g_bar0, None).map_err(depth("g_bar0"))?;
        model
            .depth_sign(&g_cd_final, Some((sign, "`g_bar0` puts the target")))
            .map_err(depth("g_cd_final"))?;
        let reference = if planner.is_null() {
            Reference::Constant(g_cd_final)
        } else {
            // SAFETY: non-NULL, valid for reads (any bytes) by the caller's guarantee.
            let config = unsafe { read_planner_settings(planner, model.point_count()) }?;
            // The planner's start and final poses are the arguments `g_bar0` and
            // `g_cd_final`: its message names them so.
            let plan = Planner::new(model.clone(), g_bar0, g_cd_final, config)
                .map_err(|e| Failure::Planner(e.with_pose_names("`g_bar0`", "`g_cd_final`")))?;
            Reference::Planned(Box::new(plan))
        };
        if ctrl.is_null() {
            return Err(Failure::Null("ctrl"));
        }
        // Every argument is checked: from here the controller is the loop's. The loop's
        // own checks (its period against the law's, the estimate's and the constant
        // target's poses, their depth sign, the planner's camera) were all made above or
        // hold by construction, so `new` cannot refuse and so cannot drop the controller
        // it was handed.
        // SAFETY: a live controller made by `Box::into_raw` in `create`, not owned by a
        // loop (the caller's guarantee), so this is its one owner.
        let law = LoopLaw(unsafe { Box::from_raw(ctrl) });
        let dt = law.period().unwrap_or_default();
        let observer = VisualMotionObserver::new(g_bar0);
        let inner =
            VisualFeedbackLoop::new(model, observer, reference, law, dt).map_err(Failure::Loop)?;
        // SAFETY: as above.
        unsafe { out.write(Box::into_raw(Box::new(PvfcLoop { inner }))) };
        Ok(())
    })
}

/// Releases a loop and the controller it owns; NULL is ignored.
///
/// # Safety
///
/// `lp` is NULL or a loop from `pvfc_loop_new` not yet released, used by no other thread.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_free(lp: *mut PvfcLoop) {
    if !lp.is_null() {
        // A panic in a destructor must not cross into C either; there is nothing to report.
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: made by `Box::into_raw` in `pvfc_loop_new`, released once.
            drop(unsafe { Box::from_raw(lp) });
        }));
    }
}

/// The controller the loop owns (the one given to `pvfc_loop_new`, at the same address),
/// for the `pvfc_controller_*` calls that read it or reset it; NULL for a NULL loop.
/// Valid until `pvfc_loop_free`. Do not free it, and do not update it: the loop does.
///
/// # Safety
///
/// `lp` is NULL or a live loop.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_controller(lp: *mut PvfcLoop) -> *mut PvfcController {
    // SAFETY: NULL or a live loop (caller's guarantee).
    match unsafe { lp.as_mut() } {
        Some(lp) => &mut *lp.inner.law_mut().0,
        None => ptr::null_mut(),
    }
}

/// The first half of a control period at time `t` (s) with the measured image `features`
/// (`n = 2 * point_count` doubles, `f_x, f_y` of each point in turn, px): the observer's
/// estimate of the errors, the law's input (the controller's update), the reference moved
/// over the period and the camera velocity (16), all written to `*out`. The robot then
/// executes `out->v_wc` (or what it can of it) for `dt`, and the program reports what it
/// executed with `pvfc_loop_commit`. Times must not go backwards; call it once per period.
///
/// On failure `*out` is zero-filled (`v_wc` zero: a stop). The codes, and what each leaves:
/// - `PVFC_STATUS_NULL_POINTER`, `PVFC_STATUS_INVALID_ARGUMENT` (another `n`, a measured
///   feature that is not finite), `PVFC_STATUS_INVALID_TIME`,
///   `PVFC_STATUS_TIME_WENT_BACKWARDS`, `PVFC_STATUS_OUT_OF_ORDER` (a command while the
///   last awaits its commit), `PVFC_STATUS_OBSERVER_FAILED`: the loop is unchanged.
/// - the controller's failures (`PVFC_STATUS_NON_FINITE`, `PVFC_STATUS_DIVERGED`,
///   `PVFC_STATUS_INITIAL_SOLVE_FAILED`, `PVFC_STATUS_SADDLE_START`,
///   `PVFC_STATUS_NEEDS_RESET`, `PVFC_STATUS_STOPPED`, `PVFC_STATUS_INVALID_STATE`) as
///   `pvfc_controller_update` describes them: the observer and the reference are
///   unchanged, and after a reset of `pvfc_loop_controller(lp)` the next command goes on.
/// - `PVFC_STATUS_PLANNER_FAILED`: the plan cannot advance; free the loop.
/// - `PVFC_STATUS_PANIC`: a bug; the controller refuses updates until it is reset.
///
/// The first command runs the controller's initial solve, which can take many periods (its
/// stop function, `pvfc_controller_set_stop`, is asked meanwhile). Allocates nothing, also
/// when it fails.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `features` is NULL or
/// valid for reads of `n` doubles; `out` is NULL or valid for writes of a `PvfcLoopOutput`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_command(
    lp: *mut PvfcLoop,
    t: f64,
    features: *const f64,
    n: usize,
    out: *mut PvfcLoopOutput,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { period("pvfc_loop_command", lp, t, features, n, out, false) }
}

/// `pvfc_loop_command` and then `pvfc_loop_commit` with the commanded `v_wc`: one whole
/// period for a robot that executes every command exactly. Its codes, and what each leaves,
/// are those of the two.
///
/// # Safety
///
/// As for `pvfc_loop_command`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_step(
    lp: *mut PvfcLoop,
    t: f64,
    features: *const f64,
    n: usize,
    out: *mut PvfcLoopOutput,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { period("pvfc_loop_step", lp, t, features, n, out, true) }
}

/// The body of a command, and of a step with `commit`.
///
/// # Safety
///
/// As for `pvfc_loop_command`.
unsafe fn period(
    function: &'static str,
    lp: *mut PvfcLoop,
    t: f64,
    features: *const f64,
    n: usize,
    out: *mut PvfcLoopOutput,
    commit: bool,
) -> PvfcStatus {
    let code = guard(function, || {
        // SAFETY: NULL or a live loop not used elsewhere meanwhile (caller's guarantee).
        let lp = unsafe { lp.as_mut() }.ok_or(Failure::Null("lp"))?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        if features.is_null() {
            return Err(Failure::Null("features"));
        }
        feature_count(lp.inner.camera(), n)?;
        // SAFETY: non-NULL, valid for reads of `n` doubles (caller's guarantee); copied.
        let values = unsafe { std::slice::from_raw_parts(features, n) };
        let f = Features::from_slice(values).map_err(Failure::Camera)?;
        let g_bar = *lp.inner.observer().estimate();
        let step = if commit {
            lp.inner.step(t, &f)
        } else {
            lp.inner.command(t, &f)
        }
        .map_err(Failure::Loop)?;
        let status = lp.inner.law().solver_status().copied().unwrap_or_default();
        // SAFETY: non-NULL, valid for writes (caller's guarantee).
        unsafe { out.write(PvfcLoopOutput::of(&step, &g_bar, &status)) };
        Ok(())
    });
    if code != PvfcStatus::Ok {
        // SAFETY: as in the body, whose borrow has ended with it.
        if let Some(lp) = unsafe { lp.as_mut() }
            && code == PvfcStatus::Panic
        {
            lp.inner.law_mut().0.poisoned = true;
        }
        if !out.is_null() {
            // SAFETY: non-NULL, valid for writes (caller's guarantee); every field is a
            // number, a number array or an enum whose zero is a variant.
            unsafe { out.write_bytes(0, 1) };
        }
    }
    code
}

/// The second half of a period: the observer advanced over `dt` with the camera velocity
/// `v_wc` (6 doubles, `(v, w)` as in `PvfcLoopOutput`) the robot actually executed: the
/// commanded one if it executes every command, or what its limits left of it.
///
/// Fails with `PVFC_STATUS_NULL_POINTER`, `PVFC_STATUS_INVALID_ARGUMENT` (a component that
/// is not finite, named) or `PVFC_STATUS_OUT_OF_ORDER` (no command awaits its commit),
/// each leaving the loop unchanged. Allocates nothing.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `v_wc` is NULL or valid
/// for reads of 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_commit(lp: *mut PvfcLoop, v_wc: *const f64) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { executed("pvfc_loop_commit", lp, v_wc, VisualFeedbackLoop::commit) }
}

/// A period without an image (a lost frame), in place of a command and its commit: the
/// observer dead-reckons the camera velocity `v_wc` (6 doubles, `(v, w)`) the robot
/// executed over the period, with no image to correct it by; the reference and the
/// controller wait for the next image. Pass zero when the robot stopped for the period: the
/// loop is then as it was. The next command comes with the next image, at its own time.
///
/// Fails with `PVFC_STATUS_NULL_POINTER`, `PVFC_STATUS_INVALID_ARGUMENT` (a component that
/// is not finite, named) or `PVFC_STATUS_OUT_OF_ORDER` (a command awaits its commit), each
/// leaving the loop unchanged. Allocates nothing.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `v_wc` is NULL or valid
/// for reads of 6 doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_skip(lp: *mut PvfcLoop, v_wc: *const f64) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { executed("pvfc_loop_skip", lp, v_wc, VisualFeedbackLoop::skip) }
}

/// `apply` (the loop's commit or skip) with the executed velocity `v_wc`.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `v_wc` is NULL or valid
/// for reads of 6 doubles.
unsafe fn executed(
    function: &'static str,
    lp: *mut PvfcLoop,
    v_wc: *const f64,
    apply: fn(&mut VisualFeedbackLoop<LoopLaw>, &Twist) -> Result<(), ControllerError>,
) -> PvfcStatus {
    guard(function, || {
        // SAFETY: NULL or a live loop not used elsewhere meanwhile (caller's guarantee).
        let lp = unsafe { lp.as_mut() }.ok_or(Failure::Null("lp"))?;
        // SAFETY: NULL or valid for reads of 6 doubles (caller's guarantee); copied.
        let v = unsafe { read(v_wc.cast::<[f64; 6]>(), "v_wc") }?;
        apply(&mut lp.inner, &Twist::from(v)).map_err(Failure::Loop)
    })
}

/// Writes to `*out` the observer's current estimate `gbar` of `g_co` (after the last
/// commit).
///
/// # Safety
///
/// `lp` is NULL or a live loop; `out` is NULL or valid for writes of a `PvfcPose`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_estimate(lp: *const PvfcLoop, out: *mut PvfcPose) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe {
        write_pose("pvfc_loop_estimate", lp, out, |lp| {
            *lp.observer().estimate()
        })
    }
}

/// Replaces the observer's estimate `gbar` of `g_co` with `*g_bar` (re-initialisation after
/// the target was lost, or after an executed motion that left an estimate with no image:
/// `PVFC_STATUS_OBSERVER_FAILED`). Fails, the estimate kept, with
/// `PVFC_STATUS_NULL_POINTER`, `PVFC_STATUS_INVALID_POSE` (not a pose, a point at depth
/// zero, or a point on the other side of the image plane than at the loop's `g_bar0` and
/// `g_cd_final`) or `PVFC_STATUS_OUT_OF_ORDER` (a command awaits its commit: the input it
/// chose was for the old estimate). Allocates nothing.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `g_bar` is NULL or valid
/// for reads of a `PvfcPose`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_set_estimate(
    lp: *mut PvfcLoop,
    g_bar: *const PvfcPose,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe {
        given_pose(
            "pvfc_loop_set_estimate",
            lp,
            g_bar,
            "g_bar",
            VisualFeedbackLoop::set_estimate,
        )
    }
}

/// `apply` (the loop's new estimate or goal) with the pose argument `argument` at `g`,
/// checked as a pose and for the loop's side of the image plane, named as C names it.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `g` is NULL or valid for
/// reads of a `PvfcPose`.
unsafe fn given_pose(
    function: &'static str,
    lp: *mut PvfcLoop,
    g: *const PvfcPose,
    argument: &'static str,
    apply: fn(&mut VisualFeedbackLoop<LoopLaw>, Pose) -> Result<(), ControllerError>,
) -> PvfcStatus {
    guard(function, || {
        // SAFETY: NULL or a live loop not used elsewhere meanwhile (caller's guarantee).
        let lp = unsafe { lp.as_mut() }.ok_or(Failure::Null("lp"))?;
        // SAFETY: NULL or valid for reads; plain numbers (caller's guarantee).
        let g = unsafe { read(g, argument) }?.checked(argument)?;
        lp.checked_side(&g, argument)?;
        apply(&mut lp.inner, g).map_err(Failure::Loop)
    })
}

/// Moves the loop's goal `g_cd_final` to `*goal` during a run (the next waypoint of a
/// tour). A constant target becomes `*goal` at once: the error jumps by the move, and the
/// controller takes it as a disturbance (after a large move,
/// `pvfc_controller_reset(pvfc_loop_controller(lp))` makes the next command solve afresh at
/// the new goal). A plan is replaced by a new plan with the same settings from the desired
/// pose it had reached (`pvfc_loop_reference`), so the reference does not jump; the new
/// plan's time and figures start afresh. The controller keeps its solution. The goal in
/// force, given again entry for entry (a goal republished every period), changes nothing.
///
/// Refused, the loop unchanged: `PVFC_STATUS_OUT_OF_ORDER` between `pvfc_loop_command` and
/// its commit; `PVFC_STATUS_INVALID_POSE` for a goal that is not a pose, that puts the
/// target on the other side of the image plane than the loop's poses, or (with a planner)
/// whose image leaves the field of view.
///
/// # Safety
///
/// `lp` is NULL or a live loop used by no other thread meanwhile; `goal` is NULL or valid
/// for reads of a `PvfcPose`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_set_goal(
    lp: *mut PvfcLoop,
    goal: *const PvfcPose,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe {
        given_pose(
            "pvfc_loop_set_goal",
            lp,
            goal,
            "goal",
            VisualFeedbackLoop::set_goal,
        )
    }
}

/// Writes to `*out` the current desired relative pose `g_cd` (the plan's at the end of the
/// last command, or the constant target).
///
/// # Safety
///
/// `lp` is NULL or a live loop; `out` is NULL or valid for writes of a `PvfcPose`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_reference(
    lp: *const PvfcLoop,
    out: *mut PvfcPose,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { write_pose("pvfc_loop_reference", lp, out, |lp| *lp.reference().pose()) }
}

/// Writes to `*out` the loop's goal `g_cd_final`: the one given to `pvfc_loop_new`, or the
/// last one `pvfc_loop_set_goal` accepted.
///
/// # Safety
///
/// `lp` is NULL or a live loop; `out` is NULL or valid for writes of a `PvfcPose`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_goal(lp: *const PvfcLoop, out: *mut PvfcPose) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { write_pose("pvfc_loop_goal", lp, out, |lp| *lp.reference().goal()) }
}

/// Writes to `*out` how far the camera is from the goal by what the loop knows: the
/// distance from the goal `g_cd_final` to the observer's estimate `g_bar` (the translation
/// norm and rotation angle of `g_cd_final^-1 g_bar`). Between periods the estimate is the
/// one the next command starts from, so a tour calls `pvfc_loop_set_goal` with its next
/// goal once both figures are within its tolerance.
///
/// # Safety
///
/// `lp` is NULL or a live loop; `out` is NULL or valid for writes of a `PvfcPoseDistance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_loop_goal_distance(
    lp: *const PvfcLoop,
    out: *mut PvfcPoseDistance,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { write_out("pvfc_loop_goal_distance", lp, out, |lp| lp.goal_distance()) }
}

/// A pose of the loop written to `*out`.
///
/// # Safety
///
/// `lp` is NULL or a live loop; `out` is NULL or valid for writes of a `PvfcPose`.
unsafe fn write_pose(
    function: &'static str,
    lp: *const PvfcLoop,
    out: *mut PvfcPose,
    pose: impl FnOnce(&VisualFeedbackLoop<LoopLaw>) -> Pose,
) -> PvfcStatus {
    // SAFETY: the caller's guarantees, passed on.
    unsafe { write_out(function, lp, out, |lp| PvfcPose::from(&pose(lp))) }
}

/// A figure of the loop, as its C struct, written to `*out`.
///
/// # Safety
///
/// `lp` is NULL or a live loop; `out` is NULL or valid for writes of a `C`.
unsafe fn write_out<T, C: From<T>>(
    function: &'static str,
    lp: *const PvfcLoop,
    out: *mut C,
    value: impl FnOnce(&VisualFeedbackLoop<LoopLaw>) -> T,
) -> PvfcStatus {
    guard(function, || {
        // SAFETY: NULL or a live loop (caller's guarantee).
        let lp = unsafe { lp.as_ref() }.ok_or(Failure::Null("lp"))?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        // SAFETY: non-NULL, valid for writes (caller's guarantee).
        unsafe { out.write(value(&lp.inner).into()) };
        Ok(())
    })
}
