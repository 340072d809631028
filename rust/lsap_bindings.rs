//! `linear_sum_assignment` for Python: SciPy's interface and answers, without its import cost.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::detached;
use crate::lsap::{linear_sum_assignment as core_lsap, LsapError};

/// The least-cost assignment of the rows of a (R, C) float64 `cost` matrix to its columns: (row indices,
/// column indices), min(R, C) pairs sorted by row, as `scipy.optimize.linear_sum_assignment` gives them
/// (the same algorithm and tie-breaking). Infinite entries are forbidden pairs; a ValueError for NaN or
/// -inf entries, or when no complete assignment of finite cost exists.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn linear_sum_assignment<'py>(
    py: Python<'py>,
    cost: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>)> {
    let shape = cost.shape();
    let (nr, nc) = (shape[0], shape[1]);
    let flat: Vec<f64> = cost.as_array().iter().copied().collect();
    let pairs = detached(py, || core_lsap(&flat, nr, nc))?.map_err(|e| match e {
        LsapError::Invalid => {
            PyValueError::new_err("cost matrix contains invalid numeric entries (NaN or -inf)")
        }
        LsapError::Infeasible => PyValueError::new_err("cost matrix is infeasible"),
    })?;
    let rows: Vec<i64> = pairs.iter().map(|p| p.0 as i64).collect();
    let cols: Vec<i64> = pairs.iter().map(|p| p.1 as i64).collect();
    Ok((rows.into_pyarray(py), cols.into_pyarray(py)))
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(linear_sum_assignment, m)?)
}
