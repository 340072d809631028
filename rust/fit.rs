//! Fitting a robot's known shape to its points: the pose (x, y, z, yaw) that minimises the robust,
//! noise-weighted distance of the points to the seen parts of the robot's surface (`surfaces`).
//!
//! Why. A box placed against the seen extremes of a robot's points sits where the range noise pushed
//! the nearest points, toward the sensor by about two noise widths; a surface fitted through all of the
//! points' noise sits where the surface is. The fit is Gauss-Newton with Levenberg-Marquardt damping on
//! the free parameters (a ground robot's height is the floor's, a round robot's yaw says nothing), with
//! the nearest seen surface part re-matched at every iteration, as ICP does.
//!
//! Weights and robustness. A point's noise `sigma = noise_rel * range + noise_abs` (ToF cameras' noise
//! grows with range, a LiDAR's is about constant) scales its residual; the standardised residual has a
//! Huber loss (quadratic to `huber`, then linear), and a point farther than `cutoff` from every seen
//! part (`max(cutoff_sigmas * sigma, min_cutoff)`) counts as an outlier and is ignored: a stray point of
//! the wall behind, a flying pixel, a part of the robot that its box only bounds. A weak prior on the
//! starting pose keeps directions that no face constrains (along a face seen head-on) where they
//! started instead of letting them drift.

use nalgebra::{Matrix4, Vector4};

use crate::grid::P3;
use crate::surfaces::{Contact, Surface, V3};

/// A step that lowers the cost by less than this share of it ends the fit (Ceres' default function
/// tolerance). Where the cost is flat along a direction, such as the yaw of a box fitted to a round robot,
/// the steps keep walking along it at next to no gain: 23 iterations on average and 28% of fits at the cap
/// of 30, on a Turtlebot given as its datasheet box (bench_threads' frames); with the tolerance 16, 25% less
/// time, the fitted positions within 0.06 mm of the walk's end in nine fits of ten.
const COST_TOLERANCE: f64 = 1e-6;

/// Constants of one fit.
#[derive(Clone, Copy, Debug)]
pub struct FitOptions {
    /// Which of (x, y, z, yaw) are fitted; the others keep their starting value.
    pub free: [bool; 4],
    pub noise_rel: f64,
    pub noise_abs: f64,
    /// Huber threshold on the standardised residual.
    pub huber: f64,
    pub cutoff_sigmas: f64,
    pub min_cutoff: f64,
    /// Standard deviations of the prior on the starting position (m) and yaw (rad).
    pub prior_position: f64,
    pub prior_yaw: f64,
    pub max_iterations: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            free: [true, true, false, true],
            noise_rel: 0.005,
            noise_abs: 0.005,
            huber: 1.345,
            cutoff_sigmas: 4.0,
            min_cutoff: 0.02,
            prior_position: 0.1,
            prior_yaw: 0.3,
            max_iterations: 30,
        }
    }
}

/// The fitted pose and what it says about itself.
#[derive(Clone, Debug)]
pub struct FitResult {
    /// (x, y, z, yaw): the centre of the surface's bounding box and the heading of its x axis.
    pub pose: [f64; 4],
    /// Covariance of the pose (zero rows and columns for the fixed parameters), scaled by the reduced
    /// chi-square where it exceeds 1 (the points scatter more than their noise says).
    pub covariance: [[f64; 4]; 4],
    /// RMS distance (m) of the inliers to the surface.
    pub rms: f64,
    /// RMS of the inliers' distances in units of their noise: about 0.6 where the robot is its model's
    /// surface (range noise along slanted rays is partly across the surface), clearly more where the
    /// model only bounds it (a humanoid, a drone's arms in its box).
    pub normalized_rms: f64,
    /// Mean signed residual of the inliers over their RMS (-1..1): about 0 where the points scatter about
    /// the surface, clearly negative where most lie inside it (a model that only bounds the robot).
    pub skew: f64,
    pub inliers: usize,
    pub iterations: usize,
    pub converged: bool,
    /// The robust cost of the points at the fitted pose (the prior's not included): what tells the best of
    /// several starts.
    pub cost: f64,
}

struct Eval {
    cost: f64,
    h: Matrix4<f64>,
    g: Vector4<f64>,
    inliers: usize,
    sq: f64,
    sq_std: f64,
    sum: f64,
    chi2: f64,
}

/// Huber loss of the standardised residual `e`, truncated (constant) beyond `c`.
fn loss(e: f64, k: f64, c: f64) -> f64 {
    let a = e.abs().min(c);
    if a <= k {
        0.5 * a * a
    } else {
        k * a - 0.5 * k * k
    }
}

fn evaluate<S: Surface + ?Sized>(
    points: &[P3],
    sigmas: &[f64],
    surface: &S,
    views_world: &[V3],
    pose: &[f64; 4],
    o: &FitOptions,
) -> Eval {
    let (s, c) = pose[3].sin_cos();
    let center = V3::new(pose[0], pose[1], pose[2]);
    // Body frame: q = R(yaw)^T (p - centre).
    let to_body = |p: &V3| {
        let d = p - center;
        V3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z)
    };
    let views: Vec<V3> = views_world.iter().map(to_body).collect();
    let parts = surface.seen_parts(&views);
    // d q / d (x, y, z) = -R^T e_j
    let dx = V3::new(-c, s, 0.0);
    let dy = V3::new(-s, -c, 0.0);
    let dz = V3::new(0.0, 0.0, -1.0);
    let mut ev = Eval {
        cost: 0.0,
        h: Matrix4::zeros(),
        g: Vector4::zeros(),
        inliers: 0,
        sq: 0.0,
        sq_std: 0.0,
        sum: 0.0,
        chi2: 0.0,
    };
    for (p, &sigma) in points.iter().zip(sigmas) {
        let q = to_body(&V3::new(p[0] as f64, p[1] as f64, p[2] as f64));
        let cutoff_m = (o.cutoff_sigmas * sigma).max(o.min_cutoff);
        let c_std = cutoff_m / sigma;
        let Some(contact) =
            ray_contact(surface, &q, &views).or_else(|| surface.nearest_in(&q, &views, parts))
        else {
            ev.cost += loss(c_std, o.huber, c_std);
            continue;
        };
        let r = contact.residual(&q);
        let e = r / sigma;
        ev.cost += loss(e, o.huber, c_std);
        if r.abs() > cutoff_m {
            continue; // an outlier: no pull
        }
        let w = if e.abs() <= o.huber {
            1.0
        } else {
            o.huber / e.abs()
        } / (sigma * sigma);
        let u = contact.dir;
        let dyaw = V3::new(q.y, -q.x, 0.0);
        let j = Vector4::new(u.dot(&dx), u.dot(&dy), u.dot(&dz), u.dot(&dyaw));
        let j = Vector4::from_fn(|i, _| if o.free[i] { j[i] } else { 0.0 });
        ev.h += w * j * j.transpose();
        ev.g += w * r * j;
        ev.inliers += 1;
        ev.sq += r * r;
        ev.sq_std += e * e;
        ev.sum += r;
        ev.chi2 += w * r * r;
    }
    ev
}

/// The contact with the part the point's ray enters (`Surface::ray_contact`): of the views whose ray
/// enters the surface, the one that leaves the point the smallest residual (the sensor that most likely
/// measured it); None where no view's does.
fn ray_contact<S: Surface + ?Sized>(surface: &S, q: &V3, views: &[V3]) -> Option<Contact> {
    views
        .iter()
        .filter_map(|v| surface.ray_contact(q, v))
        .min_by(|a, b| a.residual(q).abs().total_cmp(&b.residual(q).abs()))
}

/// The prior's information (diagonal) and its cost and gradient at `pose` relative to `start`.
fn prior(pose: &[f64; 4], start: &[f64; 4], o: &FitOptions) -> (Matrix4<f64>, Vector4<f64>, f64) {
    let mut info = Matrix4::zeros();
    let mut g = Vector4::zeros();
    let mut cost = 0.0;
    for i in 0..4 {
        if !o.free[i] {
            continue;
        }
        let std = if i == 3 {
            o.prior_yaw
        } else {
            o.prior_position
        };
        let d = if i == 3 {
            wrap(pose[i] - start[i])
        } else {
            pose[i] - start[i]
        };
        info[(i, i)] = 1.0 / (std * std);
        g[i] = d / (std * std);
        cost += 0.5 * d * d / (std * std);
    }
    (info, g, cost)
}

pub(crate) fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

/// Each point's range noise: from its nearest viewpoint (the frame's origin without one).
fn noise(points: &[P3], views: &[V3], o: &FitOptions) -> Vec<f64> {
    points
        .iter()
        .map(|p| {
            let p = V3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            let range = views
                .iter()
                .map(|v| (p - v).norm())
                .fold(f64::INFINITY, f64::min);
            let range = if range.is_finite() { range } else { p.norm() };
            (o.noise_rel * range + o.noise_abs).max(1e-4)
        })
        .collect()
}

/// The largest distance (m) from the surface at which any of `points` is still an inlier.
pub fn max_cutoff(points: &[P3], viewpoints: &[V3], o: &FitOptions) -> f64 {
    let origin = [V3::zeros()];
    let views = if viewpoints.is_empty() {
        &origin[..]
    } else {
        viewpoints
    };
    noise(points, views, o)
        .into_iter()
        .fold(o.min_cutoff, |m, sigma| m.max(o.cutoff_sigmas * sigma))
}

/// Fits `surface` to `points` from the pose `start` seen from `viewpoints` (world frame; the origin
/// when empty). None without any inlier at the start.
///
/// Generic over the surface, so that each kind's nearest-part search is compiled into the loop over the
/// points (through `dyn Surface` every point paid a call, and its contact's return through memory).
pub fn fit_pose<S: Surface + ?Sized>(
    points: &[P3],
    surface: &S,
    start: [f64; 4],
    viewpoints: &[V3],
    o: &FitOptions,
) -> Option<FitResult> {
    let origin = [V3::zeros()];
    let views = if viewpoints.is_empty() {
        &origin[..]
    } else {
        viewpoints
    };
    let sigmas = noise(points, views, o);
    let free: Vec<usize> = (0..4).filter(|&i| o.free[i]).collect();
    let mut pose = start;
    let mut ev = evaluate(points, &sigmas, surface, views, &pose, o);
    if ev.inliers == 0 {
        return None;
    }
    let (mut pinfo, mut pg, mut pcost) = prior(&pose, &start, o);
    let mut lambda = 1e-3;
    let mut converged = free.is_empty();
    let mut iterations = 0;
    while !converged && iterations < o.max_iterations {
        iterations += 1;
        let h = ev.h + pinfo;
        let g = ev.g + pg;
        let mut a = h;
        for &i in &free {
            a[(i, i)] += lambda * h[(i, i)];
        }
        for i in 0..4 {
            if !o.free[i] {
                a[(i, i)] = 1.0; // fixed parameters: an identity row, a zero step
            }
        }
        let Some(step) = a.cholesky().map(|ch| ch.solve(&(-g))) else {
            lambda *= 10.0;
            continue;
        };
        let mut next = pose;
        for &i in &free {
            next[i] += step[i];
        }
        next[3] = wrap(next[3]);
        let nev = evaluate(points, &sigmas, surface, views, &next, o);
        let (ninfo, ng, ncost) = prior(&next, &start, o);
        if nev.inliers > 0 && nev.cost + ncost <= ev.cost + pcost {
            let before = ev.cost + pcost;
            pose = next;
            ev = nev;
            (pinfo, pg, pcost) = (ninfo, ng, ncost);
            lambda = (lambda * 0.3).max(1e-9);
            let small_move = step.fixed_rows::<3>(0).norm() < 1e-6 && step[3].abs() < 1e-6;
            let small_gain = before - (ev.cost + pcost) <= COST_TOLERANCE * before;
            converged = small_move || small_gain;
        } else {
            lambda *= 10.0;
            if lambda > 1e8 {
                converged = true; // no step lowers the cost: a minimum
            }
        }
    }
    let info = ev.h + pinfo;
    let mut reduced = Matrix4::identity();
    for &i in &free {
        for &k in &free {
            reduced[(i, k)] = info[(i, k)];
        }
    }
    let dof = ev.inliers.saturating_sub(free.len()).max(1) as f64;
    let scale = (ev.chi2 / dof).max(1.0);
    let mut covariance = [[0.0; 4]; 4];
    if let Some(inv) = reduced.try_inverse() {
        for &i in &free {
            for &k in &free {
                covariance[i][k] = inv[(i, k)] * scale;
            }
        }
    }
    Some(FitResult {
        pose,
        covariance,
        rms: (ev.sq / ev.inliers.max(1) as f64).sqrt(),
        normalized_rms: (ev.sq_std / ev.inliers.max(1) as f64).sqrt(),
        skew: ev.sum / (ev.sq * ev.inliers.max(1) as f64).sqrt().max(1e-12),
        inliers: ev.inliers,
        iterations,
        converged,
        cost: ev.cost,
    })
}
