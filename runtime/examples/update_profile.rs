//! Work of one C/GMRES update, for BENCHMARKS.md: kernel calls per update, floating-point
//! operations per update (kernel calls times the flop counts that the generator read off
//! the tapes), and, under callgrind, instructions per update. The paper's setting
//! (T = 0.04 s, N = 10) and single shooting by default; the flags `long` (T = 10 s,
//! N = 200), `multiple` (multiple shooting, for `run` and `time`), `shifted` (single
//! shooting's Jacobian products at the shifted point, Ohtsuka's original form) and `exact`
//! (exact Jacobian products by tangent sweeps, `Products::Exact`) select the other cases;
//! `rtol=VALUE` sets `Settings::gmres_rtol` (default 0, every one of the `kmax` directions).
//!
//! cargo build --release -p pvfc --example update_profile
//! target/release/examples/update_profile count [long]   # kernel calls and flops per update
//! target/release/examples/update_profile time 20 [long] [multiple] [exact]   # wall time per update (three statistics)
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/update_profile run 200 [long] [multiple]
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/update_profile run 1200 [long] [multiple]
//!
//! Instructions per update are the difference of the two callgrind totals over 1000: setup
//! and warm-up cancel. Callgrind counts instructions, not time, so it is stable on a shared
//! machine. (Valgrind 3.19 cannot run AVX-512 code: count a generic or x86-64-v3 build.)

use std::cell::Cell;
use std::sync::LazyLock;

use pvfc::cgmres::{Cgmres, JacobianPoint, Products, Settings, Shooting};
use pvfc::kernels::visual_servo::{KERNELS, NP, NU, NX, VisualServo};
use pvfc::kernels::{OcpModel, Parameters};

const DT: f64 = 0.002;
/// The paper's Section 4 weights, from its scenario file.
static P_SIM: LazyLock<[f64; NP]> =
    LazyLock::new(|| pvfc_tests::paper_weights("paper-simulation").to_array());

thread_local! {
    /// Calls of each kernel, by its position in the model's kernel table.
    static CALLS: [Cell<u64>; KERNELS.len()] = Default::default();
}

/// The position of kernel `name` in the model's kernel table.
fn kernel_index(name: &str) -> usize {
    KERNELS
        .iter()
        .position(|k| k.name == name)
        .unwrap_or_else(|| panic!("no kernel `{name}` in the table"))
}

fn count(name: &str) {
    let kernel = kernel_index(name);
    CALLS.with(|c| c[kernel].set(c[kernel].get() + 1));
}

/// The visual-servo model with every kernel call counted: each method, named as its kernel,
/// counts a call and forwards to `VisualServo`. `COUNTED` lists the methods in the order of
/// the impl, the order of the report.
macro_rules! counting_model {
    ($(
        $(#[$attr:meta])*
        fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?;
    )*) => {
        const COUNTED: &[&str] = &[$(stringify!($name)),*];

        impl OcpModel<NX, NU, NP> for Counting {
            const NAME: &'static str = "counting visual_servo";
            const STATE_NAMES: [&'static str; NX] = VisualServo::STATE_NAMES;
            const INPUT_NAMES: [&'static str; NU] = VisualServo::INPUT_NAMES;
            const PARAMETER_NAMES: [&'static str; NP] = VisualServo::PARAMETER_NAMES;
            type Params = <VisualServo as OcpModel<NX, NU, NP>>::Params;
            const NH: usize = <VisualServo as OcpModel<NX, NU, NP>>::NH;
            $(
                $(#[$attr])*
                fn $name($($arg: $ty),*) $(-> $ret)? {
                    count(stringify!($name));
                    VisualServo::$name($($arg),*)
                }
            )*
        }
    };
}

/// The visual-servo model with every kernel call counted.
struct Counting;

counting_model! {
    fn f(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP], dx: &mut [f64; NX]);
    fn l(x: &[f64; NX], u: &[f64; NU], p: &[f64; NP]) -> f64;
    fn terminal(x: &[f64; NX], p: &[f64; NP]) -> f64;
    fn phix(x: &[f64; NX], p: &[f64; NP], phix: &mut [f64; NX]);
    fn hamiltonian(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP]) -> f64;
    fn hx(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hx: &mut [f64; NX]);
    fn hu(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hu: &mut [f64; NU]);
    #[allow(clippy::too_many_arguments)]
    fn stage(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        dx: &mut [f64; NX],
        hx: &mut [f64; NX],
        hu: &mut [f64; NU],
    );
    fn costate(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        hx: &mut [f64; NX],
        hu: &mut [f64; NU],
    );
    fn f_jvp(
        x: &[f64; NX],
        u: &[f64; NU],
        p: &[f64; NP],
        dx: &[f64; NX],
        du: &[f64; NU],
        df: &mut [f64; NX],
    );
    #[allow(clippy::too_many_arguments)]
    fn costate_jvp(
        x: &[f64; NX],
        u: &[f64; NU],
        lmd: &[f64; NX],
        p: &[f64; NP],
        dx: &[f64; NX],
        du: &[f64; NU],
        dlmd: &[f64; NX],
        dhx: &mut [f64; NX],
        dhu: &mut [f64; NU],
    );
    fn phix_jvp(x: &[f64; NX], p: &[f64; NP], dx: &[f64; NX], dphix: &mut [f64; NX]);
    fn hessian(x: &[f64; NX], u: &[f64; NU], lmd: &[f64; NX], p: &[f64; NP], hzz: &mut [f64]);
    #[allow(clippy::too_many_arguments)]
    fn costate_tangent(
        x: &[f64; NX],
        u: &[f64; NU],
        p: &[f64; NP],
        hzz: &[f64],
        dx: &[f64; NX],
        du: &[f64; NU],
        dlmd: &[f64; NX],
        dhx: &mut [f64; NX],
        dhu: &mut [f64; NU],
    );
}

fn initial_state() -> [f64; NX] {
    // g_ec(0) = g_cd_f^-1 g_co(0) of the paper's simulation; g_ee(0) = I.
    let c = std::f64::consts::FRAC_1_SQRT_2;
    [
        0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]
}

fn settings(
    shooting: Shooting,
    long: bool,
    jacobian_at: JacobianPoint,
    products: Products,
    gmres_rtol: f64,
) -> Settings {
    let (tf, n) = if long { (10.0, 200) } else { (0.04, 10) };
    let mut s = Settings::new(tf, DT);
    s.n = n;
    s.kmax = 10;
    s.gmres_rtol = gmres_rtol;
    s.shooting = shooting;
    s.jacobian_at = jacobian_at;
    s.products = products;
    s
}

/// The plant: one Euler step of the model's own `f` over a period.
fn plant_step(x: &mut [f64; NX], u: &[f64; NU]) {
    let mut dx = [0.0; NX];
    VisualServo::f(x, u, &P_SIM, &mut dx);
    x.iter_mut().zip(&dx).for_each(|(a, d)| *a += DT * d);
}

/// A closed loop (Euler plant on the model's own f) from the paper's initial state.
struct Loop {
    x: [f64; NX],
    t: f64,
}

impl Loop {
    fn new() -> Self {
        Self {
            x: initial_state(),
            t: 0.0,
        }
    }

    /// `updates` more periods; the largest `|F|` among them.
    fn run<M: OcpModel<NX, NU, NP>>(
        &mut self,
        solver: &mut Cgmres<M, NX, NU, NP>,
        updates: usize,
    ) -> f64 {
        let mut worst: f64 = 0.0;
        for _ in 0..updates {
            let status = solver.update(self.t, &self.x).expect("update");
            worst = worst.max(status.optimality);
            plant_step(&mut self.x, solver.u0());
            self.t += DT;
        }
        worst
    }
}

/// Wall time of each update between 0.5 s and 1.5 s of one closed loop from the start
/// (the window the criterion benchmark samples), and the GMRES directions each used.
fn timed_run(solver: &mut Cgmres<VisualServo, NX, NU, NP>) -> (Vec<f64>, Vec<usize>) {
    let mut x = initial_state();
    let (from, to) = ((0.5 / DT) as usize, (1.5 / DT) as usize);
    let mut times = Vec::with_capacity(to - from);
    let mut directions = Vec::with_capacity(to - from);
    for k in 0..to {
        let t = k as f64 * DT;
        let start = std::time::Instant::now();
        let status = solver.update(t, &x).expect("update");
        if k >= from {
            times.push(start.elapsed().as_secs_f64());
            directions.push(status.gmres_iterations);
        }
        plant_step(&mut x, solver.u0());
    }
    (times, directions)
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut flag = |name: &str| {
        let found = args.iter().any(|a| a == name);
        args.retain(|a| a != name);
        found
    };
    let long = flag("long");
    let jacobian_at = if flag("shifted") {
        JacobianPoint::Shifted
    } else {
        JacobianPoint::Current
    };
    let shooting = if flag("multiple") {
        Shooting::Multiple
    } else {
        Shooting::Single
    };
    let products = if flag("exact") {
        Products::Exact
    } else {
        Products::ForwardDifference
    };
    let gmres_rtol =
        pvfc_tests::take_number_arg(&mut args, "rtol", "update_profile").unwrap_or(0.0);
    let settings_for = |shooting| settings(shooting, long, jacobian_at, products, gmres_rtol);
    let case = if long {
        "T = 10 s, N = 200"
    } else {
        "T = 0.04 s, N = 10"
    };
    match args.first().map(String::as_str) {
        Some("run") => {
            let updates: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1000);
            let mut solver =
                Cgmres::<VisualServo, NX, NU, NP>::new(settings_for(shooting), *P_SIM).unwrap();
            let worst = Loop::new().run(&mut solver, updates);
            println!(
                "{shooting:?} shooting, {products:?} products, {case}: {updates} updates, max |F| = {worst:e}"
            );
        }
        Some("count") | None => {
            for shooting in [Shooting::Single, Shooting::Multiple] {
                let mut solver =
                    Cgmres::<Counting, NX, NU, NP>::new(settings_for(shooting), *P_SIM).unwrap();
                // Counted over 1000 updates after 200 of warm-up (the initial solve and the
                // horizon's growth), continuing the same loop.
                let mut closed_loop = Loop::new();
                closed_loop.run(&mut solver, 200);
                CALLS.with(|c| c.iter().for_each(|k| k.set(0)));
                let updates = 1000;
                closed_loop.run(&mut solver, updates);
                let flops_of = |name: &str| KERNELS[kernel_index(name)].flops as f64;
                let mut total = 0.0;
                println!(
                    "{shooting:?} shooting, {products:?} products, {case}, kmax = 10: kernel calls per update"
                );
                CALLS.with(|c| {
                    for name in COUNTED {
                        let per = c[kernel_index(name)].get() as f64 / updates as f64;
                        if per > 0.0 {
                            println!("  {name:<12} {per:8.2} calls x {:5} flops", flops_of(name));
                        }
                        total += per * flops_of(name);
                    }
                });
                println!("  kernel flops per update: {total:.0}");
            }
        }
        Some("time") => {
            let batches: usize = args
                .get(1)
                .and_then(|a| a.parse().ok())
                .unwrap_or(20)
                .max(1);
            // Two statistics that interference can only make larger: the smallest of the
            // loops' mean times per update, and the mean over the window of each update's
            // smallest time over the loops (every loop computes the same updates, so the
            // latter needs only that each update ran undisturbed once, which a loaded
            // machine still grants where it spoils every whole loop of N = 200).
            let mut means = Vec::with_capacity(batches);
            let mut each: Vec<f64> = Vec::new();
            let mut directions = Vec::new();
            for _ in 0..batches {
                let mut solver =
                    Cgmres::<VisualServo, NX, NU, NP>::new(settings_for(shooting), *P_SIM).unwrap();
                let (times, used) = timed_run(&mut solver);
                directions = used;
                means.push(times.iter().sum::<f64>() / times.len() as f64);
                if each.is_empty() {
                    each = times;
                } else {
                    each.iter_mut()
                        .zip(&times)
                        .for_each(|(m, t)| *m = m.min(*t));
                }
            }
            means.sort_by(f64::total_cmp);
            let slowest = each.iter().copied().fold(0.0, f64::max);
            let mean_directions =
                directions.iter().sum::<usize>() as f64 / directions.len().max(1) as f64;
            println!(
                "{shooting:?} shooting, {products:?} products, {case}, gmres_rtol = {gmres_rtol:e}: us per update over t in [0.5, 1.5) s, {batches} closed loops: min {:.3}, median {:.3}, per-update min {:.3} (slowest update {:.3}); GMRES directions per update {mean_directions:.2} (most {})",
                means[0] * 1e6,
                means[batches / 2] * 1e6,
                each.iter().sum::<f64>() / each.len() as f64 * 1e6,
                slowest * 1e6,
                directions.iter().max().unwrap_or(&0),
            );
        }
        Some(other) => {
            eprintln!(
                "usage: update_profile [count | run UPDATES | time BATCHES] [long] [multiple] [shifted] [exact] [rtol=GMRES_RTOL], got `{other}`"
            );
            std::process::exit(2);
        }
    }
}
