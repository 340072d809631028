//! Splitting one cluster into the robots it holds (issue 17): identical robots passing close to each
//! other form one cluster, and each needs a measurement of its own while they are merged.
//!
//! The points inside the merged cluster's box (inflated by a margin) are divided among seeds, the
//! positions the robots' tracks predict, by k-means started from those seeds: each point goes to the
//! nearest centre, each centre moves to the mean of its points, until no point changes part (or after
//! `max_iter` rounds). For robots of one size the boundary between two parts is then the bisector of
//! their centres, which is where two touching equal boxes meet. `planar` measures distances in x-y only
//! (ground robots, whose points spread over their height). A part that gets no point keeps its seed.
//! Sums are taken in point order in f64, so the result does not depend on threads.

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::args::{detached, finite_points_of, finite_values};
use crate::grid::P3;

/// At most this many seeds: a cluster holding more robots than a fleet has is not split.
pub const MAX_PARTS: usize = 64;

/// An oriented (yaw-only) box inflated by a margin, as the crop of the split.
#[derive(Clone, Copy, Debug)]
pub struct CropBox {
    pub center: [f32; 3],
    pub half: [f32; 3],
    pub cos: f32,
    pub sin: f32,
}

impl CropBox {
    pub fn new(center: [f32; 3], dims: [f32; 3], yaw: f32, margin: f32) -> Self {
        let half = [
            0.5 * dims[0] + margin,
            0.5 * dims[1] + margin,
            0.5 * dims[2] + margin,
        ];
        CropBox {
            center,
            half,
            cos: yaw.cos(),
            sin: yaw.sin(),
        }
    }

    pub fn contains(&self, p: &P3) -> bool {
        let d = [
            p[0] - self.center[0],
            p[1] - self.center[1],
            p[2] - self.center[2],
        ];
        let lx = self.cos * d[0] + self.sin * d[1];
        let ly = -self.sin * d[0] + self.cos * d[1];
        lx.abs() <= self.half[0] && ly.abs() <= self.half[1] && d[2].abs() <= self.half[2]
    }
}

fn dist2(p: &P3, c: &[f64; 3], planar: bool) -> f64 {
    let dx = p[0] as f64 - c[0];
    let dy = p[1] as f64 - c[1];
    let dz = if planar { 0.0 } else { p[2] as f64 - c[2] };
    dx * dx + dy * dy + dz * dz
}

fn nearest(p: &P3, centres: &[[f64; 3]], planar: bool) -> i32 {
    let mut best = 0usize;
    let mut best_d = f64::INFINITY;
    for (k, c) in centres.iter().enumerate() {
        let d = dist2(p, c, planar);
        if d < best_d {
            best = k;
            best_d = d;
        }
    }
    best as i32
}

/// The part of every point: its seed's index for points in `crop`, -1 for the others.
pub fn split_points(
    points: &[P3],
    crop: &CropBox,
    seeds: &[[f32; 3]],
    planar: bool,
    max_iter: usize,
) -> Vec<i32> {
    let mut labels = vec![-1i32; points.len()];
    if seeds.is_empty() {
        return labels;
    }
    let inside: Vec<usize> = (0..points.len())
        .filter(|&i| crop.contains(&points[i]))
        .collect();
    let mut centres: Vec<[f64; 3]> = seeds
        .iter()
        .map(|s| [s[0] as f64, s[1] as f64, s[2] as f64])
        .collect();
    for _ in 0..max_iter.max(1) {
        let mut changed = false;
        for &i in &inside {
            let k = nearest(&points[i], &centres, planar);
            if labels[i] != k {
                labels[i] = k;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut sums = vec![[0.0f64; 4]; centres.len()];
        for &i in &inside {
            let s = &mut sums[labels[i] as usize];
            let p = &points[i];
            s[0] += p[0] as f64;
            s[1] += p[1] as f64;
            s[2] += p[2] as f64;
            s[3] += 1.0;
        }
        for (c, s) in centres.iter_mut().zip(&sums) {
            if s[3] > 0.0 {
                *c = [s[0] / s[3], s[1] / s[3], s[2] / s[3]];
            }
        }
    }
    labels
}

/// Splits the points of one cluster among the robots predicted inside it (module docs): the label of
/// each point (its seed's row in `seeds`, -1 outside the box `center`/`dims`/`yaw` inflated by `margin`).
#[pyfunction]
#[pyo3(signature = (points, center, dims, yaw, margin, seeds, planar=true, max_iter=20))]
#[allow(clippy::too_many_arguments)]
fn split_cluster<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f32>,
    center: [f32; 3],
    dims: [f32; 3],
    yaw: f32,
    margin: f32,
    seeds: PyReadonlyArray2<'py, f32>,
    planar: bool,
    max_iter: usize,
) -> PyResult<Bound<'py, PyArray1<i32>>> {
    let pts = finite_points_of(&points, "points")?;
    let seeds = finite_points_of(&seeds, "seeds")?;
    let center = finite_values(center, "center")?;
    let dims = finite_values(dims, "dims")?;
    let [yaw] = finite_values([yaw], "yaw")?;
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "margin must be a finite number >= 0, got {margin}"
        )));
    }
    if dims.iter().any(|d| *d < 0.0) {
        return Err(PyValueError::new_err(format!(
            "dims must not be negative, got {dims:?}"
        )));
    }
    if seeds.is_empty() || seeds.len() > MAX_PARTS {
        return Err(PyValueError::new_err(format!(
            "give 1 to {MAX_PARTS} seeds, got {}",
            seeds.len()
        )));
    }
    if max_iter == 0 {
        return Err(PyValueError::new_err("max_iter must be at least 1"));
    }
    let crop = CropBox::new(center, dims, yaw, margin);
    let labels = detached(py, || split_points(&pts, &crop, &seeds, planar, max_iter))?;
    Ok(labels.into_pyarray(py))
}

pub(crate) fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(split_cluster, m)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 0.3 m squares of points 0.5 m apart along x, in one box: seeds off their centres by 0.1 m
    /// still end on the centres, every point in its own square's part.
    #[test]
    fn two_touching_squares_are_split_at_their_bisector() {
        let mut pts = Vec::new();
        for (cx, _) in [(0.0f32, 0), (0.5f32, 1)] {
            for i in 0..7 {
                for j in 0..7 {
                    pts.push([cx - 0.15 + 0.05 * i as f32, -0.15 + 0.05 * j as f32, 0.2]);
                }
            }
        }
        pts.push([5.0, 5.0, 0.2]); // outside the box
        let crop = CropBox::new([0.25, 0.0, 0.2], [0.8, 0.3, 0.1], 0.0, 0.05);
        let labels = split_points(
            &pts,
            &crop,
            &[[0.1, 0.05, 0.2], [0.4, -0.05, 0.2]],
            true,
            20,
        );
        assert!(labels[..49].iter().all(|&l| l == 0));
        assert!(labels[49..98].iter().all(|&l| l == 1));
        assert_eq!(labels[98], -1);
    }

    #[test]
    fn a_rotated_crop_holds_what_lies_in_it() {
        let crop = CropBox::new(
            [0.0, 0.0, 0.0],
            [1.0, 0.2, 1.0],
            std::f32::consts::FRAC_PI_2,
            0.0,
        );
        assert!(crop.contains(&[0.0, 0.45, 0.0])); // the box's long axis is y
        assert!(!crop.contains(&[0.45, 0.0, 0.0]));
    }

    #[test]
    fn no_seed_no_part() {
        let crop = CropBox::new([0.0; 3], [1.0; 3], 0.0, 0.0);
        assert_eq!(split_points(&[[0.0; 3]], &crop, &[], true, 5), vec![-1]);
    }
}
