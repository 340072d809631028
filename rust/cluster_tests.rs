//! Tests of [`crate::cluster`].

use crate::cluster::*;
use crate::grid::dist2;
use crate::grid::{Grid, P3};

fn blob(c: [f32; 3], n: usize, step: f32) -> Vec<P3> {
    (0..n)
        .map(|i| {
            [
                c[0] + step * (i % 5) as f32,
                c[1] + step * (i / 5) as f32,
                c[2],
            ]
        })
        .collect()
}

#[test]
fn two_separate_foreground_blobs() {
    let mut pts = blob([0.0, 0.0, 0.0], 25, 0.05);
    pts.extend(blob([2.0, 0.0, 0.0], 25, 0.05));
    let fg = vec![true; 50];
    let (labels, info) = grow_clusters(&pts, &fg, 0.1, 0.5, Validity::EarlyStop);
    assert_eq!(info.len(), 2);
    assert!(labels[..25].iter().all(|&l| l == 0) && labels[25..].iter().all(|&l| l == 1));
    assert!(info
        .iter()
        .all(|c| c.valid && c.n_total == 25 && c.n_fg == 25));
}

#[test]
fn a_stray_foreground_point_on_a_wall_is_invalid_and_stops_early() {
    let mut pts: Vec<P3> = (0..400)
        .map(|i| [0.05 * (i % 20) as f32, 0.05 * (i / 20) as f32, 1.0])
        .collect();
    let mut fg = vec![false; pts.len()];
    fg[210] = true;
    pts.push([5.0, 5.0, 5.0]);
    fg.push(false);
    let (labels, info) = grow_clusters(&pts, &fg, 0.06, 0.5, Validity::EarlyStop);
    assert_eq!(info.len(), 1);
    assert!(!info[0].valid);
    assert!(
        info[0].n_total < 20,
        "stopped early, took {}",
        info[0].n_total
    );
    assert_eq!(labels[400], -1);
}

/// A 10x6x6 block of foreground voxels with a 4-voxel arm whose tip touches a 7x7 background panel
/// (88% foreground in all); `tip_first` puts the arm's tip first in the input, so it seeds.
fn robot_touching_a_panel(tip_first: bool) -> (Vec<P3>, Vec<bool>) {
    let v = 0.05;
    let mut robot: Vec<P3> = Vec::new();
    for i in 0..10 {
        for j in 0..6 {
            for k in 0..6 {
                robot.push([i as f32 * v, j as f32 * v, k as f32 * v]);
            }
        }
    }
    robot.extend((10..14).map(|i| [i as f32 * v, 3.0 * v, 3.0 * v]));
    if tip_first {
        robot.rotate_right(1);
    }
    let n = robot.len();
    for j in 0..7 {
        for k in 0..7 {
            robot.push([14.0 * v, j as f32 * v, k as f32 * v]);
        }
    }
    let fg = (0..robot.len()).map(|i| i < n).collect();
    (robot, fg)
}

#[test]
fn early_stop_depends_on_the_seed_and_the_component_rule_does_not() {
    let (body_first, fg) = robot_touching_a_panel(false);
    let (tip_first, _) = robot_touching_a_panel(true);
    let whole = ClusterInfo {
        valid: true,
        n_fg: 364,
        n_total: 413,
    };
    let (_, info) = grow_clusters(&body_first, &fg, 0.06, 0.5, Validity::EarlyStop);
    assert_eq!(info, vec![whole]);
    // Seeded at the tip: growing stops at 3 foreground voxels of 8 (the arm, then the panel), invalid,
    // and the body is a second cluster without them.
    let (_, info) = grow_clusters(&tip_first, &fg, 0.06, 0.5, Validity::EarlyStop);
    assert_eq!(info.len(), 2);
    assert!(!info[0].valid && info[0].n_fg < info[0].n_total / 2 && info[1].valid);
    for pts in [&body_first, &tip_first] {
        let (labels, info) = grow_clusters(pts, &fg, 0.06, 0.5, Validity::Component);
        assert_eq!(info, vec![whole]);
        assert!(labels.iter().all(|&l| l == 0));
    }
    // Below the minimum, the component is invalid under either rule, and growing finds it so before it
    // is grown out: its 364 foreground voxels cannot make 0.9 of more than 404.
    for pts in [&body_first, &tip_first] {
        let (_, info) = grow_clusters(pts, &fg, 0.06, 0.9, Validity::Component);
        assert!(info.iter().all(|c| !c.valid), "{info:?}");
        let (_, info) = grow_regions(pts, &fg, 0.06, 0.9, Validity::Component);
        assert!(info.iter().all(|c| !c.valid), "{info:?}");
        assert!(info.iter().map(|c| c.n_total).sum::<u32>() < 413);
    }
}

/// Connected components (brute force) of the points within `radius` of each other: label per point.
fn components(pts: &[P3], radius: f32) -> Vec<usize> {
    let mut comp = vec![usize::MAX; pts.len()];
    let mut n = 0;
    for s in 0..pts.len() {
        if comp[s] != usize::MAX {
            continue;
        }
        comp[s] = n;
        let mut stack = vec![s];
        while let Some(i) = stack.pop() {
            for j in 0..pts.len() {
                if comp[j] == usize::MAX && dist2(&pts[i], &pts[j]) <= radius * radius {
                    comp[j] = n;
                    stack.push(j);
                }
            }
        }
        n += 1;
    }
    comp
}

#[test]
fn component_rule_finds_exactly_the_valid_components_in_any_order() {
    let mut r = crate::test_rng::uniform(7u64);
    for case in 0..40 {
        // Blobs of mixed foreground share on a sparse background, and a few stray points.
        let mut pts: Vec<P3> = Vec::new();
        let mut fg = Vec::new();
        for b in 0..6 {
            let c = [r() * 3.0, r() * 3.0, r()];
            let p_fg = [0.9, 0.6, 0.45, 0.2, 0.05, 0.5][b];
            for _ in 0..(10 + (r() * 40.0) as usize) {
                pts.push([c[0] + r() * 0.4, c[1] + r() * 0.4, c[2] + r() * 0.4]);
                fg.push(r() < p_fg);
            }
        }
        let share = [0.5, 0.3, 0.7, 0.0, 1.0][case % 5];
        let comp = components(&pts, 0.1);
        let n_comp = comp.iter().max().map_or(0, |m| m + 1);
        let mut counts = vec![(0u32, 0u32); n_comp];
        for (i, &c) in comp.iter().enumerate() {
            counts[c].0 += fg[i] as u32;
            counts[c].1 += 1;
        }
        let want = |c: usize| counts[c].0 > 0 && counts[c].0 as f32 >= share * counts[c].1 as f32;
        // The input reversed and rotated: the same valid point sets.
        let n = pts.len();
        for perm in [
            (0..n).collect::<Vec<usize>>(),
            (0..n).rev().collect(),
            (0..n).map(|i| (i * 7 + 3) % n).collect(),
        ] {
            if perm.iter().collect::<std::collections::HashSet<_>>().len() != n {
                continue;
            }
            let p: Vec<P3> = perm.iter().map(|&i| pts[i]).collect();
            let f: Vec<bool> = perm.iter().map(|&i| fg[i]).collect();
            let (labels, info) = grow_clusters(&p, &f, 0.1, share, Validity::Component);
            for (k, &i) in perm.iter().enumerate() {
                let l = labels[k];
                let valid = l >= 0 && info[l as usize].valid;
                assert_eq!(valid, want(comp[i]), "case {case}, point {i}");
            }
            for (k, c) in info.iter().enumerate().filter(|(_, c)| c.valid) {
                let members: Vec<usize> = (0..n).filter(|&q| labels[q] == k as i32).collect();
                let c0 = comp[perm[members[0]]];
                assert_eq!(
                    members.len() as u32,
                    counts[c0].1,
                    "a valid cluster is its component"
                );
                assert_eq!((c.n_fg, c.n_total), counts[c0]);
            }
            // Numbered by their lowest foreground point.
            let firsts: Vec<usize> = (0..info.len())
                .map(|k| (0..n).find(|&q| labels[q] == k as i32 && f[q]).unwrap())
                .collect();
            assert!(firsts.windows(2).all(|w| w[0] < w[1]), "{firsts:?}");
        }
    }
}

#[test]
fn all_foreground_components_equal_growing() {
    let mut r = crate::test_rng::uniform(11u64);
    let pts: Vec<P3> = (0..3000)
        .map(|_| [r() * 4.0 - 1.0, r() * 3.0, r() * 1.5])
        .collect();
    let fg = vec![true; pts.len()];
    for rule in [Validity::EarlyStop, Validity::Component] {
        for radius in [0.05f32, 0.1, 0.2] {
            let want = grow_regions(&pts, &fg, radius, 0.5, rule);
            assert!(want.1.len() > 1);
            assert_eq!(grow_clusters(&pts, &fg, radius, 0.5, rule), want);
        }
    }
}

#[test]
fn seed_growing_and_cropping() {
    let mut pts = blob([0.0, 0.0, 0.0], 10, 0.05);
    pts.push([1.0, 1.0, 1.0]);
    let g = Grid::build(&pts, 0.06);
    assert_eq!(grow_from_seed(&g, 3, 0.06), (0..10).collect::<Vec<u32>>());
    assert_eq!(grow_from_seed(&g, 10, 0.06), vec![10]);
    assert!(grow_from_seed(&g, 11, 0.06).is_empty());
    let inside = crop_box(
        &pts,
        &[0.0, 0.0, 0.0],
        &[0.2, 0.2, 0.2],
        std::f32::consts::FRAC_PI_4,
    );
    assert!(inside.len() >= 3 && inside.len() < 10);
}

#[test]
fn components_give_the_valid_clusters_of_growing() {
    // Mixed clouds, from little foreground (growing's case) to mostly foreground (where grow_clusters
    // takes the components): the valid clusters, their counts and their numbering are the same.
    let mut r = crate::test_rng::uniform(23u64);
    let mut gave_up = 0;
    for case in 0..30 {
        let p_fg = [0.02, 0.1, 0.4, 0.7, 0.95][case % 5];
        let share = [0.5, 0.3, 0.8][case % 3];
        let mut pts: Vec<P3> = Vec::new();
        let mut fg = Vec::new();
        for _ in 0..8 {
            let c = [r() * 3.0, r() * 3.0, r()];
            for _ in 0..(20 + (r() * 200.0) as usize) {
                pts.push([c[0] + r() * 0.6, c[1] + r() * 0.6, c[2] + r() * 0.3]);
                fg.push(r() < p_fg);
            }
        }
        let valid_only = |(labels, info): (Vec<i32>, Vec<ClusterInfo>)| {
            let keep: Vec<usize> = (0..info.len()).filter(|&k| info[k].valid).collect();
            let labels: Vec<i32> = labels
                .iter()
                .map(|&l| {
                    keep.iter()
                        .position(|&k| l >= 0 && k == l as usize)
                        .map_or(-1, |k| k as i32)
                })
                .collect();
            (labels, keep.iter().map(|&k| info[k]).collect::<Vec<_>>())
        };
        let grown = valid_only(grow_regions(&pts, &fg, 0.1, share, Validity::Component));
        let budget = pts.len() / POINTS_PER_VISIT;
        gave_up += grow_regions_within(&pts, &fg, 0.1, share, Validity::Component, budget).is_none()
            as usize;
        assert_eq!(
            valid_only(component_clusters(&pts, &fg, 0.1, share)),
            grown,
            "case {case}"
        );
        assert_eq!(
            valid_only(grow_clusters(&pts, &fg, 0.1, share, Validity::Component)),
            grown,
            "case {case}"
        );
    }
    assert!(
        gave_up > 0 && gave_up < 30,
        "{gave_up} of 30 cases took the components"
    );
}
