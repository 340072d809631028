//! Nearest-hit ray casting against the simulator's solid primitives (`rptrack.sim.shapes`).
//!
//! Each primitive follows its NumPy counterpart line for line, in float64, so both paths give the same
//! distances: a ray starting inside a solid meets its inside face, hits at or below [`EPS`] are ignored, a
//! miss is `inf`, and edges and rims get the same relative slack ([`EDGE_TOL`]). A [`Shape`] is one
//! primitive with the id it reports; a compound object is several shapes sharing one id.

/// Hits closer than this are ignored, so a ray starting on a surface does not hit it again.
pub const EPS: f64 = 1e-9;
/// Relative slack on edge tests, so a ray through an edge or rim is not lost to rounding on both faces.
pub const EDGE_TOL: f64 = 1e-9;

pub type V3 = [f64; 3];

#[inline]
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub(crate) fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// One solid primitive, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    /// An infinite, two-sided plane through `point` with `normal` (any length but zero).
    Plane { point: V3, normal: V3 },
    /// A box of extents `size` (along its yaw direction, across it, vertical) about `center`, yawed by the
    /// angle whose cosine and sine are `cos` and `sin` (see [`Primitive::yaw_box`]).
    Box {
        center: V3,
        size: V3,
        cos: f64,
        sin: f64,
    },
    /// A vertical cylinder with flat caps, centred on `center` (its middle).
    Cylinder {
        center: V3,
        radius: f64,
        height: f64,
    },
    /// A ball.
    Sphere { center: V3, radius: f64 },
    /// A vertical truncated cone with flat caps, centred on `center` (its middle).
    Frustum {
        center: V3,
        r_bottom: f64,
        r_top: f64,
        height: f64,
    },
    /// A segment from `p0` to `p1` swept by a ball of `radius`.
    Capsule { p0: V3, p1: V3, radius: f64 },
}

/// A primitive and the id a ray hitting it reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    pub prim: Primitive,
    pub id: i32,
}

impl Primitive {
    /// A box yawed by `yaw` radians about the vertical through its centre.
    pub fn yaw_box(center: V3, size: V3, yaw: f64) -> Primitive {
        let (sin, cos) = if yaw == 0.0 {
            (0.0, 1.0)
        } else {
            yaw.sin_cos()
        };
        Primitive::Box {
            center,
            size,
            cos,
            sin,
        }
    }

    /// (centre, radius) enclosing the solid, or None when unbounded.
    pub fn bounding_sphere(&self) -> Option<(V3, f64)> {
        match *self {
            Primitive::Plane { .. } => None,
            Primitive::Box { center, size, .. } => Some((center, 0.5 * dot(size, size).sqrt())),
            Primitive::Cylinder {
                center,
                radius,
                height,
            } => Some((center, radius.hypot(height / 2.0))),
            Primitive::Sphere { center, radius } => Some((center, radius)),
            Primitive::Frustum {
                center,
                r_bottom,
                r_top,
                height,
            } => Some((center, r_bottom.max(r_top).hypot(height / 2.0))),
            Primitive::Capsule { p0, p1, radius } => {
                let ba = sub(p1, p0);
                let mid = [
                    (p0[0] + p1[0]) / 2.0,
                    (p0[1] + p1[1]) / 2.0,
                    (p0[2] + p1[2]) / 2.0,
                ];
                Some((mid, dot(ba, ba).sqrt() / 2.0 + radius))
            }
        }
    }

    /// Distance along the ray `o + t d` (`d` unit length) to its first hit, `inf` when it misses.
    pub fn intersect(&self, o: V3, d: V3) -> f64 {
        match *self {
            Primitive::Plane { point, normal } => plane_hit(o, d, point, unit_normal(normal)),
            Primitive::Box {
                center,
                size,
                cos,
                sin,
            } => box_hit(o, d, inverse(d), center, size, rotation(cos, sin)),
            Primitive::Cylinder {
                center,
                radius,
                height,
            } => cylinder_hit(o, d, center, radius, height),
            Primitive::Sphere { center, radius } => ball_hit(o, d, center, radius),
            Primitive::Frustum {
                center,
                r_bottom,
                r_top,
                height,
            } => frustum_hit(o, d, center, r_bottom, r_top, height),
            Primitive::Capsule { p0, p1, radius } => capsule_hit(o, d, p0, p1, radius),
        }
    }
}

fn unit_normal(normal: V3) -> V3 {
    let len = dot(normal, normal).sqrt();
    [normal[0] / len, normal[1] / len, normal[2] / len]
}

/// (sin, cos) of a box's yaw, None for no rotation (as in NumPy, a zero yaw skips the rotation).
fn rotation(cos: f64, sin: f64) -> Option<(f64, f64)> {
    (!(sin == 0.0 && cos == 1.0)).then_some((sin, cos))
}

fn plane_hit(o: V3, d: V3, point: V3, n: V3) -> f64 {
    let t = dot(sub(point, o), n) / dot(d, n);
    if t.is_finite() && t > EPS {
        t
    } else {
        f64::INFINITY
    }
}

#[inline]
fn inverse(d: V3) -> V3 {
    [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]]
}

/// `inv_d` is `1 / d` per axis, shared by all unrotated boxes.
/// v_box = v_world @ R with R the world-from-box yaw rotation.
#[inline]
fn unyaw(v: V3, rotation: Option<(f64, f64)>) -> V3 {
    match rotation {
        Some((s, c)) => [v[0] * c + v[1] * s, -v[0] * s + v[1] * c, v[2]],
        None => v,
    }
}

fn box_hit(o: V3, d: V3, inv_d: V3, center: V3, size: V3, rotation: Option<(f64, f64)>) -> f64 {
    box_hit_local(unyaw(sub(o, center), rotation), d, inv_d, size, rotation)
}

/// [`box_hit`] with the ray origin already in the box frame (`ol`), `d` and `inv_d` still in the world's.
#[inline]
fn box_hit_local(ol: V3, d: V3, inv_d: V3, size: V3, rotation: Option<(f64, f64)>) -> f64 {
    let inv_dl = match rotation {
        Some(_) => inverse(unyaw(d, rotation)),
        None => inv_d,
    };
    let mut t_near = f64::NAN;
    let mut t_far = f64::NAN;
    for axis in 0..3 {
        let half = size[axis] / 2.0;
        let inv = inv_dl[axis];
        let t1 = (-half - ol[axis]) * inv;
        let t2 = (half - ol[axis]) * inv;
        // f64::min/max skip a nan like numpy's fmin/fmax: a ray grazing a face is inside that slab.
        let (lo, hi) = (t1.min(t2), t1.max(t2));
        if axis == 0 {
            t_near = lo;
            t_far = hi;
        } else {
            t_near = t_near.max(lo);
            t_far = t_far.min(hi);
        }
    }
    let hit = t_near <= t_far + EDGE_TOL * t_far.abs() && t_far > EPS;
    let t = if t_near > EPS { t_near } else { t_far };
    if hit && t.is_finite() {
        t
    } else {
        f64::INFINITY
    }
}

fn cylinder_hit(o: V3, d: V3, center: V3, radius: f64, height: f64) -> f64 {
    let [ox, oy, oz] = sub(o, center);
    let [dx, dy, dz] = d;
    let h = height / 2.0;
    let r2 = radius * radius;
    let h_tol = h + EDGE_TOL * h.max(radius);
    let r2_tol = r2 * (1.0 + 2.0 * EDGE_TOL);
    let a = dx * dx + dy * dy;
    let b = ox * dx + oy * dy;
    let c = ox * ox + oy * oy - r2;
    let disc = b * b - a * c;
    let mut best = f64::INFINITY;
    if disc >= 0.0 && a > 0.0 {
        let root = disc.sqrt();
        for sign in [-1.0, 1.0] {
            let t = (-b + sign * root) / a;
            let z = oz + t * dz;
            if t > EPS && z.abs() <= h_tol && t < best {
                best = t;
            }
        }
    }
    for cap in [-h, h] {
        let t = (cap - oz) / dz;
        let x = ox + t * dx;
        let y = oy + t * dy;
        if t.is_finite() && t > EPS && x * x + y * y <= r2_tol && t < best {
            best = t;
        }
    }
    best
}

fn ball_hit(o: V3, d: V3, center: V3, radius: f64) -> f64 {
    let oc = sub(o, center);
    let b = dot(d, oc);
    let c = dot(oc, oc) - radius * radius;
    let disc = b * b - c;
    let root = disc.max(0.0).sqrt();
    let (t_near, t_far) = (-b - root, -b + root);
    let t = if t_near > EPS { t_near } else { t_far };
    if disc >= 0.0 && t > EPS {
        t
    } else {
        f64::INFINITY
    }
}

fn frustum_hit(o: V3, d: V3, center: V3, r_bottom: f64, r_top: f64, height: f64) -> f64 {
    let [ox, oy, oz] = sub(o, center);
    let [dx, dy, dz] = d;
    let h = height / 2.0;
    let k = (r_top - r_bottom) / height;
    let q = r_bottom + k * (oz + h); // cone radius at the origin's height
    let s = k * dz;
    let a = dx * dx + dy * dy - s * s;
    let b = ox * dx + oy * dy - q * s;
    let c = ox * ox + oy * oy - q * q;
    let disc = b * b - a * c;
    let h_tol = h + EDGE_TOL * h.max(r_bottom).max(r_top);
    let root = disc.max(0.0).sqrt();
    let linear = a.abs() < 1e-12;
    let side_ok =
        |t: f64| t.is_finite() && t > EPS && (oz + t * dz).abs() <= h_tol && q + s * t >= -EDGE_TOL;
    let mut best = f64::INFINITY;
    if linear {
        let t = -c / (2.0 * b);
        if side_ok(t) && t < best {
            best = t;
        }
    } else if disc >= 0.0 {
        for t in [(-b - root) / a, (-b + root) / a] {
            if side_ok(t) && t < best {
                best = t;
            }
        }
    }
    for (cap, r) in [(-h, r_bottom), (h, r_top)] {
        if r <= 0.0 {
            continue;
        }
        let t = (cap - oz) / dz;
        let x = ox + t * dx;
        let y = oy + t * dy;
        if t.is_finite() && t > EPS && x * x + y * y <= r * r * (1.0 + 2.0 * EDGE_TOL) && t < best {
            best = t;
        }
    }
    best
}

fn capsule_hit(o: V3, d: V3, p0: V3, p1: V3, radius: f64) -> f64 {
    let mut best = ball_hit(o, d, p0, radius).min(ball_hit(o, d, p1, radius));
    let ba = sub(p1, p0);
    let baba = dot(ba, ba);
    if baba <= 0.0 {
        return best;
    }
    let oa = sub(o, p0);
    let bard = dot(d, ba);
    let baoa = dot(oa, ba);
    let rdoa = dot(d, oa);
    let oaoa = dot(oa, oa);
    let a = baba - bard * bard;
    let b = baba * rdoa - baoa * bard;
    let c = baba * oaoa - baoa * baoa - radius * radius * baba;
    let disc = b * b - a * c;
    if disc >= 0.0 && a > 1e-12 * baba {
        let root = disc.sqrt();
        for sign in [-1.0, 1.0] {
            let t = (-b + sign * root) / a;
            let y = baoa + t * bard;
            if t > EPS && y >= 0.0 && y <= baba && t < best {
                best = t;
            }
        }
    }
    best
}

/// A primitive with what does not depend on the ray computed once: a plane's unit normal, a box's yaw.
#[derive(Clone, Copy)]
enum Prepared {
    Plane {
        point: V3,
        n: V3,
    },
    Box {
        center: V3,
        size: V3,
        rotation: Option<(f64, f64)>,
        local_origin: Option<V3>,
    },
    Other(Primitive),
}

impl Prepared {
    /// `origin`: the one origin of all rays, if they share one (its box-frame coordinates are kept).
    fn of(prim: &Primitive, origin: Option<V3>) -> Prepared {
        match *prim {
            Primitive::Plane { point, normal } => Prepared::Plane {
                point,
                n: unit_normal(normal),
            },
            Primitive::Box {
                center,
                size,
                cos,
                sin,
            } => {
                let rotation = rotation(cos, sin);
                Prepared::Box {
                    center,
                    size,
                    rotation,
                    local_origin: origin.map(|o| unyaw(sub(o, center), rotation)),
                }
            }
            other => Prepared::Other(other),
        }
    }

    #[inline]
    fn intersect(&self, o: V3, d: V3, inv_d: V3) -> f64 {
        match *self {
            Prepared::Plane { point, n } => plane_hit(o, d, point, n),
            Prepared::Box {
                size,
                rotation,
                local_origin: Some(ol),
                ..
            } => box_hit_local(ol, d, inv_d, size, rotation),
            Prepared::Box {
                center,
                size,
                rotation,
                local_origin: None,
            } => box_hit(o, d, inv_d, center, size, rotation),
            Prepared::Other(prim) => prim.intersect(o, d),
        }
    }
}

/// A bounding sphere, widened a little, used to skip rays that cannot reach a primitive.
#[derive(Clone, Copy)]
struct Bound {
    center: V3,
    r: f64,
    r2: f64,
}

impl Bound {
    fn of(prim: &Primitive) -> Option<Bound> {
        let (center, radius) = prim.bounding_sphere()?;
        if !(radius.is_finite() && center.iter().all(|v| v.is_finite())) {
            return None;
        }
        let r = radius * (1.0 + 1e-6) + 1e-9;
        Some(Bound {
            center,
            r,
            r2: r * r,
        })
    }

    /// False only when the ray (`d` unit length) surely misses the sphere or meets it farther than
    /// `best`: it starts outside and heads away, passes by, or starts farther than `best` from its surface.
    #[inline]
    fn may_hit(&self, o: V3, d: V3, best: f64) -> bool {
        let oc = sub(o, self.center);
        let oc2 = dot(oc, oc);
        let c = oc2 - self.r2;
        if c <= 0.0 {
            return true;
        }
        let reach = best + self.r;
        if oc2 > reach * reach * (1.0 + 1e-9) {
            return false;
        }
        let b = dot(d, oc);
        b < 0.0 && b * b >= dot(d, d) * c
    }
}

/// For each ray `i` (origin `origins[i]`, or `origins[0]` for all when there is one origin), the nearest
/// hit over `shapes` and the id of the shape it hit: `(inf, -1)` when it hits none. Ties go to the first
/// shape, as in the NumPy `nearest_hits`. Panics when `origins` has neither 1 nor `dirs.len()` entries.
pub fn nearest_hits(shapes: &[Shape], origins: &[V3], dirs: &[V3]) -> (Vec<f64>, Vec<i32>) {
    let n = dirs.len();
    assert!(
        origins.len() == 1 || origins.len() == n,
        "{} origins for {n} rays",
        origins.len()
    );
    let one_origin = (origins.len() == 1).then(|| origins[0]);
    let prepared: Vec<(Prepared, Option<Bound>, i32)> = shapes
        .iter()
        .map(|s| (Prepared::of(&s.prim, one_origin), Bound::of(&s.prim), s.id))
        .collect();
    let mut dist = vec![f64::INFINITY; n];
    let mut ids = vec![-1i32; n];
    let threads = std::thread::available_parallelism().map_or(1, |p| p.get());
    let chunk = n.div_ceil(threads).max(4096);
    let cast = |start: usize, dist: &mut [f64], ids: &mut [i32]| {
        for (j, (dj, ij)) in dist.iter_mut().zip(ids.iter_mut()).enumerate() {
            let i = start + j;
            let o = if origins.len() == 1 {
                origins[0]
            } else {
                origins[i]
            };
            let d = dirs[i];
            let inv_d = inverse(d);
            for (prim, bound, id) in &prepared {
                if let Some(b) = bound {
                    if !b.may_hit(o, d, *dj) {
                        continue;
                    }
                }
                let t = prim.intersect(o, d, inv_d);
                if t < *dj {
                    *dj = t;
                    *ij = *id;
                }
            }
        }
    };
    if n <= chunk {
        cast(0, &mut dist, &mut ids);
    } else {
        std::thread::scope(|scope| {
            for (k, (dc, ic)) in dist
                .chunks_mut(chunk)
                .zip(ids.chunks_mut(chunk))
                .enumerate()
            {
                let cast = &cast;
                scope.spawn(move || cast(k * chunk, dc, ic));
            }
        });
    }
    (dist, ids)
}
