//! Argument checks and array conversions shared by the binding modules.
//!
//! Arguments are checked against the data before a kernel runs, because a kernel runs with the GIL
//! released and cannot be interrupted: coordinates must be finite (a NaN point matches nothing and
//! silently drops out of every result), shares, probabilities and margins must be numbers in their range
//! (a NaN compares false and turns every test into "keep"), and sizes must fit the data (a cluster count
//! far beyond the points would allocate without bound and abort the interpreter).

use std::borrow::Cow;
use std::panic::{catch_unwind, AssertUnwindSafe};

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::grid::P3;

/// Runs a kernel with the GIL released, with the calling thread's thread count (`par`), turning a
/// panic into a Python RuntimeError.
pub(crate) fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> T + Send,
    T: Send,
{
    // The thread count is the calling thread's setting; read it here, before the kernel enters a pool.
    let threads = crate::par::threads_setting();
    py.detach(|| catch_unwind(AssertUnwindSafe(|| crate::par::run_with(threads, f))))
        .map_err(|e| {
            let msg = e
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| e.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            PyRuntimeError::new_err(format!("rptrack native kernel failed: {msg}"))
        })
}

/// A view of an (N,3) float array as rows of three: borrowed when C-contiguous, copied once otherwise.
pub(crate) fn points_of<'a, T: numpy::Element + Copy>(
    a: &'a PyReadonlyArray2<'_, T>,
    what: &str,
) -> PyResult<Cow<'a, [[T; 3]]>> {
    let shape = a.shape();
    if shape[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "{what} must be an (N, 3) {} array, got shape ({}, {})",
            std::any::type_name::<T>().replace("f", "float"),
            shape[0],
            shape[1]
        )));
    }
    // as_slice also accepts Fortran order, whose memory is not row-major: only C order is borrowed.
    match a.as_slice().ok().filter(|_| a.is_c_contiguous()) {
        Some(flat) => {
            // SAFETY: [T; 3] has the size of three T and the alignment of T; the slice holds N*3 values.
            let pts = unsafe {
                std::slice::from_raw_parts(flat.as_ptr() as *const [T; 3], flat.len() / 3)
            };
            Ok(Cow::Borrowed(pts))
        }
        None => Ok(Cow::Owned(
            a.as_array()
                .rows()
                .into_iter()
                .map(|r| [r[0], r[1], r[2]])
                .collect(),
        )),
    }
}

/// The first row with a NaN or infinite coordinate, if any. Values are checked in chunks by an integer
/// test on their bits (exponent all ones) OR-ed together, which vectorises; the row itself is looked for
/// only in a chunk that failed. About 0.05 ms per 100k rows, near the speed of reading them.
fn first_non_finite(pts: &[P3]) -> Option<usize> {
    const CHUNK: usize = 256;
    let bad = |v: &f32| ((v.to_bits() & 0x7fff_ffff) as i32 > 0x7f7f_ffff) as u32;
    pts.chunks(CHUNK).enumerate().find_map(|(k, chunk)| {
        if chunk
            .as_flattened()
            .iter()
            .fold(0u32, |acc, v| acc | bad(v))
            == 0
        {
            None
        } else {
            chunk
                .iter()
                .position(|p| p.iter().any(|v| !v.is_finite()))
                .map(|i| k * CHUNK + i)
        }
    })
}

/// [`points_of`] for kernels that need finite coordinates: a ValueError naming the argument and the row
/// otherwise (the tracker drops such rows before any kernel sees them).
pub(crate) fn finite_points_of<'a>(
    a: &'a PyReadonlyArray2<'_, f32>,
    what: &str,
) -> PyResult<Cow<'a, [P3]>> {
    let pts = points_of(a, what)?;
    match first_non_finite(&pts) {
        None => Ok(pts),
        Some(i) => Err(PyValueError::new_err(format!(
            "{what} must have finite coordinates, row {i} is ({}, {}, {}); drop NaN/inf rows first",
            pts[i][0], pts[i][1], pts[i][2]
        ))),
    }
}

pub(crate) fn mask_of<'a>(
    a: &'a PyReadonlyArray1<'_, bool>,
    n: usize,
    what: &str,
) -> PyResult<Cow<'a, [bool]>> {
    if a.len() != n {
        return Err(PyValueError::new_err(format!(
            "{what} has {} entries for {n} points",
            a.len()
        )));
    }
    Ok(match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    })
}

/// A number in [0, 1] (a share or a probability); NaN is refused.
pub(crate) fn unit_interval(value: f32, what: &str) -> PyResult<f32> {
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be a number in [0, 1], got {value}"
        )))
    }
}

pub(crate) fn finite_values<const N: usize>(values: [f32; N], what: &str) -> PyResult<[f32; N]> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(values)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be finite, got {values:?}"
        )))
    }
}

pub(crate) fn positive(value: f32, what: &str) -> PyResult<f32> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be a positive number, got {value}"
        )))
    }
}

/// Moves a Vec of points into an (N,3) numpy array without copying.
pub(crate) fn points_to_py<'py>(py: Python<'py>, pts: Vec<P3>) -> Bound<'py, PyArray2<f32>> {
    let n = pts.len();
    let mut pts = std::mem::ManuallyDrop::new(pts);
    // SAFETY: a Vec<[f32; 3]> is a Vec<f32> of three times the length and capacity, same allocation.
    let flat =
        unsafe { Vec::from_raw_parts(pts.as_mut_ptr() as *mut f32, n * 3, pts.capacity() * 3) };
    Array2::from_shape_vec((n, 3), flat)
        .expect("n*3 floats")
        .into_pyarray(py)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_rows_are_found_in_any_chunk_and_finite_extremes_pass() {
        let mut pts = vec![[f32::MAX, -f32::MAX, f32::MIN_POSITIVE / 2.0]; 1000];
        assert_eq!(first_non_finite(&pts), None);
        for (row, col, v) in [
            (0, 0, f32::NAN),
            (255, 2, f32::INFINITY),
            (256, 1, f32::NEG_INFINITY),
            (999, 2, -f32::NAN),
        ] {
            let keep = pts[row];
            pts[row][col] = v;
            assert_eq!(first_non_finite(&pts), Some(row), "{v} at {row}");
            pts[row] = keep;
        }
        assert_eq!(first_non_finite(&[]), None);
    }
}
