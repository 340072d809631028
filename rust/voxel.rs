//! Voxel-grid downsampling to per-voxel centroids: the same set of points as PCL's `VoxelGrid`.
//!
//! PCL puts a point in voxel floor(p / leaf) and emits the mean of each voxel's points; so do we (the
//! order of the output differs: ours is the order in which voxels are first met in the input).

use crate::grid::P3;
use crate::slots::assign_slots;

/// Per-voxel centroids of `points` for cubic voxels of edge `leaf`.
pub fn voxel_downsample(points: &[P3], leaf: f32) -> Vec<P3> {
    voxel_downsample_labeled(points, None, leaf).0
}

/// Voxel centroids, and for each voxel whether any of its points is flagged in `labels`.
///
/// Clustering voxelises the no-ground cloud once with the foreground flags instead of voxelising the
/// foreground and the whole cloud separately: the voxels are the same, and no point is counted twice.
pub fn voxel_downsample_labeled(
    points: &[P3],
    labels: Option<&[bool]>,
    leaf: f32,
) -> (Vec<P3>, Vec<bool>) {
    let (slots, n) = assign_slots(points, 1.0 / leaf);
    centroids_of(points, labels, &slots, n)
}

/// Voxel centroids and each point's voxel (its index among the centroids): the default profile matches
/// the background model on the voxels and hands each point its voxel's answer.
pub fn voxel_downsample_slots(points: &[P3], leaf: f32) -> (Vec<P3>, Vec<u32>) {
    let (slots, n) = assign_slots(points, 1.0 / leaf);
    let (centroids, _) = centroids_of(points, None, &slots, n);
    (centroids, slots)
}

/// The centroid of each of the `n` voxels that `slots` puts the points in, and whether any of a voxel's
/// points is flagged in `labels`.
fn centroids_of(
    points: &[P3],
    labels: Option<&[bool]>,
    slots: &[u32],
    n: usize,
) -> (Vec<P3>, Vec<bool>) {
    let mut sums = vec![[0.0f64; 3]; n];
    let mut counts = vec![0u32; n];
    let mut flags = vec![false; n];
    for (i, (p, &s)) in points.iter().zip(slots).enumerate() {
        let s = s as usize;
        sums[s][0] += p[0] as f64;
        sums[s][1] += p[1] as f64;
        sums[s][2] += p[2] as f64;
        counts[s] += 1;
        if let Some(l) = labels {
            flags[s] |= l[i];
        }
    }
    let centroids = sums
        .iter()
        .zip(&counts)
        .map(|(s, &c)| {
            let c = c as f64;
            [(s[0] / c) as f32, (s[1] / c) as f32, (s[2] / c) as f32]
        })
        .collect();
    (centroids, flags)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroids_per_voxel() {
        let pts = vec![
            [0.01, 0.01, 0.01],
            [0.03, 0.03, 0.03],
            [0.11, 0.0, 0.0],
            [-0.01, 0.0, 0.0],
        ];
        let out = voxel_downsample(&pts, 0.1);
        assert_eq!(out.len(), 3);
        assert!((out[0][0] - 0.02).abs() < 1e-6 && (out[0][2] - 0.02).abs() < 1e-6);
        assert!((out[1][0] - 0.11).abs() < 1e-6);
        assert!(
            (out[2][0] + 0.01).abs() < 1e-6,
            "negative coordinates floor to voxel -1"
        );
    }

    #[test]
    fn labels_are_any_of_the_voxel() {
        let pts = vec![[0.01, 0.0, 0.0], [0.02, 0.0, 0.0], [0.5, 0.0, 0.0]];
        let (c, f) = voxel_downsample_labeled(&pts, Some(&[false, true, false]), 0.1);
        assert_eq!(c.len(), 2);
        assert_eq!(f, vec![true, false]);
    }

    #[test]
    fn slots_name_each_points_voxel() {
        let pts = vec![[0.01, 0.0, 0.0], [0.5, 0.0, 0.0], [0.02, 0.0, 0.0]];
        let (c, s) = voxel_downsample_slots(&pts, 0.1);
        assert_eq!(s, vec![0, 1, 0]);
        assert_eq!(c, voxel_downsample(&pts, 0.1));
    }

    #[test]
    fn empty_input() {
        assert!(voxel_downsample(&[], 0.1).is_empty());
    }
}
