//! What the C interface's tests share: the calling thread's last message and the default
//! settings, each through the `extern "C"` functions as C calls them.
#![allow(unsafe_code, dead_code)]

use std::ffi::CStr;
use std::mem::MaybeUninit;

use pvfc_capi::{PvfcSettings, PvfcStatus, pvfc_last_error_message, pvfc_settings_default};

/// The last error message of this thread.
pub fn message() -> String {
    // SAFETY: never NULL, NUL-terminated, this thread's buffer.
    unsafe { CStr::from_ptr(pvfc_last_error_message()) }
        .to_str()
        .unwrap()
        .to_owned()
}

/// `pvfc_settings_default(tf, dt)`.
pub fn default_settings(tf: f64, dt: f64) -> PvfcSettings {
    let mut s = MaybeUninit::uninit();
    // SAFETY: `s` is valid for writes.
    assert_eq!(
        unsafe { pvfc_settings_default(tf, dt, s.as_mut_ptr()) },
        PvfcStatus::Ok
    );
    // SAFETY: written by the call above.
    unsafe { s.assume_init() }
}

/// The defaults of the paper's simulation: `T_f = 0.04` s, `dt = 2` ms.
pub fn settings() -> PvfcSettings {
    default_settings(0.04, 0.002)
}
