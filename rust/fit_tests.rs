//! The model fit against poses it must recover: boxes and cylinders seen from one and from two sides,
//! under range noise along the view rays and with outliers, and a face seen head-on.

use crate::fit::{fit_pose, FitOptions};
use crate::grid::P3;
use crate::ground::SplitMix64;
use crate::surfaces::{BoxSurface, CylinderSurface, Surface, V3};

struct Rng(SplitMix64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        (self.0.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Points of `surface` at `pose` as sensors at `views` see them: samples of the body frame's
/// `[-extent, extent]` box projected onto the nearest seen part, kept where the part faces the sensor,
/// then moved along the view ray by range noise (`noise` m), plus `outliers` points scattered up to
/// 0.3 m around the robot.
#[allow(clippy::too_many_arguments)]
fn seen_points(
    surface: &dyn Surface,
    extent: [f64; 3],
    pose: [f64; 4],
    views: &[V3],
    n: usize,
    noise: f64,
    outliers: usize,
    seed: u64,
) -> Vec<P3> {
    let mut rng = Rng(SplitMix64(seed));
    let (s, c) = pose[3].sin_cos();
    let centre = V3::new(pose[0], pose[1], pose[2]);
    let to_world = |q: V3| centre + V3::new(c * q.x - s * q.y, s * q.x + c * q.y, q.z);
    let to_body = |p: V3| {
        let d = p - centre;
        V3::new(c * d.x + s * d.y, -s * d.x + c * d.y, d.z)
    };
    let body_views: Vec<V3> = views.iter().map(|&v| to_body(v)).collect();
    let mut out = Vec::new();
    while out.len() < n {
        let q = V3::from_fn(|i, _| (2.0 * rng.uniform() - 1.0) * extent[i]);
        let Some(k) = surface.nearest_seen(&q, &body_views) else {
            continue;
        };
        let on = k.at;
        let view = views[rng.0.next() as usize % views.len()];
        let p = to_world(on);
        let ray = (p - view).normalize();
        if ray.dot(&to_world_dir(&k.dir, s, c)) >= -0.05 {
            continue; // this sensor does not see this part
        }
        let p = p + ray * (noise * rng.normal());
        out.push([p.x as f32, p.y as f32, p.z as f32]);
    }
    for _ in 0..outliers {
        let q = V3::from_fn(|i, _| (2.0 * rng.uniform() - 1.0) * (extent[i] + 0.3));
        let p = to_world(q);
        out.push([p.x as f32, p.y as f32, p.z as f32]);
    }
    out
}

fn to_world_dir(d: &V3, s: f64, c: f64) -> V3 {
    V3::new(c * d.x - s * d.y, s * d.x + c * d.y, d.z)
}

fn options(noise: f64) -> FitOptions {
    FitOptions {
        noise_rel: 0.0,
        noise_abs: noise,
        ..FitOptions::default()
    }
}

fn error(got: &[f64; 4], want: &[f64; 4]) -> (f64, f64) {
    let d = ((got[0] - want[0]).powi(2) + (got[1] - want[1]).powi(2) + (got[2] - want[2]).powi(2))
        .sqrt();
    (d, crate::fit::wrap(got[3] - want[3]).abs())
}

const CART: BoxSurface = BoxSurface {
    half: [0.35, 0.2, 0.15],
};

#[test]
fn recovers_a_box_seen_from_one_corner_under_noise() {
    let truth = [2.0, 1.0, 0.15, 0.4];
    let views = [V3::new(0.0, 0.0, 1.2)];
    let pts = seen_points(&CART, [0.4, 0.25, 0.2], truth, &views, 3000, 0.01, 0, 1);
    let start = [2.05, 0.96, 0.15, 0.45];
    let r = fit_pose(&pts, &CART, start, &views, &options(0.01)).unwrap();
    let (d, a) = error(&r.pose, &truth);
    assert!(
        d < 0.003 && a < 0.01,
        "position off by {d} m, yaw by {a} rad: {:?}",
        r.pose
    );
    assert!(r.converged);
    // Noise along slanted view rays is shorter across the faces: the residuals are a part of the 1 cm.
    assert!(
        r.rms > 0.004 && r.rms < 0.012,
        "rms {} for 1 cm noise",
        r.rms
    );
    // The covariance says about as much: a few millimetres at most, positive on the free parameters.
    assert!(r.covariance[0][0] > 0.0 && r.covariance[0][0].sqrt() < 0.003);
    assert_eq!(r.covariance[2][2], 0.0); // z was held
}

#[test]
fn recovers_a_box_seen_from_two_sides_with_twenty_percent_outliers() {
    let truth = [1.0, -0.5, 0.15, -0.3];
    let views = [V3::new(-1.5, -2.0, 1.0), V3::new(3.0, 1.0, 1.0)];
    let pts = seen_points(&CART, [0.4, 0.25, 0.2], truth, &views, 2000, 0.008, 500, 2);
    let start = [0.96, -0.45, 0.15, -0.25];
    let r = fit_pose(&pts, &CART, start, &views, &options(0.008)).unwrap();
    let (d, a) = error(&r.pose, &truth);
    assert!(
        d < 0.004 && a < 0.01,
        "position off by {d} m, yaw by {a} rad: {:?}",
        r.pose
    );
    assert!(
        r.inliers < 2500 && r.inliers > 1700,
        "{} inliers",
        r.inliers
    );
}

#[test]
fn fits_height_when_free() {
    let truth = [0.5, 0.5, 1.4, 0.2];
    let views = [V3::new(-2.0, 0.0, 2.0)];
    let drone = BoxSurface {
        half: [0.2, 0.2, 0.05],
    };
    let pts = seen_points(&drone, [0.25, 0.25, 0.1], truth, &views, 1500, 0.005, 0, 3);
    let o = FitOptions {
        free: [true; 4],
        ..options(0.005)
    };
    let r = fit_pose(&pts, &drone, [0.52, 0.48, 1.42, 0.2], &views, &o).unwrap();
    let (d, _) = error(&r.pose, &truth);
    assert!(d < 0.003, "off by {d}: {:?}", r.pose);
}

#[test]
fn recovers_a_cylinder_where_the_box_of_its_points_is_pulled_toward_the_sensor() {
    let base = CylinderSurface {
        radius: 0.177,
        half_height: 0.177,
    };
    let truth = [3.0, 0.5, 0.177, 0.0];
    let views = [V3::new(0.0, 0.0, 1.0)];
    let pts = seen_points(&base, [0.2, 0.2, 0.2], truth, &views, 3000, 0.02, 0, 4);
    let o = FitOptions {
        free: [true, true, false, false],
        ..options(0.02)
    };
    let r = fit_pose(&pts, &base, [2.97, 0.52, 0.177, 0.0], &views, &o).unwrap();
    let (d, _) = error(&r.pose, &truth);
    assert!(d < 0.004, "off by {d}: {:?}", r.pose);
}

#[test]
fn a_face_seen_head_on_does_not_drift_along_itself() {
    // Only the -x face is seen, straight on: nothing but its edges says where the box lies along y.
    let truth = [2.0, 0.0, 0.15, 0.0];
    let views = [V3::new(0.0, 0.0, 0.15)];
    let pts = seen_points(&CART, [0.4, 0.25, 0.2], truth, &views, 2000, 0.01, 0, 5);
    let start = [1.98, 0.003, 0.15, 0.0];
    let r = fit_pose(&pts, &CART, start, &views, &options(0.01)).unwrap();
    assert!((r.pose[0] - truth[0]).abs() < 0.002, "{:?}", r.pose);
    assert!(
        (r.pose[1] - start[1]).abs() < 0.005,
        "drifted along the face: {:?}",
        r.pose
    );
}

#[test]
fn nothing_near_a_seen_face_is_no_fit() {
    let views = [V3::new(0.0, 0.0, 1.0)];
    let far: Vec<P3> = vec![[10.0, 10.0, 0.0]; 5];
    assert!(fit_pose(&far, &CART, [2.0, 0.0, 0.15, 0.0], &views, &options(0.01)).is_none());
    assert!(fit_pose(&[], &CART, [2.0, 0.0, 0.15, 0.0], &views, &options(0.01)).is_none());
}

#[test]
fn the_cost_is_the_points_robust_loss_at_the_fitted_pose() {
    // Nothing free: the pose stays where it starts, and the cost is the Huber loss of each point's residual in
    // noise widths (1 cm), truncated at the cutoff (4 widths), by hand (to the points' f32 rounding).
    let b = BoxSurface {
        half: [0.35, 0.2, 0.15],
    };
    let views = [V3::new(0.0, 0.0, 0.15)]; // sees only the -x face, at x = 1.65
    let pts: Vec<P3> = vec![
        [1.65, 0.0, 0.15],   // on the face: 0
        [1.64, 0.05, 0.15],  // 1 width in front: 0.5
        [1.62, -0.05, 0.15], // 3 widths: 1.345 * 3 - 1.345^2 / 2
        [1.0, 0.0, 0.15],    // beyond the cutoff: as at 4 widths
    ];
    let o = FitOptions {
        free: [false; 4],
        ..options(0.01)
    };
    let r = fit_pose(&pts, &b, [2.0, 0.0, 0.15, 0.0], &views, &o).unwrap();
    let k = 1.345;
    let want = 0.5 + (3.0 * k - 0.5 * k * k) + (4.0 * k - 0.5 * k * k);
    assert!((r.cost - want).abs() < 1e-5, "{} vs {want}", r.cost); // f32 points
    assert_eq!(r.inliers, 3);
}

#[test]
fn a_box_fitted_to_a_round_robot_stops_where_the_cost_is_flat() {
    // A Turtlebot given as its datasheet box: nothing on the cylinder shows the box's yaw, the cost is flat
    // along it, and the fit stops once a step gains less than the cost tolerance instead of walking along
    // the flat direction to the iteration cap. Its centre is the cylinder's all the same.
    let cylinder = CylinderSurface {
        radius: 0.177,
        half_height: 0.177,
    };
    let datasheet = BoxSurface {
        half: [0.18, 0.177, 0.177],
    };
    let views = [V3::new(0.0, 0.0, 1.0)];
    let mut iterations = Vec::new();
    for seed in 0..8u64 {
        let truth = [2.0 + 0.1 * seed as f64, 0.5, 0.177, 0.0];
        let pts = seen_points(
            &cylinder,
            [0.2, 0.2, 0.2],
            truth,
            &views,
            400,
            0.01,
            0,
            seed,
        );
        let start = [
            truth[0] + 0.03,
            truth[1] - 0.02,
            truth[2],
            0.3 * seed as f64,
        ];
        let r = fit_pose(&pts, &datasheet, start, &views, &options(0.01)).unwrap();
        assert!(
            r.converged,
            "seed {seed}: stopped at the cap after {} iterations",
            r.iterations
        );
        let d = ((r.pose[0] - truth[0]).powi(2) + (r.pose[1] - truth[1]).powi(2)).sqrt();
        assert!(d < 0.04, "seed {seed}: centre off by {d} m: {:?}", r.pose);
        iterations.push(r.iterations);
    }
    assert!(
        iterations
            .iter()
            .all(|&n| n < FitOptions::default().max_iterations),
        "iterations {iterations:?}"
    );
}
