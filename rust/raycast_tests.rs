//! Tests of [`crate::raycast`].

use crate::raycast::*;

const INF: f64 = f64::INFINITY;

fn unit(v: V3) -> V3 {
    let l = dot(v, v).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn close(a: f64, b: f64) -> bool {
    (a == b) || (a - b).abs() <= 1e-12 * b.abs().max(1.0)
}

fn unit_box(yaw: f64) -> Primitive {
    Primitive::yaw_box([0.0, 0.0, 0.0], [2.0, 2.0, 2.0], yaw)
}

#[test]
fn plane_in_front_hits_behind_misses() {
    let floor = Primitive::Plane {
        point: [0.0, 0.0, 0.0],
        normal: [0.0, 0.0, 2.0],
    };
    assert!(close(
        floor.intersect([0.0, 0.0, 3.0], [0.0, 0.0, -1.0]),
        3.0
    ));
    // Two-sided: from below too.
    assert!(close(
        floor.intersect([0.0, 0.0, -2.0], [0.0, 0.0, 1.0]),
        2.0
    ));
    // The plane behind the ray, and a ray parallel to it: misses.
    assert_eq!(floor.intersect([0.0, 0.0, 3.0], [0.0, 0.0, 1.0]), INF);
    assert_eq!(floor.intersect([0.0, 0.0, 3.0], [1.0, 0.0, 0.0]), INF);
    // A ray starting on the plane does not hit it again.
    assert_eq!(floor.intersect([0.0, 0.0, 0.0], [0.0, 0.0, -1.0]), INF);
}

#[test]
fn box_faces_corner_edge_and_inside() {
    let b = unit_box(0.0);
    assert!(close(b.intersect([-5.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 4.0));
    // Through the corner (1,1,1) along the diagonal: distance 2*sqrt(3) from (3,3,3).
    let d = unit([-1.0, -1.0, -1.0]);
    assert!(close(b.intersect([3.0, 3.0, 3.0], d), 2.0 * 3f64.sqrt()));
    // Along an edge, just inside it: meets the face x = -1.
    let e = 1.0 - 1e-12;
    assert!(close(b.intersect([-5.0, e, e], [1.0, 0.0, 0.0]), 4.0));
    // Exactly on a face plane the slab test gives 0 * inf = nan and, as in NumPy, a miss.
    assert_eq!(b.intersect([-5.0, 1.0, 0.0], [1.0, 0.0, 0.0]), INF);
    // Just past the edge: a miss.
    assert_eq!(b.intersect([-5.0, 1.0 + 1e-6, 1.0], [1.0, 0.0, 0.0]), INF);
    // From inside: the inside face.
    assert!(close(b.intersect([0.5, 0.0, 0.0], [1.0, 0.0, 0.0]), 0.5));
    // Box behind the ray.
    assert_eq!(b.intersect([5.0, 0.0, 0.0], [1.0, 0.0, 0.0]), INF);
}

#[test]
fn yawed_box_corner() {
    // Yawed 45 degrees, the corner of the 2x2 footprint lies on the x axis at sqrt(2).
    let b = unit_box(std::f64::consts::FRAC_PI_4);
    assert!(close(
        b.intersect([5.0, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        5.0 - 2f64.sqrt()
    ));
    assert!(close(
        b.intersect([5.0, 0.0, 0.5], [-1.0, 0.0, 0.0]),
        5.0 - 2f64.sqrt()
    ));
}

#[test]
fn cylinder_side_and_caps() {
    let c = Primitive::Cylinder {
        center: [0.0, 0.0, 1.0],
        radius: 0.5,
        height: 2.0,
    };
    assert!(close(c.intersect([-3.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 2.5));
    assert!(close(c.intersect([0.0, 0.2, 5.0], [0.0, 0.0, -1.0]), 3.0)); // top cap
    assert!(close(c.intersect([0.1, 0.0, -4.0], [0.0, 0.0, 1.0]), 4.0)); // bottom cap
    assert_eq!(c.intersect([0.6, 0.0, 5.0], [0.0, 0.0, -1.0]), INF); // beside the caps
    assert_eq!(c.intersect([-3.0, 0.0, 2.5], [1.0, 0.0, 0.0]), INF); // above it
                                                                     // Through the rim: from (-3, 0, 3) towards (-0.5, 0, 2).
    let d = unit([2.5, 0.0, -1.0]);
    assert!(close(c.intersect([-3.0, 0.0, 3.0], d), 2.5f64.hypot(1.0)));
    // From inside: the side.
    assert!(close(c.intersect([0.0, 0.0, 1.0], [0.0, 1.0, 0.0]), 0.5));
}

#[test]
fn sphere_and_frustum_and_capsule() {
    let s = Primitive::Sphere {
        center: [0.0, 0.0, 0.0],
        radius: 1.0,
    };
    assert!(close(s.intersect([0.0, 0.0, -3.0], [0.0, 0.0, 1.0]), 2.0));
    assert!(close(s.intersect([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 1.0));
    assert_eq!(s.intersect([0.0, 1.5, -3.0], [0.0, 0.0, 1.0]), INF);
    assert_eq!(s.intersect([0.0, 0.0, 3.0], [0.0, 0.0, 1.0]), INF);
    // A cone of base radius 1 and height 2: from the side at mid height, radius 0.5.
    let cone = Primitive::Frustum {
        center: [0.0, 0.0, 0.0],
        r_bottom: 1.0,
        r_top: 0.0,
        height: 2.0,
    };
    assert!(close(
        cone.intersect([-3.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        2.5
    ));
    assert!(close(
        cone.intersect([0.5, 0.0, -3.0], [0.0, 0.0, 1.0]),
        2.0
    )); // base
    assert!(close(
        cone.intersect([0.0, 0.0, 3.0], [0.0, 0.0, -1.0]),
        2.0
    )); // apex
    let cap = Primitive::Capsule {
        p0: [0.0, 0.0, 0.0],
        p1: [0.0, 0.0, 2.0],
        radius: 0.5,
    };
    assert!(close(cap.intersect([-3.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 2.5));
    assert!(close(cap.intersect([0.0, 0.0, 5.0], [0.0, 0.0, -1.0]), 2.5));
    assert!(close(cap.intersect([0.0, 0.0, -5.0], [0.0, 0.0, 1.0]), 4.5));
    assert_eq!(cap.intersect([-3.0, 0.6, 1.0], [1.0, 0.0, 0.0]), INF);
}

#[test]
fn nearest_over_shapes_with_compound_ids() {
    let shapes = [
        Shape {
            prim: Primitive::Plane {
                point: [0.0, 0.0, 0.0],
                normal: [0.0, 0.0, 1.0],
            },
            id: 0,
        },
        // One compound object (id 1): a sphere on a cylinder.
        Shape {
            prim: Primitive::Cylinder {
                center: [2.0, 0.0, 0.5],
                radius: 0.3,
                height: 1.0,
            },
            id: 1,
        },
        Shape {
            prim: Primitive::Sphere {
                center: [2.0, 0.0, 1.3],
                radius: 0.3,
            },
            id: 1,
        },
    ];
    let origins = [[0.0, 0.0, 1.0]];
    let dirs = [
        unit([2.0, 0.0, 0.3]),  // the sphere part, towards its centre
        unit([2.0, 0.0, -0.5]), // the cylinder part, its side at x = 1.7
        [0.0, 0.0, -1.0],       // the floor
        [0.0, 0.0, 1.0],        // nothing
    ];
    let (dist, ids) = nearest_hits(&shapes, &origins, &dirs);
    assert_eq!(ids, vec![1, 1, 0, -1]);
    assert!(close(dist[0], 4.09f64.sqrt() - 0.3));
    assert!(close(dist[1], 0.85 * 4.25f64.sqrt()));
    assert!(close(dist[2], 1.0));
    assert_eq!(dist[3], INF);
}

#[test]
fn many_rays_split_over_threads_match_one_by_one() {
    let shapes = [Shape {
        prim: unit_box(0.3),
        id: 7,
    }];
    let dirs: Vec<V3> = (0..20_000)
        .map(|i| {
            let a = i as f64 * 1e-3;
            unit([a.cos(), a.sin(), 0.1 * (a * 3.0).sin()])
        })
        .collect();
    let origins = [[-4.0, 0.5, 0.2]];
    let (dist, ids) = nearest_hits(&shapes, &origins, &dirs);
    for (i, d) in dirs.iter().enumerate() {
        let t = shapes[0].prim.intersect(origins[0], *d);
        assert_eq!(dist[i], t);
        assert_eq!(ids[i], if t.is_finite() { 7 } else { -1 });
    }
}
