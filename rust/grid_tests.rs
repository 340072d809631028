//! Tests of [`crate::grid`].

use crate::grid::*;
use crate::slots::*;

fn lcg_points(n: usize, seed: u64, scale: f32) -> Vec<P3> {
    let mut s = seed;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 33) as f32 / (1u64 << 31) as f32 - 0.5) * scale
    };
    (0..n).map(|_| [next(), next(), next()]).collect()
}

#[test]
fn within_matches_brute_force() {
    let pts = lcg_points(2000, 1, 4.0);
    let g = Grid::build(&pts, 0.3);
    for q in lcg_points(100, 2, 4.0) {
        for &r in &[0.1f32, 0.3, 0.7] {
            let got = g.within(&q, r);
            let want: Vec<u32> = (0..pts.len() as u32)
                .filter(|&i| dist2(&q, &pts[i as usize]) <= r * r)
                .collect();
            assert_eq!(got, want);
        }
    }
}

#[test]
fn nearest_matches_brute_force() {
    let pts = lcg_points(1000, 3, 3.0);
    let g = Grid::build(&pts, 0.25);
    for q in lcg_points(200, 4, 3.0) {
        let want = (0..pts.len())
            .map(|i| (i as u32, dist2(&q, &pts[i])))
            .filter(|&(_, d2)| d2 < 0.25 * 0.25)
            .min_by(|a, b| a.1.partial_cmp(&b.1).unwrap().then(a.0.cmp(&b.0)));
        let got = g.nearest_within(&q, 0.25);
        assert_eq!(got.map(|g| g.0), want.map(|w| w.0));
    }
}

#[test]
fn hashed_and_dense_agree_and_insert_outside_bounds() {
    let pts = lcg_points(500, 5, 2.0);
    let mut g = Grid::with_bounds(0.2, CellBox::of_points(&pts[..10], 5.0), 10);
    for p in &pts {
        g.insert(*p);
    }
    assert!(matches!(g.heads, CellTable::Hashed(_)));
    let dense = Grid::build(&pts, 0.2);
    assert!(matches!(dense.heads, CellTable::Dense { .. }));
    for q in lcg_points(50, 6, 2.0) {
        assert_eq!(g.within(&q, 0.2), dense.within(&q, 0.2));
    }
}

#[test]
fn far_apart_points_use_a_hash_table() {
    let pts = vec![[0.0, 0.0, 0.0], [1.0e4, 1.0e4, 50.0], [-1.0e4, 3.0, 1.0]];
    let g = Grid::build(&pts, 0.05);
    assert!(matches!(g.heads, CellTable::Hashed(_)));
    assert_eq!(g.within(&[1.0e4, 1.0e4, 50.0], 0.01), vec![1]);
}

#[test]
fn cells_far_apart_never_share_a_hashed_entry() {
    let pts = vec![[0.0, 0.0, 0.0], [(1u64 << 21) as f32 * 0.05, 0.0, 0.0]];
    let (slots, n) = assign_slots(&pts, 20.0);
    assert_eq!((slots, n), (vec![0, 1], 2));
}

#[test]
fn neighbours_exactly_one_cell_apart_are_found() {
    let pts = vec![[0.0, -1.3125, 0.0], [0.0, -0.875, 0.0]];
    let g = Grid::build(&pts, 0.4375);
    assert_eq!(g.within(&pts[0], 0.4375), vec![0, 1]);
    assert_eq!(g.within(&pts[1], 0.4375), vec![0, 1]);
}

#[test]
fn a_radius_of_many_cells_scans_the_points() {
    // 50 m around the origin in a grid of 1 cm cells: 10^12 cells, 100 points.
    let pts = lcg_points(100, 11, 1.0);
    let g = Grid::build(&pts, 0.01);
    let q = [0.0, 0.0, 0.0];
    assert_eq!(g.within(&q, 50.0), (0..100).collect::<Vec<u32>>());
    let want = (0..100u32)
        .filter(|&i| dist2(&q, &pts[i as usize]) <= 0.3f32 * 0.3)
        .collect::<Vec<u32>>();
    assert_eq!(g.within(&q, 0.3), want);
    assert!(g.more_than_within(&q, 50.0, 99) && !g.more_than_within(&q, 50.0, 100));
    let near = g.nearest_within(&q, 1.0e30).unwrap();
    let best = (0..100).min_by(|&a, &b| dist2(&q, &pts[a]).total_cmp(&dist2(&q, &pts[b])));
    assert_eq!(near.0 as usize, best.unwrap());
}

#[test]
fn integer_floor_matches_floor() {
    for &x in &[
        -2.5f32,
        -2.0,
        -1.0e-7,
        0.0,
        1.0e-7,
        0.999_999_9,
        1.0,
        3.7,
        -3.7,
        1.0e6 + 0.5,
        -8.0e6,
    ] {
        assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
    }
}

#[test]
fn two_level_slots_equal_one_level_slots() {
    let pts = lcg_points(20000, 9, 12.0);
    let cells = cell_coords(&pts, 20.0);
    let b = CellBox::of_cells(cells.iter().copied()).unwrap();
    assert_eq!(
        assign_slots_two_level(&cells, b),
        assign_slots_one_level(&cells, Some(b))
    );
    let neg: Vec<[i32; 3]> = vec![[-1, -5, -9], [-4, -4, -4], [-1, -5, -9], [3, 0, -1]];
    let nb = CellBox::of_cells(neg.iter().copied()).unwrap();
    assert_eq!(
        assign_slots_two_level(&neg, nb),
        assign_slots_one_level(&neg, Some(nb))
    );
}

#[test]
fn slots_follow_first_appearance() {
    let pts = vec![
        [0.01, 0.0, 0.0],
        [0.5, 0.0, 0.0],
        [0.02, 0.01, 0.0],
        [0.55, 0.0, 0.0],
    ];
    let (slots, n) = assign_slots(&pts, 10.0);
    assert_eq!(n, 2);
    assert_eq!(slots, vec![0, 1, 0, 1]);
}

#[test]
fn the_bounds_of_points_are_those_of_their_cells() {
    for (seed, scale) in [(1u64, 12.0f32), (2, 0.7), (3, 300.0)] {
        let pts: Vec<P3> = lcg_points(5000, seed, scale)
            .iter()
            .map(|p| [p[0] - 0.5 * scale, p[1] - 0.3 * scale, p[2]])
            .collect();
        for inv in [5.0f32, 20.0, 1.0 / 0.1153, 3.3] {
            let a = CellBox::of_points(&pts, inv).unwrap();
            let b = CellBox::of_cells(pts.iter().map(|p| cell_coord(p, inv))).unwrap();
            assert_eq!((a.lo, a.hi), (b.lo, b.hi), "seed {seed}, inv {inv}");
        }
    }
    assert!(CellBox::of_points(&[], 5.0).is_none());
}
