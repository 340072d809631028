//! The pyo3 layer of [`crate::mesh`]: `rptrack._core.Mesh`, a robot's surface built once from numpy
//! arrays and queried for nearest points. Other kernels (the model fit) take the class and reach its
//! [`MeshSurface`] through [`Mesh::surface`].
// A tuple of numpy arrays is the natural return type of `closest`.
#![allow(clippy::type_complexity)]

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, points_of};
use crate::mesh::{MeshSurface, V3};

/// A triangle mesh with a tree for nearest-point queries (see `rust/mesh.rs`).
#[pyclass(module = "rptrack._core", frozen)]
pub struct Mesh {
    surface: MeshSurface,
}

impl Mesh {
    /// The mesh, for kernels in other modules.
    pub fn surface(&self) -> &MeshSurface {
        &self.surface
    }
}

/// Rows of an (N, 3) float64 array, all finite, or a ValueError naming the argument and the first bad row.
pub fn finite_rows_f64(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<V3>> {
    let rows = points_of(a, what)?;
    if let Some(i) = rows.iter().position(|r| !r.iter().all(|x| x.is_finite())) {
        let r = rows[i];
        return Err(PyValueError::new_err(format!(
            "{what} must have finite coordinates, row {i} is ({}, {}, {})",
            r[0], r[1], r[2]
        )));
    }
    Ok(rows.into_owned())
}

/// Rows of a (T, 3) array of any integer type; a ValueError for another type or shape, or a negative
/// index or one beyond uint32.
fn index_rows(a: &Bound<'_, PyAny>) -> PyResult<Vec<[u32; 3]>> {
    fn convert<T: numpy::Element + Copy + TryInto<u32>>(
        a: &Bound<'_, PyAny>,
    ) -> Option<PyResult<Vec<[u32; 3]>>> {
        let arr: PyReadonlyArray2<'_, T> = a.extract().ok()?;
        Some(points_of(&arr, "triangles").and_then(|rows| {
            rows.iter()
                .enumerate()
                .map(|(k, r)| {
                    let mut out = [0u32; 3];
                    for (o, &x) in out.iter_mut().zip(r) {
                        *o = x.try_into().map_err(|_| {
                            PyValueError::new_err(format!(
                                "triangles: row {k} has an index that is negative or past 2^32 - 1"
                            ))
                        })?;
                    }
                    Ok(out)
                })
                .collect()
        }))
    }
    convert::<u32>(a)
        .or_else(|| convert::<i64>(a))
        .or_else(|| convert::<i32>(a))
        .or_else(|| convert::<u64>(a))
        .or_else(|| convert::<u16>(a))
        .or_else(|| convert::<i16>(a))
        .or_else(|| convert::<u8>(a))
        .or_else(|| convert::<i8>(a))
        .unwrap_or_else(|| {
            Err(PyValueError::new_err(describe_bad(
                a,
                "triangles",
                "integer",
            )))
        })
}

fn describe_bad(a: &Bound<'_, PyAny>, what: &str, kind: &str) -> String {
    match a.cast::<PyUntypedArray>() {
        Ok(arr) => format!(
            "{what} must be a ({}, 3) {kind} array, got a {}-d {} array",
            if what == "triangles" { "T" } else { "V" },
            arr.ndim(),
            arr.dtype()
        ),
        Err(_) => format!(
            "{what} must be a numpy array, got {}",
            a.get_type()
                .name()
                .map_or("an unknown type".into(), |n| n.to_string())
        ),
    }
}

fn rows_to_py<'py>(py: Python<'py>, rows: Vec<V3>) -> Bound<'py, PyArray2<f64>> {
    let n = rows.len();
    Array2::from_shape_vec((n, 3), rows.into_iter().flatten().collect())
        .expect("n*3 values")
        .into_pyarray(py)
}

#[pymethods]
impl Mesh {
    /// Validates `vertices` (V, 3) float64 and `triangles` (T, 3) integer indices into them and builds the
    /// search tree (with the GIL released). Winding: counter-clockwise seen from outside; closed shells
    /// are made outward whatever the winding (see `normals`).
    #[new]
    fn new(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        triangles: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let v: PyReadonlyArray2<'_, f64> = vertices
            .extract()
            .map_err(|_| PyValueError::new_err(describe_bad(vertices, "vertices", "float64")))?;
        let v = finite_rows_f64(&v, "vertices")?;
        let t = index_rows(triangles)?;
        let surface = detached(py, || MeshSurface::new(v, t))?
            .map_err(|e| PyValueError::new_err(format!("mesh: {e}")))?;
        Ok(Mesh { surface })
    }

    /// The nearest surface point of each query (N, 3) float64: `(points (N, 3), normals (N, 3),
    /// distances (N,))`, the normals those of the triangles the points lie on (unit, outward).
    fn closest<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let q = finite_rows_f64(&points, "points")?;
        let found = detached(py, || self.surface.closest_many(&q))?;
        let pts = found.iter().map(|c| c.point).collect();
        let nrm = found.iter().map(|c| c.normal).collect();
        let dist: Vec<f64> = found.iter().map(|c| c.distance).collect();
        Ok((
            rows_to_py(py, pts),
            rows_to_py(py, nrm),
            dist.into_pyarray(py),
        ))
    }

    fn __len__(&self) -> usize {
        self.surface.triangles().len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Mesh({} vertices, {} triangles, {})",
            self.surface.vertices().len(),
            self.surface.triangles().len(),
            if self.surface.is_closed() {
                "closed"
            } else {
                "open"
            }
        )
    }

    /// Whether every edge is shared by two triangles (and its normals were made outward).
    #[getter]
    fn closed(&self) -> bool {
        self.surface.is_closed()
    }

    /// The surface's total area.
    #[getter]
    fn area(&self) -> f64 {
        self.surface.area()
    }

    /// The axis-aligned bounding box: (lowest (3,), highest (3,)).
    #[getter]
    fn bounds(&self) -> (V3, V3) {
        self.surface.bounds()
    }

    /// Per-triangle unit outward normals (T, 3); zero rows for degenerate triangles.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        rows_to_py(py, self.surface.normals().to_vec())
    }
}

/// Registers the class on `rptrack._core`.
pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Mesh>()
}
