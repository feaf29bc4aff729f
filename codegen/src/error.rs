//! One error type for the whole generator: every message is one line naming the export (for
//! a fresh export the model and its derivation file, which the user edited; for a file, the
//! file, its model and derivation), the kernel and, for tape problems, the instruction
//! index, then the bad value and the reason.

use std::fmt;

/// Everything that can go wrong between reading an export and writing Rust.
#[derive(Debug)]
pub enum CodegenError {
    /// The export file could not be read or parsed as the schema.
    Parse {
        /// The export that failed ([`crate::Export::location`]).
        source: String,
        /// What the JSON parser said.
        message: String,
    },
    /// The export parsed but violates the schema.
    Invalid {
        /// The export that failed ([`crate::Export::location`]).
        source: String,
        /// Kernel name, when the problem is inside one.
        function: Option<String>,
        /// Instruction index, when the problem is one instruction.
        instruction: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// Reading or writing a file, or running a tool, failed.
    Io {
        /// What was being done.
        context: String,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A step of the regeneration failed (for example the Python export).
    Step(String),
}

impl CodegenError {
    pub(crate) fn invalid(
        source: &str,
        function: Option<&str>,
        instruction: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        CodegenError::Invalid {
            source: source.to_string(),
            function: function.map(str::to_string),
            instruction,
            message: message.into(),
        }
    }

    pub(crate) fn io(context: impl Into<String>, error: std::io::Error) -> Self {
        CodegenError::Io {
            context: context.into(),
            error,
        }
    }
}

impl fmt::Display for CodegenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CodegenError::Parse { source, message } => write!(f, "{source}: {message}"),
            CodegenError::Invalid {
                source,
                function,
                instruction,
                message,
            } => {
                write!(f, "{source}")?;
                if let Some(func) = function {
                    write!(f, ", kernel `{func}`")?;
                }
                if let Some(k) = instruction {
                    write!(f, ", instruction {k}")?;
                }
                write!(f, ": {message}")
            }
            CodegenError::Io { context, error } => write!(f, "{context}: {error}"),
            CodegenError::Step(message) => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for CodegenError {}

/// Result alias for the generator.
pub type Result<T> = std::result::Result<T, CodegenError>;
