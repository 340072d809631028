//! `fit_pose`: the model fit (`fit`) for Python, one call per robot and frame, with the GIL released.
// A tuple of the pose, its covariance and the fit's figures is the natural return type.
#![allow(clippy::type_complexity)]

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, finite_points_of, points_of};
use crate::fit::{fit_pose as core_fit, FitOptions, FitResult};
use crate::mesh_bindings::Mesh;
use crate::surfaces::{BoxSurface, CylinderSurface, MeshFitSurface, V3};

fn finite_in(values: &[f64], what: &str) -> PyResult<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be finite numbers, got {values:?}"
        )))
    }
}

fn at_least(value: f64, low: f64, what: &str) -> PyResult<f64> {
    if value >= low && value.is_finite() {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be a finite number >= {low}, got {value}"
        )))
    }
}

/// One fit's answer as Python gets it: (pose, covariance, rms, normalised rms, skew, inliers, iterations,
/// converged, cost).
type FitAnswer<'py> = (
    Bound<'py, numpy::PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    f64,
    f64,
    f64,
    usize,
    usize,
    bool,
    f64,
);

fn answer<'py>(py: Python<'py>, r: crate::fit::FitResult) -> FitAnswer<'py> {
    let cov = Array2::from_shape_fn((4, 4), |(i, k)| r.covariance[i][k]);
    (
        r.pose.to_vec().into_pyarray(py),
        cov.into_pyarray(py),
        r.rms,
        r.normalized_rms,
        r.skew,
        r.inliers,
        r.iterations,
        r.converged,
        r.cost,
    )
}

/// The surface a fit is made to, of one of the three kinds: [`FitSurface::fit`] runs the fit compiled for
/// that kind ([`crate::fit::fit_pose`] is generic over the surface).
enum FitSurface<'a> {
    Box(BoxSurface),
    Cylinder(CylinderSurface),
    Mesh(MeshFitSurface<'a>),
}

impl FitSurface<'_> {
    fn fit(
        &self,
        points: &[crate::grid::P3],
        start: [f64; 4],
        views: &[V3],
        o: &FitOptions,
    ) -> Option<FitResult> {
        match self {
            FitSurface::Box(s) => core_fit(points, s, start, views, o),
            FitSurface::Cylinder(s) => core_fit(points, s, start, views, o),
            FitSurface::Mesh(s) => core_fit(points, s, start, views, o),
        }
    }
}

/// The arguments both bindings share, checked, and `run` on them with the GIL released.
#[allow(clippy::too_many_arguments)]
fn with_fit<'py, R: Send>(
    py: Python<'py>,
    points: &PyReadonlyArray2<'py, f32>,
    shape: &str,
    dims: [f64; 3],
    viewpoints: &PyReadonlyArray2<'py, f64>,
    options: FitOptions,
    mesh: Option<&PyRef<'py, Mesh>>,
    run: impl FnOnce(&[crate::grid::P3], &FitSurface, &[V3], &FitOptions) -> R + Send,
) -> PyResult<R> {
    finite_in(&dims, "dims")?;
    if dims.iter().any(|&d| d <= 0.0) {
        return Err(PyValueError::new_err(format!(
            "dims must be positive, got {dims:?}"
        )));
    }
    if options.noise_rel + options.noise_abs <= 0.0 {
        return Err(PyValueError::new_err(
            "noise_rel + noise_abs must be positive (a point's noise weights its residual)",
        ));
    }
    let views = points_of(viewpoints, "viewpoints")?;
    let views: Vec<V3> = views.iter().map(|v| V3::new(v[0], v[1], v[2])).collect();
    finite_in(
        views
            .iter()
            .flat_map(|v| v.iter())
            .copied()
            .collect::<Vec<_>>()
            .as_slice(),
        "viewpoints",
    )?;
    let pts = finite_points_of(points, "points")?;
    let surface = match (shape, mesh) {
        ("mesh", Some(m)) => FitSurface::Mesh(MeshFitSurface {
            mesh: m.surface(),
            reach: crate::fit::max_cutoff(&pts, &views, &options),
        }),
        ("mesh", None) => {
            return Err(PyValueError::new_err(
                "shape 'mesh' needs its mesh (rptrack._core.Mesh)",
            ))
        }
        (_, Some(_)) => {
            return Err(PyValueError::new_err(format!(
                "a mesh was given with shape {shape:?}: use shape 'mesh'"
            )))
        }
        (shape, None) => match shape {
            "box" => FitSurface::Box(BoxSurface {
                half: [0.5 * dims[0], 0.5 * dims[1], 0.5 * dims[2]],
            }),
            "cylinder" => FitSurface::Cylinder(CylinderSurface {
                radius: 0.25 * (dims[0] + dims[1]),
                half_height: 0.5 * dims[2],
            }),
            other => {
                return Err(PyValueError::new_err(format!(
                    "shape must be 'box', 'cylinder' or 'mesh', got {other:?}"
                )))
            }
        },
    };
    detached(py, || run(&pts, &surface, &views, &options))
}

#[allow(clippy::too_many_arguments)]
fn options_of(
    free: (bool, bool, bool, bool),
    noise_rel: f64,
    noise_abs: f64,
    huber: f64,
    cutoff_sigmas: f64,
    min_cutoff: f64,
    prior_position: f64,
    prior_yaw: f64,
    max_iterations: usize,
) -> PyResult<FitOptions> {
    Ok(FitOptions {
        free: [free.0, free.1, free.2, free.3],
        noise_rel: at_least(noise_rel, 0.0, "noise_rel")?,
        noise_abs: at_least(noise_abs, 0.0, "noise_abs")?,
        huber: at_least(huber, 1e-6, "huber")?,
        cutoff_sigmas: at_least(cutoff_sigmas, 1e-6, "cutoff_sigmas")?,
        min_cutoff: at_least(min_cutoff, 0.0, "min_cutoff")?,
        prior_position: at_least(prior_position, 1e-9, "prior_position")?,
        prior_yaw: at_least(prior_yaw, 1e-9, "prior_yaw")?,
        max_iterations,
    })
}

/// Fits the robot's surface to its `points` ((N,3) float32, world frame) from the starting pose
/// `start` = (x, y, z, yaw) of its bounding box's centre: `shape` "box" (extents `dims` along the body's
/// x, y, z), "cylinder" (diameter the mean of dims[0] and dims[1], height dims[2]) or "mesh" (`mesh`, in
/// the frame of its bounding box's centre). `free` says which of
/// (x, y, z, yaw) are fitted; `viewpoints` ((K,3) float64, possibly empty: the origin) decide which parts
/// of the surface can have been seen. Returns (pose (4,), covariance (4,4), rms (m), rms in noise widths,
/// skew (mean residual over rms), inliers, iterations, converged, cost: the points' robust cost), or None
/// when no point lies near a seen part at the start.
#[pyfunction]
#[pyo3(signature = (points, shape, dims, start, viewpoints, free=(true, true, false, true), noise_rel=0.005,
                    noise_abs=0.005, huber=1.345, cutoff_sigmas=4.0, min_cutoff=0.02, prior_position=0.1,
                    prior_yaw=0.3, max_iterations=30, mesh=None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_pose<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    shape: &str,
    dims: [f64; 3],
    start: [f64; 4],
    viewpoints: PyReadonlyArray2<'py, f64>,
    free: (bool, bool, bool, bool),
    noise_rel: f64,
    noise_abs: f64,
    huber: f64,
    cutoff_sigmas: f64,
    min_cutoff: f64,
    prior_position: f64,
    prior_yaw: f64,
    max_iterations: usize,
    mesh: Option<PyRef<'py, Mesh>>,
) -> PyResult<Option<FitAnswer<'py>>> {
    finite_in(&start, "start")?;
    let options = options_of(
        free,
        noise_rel,
        noise_abs,
        huber,
        cutoff_sigmas,
        min_cutoff,
        prior_position,
        prior_yaw,
        max_iterations,
    )?;
    let result = with_fit(
        py,
        &points,
        shape,
        dims,
        &viewpoints,
        options,
        mesh.as_ref(),
        |pts, surface, views, options| surface.fit(pts, start, views, options),
    )?;
    Ok(result.map(|r| answer(py, r)))
}

/// :func:`fit_pose` from each of `starts`, the starts fitted in parallel (`set_threads`): one answer (or
/// None) per start, each the same as :func:`fit_pose` from that start gives, whatever the threads.
#[pyfunction]
#[pyo3(signature = (points, shape, dims, starts, viewpoints, free=(true, true, false, true), noise_rel=0.005,
                    noise_abs=0.005, huber=1.345, cutoff_sigmas=4.0, min_cutoff=0.02, prior_position=0.1,
                    prior_yaw=0.3, max_iterations=30, mesh=None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_poses<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    shape: &str,
    dims: [f64; 3],
    starts: Vec<[f64; 4]>,
    viewpoints: PyReadonlyArray2<'py, f64>,
    free: (bool, bool, bool, bool),
    noise_rel: f64,
    noise_abs: f64,
    huber: f64,
    cutoff_sigmas: f64,
    min_cutoff: f64,
    prior_position: f64,
    prior_yaw: f64,
    max_iterations: usize,
    mesh: Option<PyRef<'py, Mesh>>,
) -> PyResult<Vec<Option<FitAnswer<'py>>>> {
    for start in &starts {
        finite_in(start, "start")?;
    }
    let options = options_of(
        free,
        noise_rel,
        noise_abs,
        huber,
        cutoff_sigmas,
        min_cutoff,
        prior_position,
        prior_yaw,
        max_iterations,
    )?;
    let results = with_fit(
        py,
        &points,
        shape,
        dims,
        &viewpoints,
        options,
        mesh.as_ref(),
        |pts, surface, views, options| {
            let one = |start: &[f64; 4]| surface.fit(pts, *start, views, options);
            if crate::par::workers() > 1 && starts.len() > 1 {
                use rayon::prelude::*;
                crate::par::install(|| starts.par_iter().map(one).collect::<Vec<_>>())
            } else {
                starts.iter().map(one).collect()
            }
        },
    )?;
    Ok(results
        .into_iter()
        .map(|r| r.map(|r| answer(py, r)))
        .collect())
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(fit_pose, m)?)?;
    m.add_function(wrap_pyfunction!(fit_poses, m)?)
}
