//! Flying pixels: ranges that a ToF pixel on a depth edge interpolates between the near and the far surface.
//!
//! A pixel whose footprint straddles a depth edge integrates light from both sides and returns a range in
//! between, on its own view ray: a point floating in the air behind the near object. Raw cameras (no
//! driver filter) return such a range for about a third of their edge pixels; the tracker then sees a
//! robot's box reach along the view rays toward the wall behind it, and the box no longer fits the robot.
//!
//! The test is local and geometric. Two neighbouring pixels (view rays `phi` apart, ranges `r1`, `r2`) lie
//! on one surface when their ranges differ by no more than a surface seen `max_incidence` off its normal
//! allows, `min(r1, r2) * phi * tan(max_incidence)`, plus the range noise of both,
//! `sigmas * sqrt(2) * (noise_rel * r + noise_abs)`. A pixel is *supported* by its neighbours when two on
//! opposite sides agree with it (the pixel continues a surface across it; a surface seen more obliquely than
//! `max_incidence` still has such a pair along its iso-range direction) or when at least `min_support` of
//! them do (an edge or corner pixel of a surface, whose other side is the background). A flying pixel
//! agrees with neither surface; it is dropped when it is not supported and at least one neighbour
//! disagrees with it (a pixel with no neighbours at all gives no evidence and is kept). Further passes
//! repeat the test without the pixels dropped before, so interpolated pixels side by side that happened to
//! agree with each other lose that support. (The price: a surface seen more obliquely than
//! `max_incidence`, held only by its neighbours along one direction, loses a pixel at its border per pass.)
//!
//! Organised clouds are tested on their image grid (eight neighbours). Unorganised clouds have no grid; their
//! neighbours are the `k` points nearest in view direction (unit vectors from the sensor), searched within a
//! few times the cloud's typical angular spacing, so that the same test applies whatever the scan pattern.

use crate::grid::{Grid, P3};

/// The thresholds of the test (see the module documentation).
#[derive(Clone, Copy, Debug)]
pub struct JumpParams {
    pub tan_incidence: f32,
    pub noise_rel: f32,
    pub noise_abs: f32,
    pub sigmas: f32,
    pub min_support: usize,
    pub passes: usize,
}

const NIL: u32 = u32::MAX;
/// Image neighbours in ring order: entry `d` and entry `d + 4` lie on opposite sides of the pixel.
const DIRS: [(i64, i64); 8] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
    (1, 0),
    (1, -1),
    (0, -1),
];
/// Spacing samples of an unorganised cloud (evenly strided, so the result is deterministic).
const SPACING_SAMPLES: usize = 2048;
/// Unorganised neighbours are searched within this many typical spacings (an image grid's eight lie within
/// 1.42; some room for scan patterns whose density varies).
const SEARCH_SPACINGS: f32 = 2.0;

/// Range and unit view direction of a point seen from `origin`; range 0 (a point at the sensor) has no
/// direction and takes part in no comparison.
#[derive(Clone, Copy, Debug)]
struct Ray {
    r: f32,
    u: P3,
}

fn rays_of(points: &[P3], origin: [f64; 3]) -> Vec<Ray> {
    points
        .iter()
        .map(|p| {
            let d = [
                (p[0] as f64 - origin[0]) as f32,
                (p[1] as f64 - origin[1]) as f32,
                (p[2] as f64 - origin[2]) as f32,
            ];
            let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if r > 0.0 && r.is_finite() {
                Ray {
                    r,
                    u: [d[0] / r, d[1] / r, d[2] / r],
                }
            } else {
                Ray {
                    r: 0.0,
                    u: [0.0; 3],
                }
            }
        })
        .collect()
}

#[inline]
fn dot(a: &P3, b: &P3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Whether two rays' returns can lie on one surface (see the module documentation). The angle between
/// the rays is taken as the chord between their unit directions, `2 sin(phi / 2)`: within 0.2 % of the
/// angle for neighbours up to 6 degrees apart, and no trigonometry per pair.
#[inline]
fn same_surface(a: &Ray, b: &Ray, p: &JumpParams) -> bool {
    let d = [a.u[0] - b.u[0], a.u[1] - b.u[1], a.u[2] - b.u[2]];
    let phi = dot(&d, &d).sqrt();
    let rm = a.r.min(b.r);
    let tol = rm * phi * p.tan_incidence
        + p.sigmas * std::f32::consts::SQRT_2 * (p.noise_rel * rm + p.noise_abs);
    (a.r - b.r).abs() <= tol
}

/// What a pass learns of a point's neighbours still alive: whether one disagrees, how many agree, and
/// whether two that agree lie on opposite sides.
struct Support {
    disagree: bool,
    agree: usize,
    pair: bool,
}

impl Support {
    /// The verdict (see the module documentation).
    fn flying(&self, min_support: usize) -> bool {
        self.disagree && !self.pair && self.agree < min_support
    }
}

/// The passes of the test over any neighbourhood: `support(i, alive)` describes point `i`'s neighbours
/// among the points still alive; `neighbours(i, f)` calls `f(j)` for each neighbour `j` of `i`, so that a
/// pass after the first re-tests only the neighbours of the pixels it has just dropped.
fn run_passes(
    rays: &[Ray],
    params: &JumpParams,
    support: impl Fn(usize, &[bool]) -> Support,
    neighbours: impl Fn(usize, &mut dyn FnMut(usize)),
) -> Vec<bool> {
    let n = rays.len();
    let mut alive: Vec<bool> = rays.iter().map(|r| r.r > 0.0).collect();
    let mut flying = vec![false; n];
    let mut candidates: Vec<usize> = (0..n).filter(|&i| alive[i]).collect();
    let mut queued = vec![false; n];
    for _ in 0..params.passes {
        // Decided on the state at the start of the pass, so the result does not depend on point order.
        let dropped: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&i| alive[i] && support(i, &alive).flying(params.min_support))
            .collect();
        if dropped.is_empty() {
            break;
        }
        for &i in &dropped {
            alive[i] = false;
            flying[i] = true;
        }
        candidates.clear();
        for &i in &dropped {
            neighbours(i, &mut |j| {
                if alive[j] && !queued[j] {
                    queued[j] = true;
                    candidates.push(j);
                }
            });
        }
        for &j in &candidates {
            queued[j] = false;
        }
        candidates.sort_unstable();
    }
    flying
}

/// Flying-pixel flags of an organised cloud: `pixels[i]` is point `i`'s row-major index in the
/// `height` x `width` image (holes of the image simply have no point). Errors name a pixel outside the
/// image or one given twice.
pub fn flying_pixels_grid(
    points: &[P3],
    pixels: &[usize],
    width: usize,
    height: usize,
    origin: [f64; 3],
    params: &JumpParams,
) -> Result<Vec<bool>, String> {
    let size = width
        .checked_mul(height)
        .ok_or_else(|| format!("image of {width} x {height} pixels is too large"))?;
    if pixels.len() != points.len() {
        return Err(format!(
            "pixels has {} entries for {} points",
            pixels.len(),
            points.len()
        ));
    }
    if points.len() >= NIL as usize {
        return Err(format!("{} points are too many", points.len()));
    }
    let mut image = vec![NIL; size];
    for (i, &px) in pixels.iter().enumerate() {
        if px >= size {
            return Err(format!(
                "pixels[{i}] is {px}, outside the {width} x {height} image"
            ));
        }
        if image[px] != NIL {
            return Err(format!(
                "pixels[{i}] is {px}, the pixel of point {} too",
                image[px]
            ));
        }
        image[px] = i as u32;
    }
    let rays = rays_of(points, origin);
    // The eight neighbours of point i (NIL where the image has none), in DIRS order.
    let around = |i: usize| -> [u32; 8] {
        let (y, x) = ((pixels[i] / width) as i64, (pixels[i] % width) as i64);
        let mut out = [NIL; 8];
        for (slot, &(dy, dx)) in out.iter_mut().zip(DIRS.iter()) {
            let (ny, nx) = (y + dy, x + dx);
            if ny >= 0 && nx >= 0 && ny < height as i64 && nx < width as i64 {
                *slot = image[ny as usize * width + nx as usize];
            }
        }
        out
    };
    let support = |i: usize, alive: &[bool]| -> Support {
        let mut agree = [false; 8];
        let mut count = 0;
        let mut disagree = false;
        for (slot, j) in agree.iter_mut().zip(around(i)) {
            if j != NIL && alive[j as usize] {
                if same_surface(&rays[i], &rays[j as usize], params) {
                    *slot = true;
                    count += 1;
                } else {
                    disagree = true;
                }
            }
        }
        Support {
            disagree,
            agree: count,
            pair: (0..4).any(|d| agree[d] && agree[d + 4]),
        }
    };
    let neighbours = |i: usize, f: &mut dyn FnMut(usize)| {
        for j in around(i) {
            if j != NIL {
                f(j as usize);
            }
        }
    };
    Ok(run_passes(&rays, params, support, neighbours))
}

/// Median distance between a point's view direction and its nearest neighbour's (a chord of the unit
/// sphere, about the angle in radians) over an evenly strided sample; None when no sampled point has a
/// neighbour.
fn typical_spacing(dirs: &[P3]) -> Option<f32> {
    let n = dirs.len();
    if n < 2 {
        return None;
    }
    // A generous first cell: the spacing of n directions spread over the whole sphere, doubled. Narrower
    // fields of view have a finer spacing, which the block of 27 cells around a point then contains.
    let cell = 2.0 * (4.0 * std::f32::consts::PI / n as f32).sqrt();
    let grid = Grid::build(dirs, cell);
    let samples = SPACING_SAMPLES.min(n);
    let mut nearest: Vec<f32> = (0..samples)
        .filter_map(|t| {
            let i = t * n / samples;
            let mut best = f32::INFINITY;
            grid.for_each_within(&dirs[i], cell, |j, d2| {
                if j as usize != i && d2 > 0.0 && d2 < best {
                    best = d2;
                }
            });
            best.is_finite().then(|| best.sqrt())
        })
        .collect();
    if nearest.is_empty() {
        return None;
    }
    let mid = nearest.len() / 2;
    let (_, m, _) = nearest.select_nth_unstable_by(mid, f32::total_cmp);
    Some(*m)
}

/// Flying-pixel flags of an unorganised cloud seen from `origin`: each point is compared with its `k`
/// nearest neighbours in view direction (within [`SEARCH_SPACINGS`] typical spacings); two of them lie on
/// opposite sides when their offsets from the point's direction are more than 120 degrees apart.
pub fn flying_pixels_rays(
    points: &[P3],
    origin: [f64; 3],
    k: usize,
    params: &JumpParams,
) -> Vec<bool> {
    let rays = rays_of(points, origin);
    let valid: Vec<usize> = (0..rays.len()).filter(|&i| rays[i].r > 0.0).collect();
    let dirs: Vec<P3> = valid.iter().map(|&i| rays[i].u).collect();
    let Some(spacing) = typical_spacing(&dirs) else {
        return vec![false; points.len()];
    };
    let radius = SEARCH_SPACINGS * spacing;
    let grid = Grid::build(&dirs, radius);
    // Neighbour lists (indices into `points`, NIL-padded, k per point): the k nearest, ties broken by
    // index, so deterministic.
    let mut lists: Vec<u32> = vec![NIL; points.len() * k];
    let mut found: Vec<(f32, u32)> = Vec::new();
    for (a, &i) in valid.iter().enumerate() {
        found.clear();
        grid.for_each_within(&dirs[a], radius, |b, d2| {
            if b as usize != a {
                found.push((d2, valid[b as usize] as u32));
            }
        });
        if found.len() > k {
            found.select_nth_unstable_by(k - 1, |x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            found.truncate(k);
        }
        for (slot, &(_, j)) in lists[i * k..(i + 1) * k].iter_mut().zip(found.iter()) {
            *slot = j;
        }
    }
    let list = |i: usize| {
        lists[i * k..(i + 1) * k]
            .iter()
            .take_while(|&&j| j != NIL)
            .map(|&j| j as usize)
    };
    let support = |i: usize, alive: &[bool]| -> Support {
        let mut offsets: Vec<P3> = Vec::with_capacity(k);
        let mut disagree = false;
        for j in list(i) {
            if !alive[j] {
                continue;
            }
            if same_surface(&rays[i], &rays[j], params) {
                let (u, v) = (rays[i].u, rays[j].u);
                offsets.push([v[0] - u[0], v[1] - u[1], v[2] - u[2]]);
            } else {
                disagree = true;
            }
        }
        let pair = offsets.iter().enumerate().any(|(s, a)| {
            offsets[s + 1..]
                .iter()
                .any(|b| dot(a, b) < -0.5 * (dot(a, a) * dot(b, b)).sqrt())
        });
        Support {
            disagree,
            agree: offsets.len(),
            pair,
        }
    };
    let neighbours = |i: usize, f: &mut dyn FnMut(usize)| {
        for j in list(i) {
            f(j);
        }
    };
    run_passes(&rays, params, support, neighbours)
}

#[cfg(test)]
#[path = "flying_pixels_tests.rs"]
mod tests;
