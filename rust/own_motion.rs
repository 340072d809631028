//! A moving object's velocity from its own points' measurement times.
//!
//! The motion compensation of [`crate::deskew`] needs a robot's velocity, which a track only knows after a
//! few measurements: a drone taking off from where it stood (part of the background) is a streak in its
//! first integrated windows, fits no model and so never gets a track. Its points carry their measurement
//! times, and a rigid object moving at `v` puts the points it returns at time `t` around `c + v t`: the
//! least-squares slope of the points' coordinates against their times, over a box around the streak, is
//! the object's velocity, and the residuals say how well it is known (the spread of the object's surface
//! around its centre is the noise). A static object gives a slope within that noise.
//!
//! The sums are taken over fixed chunks of the cloud and added in chunk order, so the result does not
//! depend on the number of threads.

use rayon::prelude::*;

use crate::grid::P3;

/// A region of the cloud: a yaw-only box (centre, half extents along its axes, yaw).
#[derive(Clone, Copy, Debug)]
pub struct Region {
    pub center: [f64; 3],
    pub half: [f64; 3],
    pub yaw: f64,
}

/// The motion of the points in one region: how many, the mean and standard deviation of their times, the
/// mean point, the velocity (slope of position against time) and its standard error per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    pub n: usize,
    pub t_mean: f64,
    pub t_std: f64,
    pub mean: [f64; 3],
    pub velocity: [f64; 3],
    pub velocity_std: [f64; 3],
}

/// Fixed chunk of points summed together: the order of the additions does not depend on the threads.
const CHUNK: usize = 4096;

#[derive(Clone, Copy, Default)]
struct Sums {
    n: f64,
    t: f64,
    tt: f64,
    x: [f64; 3],
    xx: [f64; 3],
    xt: [f64; 3],
}

impl Sums {
    fn add(mut self, o: &Sums) -> Sums {
        self.n += o.n;
        self.t += o.t;
        self.tt += o.tt;
        for k in 0..3 {
            self.x[k] += o.x[k];
            self.xx[k] += o.xx[k];
            self.xt[k] += o.xt[k];
        }
        self
    }
}

fn chunk_sums(points: &[P3], times: &[f32], r: &Region) -> Sums {
    let (c, s) = (r.yaw.cos(), r.yaw.sin());
    let mut out = Sums::default();
    for (p, &t) in points.iter().zip(times) {
        // Coordinates relative to the region's centre: small numbers, well-conditioned sums.
        let d = [
            p[0] as f64 - r.center[0],
            p[1] as f64 - r.center[1],
            p[2] as f64 - r.center[2],
        ];
        let along = c * d[0] + s * d[1];
        let across = -s * d[0] + c * d[1];
        if along.abs() > r.half[0] || across.abs() > r.half[1] || d[2].abs() > r.half[2] {
            continue;
        }
        let t = t as f64;
        out.n += 1.0;
        out.t += t;
        out.tt += t * t;
        for (k, dk) in d.iter().enumerate() {
            out.x[k] += dk;
            out.xx[k] += dk * dk;
            out.xt[k] += dk * t;
        }
    }
    out
}

fn motion_of(s: &Sums, r: &Region) -> Motion {
    let n = s.n;
    if n < 1.0 {
        return Motion {
            n: 0,
            t_mean: 0.0,
            t_std: 0.0,
            mean: r.center,
            velocity: [0.0; 3],
            velocity_std: [f64::INFINITY; 3],
        };
    }
    let t_mean = s.t / n;
    let stt = (s.tt - s.t * t_mean).max(0.0);
    let mut mean = [0.0; 3];
    let mut velocity = [0.0; 3];
    let mut velocity_std = [f64::INFINITY; 3];
    for k in 0..3 {
        let x_mean = s.x[k] / n;
        mean[k] = r.center[k] + x_mean;
        let sxx = (s.xx[k] - s.x[k] * x_mean).max(0.0);
        let sxt = s.xt[k] - s.x[k] * t_mean;
        if stt > 0.0 && n > 2.0 {
            velocity[k] = sxt / stt;
            let residual = (sxx - velocity[k] * sxt).max(0.0) / (n - 2.0);
            velocity_std[k] = (residual / stt).sqrt();
        }
    }
    Motion {
        n: n as usize,
        t_mean,
        t_std: (stt / n).sqrt(),
        mean,
        velocity,
        velocity_std,
    }
}

/// The motion of the points of `points` inside each region (see the module docstring). `times[i]`: point
/// i's measurement time minus the cloud's stamp (s).
pub fn region_motion(points: &[P3], times: &[f32], regions: &[Region]) -> Vec<Motion> {
    assert_eq!(points.len(), times.len(), "one time per point");
    regions
        .iter()
        .map(|r| {
            let chunks: Vec<Sums> =
                if crate::par::workers() > 1 && points.len() >= crate::par::MIN_PARALLEL {
                    crate::par::install(|| {
                        points
                            .par_chunks(CHUNK)
                            .zip(times.par_chunks(CHUNK))
                            .map(|(p, t)| chunk_sums(p, t, r))
                            .collect()
                    })
                } else {
                    points
                        .chunks(CHUNK)
                        .zip(times.chunks(CHUNK))
                        .map(|(p, t)| chunk_sums(p, t, r))
                        .collect()
                };
            let total = chunks.iter().fold(Sums::default(), |a, b| a.add(b));
            motion_of(&total, r)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn region(center: [f64; 3], half: f64) -> Region {
        Region {
            center,
            half: [half; 3],
            yaw: 0.0,
        }
    }

    #[test]
    fn a_streak_gives_its_velocity_and_a_static_patch_none() {
        // Points of an object moving at (0.5, 0, 0.8) m/s, sampled at times -0.2..0.2 s on a 4 cm cube's
        // surface (a fixed pattern cycled), and a static patch beside it.
        let mut u = crate::test_rng::uniform(3);
        let mut pts = Vec::new();
        let mut times = Vec::new();
        for i in 0..400 {
            let t = -0.2 + 0.4 * (i as f64) / 399.0;
            let off = [0.04 * u() - 0.02, 0.04 * u() - 0.02, 0.04 * u() - 0.02];
            pts.push([
                (1.0 + 0.5 * t + off[0] as f64) as f32,
                off[1],
                (1.0 + 0.8 * t + off[2] as f64) as f32,
            ]);
            times.push(t as f32);
            pts.push([3.0 + off[0], off[1], 1.0 + off[2]]);
            times.push(t as f32);
        }
        let m = region_motion(
            &pts,
            &times,
            &[region([1.0, 0.0, 1.0], 0.3), region([3.0, 0.0, 1.0], 0.3)],
        );
        assert_eq!(m[0].n, 400);
        assert!((m[0].velocity[0] - 0.5).abs() < 4.0 * m[0].velocity_std[0]);
        assert!((m[0].velocity[2] - 0.8).abs() < 4.0 * m[0].velocity_std[2]);
        assert!(m[0].velocity_std[0] < 0.02, "{:?}", m[0]);
        assert!((m[0].t_mean).abs() < 1e-6 && (m[0].t_std - 0.1158).abs() < 1e-3);
        // The static patch: no velocity beyond its noise, its mean where it is.
        for k in 0..3 {
            assert!(m[1].velocity[k].abs() < 4.0 * m[1].velocity_std[k]);
        }
        assert!((m[1].mean[0] - 3.0).abs() < 0.005);
    }

    #[test]
    fn exact_line_matches_hand_computed_slope() {
        // Three points on x = 2 t + 1 at t = -1, 0, 1 (and y = z = 0): slope 2, no residual.
        let pts = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let times = [-1.0, 0.0, 1.0];
        let m = region_motion(&pts, &times, &[region([1.0, 0.0, 0.0], 5.0)]);
        assert_eq!(m[0].n, 3);
        assert!((m[0].velocity[0] - 2.0).abs() < 1e-12);
        assert!(m[0].velocity_std[0] < 1e-9);
        assert!((m[0].mean[0] - 1.0).abs() < 1e-12);
        assert!((m[0].t_std - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn an_empty_region_has_no_motion() {
        let m = region_motion(&[[0.0, 0.0, 0.0]], &[0.0], &[region([5.0, 5.0, 5.0], 0.1)]);
        assert_eq!(m[0].n, 0);
        assert!(m[0].velocity_std[0].is_infinite());
    }

    #[test]
    fn threads_do_not_change_the_result() {
        let mut u = crate::test_rng::uniform(11);
        let pts: Vec<P3> = (0..50000)
            .map(|_| [2.0 * u() - 1.0, 2.0 * u() - 1.0, 2.0 * u()])
            .collect();
        let times: Vec<f32> = (0..50000).map(|_| 0.5 * u() - 0.25).collect();
        let regions = [region([0.0, 0.0, 1.0], 0.5), region([0.5, 0.5, 0.5], 0.3)];
        let one = crate::par::run_with(1, || region_motion(&pts, &times, &regions));
        let two = crate::par::run_with(2, || region_motion(&pts, &times, &regions));
        assert_eq!(one, two);
        assert!(one[0].n > 1000);
    }
}
