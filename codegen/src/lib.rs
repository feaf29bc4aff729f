//! The code generator: reads the JSON tapes that `derivations/export.py` writes and emits
//! the `generated` crate and the C interface's header. The `xtask` binary (`cargo xtask
//! regen`) drives it.

pub mod c_bindings;
pub mod c_header;
pub mod emit;
pub mod error;
pub mod export;
pub mod literal;
pub mod regen;
pub mod root;
pub mod tape;

pub use error::{CodegenError, Result};
pub use export::{Export, Reference};
