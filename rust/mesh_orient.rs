//! Which triangles of a mesh to flip so that each closed shell is wound consistently and outward.
//!
//! Two triangles that share an edge are wound consistently when they run along it in opposite directions.
//! Starting from one triangle of a shell, a breadth-first walk over shared edges decides for every other
//! triangle whether it must be flipped to agree with its neighbour; a shell that comes back to a triangle
//! with the other answer cannot be oriented. Once consistent, a closed shell's signed volume (the sum of
//! the tetrahedra from a point to its triangles) is positive when its normals point outward; a negative
//! one flips the whole shell. Shells with a boundary edge (one triangle), a non-manifold edge (three or
//! more) or no orientation keep the winding they were given: their inside is not defined.

use crate::triangle::{cross, dot, sub, V3};

/// The outcome: per triangle whether its winding is reversed, and whether every shell was closed and
/// oriented.
pub struct Orientation {
    pub flipped: Vec<bool>,
    pub closed: bool,
}

const NONE: u32 = u32::MAX;

/// See the module docs. Indices must be in range (checked by the caller).
pub fn orientation(vertices: &[V3], triangles: &[[u32; 3]]) -> Orientation {
    let t = triangles.len();
    // Every directed edge as (undirected key, triangle, whether it runs from the lower index up).
    let mut edges: Vec<(u64, u32, bool)> = Vec::with_capacity(3 * t);
    // Triangles touching an edge not shared by exactly two triangles (or with a repeated corner).
    let mut open = vec![false; t];
    for (k, tri) in triangles.iter().enumerate() {
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0] {
            open[k] = true;
            continue;
        }
        for e in 0..3 {
            let (u, v) = (tri[e], tri[(e + 1) % 3]);
            let key = ((u.min(v) as u64) << 32) | u.max(v) as u64;
            edges.push((key, k as u32, u < v));
        }
    }
    edges.sort_unstable_by_key(|e| (e.0, e.1));
    // Per triangle up to three (neighbour, both run the edge the same way) pairs.
    let mut nbr = vec![[(NONE, false); 3]; t];
    let mut fill = vec![0u8; t];
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 {
            j += 1;
        }
        if j - i == 2 && edges[i].1 != edges[i + 1].1 {
            let (a, b) = (edges[i], edges[i + 1]);
            let same = a.2 == b.2;
            for (me, other) in [(a.1, b.1), (b.1, a.1)] {
                let f = &mut fill[me as usize];
                nbr[me as usize][*f as usize] = (other, same);
                *f += 1;
            }
        } else {
            for e in &edges[i..j] {
                open[e.1 as usize] = true;
            }
        }
        i = j;
    }
    let mut flipped = vec![false; t];
    let mut seen = vec![false; t];
    let mut all_closed = true;
    let mut queue = Vec::new();
    for start in 0..t {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        queue.clear();
        queue.push(start as u32);
        let mut shell_ok = !open[start];
        let mut head = 0;
        while head < queue.len() {
            let k = queue[head] as usize;
            head += 1;
            for &(n, same) in &nbr[k][..fill[k] as usize] {
                let n = n as usize;
                let want = flipped[k] ^ same;
                if !seen[n] {
                    seen[n] = true;
                    flipped[n] = want;
                    shell_ok &= !open[n];
                    queue.push(n as u32);
                } else if flipped[n] != want {
                    shell_ok = false;
                }
            }
        }
        if !shell_ok {
            for &k in &queue {
                flipped[k as usize] = false;
            }
            all_closed = false;
            continue;
        }
        // Signed volume about the shell's first corner (nearby: smaller rounding than about the origin).
        let o = vertices[triangles[start][0] as usize];
        let volume: f64 = queue
            .iter()
            .map(|&k| {
                let [a, b, c] = triangles[k as usize].map(|i| sub(vertices[i as usize], o));
                let v = dot(a, cross(b, c));
                if flipped[k as usize] {
                    -v
                } else {
                    v
                }
            })
            .sum();
        if volume < 0.0 {
            for &k in &queue {
                flipped[k as usize] = !flipped[k as usize];
            }
        }
    }
    Orientation {
        flipped,
        closed: all_closed,
    }
}
