//! The pyo3 layer: argument checks, zero-copy array views, the GIL released around every kernel, and no
//! panic crossing into Python (a kernel panic becomes a RuntimeError; bad arguments a ValueError).
// Tuples of numpy arrays are the natural return type of these functions.
#![allow(clippy::type_complexity)]

use std::borrow::Cow;
use std::panic::{catch_unwind, AssertUnwindSafe};

use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::background::{BackgroundModel as CoreBackground, BackgroundParams};
use crate::cluster::{crop_box, grow_clusters as core_grow_clusters, grow_from_seed};
use crate::grid::{dist2, Grid, P3};
use crate::ground::{fit_plane_ransac as core_ransac, ground_keep_mask as core_keep_mask, Plane};
use crate::obb::{boxes_for_labels, yaw_box as core_yaw_box, BoxMethod, YawBox};
use crate::registration::{register as core_register, Method, RegistrationParams};
use crate::voxel::voxel_downsample_labeled as core_voxel;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

type BoxTuple = ([f32; 3], [f32; 3], f32, usize);

/// Runs a kernel with the GIL released, turning a panic into a Python RuntimeError.
pub(crate) fn detached<T, F>(py: Python<'_>, f: F) -> PyResult<T>
where
    F: FnOnce() -> T + Send,
    T: Send,
{
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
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

fn mask_of<'a>(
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

fn positive(value: f32, what: &str) -> PyResult<f32> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be a positive number, got {value}"
        )))
    }
}

/// Moves a Vec of points into an (N,3) numpy array without copying.
fn points_to_py<'py>(py: Python<'py>, pts: Vec<P3>) -> Bound<'py, PyArray2<f32>> {
    let n = pts.len();
    let mut pts = std::mem::ManuallyDrop::new(pts);
    // SAFETY: a Vec<[f32; 3]> is a Vec<f32> of three times the length and capacity, same allocation.
    let flat =
        unsafe { Vec::from_raw_parts(pts.as_mut_ptr() as *mut f32, n * 3, pts.capacity() * 3) };
    Array2::from_shape_vec((n, 3), flat)
        .expect("n*3 floats")
        .into_pyarray(py)
}

fn method_of(name: &str) -> PyResult<BoxMethod> {
    match name {
        "pca" => Ok(BoxMethod::Pca),
        "min_area" => Ok(BoxMethod::MinArea),
        other => Err(PyValueError::new_err(format!(
            "box method must be 'pca' or 'min_area', got {other:?}"
        ))),
    }
}

/// Per-voxel centroids of an (N,3) float32 cloud (PCL VoxelGrid semantics, first-seen order).
#[pyfunction]
fn voxel_downsample<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    leaf: f32,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let leaf = positive(leaf, "voxel size")?;
    let pts = points_of(&points, "points")?;
    let out = detached(py, || core_voxel(&pts, None, leaf).0)?;
    Ok(points_to_py(py, out))
}

/// Voxel centroids and, per voxel, whether any of its points is flagged.
#[pyfunction]
fn voxel_downsample_labeled<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    labels: PyReadonlyArray1<'py, bool>,
    leaf: f32,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<bool>>)> {
    let leaf = positive(leaf, "voxel size")?;
    let pts = points_of(&points, "points")?;
    let lab = mask_of(&labels, pts.len(), "labels")?;
    let (c, f) = detached(py, || core_voxel(&pts, Some(&lab), leaf))?;
    Ok((points_to_py(py, c), f.into_pyarray(py)))
}

/// RANSAC plane fit with least-squares refinement: ((nx, ny, nz), d, inliers) with n·p + d = 0, n_z >= 0,
/// or None when no plane can be fitted.
#[pyfunction]
#[pyo3(signature = (points, distance, iterations=200, seed=0))]
fn fit_plane_ransac(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f32>,
    distance: f32,
    iterations: usize,
    seed: u64,
) -> PyResult<Option<([f64; 3], f64, usize)>> {
    let distance = positive(distance, "RANSAC distance")? as f64;
    let pts = points_of(&points, "points")?;
    let plane = detached(py, || core_ransac(&pts, distance, iterations, seed))?;
    Ok(plane.map(|p| (p.normal, p.offset, p.inliers)))
}

/// The validated inputs of the two ground-removal bindings.
fn ground_args<'a>(
    points: &'a PyReadonlyArray2<'_, f32>,
    normal: [f64; 3],
    offset: f64,
    distance: f32,
) -> PyResult<(Cow<'a, [P3]>, Plane, f64)> {
    let distance = positive(distance, "removal distance")? as f64;
    let plane = Plane {
        normal,
        offset,
        inliers: 0,
    };
    Ok((points_of(points, "points")?, plane, distance))
}

/// Keep-mask of ground removal: False for points below `below_z` within `distance` of the plane.
#[pyfunction]
fn ground_keep_mask<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    normal: [f64; 3],
    offset: f64,
    below_z: f32,
    distance: f32,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let (pts, plane, distance) = ground_args(&points, normal, offset, distance)?;
    let mask = detached(py, || core_keep_mask(&pts, &plane, below_z, distance))?;
    Ok(mask.into_pyarray(py))
}

/// Ground removal in one pass: the points that `ground_keep_mask` keeps, as a new (M,3) array.
#[pyfunction]
fn remove_ground<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    normal: [f64; 3],
    offset: f64,
    below_z: f32,
    distance: f32,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (pts, plane, distance) = ground_args(&points, normal, offset, distance)?;
    let kept = detached(py, || {
        let keep = core_keep_mask(&pts, &plane, below_z, distance);
        pts.iter()
            .zip(keep)
            .filter(|(_, k)| *k)
            .map(|(p, _)| *p)
            .collect::<Vec<P3>>()
    })?;
    Ok(points_to_py(py, kept))
}

/// Keep-mask of radius outlier removal: points with at least `min_neighbors` others within `radius`.
#[pyfunction]
fn radius_outlier_mask<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    radius: f32,
    min_neighbors: usize,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let radius = positive(radius, "outlier radius")?;
    let pts = points_of(&points, "points")?;
    let keep = detached(py, || {
        crate::outliers::radius_outlier_mask(&pts, radius, min_neighbors)
    })?;
    Ok(keep.into_pyarray(py))
}

/// Foreground/background region growing: (labels int32 per point, valid, n_fg, n_total per cluster).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn grow_clusters<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    is_fg: PyReadonlyArray1<'py, bool>,
    radius: f32,
    min_fg_share: f32,
) -> PyResult<(
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray1<i32>>,
)> {
    let radius = positive(radius, "region-growing radius")?;
    let pts = points_of(&points, "points")?;
    let fg = mask_of(&is_fg, pts.len(), "foreground mask")?;
    let (labels, info) = detached(py, || core_grow_clusters(&pts, &fg, radius, min_fg_share))?;
    let valid: Vec<bool> = info.iter().map(|c| c.valid).collect();
    let n_fg: Vec<i32> = info.iter().map(|c| c.n_fg as i32).collect();
    let n_total: Vec<i32> = info.iter().map(|c| c.n_total as i32).collect();
    Ok((
        labels.into_pyarray(py),
        valid.into_pyarray(py),
        n_fg.into_pyarray(py),
        n_total.into_pyarray(py),
    ))
}

/// Yaw-only boxes of labelled clusters: (centers (K,3), dims (K,3), yaw (K,), centroids (K,3),
/// n_points (K,)); clusters without points get NaN boxes and 0 points.
#[pyfunction]
#[pyo3(signature = (points, labels, n_clusters, method="pca"))]
#[allow(clippy::type_complexity)]
fn cluster_boxes<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    labels: PyReadonlyArray1<'py, i32>,
    n_clusters: usize,
    method: &str,
) -> PyResult<(
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<i64>>,
)> {
    let method = method_of(method)?;
    let pts = points_of(&points, "points")?;
    if labels.len() != pts.len() {
        return Err(PyValueError::new_err(format!(
            "labels has {} entries for {} points",
            labels.len(),
            pts.len()
        )));
    }
    let lab: Cow<[i32]> = match labels.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(labels.as_array().iter().copied().collect()),
    };
    let (boxes, counts) = detached(py, || {
        let mut counts = vec![0i64; n_clusters];
        for &l in lab.iter() {
            if l >= 0 && (l as usize) < n_clusters {
                counts[l as usize] += 1;
            }
        }
        (boxes_for_labels(&pts, &lab, n_clusters, method), counts)
    })?;
    let nan = YawBox {
        center: [f32::NAN; 3],
        dims: [f32::NAN; 3],
        yaw: f32::NAN,
        centroid: [f32::NAN; 3],
    };
    let b: Vec<YawBox> = boxes.into_iter().map(|b| b.unwrap_or(nan)).collect();
    Ok((
        points_to_py(py, b.iter().map(|x| x.center).collect()),
        points_to_py(py, b.iter().map(|x| x.dims).collect()),
        Array1::from_vec(b.iter().map(|x| x.yaw).collect()).into_pyarray(py),
        points_to_py(py, b.iter().map(|x| x.centroid).collect()),
        counts.into_pyarray(py),
    ))
}

/// The yaw-only box of one cloud: (center, dims, yaw) or None when empty.
#[pyfunction]
#[pyo3(signature = (points, method="pca"))]
fn yaw_box(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f32>,
    method: &str,
) -> PyResult<Option<([f32; 3], [f32; 3], f32)>> {
    let method = method_of(method)?;
    let pts = points_of(&points, "points")?;
    let b = detached(py, || core_yaw_box(&pts, method))?;
    Ok(b.map(|b| (b.center, b.dims, b.yaw)))
}

/// Grows one cluster near a known box: the cloud is cropped to the box inflated by `margin` on every
/// side, optionally voxelised, the crop's point nearest `center` seeds a region grown with `radius`, and
/// the grown cluster's box is returned as (center, dims, yaw, n_points). The seed must lie closer than
/// `max_seed_dist` to the centre (its squared distance is compared when `squared_distance`, as the
/// reference's re-find step does). None when nothing qualifies.
///
/// Used by position refinement (full-resolution cloud, no voxel) and by re-finding a robot that has
/// faded into the background (voxelised crop).
#[pyfunction]
#[pyo3(signature = (points, center, dims, yaw, margin, radius, voxel=None, max_seed_dist=f32::INFINITY, squared_distance=false, method="pca"))]
#[allow(clippy::too_many_arguments)]
fn grow_near(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f32>,
    center: [f32; 3],
    dims: [f32; 3],
    yaw: f32,
    margin: f32,
    radius: f32,
    voxel: Option<f32>,
    max_seed_dist: f32,
    squared_distance: bool,
    method: &str,
) -> PyResult<Option<BoxTuple>> {
    let method = method_of(method)?;
    let radius = positive(radius, "region-growing radius")?;
    if let Some(v) = voxel {
        positive(v, "voxel size")?;
    }
    let pts = points_of(&points, "points")?;
    detached(py, || {
        let ext = [
            dims[0] + 2.0 * margin,
            dims[1] + 2.0 * margin,
            dims[2] + 2.0 * margin,
        ];
        let mut crop = crop_box(&pts, &center, &ext, yaw);
        if let Some(v) = voxel {
            crop = core_voxel(&crop, None, v).0;
        }
        let seed = crop
            .iter()
            .enumerate()
            .map(|(i, p)| (i, dist2(p, &center)))
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        let d = if squared_distance {
            seed.1
        } else {
            seed.1.sqrt()
        };
        if d.partial_cmp(&max_seed_dist) != Some(std::cmp::Ordering::Less) {
            return None;
        }
        let grid = Grid::build(&crop, radius);
        let members: Vec<P3> = grow_from_seed(&grid, seed.0, radius)
            .iter()
            .map(|&i| crop[i as usize])
            .collect();
        core_yaw_box(&members, method).map(|b| (b.center, b.dims, b.yaw, members.len()))
    })
}

/// Rigid registration of `source` onto `target` (GICP or point-to-plane ICP on voxelised clouds) from
/// the 4x4 `initial` guess: (4x4 transform with target ≈ T·source, iterations, converged, fitness, rmse),
/// or None when too few correspondences or a degenerate scene.
#[pyfunction]
#[pyo3(signature = (source, target, initial, voxel=0.05, max_correspondence=0.2, max_iterations=100, method="gicp"))]
#[allow(clippy::too_many_arguments)]
fn register<'py>(
    py: Python<'py>,
    source: PyReadonlyArray2<'py, f32>,
    target: PyReadonlyArray2<'py, f32>,
    initial: PyReadonlyArray2<'py, f64>,
    voxel: f32,
    max_correspondence: f32,
    max_iterations: usize,
    method: &str,
) -> PyResult<Option<(Bound<'py, PyArray2<f64>>, usize, bool, f64, f64)>> {
    let method = match method {
        "gicp" => Method::Gicp,
        "point_to_plane" => Method::PointToPlane,
        other => {
            return Err(PyValueError::new_err(format!(
                "registration method must be 'gicp' or 'point_to_plane', got {other:?}"
            )))
        }
    };
    let max_correspondence = positive(max_correspondence, "max_correspondence")?;
    if !(voxel.is_finite() && voxel >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "voxel must be >= 0, got {voxel}"
        )));
    }
    let init = initial.as_array();
    if init.shape() != [4, 4] || init.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(
            "initial must be a finite 4x4 transform",
        ));
    }
    let m = Matrix3::from_fn(|r, c| init[[r, c]]);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m));
    let initial = Isometry3::from_parts(
        Translation3::new(init[[0, 3]], init[[1, 3]], init[[2, 3]]),
        rotation,
    );
    let src = points_of(&source, "source")?;
    let tgt = points_of(&target, "target")?;
    let params = RegistrationParams {
        voxel,
        max_correspondence,
        max_iterations,
        normal_radius: (3.0 * voxel).max(0.1),
        method,
        ..RegistrationParams::default()
    };
    let res = detached(py, || core_register(&src, &tgt, &initial, &params))?;
    Ok(res.map(|r| {
        let h = r.transform.to_homogeneous();
        let t = Array2::from_shape_fn((4, 4), |(i, j)| h[(i, j)]);
        (
            t.into_pyarray(py),
            r.iterations,
            r.converged,
            r.fitness,
            r.rmse,
        )
    }))
}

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
        let pts = points_of(&points, "points")?;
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
        let q = points_of(&queries, "queries")?;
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
        let q = points_of(&queries, "queries")?;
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
#[pyclass(module = "rptrack._core")]
struct BackgroundModel {
    inner: CoreBackground,
}

#[pymethods]
impl BackgroundModel {
    #[new]
    #[pyo3(signature = (corr_dist=0.2, threshold=0.5, fade_in=0.2, fade_out=0.1, initial_probability=0.6))]
    fn new(
        corr_dist: f32,
        threshold: f32,
        fade_in: f32,
        fade_out: f32,
        initial_probability: f32,
    ) -> PyResult<Self> {
        let corr_dist = positive(corr_dist, "corr_dist")?;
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
        let pts = points_of(&points, "points")?;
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(voxel_downsample, m)?)?;
    m.add_function(wrap_pyfunction!(voxel_downsample_labeled, m)?)?;
    m.add_function(wrap_pyfunction!(fit_plane_ransac, m)?)?;
    m.add_function(wrap_pyfunction!(ground_keep_mask, m)?)?;
    m.add_function(wrap_pyfunction!(remove_ground, m)?)?;
    m.add_function(wrap_pyfunction!(radius_outlier_mask, m)?)?;
    m.add_function(wrap_pyfunction!(grow_clusters, m)?)?;
    m.add_function(wrap_pyfunction!(cluster_boxes, m)?)?;
    m.add_function(wrap_pyfunction!(yaw_box, m)?)?;
    m.add_function(wrap_pyfunction!(grow_near, m)?)?;
    m.add_function(wrap_pyfunction!(register, m)?)?;
    crate::raycast_bindings::add_to(m)?;
    m.add_class::<PointGrid>()?;
    m.add_class::<BackgroundModel>()?;
    Ok(())
}
