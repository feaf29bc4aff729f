//! Runtime of the predictive visual feedback controller: the C/GMRES receding-horizon
//! solver, SE(3) and camera geometry, the visual motion observer, the navigation-function
//! planner and the controllers, all linked against the kernels in the `generated` crate.

pub mod camera;
pub mod cgmres;
pub mod controller;
pub mod observer;
pub mod planner;
pub mod se3;
pub mod sim;
pub mod validation;
