//! The C interface's model choice, called from Rust exactly as C calls it: the list of
//! models and their parameter names agree with the library's; a controller created by name
//! on the paper's model is the controller of `pvfc_controller_new`, bit for bit; one on the
//! depth model runs that model's law; and every bad name, index, count, pointer or
//! parameter is refused with its status and a one-line message naming the function, the
//! argument and the value, leaving the controller as it was.
#![allow(unsafe_code)]

use std::ffi::{CStr, CString, c_char};
use std::ptr;

use pvfc::kernels::Parameters;
use pvfc::kernels::visual_servo::{NP, NU, NX, Params};
use pvfc::kernels::visual_servo_depth;
use pvfc::loop_model::LoopModel;
use pvfc_capi::*;

mod common;
use common::{message, settings};

fn weights() -> Params {
    pvfc_tests::paper_weights("paper-simulation")
}

/// The parameter counts, from the generated models: a block added to a derivation
/// changes them with no edit here.
const DEPTH_NP: usize = visual_servo_depth::NP;

/// The depth model's parameters as the C interface takes them.
fn depth_params(q_dz: f64) -> [f64; visual_servo_depth::NP] {
    pvfc_tests::depth_params(q_dz).to_array()
}

fn c_str(p: *const c_char) -> &'static str {
    // SAFETY: the interface's static strings are NUL-terminated and live forever.
    unsafe { CStr::from_ptr(p) }.to_str().unwrap()
}

/// A controller freed at the end of the test.
struct Controller(*mut PvfcController);

impl Drop for Controller {
    fn drop(&mut self) {
        // SAFETY: created by the interface, freed once.
        unsafe { pvfc_controller_free(self.0) };
    }
}

fn new_model(model: &CStr, params: &[f64]) -> Result<Controller, (PvfcStatus, String)> {
    let mut ctrl = ptr::dangling_mut();
    // SAFETY: valid pointers; `params` holds `params.len()` doubles.
    let code = unsafe {
        pvfc_controller_new_model(
            model.as_ptr(),
            &settings(),
            params.as_ptr(),
            params.len(),
            &mut ctrl,
        )
    };
    match code {
        PvfcStatus::Ok => Ok(Controller(ctrl)),
        status => {
            assert!(ctrl.is_null(), "a failed construction writes NULL");
            Err((status, message()))
        }
    }
}

impl Controller {
    fn params(&self, n: usize) -> Result<Vec<f64>, (PvfcStatus, String)> {
        let mut p = vec![f64::NAN; n];
        // SAFETY: a live controller, `p` valid for `n` writes.
        match unsafe { pvfc_controller_params(self.0, p.as_mut_ptr(), n) } {
            PvfcStatus::Ok => Ok(p),
            status => Err((status, message())),
        }
    }

    fn set_params(&self, p: &[f64]) -> Result<(), (PvfcStatus, String)> {
        // SAFETY: a live controller, `p` valid for its length.
        match unsafe { pvfc_controller_set_params(self.0, p.as_ptr(), p.len()) } {
            PvfcStatus::Ok => Ok(()),
            status => Err((status, message())),
        }
    }

    fn extra_state_count(&self) -> usize {
        let mut n = usize::MAX;
        // SAFETY: a live controller, `n` valid for a write.
        let code = unsafe { pvfc_controller_extra_state_count(self.0, &mut n) };
        assert_eq!(code, PvfcStatus::Ok);
        n
    }

    fn extra_state(&self, n: usize) -> Result<Vec<f64>, (PvfcStatus, String)> {
        let mut z = vec![f64::NAN; n];
        // SAFETY: a live controller, `z` valid for `n` writes.
        match unsafe { pvfc_controller_extra_state(self.0, z.as_mut_ptr(), n) } {
            PvfcStatus::Ok => Ok(z),
            status => Err((status, message())),
        }
    }

    fn set_extra_state(&self, z: &[f64]) -> Result<(), (PvfcStatus, String)> {
        // SAFETY: a live controller, `z` valid for its length.
        match unsafe { pvfc_controller_set_extra_state(self.0, z.as_ptr(), z.len()) } {
            PvfcStatus::Ok => Ok(()),
            status => Err((status, message())),
        }
    }

    fn model(&self) -> &'static str {
        let mut name = ptr::null();
        // SAFETY: a live controller, `name` valid for a write.
        assert_eq!(
            unsafe { pvfc_controller_model(self.0, &mut name) },
            PvfcStatus::Ok
        );
        c_str(name)
    }

    /// `steps` updates from the paper's start with 25 cm of depth, the loop closed by the
    /// model's Euler step; the inputs.
    fn run(&self, steps: usize) -> Vec<[f64; NU]> {
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let mut x = [
            0.51, -0.42, 0.25, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
        ];
        let w = weights();
        (0..steps)
            .map(|k| {
                let mut u = [0.0; NU];
                let mut dx = [0.0; NX];
                // SAFETY: a live controller and arrays of the documented lengths.
                unsafe {
                    let t = k as f64 * 0.002;
                    let code = pvfc_controller_update(
                        self.0,
                        t,
                        x.as_ptr(),
                        u.as_mut_ptr(),
                        ptr::null_mut(),
                    );
                    assert_eq!(code, PvfcStatus::Ok, "{}", message());
                    assert_eq!(
                        pvfc_model_f(&w, x.as_ptr(), u.as_ptr(), dx.as_mut_ptr()),
                        PvfcStatus::Ok
                    );
                }
                x.iter_mut().zip(&dx).for_each(|(xi, d)| *xi += 0.002 * d);
                u
            })
            .collect()
    }
}

/// The largest difference between two runs' inputs.
fn max_diff(a: &[[f64; NU]], b: &[[f64; NU]]) -> f64 {
    a.iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_lists_are_the_librarys() {
    let models = LoopModel::all();
    assert_eq!(pvfc_model_count(), models.len());
    for (i, m) in models.iter().enumerate() {
        let mut name = ptr::null();
        // SAFETY: valid for a write.
        assert_eq!(unsafe { pvfc_model_name(i, &mut name) }, PvfcStatus::Ok);
        assert_eq!(c_str(name), m.name);
        let mut n = 0;
        // SAFETY: a NUL-terminated name (the one just read) and a valid `out`.
        assert_eq!(
            unsafe { pvfc_model_parameter_count(name, &mut n) },
            PvfcStatus::Ok
        );
        assert_eq!(n, m.parameter_names.len());
        for (k, want) in m.parameter_names.iter().enumerate() {
            let mut p = ptr::null();
            // SAFETY: as above.
            let code = unsafe { pvfc_model_parameter_name(name, k, &mut p) };
            assert_eq!(code, PvfcStatus::Ok);
            assert_eq!(c_str(p), *want);
        }
    }
    // The paper's model is first, and the depth model's new parameter is named last.
    let mut p = ptr::null();
    // SAFETY: a NUL-terminated literal and a valid `out`.
    let code = unsafe {
        pvfc_model_parameter_name(
            c"visual_servo_depth".as_ptr(),
            visual_servo_depth::NP - 1,
            &mut p,
        )
    };
    assert_eq!((code, c_str(p)), (PvfcStatus::Ok, "q_dz"));
    assert_eq!(models[0].name, "visual_servo");
}

#[test]
fn by_name_the_papers_model_is_pvfc_controller_new() {
    let mut ctrl = ptr::null_mut();
    // SAFETY: valid pointers.
    assert_eq!(
        unsafe { pvfc_controller_new(&settings(), &weights(), &mut ctrl) },
        PvfcStatus::Ok
    );
    let classic = Controller(ctrl);
    let by_name = new_model(c"visual_servo", &weights().to_array()).unwrap();
    assert_eq!(
        (classic.model(), by_name.model()),
        ("visual_servo", "visual_servo")
    );
    let bits =
        |us: Vec<[f64; NU]>| -> Vec<u64> { us.iter().flatten().map(|v| v.to_bits()).collect() };
    assert_eq!(bits(classic.run(200)), bits(by_name.run(200)));
    // The paper's weights struct still works on it.
    let mut w = weights();
    w.rho = 2.0;
    // SAFETY: a live controller and a valid struct.
    assert_eq!(
        unsafe { pvfc_controller_set_weights(by_name.0, &w) },
        PvfcStatus::Ok
    );
    assert_eq!(by_name.params(w.to_array().len()).unwrap(), w.to_array());
}

#[test]
fn the_depth_models_controller_runs_its_law_and_its_parameters() {
    let on = new_model(c"visual_servo_depth", &depth_params(50.0)).unwrap();
    let off = new_model(c"visual_servo_depth", &depth_params(0.0)).unwrap();
    let paper = new_model(c"visual_servo", &weights().to_array()).unwrap();
    assert_eq!(on.model(), "visual_servo_depth");
    // With q_dz = 0 its cost is the paper's: the same inputs to rounding; with it on, others.
    let (u_on, u_off, u_paper) = (on.run(100), off.run(100), paper.run(100));
    assert!(max_diff(&u_off, &u_paper) < 1e-12);
    assert!(max_diff(&u_on, &u_paper) > 1e-3);
    // Parameters read back and changed by count, in the derivation's order.
    let n = visual_servo_depth::NP;
    assert_eq!(on.params(n).unwrap(), depth_params(50.0));
    on.set_params(&depth_params(7.0)).unwrap();
    assert_eq!(on.params(n).unwrap()[n - 1], 7.0);
}

/// A model that appends states to the loop's is reached by name as well: the integral-action
/// model, whose controller keeps its integral itself, so C gives the 14 measured states as
/// for any model. With `q_iz = 0` its law is the paper's; with it on, another; a reset
/// starts the integral again.
#[test]
fn the_integral_models_controller_runs_by_name_on_the_measured_states() {
    let integral = |q_iz: f64| {
        let p = pvfc_tests::integral_params(q_iz).to_array();
        new_model(c"visual_servo_integral", &p).unwrap()
    };
    let (on, off) = (integral(1500.0), integral(0.0));
    let paper = new_model(c"visual_servo", &weights().to_array()).unwrap();
    assert_eq!(on.model(), "visual_servo_integral");
    let (u_on, u_off, u_paper) = (on.run(300), off.run(300), paper.run(300));
    assert!(max_diff(&u_off, &u_paper) <= 1e-12);
    assert!(max_diff(&u_on, &u_paper) > 1e-4);
    // The integral it kept: three values, the paper's model none.
    assert_eq!(on.extra_state_count(), 3);
    assert_eq!(paper.extra_state_count(), 0);
    let z = on.extra_state(3).unwrap();
    assert!(z.iter().any(|v| v.abs() > 1e-3), "{z:?}");
    // After a reset the controller is a new one's, its integral at zero again.
    // SAFETY: a live controller.
    assert_eq!(unsafe { pvfc_controller_reset(on.0) }, PvfcStatus::Ok);
    assert_eq!(on.extra_state(3).unwrap(), [0.0; 3]);
    assert_eq!(on.run(50), integral(1500.0).run(50));
    // Set, and refused: another count or a value that is not finite changes nothing.
    let ctrl = integral(1500.0);
    ctrl.set_extra_state(&[0.01, -0.02, 0.0]).unwrap();
    assert_eq!(ctrl.extra_state(3).unwrap(), [0.01, -0.02, 0.0]);
    let e = ctrl.set_extra_state(&[1.0; 2]).unwrap_err();
    assert_eq!(e.0, PvfcStatus::InvalidArgument);
    assert!(
        e.1.starts_with("pvfc_controller_set_extra_state: ") && e.1.contains("= 2"),
        "{}",
        e.1
    );
    let e = ctrl.set_extra_state(&[0.0, f64::NAN, 0.0]).unwrap_err();
    assert_eq!(e.0, PvfcStatus::InvalidArgument);
    assert!(
        e.1.contains("extra_state[1]") && e.1.contains("NaN"),
        "{}",
        e.1
    );
    assert_eq!(
        ctrl.extra_state(2).unwrap_err().0,
        PvfcStatus::InvalidArgument
    );
    assert_eq!(ctrl.extra_state(3).unwrap(), [0.01, -0.02, 0.0]);
    // SAFETY: NULL where the interface checks for it.
    unsafe {
        let code = pvfc_controller_extra_state(ctrl.0, ptr::null_mut(), 3);
        assert_eq!(code, PvfcStatus::NullPointer);
        let code = pvfc_controller_set_extra_state(ptr::null_mut(), [0.0; 3].as_ptr(), 3);
        assert_eq!(code, PvfcStatus::NullPointer);
        let code = pvfc_controller_extra_state_count(ctrl.0, ptr::null_mut());
        assert_eq!(code, PvfcStatus::NullPointer);
    }
}

/// The names of every model the loop runs as the messages list them, the paper's first: a
/// model added to the derivations needs no edit here.
fn model_names() -> String {
    let names: Vec<&str> = LoopModel::all().iter().map(|m| m.name).collect();
    assert_eq!(names[0], "visual_servo");
    names.join(", ")
}

#[test]
fn bad_names_indices_counts_and_parameters_are_refused_by_name() {
    let all = model_names();
    let e = new_model(c"lq", &[1.0; 3]).err().unwrap();
    assert_eq!(
        e,
        (
            PvfcStatus::InvalidArgument,
            format!(
                "pvfc_controller_new_model: argument `model` = \"lq\": no such model; the models are {all}"
            )
        )
    );
    // Not UTF-8: named lossily, refused the same way.
    let e = new_model(c"\xff", &[1.0; 3]).err().unwrap();
    assert_eq!(e.0, PvfcStatus::InvalidArgument);
    assert!(e.1.contains("`model` = \"\u{fffd}\""), "{}", e.1);
    let e = new_model(c"visual_servo_depth", &weights().to_array())
        .err()
        .unwrap();
    assert_eq!(
        e,
        (
            PvfcStatus::InvalidArgument,
            format!(
                "pvfc_controller_new_model: C/GMRES parameters: {NP} values given, the model \
                 `visual_servo_depth` has {DEPTH_NP}, one per name of its parameter list, in that order"
            )
        )
    );
    let e = new_model(c"visual_servo_depth", &depth_params(-1.0))
        .err()
        .unwrap();
    assert_eq!(e.0, PvfcStatus::InvalidWeights);
    assert!(e.1.contains("q_dz") && e.1.contains("-1"), "{}", e.1);

    // NULLs, each named.
    let mut ctrl = ptr::null_mut();
    let p = depth_params(1.0);
    // SAFETY: NULL where the interface checks for it, valid pointers elsewhere.
    unsafe {
        let code =
            pvfc_controller_new_model(ptr::null(), &settings(), p.as_ptr(), p.len(), &mut ctrl);
        assert_eq!(code, PvfcStatus::NullPointer);
        assert!(message().contains("`model`"));
        let name = c"visual_servo_depth".as_ptr();
        let code = pvfc_controller_new_model(name, &settings(), ptr::null(), p.len(), &mut ctrl);
        assert_eq!(code, PvfcStatus::NullPointer);
        assert!(message().contains("`params`"));
        let code = pvfc_controller_new_model(name, ptr::null(), p.as_ptr(), p.len(), &mut ctrl);
        assert_eq!(code, PvfcStatus::NullPointer);
        assert!(message().contains("`settings`"));
        assert_eq!(pvfc_model_name(0, ptr::null_mut()), PvfcStatus::NullPointer);
        assert_eq!(
            pvfc_model_parameter_count(name, ptr::null_mut()),
            PvfcStatus::NullPointer
        );
    }
    assert!(ctrl.is_null());

    // Indices past the end.
    let count = LoopModel::all().len();
    let mut out = ptr::null();
    // SAFETY: valid `out`.
    assert_eq!(
        unsafe { pvfc_model_name(count, &mut out) },
        PvfcStatus::InvalidArgument
    );
    assert_eq!(
        message(),
        format!("pvfc_model_name: argument `index` = {count}: must be below {count}")
    );
    // SAFETY: a NUL-terminated literal and a valid `out`.
    let code = unsafe { pvfc_model_parameter_name(c"visual_servo".as_ptr(), NP, &mut out) };
    assert_eq!(code, PvfcStatus::InvalidArgument);
    assert_eq!(
        message(),
        format!("pvfc_model_parameter_name: argument `index` = {NP}: must be below {NP}")
    );
    assert!(out.is_null(), "nothing written on failure");

    // On a live controller: a wrong count, a bad value and the paper's struct change nothing.
    let ctrl = new_model(c"visual_servo_depth", &depth_params(5.0)).unwrap();
    let before = ctrl.params(DEPTH_NP).unwrap();
    assert_eq!(
        ctrl.set_params(&[1.0; DEPTH_NP - 1]).unwrap_err().0,
        PvfcStatus::InvalidArgument
    );
    assert_eq!(
        ctrl.set_params(&depth_params(f64::NAN)).unwrap_err().0,
        PvfcStatus::InvalidWeights
    );
    // SAFETY: a live controller and a valid struct.
    let code = unsafe { pvfc_controller_set_weights(ctrl.0, &weights()) };
    assert_eq!(code, PvfcStatus::InvalidArgument);
    assert_eq!(
        message(),
        "pvfc_controller_set_weights: the controller runs the model `visual_servo_depth`, whose \
         parameters are not the paper's weights struct: use pvfc_controller_set_params"
    );
    let e = ctrl.params(DEPTH_NP - 1).unwrap_err();
    assert_eq!(e.0, PvfcStatus::InvalidArgument);
    let given = DEPTH_NP - 1;
    assert!(
        e.1.starts_with(&format!(
            "pvfc_controller_params: C/GMRES parameters: {given} values given"
        )),
        "{}",
        e.1
    );
    assert_eq!(ctrl.params(DEPTH_NP).unwrap(), before);
}

/// A controller on `model` by name with `n` parameters read from `p`; the status and the
/// message, after checking that a refusal wrote NULL.
///
/// # Safety
///
/// `p` holds `n` doubles, or `n` is a count the interface refuses before reading.
unsafe fn new_counted(model: &CStr, p: &[f64], n: usize) -> (PvfcStatus, String) {
    let mut ctrl = ptr::dangling_mut();
    // SAFETY: valid pointers; `p` as the caller guarantees.
    let code =
        unsafe { pvfc_controller_new_model(model.as_ptr(), &settings(), p.as_ptr(), n, &mut ctrl) };
    if code == PvfcStatus::Ok {
        drop(Controller(ctrl));
        return (code, String::new());
    }
    assert!(ctrl.is_null(), "a failed construction writes NULL");
    (code, message())
}

/// Counts no array can hold (`SIZE_MAX`, or more bytes than an address space): each is
/// refused by the model's count before the array is read. A slice of such a count is
/// undefined behaviour, and with debug assertions an abort no guard catches.
const IMPOSSIBLE_COUNTS: [usize; 3] = [usize::MAX, usize::MAX / 8, isize::MAX as usize / 8 + 1];

#[test]
fn a_count_no_array_holds_is_refused_before_reading() {
    let p = depth_params(1.0);
    for n in IMPOSSIBLE_COUNTS {
        // SAFETY: `n` is refused before reading (what is tested).
        let got = unsafe { new_counted(c"visual_servo_depth", &p, n) };
        assert_eq!(
            got,
            (
                PvfcStatus::InvalidArgument,
                format!(
                    "pvfc_controller_new_model: C/GMRES parameters: {n} values given, the \
                     model `visual_servo_depth` has {DEPTH_NP}, one per name of its parameter list, in that order"
                )
            )
        );
    }
    // On a running controller: refused, and it runs on as its twin that never saw the call.
    let ctrl = new_model(c"visual_servo_depth", &depth_params(5.0)).unwrap();
    let twin = new_model(c"visual_servo_depth", &depth_params(5.0)).unwrap();
    let bits =
        |us: Vec<[f64; NU]>| -> Vec<u64> { us.iter().flatten().map(|v| v.to_bits()).collect() };
    let (mut a, mut b) = (bits(ctrl.run(20)), bits(twin.run(20)));
    assert_eq!(a, b);
    for n in IMPOSSIBLE_COUNTS {
        let p = depth_params(50.0);
        // SAFETY: a live controller; `n` is refused before reading (what is tested).
        let code = unsafe { pvfc_controller_set_params(ctrl.0, p.as_ptr(), n) };
        assert_eq!(code, PvfcStatus::InvalidArgument);
        assert_eq!(
            message(),
            format!(
                "pvfc_controller_set_params: C/GMRES parameters: {n} values given, the model \
                 `visual_servo_depth` has {DEPTH_NP}, one per name of its parameter list, in that order"
            )
        );
    }
    assert_eq!(ctrl.params(DEPTH_NP).unwrap(), depth_params(5.0));
    // One more update each, later than the runs' and from their start state.
    let c = std::f64::consts::FRAC_1_SQRT_2;
    let x = [
        0.51, -0.42, 0.25, c, 0.0, 0.0, -c, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0,
    ];
    for (ctrl, out) in [(&ctrl, &mut a), (&twin, &mut b)] {
        let mut u = [0.0; NU];
        // SAFETY: a live controller and arrays of the documented lengths.
        let code = unsafe {
            pvfc_controller_update(ctrl.0, 0.1, x.as_ptr(), u.as_mut_ptr(), ptr::null_mut())
        };
        assert_eq!(code, PvfcStatus::Ok, "{}", message());
        out.extend(u.map(f64::to_bits));
    }
    assert_eq!(a, b);
}

#[test]
fn an_extra_state_count_is_refused_as_given_to_the_unit() {
    // Counts a double does not hold exactly (shown rounded they would name another
    // number), and `SIZE_MAX` and its like, which no array holds: each refused by the
    // count before the array is read or written, the states unchanged.
    let ctrl = new_model(
        c"visual_servo_integral",
        &pvfc_tests::integral_params(1500.0).to_array(),
    )
    .unwrap();
    let z = [0.01, -0.02, 0.03];
    ctrl.set_extra_state(&z).unwrap();
    let counts = [2, 4, (1 << 53) + 1]
        .into_iter()
        .chain(IMPOSSIBLE_COUNTS)
        .collect::<Vec<usize>>();
    for n in counts {
        let want = |function: &str| {
            format!(
                "{function}: argument `n` = {n}: must be 3, the number of extra states \
                 (pvfc_controller_extra_state_count)"
            )
        };
        let mut out = [f64::NAN; 3];
        // SAFETY: a live controller and arrays of 3; `n` is refused before they are read or
        // written (what is tested).
        let (set, get) = unsafe {
            (
                pvfc_controller_set_extra_state(ctrl.0, [9.0; 3].as_ptr(), n),
                pvfc_controller_extra_state(ctrl.0, out.as_mut_ptr(), n),
            )
        };
        assert_eq!(get, PvfcStatus::InvalidArgument);
        assert_eq!(message(), want("pvfc_controller_extra_state"));
        assert_eq!(set, PvfcStatus::InvalidArgument);
        assert!(out.iter().all(|v| v.is_nan()), "nothing written");
        assert_eq!(ctrl.extra_state(3).unwrap(), z);
    }
    let e = ctrl.set_extra_state(&[1.0; 2]).unwrap_err();
    assert_eq!(
        e.1,
        "pvfc_controller_set_extra_state: argument `n` = 2: must be 3, the number of extra \
         states (pvfc_controller_extra_state_count)"
    );
}

#[test]
fn a_name_of_no_model_is_shown_escaped_on_one_line_and_cut() {
    let all = model_names();
    let p = depth_params(1.0);
    let long = CString::new("x".repeat(5000)).unwrap();
    let cases: [(&CStr, String); 4] = [
        (
            c"visual_servo\ndepth",
            r#""visual_servo\ndepth""#.to_string(),
        ),
        (c"visual_\"servo", r#""visual_\"servo""#.to_string()),
        (c"visual_servo\t", r#""visual_servo\t""#.to_string()),
        (
            &long,
            format!("\"{}\"... (5000 characters)", "x".repeat(64)),
        ),
    ];
    for (name, shown) in cases {
        let want = |function: &str| {
            format!("{function}: argument `model` = {shown}: no such model; the models are {all}")
        };
        // SAFETY: `p` holds its length.
        let got = unsafe { new_counted(name, &p, p.len()) };
        assert_eq!(
            got,
            (
                PvfcStatus::InvalidArgument,
                want("pvfc_controller_new_model")
            )
        );
        let (mut n, mut out) = (0, ptr::null());
        // SAFETY: a NUL-terminated name, valid `out`s.
        unsafe {
            let code = pvfc_model_parameter_count(name.as_ptr(), &mut n);
            assert_eq!(code, PvfcStatus::InvalidArgument);
            assert_eq!(message(), want("pvfc_model_parameter_count"));
            let code = pvfc_model_parameter_name(name.as_ptr(), 0, &mut out);
            assert_eq!(code, PvfcStatus::InvalidArgument);
            assert_eq!(message(), want("pvfc_model_parameter_name"));
        }
    }
}

/// The default of parameter `index` of `model`, or its status and message.
fn parameter_default(model: &CStr, index: usize) -> Result<f64, (PvfcStatus, String)> {
    let mut out = f64::NAN;
    // SAFETY: a NUL-terminated name and a double to write.
    match unsafe { pvfc_model_parameter_default(model.as_ptr(), index, &mut out) } {
        PvfcStatus::Ok => Ok(out),
        status => {
            assert!(out.is_nan(), "written on failure");
            Err((status, message()))
        }
    }
}

#[test]
fn a_parameter_with_a_default_gives_it_and_one_without_says_it_must_be_given() {
    // The integral model's derivation gives its integral weight `q_iz` the default 0; every
    // weight of the paper's model is required.
    let integral = c"visual_servo_integral";
    let names = &LoopModel::named("visual_servo_integral")
        .unwrap()
        .parameter_names;
    let q_iz = names.iter().position(|n| *n == "q_iz").unwrap();
    assert_eq!(parameter_default(integral, q_iz), Ok(0.0));
    assert_eq!(
        parameter_default(integral, 0),
        Err((
            PvfcStatus::Unavailable,
            "pvfc_model_parameter_default: parameter `q_pc` of the model \
             `visual_servo_integral` has no default: every caller must give it"
                .to_string()
        ))
    );
    for k in 0..NP {
        let e = parameter_default(c"visual_servo", k).unwrap_err();
        assert_eq!(e.0, PvfcStatus::Unavailable, "{k}: {}", e.1);
    }
    assert_eq!(
        parameter_default(c"visual_servo", NP),
        Err((
            PvfcStatus::InvalidArgument,
            format!("pvfc_model_parameter_default: argument `index` = {NP}: must be below {NP}")
        ))
    );
    assert_eq!(
        parameter_default(c"no_such_model", 0).unwrap_err().0,
        PvfcStatus::InvalidArgument
    );
    // SAFETY: NULL is refused before anything is written.
    let code = unsafe { pvfc_model_parameter_default(integral.as_ptr(), q_iz, ptr::null_mut()) };
    assert_eq!(code, PvfcStatus::NullPointer);
    assert_eq!(
        message(),
        "pvfc_model_parameter_default: argument `out` is NULL"
    );
}
