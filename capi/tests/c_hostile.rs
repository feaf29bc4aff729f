//! Property test of the C interface, called from Rust exactly as C calls it: settings whose
//! numbers, counts, enum codes and flag bytes are drawn from values that break careless code
//! (written into the struct as C would store them, invalid enum codes included), a
//! construction by `pvfc_controller_new` or by `pvfc_controller_new_model` with a drawn model
//! name (a real one, or one that is empty, of another case, with a trailing space, a newline,
//! a quote, invalid UTF-8 or 5000 characters), a parameter count (the model's, another, or
//! `SIZE_MAX`) and a NULL array, weights or parameters with one value hostile, and a short
//! sequence of calls with hostile times, states, weights and parameter arrays and counts.
//! Checked: no call returns `PVFC_STATUS_PANIC` (nor aborts the test); every failing call
//! leaves a one-line message that starts with its function's name and a status name that is
//! not `PVFC_STATUS_UNKNOWN`; a failed construction writes NULL; and the calls the interface
//! documents as leaving the controller unchanged (a refused time, state, weights or
//! parameters, the paper's weights struct on another model) do: a twin controller that saw
//! only the other calls has the same parameters and answers a final good update with the
//! same status and the same input, bit for bit.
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
use pvfc::loop_model::LoopModel;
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

/// The length of the parameter arrays the test passes: longer than any model's parameters,
/// so that a small wrong count still points into the array.
const ROOM: usize = 32;

/// How many parameters a call says its array holds.
#[derive(Clone, Copy, Debug)]
enum Count {
    /// The model's number.
    Right,
    /// This many (the model's number too, sometimes). A count above [`ROOM`] is more than
    /// the array holds: the interface must refuse it by the model's count without reading.
    Given(usize),
    /// The model's number, with a NULL array.
    NullArray,
}

fn parameter_count() -> impl Strategy<Value = Count> {
    prop_oneof![
        2 => Just(Count::Right),
        2 => prop::sample::select(vec![
            0,
            1,
            NP - 1,
            NP + 1,
            NP + 2,
            usize::MAX,
            usize::MAX / 8,
            isize::MAX as usize / 8 + 1,
        ])
        .prop_map(Count::Given),
        1 => Just(Count::NullArray),
    ]
}

/// The array and count a call passes for the parameters `p` of a model.
fn array(p: &[f64], count: Count) -> (Vec<f64>, *const f64, usize) {
    let mut buf = p.to_vec();
    buf.resize(ROOM, 1.0);
    let n = match count {
        Count::Right | Count::NullArray => p.len(),
        Count::Given(n) => n,
    };
    let ptr = match count {
        Count::NullArray => ptr::null(),
        _ => buf.as_ptr(),
    };
    (buf, ptr, n)
}

/// Model names a careless caller gives: each model's, and names of none.
fn model_name() -> impl Strategy<Value = Vec<u8>> {
    let mut names: Vec<Vec<u8>> = LoopModel::all()
        .iter()
        .map(|m| m.name.as_bytes().to_vec())
        .collect();
    names.extend(
        [
            &b""[..],
            b"VISUAL_SERVO",
            b"visual_servo ",
            b" visual_servo_depth",
            b"visual_servo\ndepth",
            b"visual_\"servo",
            b"visual_servo\xff",
            b"\xc3",
        ]
        .map(<[u8]>::to_vec),
    );
    names.push(vec![b'x'; 5000]);
    prop::sample::select(names)
}

/// Valid parameters of the model `name`, each model's own (its names and domains).
fn good_params(name: &str) -> Vec<f64> {
    let m = LoopModel::named(name).expect("a model of the list");
    pvfc_tests::params_by_name(m.parameter_names, m.parameter_domains, 3.0)
}

/// How the controller is made.
#[derive(Clone, Debug)]
enum Build {
    /// `pvfc_controller_new` with the paper's weights.
    Classic,
    /// `pvfc_controller_new_model` with this name and count.
    Named(Vec<u8>, Count),
}

fn build() -> impl Strategy<Value = Build> {
    prop_oneof![
        1 => Just(Build::Classic),
        2 => (model_name(), parameter_count()).prop_map(|(n, c)| Build::Named(n, c)),
    ]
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
    /// The controller's model's parameters (valid ones) with `p[k % NP]` replaced by `v`,
    /// passed with a count.
    SetParams(usize, f64, Count),
    /// The parameters read into an array of `ROOM`, with a count (or a NULL array).
    Params(Count),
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
        2 => (0..ROOM, number(), parameter_count()).prop_map(|(k, v, c)| Call::SetParams(k, v, c)),
        1 => parameter_count().prop_map(Call::Params),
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

/// The name of the model the controller runs.
fn model_of(ctrl: *mut PvfcController) -> &'static str {
    let mut name = ptr::null();
    // SAFETY: a live controller, `name` valid for a write.
    assert_eq!(
        unsafe { pvfc_controller_model(ctrl, &mut name) },
        PvfcStatus::Ok
    );
    // SAFETY: a static NUL-terminated string.
    unsafe { CStr::from_ptr(name) }.to_str().unwrap()
}

/// The controller's parameters, as bits.
fn params_of(ctrl: *mut PvfcController) -> Vec<u64> {
    let mut p = [f64::NAN; ROOM];
    for n in 0..ROOM {
        // SAFETY: a live controller, `p` valid for `ROOM >= n` writes.
        if unsafe { pvfc_controller_params(ctrl, p.as_mut_ptr(), n) } == PvfcStatus::Ok {
            return p[..n].iter().map(|v| v.to_bits()).collect();
        }
    }
    panic!("no count below {ROOM} is the model's")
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
            Call::SetParams(k, v, count) => {
                let mut p = good_params(model_of(ctrl));
                let np = p.len();
                p[k % np] = v;
                let (_buf, p, n) = array(&p, count);
                (
                    "pvfc_controller_set_params",
                    pvfc_controller_set_params(ctrl, p, n),
                )
            }
            Call::Params(count) => {
                let np = good_params(model_of(ctrl)).len();
                let mut buf = [f64::NAN; ROOM];
                let (p, n) = match count {
                    Count::Right => (buf.as_mut_ptr(), np),
                    Count::NullArray => (ptr::null_mut(), np),
                    // A count above `ROOM` is refused before any write (the model has fewer).
                    Count::Given(n) => (buf.as_mut_ptr(), n),
                };
                ("pvfc_controller_params", pvfc_controller_params(ctrl, p, n))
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
        // INVALID_ARGUMENT: the paper's weights struct on a controller of another model.
        Call::SetWeights(..) => matches!(
            code,
            PvfcStatus::InvalidWeights | PvfcStatus::InvalidArgument
        ),
        Call::SetParams(..) => matches!(
            code,
            PvfcStatus::InvalidWeights | PvfcStatus::InvalidArgument | PvfcStatus::NullPointer
        ),
        // Reading calls change nothing whatever they return.
        Call::Status | Call::StartReport | Call::Input | Call::Params(_) => true,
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

/// The controller `build` makes with the settings and one parameter changed; the
/// constructor's name, its status and the controller.
fn new_controller(
    raw: &MaybeUninit<PvfcSettings>,
    build: &Build,
    change: Option<(usize, f64)>,
) -> (&'static str, PvfcStatus, *mut PvfcController) {
    let mut out = ptr::dangling_mut::<PvfcController>();
    match build {
        Build::Classic => {
            let mut p = paper_weights().to_array();
            if let Some((k, v)) = change {
                p[k % NP] = v;
            }
            let w = Params::from_array(&p);
            // SAFETY: the settings bytes are initialised (every field written), valid
            // pointers.
            let code = unsafe { pvfc_controller_new(raw.as_ptr(), &w, &mut out) };
            ("pvfc_controller_new", code, out)
        }
        Build::Named(name, count) => {
            // Another name's parameters: the paper's, which no model refuses by value.
            let text = std::str::from_utf8(name).ok();
            let mut p = match text.and_then(LoopModel::named) {
                Some(m) => good_params(m.name),
                None => paper_weights().to_array().to_vec(),
            };
            if let Some((k, v)) = change {
                let np = p.len();
                p[k % np] = v;
            }
            let (_buf, p, n) = array(&p, *count);
            let name = std::ffi::CString::new(name.clone()).unwrap();
            // SAFETY: the settings bytes are initialised, `name` is NUL-terminated, `p` is
            // NULL or holds `ROOM` doubles, which is `n` doubles unless `n` is a count the
            // interface must refuse before reading (`Count::Given`).
            let code =
                unsafe { pvfc_controller_new_model(name.as_ptr(), raw.as_ptr(), p, n, &mut out) };
            ("pvfc_controller_new_model", code, out)
        }
    }
}

fn case(
    fields: &[Field],
    build: &Build,
    weight: Option<(usize, f64)>,
    warm: bool,
    calls: &[Call],
) -> Result<(), TestCaseError> {
    let raw = settings(fields);
    let (function, code, ctrl) = new_controller(&raw, build, weight);
    prop_assert_ne!(code, PvfcStatus::Panic);
    if code != PvfcStatus::Ok {
        prop_assert!(ctrl.is_null(), "a failed construction writes NULL");
        check_message(function, code)?;
        SEEN.add(REFUSED_NEW);
        return Ok(());
    }
    SEEN.add(BUILT);
    let ctrl = Owned(ctrl);
    let (_, twin_code, twin) = new_controller(&raw, build, weight);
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
    prop_assert_eq!(model_of(ctrl.0), model_of(twin.0));
    prop_assert_eq!(params_of(ctrl.0), params_of(twin.0));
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
        build(),
        prop::option::of((0..ROOM, number())),
        any::<bool>(),
        prop::collection::vec(call(), 1..5),
    );
    let mut runner = pvfc_tests::seeded_runner("PVFC_C_HOSTILE", 60, 20261216);
    runner
        .run(&strategy, |(fields, build, weight, warm, calls)| {
            case(&fields, &build, weight, warm, &calls)
        })
        .unwrap();
    SEEN.assert_all_reached([
        "a refused construction",
        "a controller",
        "a refused call",
        "an answered call",
    ]);
}
