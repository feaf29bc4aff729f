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

/// The README's library examples, compiled and run as doctests so that what a new user
/// copies keeps working.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
struct ReadmeExamples;
