//! The initial guess (`Cgmres::set_initial_guess`): the input sequence every initial solve
//! starts from in place of zero. A guess at the optimum is a start with nothing left to
//! solve; a guess near a minimum takes a start that from zero ends at a saddle to the
//! minimum; the guess is kept through resets and waits while the solver runs; a guess of
//! another length or with a non-finite value is refused and changes nothing.

mod cgmres_common;

use cgmres_common::{BOTH, LQ_P, P_SIM, lq_riccati, lq_settings, sim_initial_state};
use pvfc::cgmres::{Cgmres, Settings, SolverError, StartMethod};
use pvfc::kernels::lq::Lq;
use pvfc::kernels::visual_servo::{NP, NU, NX, VisualServo};
use pvfc::loop_model::{LoopModel, LoopSolver};

type VsSolver = Cgmres<VisualServo, NX, NU, NP>;
type LqSolver = Cgmres<Lq, 2, 1, 5>;

/// The paper's model on a fixed horizon from the paper's initial state, where the Newton
/// start from zero ends at a saddle (as `StartMethod::Newton` warns) and the minimising
/// start at a minimum.
fn vs_settings(shooting: pvfc::cgmres::Shooting, start: StartMethod) -> Settings {
    let mut s = Settings::new(1.0, 0.002);
    s.n = 20;
    s.alpha = 0.0;
    s.shooting = shooting;
    s.start = start;
    s.accept_saddle = true;
    s
}

#[test]
fn a_guess_at_the_exact_lq_optimum_leaves_the_start_nothing_to_solve() {
    let x0 = [1.0, -0.5];
    for shooting in BOTH {
        let s = lq_settings(shooting, 20, 1.0, 0.0, 0.01);
        let exact = lq_riccati(&LQ_P, &x0, s.tf / s.n as f64, s.n);
        let guess: Vec<[f64; 1]> = exact.iter().map(|&u| [u]).collect();

        let mut from_zero = LqSolver::new(s, LQ_P).unwrap();
        let zero_report = from_zero.initialize(0.0, &x0).unwrap();
        assert!(zero_report.iterations >= 1, "{shooting:?}: {zero_report:?}");

        let mut guessed = LqSolver::new(s, LQ_P).unwrap();
        guessed.set_initial_guess(&guess).unwrap();
        // Before the first solve the iterate is the guess.
        assert_eq!(guessed.solution(), &guess[..], "{shooting:?}");
        let report = guessed.initialize(0.0, &x0).unwrap();
        assert_eq!(report.iterations, 0, "{shooting:?}: {report:?}");
        assert!(report.is_minimum, "{shooting:?}: {report:?}");
        for (i, (u, e)) in guessed.solution().iter().zip(&exact).enumerate() {
            assert!(
                (u[0] - e).abs() < 1e-12,
                "{shooting:?} stage {i}: {} against {e}",
                u[0]
            );
        }
    }
}

#[test]
fn a_guess_near_a_minimum_takes_the_newton_start_there_instead_of_to_a_saddle() {
    let x = sim_initial_state();
    for shooting in BOTH {
        let mut from_zero =
            VsSolver::new(vs_settings(shooting, StartMethod::Newton), *P_SIM).unwrap();
        let saddle = from_zero.initialize(0.0, &x).unwrap();
        assert!(!saddle.is_minimum, "{shooting:?}: {saddle:?}");

        let mut minimising =
            VsSolver::new(vs_settings(shooting, StartMethod::Minimize), *P_SIM).unwrap();
        let minimum = minimising.initialize(0.0, &x).unwrap();
        assert!(minimum.is_minimum, "{shooting:?}: {minimum:?}");
        // Near the minimum, not at it: every input moved by 1 %.
        let near: Vec<[f64; NU]> = minimising
            .solution()
            .iter()
            .map(|u| u.map(|v| 1.01 * v))
            .collect();

        let mut guessed =
            VsSolver::new(vs_settings(shooting, StartMethod::Newton), *P_SIM).unwrap();
        guessed.set_initial_guess(&near).unwrap();
        let report = guessed.initialize(0.0, &x).unwrap();
        assert!(report.is_minimum, "{shooting:?}: {report:?}");
        assert!(report.iterations >= 1, "{shooting:?}: {report:?}");
        assert!(
            (report.cost - minimum.cost).abs() <= 1e-9 * minimum.cost,
            "{shooting:?}: cost {} against the minimum's {}",
            report.cost,
            minimum.cost
        );
    }
}

#[test]
fn a_constant_guess_fills_every_stage_and_is_kept_through_resets_and_stopped_starts() {
    let x = sim_initial_state();
    let one: [f64; NU] = core::array::from_fn(|j| 0.01 * (j as f64 + 1.0));
    for shooting in BOTH {
        let s = vs_settings(shooting, StartMethod::Minimize);
        let mut solver = VsSolver::new(s, *P_SIM).unwrap();
        assert!(solver.initial_guess().iter().all(|u| *u == [0.0; NU]));
        solver.set_initial_guess(&[one]).unwrap();
        assert_eq!(solver.initial_guess().len(), s.n);
        assert!(
            solver.initial_guess().iter().all(|u| *u == one),
            "{shooting:?}"
        );
        assert!(solver.solution().iter().all(|u| *u == one), "{shooting:?}");

        // A start stopped at its first question leaves the solver as a reset does: at the
        // guess.
        let stopped = solver.initialize_with_stop(0.0, &x, &|| true);
        assert!(
            matches!(stopped, Err(SolverError::Stopped { .. })),
            "{stopped:?}"
        );
        assert!(solver.solution().iter().all(|u| *u == one), "{shooting:?}");

        // While running, a new guess waits for the next start.
        solver.update(0.0, &x).unwrap();
        let running: Vec<[f64; NU]> = solver.solution().to_vec();
        assert!(running.iter().all(|u| *u != one), "{shooting:?}");
        let two = one.map(|v| 2.0 * v);
        solver.set_initial_guess(&[two]).unwrap();
        assert_eq!(solver.solution(), &running[..], "{shooting:?}");
        solver.update(0.002, &x).unwrap();

        solver.reset();
        assert!(solver.solution().iter().all(|u| *u == two), "{shooting:?}");
        // Zero restores the default start.
        solver.set_initial_guess(&[[0.0; NU]]).unwrap();
        assert!(
            solver.solution().iter().all(|u| *u == [0.0; NU]),
            "{shooting:?}"
        );
    }
}

#[test]
fn a_guess_of_another_length_or_not_finite_is_refused_and_changes_nothing() {
    let s = vs_settings(pvfc::cgmres::Shooting::Single, StartMethod::Minimize);
    let mut solver = VsSolver::new(s, *P_SIM).unwrap();
    let kept = [[0.5; NU]];
    solver.set_initial_guess(&kept).unwrap();
    for stages in [0, 2, s.n - 1, s.n + 1] {
        let e = solver
            .set_initial_guess(&vec![[1.0; NU]; stages])
            .unwrap_err();
        assert!(
            matches!(e, SolverError::InvalidArgument { value, .. } if value == stages as f64),
            "{stages}: {e:?}"
        );
        assert_eq!(
            e.to_string(),
            format!(
                "C/GMRES argument `initial_guess (its stages)` = {stages}: must hold one input \
                 for every stage or one per stage (Settings::n)"
            )
        );
    }
    let mut bad = vec![[1.0; NU]; s.n];
    bad[3][1] = f64::NAN;
    let e = solver.set_initial_guess(&bad).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "C/GMRES input `initial_guess[{}]` = NaN is not finite",
            3 * NU + 1
        )
    );
    bad[3][1] = 1.0;
    bad[s.n - 1][NU - 1] = f64::NEG_INFINITY;
    assert!(solver.set_initial_guess(&bad).is_err());
    assert!(solver.initial_guess().iter().all(|u| *u == kept[0]));
    assert!(solver.solution().iter().all(|u| *u == kept[0]));
}

#[test]
fn a_guess_given_through_the_loop_interface_reaches_every_listed_models_solver() {
    for model in LoopModel::all() {
        let mut s = Settings::new(1.0, 0.002);
        s.n = 10;
        let p: Vec<f64> = model
            .parameter_names
            .iter()
            .enumerate()
            .map(|(i, _)| P_SIM.get(i).copied().unwrap_or(1.0))
            .collect();
        let mut solver: Box<dyn LoopSolver> = model.solver(s, &p).unwrap();
        let one = [0.25; 12];
        solver.set_initial_guess(&[one]).unwrap();
        assert!(
            solver.initial_guess().iter().all(|u| *u == one),
            "{}",
            model.name
        );
        assert!(
            solver.solution().iter().all(|u| *u == one),
            "{}",
            model.name
        );
        solver.reset();
        assert!(
            solver.solution().iter().all(|u| *u == one),
            "{}",
            model.name
        );
    }
}
