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

/// Points within `dist` of the plane n·p + d = 0.
///
/// The whole cost of RANSAC (iterations x points). Compiled twice, for AVX2 where the processor has it
/// (four points' distances in one register) and for the baseline; both do the same IEEE operations in
/// the same order (Rust never fuses a multiply and an add on its own), so the counts are the same.
fn count_inliers(points: &[P3], n: &Vector3<f64>, d: f64, dist: f64) -> usize {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the processor has AVX2 (checked just above).
        return unsafe { count_inliers_avx2(points, n, d, dist) };
    }
    count_inliers_body(points, n, d, dist)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn count_inliers_avx2(points: &[P3], n: &Vector3<f64>, d: f64, dist: f64) -> usize {
    count_inliers_body(points, n, d, dist)
}

#[inline(always)]
fn count_inliers_body(points: &[P3], n: &Vector3<f64>, d: f64, dist: f64) -> usize {
    let (nx, ny, nz) = (n.x, n.y, n.z);
    points
        .iter()
        .map(|p| {
            ((nx * p[0] as f64 + ny * p[1] as f64 + nz * p[2] as f64 + d).abs() <= dist) as usize
        })
        .sum()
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
    // The hypotheses in the order the random draws give them; counting their inliers (the whole cost:
    // iterations x low points) is independent per hypothesis, so it runs in parallel, and the first
    // hypothesis with the most inliers wins, as in a sequential loop whatever the thread count.
    let mut rng = SplitMix64(seed);
    let mut hypotheses: Vec<(Vector3<f64>, f64)> = Vec::with_capacity(iterations);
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
        hypotheses.push(oriented(cr / norm, a));
    }
    let count = |&(n, d): &(Vector3<f64>, f64)| count_inliers(points, &n, d, distance);
    let counts: Vec<usize> =
        if crate::par::workers() > 1 && points.len().saturating_mul(hypotheses.len()) >= 1 << 20 {
            use rayon::prelude::*;
            crate::par::install(|| hypotheses.par_iter().map(count).collect())
        } else {
            hypotheses.iter().map(count).collect()
        };
    let mut best: Option<(Vector3<f64>, f64, usize)> = None;
    for (&(n, d), &c) in hypotheses.iter().zip(&counts) {
        if best.is_none_or(|(_, _, bc)| c > bc) {
            best = Some((n, d, c));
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
    fn the_thread_count_does_not_change_the_plane() {
        // Enough points x hypotheses for the parallel count; near-equal hypotheses (a flat floor) make
        // the choice of the first best one matter.
        let pts = noisy_floor(12_000, 0.0, 0.02);
        let one = crate::par::run_with(1, || fit_plane_ransac(&pts, 0.004, 150, 3));
        let two = crate::par::run_with(2, || fit_plane_ransac(&pts, 0.004, 150, 3));
        assert!(one.is_some());
        assert_eq!(one, two);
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
