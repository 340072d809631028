//! Tests of `mesh`: the tree against a brute-force point-to-triangle search written another way, a box
//! mesh against the box's analytic nearest points, normals made outward, bad meshes refused.

use super::*;
use crate::ground::SplitMix64;
use crate::triangle::axpy;

fn uniform(rng: &mut SplitMix64) -> f64 {
    (rng.next() >> 11) as f64 / (1u64 << 53) as f64
}

fn random_point(rng: &mut SplitMix64, scale: f64) -> V3 {
    [0; 3].map(|_| (2.0 * uniform(rng) - 1.0) * scale)
}

/// The point of segment `ab` nearest to `p`.
fn on_segment(p: V3, a: V3, b: V3) -> V3 {
    let ab = sub(b, a);
    let t = (dot(sub(p, a), ab) / dot(ab, ab)).clamp(0.0, 1.0);
    axpy(a, t, ab)
}

/// The reference: the foot of the perpendicular on the triangle's plane when it falls inside (solved
/// for barycentric coordinates), otherwise the nearest of the three edges' nearest points.
fn reference_on_triangle(p: V3, a: V3, b: V3, c: V3) -> V3 {
    let (e1, e2, d) = (sub(b, a), sub(c, a), sub(p, a));
    let (g11, g12, g22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
    let (r1, r2) = (dot(d, e1), dot(d, e2));
    let det = g11 * g22 - g12 * g12;
    let u = (r1 * g22 - r2 * g12) / det;
    let v = (r2 * g11 - r1 * g12) / det;
    if u >= 0.0 && v >= 0.0 && u + v <= 1.0 {
        return axpy(axpy(a, u, e1), v, e2);
    }
    [
        on_segment(p, a, b),
        on_segment(p, b, c),
        on_segment(p, c, a),
    ]
    .into_iter()
    .min_by(|x, y| dist2(*x, p).total_cmp(&dist2(*y, p)))
    .unwrap()
}

/// Brute force over every triangle: (distance, triangle).
fn reference(vertices: &[V3], triangles: &[[u32; 3]], q: V3) -> (f64, usize) {
    triangles
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            (dist2(reference_on_triangle(q, a, b, c), q).sqrt(), k)
        })
        .min_by(|x, y| x.0.total_cmp(&y.0))
        .unwrap()
}

/// A closed UV sphere of `rings` x `segments` quads (poles as fans), radius `r`, wound outward.
fn sphere(rings: u32, segments: u32, r: f64) -> (Vec<V3>, Vec<[u32; 3]>) {
    let mut v = vec![[0.0, 0.0, r], [0.0, 0.0, -r]];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            v.push([
                r * th.sin() * ph.cos(),
                r * th.sin() * ph.sin(),
                r * th.cos(),
            ]);
        }
    }
    let at = |i: u32, j: u32| 2 + (i - 1) * segments + j % segments;
    let mut t = Vec::new();
    for j in 0..segments {
        t.push([0, at(1, j), at(1, j + 1)]);
        t.push([1, at(rings - 1, j + 1), at(rings - 1, j)]);
        for i in 1..rings - 1 {
            t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (v, t)
}

#[test]
fn corner_edge_and_face_regions_of_one_triangle() {
    let (a, b, c) = ([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]);
    for (p, want) in [
        ([-1.0, -1.0, 3.0], a),
        ([3.0, -0.5, -1.0], b),
        ([-0.1, 5.0, 0.0], c),
        ([1.0, -2.0, 0.5], [1.0, 0.0, 0.0]),
        ([-3.0, 1.5, 0.0], [0.0, 1.5, 0.0]),
        ([2.0, 2.0, 1.0], [1.0, 1.0, 0.0]),
        ([0.5, 0.5, -4.0], [0.5, 0.5, 0.0]),
    ] {
        let got = closest_on_triangle(p, a, b, c);
        assert!(dist2(got, want) < 1e-24, "{p:?}: {got:?} != {want:?}");
    }
}

#[test]
fn the_tree_finds_the_brute_force_nearest_point() {
    let mut rng = SplitMix64(7);
    // A closed sphere, and a soup of 3000 random triangles (overlapping, of all sizes and slants).
    let soup_v: Vec<V3> = (0..9000).map(|_| random_point(&mut rng, 2.0)).collect();
    let soup_t: Vec<[u32; 3]> = (0..3000u32)
        .map(|k| [3 * k, 3 * k + 1, 3 * k + 2])
        .collect();
    for (v, t) in [sphere(24, 40, 0.7), (soup_v, soup_t)] {
        let mesh = MeshSurface::new(v.clone(), t.clone()).unwrap();
        for _ in 0..400 {
            let q = random_point(&mut rng, 3.0);
            let got = mesh.closest(q);
            let (want, _) = reference(&v, &t, q);
            assert!(
                (got.distance - want).abs() < 1e-12,
                "{q:?}: {} != {want}",
                got.distance
            );
            assert!((dist2(got.point, q).sqrt() - got.distance).abs() < 1e-12);
            // The point lies on the triangle it names.
            let [a, b, c] = t[got.triangle as usize].map(|i| v[i as usize]);
            assert!(dist2(reference_on_triangle(got.point, a, b, c), got.point) < 1e-20);
            let n = got.normal;
            assert!((dot(n, n) - 1.0).abs() < 1e-12);
            assert!(dot(n, sub(b, a)).abs() < 1e-9 && dot(n, sub(c, a)).abs() < 1e-9);
        }
    }
}

#[test]
fn a_box_mesh_gives_the_box_nearest_points_and_normals() {
    let size = [0.36, 0.354, 0.2];
    let (v, t) = box_mesh(size);
    let mesh = MeshSurface::new(v, t).unwrap();
    assert!(mesh.is_closed());
    assert!((mesh.area() - 2.0 * (0.36 * 0.354 + 0.36 * 0.2 + 0.354 * 0.2)).abs() < 1e-12);
    assert_eq!(mesh.bounds(), ([-0.18, -0.177, -0.1], [0.18, 0.177, 0.1]));
    let half = size.map(|s| s / 2.0);
    let mut rng = SplitMix64(3);
    for _ in 0..2000 {
        let q = random_point(&mut rng, 0.4);
        let got = mesh.closest(q);
        let inside = (0..3).all(|k| q[k].abs() < half[k]);
        let (want, normal) = if inside {
            // The nearest face: the axis with the least room left.
            let k = (0..3)
                .min_by(|&i, &j| (half[i] - q[i].abs()).total_cmp(&(half[j] - q[j].abs())))
                .unwrap();
            let mut p = q;
            p[k] = half[k].copysign(q[k]);
            let mut n = [0.0; 3];
            n[k] = 1f64.copysign(q[k]);
            (p, n)
        } else {
            let p = [0, 1, 2].map(|k| q[k].clamp(-half[k], half[k]));
            (p, [f64::NAN; 3])
        };
        assert!(
            dist2(got.point, want) < 1e-24,
            "{q:?}: {:?} != {want:?}",
            got.point
        );
        if inside {
            assert_eq!(got.normal, normal);
        }
        // Outward normals: a point outside is on the normal's side of its nearest face, one inside is not
        // (where the nearest point is on a face, not an edge shared with another face).
        let side = dot(sub(q, got.point), got.normal);
        assert!(if inside { side <= 0.0 } else { side >= -1e-15 }, "{q:?}");
    }
}

#[test]
fn closed_shells_are_made_outward_whatever_the_winding() {
    let (v, t) = sphere(8, 12, 1.0);
    let outward = MeshSurface::new(v.clone(), t.clone()).unwrap();
    assert!(outward.is_closed());
    let mut rng = SplitMix64(11);
    // Every triangle reversed, and a random third of them reversed.
    let all: Vec<[u32; 3]> = t.iter().map(|&[a, b, c]| [a, c, b]).collect();
    let some: Vec<[u32; 3]> = t
        .iter()
        .map(|&[a, b, c]| {
            if rng.next().is_multiple_of(3) {
                [a, c, b]
            } else {
                [a, b, c]
            }
        })
        .collect();
    for tris in [all, some] {
        let mesh = MeshSurface::new(v.clone(), tris).unwrap();
        assert!(mesh.is_closed());
        for (k, n) in mesh.normals().iter().enumerate() {
            let centre = t[k].map(|i| v[i as usize]);
            let c = [0, 1, 2].map(|i| centre.iter().map(|p| p[i]).sum::<f64>() / 3.0);
            assert!(dot(*n, c) > 0.0, "triangle {k} points inward");
            assert!(dist2(*n, outward.normals()[k]) < 1e-24);
        }
    }
}

#[test]
fn open_meshes_keep_their_winding() {
    // One square of two triangles, wound toward -z, and a box missing one face (a boundary).
    let v = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    let mesh = MeshSurface::new(v, vec![[0, 2, 1], [0, 3, 2]]).unwrap();
    assert!(!mesh.is_closed());
    assert_eq!(mesh.normals(), &[[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]]);
    let q = mesh.closest([0.25, 0.5, 2.0]);
    assert_eq!((q.point, q.distance), ([0.25, 0.5, 0.0], 2.0));
    let (v, mut t) = box_mesh([1.0, 1.0, 1.0]);
    t.pop();
    t.iter_mut().for_each(|x| x.swap(1, 2));
    let mesh = MeshSurface::new(v, t).unwrap();
    assert!(!mesh.is_closed());
    // Reversed winding kept: the +x face's normal is -x.
    let hit = mesh.closest([2.0, 0.1, 0.1]);
    assert_eq!(hit.normal, [-1.0, 0.0, 0.0]);
}

#[test]
fn degenerate_triangles_are_never_the_answer() {
    // A unit square and a sliver (collinear corners) above it, nearer to the query.
    let v = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.5, 1.0],
        [0.5, 0.5, 1.0],
        [1.0, 0.5, 1.0],
    ];
    let mesh = MeshSurface::new(v, vec![[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 4, 5]]).unwrap();
    let hit = mesh.closest([0.5, 0.5, 1.1]);
    assert!(hit.triangle < 2 && (hit.distance - 1.1).abs() < 1e-12);
    assert_eq!(mesh.normals()[2], [0.0; 3]);
    assert!((mesh.area() - 1.0).abs() < 1e-15);
}

#[test]
fn closest_within_skips_far_queries_and_agrees_on_near_ones() {
    let (v, t) = sphere(16, 24, 1.0);
    let mesh = MeshSurface::new(v, t).unwrap();
    let mut rng = SplitMix64(5);
    for _ in 0..500 {
        let q = random_point(&mut rng, 2.0);
        let full = mesh.closest(q);
        match mesh.closest_within(q, 0.3) {
            Some(c) => assert_eq!(c, full),
            None => assert!(full.distance >= 0.3),
        }
    }
    let nan = mesh.closest([f64::NAN, 0.0, 0.0]);
    assert!(nan.distance.is_nan() && nan.point[0].is_nan());
}

#[test]
fn threads_do_not_change_the_answers() {
    let (v, t) = sphere(40, 60, 1.0);
    let mesh = MeshSurface::new(v, t).unwrap();
    let mut rng = SplitMix64(9);
    let qs: Vec<V3> = (0..3000).map(|_| random_point(&mut rng, 1.5)).collect();
    let one = crate::par::run_with(1, || mesh.closest_many(&qs));
    let four = crate::par::run_with(4, || mesh.closest_many(&qs));
    assert_eq!(one, four);
    assert_eq!(one[17], mesh.closest(qs[17]));
}

#[test]
fn bad_meshes_are_refused_with_a_reason() {
    let (v, t) = box_mesh([1.0; 3]);
    let err = |v: Vec<V3>, t: Vec<[u32; 3]>| MeshSurface::new(v, t).unwrap_err();
    assert!(err(vec![], t.clone()).contains("needs vertices and triangles"));
    assert!(err(v.clone(), vec![]).contains("needs vertices and triangles"));
    let mut bad = v.clone();
    bad[3][1] = f64::NAN;
    assert!(err(bad, t.clone()).contains("vertex 3 is (0.5, NaN"));
    let mut bad = t.clone();
    bad[5][2] = 8;
    assert!(err(v.clone(), bad).contains("triangle 5 is"));
    let line = vec![[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
    assert!(err(line, vec![[0, 1, 2], [0, 0, 1]]).contains("zero area"));
}

#[test]
fn a_segment_first_hits_the_box_face_it_enters_from_outside() {
    let (v, t) = box_mesh([0.4, 0.2, 0.1]);
    let m = MeshSurface::new(v, t).unwrap();
    let mut rng = SplitMix64(11);
    for _ in 0..200 {
        // From 2 m off, toward a random point inside the box: the first front face crossed is the slab
        // test's entry, the far faces (seen from behind) never.
        let o = random_point(&mut rng, 2.0);
        if o.iter().zip([0.2, 0.1, 0.05]).all(|(c, h)| c.abs() <= h) {
            continue;
        }
        let target = [0.18, 0.08, 0.04].map(|h| (2.0 * uniform(&mut rng) - 1.0) * h);
        let d = sub(target, o);
        let len = dot(d, d).sqrt();
        let d = d.map(|c| c / len);
        let (t_hit, tri) = m.first_hit(o, d, 10.0).expect("the segment enters the box");
        let entry = (0..3)
            .map(|k| {
                let h = [0.2, 0.1, 0.05][k];
                ((-h - o[k]) / d[k]).min((h - o[k]) / d[k])
            })
            .fold(f64::NEG_INFINITY, f64::max);
        assert!((t_hit - entry).abs() < 1e-9, "{t_hit} vs {entry}");
        assert!(dot(m.normals()[tri as usize], d) < 0.0);
        // A segment that ends before the box does not reach it.
        assert!(m.first_hit(o, d, entry - 1e-6).is_none());
    }
}
