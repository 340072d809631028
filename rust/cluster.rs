//! Foreground/background region growing (paper 3.4) and single-seed growing (refinement, re-finding).
//!
//! Clusters are seeded only by foreground points and grow over every point, foreground or background,
//! within `radius` of a cluster member (Euclidean clustering). A cluster whose foreground share falls
//! below `min_fg_share` is invalid, and its growing stops at once: a stray foreground point on a wall would
//! otherwise flood the whole wall. Its points stay taken, so they seed nothing else.

use crate::grid::{Grid, P3};
use std::collections::VecDeque;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ClusterInfo {
    pub valid: bool,
    pub n_fg: u32,
    pub n_total: u32,
}

/// Labels (cluster index, or -1 for points in no cluster) and the clusters' counts.
pub fn grow_clusters(
    points: &[P3],
    is_fg: &[bool],
    radius: f32,
    min_fg_share: f32,
) -> (Vec<i32>, Vec<ClusterInfo>) {
    let grid = Grid::build(points, radius);
    let mut labels = vec![-1i32; points.len()];
    let mut clusters = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..points.len() {
        if !is_fg[seed] || labels[seed] >= 0 {
            continue;
        }
        let k = clusters.len() as i32;
        labels[seed] = k;
        queue.clear();
        queue.push_back(seed as u32);
        let (mut n_fg, mut n_total) = (1u32, 1u32);
        let mut valid = true;
        while let Some(i) = queue.pop_front() {
            grid.for_each_within(&points[i as usize], radius, |j, _| {
                let j = j as usize;
                if labels[j] < 0 {
                    labels[j] = k;
                    n_total += 1;
                    n_fg += is_fg[j] as u32;
                    queue.push_back(j as u32);
                }
            });
            if (n_fg as f32) < min_fg_share * n_total as f32 {
                valid = false;
                break;
            }
        }
        clusters.push(ClusterInfo {
            valid,
            n_fg,
            n_total,
        });
    }
    (labels, clusters)
}

/// Indices of the points connected to `seed` by chains of neighbours closer than `radius`, ascending.
pub fn grow_from_seed(grid: &Grid, seed: usize, radius: f32) -> Vec<u32> {
    let n = grid.len();
    if seed >= n {
        return Vec::new();
    }
    let mut taken = vec![false; n];
    taken[seed] = true;
    let mut out = vec![seed as u32];
    let mut head = 0;
    while head < out.len() {
        let i = out[head] as usize;
        head += 1;
        grid.for_each_within(&grid.points()[i], radius, |j, _| {
            if !taken[j as usize] {
                taken[j as usize] = true;
                out.push(j);
            }
        });
    }
    out.sort_unstable();
    out
}

/// Points inside a yaw-rotated box (centre, full extents, yaw about z).
pub fn crop_box(points: &[P3], center: &[f32; 3], extents: &[f32; 3], yaw: f32) -> Vec<P3> {
    let (s, c) = yaw.sin_cos();
    let h = [extents[0] * 0.5, extents[1] * 0.5, extents[2] * 0.5];
    points
        .iter()
        .copied()
        .filter(|p| {
            let dx = p[0] - center[0];
            let dy = p[1] - center[1];
            let u = c * dx + s * dy;
            let v = -s * dx + c * dy;
            u.abs() <= h[0] && v.abs() <= h[1] && (p[2] - center[2]).abs() <= h[2]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let (labels, info) = grow_clusters(&pts, &fg, 0.1, 0.5);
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
        let (labels, info) = grow_clusters(&pts, &fg, 0.06, 0.5);
        assert_eq!(info.len(), 1);
        assert!(!info[0].valid);
        assert!(
            info[0].n_total < 20,
            "stopped early, took {}",
            info[0].n_total
        );
        assert_eq!(labels[400], -1);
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
}
