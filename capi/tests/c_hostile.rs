//! Property test of the C interface, called from Rust exactly as C calls it: settings whose
//! numbers, counts, enum codes and flag bytes are drawn from values that break careless code
//! (written into the struct as C would store them, invalid enum codes included), weights
//! with one field hostile, and a short sequence of calls with hostile times, states and
//! weights. Checked: no call returns `PVFC_STATUS_PANIC`; every failing call leaves a
//! one-line message that starts with its function's name and a status name that is not
//! `PVFC_STATUS_UNKNOWN`; a failed construction writes NULL; and the calls the interface
//! documents as leaving the controller unchanged (a refused time, state or weights) do: a
//! twin controller that saw only the other calls answers a final good update with the same
//! status and the same input, bit for bit.
//!
//! 40 seeded cases by default; `PVFC_C_HOSTILE_CASES=1000 PVFC_C_HOSTILE_SEED=7` runs a
//! longer hunt.
#![allow(unsafe_code)]

use std::ffi::CStr;
use std::mem::MaybeUninit;
use std::ptr;

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use pvfc::kernels::Parameters;
use pvfc::kernels::visual_servo::{NP, NU, NX, Params};
use pvfc_capi::*;
use pvfc_tests::{HOSTILE_NUMBERS, Outcomes, one_line};

/// Constructions refused, controllers built, calls refused with the controller unchanged,
/// calls that succeeded. The test asserts that each occurred.
static SEEN: Outcomes<4> = Outcomes::new();
const REFUSED_NEW: usize = 0;
const BUILT: usize = 1;
const REFUSED_CALL: usize = 2;
const ANSWERED: usize = 3;

/// The hostile numbers, then a few ordinary ones.
fn number() -> impl Strategy<Value = f64> {
    prop::sample::select([HOSTILE_NUMBERS.as_slice(), &[1e-6, 0.002, 0.04, 1.0]].concat())
}

fn count() -> impl Strategy<Value = usize> {
    prop::sample::select(vec![0, 1, 2, 10, 100, usize::MAX])
}

/// One field of the settings struct as C could leave it.
#[derive(Clone, Debug)]
enum Field {
    Number(usize, f64),
    Count(usize, usize),
    Code(usize, u32),
    Flag(usize, u8),
}

fn field() -> impl Strategy<Value = Field> {
    prop_oneof![
        (0..8usize, number()).prop_map(|(i, v)| Field::Number(i, v)),
        (0..4usize, count()).prop_map(|(i, v)| Field::Count(i, v)),
        (
            0..4usize,
            prop::sample::select(vec![0u32, 1, 2, 7, u32::MAX])
        )
            .prop_map(|(i, v)| Field::Code(i, v)),
        (0..2usize, prop::sample::select(vec![0u8, 1, 2, 255]))
            .prop_map(|(i, v)| Field::Flag(i, v)),
    ]
}

/// The settings in a `MaybeUninit`, which may hold any bytes: an invalid enum code is
/// never read as the Rust enum (the interface reads enum fields as integers).
fn settings(fields: &[Field]) -> MaybeUninit<PvfcSettings> {
    let mut raw = MaybeUninit::<PvfcSettings>::uninit();
    // SAFETY: `raw` is valid for writes.
    assert_eq!(
        unsafe { pvfc_settings_default(0.04, 0.002, raw.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    let s = raw.as_mut_ptr();
    for f in fields {
        // SAFETY: each pointer is to a field of the struct in `raw`, written as the type C
        // stores there (an enum as its `u32`, a bool as one byte).
        unsafe {
            match *f {
                Field::Number(i, v) => [
                    &raw mut (*s).tf,
                    &raw mut (*s).alpha,
                    &raw mut (*s).dt,
                    &raw mut (*s).zeta,
                    &raw mut (*s).h,
                    &raw mut (*s).gmres_rtol,
                    &raw mut (*s).init_tol,
                    &raw mut (*s).divergence_bound,
                ][i]
                    .write(v),
                Field::Count(i, v) => [
                    &raw mut (*s).n,
                    &raw mut (*s).kmax,
                    &raw mut (*s).init_max_iter,
                    &raw mut (*s).init_kmax,
                ][i]
                    .write(v),
                Field::Code(i, v) => [
                    (&raw mut (*s).shooting).cast::<u32>(),
                    (&raw mut (*s).jacobian_at).cast::<u32>(),
                    (&raw mut (*s).products).cast::<u32>(),
                    (&raw mut (*s).start).cast::<u32>(),
                ][i]
                    .write(v),
                Field::Flag(i, v) => [
                    (&raw mut (*s).newton_line_search).cast::<u8>(),
                    (&raw mut (*s).accept_saddle).cast::<u8>(),
                ][i]
                    .write(v),
            }
        }
    }
    raw
}

fn paper_weights() -> Params {
    pvfc_tests::paper_weights("paper-simulation")
}

fn x0() -> [f64; NX] {
    let c = std::f64::consts::FRAC_1_SQRT_2;
    [
        0.51, -0.42, 0.0, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ]
}

/// A call after construction.
#[derive(Clone, Debug)]
enum Call {
    /// An update at `t` with component `k` of the paper's start replaced by `v` (or none).
    Update(f64, Option<(usize, f64)>),
    /// New weights with `p[k]` replaced by `v`.
    SetWeights(usize, f64),
    Reset,
    Status,
    StartReport,
    Input,
}

fn call() -> impl Strategy<Value = Call> {
    prop_oneof![
        3 => (prop_oneof![number(), Just(0.0), Just(0.002)], prop::option::of((0..NX, number())))
            .prop_map(|(t, x)| Call::Update(t, x)),
        2 => (0..NP, number()).prop_map(|(k, v)| Call::SetWeights(k, v)),
        1 => Just(Call::Reset),
        1 => Just(Call::Status),
        1 => Just(Call::StartReport),
        1 => Just(Call::Input),
    ]
}

/// The last message, checked: one line, naming the function.
fn check_message(function: &str, status: PvfcStatus) -> Result<(), TestCaseError> {
    // SAFETY: never NULL, NUL-terminated, this thread's buffer.
    let text = unsafe { CStr::from_ptr(pvfc_last_error_message()) }
        .to_str()
        .map_err(|e| TestCaseError::fail(format!("{function}: message not UTF-8: {e}")))?
        .to_owned();
    one_line(function, &text)?;
    prop_assert!(text.starts_with(&format!("{function}: ")), "{text}");
    // SAFETY: a static string, never NULL.
    let name = unsafe { CStr::from_ptr(pvfc_status_name(status as i32)) };
    prop_assert_ne!(name.to_str().unwrap(), "PVFC_STATUS_UNKNOWN");
    Ok(())
}

/// Runs one call; returns its status, checked.
fn run(ctrl: *mut PvfcController, call: &Call) -> Result<PvfcStatus, TestCaseError> {
    let mut u = [0.0; NU];
    let mut status = PvfcSolverStatus::default();
    let mut report = MaybeUninit::<PvfcStartReport>::uninit();
    // SAFETY: a live controller, arrays of the documented lengths, valid out pointers.
    let (function, code) = unsafe {
        match *call {
            Call::Update(t, change) => {
                let mut x = x0();
                if let Some((k, v)) = change {
                    x[k] = v;
                }
                let code = pvfc_controller_update(ctrl, t, x.as_ptr(), u.as_mut_ptr(), &mut status);
                ("pvfc_controller_update", code)
            }
            Call::SetWeights(k, v) => {
                let mut p = paper_weights().to_array();
                p[k] = v;
                let w = Params::from_array(&p);
                (
                    "pvfc_controller_set_weights",
                    pvfc_controller_set_weights(ctrl, &w),
                )
            }
            Call::Reset => ("pvfc_controller_reset", pvfc_controller_reset(ctrl)),
            Call::Status => (
                "pvfc_controller_status",
                pvfc_controller_status(ctrl, &mut status),
            ),
            Call::StartReport => (
                "pvfc_controller_start_report",
                pvfc_controller_start_report(ctrl, report.as_mut_ptr()),
            ),
            Call::Input => (
                "pvfc_controller_input",
                pvfc_controller_input(ctrl, u.as_mut_ptr()),
            ),
        }
    };
    prop_assert_ne!(code, PvfcStatus::Panic, "{}: {:?}", function, call);
    if code != PvfcStatus::Ok {
        check_message(function, code)?;
    }
    Ok(code)
}

/// Whether a status leaves the controller as it was (the header's contract).
fn leaves_unchanged(call: &Call, code: PvfcStatus) -> bool {
    match call {
        Call::Update(..) => matches!(
            code,
            PvfcStatus::InvalidTime | PvfcStatus::TimeWentBackwards | PvfcStatus::InvalidState
        ),
        Call::SetWeights(..) => code == PvfcStatus::InvalidWeights,
        // Reading calls change nothing whatever they return.
        Call::Status | Call::StartReport | Call::Input => true,
        Call::Reset => false,
    }
}

struct Owned(*mut PvfcController);

impl Drop for Owned {
    fn drop(&mut self) {
        // SAFETY: a controller this test created and no longer uses.
        unsafe { pvfc_controller_free(self.0) };
    }
}

fn new_controller(
    raw: &MaybeUninit<PvfcSettings>,
    w: &Params,
) -> (PvfcStatus, *mut PvfcController) {
    let mut out = ptr::dangling_mut::<PvfcController>();
    // SAFETY: the settings bytes are initialised (every field written), valid pointers.
    let code = unsafe { pvfc_controller_new(raw.as_ptr(), w, &mut out) };
    (code, out)
}

fn case(
    fields: &[Field],
    weight: Option<(usize, f64)>,
    warm: bool,
    calls: &[Call],
) -> Result<(), TestCaseError> {
    let raw = settings(fields);
    let mut p = paper_weights().to_array();
    if let Some((k, v)) = weight {
        p[k] = v;
    }
    let w = Params::from_array(&p);
    let (code, ctrl) = new_controller(&raw, &w);
    prop_assert_ne!(code, PvfcStatus::Panic);
    if code != PvfcStatus::Ok {
        prop_assert!(ctrl.is_null(), "a failed construction writes NULL");
        check_message("pvfc_controller_new", code)?;
        SEEN.add(REFUSED_NEW);
        return Ok(());
    }
    SEEN.add(BUILT);
    let ctrl = Owned(ctrl);
    let (twin_code, twin) = new_controller(&raw, &w);
    prop_assert_eq!(twin_code, PvfcStatus::Ok);
    let twin = Owned(twin);
    if warm {
        // Running controllers, so that a refused call has a continuation to spoil.
        let good = Call::Update(0.0, None);
        let code = run(ctrl.0, &good)?;
        prop_assert_eq!(run(twin.0, &good)?, code);
    }
    for c in calls {
        let code = run(ctrl.0, c)?;
        if code != PvfcStatus::Ok && leaves_unchanged(c, code) {
            SEEN.add(REFUSED_CALL);
        } else {
            if code == PvfcStatus::Ok {
                SEEN.add(ANSWERED);
            }
            // The twin sees every call that may change the controller.
            prop_assert_eq!(run(twin.0, c)?, code, "the twin answers {:?} alike", c);
        }
    }
    // What the two report now, then a final good update later than any time the calls
    // used: both alike, bit for bit.
    for c in [Call::Status, Call::StartReport, Call::Input] {
        prop_assert_eq!(run(ctrl.0, &c)?, run(twin.0, &c)?, "{:?}", c);
    }
    let (mut ra, mut rb) = (PvfcSolverStatus::default(), PvfcSolverStatus::default());
    // SAFETY: live controllers, valid out pointers.
    let (qa, qb) = unsafe {
        (
            pvfc_controller_status(ctrl.0, &mut ra),
            pvfc_controller_status(twin.0, &mut rb),
        )
    };
    prop_assert_eq!(qa, qb);
    prop_assert_eq!(format!("{ra:?}"), format!("{rb:?}"));
    let (mut ua, mut ub) = ([0.0; NU], [0.0; NU]);
    let (mut sa, mut sb) = (PvfcSolverStatus::default(), PvfcSolverStatus::default());
    let x = x0();
    // SAFETY: live controllers, arrays of the documented lengths.
    let (ca, cb) = unsafe {
        (
            pvfc_controller_update(ctrl.0, 1e6, x.as_ptr(), ua.as_mut_ptr(), &mut sa),
            pvfc_controller_update(twin.0, 1e6, x.as_ptr(), ub.as_mut_ptr(), &mut sb),
        )
    };
    prop_assert_eq!(ca, cb);
    prop_assert_ne!(ca, PvfcStatus::Panic);
    let bits = |u: &[f64; NU]| u.map(f64::to_bits);
    prop_assert_eq!(bits(&ua), bits(&ub));
    Ok(())
}

#[test]
fn the_c_interface_under_hostile_settings_weights_and_calls() {
    let strategy = (
        prop::collection::vec(field(), 0..3),
        prop::option::of((0..NP, number())),
        any::<bool>(),
        prop::collection::vec(call(), 1..5),
    );
    let mut runner = pvfc_tests::seeded_runner("PVFC_C_HOSTILE", 40, 20261216);
    runner
        .run(&strategy, |(fields, weight, warm, calls)| {
            case(&fields, weight, warm, &calls)
        })
        .unwrap();
    SEEN.assert_all_reached([
        "a refused construction",
        "a controller",
        "a refused call",
        "an answered call",
    ]);
}
