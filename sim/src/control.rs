//! The controller a scenario describes: the library's [`VisualFeedbackLoop`] built from
//! the file's camera, initial estimate, reference, law and period, without the plant, the
//! sensor or the true pose.
//!
//! One builder for every caller: the simulator closes this loop around its sensor and
//! plant ([`crate::simulator`]), and the Python package hands it to a user who closes it
//! around a camera of their own (`pvfc.VisualFeedbackLoop.from_scenario`). A loop built
//! twice would be a loop that can drift from the one whose tables the paper's reproduction
//! checks.

use pvfc::DynRecedingHorizonController;
use pvfc::cgmres::{StartReport, Status};
use pvfc::controller::{
    ControlLaw, ControllerError, PassivityController, Reference, VisualFeedbackLoop,
};
use pvfc::observer::{Estimate, VisualMotionObserver};
use pvfc::planner::Planner;
use pvfc::se3::ErrorState;

use crate::scenario::{LawKind, Scenario};
use crate::simulator::SimError;

/// The law of a scenario (`controller.law`): one type for the loop whichever the file
/// chose.
#[derive(Clone, Debug)]
pub enum Law {
    /// `u = K x`, with the file's `passivity_gain` or `K = (rho/2) diag(r)^-1`.
    Passivity(PassivityController),
    /// C/GMRES on the file's model (`controller.model`) with its `[rhc]` settings.
    Rhc(DynRecedingHorizonController),
}

impl Law {
    /// What the receding-horizon law's initial solve found (`None` for passivity, and
    /// before the first period).
    pub fn start_report(&self) -> Option<&StartReport> {
        match self {
            Law::Passivity(_) => None,
            Law::Rhc(c) => c.start_report(),
        }
    }
}

impl ControlLaw for Law {
    fn input_with_stop(
        &mut self,
        t: f64,
        estimate: &Estimate,
        stop: &dyn Fn() -> bool,
    ) -> Result<ErrorState, ControllerError> {
        match self {
            Law::Passivity(c) => c.input_with_stop(t, estimate, stop),
            Law::Rhc(c) => c.input_with_stop(t, estimate, stop),
        }
    }

    fn solver_status(&self) -> Option<&Status> {
        match self {
            Law::Passivity(c) => c.solver_status(),
            Law::Rhc(c) => c.solver_status(),
        }
    }

    fn period(&self) -> Option<f64> {
        match self {
            Law::Passivity(c) => c.period(),
            Law::Rhc(c) => c.period(),
        }
    }

    fn reset(&mut self) {
        match self {
            Law::Passivity(c) => c.reset(),
            Law::Rhc(c) => c.reset(),
        }
    }
}

/// A scenario's control loop: its camera model (points, intrinsics, FOV), the observer
/// started at `initial.g_bar`, the reference (the planner with `[planner]` from `g_bar(0)`
/// to `target.g_cd`, or that target held constant), the law and `time.dt`.
///
/// Errors as the simulator reports them before its first period: a law or loop refused
/// as a [`SimError::Controller`] at time 0, a planner as a [`SimError::Planner`].
pub fn visual_loop(sc: &Scenario) -> Result<VisualFeedbackLoop<Law>, SimError> {
    let at_start = |source| SimError::Controller { time: 0.0, source };
    let law = match sc.law {
        LawKind::Passivity => Law::Passivity(
            match sc.passivity_gain {
                Some(k) => PassivityController::with_gain(k),
                None => PassivityController::from_weights(&sc.weights()),
            }
            .map_err(at_start)?,
        ),
        LawKind::Rhc => Law::Rhc(sc.parameters.law(sc.rhc).map_err(at_start)?),
    };
    let reference = match &sc.planner {
        Some(cfg) => Reference::Planned(Box::new(
            Planner::new(sc.camera.clone(), sc.g_bar0, sc.g_cd_f, *cfg)
                .map_err(SimError::Planner)?,
        )),
        None => Reference::Constant(sc.g_cd_f),
    };
    VisualFeedbackLoop::new(
        sc.camera.clone(),
        VisualMotionObserver::new(sc.g_bar0),
        reference,
        law,
        sc.dt,
    )
    .map_err(at_start)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Overrides;
    use pvfc::nalgebra::Vector3;
    use pvfc::se3::Pose;

    const PAPER: &str = include_str!("../../scenarios/paper-simulation.toml");

    /// Each piece of the loop is the file's: the simulator and the Python package agree
    /// with each other through this one builder, so only a test of its own sees a piece
    /// taken from the wrong key.
    #[test]
    fn the_loop_is_the_scenarios_controller() {
        let mut sc = Scenario::from_toml(PAPER, "paper-simulation.toml", &Overrides::default())
            .expect("the paper's scenario");
        // An estimate away from the true start (the file's are equal), so that taking one
        // for the other shows.
        sc.g_bar0 = Pose::from_rotation_vector(Vector3::new(0.1, 0.2, -1.3), Vector3::zeros());
        let lp = visual_loop(&sc).expect("the loop");
        assert_eq!(lp.observer().estimate(), &sc.g_bar0);
        assert_eq!(lp.camera(), &sc.camera);
        assert_eq!(lp.period(), sc.dt);
        let Law::Rhc(rhc) = lp.law() else {
            panic!("controller.law = \"rhc\" built {:?}", lp.law())
        };
        assert_eq!(*rhc.solver().settings(), sc.rhc);
        let planner = lp.reference().planner().expect("controller.planner = true");
        // The plan starts at the estimate, g_cd(0) = gbar(0), and ends at the target.
        assert_eq!(planner.pose(), &sc.g_bar0);
        assert_eq!(planner.final_pose(), &sc.g_cd_f);
        assert_eq!(Some(*planner.config()), sc.planner);

        sc.law = LawKind::Passivity;
        sc.passivity_gain = Some([2.0; 12]);
        sc.planner = None;
        let lp = visual_loop(&sc).expect("the loop");
        let Law::Passivity(k) = lp.law() else {
            panic!("controller.law = \"passivity\" built {:?}", lp.law())
        };
        assert_eq!(k.gain().as_slice(), &[2.0; 12]);
        assert!(matches!(lp.reference(), Reference::Constant(g) if *g == sc.g_cd_f));
    }
}
