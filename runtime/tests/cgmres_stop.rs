//! The caller's `stop` during the initial solve (`Cgmres::update_with_stop`,
//! `initialize_with_stop`): asked between the solve's iterations and inner products, it ends
//! the solve with `SolverError::Stopped` and leaves the solver as `reset` leaves it; a stop
//! that never says so changes nothing; continuation updates never ask it.

mod cgmres_common;

use std::cell::Cell;

use cgmres_common::{BOTH, P_SIM, sim_initial_state};
use pvfc::cgmres::{Cgmres, Settings, SolverError, StartMethod};
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;

/// A fixed horizon from the paper's initial state: a start of some iterations (the growing
/// horizon's start at `T = 0` would take a handful). The Newton start ends at a saddle
/// there, as `StartMethod::Newton` warns; it is accepted, since only the solve matters here.
fn settings(shooting: pvfc::cgmres::Shooting, start: StartMethod) -> Settings {
    let mut s = Settings::new(1.0, 0.002);
    s.n = 20;
    s.alpha = 0.0;
    s.shooting = shooting;
    s.start = start;
    s.accept_saddle = start == StartMethod::Newton;
    s
}

const STARTS: [StartMethod; 2] = [StartMethod::Minimize, StartMethod::Newton];

/// A stop that says so at its `after`-th question, counting them.
struct CountingStop {
    asked: Cell<usize>,
    after: usize,
}

impl CountingStop {
    fn after(after: usize) -> Self {
        Self {
            asked: Cell::new(0),
            after,
        }
    }

    fn ask(&self) -> bool {
        self.asked.set(self.asked.get() + 1);
        self.asked.get() >= self.after
    }
}

#[test]
fn a_stop_that_never_says_so_changes_nothing_and_is_asked_between_iterations() {
    let x = sim_initial_state();
    for shooting in BOTH {
        for start in STARTS {
            let s = settings(shooting, start);
            let mut plain = VsSolver::new(s, *P_SIM).unwrap();
            let mut asked = VsSolver::new(s, *P_SIM).unwrap();
            let never = CountingStop::after(usize::MAX);
            let a = plain.update(0.0, &x).unwrap();
            let b = asked.update_with_stop(0.0, &x, &|| never.ask()).unwrap();
            assert_eq!(a, b, "{shooting:?} {start:?}");
            assert_eq!(plain.solution(), asked.solution(), "{shooting:?} {start:?}");
            let report = asked.start_report().unwrap();
            assert!(report.iterations >= 5, "{report:?}");
            // Before every iteration, and once more before the curvature check.
            assert!(
                never.asked.get() > report.iterations,
                "{shooting:?} {start:?}: asked {} times over {} iterations",
                never.asked.get(),
                report.iterations
            );
            // A continuation update does a fixed amount of work and never asks.
            let before = never.asked.get();
            asked.update_with_stop(0.002, &x, &|| never.ask()).unwrap();
            assert_eq!(never.asked.get(), before, "{shooting:?} {start:?}");
        }
    }
}

#[test]
fn a_stop_ends_the_initial_solve_and_leaves_the_solver_as_a_reset_does() {
    let x = sim_initial_state();
    for shooting in BOTH {
        for start in STARTS {
            let s = settings(shooting, start);
            let mut fresh = VsSolver::new(s, *P_SIM).unwrap();
            let never = CountingStop::after(usize::MAX);
            let expected = fresh.update_with_stop(0.0, &x, &|| never.ask()).unwrap();
            // The first questions fall before iterations, restarts and conjugate-gradient
            // products; the last one a whole start asks is the curvature check's.
            let last = never.asked.get();
            for after in [1, 2, 3, 4, last] {
                let mut solver = VsSolver::new(s, *P_SIM).unwrap();
                let stop = CountingStop::after(after);
                let e = solver
                    .update_with_stop(0.0, &x, &|| stop.ask())
                    .unwrap_err();
                assert_eq!(e, SolverError::Stopped { t: 0.0 }, "{shooting:?} {start:?}");
                // It ended at the question that said so.
                assert_eq!(stop.asked.get(), after, "{shooting:?} {start:?}");
                assert!(e.to_string().contains("stopped by its caller"), "{e}");
                assert!(!solver.is_initialized());
                assert!(solver.start_report().is_none());
                assert_eq!(solver.u0(), &[0.0; NU]);
                assert!(solver.solution().iter().all(|u| *u == [0.0; NU]));
                // Not a failure: no reset is needed, and the next update is a fresh
                // solver's first, to the bit (nothing half-solved was kept).
                let status = solver.update(0.0, &x).unwrap();
                assert_eq!(status, expected, "{shooting:?} {start:?} after {after}");
                assert_eq!(solver.solution(), fresh.solution());
            }
        }
    }
}

#[test]
fn an_explicit_initialize_is_stopped_the_same_way() {
    let x = sim_initial_state();
    let s = settings(pvfc::cgmres::Shooting::Single, StartMethod::Minimize);
    let mut solver = VsSolver::new(s, *P_SIM).unwrap();
    let e = solver.initialize_with_stop(0.0, &x, &|| true).unwrap_err();
    assert_eq!(e, SolverError::Stopped { t: 0.0 });
    assert!(!solver.is_initialized());
    let report = solver.initialize(0.0, &x).unwrap();
    assert!(report.is_minimum);
}
