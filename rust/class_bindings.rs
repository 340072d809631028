//! The two stateful kernels exposed as Python classes: a static grid index over a cloud and the
//! background model, whose state lives on the Rust side between frames.
// (indices, distances) and CSR pairs of numpy arrays are the natural return types here.
#![allow(clippy::type_complexity)]

use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, finite_points_of, points_of, points_to_py, positive, unit_interval};
use crate::background::{BackgroundModel as CoreBackground, BackgroundParams, Matching};
use crate::grid::Grid;

/// A static grid index over an (N,3) cloud for nearest-within-radius and all-within-radius queries.
#[pyclass(module = "rptrack._core", frozen)]
struct PointGrid {
    grid: Grid,
}

#[pymethods]
impl PointGrid {
    #[new]
    #[pyo3(signature = (points, cell))]
    fn new(py: Python<'_>, points: PyReadonlyArray2<'_, f32>, cell: f32) -> PyResult<Self> {
        let cell = positive(cell, "grid cell size")?;
        let pts = finite_points_of(&points, "points")?;
        let grid = detached(py, || Grid::build(&pts, cell))?;
        Ok(PointGrid { grid })
    }

    fn __len__(&self) -> usize {
        self.grid.len()
    }

    /// For each query, the index of the nearest point closer than `radius` (-1 if none) and its distance
    /// (inf if none).
    fn nearest_within<'py>(
        &self,
        py: Python<'py>,
        queries: PyReadonlyArray2<'py, f32>,
        radius: f32,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f32>>)> {
        let radius = positive(radius, "radius")?;
        let q = finite_points_of(&queries, "queries")?;
        let (idx, dist): (Vec<i64>, Vec<f32>) = detached(py, || {
            q.iter()
                .map(|p| match self.grid.nearest_within(p, radius) {
                    Some((i, d)) => (i as i64, d),
                    None => (-1, f32::INFINITY),
                })
                .unzip()
        })?;
        Ok((idx.into_pyarray(py), dist.into_pyarray(py)))
    }

    /// All points within `radius` (inclusive) of each query, in CSR form: `indices[offsets[i]:offsets[i+1]]`
    /// are query i's neighbours, ascending.
    fn within<'py>(
        &self,
        py: Python<'py>,
        queries: PyReadonlyArray2<'py, f32>,
        radius: f32,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<i64>>)> {
        let radius = positive(radius, "radius")?;
        let q = finite_points_of(&queries, "queries")?;
        let (offsets, indices) = detached(py, || {
            let mut offsets = Vec::with_capacity(q.len() + 1);
            let mut indices = Vec::new();
            offsets.push(0i64);
            for p in q.iter() {
                indices.extend(self.grid.within(p, radius).into_iter().map(|i| i as i64));
                offsets.push(indices.len() as i64);
            }
            (offsets, indices)
        })?;
        Ok((offsets.into_pyarray(py), indices.into_pyarray(py)))
    }
}

/// The paper's background model (Algorithm 1, Equation 1); see `rust/background.rs` for its semantics.
/// `matching`: 'reference' (the reference code's order: the model at the frame's start first; `paper`)
/// or 'nearest' (the nearest of old and new points, Algorithm 1 read literally).
#[pyclass(module = "rptrack._core")]
struct BackgroundModel {
    inner: CoreBackground,
}

#[pymethods]
impl BackgroundModel {
    #[new]
    #[pyo3(signature = (corr_dist=0.2, threshold=0.5, fade_in=0.2, fade_out=0.1, initial_probability=0.6, matching="reference"))]
    fn new(
        corr_dist: f32,
        threshold: f32,
        fade_in: f32,
        fade_out: f32,
        initial_probability: f32,
        matching: &str,
    ) -> PyResult<Self> {
        let corr_dist = positive(corr_dist, "corr_dist")?;
        let threshold = unit_interval(threshold, "threshold")?;
        let initial_probability = unit_interval(initial_probability, "initial_probability")?;
        let matching = match matching {
            "reference" => Matching::Reference,
            "nearest" => Matching::Nearest,
            other => {
                return Err(PyValueError::new_err(format!(
                    "matching must be 'reference' or 'nearest', got {other:?}"
                )))
            }
        };
        for (v, what) in [(fade_in, "fade_in"), (fade_out, "fade_out")] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PyValueError::new_err(format!(
                    "{what} must be >= 0, got {v}"
                )));
            }
        }
        let params = BackgroundParams {
            corr_dist,
            threshold,
            fade_in,
            fade_out,
            initial_probability,
            matching,
        };
        Ok(BackgroundModel {
            inner: CoreBackground::new(params),
        })
    }

    /// Matches a frame and updates the model; returns the frame's foreground mask.
    fn process<'py>(
        &mut self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f32>,
        stamp: f64,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        if !stamp.is_finite() {
            return Err(PyValueError::new_err(format!(
                "stamp must be finite, got {stamp}"
            )));
        }
        let pts = finite_points_of(&points, "points")?;
        let inner = &mut self.inner;
        let fg = detached(py, || inner.process(&pts, stamp))?;
        Ok(fg.into_pyarray(py))
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The background points (M,3).
    fn points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        points_to_py(py, self.inner.points().to_vec())
    }

    /// θ of each background point (M,).
    fn probabilities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.inner.probabilities().to_vec().into_pyarray(py)
    }

    #[getter]
    fn last_stamp(&self) -> Option<f64> {
        self.inner.last_stamp()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }
}

/// Rigid transform of an (N,3) float32 cloud by a 4x4 float64 matrix: the arithmetic in float64, rounded
/// to float32 once at the end (a float32 rotation would add its own rounding to every point), non-finite
/// points passed through as they are. What a sensor's pose does to each of its messages; NumPy's float64
/// matmul of a 100k-point frame took 10-13 ms of a loaded machine's time per frame.
#[pyfunction]
fn transform_points<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    transform: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let t = transform.as_array();
    if t.shape() != [4, 4] || t.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(
            "transform must be a finite 4x4 matrix",
        ));
    }
    let m: [[f64; 4]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| t[[r, c]]));
    let pts = points_of(&points, "points")?;
    let out = detached(py, || {
        let one = |p: &[f32; 3]| -> [f32; 3] {
            let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
            std::array::from_fn(|r| (m[r][0] * x + m[r][1] * y + m[r][2] * z + m[r][3]) as f32)
        };
        if crate::par::parallel_streaming(pts.len()) {
            use rayon::prelude::*;
            crate::par::install(|| pts.par_iter().map(one).collect())
        } else {
            pts.iter().map(one).collect::<Vec<_>>()
        }
    })?;
    Ok(points_to_py(py, out))
}

/// Sets the number of threads the kernels called from this Python thread use (0: every core; 1: no
/// worker threads, the single-threaded path). Results do not depend on it.
#[pyfunction]
fn set_threads(n: i64) -> PyResult<()> {
    if n < 0 {
        return Err(PyValueError::new_err(format!(
            "threads must be >= 0 (0: every core), got {n}"
        )));
    }
    crate::par::set_threads(n as usize);
    Ok(())
}

/// The thread count of this Python thread's kernel calls, as set (0: every core).
#[pyfunction]
fn get_threads() -> usize {
    crate::par::threads_setting()
}

/// The number of threads a setting stands for on this machine (0: the number of cores).
#[pyfunction]
fn resolve_threads(n: usize) -> usize {
    crate::par::resolve(n)
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(set_threads, m)?)?;
    m.add_function(wrap_pyfunction!(transform_points, m)?)?;
    m.add_function(wrap_pyfunction!(get_threads, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_threads, m)?)?;
    m.add_class::<PointGrid>()?;
    m.add_class::<BackgroundModel>()?;
    Ok(())
}
