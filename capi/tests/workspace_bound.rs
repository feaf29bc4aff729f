//! The workspace cap of the C interface (`PVFC_MAX_WORKSPACE_BYTES`, the library's
//! `MAX_WORKSPACE_BYTES`): the count the constructors check, `LoopModel::workspace_bytes`,
//! is an upper bound of what a controller really
//! allocates, and a close one, on every listed model, for either shooting and either kind
//! of products, across horizons and Krylov dimensions; settings above the cap are refused
//! by name before anything is allocated, and settings just below it are built.
//!
//! A counting allocator of its own (bytes, not calls, on the armed thread), so this test
//! does not link `pvfc-tests`, whose allocator counts calls.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::CString;
use std::ptr;

use pvfc::cgmres::Settings;
use pvfc::loop_model::LoopModel;
use pvfc_capi::*;

mod common;
use common::{message, settings};

struct CountingBytes;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static BYTES: Cell<usize> = const { Cell::new(0) };
}

fn note(bytes: usize) {
    // try_with: the allocator may run during thread teardown, after the TLS is gone.
    let _ = ARMED.try_with(|a| {
        if a.get() {
            let _ = BYTES.try_with(|b| b.set(b.get() + bytes));
        }
    });
}

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for CountingBytes {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(layout.size());
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(new_size);
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingBytes = CountingBytes;

/// Bytes `f` allocates on this thread.
fn bytes_allocated(f: impl FnOnce()) -> usize {
    BYTES.with(|b| b.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    BYTES.with(|b| b.get())
}

/// The library's count of the workspace of `s` on `model`.
fn workspace_bytes(model: &LoopModel, s: &PvfcSettings) -> Option<usize> {
    let mut r = Settings::new(s.tf, s.dt);
    (r.n, r.kmax, r.init_kmax) = (s.n, s.kmax, s.init_kmax);
    model.workspace_bytes(&r)
}

/// Creates a controller on `model` by name (every parameter 1, which every domain
/// admits) and frees it; its status and the bytes its creation allocated.
fn create(model: &LoopModel, s: &PvfcSettings) -> (PvfcStatus, usize) {
    let name = CString::new(model.name).unwrap();
    let params = vec![1.0; model.parameter_count()];
    let mut ctrl = ptr::null_mut();
    let mut code = PvfcStatus::Panic;
    let bytes = bytes_allocated(|| {
        // SAFETY: a NUL-terminated name, valid settings, `params` of the model's count.
        code = unsafe {
            pvfc_controller_new_model(name.as_ptr(), s, params.as_ptr(), params.len(), &mut ctrl)
        };
    });
    // SAFETY: NULL or the controller just created.
    unsafe { pvfc_controller_free(ctrl) };
    (code, bytes)
}

#[test]
fn the_counted_workspace_bounds_what_a_controller_allocates() {
    for model in LoopModel::all() {
        for shooting in [PvfcShooting::Single, PvfcShooting::Multiple] {
            for products in [PvfcProducts::ForwardDifference, PvfcProducts::Exact] {
                for (n, kmax, init_kmax) in [
                    (1, 1, 1),
                    (1, 10, 50),
                    (10, 10, 50),
                    (10, usize::MAX, 1),
                    (13, 3, 200),
                    (100, 1, 1),
                    (100, 40, 40),
                    (2000, 10, 50),
                ] {
                    let mut s = settings();
                    (s.n, s.kmax, s.init_kmax) = (n, kmax, init_kmax);
                    (s.shooting, s.products) = (shooting, products);
                    let (code, actual) = create(model, &s);
                    assert_eq!(code, PvfcStatus::Ok, "{}", message());
                    let counted = workspace_bytes(model, &s).unwrap();
                    let what = format!(
                        "{} {shooting:?} {products:?} n = {n}, kmax = {kmax}, init_kmax = \
                         {init_kmax}: counted {counted} bytes, allocated {actual}",
                        model.name
                    );
                    assert!(actual <= counted, "{what}");
                    // Close: no more than 8 KiB and a hundredth over what is allocated.
                    assert!(counted <= actual + actual / 100 + 8192, "{what}");
                }
            }
        }
    }
}

#[test]
fn settings_above_the_cap_are_refused_by_name_without_allocating() {
    let paper = LoopModel::paper();
    let weights = paper_weights();
    // n = 100,000 with the default Krylov dimensions: about 1.3 GB, which the controller
    // used to zero-fill (and the first update then took seconds).
    let mut s = settings();
    s.n = 100_000;
    let counted = workspace_bytes(paper, &s).unwrap();
    assert!(counted > PVFC_MAX_WORKSPACE_BYTES);
    let mut ctrl = ptr::dangling_mut();
    let mut code = PvfcStatus::Ok;
    let bytes = bytes_allocated(|| {
        // SAFETY: valid pointers.
        code = unsafe { pvfc_controller_new(&s, &weights, &mut ctrl) };
    });
    assert_eq!(code, PvfcStatus::InvalidSettings);
    assert!(ctrl.is_null());
    assert_eq!(bytes, 0, "refused before allocating");
    assert_eq!(
        message(),
        format!(
            "pvfc_controller_new: invalid C/GMRES settings `n` = 100000, `kmax` = 10, \
             `init_kmax` = 50: the workspace would take {counted} bytes, above the limit of \
             1073741824 bytes (1 GiB, MAX_WORKSPACE_BYTES): reduce n, or kmax and init_kmax"
        )
    );
    // By name too, and for a Krylov dimension that makes a small horizon large: n = 1000
    // and kmax = 12000, a full GMRES on 12,000 unknowns (two 1.15 GB matrices).
    for model in LoopModel::all() {
        let mut s = settings();
        (s.n, s.kmax) = (1000, 12_000);
        let (code, bytes) = create(model, &s);
        assert_eq!(code, PvfcStatus::InvalidSettings, "{}", model.name);
        assert!(bytes < 4096, "{}: {bytes} bytes allocated", model.name);
        let text = message();
        assert!(
            text.starts_with(
                "pvfc_controller_new_model: invalid C/GMRES settings `n` = 1000, `kmax` = \
                 12000, `init_kmax` = 50: the workspace would take "
            ),
            "{text}"
        );
    }
    // A count that overflows a size_t is refused the same way.
    let mut s = settings();
    (s.n, s.kmax) = (usize::MAX / 12, usize::MAX);
    assert_eq!(workspace_bytes(paper, &s), None);
    // SAFETY: valid pointers.
    let code = unsafe { pvfc_controller_new(&s, &weights, &mut ctrl) };
    assert_eq!(code, PvfcStatus::InvalidSettings);
    assert!(
        message().ends_with(
            "the workspace would take more bytes than a usize counts, above the limit of \
             1073741824 bytes (1 GiB, MAX_WORKSPACE_BYTES): reduce n, or kmax and init_kmax"
        ),
        "{}",
        message()
    );
    // A field out of range is still named first, before the workspace.
    let mut s = settings();
    (s.n, s.tf) = (100_000, f64::NAN);
    // SAFETY: valid pointers.
    let code = unsafe { pvfc_controller_new(&s, &weights, &mut ctrl) };
    assert_eq!(code, PvfcStatus::InvalidSettings);
    assert_eq!(
        message(),
        "pvfc_controller_new: invalid C/GMRES setting `tf` = NaN: must be finite and > 0"
    );
}

#[test]
fn settings_just_below_the_cap_are_built() {
    // The largest horizon of the default Krylov dimensions under the cap: the constructors
    // build it (about 1 GiB, zero-filled once here).
    let paper = LoopModel::paper();
    let mut s = settings();
    let (mut lo, mut hi) = (1usize, 200_000usize);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        s.n = mid;
        if workspace_bytes(paper, &s).unwrap() <= PVFC_MAX_WORKSPACE_BYTES {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    assert!((70_000..90_000).contains(&lo), "{lo}");
    s.n = lo;
    assert_eq!(create(paper, &s).0, PvfcStatus::Ok, "{}", message());
    s.n = lo + 1;
    assert_eq!(create(paper, &s).0, PvfcStatus::InvalidSettings);
}

/// Weights of the paper's model (any in their domains do).
fn paper_weights() -> pvfc::kernels::visual_servo::Params {
    use pvfc::kernels::Parameters;
    pvfc::kernels::visual_servo::Params::from_array(&[1.0; pvfc::kernels::visual_servo::NP])
}
