//! Slice ↔ array helpers used by the generated [`crate::Model`] impls.

use crate::model::{DimensionError, check_len};

/// Views a slice as a fixed-size array, or says which argument had the wrong length.
#[inline]
pub fn as_array<'a, const N: usize>(
    argument: &'static str,
    s: &'a [f64],
) -> Result<&'a [f64; N], DimensionError> {
    s.try_into().map_err(|_| DimensionError {
        argument,
        expected: N,
        got: s.len(),
    })
}

/// Mutable version of [`as_array`].
#[inline]
pub fn as_array_mut<'a, const N: usize>(
    argument: &'static str,
    s: &'a mut [f64],
) -> Result<&'a mut [f64; N], DimensionError> {
    let got = s.len();
    s.try_into().map_err(|_| DimensionError {
        argument,
        expected: N,
        got,
    })
}

/// Copies a fixed-size matrix into a row-major slice of length N·N
/// (checked by the caller with [`check_len`]).
#[inline]
pub fn write_matrix<const N: usize>(m: &[[f64; N]; N], out: &mut [f64]) {
    for (o, v) in out.iter_mut().zip(m.iter().flatten()) {
        *o = *v;
    }
    let _ = check_len;
}
