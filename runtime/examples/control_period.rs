//! Time of the whole control period of the library's loop, not only the solver: the
//! distribution of `VisualFeedbackLoop::step` (observer, planner advance, receding-horizon
//! law, observer propagation) over the paper's simulation (Section 4: 1.5 s, 2 ms period,
//! T = 0.04 s, N = 10, the planner with k_cd = 6e6), and the share of each part.
//!
//! cargo build --release -p pvfc --example control_period
//! target/release/examples/control_period [ROUNDS] [constant] [exact] [rtol=GMRES_RTOL]
//!
//! Each round runs the whole scenario twice from the start: once through
//! `VisualFeedbackLoop::step`, timing each call (the distribution: median, 99th
//! percentile, maximum, the first period), and once with the same calls made one by one
//! (`estimate_errors`, the law, `Reference::advance`, `camera_velocity`, `propagate`), timing
//! each part (the shares). Both runs compute the same periods to the bit. Over the rounds,
//! the statistic of each period index is its minimum (interference only adds time), so
//! the distribution is that of the least disturbed run of every period. `constant` holds
//! the final target instead of planning (ref. [13]'s scheme); `exact` selects exact
//! Jacobian products; `rtol=VALUE` sets `Settings::gmres_rtol` (default 0).

#[path = "../tests/paper/mod.rs"]
mod paper;

use std::time::Instant;

use pvfc::cgmres::{Products, Settings};
use pvfc::controller::{
    ControlLaw, RecedingHorizonController, Reference, VisualFeedbackLoop, camera_velocity,
    split_input,
};
use pvfc::observer::VisualMotionObserver;
use pvfc::se3;

const DT: f64 = 0.002;
const PERIODS: usize = 750;

/// The paper's C/GMRES settings with the chosen products and GMRES tolerance.
fn settings(exact: bool, gmres_rtol: f64) -> Settings {
    let mut s = Settings::new(0.04, DT);
    if exact {
        s.products = Products::Exact;
    }
    s.gmres_rtol = gmres_rtol;
    s
}

fn law(s: Settings) -> RecedingHorizonController {
    RecedingHorizonController::new(s, &pvfc_tests::paper_weights("paper-simulation")).unwrap()
}

/// Seconds of each `step` of one closed loop.
fn whole_periods(planned: bool, s: Settings) -> Vec<f64> {
    let camera = paper::camera();
    let mut lp = VisualFeedbackLoop::new(
        camera.clone(),
        VisualMotionObserver::new(paper::g_co0()),
        paper::reference(planned),
        law(s),
        DT,
    )
    .unwrap();
    let mut g_co = paper::g_co0();
    let mut times = Vec::with_capacity(PERIODS);
    for k in 0..PERIODS {
        let f = camera.project(&g_co);
        let start = Instant::now();
        let out = lp.step(k as f64 * DT, &f).unwrap();
        times.push(start.elapsed().as_secs_f64());
        g_co = se3::exp(&(-out.v_wc * DT)).compose(&g_co);
    }
    times
}

/// Seconds of each part of each period: observer estimate, law, reference advance,
/// camera velocity and observer propagation together; and the planner's integration steps
/// (accepted and rejected) of each period.
fn parts(planned: bool, s: Settings) -> (Vec<[f64; 4]>, Vec<usize>) {
    let camera = paper::camera();
    let mut observer = VisualMotionObserver::new(paper::g_co0());
    let mut reference = paper::reference(planned);
    let mut law = law(s);
    let mut g_co = paper::g_co0();
    let mut times = Vec::with_capacity(PERIODS);
    let mut steps = Vec::with_capacity(PERIODS);
    for k in 0..PERIODS {
        let f = camera.project(&g_co);
        let t0 = Instant::now();
        let g_cd = *reference.pose();
        let (estimate, _) = observer.estimate_errors(&camera, &f, &g_cd).unwrap();
        let t1 = Instant::now();
        let u = law.input(k as f64 * DT, &estimate).unwrap();
        let t2 = Instant::now();
        let (v_cd, report) = reference.advance(DT).unwrap();
        let t3 = Instant::now();
        let (u_c, u_e) = split_input(&u);
        let v_wc = camera_velocity(&g_cd, &u_c, &v_cd);
        observer
            .propagate(&v_wc, &u_e, DT)
            .expect("finite velocities");
        let t4 = Instant::now();
        let d = |a: Instant, b: Instant| (b - a).as_secs_f64();
        times.push([d(t0, t1), d(t1, t2), d(t2, t3), d(t3, t4)]);
        steps.push(report.map_or(0, |r| r.steps));
        g_co = se3::exp(&(-v_wc * DT)).compose(&g_co);
    }
    (times, steps)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut flag = |name: &str| {
        let found = args.iter().any(|a| a == name);
        args.retain(|a| a != name);
        found
    };
    let planned = !flag("constant");
    let exact = flag("exact");
    let gmres_rtol =
        pvfc_tests::take_number_arg(&mut args, "rtol", "control_period").unwrap_or(0.0);
    let s = settings(exact, gmres_rtol);
    let rounds: usize = args
        .first()
        .and_then(|a| a.parse().ok())
        .unwrap_or(20)
        .max(1);

    let mut whole = vec![f64::INFINITY; PERIODS];
    let mut part = vec![[f64::INFINITY; 4]; PERIODS];
    let mut steps = Vec::new();
    for _ in 0..rounds {
        for (m, t) in whole.iter_mut().zip(whole_periods(planned, s)) {
            *m = m.min(t);
        }
        let (times, s) = parts(planned, s);
        steps = s;
        for (m, t) in part.iter_mut().zip(times) {
            for (mk, tk) in m.iter_mut().zip(t) {
                *mk = mk.min(tk);
            }
        }
    }
    let us = 1e6;
    let mut sorted = whole.clone();
    sorted.sort_by(f64::total_cmp);
    let mean = whole.iter().sum::<f64>() / PERIODS as f64;
    println!(
        "{} target, {} products, gmres_rtol = {gmres_rtol:e}, {PERIODS} periods of 2 ms, minimum over {rounds} rounds per period",
        if planned { "planned" } else { "constant" },
        if exact { "exact" } else { "forward-difference" },
    );
    println!(
        "VisualFeedbackLoop::step: mean {:.2} us, median {:.2}, 99th percentile {:.2}, max {:.2} (period {}), first period {:.2}",
        mean * us,
        quantile(&sorted, 0.5) * us,
        quantile(&sorted, 0.99) * us,
        sorted[PERIODS - 1] * us,
        whole
            .iter()
            .position(|&t| t == sorted[PERIODS - 1])
            .unwrap_or(0),
        whole[0] * us,
    );
    let names = [
        "observer estimate",
        "receding-horizon law",
        "reference advance (planner)",
        "camera velocity + observer propagate",
    ];
    let total: f64 = part.iter().flatten().sum();
    for (k, name) in names.iter().enumerate() {
        let mut v: Vec<f64> = part.iter().map(|p| p[k]).collect();
        let sum: f64 = v.iter().sum();
        let first = v[0];
        let rest_mean = v[1..].iter().sum::<f64>() / (PERIODS - 1) as f64;
        v.sort_by(f64::total_cmp);
        println!(
            "  {name:<38} mean {:7.2} us ({:4.1} %), median {:6.2}, 99th {:7.2}, max {:8.2}, first {:8.2}, mean after the first {:6.2}",
            sum / PERIODS as f64 * us,
            100.0 * sum / total,
            quantile(&v, 0.5) * us,
            quantile(&v, 0.99) * us,
            v[PERIODS - 1] * us,
            first * us,
            rest_mean * us,
        );
    }
    if planned {
        // The same plan integrated by the planner alone, in periods and in one call: how
        // many steps its error control needs when no period end clips them.
        let plan = || match paper::reference(true) {
            Reference::Planned(p) => p,
            Reference::Constant(_) => unreachable!(),
        };
        let (mut periods_best, mut whole_best, mut whole_steps) = (f64::INFINITY, f64::INFINITY, 0);
        for _ in 0..rounds {
            let mut p = plan();
            let start = Instant::now();
            for _ in 0..PERIODS {
                p.advance(DT).unwrap();
            }
            periods_best = periods_best.min(start.elapsed().as_secs_f64());
            let mut p = plan();
            let start = Instant::now();
            whole_steps = p.advance(PERIODS as f64 * DT).unwrap().steps;
            whole_best = whole_best.min(start.elapsed().as_secs_f64());
        }
        println!(
            "  planner alone over the 1.5 s: {PERIODS} advances of 2 ms {:.2} ms; one advance of 1.5 s {:.3} ms in {whole_steps} steps",
            periods_best * 1e3,
            whole_best * 1e3,
        );
        let total: usize = steps.iter().sum();
        println!(
            "  planner steps per period (accepted and rejected): mean {:.2}, first period {}, max {}",
            total as f64 / PERIODS as f64,
            steps[0],
            steps.iter().max().unwrap_or(&0),
        );
    }
}
