//! Motion compensation of an integrated cloud near moving robots.
//!
//! A cloud merged over a window (a rosette LiDAR integrated over 0.1-0.5 s) shows a moving robot smeared
//! along its path: a drone flying at 1 m/s over 0.5 s is a 50 cm streak, whose box fits no model. Each
//! point carries the time it was measured at (relative to the cloud's stamp); a point that lies on a
//! robot's predicted path at its own time — within `radius` of `center + velocity * time` — is moved to
//! where that surface was at the stamp: `p - velocity * time`. Points away from every robot's path (the
//! static scene) are left where they are. A point near the paths of several robots goes with the nearest.

use rayon::prelude::*;

use crate::grid::P3;

/// One robot's motion over the window: its predicted centre at the cloud's stamp, its velocity, and how
/// far from its centre its points may lie (half its diagonal plus the prediction's uncertainty).
#[derive(Clone, Copy, Debug)]
pub struct Mover {
    pub center: [f64; 3],
    pub velocity: [f64; 3],
    pub radius: f64,
}

fn moved(p: &P3, t: f32, movers: &[Mover]) -> P3 {
    let t = t as f64;
    let mut best: Option<(f64, &Mover)> = None;
    for m in movers {
        let d2: f64 = (0..3)
            .map(|k| p[k] as f64 - (m.center[k] + m.velocity[k] * t))
            .map(|d| d * d)
            .sum();
        if d2 <= m.radius * m.radius && best.is_none_or(|(b, _)| d2 < b) {
            best = Some((d2, m));
        }
    }
    match best {
        None => *p,
        Some((_, m)) => [
            (p[0] as f64 - m.velocity[0] * t) as f32,
            (p[1] as f64 - m.velocity[1] * t) as f32,
            (p[2] as f64 - m.velocity[2] * t) as f32,
        ],
    }
}

/// The cloud with the points on each mover's path moved to the stamp (see the module docstring), and how
/// many were moved. `times[i]` is point i's measurement time minus the cloud's stamp (s).
pub fn deskew(points: &[P3], times: &[f32], movers: &[Mover]) -> (Vec<P3>, usize) {
    assert_eq!(points.len(), times.len(), "one time per point");
    let out: Vec<P3> = if crate::par::workers() > 1 && points.len() >= crate::par::MIN_PARALLEL {
        crate::par::install(|| {
            points
                .par_iter()
                .zip(times.par_iter())
                .map(|(p, &t)| moved(p, t, movers))
                .collect()
        })
    } else {
        points
            .iter()
            .zip(times)
            .map(|(p, &t)| moved(p, t, movers))
            .collect()
    };
    let n = out.iter().zip(points).filter(|(a, b)| a != b).count();
    (out, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_streak_on_the_path_collapses_to_the_stamp_and_the_scene_stays() {
        // A point measured 0.4 s before the stamp, where a robot moving at +1 m/s in x was then (0.4 m
        // behind its stamp position), goes to the robot's stamp position; a static point 2 m away stays.
        let m = Mover {
            center: [1.0, 0.0, 0.5],
            velocity: [1.0, 0.0, 0.0],
            radius: 0.2,
        };
        let pts = vec![[0.6, 0.05, 0.5], [3.0, 0.0, 0.5], [1.0, 0.0, 0.5]];
        let times = vec![-0.4, -0.4, 0.0];
        let (out, n) = deskew(&pts, &times, &[m]);
        assert_eq!(n, 1);
        assert!((out[0][0] - 1.0).abs() < 1e-6 && (out[0][1] - 0.05).abs() < 1e-6);
        assert_eq!(out[1], pts[1]);
        assert_eq!(out[2], pts[2]);
    }

    #[test]
    fn a_point_off_the_path_at_its_own_time_is_not_moved() {
        // At t = -0.4 the robot was at x = 0.6: a point at x = 1.0 then is 0.4 m from it, outside 0.2 m,
        // although it lies at the robot's stamp position.
        let m = Mover {
            center: [1.0, 0.0, 0.0],
            velocity: [1.0, 0.0, 0.0],
            radius: 0.2,
        };
        let (out, n) = deskew(&[[1.0, 0.0, 0.0]], &[-0.4], &[m]);
        assert_eq!(n, 0);
        assert_eq!(out[0], [1.0, 0.0, 0.0]);
    }

    #[test]
    fn the_nearest_mover_takes_a_shared_point() {
        let a = Mover {
            center: [0.0, 0.0, 0.0],
            velocity: [1.0, 0.0, 0.0],
            radius: 1.0,
        };
        let b = Mover {
            center: [0.5, 0.0, 0.0],
            velocity: [0.0, 1.0, 0.0],
            radius: 1.0,
        };
        let (out, _) = deskew(&[[0.45, 0.0, 0.0]], &[-0.1], &[a, b]);
        // Distances at t=-0.1: to a's (-0.1, 0, 0): 0.55; to b's (0.5, -0.1, 0): ~0.11 -> b moves it.
        assert!((out[0][0] - 0.45).abs() < 1e-6 && (out[0][1] - 0.1).abs() < 1e-6);
    }

    #[test]
    fn threads_do_not_change_the_result() {
        let mut u = crate::test_rng::uniform(7);
        let pts: Vec<P3> = (0..20000)
            .map(|_| [4.0 * u() - 2.0, 4.0 * u() - 2.0, 2.0 * u()])
            .collect();
        let times: Vec<f32> = (0..20000).map(|_| -0.5 * u()).collect();
        let movers = [Mover {
            center: [0.0, 0.0, 1.0],
            velocity: [0.8, -0.3, 0.2],
            radius: 0.6,
        }];
        let one = crate::par::run_with(1, || deskew(&pts, &times, &movers));
        let two = crate::par::run_with(2, || deskew(&pts, &times, &movers));
        assert_eq!(one, two);
        assert!(one.1 > 100);
    }
}
