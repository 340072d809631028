//! The pyo3 layer of the flying-pixel filter (`flying_pixels`): argument checks, the GIL released
//! around the kernel, keep-masks back to Python.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, finite_points_of};
use crate::flying_pixels::{flying_pixels_grid, flying_pixels_rays, JumpParams};

/// The filter's thresholds, each checked: a NaN would compare false and keep every pixel.
fn params_of(
    max_incidence_deg: f32,
    noise_rel: f32,
    noise_abs: f32,
    noise_sigmas: f32,
    min_support: usize,
    passes: usize,
) -> PyResult<JumpParams> {
    if !(max_incidence_deg > 0.0 && max_incidence_deg < 90.0) {
        return Err(PyValueError::new_err(format!(
            "max_incidence must be an angle in degrees between 0 and 90, got {max_incidence_deg}"
        )));
    }
    for (what, v) in [("noise_rel", noise_rel), ("noise_abs", noise_abs)] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(PyValueError::new_err(format!(
                "{what} must be a non-negative number, got {v}"
            )));
        }
    }
    if !(noise_sigmas.is_finite() && noise_sigmas > 0.0) {
        return Err(PyValueError::new_err(format!(
            "noise_sigmas must be a positive number, got {noise_sigmas}"
        )));
    }
    if !(1..=8).contains(&min_support) {
        return Err(PyValueError::new_err(format!(
            "min_support must be 1 to 8 neighbours, got {min_support}"
        )));
    }
    if passes == 0 {
        return Err(PyValueError::new_err("passes must be at least 1"));
    }
    Ok(JumpParams {
        tan_incidence: max_incidence_deg.to_radians().tan(),
        noise_rel,
        noise_abs,
        sigmas: noise_sigmas,
        min_support,
        passes,
    })
}

fn origin_of(origin: [f64; 3]) -> PyResult<[f64; 3]> {
    if origin.iter().all(|v| v.is_finite()) {
        Ok(origin)
    } else {
        Err(PyValueError::new_err(format!(
            "origin must be finite, got {origin:?}"
        )))
    }
}

/// Keep-mask of an organised cloud: false for its flying pixels. ``pixels[i]`` is point ``i``'s row-major
/// index in the ``height`` x ``width`` image; ``origin`` the sensor's position in the points' frame.
#[pyfunction]
#[pyo3(signature = (points, pixels, width, height, origin, max_incidence, noise_rel, noise_abs, noise_sigmas,
                    min_support=3, passes=2))]
#[allow(clippy::too_many_arguments)]
fn flying_pixel_mask_grid<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    pixels: PyReadonlyArray1<'py, i64>,
    width: usize,
    height: usize,
    origin: [f64; 3],
    max_incidence: f32,
    noise_rel: f32,
    noise_abs: f32,
    noise_sigmas: f32,
    min_support: usize,
    passes: usize,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let params = params_of(
        max_incidence,
        noise_rel,
        noise_abs,
        noise_sigmas,
        min_support,
        passes,
    )?;
    let origin = origin_of(origin)?;
    let pts = finite_points_of(&points, "points")?;
    if pixels.len() != pts.len() {
        return Err(PyValueError::new_err(format!(
            "pixels has {} entries for {} points",
            pixels.len(),
            pts.len()
        )));
    }
    let px: Vec<usize> = pixels
        .as_array()
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            usize::try_from(v)
                .map_err(|_| PyValueError::new_err(format!("pixels[{i}] is negative ({v})")))
        })
        .collect::<PyResult<_>>()?;
    let flying = detached(py, || {
        flying_pixels_grid(&pts, &px, width, height, origin, &params)
    })?
    .map_err(PyValueError::new_err)?;
    let keep: Vec<bool> = flying.into_iter().map(|f| !f).collect();
    Ok(keep.into_pyarray(py))
}

/// Keep-mask of an unorganised cloud seen from ``origin``: false for the points that agree with none of
/// their ``neighbours`` nearest points in view direction (see the grid version).
#[pyfunction]
#[pyo3(signature = (points, origin, max_incidence, noise_rel, noise_abs, noise_sigmas, min_support=3,
                    passes=2, neighbours=8))]
#[allow(clippy::too_many_arguments)]
fn flying_pixel_mask_rays<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    origin: [f64; 3],
    max_incidence: f32,
    noise_rel: f32,
    noise_abs: f32,
    noise_sigmas: f32,
    min_support: usize,
    passes: usize,
    neighbours: usize,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let params = params_of(
        max_incidence,
        noise_rel,
        noise_abs,
        noise_sigmas,
        min_support,
        passes,
    )?;
    let origin = origin_of(origin)?;
    if !(2..=64).contains(&neighbours) {
        return Err(PyValueError::new_err(format!(
            "neighbours must be 2 to 64, got {neighbours}"
        )));
    }
    let pts = finite_points_of(&points, "points")?;
    let flying = detached(py, || flying_pixels_rays(&pts, origin, neighbours, &params))?;
    let keep: Vec<bool> = flying.into_iter().map(|f| !f).collect();
    Ok(keep.into_pyarray(py))
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(flying_pixel_mask_grid, m)?)?;
    m.add_function(wrap_pyfunction!(flying_pixel_mask_rays, m)?)?;
    Ok(())
}
