//! A robot's own surface as a triangle mesh, and the nearest point of that surface to a query point.
//!
//! The model fit measures how far each point of a cluster lies from the robot's surface, for every point and
//! every iteration: thousands of queries on meshes of 10^4-10^5 triangles. A bounding-volume hierarchy over
//! the triangles (axis-aligned boxes, split at the median of the triangle centres along the box's longest
//! side) answers one query in about log2(T) box tests plus a few triangle tests, against T triangle tests
//! by brute force.
//!
//! The tree is our own rather than parry3d's: parry3d 0.31 computes in f32 (its f64 build is another
//! crate), does its math in glamx rather than nalgebra (no second nalgebra, but a second math library to
//! convert to), brings 43 crates of its own (two hashbrown versions among them), and a median-split tree
//! is some hundred lines. Everything is f64 here, the coordinates of the fit.
//!
//! Normals are per triangle, unit length. For an open mesh they follow its winding (counter-clockwise seen
//! from outside, as STL, OBJ and PLY specify). Each closed shell (every edge shared by exactly two
//! triangles) is made consistently wound and outward (the shell encloses positive volume), whatever winding
//! the file had: description packages often ship meshes with some or all triangles flipped. A shell that
//! cannot be oriented (a Moebius-like surface) keeps the file's winding.
//!
//! Triangles of (near) zero area are no surface: they stay in the topology (they can close a shell) but
//! are never a query's answer.

use rayon::prelude::*;

use crate::mesh_orient::orientation;
use crate::triangle::{bounds_of, box_dist2, closest_on_triangle, cross, dist2, dot, sub};

pub use crate::triangle::V3;

/// The nearest surface point of a query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// The nearest point on the surface.
    pub point: V3,
    /// The unit outward normal of the triangle that point lies on (see the module docs).
    pub normal: V3,
    /// The (unsigned) distance from the query to `point`.
    pub distance: f64,
    /// The index of that triangle in the mesh's triangle list.
    pub triangle: u32,
}

/// Triangles per leaf of the tree: fewer means more box tests, more means more triangle tests.
const LEAF: usize = 4;

/// Queries per call from which [`MeshSurface::closest_many`] splits its work over the kernel's threads
/// (a query costs about a microsecond: the fork-join's cost is won back from a few hundred on).
pub const MIN_PARALLEL_QUERIES: usize = 256;

/// A triangle whose doubled area is below this share of its longest edge squared is degenerate (its
/// vertices are collinear but for rounding).
const DEGENERATE: f64 = 1e-12;

/// One node of the flattened tree, in depth-first order: an inner node's first child follows it, its
/// second child is at `second`; a leaf covers `tris[start..start + count]`.
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: V3,
    hi: V3,
    start: u32,
    count: u32,
    second: u32,
}

/// A triangle of the tree, its corners copied in leaf order so that a leaf reads contiguous memory.
#[derive(Clone, Copy, Debug)]
struct Tri {
    a: V3,
    b: V3,
    c: V3,
    /// The unit normal of the triangle's plane (as wound), for a cheap lower bound of its distance.
    n: V3,
    index: u32,
}

/// A validated triangle mesh with its tree; see the module docs.
#[derive(Clone, Debug)]
pub struct MeshSurface {
    vertices: Vec<V3>,
    triangles: Vec<[u32; 3]>,
    normals: Vec<V3>,
    closed: bool,
    area: f64,
    lo: V3,
    hi: V3,
    nodes: Vec<Node>,
    tris: Vec<Tri>,
}

/// Where the line `o + t d` crosses the triangle (Moller-Trumbore): its `t`, or None where it misses it or
/// runs parallel to its plane.
fn segment_hits(o: V3, d: V3, tri: &Tri) -> Option<f64> {
    let (e1, e2) = (sub(tri.b, tri.a), sub(tri.c, tri.a));
    let p = cross(d, e2);
    let det = dot(e1, p);
    if det.abs() < 1e-15 {
        return None;
    }
    let s = sub(o, tri.a);
    let u = dot(s, p) / det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let qv = cross(s, e1);
    let v = dot(d, qv) / det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some(dot(e2, qv) / det).filter(|t| *t >= 0.0)
}

/// Builds the subtree over `items` (triangle, centre) into `nodes`/`tris`, depth first; returns its index.
fn build(items: &mut [(Tri, V3)], nodes: &mut Vec<Node>, tris: &mut Vec<Tri>) -> u32 {
    let (lo, hi) = bounds_of(items.iter().flat_map(|(t, _)| [t.a, t.b, t.c]));
    let me = nodes.len();
    nodes.push(Node {
        lo,
        hi,
        start: tris.len() as u32,
        count: 0,
        second: 0,
    });
    if items.len() <= LEAF {
        tris.extend(items.iter().map(|(t, _)| *t));
        nodes[me].count = items.len() as u32;
        return me as u32;
    }
    let (clo, chi) = bounds_of(items.iter().map(|(_, c)| *c));
    let axis = (0..3)
        .max_by(|&i, &j| (chi[i] - clo[i]).total_cmp(&(chi[j] - clo[j])))
        .unwrap_or(0);
    // The median along that axis (ties by triangle index, so that the tree is the same on every run).
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |x, y| {
        x.1[axis]
            .total_cmp(&y.1[axis])
            .then(x.0.index.cmp(&y.0.index))
    });
    let (left, right) = items.split_at_mut(mid);
    build(left, nodes, tris);
    let second = build(right, nodes, tris);
    nodes[me].second = second;
    me as u32
}

/// The deepest a median-split tree gets: each level halves its triangles, and there are fewer than 2^32.
const MAX_DEPTH: usize = 64;

impl MeshSurface {
    /// Validates the mesh and builds its tree. Vertices must be finite, every index must name a vertex, and
    /// the triangles must have some area in total.
    pub fn new(vertices: Vec<V3>, triangles: Vec<[u32; 3]>) -> Result<Self, String> {
        if vertices.is_empty() || triangles.is_empty() {
            return Err(format!(
                "a mesh needs vertices and triangles, got {} vertices and {} triangles",
                vertices.len(),
                triangles.len()
            ));
        }
        if triangles.len() >= u32::MAX as usize || vertices.len() > u32::MAX as usize {
            return Err(format!(
                "a mesh has fewer than 2^32 triangles and vertices, got {} and {}",
                triangles.len(),
                vertices.len()
            ));
        }
        if let Some(i) = vertices
            .iter()
            .position(|v| !v.iter().all(|x| x.is_finite()))
        {
            let v = vertices[i];
            return Err(format!(
                "vertex {i} is ({}, {}, {}): vertices must be finite",
                v[0], v[1], v[2]
            ));
        }
        let n = vertices.len();
        if let Some(t) = triangles
            .iter()
            .position(|t| t.iter().any(|&i| i as usize >= n))
        {
            let tri = triangles[t];
            return Err(format!(
                "triangle {t} is ({}, {}, {}) but there are {n} vertices (indices 0 to {})",
                tri[0],
                tri[1],
                tri[2],
                n - 1
            ));
        }
        let flip = orientation(&vertices, &triangles);
        let mut normals = Vec::with_capacity(triangles.len());
        let mut items = Vec::with_capacity(triangles.len());
        let mut area = 0.0;
        for (k, t) in triangles.iter().enumerate() {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            let nrm = cross(sub(b, a), sub(c, a));
            let len = dot(nrm, nrm).sqrt();
            let longest = dist2(a, b).max(dist2(b, c)).max(dist2(c, a));
            // Also true for a NaN length (an overflow of huge coordinates): no usable normal either.
            if len.partial_cmp(&(DEGENERATE * longest)) != Some(std::cmp::Ordering::Greater) {
                normals.push([0.0; 3]);
                continue;
            }
            area += 0.5 * len;
            let s = if flip.flipped[k] { -1.0 } else { 1.0 } / len;
            normals.push(nrm.map(|x| x * s));
            let centre = [0, 1, 2].map(|i| (a[i] + b[i] + c[i]) / 3.0);
            let index = k as u32;
            let n = nrm.map(|x| x / len);
            items.push((Tri { a, b, c, n, index }, centre));
        }
        if items.is_empty() {
            return Err(format!(
                "all {} triangles have zero area: the mesh has no surface",
                triangles.len()
            ));
        }
        let (lo, hi) = bounds_of(triangles.iter().flatten().map(|&i| vertices[i as usize]));
        let mut nodes = Vec::with_capacity(2 * items.len() / LEAF + 1);
        let mut tris = Vec::with_capacity(items.len());
        build(&mut items, &mut nodes, &mut tris);
        Ok(MeshSurface {
            vertices,
            triangles,
            normals,
            closed: flip.closed,
            area,
            lo,
            hi,
            nodes,
            tris,
        })
    }

    /// The nearest surface point to `q` (all NaN for a query with a NaN coordinate, which has none).
    pub fn closest(&self, q: V3) -> Closest {
        self.closest_within(q, f64::INFINITY).unwrap_or(Closest {
            point: [f64::NAN; 3],
            normal: [f64::NAN; 3],
            distance: f64::NAN,
            triangle: u32::MAX,
        })
    }

    /// The nearest surface point to `q` if it is closer than `max_distance` (a fit's outlier bound: the
    /// search then skips every part of the tree farther away, faster for far points).
    pub fn closest_within(&self, q: V3, max_distance: f64) -> Option<Closest> {
        let mut best2 = if max_distance.is_finite() {
            max_distance * max_distance
        } else {
            f64::INFINITY
        };
        let mut best: Option<(V3, u32)> = None;
        // Nodes still to search, with their boxes' squared distances (computed once, when pushed).
        let mut stack = [(0u32, 0f64); MAX_DEPTH];
        let root = &self.nodes[0];
        stack[0] = (0, box_dist2(q, root.lo, root.hi));
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let (at, d2) = stack[top];
            // Nothing in a box farther than the best so far can be nearer (an equal one can only tie).
            if d2 > best2 || (d2 == best2 && best.is_some()) {
                continue;
            }
            let node = &self.nodes[at as usize];
            if node.count > 0 {
                let s = node.start as usize;
                for t in &self.tris[s..s + node.count as usize] {
                    // The distance to the triangle's plane bounds the distance to the triangle.
                    let h = dot(sub(q, t.a), t.n);
                    if h * h > best2 {
                        continue;
                    }
                    let p = closest_on_triangle(q, t.a, t.b, t.c);
                    let d2 = dist2(p, q);
                    if d2 < best2 || (best.is_none() && d2 <= best2) {
                        best2 = d2;
                        best = Some((p, t.index));
                    }
                }
                continue;
            }
            let (first, second) = (at + 1, node.second);
            let n1 = &self.nodes[first as usize];
            let n2 = &self.nodes[second as usize];
            let (d1, d2) = (box_dist2(q, n1.lo, n1.hi), box_dist2(q, n2.lo, n2.hi));
            // Far first, so that the near child is searched first and shrinks the bound for the far one.
            let (near, far) = if d1 <= d2 {
                ((first, d1), (second, d2))
            } else {
                ((second, d2), (first, d1))
            };
            stack[top] = far;
            stack[top + 1] = near;
            top += 2;
        }
        best.map(|(point, t)| Closest {
            point,
            normal: self.normals[t as usize],
            distance: best2.sqrt(),
            triangle: t,
        })
    }

    /// The nearest crossing of the segment `o + t d`, `0 <= t <= t_max`, with a triangle whose normal faces
    /// against `d` (seen from where the segment comes from): `(t, triangle)`, the first of equally near.
    pub fn first_hit(&self, o: V3, d: V3, t_max: f64) -> Option<(f64, u32)> {
        let inv = [1.0 / d[0], 1.0 / d[1], 1.0 / d[2]];
        let enters = |lo: V3, hi: V3| -> Option<f64> {
            let (mut t0, mut t1) = (0.0f64, t_max);
            for k in 0..3 {
                let (a, b) = ((lo[k] - o[k]) * inv[k], (hi[k] - o[k]) * inv[k]);
                let (a, b) = if a <= b { (a, b) } else { (b, a) };
                // NaN (a zero direction component on the slab's plane) leaves the bounds as they are.
                t0 = if a > t0 { a } else { t0 };
                t1 = if b < t1 { b } else { t1 };
            }
            (t0 <= t1).then_some(t0)
        };
        let mut best: Option<(f64, u32)> = None;
        let mut stack = [0u32; MAX_DEPTH];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let at = stack[top];
            let node = &self.nodes[at as usize];
            match enters(node.lo, node.hi) {
                Some(t) if best.is_none_or(|(b, _)| t <= b) => {}
                _ => continue,
            }
            if node.count > 0 {
                let s = node.start as usize;
                for tri in &self.tris[s..s + node.count as usize] {
                    if dot(tri.n, d) >= 0.0 {
                        continue; // seen from behind
                    }
                    if let Some(t) = segment_hits(o, d, tri) {
                        if t <= t_max
                            && best.is_none_or(|(b, i)| t < b || (t == b && tri.index < i))
                        {
                            best = Some((t, tri.index));
                        }
                    }
                }
                continue;
            }
            stack[top] = node.second;
            stack[top + 1] = at + 1;
            top += 2;
        }
        best
    }

    /// [`closest`](Self::closest) for each query, in order; split over the kernel's threads for many
    /// queries (each query's answer is the same either way).
    pub fn closest_many(&self, queries: &[V3]) -> Vec<Closest> {
        if queries.len() >= MIN_PARALLEL_QUERIES && crate::par::workers() > 1 {
            crate::par::install(|| queries.par_iter().map(|&q| self.closest(q)).collect())
        } else {
            queries.iter().map(|&q| self.closest(q)).collect()
        }
    }

    pub fn vertices(&self) -> &[V3] {
        &self.vertices
    }

    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Per-triangle unit outward normals (zero for a degenerate triangle).
    pub fn normals(&self) -> &[V3] {
        &self.normals
    }

    /// Whether every edge is shared by exactly two triangles and each shell could be oriented outward.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// The total area of the surface.
    pub fn area(&self) -> f64 {
        self.area
    }

    /// The axis-aligned bounding box of the triangles' corners: (lowest, highest) per axis.
    pub fn bounds(&self) -> (V3, V3) {
        (self.lo, self.hi)
    }
}

/// A box of the given extents centred on the origin, axis-aligned: 8 corners and 12 triangles wound
/// outward (a box model as a mesh, for tests and for comparing box and mesh fits).
pub fn box_mesh(size: V3) -> (Vec<V3>, Vec<[u32; 3]>) {
    // Corner i has the sign of bit k of i on axis k.
    let vertices: Vec<V3> = (0..8u32)
        .map(|i| [0, 1, 2].map(|k| if i >> k & 1 == 1 { 0.5 } else { -0.5 } * size[k]))
        .collect();
    let mut triangles = Vec::with_capacity(12);
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in 0..2u32 {
            // The face's corners in the order (0,0) (1,0) (1,1) (0,1) of its axes u, v: counter-clockwise
            // seen from +axis, so reversed on the low side.
            let corner = |cu: u32, cv: u32| (side << axis) | (cu << u) | (cv << v);
            let mut quad = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
            if side == 0 {
                quad.reverse();
            }
            triangles.push([quad[0], quad[1], quad[2]]);
            triangles.push([quad[0], quad[2], quad[3]]);
        }
    }
    (vertices, triangles)
}

#[cfg(test)]
#[path = "mesh_tests.rs"]
mod tests;
