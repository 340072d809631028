//! Radius outlier removal: points with too few neighbours are isolated returns, not surfaces.
//!
//! ToF cameras return "flying pixels" on depth edges, ranges between the foreground and the background
//! that float in the air along the view ray; noisy LiDAR returns do the same in fewer numbers. They
//! stretch a robot's cluster along the ray and spoil its box. A point of a real surface has neighbours
//! at the sensor's sampling spacing; a flying pixel mostly has none.

use crate::grid::{Grid, P3};

/// Keep-mask: true for points with at least `min_neighbors` other points within `radius`.
pub fn radius_outlier_mask(points: &[P3], radius: f32, min_neighbors: usize) -> Vec<bool> {
    if min_neighbors == 0 {
        return vec![true; points.len()];
    }
    // Cells of twice the radius: a point's own cell and its neighbours hold its surface neighbours, and
    // most points find enough of them in the first cells visited.
    let grid = Grid::build(points, 2.0 * radius);
    // The query point itself is within the radius, hence "more than".
    if crate::par::parallel_for(points.len()) {
        use rayon::prelude::*;
        return crate::par::install(|| {
            points
                .par_iter()
                .map(|q| grid.more_than_within(q, radius, min_neighbors))
                .collect()
        });
    }
    points
        .iter()
        .map(|q| grid.more_than_within(q, radius, min_neighbors))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolated_points_go_surface_points_stay() {
        let mut pts: Vec<P3> = (0..100)
            .map(|i| [0.02 * (i % 10) as f32, 0.02 * (i / 10) as f32, 0.0])
            .collect();
        pts.push([0.1, 0.1, 0.5]); // floating
        pts.push([0.1, 0.1, 0.52]); // a pair of floating points: one neighbour each
        let keep = radius_outlier_mask(&pts, 0.05, 2);
        assert!(keep[..100].iter().all(|&k| k));
        assert_eq!(&keep[100..], &[false, false]);
        assert_eq!(radius_outlier_mask(&pts, 0.05, 1)[100..], [true, true]);
        assert!(radius_outlier_mask(&[], 0.05, 2).is_empty());
    }
}
