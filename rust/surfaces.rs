//! The surfaces a robot's points are fitted to (`fit`), in the robot's body frame: its box, a vertical
//! cylinder for a round robot, and its own triangle mesh (`crate::mesh`).
//!
//! Only the parts that face a sensor can have returned points. A point is therefore matched to the
//! nearest part of the surface that one of the viewpoints sees: on a box the faces turned to a sensor, on
//! a cylinder its side where the side faces a sensor and its top (or bottom) where a sensor is above
//! (below) it. Matching a point on the near face to the far face, as an unrestricted nearest-surface
//! search would for a thin robot, would pull the fit toward the sensor.

use nalgebra::Vector3;

use crate::mesh::MeshSurface;

pub type V3 = Vector3<f64>;

/// Where a point meets a surface: the surface point `at` and the unit direction `dir` along which the
/// point's residual is measured, `r = dir · (q - at)`. Inside a face `dir` is the face's outward normal
/// (a point-to-plane residual, signed: negative inside the robot); beyond a face's edge it points from
/// the edge to the point (a point-to-edge distance, >= 0).
#[derive(Clone, Copy, Debug)]
pub struct Contact {
    pub at: V3,
    pub dir: V3,
}

impl Contact {
    pub fn residual(&self, q: &V3) -> f64 {
        self.dir.dot(&(q - self.at))
    }
}

/// A surface in the robot's body frame (origin at its bounding box's centre, x along its heading axis).
pub trait Surface: Sync {
    /// Which of the parts whose visibility does not depend on the point (a box's six faces, a cylinder's
    /// caps) one of `views` sees, one bit each. A fit matches hundreds of points at one pose: this is
    /// worked out once per pose instead of once per point and part (it was half the fit's time).
    fn seen_parts(&self, _views: &[V3]) -> u8 {
        u8::MAX
    }

    /// [`Surface::nearest_seen`] with `parts = self.seen_parts(views)` given; the same contact.
    fn nearest_in(&self, q: &V3, views: &[V3], parts: u8) -> Option<Contact>;

    /// The contact of `q` with the nearest part of the surface that one of `views` (body frame) sees,
    /// or None when no seen part exists.
    fn nearest_seen(&self, q: &V3, views: &[V3]) -> Option<Contact> {
        self.nearest_in(q, views, self.seen_parts(views))
    }

    /// The contact of `q` with the part of the surface through which the ray from `view` to `q` enters
    /// it, where the surface knows it (a mesh: `MeshFitSurface`), else None. Range noise moves a point along its ray: the
    /// part its ray enters is the one it was measured on, whether the noise put it in front of that part
    /// or behind it. The nearest seen part is not: a point pushed behind a thin box's top face lies
    /// nearer a side face than the top, so it pulls the top face less than the points in front of it,
    /// and the fit sat toward the sensor (a Tello's 4 cm box under 2 cm of LiDAR noise, 1.5 cm). A box
    /// that only bounds the robot (a drone's parts inside it) keeps the nearest face: a ray through the
    /// gaps between its parts measured deep behind the box's face pulled the fit 2 cm away instead.
    fn ray_contact(&self, _q: &V3, _view: &V3) -> Option<Contact> {
        None
    }
}

/// Inside a face the residual runs along its normal; beyond an edge, from the edge to the point (its
/// distance), falling back to the normal for a point on the edge itself.
fn edge_or_normal(q: &V3, at: V3, normal: V3, inside: bool) -> Contact {
    if inside {
        return Contact { at, dir: normal };
    }
    let d = q - at;
    let n = d.norm();
    if n > 1e-12 {
        Contact { at, dir: d / n }
    } else {
        Contact { at, dir: normal }
    }
}

/// The candidate nearest `q`, the first of equally near ones (as `Iterator::min_by`), each distance
/// computed once.
fn nearest(candidates: impl Iterator<Item = Contact>, q: &V3) -> Option<Contact> {
    let mut best: Option<(f64, Contact)> = None;
    for c in candidates {
        let d = (q - c.at).norm_squared();
        if best.as_ref().is_none_or(|(b, _)| d.total_cmp(b).is_lt()) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// A box with half extents `half` (along the body's x, y, z).
#[derive(Clone, Copy, Debug)]
pub struct BoxSurface {
    pub half: [f64; 3],
}

/// The faces of a box in bit order: (axis, sign) for bits 0..6.
const BOX_FACES: [(usize, f64); 6] = [
    (0, 1.0),
    (0, -1.0),
    (1, 1.0),
    (1, -1.0),
    (2, 1.0),
    (2, -1.0),
];

impl Surface for BoxSurface {
    fn seen_parts(&self, views: &[V3]) -> u8 {
        let h = self.half;
        BOX_FACES
            .iter()
            .enumerate()
            .filter(|(_, &(axis, sign))| views.iter().any(|v| sign * v[axis] > h[axis]))
            .fold(0, |m, (bit, _)| m | 1 << bit)
    }

    /// The contact with the nearest seen face (the first of equally near ones): on each face
    /// `x[axis] = ±half[axis]`, the point clamped to the face's extent on the other axes. Only the
    /// winner's direction is worked out (a square root and a division per face beyond whose edge the
    /// point lies were most of the fit's time).
    #[inline]
    fn nearest_in(&self, q: &V3, _views: &[V3], parts: u8) -> Option<Contact> {
        let h = self.half;
        let mut best: Option<(f64, usize, f64, V3, bool)> = None;
        for (bit, &(axis, sign)) in BOX_FACES.iter().enumerate() {
            if parts & (1 << bit) == 0 {
                continue;
            }
            let mut at = *q;
            let mut inside = true;
            for k in 0..3 {
                if k == axis {
                    at[k] = sign * h[axis];
                } else {
                    let c = q[k].clamp(-h[k], h[k]);
                    inside &= c == q[k];
                    at[k] = c;
                }
            }
            let d2 = (q - at).norm_squared();
            if best.as_ref().is_none_or(|b| d2.total_cmp(&b.0).is_lt()) {
                best = Some((d2, axis, sign, at, inside));
            }
        }
        let (_, axis, sign, at, inside) = best?;
        // Built lane by lane, not by a store at `axis` into a zeroed vector: reading that vector back
        // whole right after one of its lanes was stored stalled the processor (a fifth of this function's
        // time in a profile of the fit).
        let lane = |k: usize| if k == axis { sign } else { 0.0 };
        let normal = V3::new(lane(0), lane(1), lane(2));
        Some(edge_or_normal(q, at, normal, inside))
    }
}

/// A vertical cylinder of `radius`, from `-half_height` to `half_height`: a round robot (a Kobuki base).
#[derive(Clone, Copy, Debug)]
pub struct CylinderSurface {
    pub radius: f64,
    pub half_height: f64,
}

impl CylinderSurface {
    fn side(&self, q: &V3, views: &[V3]) -> Option<Contact> {
        let rho = q.x.hypot(q.y);
        if rho < 1e-9 {
            return None; // on the axis: every side point is as near
        }
        let normal = V3::new(q.x / rho, q.y / rho, 0.0);
        let z = q.z.clamp(-self.half_height, self.half_height);
        let at = V3::new(normal.x * self.radius, normal.y * self.radius, z);
        if !views.iter().any(|v| (v - at).dot(&normal) > 0.0) {
            return None;
        }
        Some(edge_or_normal(q, at, normal, z == q.z))
    }

    /// Whether one of `views` sees the top (`sign` 1) or the bottom (-1).
    fn cap_seen(&self, sign: f64, views: &[V3]) -> bool {
        views.iter().any(|v| sign * v.z > self.half_height)
    }

    fn cap(&self, q: &V3, sign: f64, seen: bool) -> Option<Contact> {
        if !seen {
            return None;
        }
        let rho = q.x.hypot(q.y);
        let (x, y) = if rho > self.radius {
            (q.x * self.radius / rho, q.y * self.radius / rho)
        } else {
            (q.x, q.y)
        };
        let at = V3::new(x, y, sign * self.half_height);
        Some(edge_or_normal(
            q,
            at,
            V3::new(0.0, 0.0, sign),
            rho <= self.radius,
        ))
    }
}

impl Surface for CylinderSurface {
    /// Bit 0: the top, bit 1: the bottom (the side's visibility depends on the point).
    fn seen_parts(&self, views: &[V3]) -> u8 {
        self.cap_seen(1.0, views) as u8 | (self.cap_seen(-1.0, views) as u8) << 1
    }

    fn nearest_in(&self, q: &V3, views: &[V3], parts: u8) -> Option<Contact> {
        let parts = [
            self.side(q, views),
            self.cap(q, 1.0, parts & 1 != 0),
            self.cap(q, -1.0, parts & 2 != 0),
        ];
        nearest(parts.into_iter().flatten(), q)
    }
}

/// A robot's own surface: the mesh's nearest point, where its triangle faces a sensor. Points farther
/// than `reach` from the mesh are not searched for (they are the fit's outliers anyway).
pub struct MeshFitSurface<'a> {
    pub mesh: &'a MeshSurface,
    pub reach: f64,
}

impl Surface for MeshFitSurface<'_> {
    fn nearest_in(&self, q: &V3, views: &[V3], _parts: u8) -> Option<Contact> {
        let c = self.mesh.closest_within([q.x, q.y, q.z], self.reach)?;
        let at = V3::from(c.point);
        let normal = V3::from(c.normal);
        // A point-to-plane residual on the triangle: the mesh's faces are small, its edges many.
        views
            .iter()
            .any(|v| (v - at).dot(&normal) > 0.0)
            .then_some(Contact { at, dir: normal })
    }

    /// The first triangle facing `view` that the ray from `view` through `q` crosses within `reach` of
    /// `q`, as a point-to-plane contact.
    fn ray_contact(&self, q: &V3, view: &V3) -> Option<Contact> {
        let d = q - view;
        let n = d.norm();
        if n <= self.reach {
            return None;
        }
        let d = d / n;
        let o = q - self.reach * d;
        let (t, tri) = self
            .mesh
            .first_hit([o.x, o.y, o.z], [d.x, d.y, d.z], 2.0 * self.reach)?;
        Some(Contact {
            at: o + t * d,
            dir: V3::from(self.mesh.normals()[tri as usize]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_contact_is_the_nearest_seen_face() {
        let b = BoxSurface {
            half: [0.5, 0.3, 0.2],
        };
        let front = [V3::new(3.0, 0.0, 0.0)]; // sees only the +x face
        let c = b.nearest_seen(&V3::new(0.52, 0.1, 0.0), &front).unwrap();
        assert!((c.residual(&V3::new(0.52, 0.1, 0.0)) - 0.02).abs() < 1e-12);
        // A point nearer the unseen -y face is still matched to the seen +x face.
        let q = V3::new(0.3, -0.29, 0.0);
        let c = b.nearest_seen(&q, &front).unwrap();
        assert_eq!(c.dir, V3::new(1.0, 0.0, 0.0));
        assert!((c.residual(&q) + 0.2).abs() < 1e-12);
        // Beyond the face's edge: the distance to the edge.
        let q = V3::new(0.6, 0.4, 0.0);
        let c = b.nearest_seen(&q, &front).unwrap();
        assert!((c.residual(&q) - (0.1f64.hypot(0.1))).abs() < 1e-12);
        // No face seen from inside the box.
        assert!(b.nearest_seen(&q, &[V3::zeros()]).is_none());
    }

    #[test]
    fn cylinder_side_only_where_it_faces_a_sensor() {
        let c = CylinderSurface {
            radius: 0.2,
            half_height: 0.2,
        };
        let views = [V3::new(2.0, 0.0, 0.0)];
        let q = V3::new(0.21, 0.0, 0.0);
        let k = c.nearest_seen(&q, &views).unwrap();
        assert!((k.residual(&q) - 0.01).abs() < 1e-12);
        // The far side (-x) is not seen: a point there has no seen side near it but the near side's
        // silhouette... none of the side faces the sensor at (-0.2, 0), and the caps are not seen either.
        assert!(c.nearest_seen(&V3::new(-0.21, 0.0, 0.0), &views).is_none());
        // A sensor above sees the top.
        let k = c
            .nearest_seen(&V3::new(0.0, 0.0, 0.23), &[V3::new(0.0, 0.0, 2.0)])
            .unwrap();
        assert!((k.residual(&V3::new(0.0, 0.0, 0.23)) - 0.03).abs() < 1e-12);
    }
}
