//! Tests of `flying_pixels` on hand-made images: box edges, an oblique floor, holes, passes, bad pixels.

use super::*;

const PARAMS: JumpParams = JumpParams {
    tan_incidence: 1.191_753_6, // tan 50 degrees
    noise_rel: 0.005,
    noise_abs: 0.005,
    sigmas: 2.0,
    min_support: 3,
    passes: 2,
};

/// A pinhole camera at the origin looking along +z: an image of `w` x `h` pixels, 0.005 rad apart, of
/// a wall at depth `far` with a box at depth `near` over columns `c0..c1` and rows `r0..r1`.
fn scene(
    w: usize,
    h: usize,
    near: f32,
    far: f32,
    cols: (usize, usize),
    rows: (usize, usize),
) -> Vec<P3> {
    let mut pts = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let (ax, ay) = (
                (x as f32 - w as f32 / 2.0) * 0.005,
                (y as f32 - h as f32 / 2.0) * 0.005,
            );
            let inside = (cols.0..cols.1).contains(&x) && (rows.0..rows.1).contains(&y);
            let depth = if inside { near } else { far };
            pts.push([ax.tan() * depth, ay.tan() * depth, depth]);
        }
    }
    pts
}

fn along_ray(p: P3, range: f32) -> P3 {
    let r = dot(&p, &p).sqrt();
    [p[0] / r * range, p[1] / r * range, p[2] / r * range]
}

#[test]
fn edge_pixels_interpolated_between_box_and_wall_are_flying() {
    let (w, h) = (40, 30);
    let mut pts = scene(w, h, 2.0, 4.0, (10, 20), (10, 20));
    // Pixels on the box's right edge (column 19) and the wall's left edge next to it (column 20),
    // moved along their rays to ranges between the box (2 m) and the wall (4 m).
    let mixed = [(12, 19, 2.6), (15, 20, 3.0), (17, 19, 3.4), (11, 20, 2.5)];
    for &(y, x, range) in &mixed {
        pts[y * w + x] = along_ray(pts[y * w + x], range);
    }
    let pixels: Vec<usize> = (0..w * h).collect();
    let flying = flying_pixels_grid(&pts, &pixels, w, h, [0.0; 3], &PARAMS).unwrap();
    for &(y, x, _) in &mixed {
        assert!(flying[y * w + x], "pixel ({y}, {x}) is interpolated");
    }
    // Everything else stays: the box's own edge and corner pixels, the wall around it.
    assert_eq!(flying.iter().filter(|&&f| f).count(), mixed.len());
}

#[test]
fn an_oblique_floor_is_kept() {
    // A floor 1 m below a camera looking along it, 5.7 to 12.5 m away: ranges grow by 0.16 to 0.8 m from
    // row to row (incidence beyond 80 degrees, far more than 50), but each pixel agrees with its left and
    // right neighbours.
    let (w, h) = (30, 20);
    let mut pts = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let ax = (x as f32 - 15.0) * 0.005;
            let ay = 0.08 + y as f32 * 0.005; // below the horizon
            let depth = 1.0 / ay.tan();
            pts.push([ax.tan() * depth, 1.0, depth]);
        }
    }
    // Pixels one row apart do not agree (the test would flag them with only those neighbours).
    let rays = rays_of(&pts, [0.0; 3]);
    assert!((1..h).all(|y| !same_surface(&rays[y * w + 5], &rays[(y - 1) * w + 5], &PARAMS)));
    let pixels: Vec<usize> = (0..w * h).collect();
    let flying = flying_pixels_grid(&pts, &pixels, w, h, [0.0; 3], &PARAMS).unwrap();
    // Inside the image; in its first and last columns such a pixel has one agreeing neighbour only and
    // goes, and the second pass takes the next column (a floor seen this obliquely is the ground
    // stage's anyway).
    for (i, &f) in flying.iter().enumerate() {
        assert_eq!(f, i % w < 2 || i % w >= w - 2, "pixel {i}");
    }
}

#[test]
fn holes_give_no_evidence() {
    // A wall with every third pixel missing, and a lone pixel whose neighbours are all missing.
    let (w, h) = (30, 20);
    let all = scene(w, h, 3.0, 3.0, (0, 0), (0, 0));
    let mut pts = Vec::new();
    let mut pixels = Vec::new();
    for (i, p) in all.iter().enumerate() {
        let (y, x) = (i / w, i % w);
        let lone_area = (9..12).contains(&y) && (9..12).contains(&x);
        if (i % 3 == 0 && !lone_area) || (lone_area && (y, x) != (10, 10)) {
            continue;
        }
        pts.push(if (y, x) == (10, 10) {
            along_ray(*p, 5.0)
        } else {
            *p
        });
        pixels.push(i);
    }
    let flying = flying_pixels_grid(&pts, &pixels, w, h, [0.0; 3], &PARAMS).unwrap();
    assert!(flying.iter().all(|&f| !f));
}

#[test]
fn interpolated_pixels_supporting_each_other_fall_in_the_second_pass() {
    let (w, h) = (40, 30);
    let mut pts = scene(w, h, 2.0, 4.0, (10, 20), (10, 20));
    // Three edge pixels one above the other at the same in-between range: the middle one has a pair
    // of agreeing neighbours (above and below), the outer ones only the middle one.
    for y in [14, 15, 16] {
        pts[y * w + 19] = along_ray(pts[y * w + 19], 3.0);
    }
    let pixels: Vec<usize> = (0..w * h).collect();
    let flags = |passes| {
        let params = JumpParams { passes, ..PARAMS };
        let f = flying_pixels_grid(&pts, &pixels, w, h, [0.0; 3], &params).unwrap();
        [f[14 * w + 19], f[15 * w + 19], f[16 * w + 19]]
    };
    assert_eq!(flags(1), [true, false, true]);
    assert_eq!(flags(2), [true, true, true]);
}

#[test]
fn bad_pixels_are_errors() {
    let pts = vec![[0.0, 0.0, 1.0], [0.0, 0.01, 1.0]];
    let e = flying_pixels_grid(&pts, &[0, 0], 2, 2, [0.0; 3], &PARAMS).unwrap_err();
    assert!(e.contains("pixels[1] is 0"), "{e}");
    let e = flying_pixels_grid(&pts, &[0, 4], 2, 2, [0.0; 3], &PARAMS).unwrap_err();
    assert!(e.contains("outside the 2 x 2 image"), "{e}");
    let e = flying_pixels_grid(&pts, &[0], 2, 2, [0.0; 3], &PARAMS).unwrap_err();
    assert!(e.contains("1 entries for 2 points"), "{e}");
}

#[test]
fn unorganised_cloud_gives_the_same_flags_in_any_order() {
    let (w, h) = (40, 30);
    let mut pts = scene(w, h, 2.0, 4.0, (10, 20), (10, 20));
    let mixed = [(12, 19, 2.6), (15, 20, 3.0), (17, 19, 3.4)];
    for &(y, x, range) in &mixed {
        pts[y * w + x] = along_ray(pts[y * w + x], range);
    }
    // Seen from a sensor at (1, 2, 3): the same scene moved.
    let origin = [1.0, 2.0, 3.0];
    let moved: Vec<P3> = pts
        .iter()
        .map(|p| [p[0] + 1.0, p[1] + 2.0, p[2] + 3.0])
        .collect();
    let flying = flying_pixels_rays(&moved, origin, 8, &PARAMS);
    for &(y, x, _) in &mixed {
        assert!(flying[y * w + x], "pixel ({y}, {x}) is interpolated");
    }
    assert_eq!(flying.iter().filter(|&&f| f).count(), mixed.len());
    // Reversed point order: the same points flagged.
    let reversed: Vec<P3> = moved.iter().rev().copied().collect();
    let back = flying_pixels_rays(&reversed, origin, 8, &PARAMS);
    let back: Vec<bool> = back.into_iter().rev().collect();
    assert_eq!(back, flying);
}

#[test]
fn tiny_clouds_and_points_at_the_sensor() {
    assert!(flying_pixels_rays(&[], [0.0; 3], 8, &PARAMS).is_empty());
    assert_eq!(
        flying_pixels_rays(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], [0.0; 3], 8, &PARAMS),
        vec![false, false]
    );
}
