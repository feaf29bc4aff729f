//! The last error message of each thread, kept in a fixed thread-local buffer so that
//! reporting an error never allocates (an update that fails stays allocation-free too).

use std::any::Any;
use std::cell::RefCell;
use std::ffi::c_char;
use std::fmt::{self, Write};

/// Bytes of the buffer, the terminating NUL included; longer messages are cut (at a
/// character boundary).
pub(crate) const CAPACITY: usize = 1024;

thread_local! {
    // A plain byte array with a const initialiser: no lazy initialisation, no destructor to
    // register, so neither the first message of a thread nor any later one allocates.
    static LAST: RefCell<[u8; CAPACITY]> = const { RefCell::new([0; CAPACITY]) };
}

/// A `fmt::Write` into a fixed slice that keeps what fits and drops the rest.
struct Truncating<'a> {
    buf: &'a mut [u8],
    len: usize,
}

impl Write for Truncating<'_> {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let room = self.buf.len() - self.len;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        if n < s.len() { Err(fmt::Error) } else { Ok(()) }
    }
}

/// Makes `function: what` this thread's last error message.
pub(crate) fn set(function: &str, what: &dyn fmt::Display) {
    // try_with: a call during the thread's teardown keeps no message rather than panicking;
    // try_borrow_mut: the buffer is only borrowed here, so it cannot fail, but a failure
    // must not become a panic at the boundary either.
    let _ = LAST.try_with(|cell| {
        let Ok(mut buf) = cell.try_borrow_mut() else {
            return;
        };
        let mut w = Truncating {
            buf: &mut buf[..CAPACITY - 1],
            len: 0,
        };
        // A message that does not fit is cut: the error is ignored on purpose.
        let _ = write!(w, "{function}: {what}");
        let len = w.len;
        // Messages contain no NUL of their own except from a panic payload, which then
        // simply ends there.
        buf[len] = 0;
    });
}

/// Makes a caught panic this thread's last error message.
pub(crate) fn set_panic(function: &str, payload: &(dyn Any + Send)) {
    let text = payload
        .downcast_ref::<&str>()
        .copied()
        .or_else(|| payload.downcast_ref::<String>().map(String::as_str))
        .unwrap_or("(no message)");
    set(
        function,
        &format_args!(
            "internal error (a Rust panic, caught at the C boundary; please report it): {text}"
        ),
    );
}

/// This thread's last message as a NUL-terminated string in the thread-local buffer.
pub(crate) fn last() -> *const c_char {
    LAST.try_with(|cell| cell.as_ptr().cast::<c_char>().cast_const())
        .unwrap_or(c"(no message: the thread is exiting)".as_ptr())
}
