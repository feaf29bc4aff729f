//! The C interface's contract, called from Rust exactly as C calls it (raw pointers through
//! the `extern "C"` functions): NULL pointers, bad settings and bad weights give their status
//! and a message naming the function, the argument and the value; refused inputs leave the
//! controller as it was; a solver failure needs a reset and the reset recovers; the start
//! report, the settings' defaults and the model's `f` mirror the Rust library.
#![allow(unsafe_code)]

use std::mem::MaybeUninit;
use std::ptr;

use pvfc::cgmres::{Cgmres, Products, Settings};
use pvfc::kernels::visual_servo::{NP, NU, NX, Params, VisualServo};
use pvfc::kernels::{OcpModel, Parameters};
use pvfc_capi::*;

mod common;
use common::{default_settings, message};

fn weights() -> Params {
    pvfc_tests::paper_weights("paper-simulation")
}

fn x0() -> [f64; NX] {
    let c = std::f64::consts::FRAC_1_SQRT_2;
    [
        0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]
}

/// A controller freed at the end of the test.
struct Controller(*mut PvfcController);

impl Controller {
    fn new(settings: &PvfcSettings, weights: &Params) -> Result<Self, (PvfcStatus, String)> {
        let mut ctrl = ptr::null_mut();
        // SAFETY: valid pointers to live values.
        match unsafe { pvfc_controller_new(settings, weights, &mut ctrl) } {
            PvfcStatus::Ok => Ok(Self(ctrl)),
            status => {
                assert!(ctrl.is_null());
                Err((status, message()))
            }
        }
    }

    fn paper() -> Self {
        Self::new(&default_settings(0.04, 0.002), &weights()).unwrap()
    }

    fn update(&self, t: f64, x: &[f64; NX]) -> (PvfcStatus, [f64; NU]) {
        let mut u = [f64::NAN; NU];
        let mut status = PvfcSolverStatus::default();
        // SAFETY: a live controller and arrays of the documented lengths.
        let code =
            unsafe { pvfc_controller_update(self.0, t, x.as_ptr(), u.as_mut_ptr(), &mut status) };
        (code, u)
    }

    fn input(&self) -> [f64; NU] {
        let mut u = [f64::NAN; NU];
        // SAFETY: as above.
        assert_eq!(
            unsafe { pvfc_controller_input(self.0, u.as_mut_ptr()) },
            PvfcStatus::Ok
        );
        u
    }

    fn start_report(&self) -> Result<PvfcStartReport, PvfcStatus> {
        let mut report = MaybeUninit::uninit();
        // SAFETY: as above.
        match unsafe { pvfc_controller_start_report(self.0, report.as_mut_ptr()) } {
            // SAFETY: written on success.
            PvfcStatus::Ok => Ok(unsafe { report.assume_init() }),
            status => Err(status),
        }
    }

    fn reset(&self) {
        // SAFETY: a live controller.
        assert_eq!(unsafe { pvfc_controller_reset(self.0) }, PvfcStatus::Ok);
    }
}

impl Drop for Controller {
    fn drop(&mut self) {
        // SAFETY: created by pvfc_controller_new, freed once.
        unsafe { pvfc_controller_free(self.0) };
    }
}

/// The model's own Euler step, as the C example's plant.
fn plant(x: &[f64; NX], u: &[f64; NU]) -> [f64; NX] {
    let mut dx = [0.0; NX];
    VisualServo::f(x, u, &[0.0; NP], &mut dx);
    std::array::from_fn(|i| x[i] + 0.002 * dx[i])
}

fn bits(a: &[f64]) -> Vec<u64> {
    a.iter().map(|v| v.to_bits()).collect()
}

#[test]
fn default_settings_are_the_rust_defaults() {
    let s = default_settings(0.04, 0.002);
    assert_eq!(s, PvfcSettings::from(Settings::new(0.04, 0.002)));
    assert_eq!(
        (s.n, s.kmax, s.shooting, s.start),
        (10, 10, PvfcShooting::Single, PvfcStartMethod::Minimize)
    );

    let mut out = MaybeUninit::uninit();
    // SAFETY: valid for writes.
    let code = unsafe { pvfc_settings_default(-1.0, 0.002, out.as_mut_ptr()) };
    assert_eq!(code, PvfcStatus::InvalidSettings);
    assert_eq!(
        message(),
        "pvfc_settings_default: invalid C/GMRES setting `tf` = -1: must be finite and > 0"
    );
    // SAFETY: filled even so, as documented.
    assert_eq!(unsafe { out.assume_init() }.tf, -1.0);

    // A finite positive `dt` whose default `zeta = 1/dt` is infinite: named as the argument
    // given, not as a field the caller never set; a controller takes it with `zeta` set.
    // SAFETY: valid for writes.
    let code = unsafe { pvfc_settings_default(0.04, 5e-324, out.as_mut_ptr()) };
    assert_eq!(code, PvfcStatus::InvalidSettings);
    assert_eq!(
        message(),
        "pvfc_settings_default: argument `dt` = 5e-324: its default setting `zeta` = 1/dt = \
         inf: must be finite and > 0 (set zeta)"
    );
    // SAFETY: filled even so, as documented.
    let mut s = unsafe { out.assume_init() };
    assert_eq!((s.dt, s.zeta), (5e-324, f64::INFINITY));
    s.zeta = 500.0;
    drop(Controller::new(&s, &weights()).expect("zeta set"));
}

/// Calls `$call` (unsafe) and checks its status and the message it left.
macro_rules! fails {
    ($call:expr, $status:expr, $message:expr) => {{
        // SAFETY: every pointer is NULL or valid, as the functions require.
        let code = unsafe { $call };
        assert_eq!(code, $status, "{}", stringify!($call));
        assert_eq!(message(), $message);
    }};
}

#[test]
fn null_pointers_are_named() {
    let s = default_settings(0.04, 0.002);
    let w = weights();
    let x = x0();
    let ctrl = Controller::paper();
    let mut u = [0.0; NU];
    let mut dx = [0.0; NX];
    let mut status = PvfcSolverStatus::default();
    let mut report = MaybeUninit::<PvfcStartReport>::uninit();
    let mut out: *mut PvfcController = ptr::dangling_mut();
    let null = PvfcStatus::NullPointer;
    let (c, xp, up) = (ctrl.0, x.as_ptr(), u.as_mut_ptr());

    fails!(
        pvfc_settings_default(0.04, 0.002, ptr::null_mut()),
        null,
        "pvfc_settings_default: argument `out` is NULL"
    );
    fails!(
        pvfc_controller_new(&s, &w, ptr::null_mut()),
        null,
        "pvfc_controller_new: argument `out` is NULL"
    );
    fails!(
        pvfc_controller_new(ptr::null(), &w, &mut out),
        null,
        "pvfc_controller_new: argument `settings` is NULL"
    );
    assert!(out.is_null(), "a failed creation leaves NULL in `out`");
    out = ptr::dangling_mut();
    fails!(
        pvfc_controller_new(&s, ptr::null(), &mut out),
        null,
        "pvfc_controller_new: argument `weights` is NULL"
    );
    assert!(out.is_null());
    fails!(
        pvfc_controller_update(ptr::null_mut(), 0.0, xp, up, &mut status),
        null,
        "pvfc_controller_update: argument `ctrl` is NULL"
    );
    fails!(
        pvfc_controller_update(c, 0.0, ptr::null(), up, &mut status),
        null,
        "pvfc_controller_update: argument `x` is NULL"
    );
    fails!(
        pvfc_controller_update(c, 0.0, xp, ptr::null_mut(), &mut status),
        null,
        "pvfc_controller_update: argument `u` is NULL"
    );
    fails!(
        pvfc_controller_input(ptr::null(), up),
        null,
        "pvfc_controller_input: argument `ctrl` is NULL"
    );
    fails!(
        pvfc_controller_input(c, ptr::null_mut()),
        null,
        "pvfc_controller_input: argument `u` is NULL"
    );
    fails!(
        pvfc_controller_status(ptr::null(), &mut status),
        null,
        "pvfc_controller_status: argument `ctrl` is NULL"
    );
    fails!(
        pvfc_controller_status(c, ptr::null_mut()),
        null,
        "pvfc_controller_status: argument `out` is NULL"
    );
    fails!(
        pvfc_controller_start_report(ptr::null(), report.as_mut_ptr()),
        null,
        "pvfc_controller_start_report: argument `ctrl` is NULL"
    );
    fails!(
        pvfc_controller_start_report(c, ptr::null_mut()),
        null,
        "pvfc_controller_start_report: argument `out` is NULL"
    );
    fails!(
        pvfc_controller_reset(ptr::null_mut()),
        null,
        "pvfc_controller_reset: argument `ctrl` is NULL"
    );
    fails!(
        pvfc_controller_set_weights(ptr::null_mut(), &w),
        null,
        "pvfc_controller_set_weights: argument `ctrl` is NULL"
    );
    fails!(
        pvfc_controller_set_weights(c, ptr::null()),
        null,
        "pvfc_controller_set_weights: argument `weights` is NULL"
    );
    fails!(
        pvfc_model_f(ptr::null(), xp, up, dx.as_mut_ptr()),
        null,
        "pvfc_model_f: argument `weights` is NULL"
    );
    fails!(
        pvfc_model_f(&w, ptr::null(), up, dx.as_mut_ptr()),
        null,
        "pvfc_model_f: argument `x` is NULL"
    );
    fails!(
        pvfc_model_f(&w, xp, ptr::null(), dx.as_mut_ptr()),
        null,
        "pvfc_model_f: argument `u` is NULL"
    );
    fails!(
        pvfc_model_f(&w, xp, up, ptr::null_mut()),
        null,
        "pvfc_model_f: argument `dx` is NULL"
    );
    // Freeing NULL does nothing.
    // SAFETY: NULL is allowed.
    unsafe { pvfc_controller_free(ptr::null_mut()) };
    // None of it touched the controller: its first update is still the initial solve.
    assert!(ctrl.start_report().is_err());
    assert_eq!(ctrl.update(0.0, &x).0, PvfcStatus::Ok);
}

#[test]
fn bad_settings_are_named() {
    let w = weights();
    let with = |edit: fn(&mut PvfcSettings)| {
        let mut s = default_settings(0.04, 0.002);
        edit(&mut s);
        Controller::new(&s, &w).err().expect("refused")
    };
    let invalid = PvfcStatus::InvalidSettings;
    assert_eq!(
        with(|s| s.n = 0),
        (
            invalid,
            "pvfc_controller_new: invalid C/GMRES setting `n` = 0: must be at least 1".into()
        )
    );
    assert_eq!(
        with(|s| s.dt = f64::NAN),
        (
            invalid,
            "pvfc_controller_new: invalid C/GMRES setting `dt` = NaN: must be finite and > 0"
                .into()
        )
    );
    assert_eq!(with(|s| s.divergence_bound = 0.0).0, invalid);
    assert_eq!(
        with(|s| s.gmres_rtol = 1.0),
        (
            invalid,
            "pvfc_controller_new: invalid C/GMRES setting `gmres_rtol` = 1: must be >= 0 and < 1"
                .into()
        )
    );
    // A horizon whose workspace (some 650 GB) is above PVFC_MAX_WORKSPACE_BYTES is refused
    // by its settings, before the allocator is asked (workspace_bound.rs tests the cap).
    let (code, text) = with(|s| s.n = 50_000_000);
    assert_eq!(code, invalid, "{text}");
    assert!(
        text.starts_with(
            "pvfc_controller_new: invalid C/GMRES settings `n` = 50000000, `kmax` = 10, `init_kmax` = 50: \
             the workspace would take "
        ),
        "{text}"
    );

    // Enum fields that hold no value of their enum, as C can write them: kept in a
    // MaybeUninit, which may hold any bytes, and read by the interface as integers.
    let mut raw = MaybeUninit::new(default_settings(0.04, 0.002));
    // SAFETY: a field of the struct in `raw`, written as the integer C would store.
    unsafe {
        (&raw mut (*raw.as_mut_ptr()).shooting)
            .cast::<u32>()
            .write(7)
    };
    let mut out = ptr::null_mut();
    fails!(
        pvfc_controller_new(raw.as_ptr(), &w, &mut out),
        invalid,
        "pvfc_controller_new: invalid setting `shooting` = 7: must be one of PVFC_SHOOTING_SINGLE (0), PVFC_SHOOTING_MULTIPLE (1)"
    );
    let mut raw = MaybeUninit::new(default_settings(0.04, 0.002));
    // SAFETY: as above.
    unsafe {
        (&raw mut (*raw.as_mut_ptr()).start)
            .cast::<u32>()
            .write(u32::MAX)
    };
    fails!(
        pvfc_controller_new(raw.as_ptr(), &w, &mut out),
        invalid,
        "pvfc_controller_new: invalid setting `start` = 4294967295: must be one of PVFC_START_METHOD_MINIMIZE (0), PVFC_START_METHOD_NEWTON (1)"
    );
    let mut raw = MaybeUninit::new(default_settings(0.04, 0.002));
    // SAFETY: as above.
    unsafe {
        (&raw mut (*raw.as_mut_ptr()).jacobian_at)
            .cast::<u32>()
            .write(2)
    };
    fails!(
        pvfc_controller_new(raw.as_ptr(), &w, &mut out),
        invalid,
        "pvfc_controller_new: invalid setting `jacobian_at` = 2: must be one of PVFC_JACOBIAN_POINT_CURRENT (0), PVFC_JACOBIAN_POINT_SHIFTED (1)"
    );
    let mut raw = MaybeUninit::new(default_settings(0.04, 0.002));
    // SAFETY: as above.
    unsafe {
        (&raw mut (*raw.as_mut_ptr()).products)
            .cast::<u32>()
            .write(5)
    };
    fails!(
        pvfc_controller_new(raw.as_ptr(), &w, &mut out),
        invalid,
        "pvfc_controller_new: invalid setting `products` = 5: must be one of PVFC_PRODUCTS_FORWARD_DIFFERENCE (0), PVFC_PRODUCTS_EXACT (1)"
    );
    let mut raw = MaybeUninit::new(default_settings(0.04, 0.002));
    // SAFETY: as above; a bool byte C filled with 2 reads as true.
    unsafe {
        (&raw mut (*raw.as_mut_ptr()).accept_saddle)
            .cast::<u8>()
            .write(2)
    };
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { pvfc_controller_new(raw.as_ptr(), &w, &mut out) },
        PvfcStatus::Ok
    );
    // SAFETY: created just now.
    unsafe { pvfc_controller_free(out) };
}

#[test]
fn bad_weights_are_named() {
    let s = default_settings(0.04, 0.002);
    let mut w = weights();
    w.rho = f64::NAN;
    assert_eq!(
        Controller::new(&s, &w).err(),
        Some((
            PvfcStatus::InvalidWeights,
            "pvfc_controller_new: C/GMRES parameter `rho` (p[16]) = NaN: must be finite and > 0"
                .into()
        ))
    );

    // Changing the weights to a bad set keeps the old ones: the run is the paper's.
    let ctrl = Controller::paper();
    let reference = Controller::paper();
    let mut w = weights();
    w.r[3] = f64::INFINITY;
    fails!(
        pvfc_controller_set_weights(ctrl.0, &w),
        PvfcStatus::InvalidWeights,
        "pvfc_controller_set_weights: C/GMRES parameter `r[3]` (p[7]) = inf: must be finite and > 0"
    );
    let x = x0();
    assert_eq!(
        bits(&ctrl.update(0.0, &x).1),
        bits(&reference.update(0.0, &x).1)
    );
    // And good new weights are taken.
    let mut w = weights();
    w.r[0] *= 2.0;
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { pvfc_controller_set_weights(ctrl.0, &w) },
        PvfcStatus::Ok
    );
    let x1 = plant(&x, &ctrl.input());
    assert_ne!(
        ctrl.update(0.002, &x1).1[0],
        reference.update(0.002, &x1).1[0]
    );
}

#[test]
fn refused_inputs_leave_the_controller_as_it_was() {
    let ctrl = Controller::paper();
    let reference = Controller::paper();
    let mut x = x0();
    for k in 0..5 {
        let t = k as f64 * 0.002;
        let (code, u) = ctrl.update(t, &x);
        assert_eq!(code, PvfcStatus::Ok);
        assert_eq!(bits(&u), bits(&reference.update(t, &x).1));
        x = plant(&x, &u);
    }
    let t = 0.01;
    let last = ctrl.input();

    let mut zero_q = x;
    zero_q[10..14].fill(0.0);
    let (code, u) = ctrl.update(t, &zero_q);
    assert_eq!(code, PvfcStatus::InvalidState);
    assert_eq!(u, [0.0; NU], "a failed update writes a stop");
    assert_eq!(
        message(),
        "pvfc_controller_update: C/GMRES: state quaternion q_ee has norm 0, below 1e-6: it encodes no rotation"
    );
    let mut nan = x;
    nan[1] = f64::NAN;
    assert_eq!(ctrl.update(t, &nan).0, PvfcStatus::InvalidState);
    assert_eq!(
        message(),
        "pvfc_controller_update: C/GMRES: state component p_ec[1] = NaN is not finite"
    );
    assert_eq!(ctrl.update(f64::INFINITY, &x).0, PvfcStatus::InvalidTime);
    assert_eq!(
        message(),
        "pvfc_controller_update: C/GMRES input `t` = inf is not finite"
    );
    assert_eq!(ctrl.update(0.004, &x).0, PvfcStatus::TimeWentBackwards);
    assert_eq!(
        message(),
        "pvfc_controller_update: C/GMRES update at t = 0.004 s is before the previous one at t = 0.008 s"
    );
    // The input of the last good update is still there, and the run goes on as if nothing
    // had been refused.
    assert_eq!(bits(&ctrl.input()), bits(&last));
    let (code, u) = ctrl.update(t, &x);
    assert_eq!(code, PvfcStatus::Ok);
    assert_eq!(bits(&u), bits(&reference.update(t, &x).1));
    // A successful call leaves the last message as it was.
    assert!(message().contains("is before the previous one"));
}

#[test]
fn a_solver_failure_needs_a_reset_and_the_reset_recovers() {
    // A bound on |F| that the paper run keeps (its optimality stays below 1e-3) but a jump
    // of the state far from the one the iterate was continued for breaks.
    let mut s = default_settings(0.04, 0.002);
    s.divergence_bound = 0.01;
    let ctrl = Controller::new(&s, &weights()).unwrap();
    let mut x = x0();
    for k in 0..5 {
        let (code, u) = ctrl.update(k as f64 * 0.002, &x);
        assert_eq!(code, PvfcStatus::Ok);
        x = plant(&x, &u);
    }
    let last = ctrl.input();
    let mut jump = x;
    jump[0..3].copy_from_slice(&[-0.8, 0.9, 0.4]);
    let (code, u) = ctrl.update(0.01, &jump);
    assert_eq!(code, PvfcStatus::Diverged, "{}", message());
    assert_eq!(u, [0.0; NU]);
    assert!(
        message()
            .starts_with("pvfc_controller_update: C/GMRES diverged at t = 0.01: residual |F| = "),
        "{}",
        message()
    );
    assert_eq!(
        bits(&ctrl.input()),
        bits(&last),
        "the failure did not overwrite the input"
    );
    assert_eq!(ctrl.update(0.012, &x).0, PvfcStatus::NeedsReset);
    assert_eq!(
        message(),
        "pvfc_controller_update: C/GMRES solver is in a failed state; call reset() before updating again"
    );

    ctrl.reset();
    assert_eq!(ctrl.input(), [0.0; NU]);
    assert_eq!(ctrl.start_report().err(), Some(PvfcStatus::Unavailable));
    // After the reset the controller starts afresh at the new state (any time), exactly as
    // a new one would.
    let fresh = Controller::new(&s, &weights()).unwrap();
    let (code, u) = ctrl.update(0.0, &jump);
    assert_eq!(code, PvfcStatus::Ok, "{}", message());
    assert_eq!(bits(&u), bits(&fresh.update(0.0, &jump).1));
    assert!(ctrl.start_report().unwrap().is_minimum);
}

/// A first update whose initial solve succeeds but whose step then fails (here a bound
/// no residual keeps) is a failed update: no update has succeeded, so the input reads zero,
/// as the header says, not the initial solve's input (which the solver's `u0` held until
/// the update kept it back).
#[test]
fn a_first_update_that_fails_after_its_initial_solve_leaves_the_input_zero() {
    let mut s = default_settings(0.04, 0.002);
    s.divergence_bound = 1e-300;
    let ctrl = Controller::new(&s, &weights()).unwrap();
    let (code, u) = ctrl.update(0.0, &x0());
    assert_eq!(code, PvfcStatus::Diverged, "{}", message());
    assert_eq!(u, [0.0; NU]);
    assert!(
        ctrl.start_report().is_ok(),
        "the initial solve itself converged"
    );
    assert_eq!(ctrl.input(), [0.0; NU]);
    let mut status = PvfcSolverStatus {
        t: 7.0,
        ..Default::default()
    };
    // SAFETY: a live controller, a valid out pointer.
    assert_eq!(
        unsafe { pvfc_controller_status(ctrl.0, &mut status) },
        PvfcStatus::Ok
    );
    assert_eq!(status, PvfcSolverStatus::default());
}

#[test]
fn start_reports_and_saddles() {
    let ctrl = Controller::paper();
    let mut report = MaybeUninit::<PvfcStartReport>::uninit();
    fails!(
        pvfc_controller_start_report(ctrl.0, report.as_mut_ptr()),
        PvfcStatus::Unavailable,
        "pvfc_controller_start_report: no start report: no initial solve has converged since the controller was created or reset"
    );
    assert_eq!(ctrl.update(0.0, &x0()).0, PvfcStatus::Ok);
    let report = ctrl.start_report().unwrap();
    assert_eq!(report.method, PvfcStartMethod::Minimize);
    assert!(report.is_minimum && report.residual <= 1e-10 && report.horizon == 0.0);
    let mut status = PvfcSolverStatus::default();
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { pvfc_controller_status(ctrl.0, &mut status) },
        PvfcStatus::Ok
    );
    assert_eq!((status.t, status.horizon), (0.0, 0.0));

    // The long fixed horizon on which the Newton start ends at a saddle (the library's
    // start tests): refused with its report kept, then accepted when asked for.
    let mut s = default_settings(1.0, 0.002);
    s.alpha = 0.0;
    s.start = PvfcStartMethod::Newton;
    let ctrl = Controller::new(&s, &weights()).unwrap();
    let (code, u) = ctrl.update(0.0, &x0());
    assert_eq!(code, PvfcStatus::SaddleStart, "{}", message());
    assert_eq!(u, [0.0; NU]);
    assert!(
        message().contains("converged to a saddle of the horizon cost"),
        "{}",
        message()
    );
    let report = ctrl.start_report().unwrap();
    assert!(!report.is_minimum && report.min_eigenvalue < -report.curvature_tolerance);
    assert_eq!(report.method, PvfcStartMethod::Newton);
    assert_eq!(ctrl.update(0.0, &x0()).0, PvfcStatus::NeedsReset);

    s.accept_saddle = true;
    let ctrl = Controller::new(&s, &weights()).unwrap();
    assert_eq!(ctrl.update(0.0, &x0()).0, PvfcStatus::Ok);
    assert!(!ctrl.start_report().unwrap().is_minimum);
}

#[test]
fn model_f_is_the_generated_kernel() {
    let x = x0();
    let u: [f64; NU] = std::array::from_fn(|i| 0.1 * i as f64 - 0.5);
    let mut dx = [f64::NAN; NX];
    // SAFETY: valid pointers of the documented lengths.
    assert_eq!(
        unsafe { pvfc_model_f(&weights(), x.as_ptr(), u.as_ptr(), dx.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    let mut expected = [0.0; NX];
    VisualServo::f(&x, &u, &[0.0; NP], &mut expected);
    assert_eq!(bits(&dx), bits(&expected));
    let mut bad = x;
    bad[3..7].fill(0.0);
    fails!(
        pvfc_model_f(&weights(), bad.as_ptr(), u.as_ptr(), dx.as_mut_ptr()),
        PvfcStatus::InvalidState,
        "pvfc_model_f: state quaternion q_ec has norm 0, below 1e-6: it encodes no rotation"
    );
    // A non-finite input is refused by component, named by the model, and `dx` is left as
    // it was.
    for (index, value, text) in [
        (0, f64::NAN, "u_c[0] = NaN"),
        (7, f64::INFINITY, "u_e[1] = inf"),
        (11, f64::NEG_INFINITY, "u_e[5] = -inf"),
    ] {
        let mut bad_u = u;
        bad_u[index] = value;
        dx = [7.0; NX];
        fails!(
            pvfc_model_f(&weights(), x.as_ptr(), bad_u.as_ptr(), dx.as_mut_ptr()),
            PvfcStatus::InvalidArgument,
            format!("pvfc_model_f: input component {text} is not finite").as_str()
        );
        assert_eq!(dx, [7.0; NX]);
    }
    // Finite values too large for the kernel: the derivative would overflow to infinities
    // and NaNs, which came back with PVFC_STATUS_OK. Refused, naming a component of `dx`
    // and the largest value given, and `dx` left as it was.
    let mut huge_x = x;
    huge_x[0] = 1e300;
    let big = [f64::MAX; NU];
    dx = [7.0; NX];
    fails!(
        pvfc_model_f(&weights(), huge_x.as_ptr(), big.as_ptr(), dx.as_mut_ptr()),
        PvfcStatus::InvalidArgument,
        "pvfc_model_f: the derivative of state component p_ec[0] = -inf is not finite: the \
         state and input are too large for the model (the largest in magnitude is u_c[0] = \
         1.7976931348623157e308)"
    );
    assert_eq!(dx, [7.0; NX]);
    let mut far = x;
    far[0..3].fill(1e300);
    let big_u = [1e300; NU];
    fails!(
        pvfc_model_f(&weights(), far.as_ptr(), big_u.as_ptr(), dx.as_mut_ptr()),
        PvfcStatus::InvalidArgument,
        "pvfc_model_f: the derivative of state component p_ec[0] = NaN is not finite: the \
         state and input are too large for the model (the largest in magnitude is p_ec[0] = \
         1e300)"
    );
    assert_eq!(dx, [7.0; NX]);
}

#[test]
fn messages_belong_to_their_thread() {
    fails!(
        pvfc_controller_reset(ptr::null_mut()),
        PvfcStatus::NullPointer,
        "pvfc_controller_reset: argument `ctrl` is NULL"
    );
    let other = std::thread::spawn(|| {
        let before = message();
        // SAFETY: NULL is checked.
        unsafe { pvfc_controller_input(ptr::null(), ptr::null_mut()) };
        (before, message())
    })
    .join()
    .unwrap();
    assert_eq!(
        other,
        (
            String::new(),
            "pvfc_controller_input: argument `ctrl` is NULL".into()
        )
    );
    assert_eq!(message(), "pvfc_controller_reset: argument `ctrl` is NULL");
}

/// `products = PVFC_PRODUCTS_EXACT` reaches the solver: over 100 periods of the paper's
/// start the C controller's inputs are the Rust solver's with `Products::Exact` to the bit,
/// and they are not the forward-difference controller's (which differ from them by the
/// differences' error, about 1e-6 of the inputs at the first update).
#[test]
fn exact_products_are_the_rust_solvers() {
    let mut settings = default_settings(0.4, 0.002);
    assert_eq!(settings.products, PvfcProducts::ForwardDifference);
    settings.products = PvfcProducts::Exact;
    let c = Controller::new(&settings, &weights()).unwrap();
    let forward = Controller::new(&default_settings(0.4, 0.002), &weights()).unwrap();
    let mut rust = Cgmres::<VisualServo, NX, NU, NP>::new(
        Settings {
            products: Products::Exact,
            ..Settings::new(0.4, 0.002)
        },
        weights().to_array(),
    )
    .unwrap();
    let mut x = x0();
    let mut largest_gap: f64 = 0.0;
    for k in 0..100 {
        let t = k as f64 * 0.002;
        let (code, u) = c.update(t, &x);
        assert_eq!(code, PvfcStatus::Ok, "{}", message());
        rust.update(t, &x).unwrap();
        assert_eq!(bits(&u), bits(rust.u0()), "period {k}");
        let (_, u_forward) = forward.update(t, &x);
        for (a, b) in u.iter().zip(&u_forward) {
            largest_gap = largest_gap.max((a - b).abs());
        }
        x = plant(&x, &u);
    }
    assert!(largest_gap > 1e-9 && largest_gap < 1e-4, "{largest_gap}");
}

/// The data of `stop_after`: how many times it was asked, and at which question it says
/// to stop.
struct StopCount {
    asked: usize,
    after: usize,
}

/// A C stop function over a `StopCount`.
unsafe extern "C" fn stop_after(data: *mut std::ffi::c_void) -> std::ffi::c_int {
    // SAFETY: the test passes a live `StopCount` used by nothing else meanwhile.
    let count = unsafe { &mut *data.cast::<StopCount>() };
    count.asked += 1;
    std::ffi::c_int::from(count.asked >= count.after)
}

#[test]
fn a_stop_function_ends_the_initial_solve_and_the_next_update_starts_again() {
    // A fixed 1 s horizon: a start of some iterations.
    let mut s = default_settings(1.0, 0.002);
    s.alpha = 0.0;
    let fresh = Controller::new(&s, &weights()).unwrap();
    let (code, expected) = fresh.update(0.0, &x0());
    assert_eq!(code, PvfcStatus::Ok, "{}", message());

    let ctrl = Controller::new(&s, &weights()).unwrap();
    let mut count = StopCount { asked: 0, after: 3 };
    let data = (&raw mut count).cast::<std::ffi::c_void>();
    // SAFETY: a live controller; `count` outlives every update below.
    let set = unsafe { pvfc_controller_set_stop(ctrl.0, Some(stop_after), data) };
    assert_eq!(set, PvfcStatus::Ok);
    let (code, u) = ctrl.update(0.0, &x0());
    assert_eq!(code, PvfcStatus::Stopped, "{}", message());
    assert_eq!(count.asked, 3);
    assert_eq!(u, [0.0; NU]);
    assert!(message().contains("stopped by its caller"), "{}", message());
    assert_eq!(ctrl.start_report().unwrap_err(), PvfcStatus::Unavailable);
    // No reset needed; a stop that never says so changes nothing.
    count = StopCount {
        asked: 0,
        after: usize::MAX,
    };
    let (code, u) = ctrl.update(0.0, &x0());
    assert_eq!(code, PvfcStatus::Ok, "{}", message());
    assert_eq!(bits(&u), bits(&expected));
    assert!(count.asked > 3, "asked {} times", count.asked);
    // Continuation updates never ask.
    let asked = count.asked;
    assert_eq!(ctrl.update(0.002, &x0()).0, PvfcStatus::Ok);
    assert_eq!(count.asked, asked);
    // NULL removes it; a NULL controller is named.
    // SAFETY: as above.
    assert_eq!(
        unsafe { pvfc_controller_set_stop(ctrl.0, None, ptr::null_mut()) },
        PvfcStatus::Ok
    );
    // SAFETY: NULL is refused before anything is read.
    let code = unsafe { pvfc_controller_set_stop(ptr::null_mut(), None, ptr::null_mut()) };
    assert_eq!(code, PvfcStatus::NullPointer);
    assert!(
        message().contains("pvfc_controller_set_stop"),
        "{}",
        message()
    );
}

/// `n` doubles from one of the sequence getters, or its status and message.
fn sequence(
    getter: unsafe extern "C" fn(*const PvfcController, *mut f64, usize) -> PvfcStatus,
    ctrl: &Controller,
    n: usize,
) -> Result<Vec<f64>, (PvfcStatus, String)> {
    let mut u = vec![f64::NAN; n];
    // SAFETY: a live controller and a buffer of `n` doubles.
    match unsafe { getter(ctrl.0, u.as_mut_ptr(), n) } {
        PvfcStatus::Ok => Ok(u),
        status => Err((status, message())),
    }
}

/// Sets the guess from `u`, giving its status and message.
fn set_guess(ctrl: &Controller, u: &[f64]) -> (PvfcStatus, String) {
    // SAFETY: a live controller and `u.len()` doubles.
    let code = unsafe { pvfc_controller_set_initial_guess(ctrl.0, u.as_ptr(), u.len()) };
    (code, message())
}

#[test]
fn an_initial_guess_from_a_previous_solution_shortens_the_start_and_survives_resets() {
    // A fixed 1 s horizon: a start of some iterations from zero.
    let mut s = default_settings(1.0, 0.002);
    s.alpha = 0.0;
    let len = s.n * NU;
    let from_zero = Controller::new(&s, &weights()).unwrap();
    assert_eq!(
        sequence(pvfc_controller_solution, &from_zero, len).unwrap(),
        vec![0.0; len]
    );
    assert_eq!(
        from_zero.update(0.0, &x0()).0,
        PvfcStatus::Ok,
        "{}",
        message()
    );
    let zero_iterations = from_zero.start_report().unwrap().iterations;
    let previous = sequence(pvfc_controller_solution, &from_zero, len).unwrap();

    let guessed = Controller::new(&s, &weights()).unwrap();
    assert_eq!(
        set_guess(&guessed, &previous).0,
        PvfcStatus::Ok,
        "{}",
        message()
    );
    assert_eq!(
        sequence(pvfc_controller_initial_guess, &guessed, len).unwrap(),
        previous
    );
    assert_eq!(
        sequence(pvfc_controller_solution, &guessed, len).unwrap(),
        previous
    );
    let (code, u) = guessed.update(0.0, &x0());
    assert_eq!(code, PvfcStatus::Ok, "{}", message());
    let iterations = guessed.start_report().unwrap().iterations;
    assert!(
        iterations < zero_iterations,
        "{iterations} iterations from the guess, {zero_iterations} from zero"
    );
    let first = from_zero.input();
    for (a, b) in u.iter().zip(&first) {
        assert!((a - b).abs() < 1e-6, "{u:?} against {first:?}");
    }
    // A reset returns to the guess, not to zero.
    guessed.reset();
    assert_eq!(
        sequence(pvfc_controller_solution, &guessed, len).unwrap(),
        previous
    );
    // One input for every stage.
    let one: Vec<f64> = (0..NU).map(|j| 0.01 * j as f64).collect();
    assert_eq!(set_guess(&guessed, &one).0, PvfcStatus::Ok, "{}", message());
    let filled = sequence(pvfc_controller_initial_guess, &guessed, len).unwrap();
    assert!(filled.chunks(NU).all(|stage| stage == one.as_slice()));

    // Refused, leaving the guess as it was.
    let invalid = PvfcStatus::InvalidArgument;
    assert_eq!(
        set_guess(&guessed, &previous[..5]),
        (
            invalid,
            format!(
                "pvfc_controller_set_initial_guess: argument `n` = 5: must be PVFC_NU = 12 (one \
                 input for every stage) or N * PVFC_NU = {len} (one per stage, N = {})",
                s.n
            )
        )
    );
    let mut bad = previous.clone();
    bad[NU + 3] = f64::INFINITY;
    assert_eq!(
        set_guess(&guessed, &bad),
        (
            invalid,
            format!(
                "pvfc_controller_set_initial_guess: C/GMRES input `initial_guess[{}]` = inf is \
                 not finite",
                NU + 3
            )
        )
    );
    assert_eq!(
        sequence(pvfc_controller_initial_guess, &guessed, len).unwrap(),
        filled
    );
    assert_eq!(
        sequence(pvfc_controller_solution, &guessed, NU).unwrap_err(),
        (
            invalid,
            format!(
                "pvfc_controller_solution: argument `n` = 12: must be {len}, N * PVFC_NU, one \
                 input per stage of the horizon"
            )
        )
    );
    // SAFETY: NULL is refused before anything is read.
    let code = unsafe { pvfc_controller_set_initial_guess(guessed.0, ptr::null(), NU) };
    assert_eq!(code, PvfcStatus::NullPointer);
    assert_eq!(
        message(),
        "pvfc_controller_set_initial_guess: argument `u` is NULL"
    );
    // SAFETY: as above.
    let code = unsafe { pvfc_controller_initial_guess(ptr::null(), ptr::null_mut(), 0) };
    assert_eq!(code, PvfcStatus::NullPointer);
    assert_eq!(
        message(),
        "pvfc_controller_initial_guess: argument `ctrl` is NULL"
    );
}

#[test]
fn the_predicted_states_are_the_rust_solvers_and_a_wrong_count_writes_nothing() {
    let mut s = default_settings(1.0, 0.002);
    s.alpha = 0.0;
    let ctrl = Controller::new(&s, &weights()).unwrap();
    assert_eq!(ctrl.update(0.0, &x0()).0, PvfcStatus::Ok, "{}", message());
    let mut rs = Settings::new(1.0, 0.002);
    rs.alpha = 0.0;
    assert_eq!(PvfcSettings::from(rs), s);
    let mut rust = Cgmres::<VisualServo, NX, NU, NP>::new(rs, weights().to_array()).unwrap();
    rust.update(0.0, &x0()).unwrap();
    let expected = rust
        .predicted_states(0.002, &x0())
        .unwrap()
        .as_flattened()
        .to_vec();
    let len = (s.n + 1) * NX;
    let mut out = vec![f64::NAN; len];
    // SAFETY: a live controller, `x` of NX doubles and `out` of `len`.
    let code = unsafe {
        pvfc_controller_predicted_states(ctrl.0, 0.002, x0().as_ptr(), out.as_mut_ptr(), len)
    };
    assert_eq!(code, PvfcStatus::Ok, "{}", message());
    assert_eq!(bits(&out), bits(&expected));
    // The plan moves the camera towards the target.
    let p = |k: usize| {
        out[k * NX..k * NX + 3]
            .iter()
            .map(|v| v * v)
            .sum::<f64>()
            .sqrt()
    };
    assert!(p(s.n) < 0.7 * p(0), "{} -> {}", p(0), p(s.n));

    let mut untouched = vec![7.0; len];
    fails!(
        pvfc_controller_predicted_states(ctrl.0, 0.002, x0().as_ptr(), untouched.as_mut_ptr(), NX),
        PvfcStatus::InvalidArgument,
        format!(
            "pvfc_controller_predicted_states: argument `n` = 14: must be {len}, (N + 1) * \
             PVFC_NX, one state per point of the horizon"
        )
    );
    fails!(
        pvfc_controller_predicted_states(
            ctrl.0,
            f64::NAN,
            x0().as_ptr(),
            untouched.as_mut_ptr(),
            len
        ),
        PvfcStatus::InvalidTime,
        "pvfc_controller_predicted_states: C/GMRES input `t` = NaN is not finite"
    );
    fails!(
        pvfc_controller_predicted_states(ctrl.0, 0.0, x0().as_ptr(), ptr::null_mut(), len),
        PvfcStatus::NullPointer,
        "pvfc_controller_predicted_states: argument `out` is NULL"
    );
    assert!(untouched.iter().all(|v| *v == 7.0));
}
