//! The predictive visual feedback controller as a library: the C/GMRES receding-horizon
//! solver, SE(3) geometry, the camera model, the visual motion observer, the
//! navigation-function planner and its potentials, the passivity-based and receding-horizon
//! laws, and the one control loop that joins them. The number of feature points is a
//! run-time value up to a compile-time capacity (`camera::DEFAULT_CAPACITY` = 16 unless
//! named), with fixed-size buffers, so a control period allocates nothing. The plant, the
//! camera sensor and everything about files belong to the application (the simulator in
//! `sim/` is one).
//!
//! `no_std` with `alloc` (the solver sizes its workspace at run time, once, when it is
//! built); with the default `std` feature the math functions are the platform's. The
//! symbolically derived kernels are re-exported as [`kernels`] and the linear algebra as
//! [`nalgebra`], so one dependency line is enough. The technical notes in `docs/notes/`
//! explain the conventions, the model and every algorithm.
//!
//! # Where to start
//!
//! | to | use |
//! |---|---|
//! | solve the paper's receding-horizon problem from a state of your own | [`VisualServoSolver`](controller::VisualServoSolver) (C/GMRES on the paper's model): [`Cgmres::new`](cgmres::Cgmres::new) with [`Settings::new`](cgmres::Settings::new) and [`Weights`](controller::Weights), then [`update`](cgmres::Cgmres::update) every period and [`u0`](cgmres::Cgmres::u0) to apply ([`cgmres`] has the lifecycle) |
//! | run the visual feedback loop from measured image features | [`VisualFeedbackLoop`](controller::VisualFeedbackLoop) of a [`CameraModel`](camera::CameraModel), a [`VisualMotionObserver`](observer::VisualMotionObserver), a [`Reference`](controller::Reference) and a law, [`RecedingHorizonController`] or [`PassivityController`](controller::PassivityController) (the example below) |
//! | plan the reference by the navigation function (the proposed scheme) | [`Reference::Planned`](controller::Reference::Planned) of a [`Planner`](planner::Planner), started at the observer's initial estimate ([`PlannerConfig::paper_simulation`](planner::PlannerConfig::paper_simulation) has the paper's gains) |
//! | run another shipped model, chosen by name at run time | [`LoopModel::named`](loop_model::LoopModel::named) and [`RecedingHorizonController::on`], which gives a [`DynRecedingHorizonController`] |
//! | run a model of your own | [`Cgmres`](cgmres::Cgmres) over the model's generated [`OcpModel`](kernels::OcpModel) impl in [`kernels`] |
//!
//! [`prelude`] brings these types into scope with one `use`, with the traits whose methods
//! they need ([`Parameters::to_array`](kernels::Parameters::to_array) for a weight struct's kernel
//! array, [`LoopSolver`] for a solver behind a law, [`ControlLaw`](controller::ControlLaw) for
//! a law on its own).
//!
//! # Conventions
//!
//! Times and periods are in seconds, lengths in metres, angles in radians, image features in
//! pixels centred on the optical axis, stacked `[f_x1, f_y1, f_x2, f_y2, ...]`. A twist is
//! `[v; w]`, linear part first, and every velocity (`V_wc`, `V_cd`, `u_c`, `u_e`) is a body
//! velocity. The solver's state is `X = [p_ec, q_ec, p_ee, q_ee]`, positions and unit
//! quaternions (scalar first) of `g_ec` and `g_ee` ([`se3::pack_state`]), and its input
//! `u = [u_c; u_e]`. docs/notes/conventions.md fixes the rest.
//!
//! Every error type's message is one line naming the value refused and the reason; a refused
//! call changes nothing. The few calls that panic instead (an index or a count beyond a
//! buffer's capacity, a programming error) say so under "Panics".
//!
//! # Example: the loop with the planner, on a plant of your own
//!
//! ```
//! use pvfc::prelude::*;
//! use pvfc::nalgebra::Vector3;
//! use pvfc::se3;
//!
//! let weights = Weights::from(RequiredWeights {
//!     q_pc: 0.003, q_rc: 0.001, q_pe: 0.0003, q_re: 0.0001,
//!     r: [0.105, 0.105, 15.0, 15.0, 15.0, 0.105, 300.0, 300.0, 30.0, 30.0, 30.0, 300.0],
//!     rho: 1.0,
//! });
//! let points = [[0.05, 0.05, 0.0], [-0.05, 0.05, 0.0], [-0.05, -0.05, 0.0], [0.05, -0.05, 0.05]];
//! let fov = Fov { x_min: -240.0, x_max: 240.0, y_min: -320.0, y_max: 320.0 };
//! let camera = CameraModel::new(&points, 1000.0, 1000.0, fov)?; // lx, ly in px
//! let quarter_turn = Vector3::new(0.0, 0.0, core::f64::consts::FRAC_PI_2);
//! // Poses are (translation, rotation vector): the paper's simulation start and goal.
//! let mut g_co = Pose::from_rotation_vector(Vector3::new(0.2, 0.2, -1.35), Vector3::zeros());
//! let goal = Pose::from_rotation_vector(Vector3::new(-0.22, -0.31, -1.35), quarter_turn);
//! let dt = 0.002;
//! let law = RecedingHorizonController::new(Settings::new(0.04, dt), &weights)?;
//! let g_bar0 = g_co; // the observer's initial estimate, where the plan starts
//! let planner = Planner::new(camera.clone(), g_bar0, goal, PlannerConfig::paper_simulation())?;
//! let reference = Reference::Planned(Box::new(planner));
//! let mut lp = VisualFeedbackLoop::new(camera.clone(), VisualMotionObserver::new(g_bar0), reference, law, dt)?;
//! let mut v_robot = Twist::zeros(); // the plant: a robot whose velocity lags 5 ms
//! for k in 0..1000 {
//!     let features = camera.project_checked(&g_co, k as f64 * dt)?; // your image processing
//!     let out = lp.command(k as f64 * dt, &features)?;
//!     v_robot += (out.v_wc - v_robot) * (dt / 0.005);
//!     lp.commit(&v_robot)?; // what the robot executed, for the observer
//!     g_co = se3::exp(&(-v_robot * dt)).compose(&g_co);
//!     assert!(camera.in_fov(&features) && lp.law().status().optimality < 1.0);
//! }
//! assert!(goal.inverse_compose(&g_co).p.norm() < 5e-3); // 1.2 mm after 2 s: the lag slows it
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![no_std]

extern crate alloc;

pub use nalgebra;
pub use pvfc_kernels as kernels;

pub mod camera;
pub mod cgmres;
pub mod controller;
pub mod loop_model;
pub mod navigation;
pub mod observer;
pub mod planner;
pub mod se3;

use controller::RecedingHorizonController;
use loop_model::LoopSolver;

/// The receding-horizon law on a model chosen at run time
/// ([`LoopModel`](loop_model::LoopModel)), as [`RecedingHorizonController::on`] builds it:
/// the type to name in a struct or a function that holds such a law, e.g.
/// `VisualFeedbackLoop<DynRecedingHorizonController>`.
pub type DynRecedingHorizonController = RecedingHorizonController<dyn LoopSolver>;

/// The types a program that runs the controller names, and the traits their methods need:
/// `use pvfc::prelude::*;`.
pub mod prelude {
    pub use crate::DynRecedingHorizonController;
    pub use crate::camera::{CameraModel, Features, Fov};
    pub use crate::cgmres::{Cgmres, Settings, SolverError, Status};
    pub use crate::controller::{
        ControlLaw, ControllerError, PassivityController, RecedingHorizonController, Reference,
        RequiredWeights, StepOutput, VisualFeedbackLoop, VisualServoSolver, Weights,
    };
    pub use crate::loop_model::{LoopModel, LoopSolver};
    pub use crate::observer::VisualMotionObserver;
    pub use crate::planner::{Planner, PlannerConfig};
    pub use crate::se3::{Pose, PoseDistance, Twist};
    pub use pvfc_kernels::{OcpModel, Parameters};
}

/// The README's library examples, compiled and run as doctests so that what a new user
/// copies keeps working.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
struct ReadmeExamples;
