//! Yaw-only oriented bounding boxes.
//!
//! Datasheet dimensions are axis-aligned with the robot standing upright, so only the rotation about the
//! up axis is estimated (paper 3.4). Two methods:
//! * `Pca`: the reference's eigenvector box with roll and pitch removed: the principal axis of the
//!   points' horizontal coordinates gives the yaw.
//! * `MinArea`: the minimum-area rectangle around the 2-D convex hull, by rotating calipers. It does not
//!   depend on how the points are spread inside the outline, so a robot seen mostly from one side still
//!   gets a box aligned with its edges.
//!
//! `dims[0]` is the extent along the yaw direction, `dims[1]` across it, `dims[2]` the vertical extent.
//! Yaw is in (-pi/2, pi/2]: a box has no front.

use crate::grid::P3;
use std::f64::consts::{FRAC_PI_2, PI};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxMethod {
    Pca,
    MinArea,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct YawBox {
    pub center: [f32; 3],
    pub dims: [f32; 3],
    pub yaw: f32,
    pub centroid: [f32; 3],
}

fn wrap_half_turn(mut a: f64) -> f64 {
    while a > FRAC_PI_2 {
        a -= PI;
    }
    while a <= -FRAC_PI_2 {
        a += PI;
    }
    a
}

/// The box with axes at angle `yaw` that encloses all points.
fn box_at(points: &[P3], yaw: f64, centroid: [f64; 3]) -> YawBox {
    let (s, c) = yaw.sin_cos();
    let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    let (mut zmin, mut zmax) = (f64::MAX, f64::MIN);
    for p in points {
        let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
        let u = c * x + s * y;
        let v = -s * x + c * y;
        umin = umin.min(u);
        umax = umax.max(u);
        vmin = vmin.min(v);
        vmax = vmax.max(v);
        zmin = zmin.min(z);
        zmax = zmax.max(z);
    }
    let (cu, cv) = ((umin + umax) * 0.5, (vmin + vmax) * 0.5);
    YawBox {
        center: [
            (c * cu - s * cv) as f32,
            (s * cu + c * cv) as f32,
            ((zmin + zmax) * 0.5) as f32,
        ],
        dims: [
            (umax - umin) as f32,
            (vmax - vmin) as f32,
            (zmax - zmin) as f32,
        ],
        yaw: yaw as f32,
        centroid: [centroid[0] as f32, centroid[1] as f32, centroid[2] as f32],
    }
}

fn centroid(points: &[P3]) -> [f64; 3] {
    let mut m = [0.0f64; 3];
    for p in points {
        for k in 0..3 {
            m[k] += p[k] as f64;
        }
    }
    let n = points.len() as f64;
    [m[0] / n, m[1] / n, m[2] / n]
}

fn pca_yaw(points: &[P3], m: [f64; 3]) -> f64 {
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let dx = p[0] as f64 - m[0];
        let dy = p[1] as f64 - m[1];
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    0.5 * (2.0 * sxy).atan2(sxx - syy)
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Counter-clockwise convex hull of the horizontal coordinates (Andrew's monotone chain), without
/// collinear points.
pub fn convex_hull_xy(points: &[P3]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points.iter().map(|q| [q[0] as f64, q[1] as f64]).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Yaw of the minimum-area enclosing rectangle of a CCW hull, by rotating calipers: for each hull edge,
/// three pointers (farthest from the edge, largest and smallest along it) only ever move forward.
pub fn min_area_yaw(hull: &[[f64; 2]]) -> Option<f64> {
    let m = hull.len();
    if m < 3 {
        return None;
    }
    let (mut j, mut k, mut l) = (1usize, 1usize, 0usize);
    let mut best: Option<(f64, f64)> = None;
    for i in 0..m {
        let a = hull[i];
        let b = hull[(i + 1) % m];
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if len <= 0.0 {
            continue;
        }
        let e = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
        let n = [-e[1], e[0]];
        let rel = |q: [f64; 2]| [q[0] - a[0], q[1] - a[1]];
        let mut steps = 0;
        // Pointers walk across plateaus (hull edges parallel to the calipers) too, or they would stall
        // before the extremum; each walks at most once round the hull per edge.
        while steps < m && dot(n, rel(hull[(j + 1) % m])) >= dot(n, rel(hull[j])) {
            j = (j + 1) % m;
            steps += 1;
        }
        steps = 0;
        while steps < m && dot(e, hull[(k + 1) % m]) >= dot(e, hull[k]) {
            k = (k + 1) % m;
            steps += 1;
        }
        if i == 0 {
            l = k;
        }
        steps = 0;
        while steps < m && dot(e, hull[(l + 1) % m]) <= dot(e, hull[l]) {
            l = (l + 1) % m;
            steps += 1;
        }
        let width = dot(n, rel(hull[j]));
        let length = dot(e, hull[k]) - dot(e, hull[l]);
        let area = width * length;
        if best.is_none_or(|(ba, _)| area < ba - 1e-12) {
            let yaw = if length >= width {
                e[1].atan2(e[0])
            } else {
                n[1].atan2(n[0])
            };
            best = Some((area, yaw));
        }
    }
    best.map(|(_, y)| y)
}

/// The yaw-only box of a set of points; None for an empty set.
pub fn yaw_box(points: &[P3], method: BoxMethod) -> Option<YawBox> {
    if points.is_empty() {
        return None;
    }
    let m = centroid(points);
    let yaw = match method {
        BoxMethod::Pca => pca_yaw(points, m),
        BoxMethod::MinArea => {
            min_area_yaw(&convex_hull_xy(points)).unwrap_or_else(|| pca_yaw(points, m))
        }
    };
    Some(box_at(points, wrap_half_turn(yaw), m))
}

/// Boxes of labelled clusters: `labels[i]` in 0..n_clusters (others ignored). Clusters without points
/// get None.
pub fn boxes_for_labels(
    points: &[P3],
    labels: &[i32],
    n_clusters: usize,
    method: BoxMethod,
) -> Vec<Option<YawBox>> {
    let mut groups: Vec<Vec<P3>> = vec![Vec::new(); n_clusters];
    for (p, &l) in points.iter().zip(labels) {
        if l >= 0 && (l as usize) < n_clusters {
            groups[l as usize].push(*p);
        }
    }
    if n_clusters > 1 && crate::par::parallel_for(points.len()) {
        use rayon::prelude::*;
        return crate::par::install(|| groups.par_iter().map(|g| yaw_box(g, method)).collect());
    }
    groups.iter().map(|g| yaw_box(g, method)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rectangle(cx: f32, cy: f32, l: f32, w: f32, yaw: f32, n: usize) -> Vec<P3> {
        let (s, c) = yaw.sin_cos();
        let mut out = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let u = (i as f32 / (n - 1) as f32 - 0.5) * l;
                let v = (j as f32 / (n - 1) as f32 - 0.5) * w;
                out.push([
                    cx + c * u - s * v,
                    cy + s * u + c * v,
                    ((i + j) % 3) as f32 * 0.1,
                ]);
            }
        }
        out
    }

    #[test]
    fn both_methods_recover_a_rotated_rectangle() {
        let pts = rectangle(1.0, -2.0, 0.6, 0.3, 0.4, 15);
        for method in [BoxMethod::Pca, BoxMethod::MinArea] {
            let b = yaw_box(&pts, method).unwrap();
            assert!((b.yaw - 0.4).abs() < 1e-3, "{method:?} yaw {}", b.yaw);
            assert!((b.dims[0] - 0.6).abs() < 1e-4 && (b.dims[1] - 0.3).abs() < 1e-4);
            assert!((b.dims[2] - 0.2).abs() < 1e-5);
            assert!((b.center[0] - 1.0).abs() < 1e-4 && (b.center[1] + 2.0).abs() < 1e-4);
            assert!((b.center[2] - 0.1).abs() < 1e-5);
        }
    }

    #[test]
    fn min_area_ignores_uneven_density() {
        // One long edge densely sampled: PCA tilts toward it less than a skewed cloud would, min-area is exact.
        let mut pts = rectangle(0.0, 0.0, 0.5, 0.5, 0.3, 6);
        let (s, c) = 0.3f32.sin_cos();
        for i in 0..200 {
            let u = (i as f32 / 199.0 - 0.5) * 0.5;
            let v = (i as f32 / 199.0) * 0.1 - 0.25;
            pts.push([c * u - s * v, s * u + c * v, 0.0]);
        }
        let b = yaw_box(&pts, BoxMethod::MinArea).unwrap();
        let d = wrap_half_turn((b.yaw - 0.3) as f64 * 2.0) / 2.0; // square: 90-degree symmetric
        assert!(d.abs() < 1e-3, "yaw {}", b.yaw);
    }

    #[test]
    fn calipers_match_brute_force_over_hull_edges() {
        let mut r = crate::test_rng::uniform(11u64);
        for _ in 0..50 {
            let pts: Vec<P3> = (0..40).map(|_| [r() * 2.0, r(), 0.0]).collect();
            let hull = convex_hull_xy(&pts);
            let area_at = |yaw: f64| {
                let b = box_at(&pts, yaw, [0.0; 3]);
                b.dims[0] as f64 * b.dims[1] as f64
            };
            let brute = (0..hull.len())
                .map(|i| {
                    let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                    area_at((b[1] - a[1]).atan2(b[0] - a[0]))
                })
                .fold(f64::MAX, f64::min);
            let got = area_at(min_area_yaw(&hull).unwrap());
            assert!((got - brute).abs() < 1e-5, "{got} vs {brute}");
        }
    }

    #[test]
    fn axis_aligned_rectangle_keeps_its_long_side_as_yaw() {
        let pts: Vec<P3> = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.5, 0.0],
            [0.0, 0.5, 0.0],
        ];
        let b = yaw_box(&pts, BoxMethod::MinArea).unwrap();
        assert!(b.yaw.abs() < 1e-9, "yaw {}", b.yaw);
        assert_eq!(b.dims, [1.0, 0.5, 0.0]);
        let sq: Vec<P3> = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        assert_eq!(
            yaw_box(&sq, BoxMethod::MinArea).unwrap().dims,
            [1.0, 1.0, 0.0]
        );
    }

    #[test]
    fn degenerate_sets() {
        let one = yaw_box(&[[1.0, 2.0, 3.0]], BoxMethod::MinArea).unwrap();
        assert_eq!(one.dims, [0.0, 0.0, 0.0]);
        assert_eq!(one.center, [1.0, 2.0, 3.0]);
        let line: Vec<P3> = (0..5)
            .map(|i| [i as f32 * 0.1, i as f32 * 0.1, 0.0])
            .collect();
        let b = yaw_box(&line, BoxMethod::MinArea).unwrap();
        assert!((b.yaw - std::f32::consts::FRAC_PI_4).abs() < 1e-4);
        assert!(yaw_box(&[], BoxMethod::Pca).is_none());
        let labels = vec![0, 1, -1, 0, 1];
        let boxes = boxes_for_labels(&line, &labels, 3, BoxMethod::Pca);
        assert!(boxes[0].is_some() && boxes[1].is_some() && boxes[2].is_none());
    }
}
