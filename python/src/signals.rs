//! Python's signal handlers, looked at from code that runs with the interpreter released.
//!
//! CPython runs a signal's handler (Ctrl-C's `KeyboardInterrupt`) only when the interpreter
//! gets control back, which a run or an initial solve with the interpreter released does not
//! give it for as long as it lasts. So such work asks a [`SignalWatch`] whether to stop:
//! at most every few milliseconds it takes the interpreter back and runs the handlers, and
//! an exception they raise stops the work and is raised once it has returned.

use std::cell::{Cell, RefCell};
use std::time::{Duration, Instant};

use pyo3::prelude::*;

/// The least time between two looks at the handlers: a stop within a few milliseconds of
/// Ctrl-C, while a control period (about 10 µs) takes the interpreter back at most once in
/// hundreds.
const LOOK_EVERY: Duration = Duration::from_millis(5);

/// A `stop` question for work with the interpreter released (see the module's docs).
pub(crate) struct SignalWatch {
    last_look: Cell<Instant>,
    raised: RefCell<Option<PyErr>>,
}

impl SignalWatch {
    pub(crate) fn new() -> Self {
        Self {
            last_look: Cell::new(Instant::now()),
            raised: RefCell::new(None),
        }
    }

    /// Whether the work should stop: a handler has raised, now or before.
    pub(crate) fn stop(&self) -> bool {
        if self.raised.borrow().is_some() {
            return true;
        }
        let now = Instant::now();
        if now.duration_since(self.last_look.get()) < LOOK_EVERY {
            return false;
        }
        self.last_look.set(now);
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => false,
            Err(e) => {
                *self.raised.borrow_mut() = Some(e);
                true
            }
        }
    }

    /// The exception a handler raised, if one did.
    pub(crate) fn into_raised(self) -> Option<PyErr> {
        self.raised.into_inner()
    }
}
