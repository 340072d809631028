//! The pyo3 layer: argument checks (`args`), zero-copy array views, the GIL released around every
//! kernel, and no panic crossing into Python (a kernel panic becomes a RuntimeError; bad arguments a
//! ValueError). This module holds the stateless kernels; `class_bindings` the two classes and
//! `raycast_bindings` the simulator's ray caster.
// Tuples of numpy arrays are the natural return type of these functions.
#![allow(clippy::type_complexity)]

use std::borrow::Cow;

use numpy::ndarray::{Array1, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{
    detached, finite_points_of, finite_values, mask_of, points_to_py, positive, unit_interval,
};
use crate::cluster::{crop_box, grow_clusters as core_grow_clusters, Validity};
use crate::grid::{dist2, P3};
use crate::ground::{fit_plane_ransac as core_ransac, ground_keep_mask as core_keep_mask, Plane};
use crate::obb::{boxes_for_labels, yaw_box as core_yaw_box, BoxMethod, YawBox};
use crate::registration::{register as core_register, Method, RegistrationParams};
use crate::voxel::voxel_downsample_labeled as core_voxel;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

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
    let pts = finite_points_of(&points, "points")?;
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
    let pts = finite_points_of(&points, "points")?;
    let lab = mask_of(&labels, pts.len(), "labels")?;
    let (c, f) = detached(py, || core_voxel(&pts, Some(&lab), leaf))?;
    Ok((points_to_py(py, c), f.into_pyarray(py)))
}

/// Voxel centroids and each point's voxel (an index into them).
#[pyfunction]
fn voxel_downsample_slots<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    leaf: f32,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<u32>>)> {
    let leaf = positive(leaf, "voxel size")?;
    let pts = finite_points_of(&points, "points")?;
    let (c, s) = detached(py, || crate::voxel::voxel_downsample_slots(&pts, leaf))?;
    Ok((points_to_py(py, c), s.into_pyarray(py)))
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
    let pts = finite_points_of(&points, "points")?;
    let plane = detached(py, || core_ransac(&pts, distance, iterations, seed))?;
    Ok(plane.map(|p| (p.normal, p.offset, p.inliers)))
}

/// The validated inputs of the two ground-removal bindings.
fn ground_args<'a>(
    points: &'a PyReadonlyArray2<'_, f32>,
    normal: [f64; 3],
    offset: f64,
    below_z: f32,
    distance: f32,
) -> PyResult<(Cow<'a, [P3]>, Plane, f64)> {
    let distance = positive(distance, "removal distance")? as f64;
    if !(normal.iter().all(|v| v.is_finite()) && offset.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "plane normal and offset must be finite, got {normal:?}, {offset}"
        )));
    }
    if below_z.is_nan() {
        return Err(PyValueError::new_err("below_z must be a number, got NaN"));
    }
    let plane = Plane {
        normal,
        offset,
        inliers: 0,
    };
    Ok((finite_points_of(points, "points")?, plane, distance))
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
    let (pts, plane, distance) = ground_args(&points, normal, offset, below_z, distance)?;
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
    let (pts, plane, distance) = ground_args(&points, normal, offset, below_z, distance)?;
    let kept = detached(py, || {
        crate::ground::remove_ground(&pts, &plane, below_z, distance)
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
    let pts = finite_points_of(&points, "points")?;
    let keep = detached(py, || {
        crate::outliers::radius_outlier_mask(&pts, radius, min_neighbors)
    })?;
    Ok(keep.into_pyarray(py))
}

/// Foreground/background region growing: (labels int32 per point, valid, n_fg, n_total per cluster).
/// `validity`: 'early_stop' (reference: growing stops once the running foreground share drops below
/// `min_fg_share`) or 'component' (the whole connected component's share decides).
#[pyfunction]
#[pyo3(signature = (points, is_fg, radius, min_fg_share, validity="early_stop"))]
#[allow(clippy::type_complexity)]
fn grow_clusters<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    is_fg: PyReadonlyArray1<'py, bool>,
    radius: f32,
    min_fg_share: f32,
    validity: &str,
) -> PyResult<(
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray1<i32>>,
)> {
    let radius = positive(radius, "region-growing radius")?;
    let min_fg_share = unit_interval(min_fg_share, "min_fg_share")?;
    let validity = match validity {
        "early_stop" => Validity::EarlyStop,
        "component" => Validity::Component,
        other => {
            return Err(PyValueError::new_err(format!(
                "validity must be 'early_stop' or 'component', got {other:?}"
            )))
        }
    };
    let pts = finite_points_of(&points, "points")?;
    let fg = mask_of(&is_fg, pts.len(), "foreground mask")?;
    let (labels, info) = detached(py, || {
        core_grow_clusters(&pts, &fg, radius, min_fg_share, validity)
    })?;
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
/// n_points (K,)); clusters without points get NaN boxes and 0 points. Labels are cluster indices below
/// `n_clusters`, or negative for points in no cluster; `n_clusters` is at most the number of points.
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
    let pts = finite_points_of(&points, "points")?;
    if n_clusters > pts.len() {
        return Err(PyValueError::new_err(format!(
            "n_clusters ({n_clusters}) exceeds the number of points ({}): a cluster needs a point",
            pts.len()
        )));
    }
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
    if let Some((i, &l)) = lab
        .iter()
        .enumerate()
        .find(|&(_, &l)| l >= 0 && l as usize >= n_clusters)
    {
        return Err(PyValueError::new_err(format!(
            "labels[{i}] is {l}, not below n_clusters ({n_clusters})"
        )));
    }
    let (boxes, counts) = detached(py, || {
        let mut counts = vec![0i64; n_clusters];
        for &l in lab.iter().filter(|&&l| l >= 0) {
            counts[l as usize] += 1;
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
    let pts = finite_points_of(&points, "points")?;
    let b = detached(py, || core_yaw_box(&pts, method))?;
    Ok(b.map(|b| (b.center, b.dims, b.yaw)))
}

/// Grows one cluster near a known box: the cloud is cropped to the box inflated by `margin` on every
/// side, optionally voxelised, the crop's point nearest `center` seeds a region grown with `radius`, and
/// the grown cluster's box is returned as (center, dims, yaw, n_points). The seed must lie closer than
/// `max_seed_dist` to the centre (its squared distance is compared when `squared_distance`, as the
/// reference's re-find step does). None when nothing qualifies. With `with_points` the grown points
/// ((n,3) float32) come as a fifth element, for the model fit.
///
/// Used by position refinement (full-resolution cloud, no voxel) and by re-finding a robot that has
/// faded into the background (voxelised crop).
#[pyfunction]
#[pyo3(signature = (points, center, dims, yaw, margin, radius, voxel=None, max_seed_dist=f32::INFINITY, squared_distance=false, method="pca", with_points=false))]
#[allow(clippy::too_many_arguments)]
fn grow_near<'py>(
    py: Python<'py>,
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
    with_points: bool,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let method = method_of(method)?;
    let radius = positive(radius, "region-growing radius")?;
    if let Some(v) = voxel {
        positive(v, "voxel size")?;
    }
    let center = finite_values(center, "center")?;
    let dims = finite_values(dims, "dims")?;
    let [yaw] = finite_values([yaw], "yaw")?;
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "margin must be a finite number >= 0, got {margin}"
        )));
    }
    if max_seed_dist.is_nan() {
        return Err(PyValueError::new_err(
            "max_seed_dist must be a number, got NaN",
        ));
    }
    let pts = finite_points_of(&points, "points")?;
    let grown = detached(py, || {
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
        let members: Vec<P3> = crate::components::component_of(&crop, seed.0, radius)
            .iter()
            .map(|&i| crop[i as usize])
            .collect();
        core_yaw_box(&members, method).map(|b| (b, members))
    })?;
    let Some((b, members)) = grown else {
        return Ok(None);
    };
    let n = members.len();
    let found: Bound<'py, PyAny> = if with_points {
        (b.center, b.dims, b.yaw, n, points_to_py(py, members))
            .into_pyobject(py)?
            .into_any()
    } else {
        (b.center, b.dims, b.yaw, n).into_pyobject(py)?.into_any()
    };
    Ok(Some(found))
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
    let src = finite_points_of(&source, "source")?;
    let tgt = finite_points_of(&target, "target")?;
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(voxel_downsample, m)?)?;
    m.add_function(wrap_pyfunction!(voxel_downsample_labeled, m)?)?;
    m.add_function(wrap_pyfunction!(voxel_downsample_slots, m)?)?;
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
    crate::class_bindings::add_to(m)?;
    crate::flying_pixels_bindings::add_to(m)?;
    crate::split::add_to(m)?;
    crate::fit_bindings::add_to(m)?;
    crate::lsap_bindings::add_to(m)?;
    crate::box_errors::add_to(m)?;
    crate::mesh_bindings::add_to(m)?;
    crate::deskew_bindings::add_to(m)?;
    Ok(())
}
