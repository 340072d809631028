//! `deskew` and `region_motion` for Python: motion compensation of an integrated cloud near moving robots,
//! and a moving object's velocity from its own points' times.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, finite_points_of, points_of, points_to_py};
use crate::deskew::{deskew as core_deskew, Mover};
use crate::own_motion::{region_motion as core_region_motion, Region};

/// One finite measurement time per point, as a vector.
fn times_of(times: &PyReadonlyArray1<'_, f32>, n: usize) -> PyResult<Vec<f32>> {
    let times = times.as_array();
    if times.len() != n {
        return Err(PyValueError::new_err(format!(
            "times has {} entries for {} points",
            times.len(),
            n
        )));
    }
    if times.iter().any(|t| !t.is_finite()) {
        return Err(PyValueError::new_err("times must be finite"));
    }
    Ok(times.iter().copied().collect())
}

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
    let times = times_of(&times, pts.len())?;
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
    let (out, n) = detached(py, || core_deskew(&pts, &times, &movers))?;
    Ok((points_to_py(py, out), n))
}

/// Per-region arrays of `region_motion`: counts, time means and standard deviations, mean points,
/// velocities and their standard errors.
type MotionArrays<'py> = (
    Bound<'py, PyArray1<u64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// The motion of the points of the (N,3) float32 cloud `points` inside each yaw-only box (`centers`,
/// `halves` (R,3) float64: centre and half extents; `yaws` (R,) float64): per box the number of points,
/// the mean and standard deviation of their `times` (N,) float32, their mean, the least-squares slope of
/// their coordinates against their times (velocity, m/s) and its standard error.
#[pyfunction]
fn region_motion<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    times: PyReadonlyArray1<'py, f32>,
    centers: PyReadonlyArray2<'py, f64>,
    halves: PyReadonlyArray2<'py, f64>,
    yaws: PyReadonlyArray1<'py, f64>,
) -> PyResult<MotionArrays<'py>> {
    let pts = finite_points_of(&points, "points")?;
    let times = times_of(&times, pts.len())?;
    let c = points_of(&centers, "centers")?;
    let h = points_of(&halves, "halves")?;
    let y = yaws.as_array();
    if h.len() != c.len() || y.len() != c.len() {
        return Err(PyValueError::new_err(format!(
            "centers, halves and yaws must have one row per region, got {}, {} and {}",
            c.len(),
            h.len(),
            y.len()
        )));
    }
    let regions: Vec<Region> = (0..c.len())
        .map(|i| Region {
            center: c[i],
            half: h[i],
            yaw: y[i],
        })
        .collect();
    if regions.iter().any(|r| {
        !r.yaw.is_finite()
            || r.center.iter().any(|x| !x.is_finite())
            || r.half.iter().any(|x| !(x.is_finite() && *x >= 0.0))
    }) {
        return Err(PyValueError::new_err(
            "centers, halves and yaws must be finite, halves not negative",
        ));
    }
    let out = detached(py, || core_region_motion(&pts, &times, &regions))?;
    let rows = |f: &dyn Fn(&crate::own_motion::Motion) -> [f64; 3]| {
        let flat: Vec<f64> = out.iter().flat_map(f).collect();
        numpy::ndarray::Array2::from_shape_vec((out.len(), 3), flat)
            .expect("three values per region")
            .into_pyarray(py)
    };
    Ok((
        out.iter()
            .map(|m| m.n as u64)
            .collect::<Vec<_>>()
            .into_pyarray(py),
        out.iter()
            .map(|m| m.t_mean)
            .collect::<Vec<_>>()
            .into_pyarray(py),
        out.iter()
            .map(|m| m.t_std)
            .collect::<Vec<_>>()
            .into_pyarray(py),
        rows(&|m| m.mean),
        rows(&|m| m.velocity),
        rows(&|m| m.velocity_std),
    ))
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(deskew, m)?)?;
    m.add_function(wrap_pyfunction!(region_motion, m)?)
}
