//! Workspace buffers allocated fallibly, so that settings too large for the machine are an
//! error ([`SolverError::Allocation`]) instead of an aborted process.

use alloc::vec::Vec;

use super::error::SolverError;

/// `len` copies of `value` in a vector that owns exactly that much memory. The capacity is
/// reserved with `try_reserve_exact`, whose failure (an address space or allocator that
/// cannot provide the bytes) is returned, never turned into an abort.
pub(crate) fn filled<T: Copy>(len: usize, value: T) -> Result<Vec<T>, SolverError> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| SolverError::Allocation {
            bytes: len.saturating_mul(core::mem::size_of::<T>()),
        })?;
    v.resize(len, value);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A buffer the allocator cannot give is an error naming its bytes, not an abort (the
    /// solver's settings limit keeps its buffers far smaller; this is the path left for a
    /// machine short of memory).
    #[test]
    fn a_buffer_that_cannot_be_allocated_is_an_error() {
        let len = usize::MAX / 8;
        match filled(len, 0.0f64) {
            Err(SolverError::Allocation { bytes }) => assert_eq!(bytes, usize::MAX - 7),
            other => panic!("{:?}", other.map(|v| v.len())),
        }
    }
}
