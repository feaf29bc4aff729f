//! The C interface to the controller library on the paper's model
//! (`pvfc::kernels::visual_servo`), or on another generated model of its states and inputs
//! chosen by name: the C/GMRES solver behind an opaque handle, built once from a plain
//! settings struct and the weights, then updated every control period with the time and
//! the packed state to give the input; and the whole visual feedback loop around it, from
//! the measured image to the camera velocity ([`visual_loop`]).
//!
//! The header `capi/include/pvfc.h` is generated from this file and from the generated
//! weights struct by `cargo xtask regen` (cbindgen, configured by `capi/cbindgen.toml`), so
//! the documentation written here is the header's. Conventions, stated once in the header's
//! preamble too:
//!
//! * Every function that can fail returns a [`PvfcStatus`]; `PVFC_STATUS_OK` is 0. On any
//!   other code, [`pvfc_last_error_message`] says what went wrong, naming the function, the
//!   argument and the value.
//! * Pointers are checked for NULL (`PVFC_STATUS_NULL_POINTER`); other invalid pointers are
//!   the caller's error, as everywhere in C.
//! * No Rust panic crosses the boundary: each entry point catches it and returns
//!   `PVFC_STATUS_PANIC` (a bug; the controller then refuses updates until it is reset).
//! * [`pvfc_controller_update`] allocates nothing, also when it fails.
//! * A controller may move between threads but must not be used by two at once.
// The whole crate is the foreign-function boundary: raw pointers from C are read and
// written here, and nowhere else in the workspace.
#![allow(unsafe_code)]
#![deny(unsafe_op_in_unsafe_fn)]
#![warn(clippy::undocumented_unsafe_blocks)]

use std::ffi::{CStr, c_char, c_int, c_void};
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::ptr;

use pvfc::camera::{CameraError, DepthError};
use pvfc::cgmres::{
    JacobianPoint, Products, Settings, SettingsError, Shooting, SolverError, StartMethod,
    StartReport, Status,
};
use pvfc::controller::{ControllerError, RecedingHorizonController};
use pvfc::kernels::visual_servo::{NU, NX, Params, VisualServo};
use pvfc::kernels::{Num, OcpModel, Parameters, StateError};
use pvfc::loop_model::{LoopModel, LoopSolver};
use pvfc::observer::ObserverError;
use pvfc::planner::{ParameterProblem, PlannerError};
use pvfc::se3::PoseError;

// Field readers of a struct written by C, through a raw pointer `$s` to it, so that no Rust
// value with an invalid bit pattern (an enum or bool field C filled with something else) is
// ever formed. Each expands to an unsafe read: the caller guarantees `$s` is non-NULL,
// aligned and valid for reads of its struct (any bytes).

/// A number field, valid for every bit pattern.
macro_rules! number {
    ($s:ident, $field:ident) => {
        // SAFETY: the caller guarantees `$s` is valid for reads; the field is a number,
        // valid for every bit pattern.
        unsafe { (&raw const (*$s).$field).read() }
    };
}

/// A `bool` field, read as the byte it is (asserted): any nonzero byte is true.
macro_rules! flag {
    ($s:ident, $field:ident) => {
        // SAFETY: as above; a `bool` field is one byte (asserted), read as `u8`.
        unsafe { (&raw const (*$s).$field).cast::<u8>().read() != 0 }
    };
}

/// An enum field of the C enum `$enum` ([`CEnum`]), read as the `u32` it is (asserted) and
/// decoded, its Rust original returned; a value of no variant is [`Failure::Choice`] (a
/// solver setting), or the failure named last (`PlannerChoice`: a planner setting).
macro_rules! choice {
    ($s:ident, $field:ident, $enum:ty) => {
        choice!($s, $field, $enum, Choice)
    };
    ($s:ident, $field:ident, $enum:ty, $failure:ident) => {{
        // SAFETY: as above; an enum field has the size of a `u32` (asserted), read as one.
        let code = unsafe { (&raw const (*$s).$field).cast::<u32>().read() };
        <$enum>::decode(code)
            .ok_or(Failure::$failure {
                field: stringify!($field),
                code,
                names: <$enum>::NAMES,
            })?
            .into()
    }};
}

mod message;
mod names;

#[cfg(test)]
mod tests;

/// Result of a call. 0 is success; every other code comes with a message from
/// `pvfc_last_error_message()`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcStatus {
    /// Success.
    Ok = 0,
    /// A required pointer argument is NULL. Nothing was changed.
    NullPointer = 1,
    /// An argument is out of range in a way no code below names: a non-finite input `u`
    /// of `pvfc_model_f`, a model name that names no model, a parameter array of another
    /// length than the model's, an index past a list's end, or the paper's weights struct
    /// for a controller of another model. Nothing was changed.
    InvalidArgument = 2,
    /// A settings field is out of range, an enum field holds no value of its enum, or `n`,
    /// `kmax` and `init_kmax` together need a workspace above `PVFC_MAX_WORKSPACE_BYTES`.
    /// Nothing was created.
    InvalidSettings = 3,
    /// A weight is outside its domain: not finite, or a negative state weight, or an input
    /// or terminal weight that is not > 0 (the weights' doc comments). Nothing was changed.
    InvalidWeights = 4,
    /// The time given to an update is NaN or infinite. The controller is unchanged.
    InvalidTime = 5,
    /// The update time is before the previous update's. The controller is unchanged.
    TimeWentBackwards = 6,
    /// The state is refused: a component is not finite, or a quaternion's norm is below
    /// 1e-6 or above 1e6. The controller is unchanged.
    InvalidState = 7,
    /// A workspace buffer could not be allocated: the machine has less memory free than
    /// settings within `PVFC_MAX_WORKSPACE_BYTES` need (settings above it are
    /// `PVFC_STATUS_INVALID_SETTINGS`). Nothing was created.
    Allocation = 8,
    /// The iteration produced a NaN or an infinity. The controller needs a reset.
    NonFinite = 9,
    /// The residual `|F|` exceeded `divergence_bound`. The controller needs a reset.
    Diverged = 10,
    /// The initial solve (first update after creation or reset) did not converge. The
    /// controller needs a reset.
    InitialSolveFailed = 11,
    /// The initial solve converged to a saddle of the horizon cost, not a minimum (see
    /// `accept_saddle`). The controller needs a reset.
    SaddleStart = 12,
    /// A previous update failed; call `pvfc_controller_reset` before updating again.
    NeedsReset = 13,
    /// What was asked for does not exist (a start report before any initial solve, the
    /// default of a parameter that has none).
    Unavailable = 14,
    /// A Rust panic was caught at the boundary: a bug, please report it with the message.
    /// A controller it happened in refuses updates until it is reset.
    Panic = 15,
    /// The function set by `pvfc_controller_set_stop` asked the initial solve of the first
    /// update to stop before it had finished. The controller is as `pvfc_controller_reset`
    /// leaves it (no reset is needed): the next update solves the initial problem again.
    Stopped = 16,
    /// The camera struct of `pvfc_loop_new` or `pvfc_camera_project` is refused: a point
    /// count outside 3 to `PVFC_MAX_POINTS`, a point that is not finite, points (nearly)
    /// on one line, an intrinsic that is not finite and > 0, or a field of view that is not
    /// finite with `min < max` on each axis. Nothing was created or written.
    InvalidCamera = 17,
    /// A pose is refused: an entry that is not finite, a rotation part that is not a
    /// rotation matrix (`|R^T R - I| + |det R - 1|` above 1e-9), a point of the target at
    /// depth zero (no image), a loop's pose with points on both sides of the image plane or
    /// on the other side than the loop's other poses, or, for a planner's start or goal, an
    /// image with a feature outside the field of view. Nothing was changed.
    InvalidPose = 18,
    /// A planner settings field is out of range, or its `mode` holds no value of its enum.
    /// Nothing was created.
    InvalidPlannerSettings = 19,
    /// `pvfc_loop_command` and `pvfc_loop_commit` were not called in turn (a command while
    /// one awaits its commit, a commit without a command), or a call that must come between
    /// a commit and the next command came while a command awaits its commit
    /// (`pvfc_loop_skip`, `pvfc_loop_set_estimate`, `pvfc_loop_set_goal`). The loop is
    /// unchanged.
    OutOfOrder = 20,
    /// The planner could not advance the plan over the period (its integrator's step
    /// underflowed, it needed more steps than `max_steps_per_advance`, or the image
    /// Jacobian at the planned pose is singular). The loop cannot go on: free it.
    PlannerFailed = 21,
    /// The observer could not extract the estimation error from the image: the image
    /// Jacobian at its estimate is singular, or the image it predicts is not finite (the
    /// estimate has a point at zero depth). The loop is unchanged.
    ObserverFailed = 22,
}

impl PvfcStatus {
    /// Every code, in order.
    const ALL: [PvfcStatus; 23] = [
        Self::Ok,
        Self::NullPointer,
        Self::InvalidArgument,
        Self::InvalidSettings,
        Self::InvalidWeights,
        Self::InvalidTime,
        Self::TimeWentBackwards,
        Self::InvalidState,
        Self::Allocation,
        Self::NonFinite,
        Self::Diverged,
        Self::InitialSolveFailed,
        Self::SaddleStart,
        Self::NeedsReset,
        Self::Unavailable,
        Self::Panic,
        Self::Stopped,
        Self::InvalidCamera,
        Self::InvalidPose,
        Self::InvalidPlannerSettings,
        Self::OutOfOrder,
        Self::PlannerFailed,
        Self::ObserverFailed,
    ];

    /// The header's name of the code (`PVFC_STATUS_OUT_OF_ORDER`); other layers over the
    /// library (the TCP service) name their refusals by it.
    pub fn name(self) -> &'static CStr {
        match self {
            Self::Ok => c"PVFC_STATUS_OK",
            Self::NullPointer => c"PVFC_STATUS_NULL_POINTER",
            Self::InvalidArgument => c"PVFC_STATUS_INVALID_ARGUMENT",
            Self::InvalidSettings => c"PVFC_STATUS_INVALID_SETTINGS",
            Self::InvalidWeights => c"PVFC_STATUS_INVALID_WEIGHTS",
            Self::InvalidTime => c"PVFC_STATUS_INVALID_TIME",
            Self::TimeWentBackwards => c"PVFC_STATUS_TIME_WENT_BACKWARDS",
            Self::InvalidState => c"PVFC_STATUS_INVALID_STATE",
            Self::Allocation => c"PVFC_STATUS_ALLOCATION",
            Self::NonFinite => c"PVFC_STATUS_NON_FINITE",
            Self::Diverged => c"PVFC_STATUS_DIVERGED",
            Self::InitialSolveFailed => c"PVFC_STATUS_INITIAL_SOLVE_FAILED",
            Self::SaddleStart => c"PVFC_STATUS_SADDLE_START",
            Self::NeedsReset => c"PVFC_STATUS_NEEDS_RESET",
            Self::Unavailable => c"PVFC_STATUS_UNAVAILABLE",
            Self::Panic => c"PVFC_STATUS_PANIC",
            Self::Stopped => c"PVFC_STATUS_STOPPED",
            Self::InvalidCamera => c"PVFC_STATUS_INVALID_CAMERA",
            Self::InvalidPose => c"PVFC_STATUS_INVALID_POSE",
            Self::InvalidPlannerSettings => c"PVFC_STATUS_INVALID_PLANNER_SETTINGS",
            Self::OutOfOrder => c"PVFC_STATUS_OUT_OF_ORDER",
            Self::PlannerFailed => c"PVFC_STATUS_PLANNER_FAILED",
            Self::ObserverFailed => c"PVFC_STATUS_OBSERVER_FAILED",
        }
    }

    /// The code of a solver error. Exhaustive: a new error kind is a compile error here.
    fn of(e: &SolverError) -> Self {
        match e {
            SolverError::InvalidSettings(_) => Self::InvalidSettings,
            SolverError::EmptyModel { .. } => Self::InvalidArgument,
            SolverError::NonFiniteInput { what, .. } => match *what {
                "t" => Self::InvalidTime,
                "x" => Self::InvalidState,
                _ => Self::InvalidArgument,
            },
            SolverError::InvalidArgument { .. } => Self::InvalidArgument,
            SolverError::InvalidParameter(_) => Self::InvalidWeights,
            SolverError::ParameterCount { .. } => Self::InvalidArgument,
            SolverError::InvalidState(_) => Self::InvalidState,
            SolverError::TimeWentBackwards { .. } => Self::TimeWentBackwards,
            SolverError::Workspace { .. } => Self::InvalidSettings,
            SolverError::Allocation { .. } => Self::Allocation,
            SolverError::NonFinite { .. } => Self::NonFinite,
            SolverError::Diverged { .. } => Self::Diverged,
            SolverError::InitialSolveFailed { .. } => Self::InitialSolveFailed,
            SolverError::SaddleStart { .. } => Self::SaddleStart,
            SolverError::Stopped { .. } => Self::Stopped,
            SolverError::NeedsReset => Self::NeedsReset,
        }
    }

    /// The code of a loop's error. Exhaustive, like the solver errors' `of`: the one
    /// classification of the library's refusals, which the TCP service reuses.
    pub fn of_loop(e: &ControllerError) -> Self {
        match e {
            ControllerError::Parameter { .. } => Self::InvalidSettings,
            ControllerError::Weight(_) => Self::InvalidWeights,
            ControllerError::InvalidPose { .. } | ControllerError::Depth { .. } => {
                Self::InvalidPose
            }
            ControllerError::PlannerCamera | ControllerError::PeriodMismatch { .. } => {
                Self::InvalidArgument
            }
            ControllerError::Solver(e) => Self::of(e),
            ControllerError::Observer(e) => match e {
                ObserverError::Jacobian(_)
                | ObserverError::NonFiniteFeature {
                    measured: false, ..
                } => Self::ObserverFailed,
                ObserverError::NonFiniteFeature { measured: true, .. }
                | ObserverError::FeatureCount { .. }
                | ObserverError::InvalidMotion { .. } => Self::InvalidArgument,
            },
            ControllerError::Planner(e) => Self::of_planner(e),
            ControllerError::NonFiniteInput { .. } => Self::NonFinite,
            ControllerError::NonFiniteVelocity { .. } => Self::InvalidArgument,
            ControllerError::TimeWentBackwards { t, .. } if !t.is_finite() => Self::InvalidTime,
            ControllerError::TimeWentBackwards { .. } => Self::TimeWentBackwards,
            ControllerError::OutOfOrder { .. } => Self::OutOfOrder,
        }
    }

    /// The code of a planner's error: its settings, its start and goal, or its advance.
    fn of_planner(e: &PlannerError) -> Self {
        match e {
            PlannerError::InvalidPose { .. } | PlannerError::OutsideFov { .. } => Self::InvalidPose,
            PlannerError::Parameter { .. } | PlannerError::GainCount { .. } => {
                Self::InvalidPlannerSettings
            }
            PlannerError::Jacobian { .. }
            | PlannerError::StepSizeUnderflow { .. }
            | PlannerError::TooManySteps { .. } => Self::PlannerFailed,
        }
    }
}

/// How the boundary-value problem over the horizon is discretised (see the Rust
/// `pvfc::cgmres::Shooting` and docs/notes/cgmres.md).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcShooting {
    /// The inputs are the only unknowns (Ohtsuka's original scheme). The default.
    Single = 0,
    /// States and costates along the horizon are continued too.
    Multiple = 1,
}

/// Where single shooting takes its forward-difference Jacobian products.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcJacobianPoint {
    /// At the measured state and time (`kmax + 2` sweeps an update). The default.
    Current = 0,
    /// At the shifted point, as in Ohtsuka (2004) (`kmax + 3` sweeps).
    Shifted = 1,
}

/// How an update forms its Jacobian products (see the Rust `pvfc::cgmres::Products`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcProducts {
    /// Forward differences of residual sweeps with the step `h`. The default.
    ForwardDifference = 0,
    /// Exact products by tangent sweeps through the generated forward-mode kernels (no `h`
    /// in the update; 1.3 to 1.9 times the time of a forward-difference update, by machine,
    /// BENCHMARKS.md).
    Exact = 1,
}

/// How the initial problem is solved.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PvfcStartMethod {
    /// Minimise the horizon cost (trust-region Newton-CG). The default.
    Minimize = 0,
    /// Damped Newton-GMRES on `|F| = 0`, which may end at any stationary point.
    Newton = 1,
}

// The enum fields of a settings struct written by C are read as integers of the enum's
// size, so that a value outside the enum is an error rather than undefined behaviour.
const _: () = assert!(size_of::<PvfcShooting>() == size_of::<u32>());
const _: () = assert!(size_of::<PvfcJacobianPoint>() == size_of::<u32>());
const _: () = assert!(size_of::<PvfcProducts>() == size_of::<u32>());
const _: () = assert!(size_of::<PvfcStartMethod>() == size_of::<u32>());
const _: () = assert!(size_of::<bool>() == size_of::<u8>());

/// An enum of the header, read back from an integer written by C.
trait CEnum: Copy + 'static {
    /// Every value.
    const VALUES: &'static [Self];
    /// The header's name of each value, in the same order.
    const NAMES: &'static [&'static str];
    fn code(self) -> u32;
    fn decode(code: u32) -> Option<Self> {
        Self::VALUES.iter().copied().find(|v| v.code() == code)
    }
}

/// The conversions of a C enum and its Rust original both ways, and its [`CEnum`] impl:
/// every variant with the same name on both sides, and the header's name of each.
macro_rules! mirror_enum {
    ($c:ident <=> $rust:ident { $($variant:ident = $name:literal),+ $(,)? }) => {
        impl From<$rust> for $c {
            fn from(v: $rust) -> Self {
                match v {
                    $($rust::$variant => Self::$variant,)+
                }
            }
        }

        impl From<$c> for $rust {
            fn from(v: $c) -> Self {
                match v {
                    $($c::$variant => Self::$variant,)+
                }
            }
        }

        impl CEnum for $c {
            const VALUES: &'static [Self] = &[$(Self::$variant),+];
            const NAMES: &'static [&'static str] = &[$($name),+];
            fn code(self) -> u32 {
                self as u32
            }
        }
    };
}

mirror_enum!(PvfcShooting <=> Shooting {
    Single = "PVFC_SHOOTING_SINGLE",
    Multiple = "PVFC_SHOOTING_MULTIPLE",
});
mirror_enum!(PvfcJacobianPoint <=> JacobianPoint {
    Current = "PVFC_JACOBIAN_POINT_CURRENT",
    Shifted = "PVFC_JACOBIAN_POINT_SHIFTED",
});
mirror_enum!(PvfcProducts <=> Products {
    ForwardDifference = "PVFC_PRODUCTS_FORWARD_DIFFERENCE",
    Exact = "PVFC_PRODUCTS_EXACT",
});
mirror_enum!(PvfcStartMethod <=> StartMethod {
    Minimize = "PVFC_START_METHOD_MINIMIZE",
    Newton = "PVFC_START_METHOD_NEWTON",
});

// Declared here, after the field readers and `mirror_enum!`, which it uses: a `macro_rules!`
// macro is in scope only below its definition.
pub mod visual_loop;

/// The most bytes a controller's workspace may take: 1 GiB, the Rust library's limit
/// (`pvfc::cgmres::MAX_WORKSPACE_BYTES`). `pvfc_controller_new` and
/// `pvfc_controller_new_model` refuse settings whose workspace would be larger with
/// `PVFC_STATUS_INVALID_SETTINGS`, naming `n`, `kmax`, `init_kmax` and the byte count, before
/// allocating anything, rather than zero-filling gigabytes (until the machine's memory is
/// gone) for a controller whose every update would take far longer than a control period.
/// The workspace is dominated by two Krylov bases of `N * PVFC_NU` doubles, one of
/// `min(max(kmax, init_kmax), N * PVFC_NU) + 1` vectors and one of
/// `min(init_kmax, N * PVFC_NU) + 1`, plus about 3 KiB per horizon step: with the default
/// Krylov dimensions (10 and 50) `N` up to about 82,000 fits; the paper's `N = 10` takes
/// about 190 KiB.
pub const PVFC_MAX_WORKSPACE_BYTES: usize = 1_073_741_824;
// A literal for cbindgen, the library's limit in value.
const _: () = assert!(PVFC_MAX_WORKSPACE_BYTES == pvfc::cgmres::MAX_WORKSPACE_BYTES);

// A field added to `pvfc::cgmres::Settings` is a compile error in `From<Settings>` below and
// in `read_settings` until it is mirrored: add it here (a number, a `bool` read with
// `flag!`, or a `#[repr(C)]` enum with a `CEnum` impl read with `choice!`), add it to those
// two, and run `cargo xtask regen` for the header (`regen --check` fails until then).
/// Settings of the C/GMRES solver: the C mirror of the Rust `pvfc::cgmres::Settings`, field
/// for field (each is documented there at length). Fill it with `pvfc_settings_default`,
/// then change fields. `pvfc_controller_new` checks every field and names the first bad one.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcSettings {
    /// Discretisation steps `N` over the horizon (>= 1). Default 10. Its workspace, with
    /// `kmax` and `init_kmax`, must fit in `PVFC_MAX_WORKSPACE_BYTES` (`N` up to about
    /// 80,000 with the default Krylov dimensions).
    pub n: usize,
    /// Final horizon length `T_f` in s (> 0).
    pub tf: f64,
    /// Horizon growth rate `alpha` in 1/s (>= 0): `T(t) = T_f (1 - exp(-alpha (t - t0)))`;
    /// 0 is a fixed horizon. Default 10.
    pub alpha: f64,
    /// Control period `dt` in s (> 0).
    pub dt: f64,
    /// Stabilisation rate `zeta` of `dF/dt = -zeta F` in 1/s (> 0). Default `1 / dt`.
    pub zeta: f64,
    /// Forward-difference step `h` of the Jacobian products (> 0). Default 1e-6. Used by
    /// every update with `PVFC_PRODUCTS_FORWARD_DIFFERENCE` and by the initial solve in
    /// either mode; updates with `PVFC_PRODUCTS_EXACT` do not read it.
    pub h: f64,
    /// Krylov dimension of the continuation's GMRES (>= 1). Default 10. A value above the
    /// number of unknowns `n * PVFC_NU` is accepted and capped at it (GMRES has no further
    /// direction to add), for either shooting. The workspace grows with the capped value
    /// squared: see `PVFC_MAX_WORKSPACE_BYTES`.
    pub kmax: usize,
    /// Relative tolerance of the continuation's GMRES (>= 0, < 1): an update stops adding
    /// directions once its linear residual has fallen by this factor. Default 0 (always
    /// `kmax` directions).
    pub gmres_rtol: f64,
    /// Tolerance on `|F|` of the initial solve (> 0). Default 1e-10.
    pub init_tol: f64,
    /// Iteration limit of the initial solve (>= 1). Default 50.
    pub init_max_iter: usize,
    /// Krylov dimension of the initial solve and of its curvature check (>= 1). Default 50.
    /// Like `kmax`, a value above `n * PVFC_NU` is accepted and capped at it, and counts in
    /// the workspace (`PVFC_MAX_WORKSPACE_BYTES`).
    pub init_kmax: usize,
    /// `|F|` above which an update reports divergence (> 0; `INFINITY` disables the check).
    /// Default 1e6.
    pub divergence_bound: f64,
    /// Single or multiple shooting. Default `PVFC_SHOOTING_SINGLE`.
    pub shooting: PvfcShooting,
    /// Where the forward-difference Jacobian products are taken, for either shooting.
    /// Default `PVFC_JACOBIAN_POINT_CURRENT`. Accepted but not read with
    /// `PVFC_PRODUCTS_EXACT`, which linearises at the current point.
    pub jacobian_at: PvfcJacobianPoint,
    /// Forward-difference or exact Jacobian products in the update. Default
    /// `PVFC_PRODUCTS_FORWARD_DIFFERENCE`.
    pub products: PvfcProducts,
    /// Whether the Newton solves backtrack until `|F|` decreases. Default true. Only the
    /// `PVFC_START_METHOD_NEWTON` start reads it; the minimising start ignores it.
    pub newton_line_search: bool,
    /// How the initial problem is solved. Default `PVFC_START_METHOD_MINIMIZE`.
    pub start: PvfcStartMethod,
    /// Whether a start the curvature check finds to be a saddle is used anyway (default
    /// false: it is `PVFC_STATUS_SADDLE_START`).
    pub accept_saddle: bool,
}

impl From<Settings> for PvfcSettings {
    fn from(s: Settings) -> Self {
        // Destructured without `..`: a field added to `Settings` is a compile error here
        // (and in `read_settings`), never a silent default on the C side.
        let Settings {
            n,
            tf,
            alpha,
            dt,
            zeta,
            h,
            kmax,
            gmres_rtol,
            init_tol,
            init_max_iter,
            init_kmax,
            divergence_bound,
            shooting,
            jacobian_at,
            products,
            newton_line_search,
            start,
            accept_saddle,
        } = s;
        Self {
            n,
            tf,
            alpha,
            dt,
            zeta,
            h,
            kmax,
            gmres_rtol,
            init_tol,
            init_max_iter,
            init_kmax,
            divergence_bound,
            shooting: shooting.into(),
            jacobian_at: jacobian_at.into(),
            products: products.into(),
            newton_line_search,
            start: start.into(),
            accept_saddle,
        }
    }
}

/// Reads a settings struct written by C into `Settings`, field by field through raw
/// pointers, so that no Rust value with an invalid bit pattern (an enum or bool field C
/// filled with something else) is ever formed.
///
/// # Safety
///
/// `s` is non-NULL, aligned and valid for reads of a `PvfcSettings` (any bytes).
unsafe fn read_settings(s: *const PvfcSettings) -> Result<Settings, Failure> {
    Ok(Settings {
        n: number!(s, n),
        tf: number!(s, tf),
        alpha: number!(s, alpha),
        dt: number!(s, dt),
        zeta: number!(s, zeta),
        h: number!(s, h),
        kmax: number!(s, kmax),
        gmres_rtol: number!(s, gmres_rtol),
        init_tol: number!(s, init_tol),
        init_max_iter: number!(s, init_max_iter),
        init_kmax: number!(s, init_kmax),
        divergence_bound: number!(s, divergence_bound),
        shooting: choice!(s, shooting, PvfcShooting),
        jacobian_at: choice!(s, jacobian_at, PvfcJacobianPoint),
        products: choice!(s, products, PvfcProducts),
        newton_line_search: flag!(s, newton_line_search),
        start: choice!(s, start, PvfcStartMethod),
        accept_saddle: flag!(s, accept_saddle),
    })
}

/// Health of one update: the C mirror of the Rust `pvfc::cgmres::Status`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PvfcSolverStatus {
    /// Time of the update in s.
    pub t: f64,
    /// Horizon length `T(t)` used, in s.
    pub horizon: f64,
    /// Optimality residual `|F(U, x, t)|` at the measured state, before the step: the
    /// controller's tracking error and health. Log it.
    pub optimality: f64,
    /// Norm of the state and costate defects (multiple shooting; 0 for single).
    pub defect: f64,
    /// `hypot(optimality, defect)`: what is checked against `divergence_bound`.
    pub residual: f64,
    /// Residual of the linear system left by GMRES.
    pub gmres_residual: f64,
    /// Krylov directions GMRES used.
    pub gmres_iterations: usize,
}

impl From<Status> for PvfcSolverStatus {
    fn from(s: Status) -> Self {
        // Without `..`, like the settings: a new field is a compile error here.
        let Status {
            t,
            horizon,
            optimality,
            defect,
            residual,
            gmres_residual,
            gmres_iterations,
        } = s;
        Self {
            t,
            horizon,
            optimality,
            defect,
            residual,
            gmres_residual,
            gmres_iterations,
        }
    }
}

/// What the initial solve found: the C mirror of the Rust `pvfc::cgmres::StartReport`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PvfcStartReport {
    /// The method that produced it.
    pub method: PvfcStartMethod,
    /// Horizon length of the initial problem in s (0 at the start of a growing horizon).
    pub horizon: f64,
    /// Discretised horizon cost `J` at the solution.
    pub cost: f64,
    /// `|F|` at the solution.
    pub residual: f64,
    /// Estimated smallest eigenvalue of the symmetric part of `F_U`.
    pub min_eigenvalue: f64,
    /// Largest eigenvalue estimate in magnitude: the scale of the tolerance below.
    pub max_abs_eigenvalue: f64,
    /// `min_eigenvalue < -curvature_tolerance` means a saddle.
    pub curvature_tolerance: f64,
    /// Whether the solution is a local minimum.
    pub is_minimum: bool,
    /// Newton steps or trust-region trial steps.
    pub iterations: usize,
    /// Steps the line search shortened, or trust-region steps rejected.
    pub damped_steps: usize,
    /// Inner Krylov iterations (Jacobian or Hessian products).
    pub inner_iterations: usize,
    /// Krylov directions of the curvature check.
    pub lanczos_steps: usize,
    /// Steps along negative curvature out of a saddle (minimising start only).
    pub saddle_escapes: usize,
}

impl From<StartReport> for PvfcStartReport {
    fn from(r: StartReport) -> Self {
        let StartReport {
            method,
            horizon,
            cost,
            residual,
            min_eigenvalue,
            max_abs_eigenvalue,
            curvature_tolerance,
            is_minimum,
            iterations,
            damped_steps,
            inner_iterations,
            lanczos_steps,
            saddle_escapes,
        } = r;
        Self {
            method: method.into(),
            horizon,
            cost,
            residual,
            min_eigenvalue,
            max_abs_eigenvalue,
            curvature_tolerance,
            is_minimum,
            iterations,
            damped_steps,
            inner_iterations,
            lanczos_steps,
            saddle_escapes,
        }
    }
}

/// A controller: the C/GMRES solver on the paper's model, or on the model it was created
/// for, with every buffer it will ever use. Opaque; created by `pvfc_controller_new` or
/// `pvfc_controller_new_model`, released by `pvfc_controller_free`.
pub struct PvfcController {
    /// The receding-horizon law on the solver: what `pvfc_controller_update` updates
    /// directly and what a loop (`pvfc_loop_new`) asks for its input.
    law: RecedingHorizonController<dyn LoopSolver>,
    /// Set when a panic was caught inside an update: updates are refused until a reset.
    poisoned: bool,
    /// The caller's stop function and its data (`pvfc_controller_set_stop`).
    stop: Option<(StopFunction, *mut c_void)>,
}

impl PvfcController {
    /// Forgets the solver's iterate, so that the next update solves afresh, and clears a
    /// caught panic's poison: `pvfc_controller_reset`, and the reset of a loop's law.
    fn reset(&mut self) {
        self.law.reset();
        self.poisoned = false;
    }
}

/// A function the initial solve of a controller's first update calls between its
/// iterations, with the data pointer given to `pvfc_controller_set_stop`: nonzero asks it
/// to stop (`PVFC_STATUS_STOPPED`). It is called on the thread that calls the update, often
/// (up to every few microseconds), so it should only read a flag, e.g. a
/// `volatile sig_atomic_t` set by a signal handler, or compare a clock with a deadline.
pub type PvfcStopFunction = Option<unsafe extern "C" fn(data: *mut c_void) -> c_int>;

/// The non-NULL [`PvfcStopFunction`], as the controller keeps it. The public alias spells
/// the pointer type out, the form the header's nullable function pointer is generated
/// from.
type StopFunction = unsafe extern "C" fn(data: *mut c_void) -> c_int;

/// Why a call failed, with what the message says.
#[derive(Debug)]
enum Failure {
    /// A required pointer argument is NULL.
    Null(&'static str),
    /// An enum field of the settings holds no value of its enum.
    Choice {
        field: &'static str,
        code: u32,
        /// The enum's names; each one's code is its index (tested).
        names: &'static [&'static str],
    },
    /// The solver refused.
    Solver(SolverError),
    /// The model refused a state outside any solver (`pvfc_model_f`).
    State(StateError),
    /// The model refused a non-finite input component outside any solver (`pvfc_model_f`).
    Input { name: &'static str, value: f64 },
    /// A finite state and input too large for the model: its derivative came out
    /// non-finite (`pvfc_model_f`). Named by the first such component of `dx` and by the
    /// largest component of `x` and `u` in magnitude.
    Derivative {
        name: &'static str,
        value: f64,
        largest: &'static str,
        largest_value: f64,
    },
    /// No start report exists.
    NoStartReport,
    /// A parameter without a default was asked for its default.
    NoDefault {
        model: &'static str,
        name: &'static str,
    },
    /// A model name that is not valid UTF-8 or names no model (its bytes, lossily).
    UnknownModel(String),
    /// An argument `dt` of `pvfc_settings_default` whose default `zeta = 1 / dt` is refused.
    DefaultZeta { dt: f64, error: SettingsError },
    /// A count of another value than the one it must have.
    Count {
        name: &'static str,
        given: usize,
        expected: usize,
        what: &'static str,
    },
    /// An initial guess of neither one input nor one per stage.
    GuessLength {
        given: usize,
        /// The horizon's stages, `N`.
        stages: usize,
    },
    /// An index past the end of a list.
    Index {
        name: &'static str,
        index: usize,
        len: usize,
    },
    /// A call that takes the paper's weights struct on a controller of another model.
    NotThePapersModel {
        model: &'static str,
        instead: &'static str,
    },
    /// The visual feedback loop refused a call or failed in it (`pvfc_loop_*`).
    Loop(ControllerError),
    /// A camera struct the camera model refuses.
    Camera(CameraError),
    /// A pose argument that does not show the whole target on the loop's side of the image
    /// plane (the camera model's [`DepthError`]).
    Depth {
        argument: &'static str,
        error: DepthError,
    },
    /// A pose argument that is not a pose.
    Pose {
        /// The argument's name.
        argument: &'static str,
        error: PoseError,
    },
    /// The planner refused its settings, its start or its goal.
    Planner(PlannerError),
    /// A planner settings field out of range, named as C names it.
    PlannerSetting(ParameterProblem),
    /// An enum field of the planner settings holds no value of its enum.
    PlannerChoice {
        field: &'static str,
        code: u32,
        names: &'static [&'static str],
    },
    /// A count of per-feature planner gains that is neither 0 nor two per point.
    GainCount { given: usize, expected: usize },
}

impl Failure {
    fn status(&self) -> PvfcStatus {
        match self {
            Self::Null(_) => PvfcStatus::NullPointer,
            Self::Choice { .. } | Self::DefaultZeta { .. } => PvfcStatus::InvalidSettings,
            Self::Solver(e) => PvfcStatus::of(e),
            Self::State(_) => PvfcStatus::InvalidState,
            Self::Input { .. } | Self::Derivative { .. } => PvfcStatus::InvalidArgument,
            Self::NoStartReport | Self::NoDefault { .. } => PvfcStatus::Unavailable,
            Self::UnknownModel(_)
            | Self::Count { .. }
            | Self::GuessLength { .. }
            | Self::Index { .. }
            | Self::NotThePapersModel { .. } => PvfcStatus::InvalidArgument,
            Self::Loop(e) => PvfcStatus::of_loop(e),
            Self::Camera(_) => PvfcStatus::InvalidCamera,
            Self::Pose { .. } | Self::Depth { .. } => PvfcStatus::InvalidPose,
            Self::Planner(e) => PvfcStatus::of_planner(e),
            Self::PlannerSetting(_) | Self::PlannerChoice { .. } | Self::GainCount { .. } => {
                PvfcStatus::InvalidPlannerSettings
            }
        }
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Null(arg) => write!(f, "argument `{arg}` is NULL"),
            Self::Choice { field, code, names } => {
                write!(f, "invalid setting `{field}` = {code}: must be one of")?;
                choices(f, names)
            }
            Self::PlannerChoice { field, code, names } => {
                write!(
                    f,
                    "invalid planner setting `{field}` = {code}: must be one of"
                )?;
                choices(f, names)
            }
            Self::DefaultZeta { dt, error } => write!(
                f,
                "argument `dt` = {}: its default setting `zeta` = 1/dt = {}: {} (set zeta)",
                Num(*dt),
                error.value,
                error.requirement
            ),
            Self::Solver(e) => write!(f, "{e}"),
            Self::State(e) => write!(f, "{e}"),
            Self::Input { name, value } => {
                write!(f, "input component {name} = {} is not finite", Num(*value))
            }
            Self::Derivative {
                name,
                value,
                largest,
                largest_value,
            } => write!(
                f,
                "the derivative of state component {name} = {} is not finite: the state and \
                 input are too large for the model (the largest in magnitude is {largest} = {})",
                Num(*value),
                Num(*largest_value)
            ),
            Self::NoStartReport => f.write_str(
                "no start report: no initial solve has converged since the controller was \
                 created or reset",
            ),
            Self::NoDefault { model, name } => write!(
                f,
                "parameter `{name}` of the model `{model}` has no default: every caller must \
                 give it"
            ),
            Self::UnknownModel(name) => write!(
                f,
                "argument `model` = {}: no such model; the models are {}",
                LoopModel::shown_name(name),
                LoopModel::names()
            ),
            Self::Count {
                name,
                given,
                expected,
                what,
            } => write!(f, "argument `{name}` = {given}: must be {expected}, {what}"),
            Self::GuessLength { given, stages } => write!(
                f,
                "argument `n` = {given}: must be PVFC_NU = {NU} (one input for every stage) or \
                 N * PVFC_NU = {} (one per stage, N = {stages})",
                stages.saturating_mul(NU)
            ),
            Self::Index { name, index, len } => {
                write!(f, "argument `{name}` = {index}: must be below {len}")
            }
            Self::NotThePapersModel { model, instead } => write!(
                f,
                "the controller runs the model `{model}`, whose parameters are not the paper's \
                 weights struct: use {instead}"
            ),
            Self::Loop(e) => write!(f, "{e}"),
            // Some of the camera module's messages name the camera themselves: once is
            // enough ("camera: camera: intrinsic ..." before).
            Self::Camera(
                e @ (CameraError::NonFinitePoint { .. }
                | CameraError::Intrinsic { .. }
                | CameraError::Fov { .. }
                | CameraError::CollinearPoints { .. }),
            ) => write!(f, "{e}"),
            Self::Camera(e) => write!(f, "camera: {e}"),
            Self::Pose { argument, error } => write!(f, "argument `{argument}` {error}"),
            Self::Depth { argument, error } => write!(f, "argument `{argument}` {error}"),
            Self::Planner(e) => write!(f, "{e}"),
            Self::PlannerSetting(p) => {
                // The struct's names: a per-feature gain is an element of `ks_per_feature`.
                match (p.field, p.index) {
                    ("ks", Some(i)) => write!(f, "invalid planner setting `ks_per_feature[{i}]`"),
                    (field, _) => write!(f, "invalid planner setting `{field}`"),
                }?;
                write!(f, " = {}: {}", Num(p.value), p.requirement)
            }
            Self::GainCount { given, expected } => write!(
                f,
                "invalid planner setting `ks_count` = {given}: must be 0 (`ks` for every \
                 coordinate) or {expected} (two gains per point of the camera)"
            ),
        }
    }
}

/// The names of an enum's values with their codes, each code its index: ` A (0), B (1)`.
fn choices(f: &mut fmt::Formatter<'_>, names: &[&str]) -> fmt::Result {
    for (i, name) in names.iter().enumerate() {
        let sep = if i == 0 { " " } else { ", " };
        write!(f, "{sep}{name} ({i})")?;
    }
    Ok(())
}

/// Runs an entry point's body: no panic escapes, and a failure becomes its status code with
/// the message kept for `pvfc_last_error_message`.
fn guard(function: &'static str, body: impl FnOnce() -> Result<(), Failure>) -> PvfcStatus {
    match catch_unwind(AssertUnwindSafe(body)) {
        Ok(Ok(())) => PvfcStatus::Ok,
        Ok(Err(failure)) => {
            message::set(function, &failure);
            failure.status()
        }
        Err(payload) => {
            message::set_panic(function, payload.as_ref());
            PvfcStatus::Panic
        }
    }
}

/// `*p` after a NULL check.
///
/// # Safety
///
/// `p` is NULL or aligned and valid for reads of a `T` whose every bit pattern is valid.
unsafe fn read<T: Copy>(p: *const T, name: &'static str) -> Result<T, Failure> {
    if p.is_null() {
        return Err(Failure::Null(name));
    }
    // SAFETY: non-NULL here, valid for reads by the caller's guarantee.
    Ok(unsafe { p.read() })
}

/// Fills `*out` with the default settings for a final horizon `tf` and a control period
/// `dt` (both in s): `N = 10`, `zeta = 1/dt`, `h = 1e-6`, `kmax = 10`, horizon growth
/// `alpha = 10`, single shooting, the minimising start, an initial solve to `|F| <= 1e-10`.
/// The paper's simulation uses `tf = 0.04`, `dt = 0.002`.
///
/// Returns `PVFC_STATUS_INVALID_SETTINGS` (with `*out` still filled) when `tf` or `dt` is
/// not finite and positive, or `dt` is so small that `zeta = 1/dt` is infinite.
///
/// # Safety
///
/// `out` is NULL or valid for writes of a `PvfcSettings`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_settings_default(
    tf: f64,
    dt: f64,
    out: *mut PvfcSettings,
) -> PvfcStatus {
    guard("pvfc_settings_default", || {
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let settings = Settings::new(tf, dt);
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(settings.into()) };
        settings.validate().map_err(|e| match e.field {
            // A finite positive `dt` whose default `zeta = 1 / dt` is not (a subnormal
            // `dt`): named by the argument, not by a field the caller never set.
            "zeta" if dt.is_finite() && dt > 0.0 => Failure::DefaultZeta { dt, error: e },
            _ => Failure::Solver(SolverError::InvalidSettings(e)),
        })
    })
}

/// Creates a controller from the settings and the weights, allocating every buffer it will
/// ever use, and stores it in `*out` (NULL on failure). Release it with
/// `pvfc_controller_free`.
///
/// Fails, with `*out` NULL and nothing left allocated, with `PVFC_STATUS_NULL_POINTER`,
/// `PVFC_STATUS_INVALID_SETTINGS` naming the first bad field (or `n`, `kmax` and
/// `init_kmax` when their workspace is above `PVFC_MAX_WORKSPACE_BYTES`),
/// `PVFC_STATUS_INVALID_WEIGHTS` naming a weight outside its domain, or
/// `PVFC_STATUS_ALLOCATION`. Any thread may call it; the settings and weights are copied,
/// not kept.
///
/// # Safety
///
/// Each pointer is NULL or valid: `settings` and `weights` for reads of their struct,
/// `out` for a write of a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_new(
    settings: *const PvfcSettings,
    weights: *const Params,
    out: *mut *mut PvfcController,
) -> PvfcStatus {
    guard("pvfc_controller_new", || {
        let build = |settings| {
            // SAFETY: NULL or valid for reads; `Params` is plain `f64`s.
            let weights = unsafe { read(weights, "weights") }?;
            LoopModel::paper()
                .solver(settings, &weights.to_array())
                .map_err(Failure::Solver)
        };
        // SAFETY: the caller's guarantees for `out` and `settings`.
        unsafe { create(out, settings, build) }
    })
}

/// What both constructors do around building the solver: `*out` is NULL until the
/// controller exists, the settings are read through the checks of C's enum fields, and the
/// solver `build` makes from them becomes the controller stored in `*out`.
///
/// # Safety
///
/// `out` is NULL or valid for a write of a pointer; `settings` is NULL or valid for reads.
unsafe fn create(
    out: *mut *mut PvfcController,
    settings: *const PvfcSettings,
    build: impl FnOnce(Settings) -> Result<Box<dyn LoopSolver>, Failure>,
) -> Result<(), Failure> {
    if out.is_null() {
        return Err(Failure::Null("out"));
    }
    // SAFETY: non-NULL, valid for writes by the caller's guarantee.
    unsafe { out.write(ptr::null_mut()) };
    if settings.is_null() {
        return Err(Failure::Null("settings"));
    }
    // SAFETY: non-NULL, valid for reads by the caller's guarantee.
    let settings = unsafe { read_settings(settings) }?;
    let controller = Box::new(PvfcController {
        law: RecedingHorizonController::with_solver(build(settings)?),
        poisoned: false,
        stop: None,
    });
    // SAFETY: as above.
    unsafe { out.write(Box::into_raw(controller)) };
    Ok(())
}

/// The number of models a controller can run: the paper's (`visual_servo`, index 0) and
/// every other generated model with its states and inputs and the paper's weights among
/// its parameters.
#[unsafe(no_mangle)]
pub extern "C" fn pvfc_model_count() -> usize {
    LoopModel::all().len()
}

/// Writes to `*out` the name of the model `index` (below `pvfc_model_count()`): a static
/// string, for `pvfc_controller_new_model`. An index past the end is
/// `PVFC_STATUS_INVALID_ARGUMENT`, `*out` untouched.
///
/// # Safety
///
/// `out` is NULL or valid for a write of a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_model_name(index: usize, out: *mut *const c_char) -> PvfcStatus {
    guard("pvfc_model_name", || {
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let names = names::models();
        let name = names.get(index).ok_or(Failure::Index {
            name: "index",
            index,
            len: names.len(),
        })?;
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(name.model.as_ptr()) };
        Ok(())
    })
}

/// Writes to `*out` the number of parameters of the model `model` (the length of the
/// `params` array of `pvfc_controller_new_model`). A name of no model is
/// `PVFC_STATUS_INVALID_ARGUMENT` listing the models, `*out` untouched.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `out` is NULL or valid for writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_model_parameter_count(
    model: *const c_char,
    out: *mut usize,
) -> PvfcStatus {
    guard("pvfc_model_parameter_count", || {
        // SAFETY: NULL or a NUL-terminated string (caller's guarantee).
        let model = unsafe { model_named(model) }?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(model.parameter_count()) };
        Ok(())
    })
}

/// Writes to `*out` the name of the parameter `index` of the model `model`, one per scalar
/// in the order of the `params` array (`"r[0]"` for the first of a block): a static string.
/// A name of no model or an index past the end is `PVFC_STATUS_INVALID_ARGUMENT`, `*out`
/// untouched.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `out` is NULL or valid for a write of a
/// pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_model_parameter_name(
    model: *const c_char,
    index: usize,
    out: *mut *const c_char,
) -> PvfcStatus {
    guard("pvfc_model_parameter_name", || {
        // SAFETY: NULL or a NUL-terminated string (caller's guarantee).
        let model = unsafe { model_named(model) }?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let names = &names::of(model.name)
            .ok_or_else(|| Failure::UnknownModel(model.name.to_string()))?
            .parameters;
        let name = names.get(index).ok_or(Failure::Index {
            name: "index",
            index,
            len: names.len(),
        })?;
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(name.as_ptr()) };
        Ok(())
    })
}

/// Writes to `*out` the default of the parameter `index` of the model `model` (in the order
/// of `pvfc_model_parameter_name`): the value its derivation gives a parameter a
/// configuration may omit. A parameter every caller must give has none:
/// `PVFC_STATUS_UNAVAILABLE`, `*out` untouched. A program that fills the parameters by name
/// can take every one it does not know from here, and so keeps working when a derivation
/// adds a parameter with a default. A name of no model or an index past the end is
/// `PVFC_STATUS_INVALID_ARGUMENT`.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `out` is NULL or valid for a write of a
/// double.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_model_parameter_default(
    model: *const c_char,
    index: usize,
    out: *mut f64,
) -> PvfcStatus {
    guard("pvfc_model_parameter_default", || {
        // SAFETY: NULL or a NUL-terminated string (caller's guarantee).
        let model = unsafe { model_named(model) }?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let defaults = model.parameter_defaults;
        let default = defaults.get(index).ok_or(Failure::Index {
            name: "index",
            index,
            len: defaults.len(),
        })?;
        let value = default.ok_or(Failure::NoDefault {
            model: model.name,
            name: model.parameter_names[index],
        })?;
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(value) };
        Ok(())
    })
}

/// The model of a C string argument `model`.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string.
unsafe fn model_named(model: *const c_char) -> Result<&'static LoopModel, Failure> {
    if model.is_null() {
        return Err(Failure::Null("model"));
    }
    // SAFETY: non-NULL and NUL-terminated by the caller's guarantee.
    let name = unsafe { CStr::from_ptr(model) };
    name.to_str()
        .ok()
        .and_then(LoopModel::named)
        .ok_or_else(|| Failure::UnknownModel(name.to_string_lossy().into_owned()))
}

/// The `n` parameters of `model` at `p`, after a NULL check and a check that `n` is the
/// model's number of parameters. The count is checked before any slice is formed: a slice
/// of a count C made up (`SIZE_MAX`) is undefined behaviour, and in a build with debug
/// assertions an abort that no guard catches.
///
/// # Safety
///
/// `p` is NULL or valid for reads of `n` doubles.
unsafe fn parameters<'a>(
    p: *const f64,
    n: usize,
    model: &'static str,
    expected: usize,
) -> Result<&'a [f64], Failure> {
    if p.is_null() {
        return Err(Failure::Null("params"));
    }
    if n != expected {
        return Err(Failure::Solver(SolverError::ParameterCount {
            model,
            expected,
            given: n,
        }));
    }
    // SAFETY: non-NULL, valid for reads of `n` doubles by the caller's guarantee, and `n`
    // is a model's number of parameters, far below `isize::MAX / 8`.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Creates a controller on the model named `model` (see `pvfc_model_name`; `"visual_servo"`
/// is the paper's and gives the controller of `pvfc_controller_new`), with its `n_params`
/// parameters in the order of `pvfc_model_parameter_name`, and stores it in `*out` (NULL on
/// failure). Release it with `pvfc_controller_free`; every other call works on it as on the
/// paper's, but `pvfc_controller_set_weights` (use `pvfc_controller_set_params`).
///
/// Fails, with `*out` NULL and nothing left allocated, with `PVFC_STATUS_NULL_POINTER`,
/// `PVFC_STATUS_INVALID_ARGUMENT` for an unknown model or another number of parameters
/// than the model has, `PVFC_STATUS_INVALID_SETTINGS` (as `pvfc_controller_new`, the
/// workspace counted on this model), `PVFC_STATUS_INVALID_WEIGHTS` naming a parameter
/// outside its domain, or `PVFC_STATUS_ALLOCATION`. The settings and parameters are
/// copied, not kept.
///
/// # Safety
///
/// `model` is NULL or a NUL-terminated string; `settings` is NULL or valid for reads;
/// `params` is NULL or valid for reads of `n_params` doubles; `out` is NULL or valid for a
/// write of a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_new_model(
    model: *const c_char,
    settings: *const PvfcSettings,
    params: *const f64,
    n_params: usize,
    out: *mut *mut PvfcController,
) -> PvfcStatus {
    guard("pvfc_controller_new_model", || {
        let build = |settings| {
            // SAFETY: NULL or a NUL-terminated string (caller's guarantee).
            let model = unsafe { model_named(model) }?;
            // SAFETY: NULL or valid for reads of `n_params` doubles (caller's guarantee).
            let params =
                unsafe { parameters(params, n_params, model.name, model.parameter_count()) }?;
            model.solver(settings, params).map_err(Failure::Solver)
        };
        // SAFETY: the caller's guarantees for `out` and `settings`.
        unsafe { create(out, settings, build) }
    })
}

/// Writes to `*out` the name of the model the controller runs (a static string).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `out` is NULL or valid for a write of a pointer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_model(
    ctrl: *const PvfcController,
    out: *mut *const c_char,
) -> PvfcStatus {
    guard("pvfc_controller_model", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let name = ctrl.law.solver().model_name();
        let names = names::of(name).ok_or_else(|| Failure::UnknownModel(name.to_string()))?;
        // SAFETY: non-NULL, valid for writes by the caller's guarantee.
        unsafe { out.write(names.model.as_ptr()) };
        Ok(())
    })
}

/// Writes the controller's `n` parameters to `params` (in the order of
/// `pvfc_model_parameter_name`); `n` must be the model's number of parameters
/// (`PVFC_STATUS_INVALID_ARGUMENT` otherwise, nothing written).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `params` is NULL or valid for writes of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_params(
    ctrl: *const PvfcController,
    params: *mut f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_params", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if params.is_null() {
            return Err(Failure::Null("params"));
        }
        let p = ctrl.law.solver().params();
        if p.len() != n {
            return Err(Failure::Solver(SolverError::ParameterCount {
                model: ctrl.law.solver().model_name(),
                expected: p.len(),
                given: n,
            }));
        }
        // SAFETY: non-NULL, valid for writes of `n` doubles (caller's guarantee), and `n`
        // is the source's length.
        unsafe { ptr::copy_nonoverlapping(p.as_ptr(), params, n) };
        Ok(())
    })
}

/// Changes the controller's parameters between updates (the continuation then tracks the
/// new optimum): `n` values in the order of `pvfc_model_parameter_name`, for a controller of
/// any model. Another count is `PVFC_STATUS_INVALID_ARGUMENT`, a value outside its domain
/// `PVFC_STATUS_INVALID_WEIGHTS`; either leaves the old parameters.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `params` is NULL
/// or valid for reads of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_set_params(
    ctrl: *mut PvfcController,
    params: *const f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_set_params", || {
        // SAFETY: NULL or a live controller not used elsewhere (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        // SAFETY: NULL or valid for reads of `n` doubles (caller's guarantee).
        let params = unsafe {
            parameters(
                params,
                n,
                ctrl.law.solver().model_name(),
                ctrl.law.solver().parameter_names().len(),
            )
        }?;
        ctrl.law
            .solver_mut()
            .set_params(params)
            .map_err(Failure::Solver)
    })
}

/// Writes to `*n` the number of the controller's extra states: the model's states after the
/// 14 measured ones, which the controller keeps itself (3 for `visual_servo_integral`'s
/// integral of the position error, 0 for a model of the paper's states).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `n` is NULL or valid for a write.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_extra_state_count(
    ctrl: *const PvfcController,
    n: *mut usize,
) -> PvfcStatus {
    guard("pvfc_controller_extra_state_count", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if n.is_null() {
            return Err(Failure::Null("n"));
        }
        // SAFETY: non-NULL, valid for a write (caller's guarantee).
        unsafe { n.write(ctrl.law.solver().extra_state().len()) };
        Ok(())
    })
}

/// The extra states' values as `pvfc_controller_extra_state` and
/// `pvfc_controller_set_extra_state` take them: `n` must be their number
/// (`PVFC_STATUS_INVALID_ARGUMENT` otherwise, naming the count as given, to the unit:
/// `SIZE_MAX` is 18446744073709551615, not a rounded double).
fn extra_state_count(ctrl: &PvfcController, n: usize) -> Result<(), Failure> {
    let expected = ctrl.law.solver().extra_state().len();
    if n == expected {
        Ok(())
    } else {
        Err(Failure::Count {
            name: "n",
            given: n,
            expected,
            what: "the number of extra states (pvfc_controller_extra_state_count)",
        })
    }
}

/// Writes the controller's `n` extra states (see `pvfc_controller_extra_state_count`) as of
/// its last update to `z`: zero before the first and after a reset.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `z` is NULL or valid for writes of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_extra_state(
    ctrl: *const PvfcController,
    z: *mut f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_extra_state", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if z.is_null() {
            return Err(Failure::Null("z"));
        }
        extra_state_count(ctrl, n)?;
        // SAFETY: non-NULL, valid for writes of `n` doubles (caller's guarantee), and `n`
        // is the source's length.
        unsafe { ptr::copy_nonoverlapping(ctrl.law.solver().extra_state().as_ptr(), z, n) };
        Ok(())
    })
}

/// Sets the controller's `n` extra states (see `pvfc_controller_extra_state_count`), from
/// which its next update advances them. Another count is `PVFC_STATUS_INVALID_ARGUMENT`, a
/// value that is not finite too; either leaves them as they were.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `z` is NULL or
/// valid for reads of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_set_extra_state(
    ctrl: *mut PvfcController,
    z: *const f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_set_extra_state", || {
        // SAFETY: NULL or a live controller not used elsewhere (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        if z.is_null() {
            return Err(Failure::Null("z"));
        }
        extra_state_count(ctrl, n)?;
        // SAFETY: non-NULL, valid for reads of `n` doubles (caller's guarantee), and `n` is
        // the model's number of extra states, a handful.
        let z = unsafe { std::slice::from_raw_parts(z, n) };
        ctrl.law
            .solver_mut()
            .set_extra_state(z)
            .map_err(Failure::Solver)
    })
}

/// The count of a whole input sequence as `pvfc_controller_solution` and
/// `pvfc_controller_initial_guess` write it: `n` must be `N * PVFC_NU`
/// (`PVFC_STATUS_INVALID_ARGUMENT` otherwise).
fn sequence_count(ctrl: &PvfcController, n: usize) -> Result<(), Failure> {
    let expected = ctrl.law.solver().settings().n * NU;
    if n == expected {
        Ok(())
    } else {
        Err(Failure::Count {
            name: "n",
            given: n,
            expected,
            what: "N * PVFC_NU, one input per stage of the horizon",
        })
    }
}

/// Writes `sequence`, `n` doubles of whole stages, to `u` after the NULL and count checks.
///
/// # Safety
///
/// `u` is NULL or valid for writes of `n` doubles.
unsafe fn write_sequence(
    ctrl: &PvfcController,
    sequence: &[[f64; NU]],
    u: *mut f64,
    n: usize,
) -> Result<(), Failure> {
    if u.is_null() {
        return Err(Failure::Null("u"));
    }
    sequence_count(ctrl, n)?;
    let values = sequence.as_flattened();
    // SAFETY: non-NULL, valid for writes of `n` doubles (caller's guarantee), and `n` is
    // the source's length (`N` stages of `PVFC_NU`).
    unsafe { ptr::copy_nonoverlapping(values.as_ptr(), u, n) };
    Ok(())
}

/// Writes the controller's whole input sequence `U = (u_0 .. u_{N-1})` of its current
/// iterate to `u`, stage by stage (`PVFC_NU` doubles each): zero before the first update and
/// after a reset, unless an initial guess was set. A run's last sequence is a guess for a
/// later start (`pvfc_controller_set_initial_guess`). `n` must be `N * PVFC_NU`
/// (`PVFC_STATUS_INVALID_ARGUMENT` otherwise, nothing written).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `u` is NULL or valid for writes of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_solution(
    ctrl: *const PvfcController,
    u: *mut f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_solution", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        // SAFETY: NULL or valid for writes of `n` doubles (caller's guarantee).
        unsafe { write_sequence(ctrl, ctrl.law.solver().solution(), u, n) }
    })
}

/// Writes the input sequence the controller's initial solves start from (`N * PVFC_NU`
/// doubles, stage by stage; zero unless `pvfc_controller_set_initial_guess` set it) to `u`.
/// `n` must be `N * PVFC_NU` (`PVFC_STATUS_INVALID_ARGUMENT` otherwise, nothing written).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `u` is NULL or valid for writes of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_initial_guess(
    ctrl: *const PvfcController,
    u: *mut f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_initial_guess", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        // SAFETY: NULL or valid for writes of `n` doubles (caller's guarantee).
        unsafe { write_sequence(ctrl, ctrl.law.solver().initial_guess(), u, n) }
    })
}

/// Sets the input sequence every later initial solve starts from, in place of zero: `n =
/// PVFC_NU` doubles for one input at every stage, or `n = N * PVFC_NU` for one per stage,
/// stage by stage. A start near the solution wanted (a previous run's
/// `pvfc_controller_solution`, an offline plan) needs fewer iterations and may reach a
/// minimum that a start from zero misses. Before the first update the iterate becomes the
/// guess at once; on a running controller the guess waits for the next start, after
/// `pvfc_controller_reset`, which keeps it. Another `n`, or a value that is not finite, is
/// `PVFC_STATUS_INVALID_ARGUMENT` and leaves the guess as it was.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `u` is NULL or
/// valid for reads of `n` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_set_initial_guess(
    ctrl: *mut PvfcController,
    u: *const f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_set_initial_guess", || {
        // SAFETY: NULL or a live controller not used elsewhere (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        if u.is_null() {
            return Err(Failure::Null("u"));
        }
        let stages = ctrl.law.solver().settings().n;
        if n != NU && n != stages * NU {
            return Err(Failure::GuessLength { given: n, stages });
        }
        // SAFETY: non-NULL, valid for reads of `n` doubles (caller's guarantee); `n` is at
        // most the horizon's `N * PVFC_NU`, whose buffers the controller holds.
        let values = unsafe { std::slice::from_raw_parts(u, n) };
        let (guess, _) = values.as_chunks::<NU>();
        ctrl.law
            .solver_mut()
            .set_initial_guess(guess)
            .map_err(Failure::Solver)
    })
}

/// Writes to `out` the states the controller's current input sequence predicts over the
/// horizon from the measured state `x` (`PVFC_NX` doubles) at time `t`: `N + 1` states of
/// `PVFC_NX` doubles, `x` first, each next one an Euler step of the model over the
/// horizon's step `T(t) / N` (the model the controller optimises). After an update at `t`
/// the sequence is the one advanced for the next period. For looking ahead: where the plan
/// takes the camera, whether the image features stay in view along it. `n` must be
/// `(N + 1) * PVFC_NX` (`PVFC_STATUS_INVALID_ARGUMENT` otherwise); that, a refused `t`
/// (`PVFC_STATUS_INVALID_TIME`) or `x` (`PVFC_STATUS_INVALID_STATE`) write nothing. Never
/// allocates, and leaves the controller as it was.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `x` is NULL or
/// valid for reads of `PVFC_NX` doubles; `out` is NULL or valid for writes of `n` doubles,
/// not overlapping `x`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_predicted_states(
    ctrl: *mut PvfcController,
    t: f64,
    x: *const f64,
    out: *mut f64,
    n: usize,
) -> PvfcStatus {
    guard("pvfc_controller_predicted_states", || {
        // SAFETY: NULL or a live controller not used elsewhere meanwhile (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        // SAFETY: NULL or valid for reads of NX doubles.
        let x = unsafe { read(x.cast::<[f64; NX]>(), "x") }?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let points = ctrl.law.solver().settings().n + 1;
        if n != points * NX {
            return Err(Failure::Count {
                name: "n",
                given: n,
                expected: points * NX,
                what: "(N + 1) * PVFC_NX, one state per point of the horizon",
            });
        }
        // SAFETY: non-NULL, valid for writes of `n = points * NX` doubles (caller's
        // guarantee); `[f64; NX]` has the alignment of `f64`.
        let out = unsafe { std::slice::from_raw_parts_mut(out.cast::<[f64; NX]>(), points) };
        ctrl.law
            .solver_mut()
            .predicted_states(t, &x, out)
            .map_err(Failure::Solver)
    })
}

/// Releases a controller and every buffer it holds. NULL is allowed (nothing happens).
/// Strings the interface returned stay valid (they are static). Freeing a controller
/// twice is undefined behaviour, as for `free`.
///
/// # Safety
///
/// `ctrl` is NULL or a controller from `pvfc_controller_new` or `pvfc_controller_new_model`
/// not yet freed and used by no other thread meanwhile; it must not be used afterwards.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_free(ctrl: *mut PvfcController) {
    if ctrl.is_null() {
        return;
    }
    // Dropping the buffers cannot panic; the guard keeps it that way if that ever changes.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: by the caller's guarantee `ctrl` came from `Box::into_raw` in
        // `pvfc_controller_new` and is released only here, once.
        drop(unsafe { Box::from_raw(ctrl) });
    }));
}

/// One control period: updates the controller with the time `t` (s, not before the
/// previous update's) and the state `x`, and writes the input to apply over the coming
/// period to `u`. The first update (after creation or a reset) solves the initial problem.
/// Allocates nothing, also when it fails.
///
/// State, `PVFC_NX` doubles: `x = [p_ec (3), q_ec (4), p_ee (3), q_ee (4)]`, the
/// control error `g_ec = g_cd^-1 g_co` and the estimation error `g_ee = gbar^-1 g_co` as
/// positions in m and unit quaternions, scalar first.
/// Input, `PVFC_NU` doubles: `u = [u_c (6); u_e (6)]`, each a body velocity `(v, w)` in
/// m/s and rad/s.
///
/// `status` may be NULL; otherwise it receives the update's health (log `optimality`).
/// On failure `u` (when not NULL) is set to zero (a stop) and `status` is not written.
/// The codes, and what each leaves:
/// - `PVFC_STATUS_NULL_POINTER` (`ctrl`, `x` or `u`), `PVFC_STATUS_INVALID_TIME`,
///   `PVFC_STATUS_TIME_WENT_BACKWARDS`, `PVFC_STATUS_INVALID_STATE`: refused before
///   anything is computed; the controller is unchanged and the next good update continues.
/// - `PVFC_STATUS_NON_FINITE`, `PVFC_STATUS_DIVERGED`, `PVFC_STATUS_INITIAL_SOLVE_FAILED`,
///   `PVFC_STATUS_SADDLE_START`: the solver failed; every later update answers
///   `PVFC_STATUS_NEEDS_RESET` until `pvfc_controller_reset`. A state that passes the checks
///   but lies far outside the model's range (a position of 1e20 m) ends here too, and the
///   message then names the state's largest component (`p_ec[0] = 1e20`).
/// - `PVFC_STATUS_STOPPED`: the function set by `pvfc_controller_set_stop` stopped the
///   initial solve; the controller is as a reset leaves it and the next update starts again.
/// - `PVFC_STATUS_PANIC`: a bug; the controller refuses updates until it is reset.
///
/// `pvfc_controller_input` and `pvfc_controller_status` keep the last successful update's
/// values after any failure. The first update (after creation or a reset) runs the
/// initial solve, up to `init_max_iter` iterations of up to `init_kmax` products each: it
/// can take many control periods (milliseconds for the paper's settings), so run it before
/// the loop must keep time; `pvfc_controller_set_stop` lets a program end it early.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `x` is NULL or
/// valid for reads of `PVFC_NX` doubles; `u` is NULL or valid for writes of `PVFC_NU`
/// doubles; `status` is NULL or valid for writes of a `PvfcSolverStatus`. `x` and `u` may
/// overlap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_update(
    ctrl: *mut PvfcController,
    t: f64,
    x: *const f64,
    u: *mut f64,
    status: *mut PvfcSolverStatus,
) -> PvfcStatus {
    let code = guard("pvfc_controller_update", || {
        // SAFETY: NULL or a live controller not used elsewhere meanwhile (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        if u.is_null() {
            return Err(Failure::Null("u"));
        }
        // SAFETY: NULL or valid for reads of NX doubles; copied, so `u` may alias it.
        let x = unsafe { read(x.cast::<[f64; NX]>(), "x") }?;
        if ctrl.poisoned {
            return Err(Failure::Solver(SolverError::NeedsReset));
        }
        let solver = ctrl.law.solver_mut();
        let st = match ctrl.stop {
            // SAFETY: the caller's function, called with its own data as
            // `pvfc_controller_set_stop` documents.
            Some((f, data)) => solver.update_with_stop(t, &x, &|| unsafe { f(data) } != 0),
            None => solver.update(t, &x),
        }
        .map_err(Failure::Solver)?;
        // SAFETY: non-NULL, valid for writes of NU doubles (caller's guarantee).
        unsafe { u.cast::<[f64; NU]>().write(*ctrl.law.solver().u0()) };
        if !status.is_null() {
            // SAFETY: non-NULL, valid for writes (caller's guarantee).
            unsafe { status.write(st.into()) };
        }
        Ok(())
    });
    if code != PvfcStatus::Ok {
        if code == PvfcStatus::Panic {
            // SAFETY: as in the body, whose borrow has ended with it.
            if let Some(ctrl) = unsafe { ctrl.as_mut() } {
                ctrl.poisoned = true;
            }
        }
        if !u.is_null() {
            // SAFETY: non-NULL, valid for writes of NU doubles (caller's guarantee).
            unsafe { u.cast::<[f64; NU]>().write([0.0; NU]) };
        }
    }
    code
}

/// Writes to `u` (`PVFC_NU` doubles) the input of the last successful update: zero before the
/// first and after a reset; a failed update leaves it as it was.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `u` is NULL or valid for writes of `PVFC_NU` doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_input(
    ctrl: *const PvfcController,
    u: *mut f64,
) -> PvfcStatus {
    guard("pvfc_controller_input", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if u.is_null() {
            return Err(Failure::Null("u"));
        }
        // SAFETY: non-NULL, valid for writes of NU doubles (caller's guarantee).
        unsafe { u.cast::<[f64; NU]>().write(*ctrl.law.solver().u0()) };
        Ok(())
    })
}

/// Writes to `*out` the health of the last successful update (all zero before the first
/// and after a reset).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `out` is NULL or valid for writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_status(
    ctrl: *const PvfcController,
    out: *mut PvfcSolverStatus,
) -> PvfcStatus {
    guard("pvfc_controller_status", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        // SAFETY: non-NULL, valid for writes (caller's guarantee).
        unsafe { out.write((*ctrl.law.solver().status()).into()) };
        Ok(())
    })
}

/// Writes to `*out` what the last initial solve found: the cost, `|F|`, the smallest
/// curvature and whether it is a minimum. Also available after a `PVFC_STATUS_SADDLE_START`.
/// `PVFC_STATUS_UNAVAILABLE` before the first update, after a reset, and after an initial
/// solve that did not converge.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller; `out` is NULL or valid for writes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_start_report(
    ctrl: *const PvfcController,
    out: *mut PvfcStartReport,
) -> PvfcStatus {
    guard("pvfc_controller_start_report", || {
        // SAFETY: NULL or a live controller (caller's guarantee).
        let ctrl = unsafe { ctrl.as_ref() }.ok_or(Failure::Null("ctrl"))?;
        if out.is_null() {
            return Err(Failure::Null("out"));
        }
        let report = ctrl
            .law
            .solver()
            .start_report()
            .ok_or(Failure::NoStartReport)?;
        // SAFETY: non-NULL, valid for writes (caller's guarantee).
        unsafe { out.write((*report).into()) };
        Ok(())
    })
}

/// Forgets the iterate and every trace of a failure: the next update solves the initial
/// problem again, at its own time (which may then be earlier than before). The input and
/// status read as zero, the start report is `PVFC_STATUS_UNAVAILABLE` and the extra states
/// are zero until then; the weights or parameters and the settings are kept. Allocates
/// nothing; fails only with `PVFC_STATUS_NULL_POINTER`.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_reset(ctrl: *mut PvfcController) -> PvfcStatus {
    guard("pvfc_controller_reset", || {
        // SAFETY: NULL or a live controller not used elsewhere (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        ctrl.reset();
        Ok(())
    })
}

/// Sets the function that the initial solve of the first update (after creation or a
/// reset) calls between its iterations, and the data it is called with; NULL removes it.
/// The initial solve can run for seconds or minutes within the settings' limits (many
/// `init_max_iter` iterations on a long horizon); once `stop(data)` returns nonzero it ends
/// and the update returns `PVFC_STATUS_STOPPED`, so that a program asked to end (a signal,
/// a deadline) does not wait for it. Continuation updates never call it (their work is
/// fixed). Kept by `pvfc_controller_reset`. Allocates nothing; fails only with
/// `PVFC_STATUS_NULL_POINTER`.
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `stop`, when not
/// NULL, may be called with `data` by every later update of `ctrl` on the thread calling
/// it, until it is replaced, so both must stay valid that long.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_set_stop(
    ctrl: *mut PvfcController,
    stop: PvfcStopFunction,
    data: *mut c_void,
) -> PvfcStatus {
    guard("pvfc_controller_set_stop", || {
        // SAFETY: NULL or a live controller not used elsewhere (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        ctrl.stop = stop.map(|f| (f, data));
        Ok(())
    })
}

/// Changes the weights between updates; the continuation then tracks the new optimum.
/// A weight outside its domain is `PVFC_STATUS_INVALID_WEIGHTS` naming it and leaves the old
/// ones. Allowed also on a controller that needs a reset (the reset keeps them).
/// For a controller of the paper's model only (`PVFC_STATUS_INVALID_ARGUMENT` for another,
/// whose parameters `pvfc_controller_set_params` sets).
///
/// # Safety
///
/// `ctrl` is NULL or a live controller used by no other thread meanwhile; `weights` is NULL
/// or valid for reads.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_controller_set_weights(
    ctrl: *mut PvfcController,
    weights: *const Params,
) -> PvfcStatus {
    guard("pvfc_controller_set_weights", || {
        // SAFETY: NULL or a live controller not used elsewhere (caller's guarantee).
        let ctrl = unsafe { ctrl.as_mut() }.ok_or(Failure::Null("ctrl"))?;
        // SAFETY: NULL or valid for reads; `Params` is plain `f64`s.
        let weights = unsafe { read(weights, "weights") }?;
        if ctrl.law.solver().model_name() != VisualServo::NAME {
            return Err(Failure::NotThePapersModel {
                model: ctrl.law.solver().model_name(),
                instead: "pvfc_controller_set_params",
            });
        }
        ctrl.law
            .solver_mut()
            .set_params(&weights.to_array())
            .map_err(Failure::Solver)
    })
}

/// The paper model's state equation `dx = f(x, u)` (the weights are part of the model's
/// signature; `f` reads none of them): the same generated kernel the controller predicts
/// with, for a simulated plant or a prediction on the C side. Allocates nothing.
///
/// Checked: the state as by an update (`PVFC_STATUS_INVALID_STATE`: a non-finite component,
/// or a quaternion of norm below 1e-6 or above 1e6), every component of `u` for finiteness
/// (`PVFC_STATUS_INVALID_ARGUMENT` naming it, e.g. `u_e[1]`), and the result: a state or
/// input finite but too large for the kernel (a position of 1e200 m, a velocity of
/// `DBL_MAX`) whose derivative overflows is `PVFC_STATUS_INVALID_ARGUMENT` naming the
/// derivative's component and the largest component given. So `PVFC_STATUS_OK` always
/// comes with a finite `dx`. Not checked: the weights, which `f` does not read. `dx` is
/// written only on success. Any thread may call it at any time.
///
/// # Safety
///
/// `weights` is NULL or valid for reads; `x` (`PVFC_NX` doubles) and `u` (`PVFC_NU`) are NULL or valid for
/// reads; `dx` (`PVFC_NX`) is NULL or valid for writes. They may overlap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn pvfc_model_f(
    weights: *const Params,
    x: *const f64,
    u: *const f64,
    dx: *mut f64,
) -> PvfcStatus {
    guard("pvfc_model_f", || {
        // SAFETY: each NULL or valid for reads of its type (caller's guarantee); copies.
        let weights = unsafe { read(weights, "weights") }?;
        // SAFETY: as above.
        let x = unsafe { read(x.cast::<[f64; NX]>(), "x") }?;
        // SAFETY: as above.
        let u = unsafe { read(u.cast::<[f64; NU]>(), "u") }?;
        if dx.is_null() {
            return Err(Failure::Null("dx"));
        }
        VisualServo::check_state(&x).map_err(Failure::State)?;
        if let Some((index, &value)) = u.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Failure::Input {
                name: VisualServo::INPUT_NAMES[index],
                value,
            });
        }
        let mut out = [0.0; NX];
        VisualServo::f(&x, &u, &weights.to_array(), &mut out);
        // Finite but huge components (a position of 1e200 m, a velocity of DBL_MAX) pass
        // both checks and overflow in the kernel: refused rather than returned as a
        // derivative of infinities and NaNs with `PVFC_STATUS_OK`.
        if let Some((index, &value)) = out.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            let named = VisualServo::STATE_NAMES.iter().zip(&x);
            let (largest, &largest_value) = named
                .chain(VisualServo::INPUT_NAMES.iter().zip(&u))
                .reduce(|a, b| if b.1.abs() > a.1.abs() { b } else { a })
                .expect("the model has states");
            return Err(Failure::Derivative {
                name: VisualServo::STATE_NAMES[index],
                value,
                largest,
                largest_value,
            });
        }
        // SAFETY: non-NULL, valid for writes of NX doubles (caller's guarantee).
        unsafe { dx.cast::<[f64; NX]>().write(out) };
        Ok(())
    })
}

/// The message of the last call on this thread that did not return `PVFC_STATUS_OK`
/// (naming the function, the argument and the value), or "" if there was none. A successful
/// call leaves it as it was. Never NULL.
///
/// The string lives in a fixed buffer of this thread (1024 bytes; longer messages are cut),
/// so writing it never allocates: it stays readable until the thread exits, and its
/// contents change at this thread's next failing call. Copy it to keep it.
#[unsafe(no_mangle)]
pub extern "C" fn pvfc_last_error_message() -> *const c_char {
    message::last()
}

/// The name of a status code, such as "PVFC_STATUS_DIVERGED" (a static string; never
/// NULL: "PVFC_STATUS_UNKNOWN" for a value that is no code).
#[unsafe(no_mangle)]
pub extern "C" fn pvfc_status_name(status: c_int) -> *const c_char {
    PvfcStatus::ALL
        .iter()
        .find(|s| **s as c_int == status)
        .map_or(c"PVFC_STATUS_UNKNOWN", |s| s.name())
        .as_ptr()
}
