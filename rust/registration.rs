//! Rigid registration of a source cloud onto a target cloud: point-to-plane ICP and GICP.
//!
//! Used to refine the extrinsics of a second sensor against the first: both sensors see the same static
//! room, and a few centimetres / degrees of calibration error are removed by aligning the clouds. The
//! reference pipeline uses PCL's GICP with 5 cm voxels, a 0.2 m correspondence limit and 100 iterations;
//! [`RegistrationParams::default`] mirrors those numbers.
//!
//! Both methods share one loop: voxelise both clouds, estimate a local plane (normal, and for GICP a
//! plane-like covariance) for every point from its nearest neighbours, then repeatedly pair each
//! transformed source point with its nearest target point within `max_correspondence`, linearise the
//! cost around the current pose, solve the 6x6 normal equations and compose the update on the left.
//!
//! The update is parametrised about the centroid `c` of the paired source points,
//! `q' = c + exp(ω)(q - c) + v`, and the rotation columns of the Jacobian are divided by the RMS radius of
//! the points about `c`. Rotation and translation then have the same units, which makes the normal
//! equations well-conditioned wherever the scene sits relative to the origin, and makes their eigenvalues
//! a meaningful test of which motions the scene constrains.
//!
//! **Degenerate scenes return `None`.** A single plane (or a corridor, or two parallel walls) leaves some
//! motions unconstrained: ICP would slide along them by noise and report a perfect fitness. For an
//! extrinsic refinement a silently wrong pose is worse than no refinement, so when the point-to-plane
//! information matrix has a direction with less than [`DEGENERATE_RATIO`] of its largest eigenvalue, at
//! any iteration and for either method, `register` gives up and the caller keeps its initial guess. The
//! test uses the plane geometry (target normals) for GICP too, since GICP's in-plane point-to-point terms
//! make a single plane look constrained when it is not.

use crate::grid::{Grid, P3};
use crate::voxel::voxel_downsample;
use nalgebra::{
    Cholesky, Isometry3, Matrix3, Matrix6, Point3, SymmetricEigen, Translation3, UnitQuaternion,
    Vector3, Vector6, LU,
};

/// The cost minimised at each iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Squared distance of each source point to the tangent plane of its target point (Chen & Medioni).
    PointToPlane,
    /// Generalized ICP (Segal et al. 2009): the Mahalanobis distance under the sum of the two points'
    /// plane-like covariances (plane-to-plane).
    Gicp,
}

/// Parameters of [`register`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegistrationParams {
    /// Voxel edge for downsampling both clouds (m); 0 keeps every point.
    pub voxel: f32,
    /// Largest distance between paired points (m); also the cell of the correspondence grid.
    pub max_correspondence: f32,
    /// Most linearised steps taken.
    pub max_iterations: usize,
    /// Radius of the neighbourhoods that give normals and covariances (m), e.g. 3 × voxel. Up to
    /// [`NEIGHBOURS`] nearest points inside it are used; a point with fewer than [`MIN_NEIGHBOURS`] gets
    /// no plane and is never paired.
    pub normal_radius: f32,
    /// Convergence: stop when a step rotates by less than this (radians) ...
    pub rotation_epsilon: f64,
    /// ... and moves the centroid of the paired source points by less than this (m). The centroid, not
    /// the origin, so that the test does not depend on where the scene is relative to the sensor.
    pub translation_epsilon: f64,
    pub method: Method,
}

impl Default for RegistrationParams {
    /// The reference settings: 5 cm voxels, 0.2 m correspondences, 100 iterations, 15 cm normals, GICP;
    /// stop below 1e-4 rad (0.006°) / 0.1 mm per step, well under the accuracy ICP reaches on real scans.
    fn default() -> Self {
        RegistrationParams {
            voxel: 0.05,
            max_correspondence: 0.2,
            max_iterations: 100,
            normal_radius: 0.15,
            rotation_epsilon: 1e-4,
            translation_epsilon: 1e-4,
            method: Method::Gicp,
        }
    }
}

/// Outcome of [`register`].
#[derive(Clone, Debug, PartialEq)]
pub struct RegistrationResult {
    /// Maps source coordinates into the target frame (`target ≈ transform * source`).
    pub transform: Isometry3<f64>,
    /// Linearised steps taken.
    pub iterations: usize,
    /// Whether the last step was below both epsilons, or brought the estimate back (within them) to where
    /// it was two steps before; false when `max_iterations` ran out.
    pub converged: bool,
    /// Fraction of the (downsampled) source points whose nearest target point lies within
    /// `max_correspondence` under the final transform.
    pub fitness: f64,
    /// RMS Euclidean distance of those pairs (m). Point-to-point, like Open3D's `inlier_rmse`: with
    /// clouds sampled independently it reflects the sampling spacing as well as the misalignment.
    pub rmse: f64,
    /// Number of those pairs.
    pub n_correspondences: usize,
}

/// Neighbours used for a local plane (PCL's GICP uses 20).
pub const NEIGHBOURS: usize = 20;
/// Fewer neighbours than this (the point included) give no plane.
pub const MIN_NEIGHBOURS: usize = 5;
/// Fewer pairs than this, at any iteration or at the end, and `register` returns `None`.
pub const MIN_CORRESPONDENCES: usize = 10;
/// A direction of motion whose information is below this fraction of the best-constrained one makes the
/// problem degenerate (see the module documentation).
pub const DEGENERATE_RATIO: f64 = 1e-3;
/// Variance along the normal of GICP's plane-like covariances, relative to 1 in the plane (Segal's ε).
const GICP_EPSILON: f64 = 1e-3;

/// The local plane of a point: unit normal and the regularised (plane-like) covariance.
#[derive(Clone, Copy, Debug)]
struct LocalPlane {
    normal: Vector3<f64>,
    cov: Matrix3<f64>,
}

#[inline]
fn v64(p: &P3) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// Whether every coordinate is finite and within `limit` of the origin.
#[inline]
fn in_range(p: &Vector3<f64>, limit: f64) -> bool {
    p.iter().all(|x| x.abs() <= limit)
}

/// Finite points within `limit`, voxelised when `voxel > 0`.
fn prepare(points: &[P3], voxel: f32, limit: f64) -> Vec<P3> {
    let finite: Vec<P3> = points
        .iter()
        .copied()
        .filter(|p| in_range(&v64(p), limit))
        .collect();
    if voxel > 0.0 {
        voxel_downsample(&finite, voxel)
    } else {
        finite
    }
}

/// The local plane of every point from its (at most [`NEIGHBOURS`]) nearest neighbours within `radius`.
fn local_planes(points: &[P3], radius: f32) -> Vec<Option<LocalPlane>> {
    let grid = Grid::build(points, radius);
    let mut nb: Vec<(f32, u32)> = Vec::new();
    points
        .iter()
        .map(|p| {
            nb.clear();
            grid.for_each_within(p, radius, |i, d2| nb.push((d2, i)));
            if nb.len() > NEIGHBOURS {
                // (distance, index) is a total order, so the selection does not depend on cell order.
                nb.select_nth_unstable_by(NEIGHBOURS - 1, |a, b| {
                    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
                });
                nb.truncate(NEIGHBOURS);
            }
            plane_of(points, &nb)
        })
        .collect()
}

fn plane_of(points: &[P3], nb: &[(f32, u32)]) -> Option<LocalPlane> {
    if nb.len() < MIN_NEIGHBOURS {
        return None;
    }
    let n = nb.len() as f64;
    let mean = nb
        .iter()
        .fold(Vector3::zeros(), |a, &(_, i)| a + v64(&points[i as usize]))
        / n;
    let mut cov = Matrix3::zeros();
    for &(_, i) in nb {
        let d = v64(&points[i as usize]) - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::try_new(cov / n, f64::EPSILON, 1000)?;
    // Ascending eigenvalues: the first eigenvector is the normal.
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let lmax = eig.eigenvalues[order[2]];
    // Points that coincide or lie on a line have no plane.
    if lmax.is_nan() || lmax <= 0.0 || eig.eigenvalues[order[1]] < 1e-6 * lmax {
        return None;
    }
    let normal = eig.eigenvectors.column(order[0]).into_owned();
    if !normal.iter().all(|x| x.is_finite()) || normal.norm() < 0.5 {
        return None;
    }
    let normal = normal.normalize();
    // Segal's plane-like covariance: the same eigenvectors, eigenvalues (ε, 1, 1).
    let e1 = eig.eigenvectors.column(order[1]).into_owned();
    let e2 = eig.eigenvectors.column(order[2]).into_owned();
    let cov =
        GICP_EPSILON * normal * normal.transpose() + e1 * e1.transpose() + e2 * e2.transpose();
    Some(LocalPlane { normal, cov })
}

#[inline]
pub(crate) fn transform_point(t: &Isometry3<f64>, p: &P3) -> Vector3<f64> {
    (t * Point3::from(v64(p))).coords
}

#[inline]
pub(crate) fn to_p3(v: &Vector3<f64>) -> P3 {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A pair: source index, transformed source point, target index.
struct Pair {
    src: usize,
    q: Vector3<f64>,
    tgt: usize,
}

/// Solves `h x = -g`: Cholesky, then Cholesky of a slightly damped `h`, then LU.
fn solve(h: &Matrix6<f64>, g: &Vector6<f64>) -> Option<Vector6<f64>> {
    let x = if let Some(c) = Cholesky::new(*h) {
        c.solve(&-g)
    } else {
        let mu = 1e-6 * h.trace().abs().max(f64::MIN_POSITIVE);
        match Cholesky::new(h + Matrix6::identity() * mu) {
            Some(c) => c.solve(&-g),
            None => LU::new(*h).solve(&-g)?,
        }
    };
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Whether the scaled point-to-plane information matrix leaves a direction unconstrained.
fn is_degenerate(h: &Matrix6<f64>) -> bool {
    if !h.iter().all(|v| v.is_finite()) {
        return true;
    }
    match SymmetricEigen::try_new(*h, f64::EPSILON, 1000) {
        Some(e) => {
            let max = e.eigenvalues.max();
            let min = e.eigenvalues.min();
            max.is_nan() || max <= 0.0 || min < DEGENERATE_RATIO * max
        }
        None => true,
    }
}

/// Aligns `source` onto `target` starting from `initial` (source → target).
///
/// Returns `None` when the parameters are not finite and positive (`voxel` may be 0), when either cloud
/// has fewer than [`MIN_CORRESPONDENCES`] points after downsampling, when an iteration or the final
/// evaluation finds fewer pairs than that, when the scene leaves a motion unconstrained (a single plane:
/// see the module documentation), or when the linear system cannot be solved. Non-finite input points are
/// ignored, and so are points so far from the origin (beyond 2^30 of the finest grid cell, 50 000 km at
/// 5 cm) that the grids could not index them.
pub fn register(
    source: &[P3],
    target: &[P3],
    initial: &Isometry3<f64>,
    params: &RegistrationParams,
) -> Option<RegistrationResult> {
    let p = params;
    let positive = |x: f32| x.is_finite() && x > 0.0;
    let valid = p.voxel.is_finite()
        && p.voxel >= 0.0
        && positive(p.max_correspondence)
        && positive(p.normal_radius)
        && !p.rotation_epsilon.is_nan()
        && !p.translation_epsilon.is_nan()
        && initial.translation.vector.iter().all(|x| x.is_finite())
        && initial.rotation.coords.iter().all(|x| x.is_finite());
    if !valid {
        return None;
    }
    // Grid cells are i32 and a query visits the cells around its own: keep every coordinate that reaches
    // a grid (input points and transformed source points) far from saturating them.
    let finest = [p.max_correspondence, p.normal_radius, p.voxel]
        .into_iter()
        .filter(|&x| x > 0.0)
        .fold(f32::INFINITY, f32::min);
    let limit = (1u64 << 30) as f64 * finest as f64;
    let src = prepare(source, p.voxel, limit);
    let tgt = prepare(target, p.voxel, limit);
    if src.len() < MIN_CORRESPONDENCES || tgt.len() < MIN_CORRESPONDENCES {
        return None;
    }
    let tgt_planes = local_planes(&tgt, p.normal_radius);
    let src_planes = match p.method {
        Method::Gicp => local_planes(&src, p.normal_radius),
        Method::PointToPlane => Vec::new(),
    };
    let grid = Grid::build(&tgt, p.max_correspondence);
    let max_d = p.max_correspondence;

    let mut t = *initial;
    t.rotation.renormalize();
    let mut iterations = 0;
    let mut converged = false;
    let mut two_back: Option<Isometry3<f64>> = None;
    let mut pairs: Vec<Pair> = Vec::with_capacity(src.len());
    while iterations < p.max_iterations {
        pairs.clear();
        for (i, s) in src.iter().enumerate() {
            if p.method == Method::Gicp && src_planes[i].is_none() {
                continue;
            }
            let q = transform_point(&t, s);
            if !in_range(&q, limit) {
                continue;
            }
            if let Some((j, _)) = grid.nearest_within(&to_p3(&q), max_d) {
                if tgt_planes[j as usize].is_some() {
                    pairs.push(Pair {
                        src: i,
                        q,
                        tgt: j as usize,
                    });
                }
            }
        }
        if pairs.len() < MIN_CORRESPONDENCES {
            return None;
        }
        let n = pairs.len() as f64;
        let c = pairs.iter().fold(Vector3::zeros(), |a, pr| a + pr.q) / n;
        let radius = (pairs
            .iter()
            .map(|pr| (pr.q - c).norm_squared())
            .sum::<f64>()
            / n)
            .sqrt();
        if !radius.is_finite() || radius <= 1e-9 {
            return None;
        }
        let inv_r = 1.0 / radius;

        // Scaled point-to-plane system: rows [((q - c) × n) / radius, n], residual n · (q - t).
        let mut h_pl = Matrix6::<f64>::zeros();
        let mut g_pl = Vector6::<f64>::zeros();
        for pr in &pairs {
            let plane = tgt_planes[pr.tgt].as_ref()?;
            let nrm = plane.normal;
            let qt = pr.q - c;
            let a = qt.cross(&nrm) * inv_r;
            let j = Vector6::new(a.x, a.y, a.z, nrm.x, nrm.y, nrm.z);
            let r = nrm.dot(&(pr.q - v64(&tgt[pr.tgt])));
            h_pl += j * j.transpose();
            g_pl += j * r;
        }
        h_pl /= n;
        g_pl /= n;
        if is_degenerate(&h_pl) {
            return None;
        }

        let y = match p.method {
            Method::PointToPlane => solve(&h_pl, &g_pl)?,
            Method::Gicp => {
                let rot = t.rotation.to_rotation_matrix();
                let rm = rot.matrix();
                let mut h = Matrix6::<f64>::zeros();
                let mut g = Vector6::<f64>::zeros();
                for pr in &pairs {
                    let cs = src_planes[pr.src].as_ref()?.cov;
                    let ct = tgt_planes[pr.tgt].as_ref()?.cov;
                    let m = (ct + rm * cs * rm.transpose()).try_inverse()?;
                    let qt = (pr.q - c) * inv_r;
                    // d(q')/d(ω/radius, v) = [-[q - c]× , I] with the rotation columns scaled.
                    let mut jac = nalgebra::Matrix3x6::<f64>::zeros();
                    jac.fixed_view_mut::<3, 3>(0, 0)
                        .copy_from(&(-qt.cross_matrix()));
                    jac.fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(&Matrix3::identity());
                    let r = pr.q - v64(&tgt[pr.tgt]);
                    let jtm = jac.transpose() * m;
                    h += jtm * jac;
                    g += jtm * r;
                }
                solve(&(h / n), &(g / n))?
            }
        };
        let omega = Vector3::new(y[0], y[1], y[2]) * inv_r;
        let v = Vector3::new(y[3], y[4], y[5]);
        let dr = UnitQuaternion::from_scaled_axis(omega);
        let dt = c + v - dr * c;
        let delta = Isometry3::from_parts(Translation3::from(dt), dr);
        let prev = t;
        t = delta * t;
        t.rotation.renormalize();
        iterations += 1;
        let small =
            |rot: f64, trans: f64| rot < p.rotation_epsilon && trans < p.translation_epsilon;
        if small(omega.norm(), v.norm()) {
            converged = true;
            break;
        }
        // Nearest-neighbour pairs can flip between two sets, each step undoing the last: a limit cycle
        // whose amplitude (tens of µm here) may exceed the epsilons. Back where it was two steps ago, the
        // estimate will not improve any more, so that counts as converged too.
        if let Some(old) = two_back {
            let e = t * old.inverse();
            if small(
                e.rotation.angle(),
                (e * Point3::from(c) - Point3::from(c)).norm(),
            ) {
                converged = true;
                break;
            }
        }
        two_back = Some(prev);
    }

    // Final evaluation against every target point, planes or not.
    let mut n_corr = 0usize;
    let mut sum_d2 = 0.0f64;
    for s in &src {
        let q = transform_point(&t, s);
        if !in_range(&q, limit) {
            continue;
        }
        if let Some((_, d)) = grid.nearest_within(&to_p3(&q), max_d) {
            n_corr += 1;
            sum_d2 += (d as f64) * (d as f64);
        }
    }
    if n_corr < MIN_CORRESPONDENCES {
        return None;
    }
    Some(RegistrationResult {
        transform: t,
        iterations,
        converged,
        fitness: n_corr as f64 / src.len() as f64,
        rmse: (sum_d2 / n_corr as f64).sqrt(),
        n_correspondences: n_corr,
    })
}
