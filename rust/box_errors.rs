//! The tracker's box comparisons (paper Equations 2-5 with the reference's weights, as
//! `rptrack.tracking.errors` defines them) for every pair of two sets of boxes at once.
//!
//! The assignment compares each of a frame's clusters with each track, a fleet's robots each with
//! every cluster; in NumPy every such matrix was a dozen array operations of a few microseconds each on
//! a handful of boxes. The arithmetic here is the NumPy path's, operation for operation (dims clamped
//! and sorted descending, the ratio pairs' distance, the volume ratio, the centres' distance, summed in
//! the same order), so the two give the same bits; the Python side keeps NumPy for non-finite input.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::points_of;

type B3 = [f64; 3];

/// A box's dims clamped to at least `min_dim`, largest first.
#[inline]
fn sorted(d: &B3, min_dim: f64) -> B3 {
    let (mut a, mut b, mut c) = (d[0].max(min_dim), d[1].max(min_dim), d[2].max(min_dim));
    if a < b {
        std::mem::swap(&mut a, &mut b);
    }
    if b < c {
        std::mem::swap(&mut b, &mut c);
        if a < b {
            std::mem::swap(&mut a, &mut b);
        }
    }
    [a, b, c]
}

/// Equation 2: the distance of the two boxes' ratio pairs (X2/X1, X3/X1).
#[inline]
fn aspect(sa: &B3, sb: &B3) -> f64 {
    let d1 = sa[1] / sa[0] - sb[1] / sb[0];
    let d2 = sa[2] / sa[0] - sb[2] / sb[0];
    (d1 * d1 + d2 * d2).sqrt()
}

/// The reference's volume error |V_a / V_b - 1|.
#[inline]
fn volume(sa: &B3, sb: &B3) -> f64 {
    ((sa[0] * sa[1]) * sa[2] / ((sb[0] * sb[1]) * sb[2]) - 1.0).abs()
}

/// Equation 5's static error of box `a` against box (model) `b`: (3 E_a + |V_a/V_b - 1|) / 4.
pub fn static_error(sa: &B3, sb: &B3) -> f64 {
    (3.0 * aspect(sa, sb) + volume(sa, sb)) / 4.0
}

/// Equation 5's continuous error of box `a` against box `b` whose centres are `pa`, `pb`:
/// (3 E_a + |V_a/V_b - 1| + 3 E_d) / 7.
pub fn continuous_error(sa: &B3, pa: &B3, sb: &B3, pb: &B3) -> f64 {
    let (dx, dy, dz) = (pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]);
    let distance = ((dx * dx + dy * dy) + dz * dz).sqrt();
    (3.0 * aspect(sa, sb) + volume(sa, sb) + 3.0 * distance) / 7.0
}

/// The (N, M) matrix of `f` over every pair of the two sets, each box's dims sorted once.
fn matrix(
    dims_a: &[B3],
    dims_b: &[B3],
    min_dim: f64,
    f: impl Fn(usize, &B3, usize, &B3) -> f64,
) -> Array2<f64> {
    let sa: Vec<B3> = dims_a.iter().map(|d| sorted(d, min_dim)).collect();
    let sb: Vec<B3> = dims_b.iter().map(|d| sorted(d, min_dim)).collect();
    Array2::from_shape_fn((sa.len(), sb.len()), |(i, j)| f(i, &sa[i], j, &sb[j]))
}

fn finite_rows<'a>(
    a: &'a PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<std::borrow::Cow<'a, [B3]>> {
    let rows = points_of(a, what)?;
    if rows.iter().flatten().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!("{what} must be finite")));
    }
    Ok(rows)
}

/// (N, M) errors of the boxes `dims_a` ((N, 3) float64) against `dims_b` ((M, 3)): the continuous
/// error (Equation 5's E, reference weights) where both centres are given ((N, 3), (M, 3)), the static
/// error (E_s) without them; `min_dim` (> 0) clamps each side first. Finite input only; the same
/// values as `rptrack.tracking.errors` (`continuous_error` / `static_error`) broadcast over the pairs.
///
/// The GIL is held: a call is a few microseconds, less than handing the GIL to another thread and
/// waiting to get it back would cost.
#[pyfunction]
#[pyo3(signature = (dims_a, dims_b, min_dim, centers_a=None, centers_b=None))]
fn box_errors<'py>(
    py: Python<'py>,
    dims_a: PyReadonlyArray2<'py, f64>,
    dims_b: PyReadonlyArray2<'py, f64>,
    min_dim: f64,
    centers_a: Option<PyReadonlyArray2<'py, f64>>,
    centers_b: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if !(min_dim.is_finite() && min_dim > 0.0) {
        return Err(PyValueError::new_err(format!(
            "min_dim must be a positive number, got {min_dim}"
        )));
    }
    let (da, db) = (
        finite_rows(&dims_a, "dims_a")?,
        finite_rows(&dims_b, "dims_b")?,
    );
    let out = match (&centers_a, &centers_b) {
        (None, None) => matrix(&da, &db, min_dim, |_, sa, _, sb| static_error(sa, sb)),
        (Some(ca), Some(cb)) => {
            let (pa, pb) = (finite_rows(ca, "centers_a")?, finite_rows(cb, "centers_b")?);
            if pa.len() != da.len() || pb.len() != db.len() {
                return Err(PyValueError::new_err(
                    "each set of boxes needs one centre per box",
                ));
            }
            matrix(&da, &db, min_dim, |i, sa, j, sb| {
                continuous_error(sa, &pa[i], sb, &pb[j])
            })
        }
        _ => {
            return Err(PyValueError::new_err(
                "give the centres of both sets of boxes or of neither",
            ))
        }
    };
    Ok(out.into_pyarray(py))
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(box_errors, m)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equations_by_hand() {
        // A 2x1x1 box against a 1x1x1 cube: ratios (0.5, 0.5) against (1, 1), volume ratio 2.
        let (a, b) = (
            sorted(&[1.0, 2.0, 1.0], 0.05),
            sorted(&[1.0, 1.0, 1.0], 0.05),
        );
        assert_eq!(a, [2.0, 1.0, 1.0]);
        let e_a = (0.5f64 * 0.5 + 0.5 * 0.5).sqrt();
        assert!((static_error(&a, &b) - (3.0 * e_a + 1.0) / 4.0).abs() < 1e-15);
        let d = continuous_error(&a, &[0.0, 0.0, 0.0], &b, &[3.0, 4.0, 0.0]);
        assert!((d - (3.0 * e_a + 1.0 + 15.0) / 7.0).abs() < 1e-15);
        // A flat side is clamped: a 0-thick box is a min_dim-thick one.
        assert_eq!(sorted(&[0.0, 0.3, 0.2], 0.05), [0.3, 0.2, 0.05]);
    }
}
