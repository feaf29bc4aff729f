//! Closed-loop simulation of the paper's scenarios on the `pvfc` controller library, and
//! what is reported about them: the application side of the project.
//!
//! One job per module: [`scenario`] (TOML files and their checks), [`validation`] (the
//! problem checks a configuration must pass before it runs), [`sensor`] (the camera as a
//! sensor: noise, frame hold, latency, depth watchdog), [`plant`] (the true relative pose
//! and the robot's kinematic limits), [`control`] (a scenario's control loop, minus sensor
//! and plant), [`simulator`] (the library's control loop closed around sensor and plant),
//! [`record`] (the time series and CSV), [`metrics`] (cost (29) and field-of-view
//! statistics), [`figures`] (the paper's figures, drawn with `plotters`),
//! [`model`] (the generated models a scenario's receding-horizon law can run), [`keypath`]
//! (dotted keys into a scenario's TOML document), [`reproduce`] (all comparisons of
//! Sections 4 and 5 and their tables), [`output`] (an output folder that is never
//! half-written), [`provenance`] (where an output folder came from: `provenance.json` and
//! copies of the scenario files), [`text`] (one-line messages), [`sweep`] (Monte Carlo
//! field-of-view studies), [`assumptions`] (the study of the paper's unstated assumptions),
//! [`study`] (grids of values over any scenario key) and [`sweep_figures`] (the sweeps'
//! figures, with the same plotting code).

pub mod assumptions;
pub mod control;
pub mod figures;
pub mod keypath;
pub mod metrics;
pub mod model;
pub mod output;
pub mod plant;
pub mod provenance;
pub mod record;
pub mod reproduce;
pub mod scenario;
pub mod sensor;
pub mod simulator;
pub mod study;
pub mod sweep;
pub mod sweep_figures;
pub mod text;
pub mod validation;

pub use scenario::{LawKind, Overrides, Scenario, ScenarioError};
pub use simulator::{Recording, RunResult, SimError, Summary, run, run_recorded};
