//! The pyo3 layer of [`crate::raycast`]: `rptrack._core.raycast_nearest`.
//!
//! Shapes travel as three arrays: `params` (K, 8) float64, `kinds` (K,) int32 and `ids` (K,) int32. Row k
//! is one primitive; its kind code picks what the columns mean (unused columns are ignored):
//!
//! | code | kind     | columns                                         |
//! |------|----------|-------------------------------------------------|
//! | 0    | plane    | px py pz nx ny nz - -                           |
//! | 1    | box      | cx cy cz size_x size_y size_z cos(yaw) sin(yaw) |
//! | 2    | cylinder | cx cy cz radius height - - -                    |
//! | 3    | sphere   | cx cy cz radius - - - -                         |
//! | 4    | frustum  | cx cy cz r_bottom r_top height - -              |
//! | 5    | capsule  | p0x p0y p0z p1x p1y p1z radius -                |
//!
//! A box carries the cosine and sine of its yaw rather than the angle, so that it is rotated with the very
//! numbers NumPy uses (`cos = 1, sin = 0`: not rotated). `ids[k]` is what a ray hitting row k reports: the
//! rows of a compound object share one id.
#![allow(clippy::type_complexity)]

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, points_of};
use crate::raycast::{nearest_hits, Primitive, Shape};

/// Columns of the shape description array.
pub const PARAMS: usize = 8;

/// Decodes one row of the description array.
pub fn primitive_of(kind: i32, p: &[f64]) -> Result<Primitive, String> {
    let v = |i: usize| [p[i], p[i + 1], p[i + 2]];
    Ok(match kind {
        0 => Primitive::Plane {
            point: v(0),
            normal: v(3),
        },
        1 => Primitive::Box {
            center: v(0),
            size: v(3),
            cos: p[6],
            sin: p[7],
        },
        2 => Primitive::Cylinder {
            center: v(0),
            radius: p[3],
            height: p[4],
        },
        3 => Primitive::Sphere {
            center: v(0),
            radius: p[3],
        },
        4 => Primitive::Frustum {
            center: v(0),
            r_bottom: p[3],
            r_top: p[4],
            height: p[5],
        },
        5 => Primitive::Capsule {
            p0: v(0),
            p1: v(3),
            radius: p[6],
        },
        other => return Err(format!("unknown shape kind code {other} (0 to 5)")),
    })
}

/// Nearest hit of each ray over the described shapes: `(dist (N,) float64, ids (N,) int32)`, with
/// `inf` and -1 where a ray hits nothing. `origins` is (1, 3) (one sensor centre) or (N, 3); `dirs` is
/// (N, 3), unit length. See the module docs for `params`, `kinds` and `ids`.
#[pyfunction]
pub fn raycast_nearest<'py>(
    py: Python<'py>,
    origins: PyReadonlyArray2<'py, f64>,
    dirs: PyReadonlyArray2<'py, f64>,
    params: PyReadonlyArray2<'py, f64>,
    kinds: PyReadonlyArray1<'py, i32>,
    ids: PyReadonlyArray1<'py, i32>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i32>>)> {
    let o = points_of(&origins, "origins")?;
    let d = points_of(&dirs, "dirs")?;
    if o.len() != 1 && o.len() != d.len() {
        return Err(PyValueError::new_err(format!(
            "origins must have 1 or {} rows (one per ray), got {}",
            d.len(),
            o.len()
        )));
    }
    let pshape = params.shape();
    let k = pshape[0];
    if pshape[1] != PARAMS {
        return Err(PyValueError::new_err(format!(
            "shape params must be a (K, {PARAMS}) float64 array, got shape ({k}, {})",
            pshape[1]
        )));
    }
    if kinds.len() != k || ids.len() != k {
        return Err(PyValueError::new_err(format!(
            "{k} shape rows but {} kind codes and {} ids",
            kinds.len(),
            ids.len()
        )));
    }
    let p = params.as_array();
    let kinds = kinds.as_array();
    let idv = ids.as_array();
    let mut shapes = Vec::with_capacity(k);
    for row in 0..k {
        let vals: Vec<f64> = p.row(row).iter().copied().collect();
        let prim = primitive_of(kinds[row], &vals)
            .map_err(|e| PyValueError::new_err(format!("shape row {row}: {e}")))?;
        shapes.push(Shape { prim, id: idv[row] });
    }
    let (dist, hit_ids) = detached(py, || nearest_hits(&shapes, &o, &d))?;
    Ok((
        Array1::from_vec(dist).into_pyarray(py),
        Array1::from_vec(hit_ids).into_pyarray(py),
    ))
}

/// Registers this module's functions on `rptrack._core`.
pub fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(raycast_nearest, m)?)
}
