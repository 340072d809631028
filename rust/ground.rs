//! Ground plane: RANSAC with a least-squares refinement on the inliers, and plane-distance filtering.
//!
//! The plane is `n · p + d = 0` with a unit normal pointing up (n_z >= 0). RANSAC is seeded, so the same
//! input always gives the same plane.

use crate::grid::P3;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: [f64; 3],
    pub offset: f64,
    pub inliers: usize,
}

impl Plane {
    #[inline]
    pub fn signed_distance(&self, p: &P3) -> f64 {
        self.normal[0] * p[0] as f64
            + self.normal[1] * p[1] as f64
            + self.normal[2] * p[2] as f64
            + self.offset
    }
}

/// SplitMix64: a tiny, well-mixed deterministic generator for sampling hypotheses.
pub(crate) struct SplitMix64(pub(crate) u64);

impl SplitMix64 {
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (((self.next() >> 11) as u128 * n as u128) >> 53) as usize
    }
}

fn v(p: &P3) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

fn oriented(n: Vector3<f64>, point_on_plane: Vector3<f64>) -> (Vector3<f64>, f64) {
    let n = if n.z < 0.0 { -n } else { n };
    (n, -n.dot(&point_on_plane))
}

fn count_inliers(points: &[P3], n: &Vector3<f64>, d: f64, dist: f64) -> usize {
    points
        .iter()
        .filter(|p| (n.x * p[0] as f64 + n.y * p[1] as f64 + n.z * p[2] as f64 + d).abs() <= dist)
        .count()
}

/// Total least squares plane through the points: the normal is the eigenvector of the covariance with the
/// smallest eigenvalue.
pub fn fit_plane_least_squares(points: &[P3]) -> Option<(Vector3<f64>, f64)> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + v(p)) / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let q = v(p) - c;
        cov += q * q.transpose();
    }
    let eig = SymmetricEigen::new(cov / n);
    let k = eig.eigenvalues.imin();
    let normal = eig.eigenvectors.column(k).into_owned();
    if !normal.iter().all(|x| x.is_finite()) || normal.norm() < 0.5 {
        return None;
    }
    Some(oriented(normal.normalize(), c))
}

/// RANSAC plane fit: `iterations` hypotheses from three distinct points, the one with most points within
/// `distance` wins, then the plane is refitted by least squares to its inliers (twice, re-selecting the
/// inliers of the refitted plane). None when fewer than three points or all hypotheses are degenerate.
pub fn fit_plane_ransac(
    points: &[P3],
    distance: f64,
    iterations: usize,
    seed: u64,
) -> Option<Plane> {
    if points.len() < 3 {
        return None;
    }
    let mut rng = SplitMix64(seed);
    let mut best: Option<(Vector3<f64>, f64, usize)> = None;
    for _ in 0..iterations {
        let i = rng.below(points.len());
        let j = rng.below(points.len());
        let k = rng.below(points.len());
        if i == j || j == k || i == k {
            continue;
        }
        let (a, b, c) = (v(&points[i]), v(&points[j]), v(&points[k]));
        let cr = (b - a).cross(&(c - a));
        let norm = cr.norm();
        if norm < 1e-12 {
            continue;
        }
        let (n, d) = oriented(cr / norm, a);
        let count = count_inliers(points, &n, d, distance);
        if best.is_none_or(|(_, _, bc)| count > bc) {
            best = Some((n, d, count));
        }
    }
    let (mut n, mut d, mut count) = best?;
    for _ in 0..2 {
        let inl: Vec<P3> = points
            .iter()
            .copied()
            .filter(|p| (n.dot(&v(p)) + d).abs() <= distance)
            .collect();
        match fit_plane_least_squares(&inl) {
            Some((n2, d2)) => {
                let c2 = count_inliers(points, &n2, d2, distance);
                if c2 < count {
                    break;
                }
                (n, d, count) = (n2, d2, c2);
            }
            None => break,
        }
    }
    Some(Plane {
        normal: [n.x, n.y, n.z],
        offset: d,
        inliers: count,
    })
}

/// Keep-mask of ground removal: a point is dropped when it is below `below_z` and within `distance` of
/// the plane; everything else is kept.
pub fn ground_keep_mask(points: &[P3], plane: &Plane, below_z: f32, distance: f64) -> Vec<bool> {
    let keep = |p: &P3| p[2] >= below_z || plane.signed_distance(p).abs() > distance;
    if crate::par::parallel_streaming(points.len()) {
        use rayon::prelude::*;
        return crate::par::install(|| points.par_iter().map(keep).collect());
    }
    points.iter().map(keep).collect()
}

/// The points that [`ground_keep_mask`] keeps, in input order.
pub fn remove_ground(points: &[P3], plane: &Plane, below_z: f32, distance: f64) -> Vec<P3> {
    let keep = |p: &&P3| p[2] >= below_z || plane.signed_distance(p).abs() > distance;
    if crate::par::parallel_streaming(points.len()) {
        use rayon::prelude::*;
        // An indexed parallel filter collects in input order.
        return crate::par::install(|| points.par_iter().filter(keep).copied().collect());
    }
    points.iter().filter(keep).copied().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noisy_floor(n: usize, z: f32, tilt: f32) -> Vec<P3> {
        let mut s = 7u64;
        let mut r = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n)
            .map(|_| {
                let x = r() * 4.0 - 2.0;
                let y = r() * 4.0 - 2.0;
                [x, y, z + tilt * x + (r() - 0.5) * 0.01]
            })
            .collect()
    }

    #[test]
    fn finds_a_floor_among_outliers() {
        let mut pts = noisy_floor(2000, 0.3, 0.0);
        for i in 0..600 {
            let t = i as f32 * 0.01;
            pts.push([t.sin(), t.cos(), 0.3 + 0.2 + t % 1.0]);
        }
        let pl = fit_plane_ransac(&pts, 0.05, 100, 1).unwrap();
        assert!(pl.normal[2] > 0.999);
        assert!((-pl.offset - 0.3).abs() < 0.003, "offset {}", pl.offset);
        assert!(pl.inliers >= 2000);
        assert_eq!(
            Some(pl),
            fit_plane_ransac(&pts, 0.05, 100, 1),
            "seeded and deterministic"
        );
    }

    #[test]
    fn least_squares_recovers_a_tilted_plane() {
        let pts = noisy_floor(1000, 0.0, 0.1);
        let (n, _) = fit_plane_least_squares(&pts).unwrap();
        let want = Vector3::new(-0.1, 0.0, 1.0).normalize();
        assert!(n.dot(&want) > 0.9999);
    }

    #[test]
    fn degenerate_inputs() {
        assert!(fit_plane_ransac(&[[0.0; 3], [1.0, 0.0, 0.0]], 0.1, 10, 0).is_none());
        let line: Vec<P3> = (0..10).map(|i| [i as f32, 0.0, 0.0]).collect();
        assert!(fit_plane_ransac(&line, 0.1, 50, 0).is_none());
    }

    #[test]
    fn keep_mask_drops_only_low_points_near_the_plane() {
        let pl = Plane {
            normal: [0.0, 0.0, 1.0],
            offset: 0.0,
            inliers: 0,
        };
        let pts = vec![
            [0.0, 0.0, 0.01],
            [0.0, 0.0, 0.12],
            [0.0, 0.0, 0.5],
            [0.0, 0.0, -0.4],
        ];
        assert_eq!(
            ground_keep_mask(&pts, &pl, 0.3, 0.15),
            vec![false, false, true, true]
        );
    }
}
