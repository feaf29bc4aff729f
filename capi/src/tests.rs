//! Unit tests of what the C boundary does on its own: panics become a status, the enums'
//! codes are their positions, every status has its name.

use super::*;

#[test]
fn a_panic_is_a_status_and_a_message() {
    let code = guard("pvfc_test", || panic!("boom {}", 42));
    assert_eq!(code, PvfcStatus::Panic);
    // SAFETY: the message is a NUL-terminated string in this thread's buffer.
    let text = unsafe { CStr::from_ptr(pvfc_last_error_message()) }
        .to_str()
        .unwrap();
    assert!(text.starts_with("pvfc_test: internal error"), "{text}");
    assert!(text.ends_with("boom 42"), "{text}");
}

#[test]
fn long_messages_are_cut_at_a_character_boundary() {
    let long = "é".repeat(message::CAPACITY);
    message::set("pvfc_test", &long);
    // SAFETY: as above.
    let text = unsafe { CStr::from_ptr(pvfc_last_error_message()) }
        .to_str()
        .unwrap();
    assert!(text.len() < message::CAPACITY && text.len() > message::CAPACITY - 4);
    assert!(text.starts_with("pvfc_test: éé"));
}

fn codes_are_positions<E: CEnum + fmt::Debug>() {
    assert_eq!(E::VALUES.len(), E::NAMES.len());
    for (i, v) in E::VALUES.iter().enumerate() {
        assert_eq!(v.code() as usize, i, "{v:?}");
        assert_eq!(E::decode(i as u32).map(|d| d.code()), Some(v.code()));
    }
    assert!(E::decode(E::VALUES.len() as u32).is_none());
}

#[test]
fn settings_enums_decode_by_position() {
    codes_are_positions::<PvfcShooting>();
    codes_are_positions::<PvfcJacobianPoint>();
    codes_are_positions::<PvfcStartMethod>();
    codes_are_positions::<PvfcProducts>();
}

#[test]
fn every_status_has_its_code_and_name() {
    for (i, s) in PvfcStatus::ALL.iter().enumerate() {
        assert_eq!(*s as usize, i);
        // SAFETY: a static NUL-terminated string.
        let name = unsafe { CStr::from_ptr(pvfc_status_name(i as c_int)) };
        assert_eq!(name, s.name());
    }
    let n = PvfcStatus::ALL.len() as c_int;
    for bad in [n, -1, c_int::MAX] {
        // SAFETY: as above.
        let name = unsafe { CStr::from_ptr(pvfc_status_name(bad)) };
        assert_eq!(name, c"PVFC_STATUS_UNKNOWN");
    }
}
