//! `deskew` for Python: motion compensation of an integrated cloud near moving robots.

use numpy::{PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, finite_points_of, points_of, points_to_py};
use crate::deskew::{deskew as core_deskew, Mover};

/// The (N,3) float32 cloud `points` with each point that lies on a robot's path at its own time moved to
/// where it was at the cloud's stamp, and how many were moved. `times` (N,) float32: each point's
/// measurement time minus the stamp (s); `centers`, `velocities` (R,3) float64: each robot's predicted
/// centre at the stamp and its velocity; `radii` (R,) float64: how far from its path its points lie.
#[pyfunction]
fn deskew<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    times: PyReadonlyArray1<'py, f32>,
    centers: PyReadonlyArray2<'py, f64>,
    velocities: PyReadonlyArray2<'py, f64>,
    radii: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f32>>, usize)> {
    let pts = finite_points_of(&points, "points")?;
    let times = times.as_array();
    if times.len() != pts.len() {
        return Err(PyValueError::new_err(format!(
            "times has {} entries for {} points",
            times.len(),
            pts.len()
        )));
    }
    if times.iter().any(|t| !t.is_finite()) {
        return Err(PyValueError::new_err("times must be finite"));
    }
    let c = points_of(&centers, "centers")?;
    let v = points_of(&velocities, "velocities")?;
    let r = radii.as_array();
    if v.len() != c.len() || r.len() != c.len() {
        return Err(PyValueError::new_err(format!(
            "centers, velocities and radii must have one row per robot, got {}, {} and {}",
            c.len(),
            v.len(),
            r.len()
        )));
    }
    let movers: Vec<Mover> = (0..c.len())
        .map(|i| Mover {
            center: c[i],
            velocity: v[i],
            radius: r[i],
        })
        .collect();
    if movers.iter().any(|m| {
        !(m.radius.is_finite() && m.radius >= 0.0)
            || m.center.iter().chain(&m.velocity).any(|x| !x.is_finite())
    }) {
        return Err(PyValueError::new_err(
            "centers, velocities and radii must be finite, radii not negative",
        ));
    }
    let times: Vec<f32> = times.iter().copied().collect();
    let (out, n) = detached(py, || core_deskew(&pts, &times, &movers))?;
    Ok((points_to_py(py, out), n))
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(deskew, m)?)
}
