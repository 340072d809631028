//! The probabilistic background model of the paper (Algorithm 1, Equation 1), with the reference's
//! semantics:
//!
//! * The first cloud (and the first after the stamps went backwards) initialises the model: it is
//!   voxelised at `corr_dist` and every voxel centroid becomes a background point with
//!   `initial_probability`. That frame has no foreground.
//! * Every later point looks for the nearest background point closer than `corr_dist`. If there is one,
//!   that point is marked used and the input point is foreground when its θ <= `threshold`. If there is
//!   none, the input point becomes a new background point with θ = `fade_in`·Δt, at once visible to the
//!   later points of the same frame, and is foreground.
//! * At the end of the frame every used point gains `fade_in`·Δt (at most 1) and every other point loses
//!   `fade_out`·Δt (at least 0); this includes the points added in the frame. Points at 0 are removed,
//!   which keeps the model's size bounded by what the sensor keeps seeing.
//!
//! Matching visits, for each input point, only the 27 grid cells around it; consecutive input points
//! mostly share a cell (sensor scans are ordered), so the candidates of the last cell are reused.

use crate::grid::{dist2, CellBox, Grid, P3};
use crate::voxel::voxel_downsample;

#[derive(Clone, Copy, Debug)]
pub struct BackgroundParams {
    pub corr_dist: f32,
    pub threshold: f32,
    pub fade_in: f32,
    pub fade_out: f32,
    pub initial_probability: f32,
}

#[derive(Clone, Debug)]
pub struct BackgroundModel {
    pub params: BackgroundParams,
    points: Vec<P3>,
    prob: Vec<f32>,
    last_stamp: Option<f64>,
}

impl BackgroundModel {
    pub fn new(params: BackgroundParams) -> BackgroundModel {
        BackgroundModel { params, points: Vec::new(), prob: Vec::new(), last_stamp: None }
    }

    pub fn points(&self) -> &[P3] {
        &self.points
    }

    pub fn probabilities(&self) -> &[f32] {
        &self.prob
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn last_stamp(&self) -> Option<f64> {
        self.last_stamp
    }

    pub fn reset(&mut self) {
        self.points.clear();
        self.prob.clear();
        self.last_stamp = None;
    }

    /// Starts the model from one cloud (paper 3.3: the down-sampled first cloud).
    pub fn initialize(&mut self, cloud: &[P3], stamp: f64) {
        self.points = voxel_downsample(cloud, self.params.corr_dist);
        self.prob = vec![self.params.initial_probability; self.points.len()];
        self.last_stamp = Some(stamp);
    }

    /// Matches one frame against the model and updates it; returns the foreground mask of `cloud`.
    pub fn process(&mut self, cloud: &[P3], stamp: f64) -> Vec<bool> {
        let last = match self.last_stamp {
            Some(t) if stamp >= t => t,
            _ => {
                self.initialize(cloud, stamp);
                return vec![false; cloud.len()];
            }
        };
        let dt = (stamp - last) as f32;
        let p = self.params;
        let r2 = p.corr_dist * p.corr_dist;
        let inv = 1.0 / p.corr_dist;

        let mut bounds = CellBox::of_points(&self.points, inv);
        if let Some(cb) = CellBox::of_points(cloud, inv) {
            match bounds.as_mut() {
                Some(b) => {
                    b.include(cb.lo);
                    b.include(cb.hi);
                }
                None => bounds = Some(cb),
            }
        }
        let mut grid = Grid::with_bounds(p.corr_dist, bounds, self.points.len() + cloud.len() / 4);
        for q in &self.points {
            grid.insert(*q);
        }
        let mut used = vec![false; self.points.len()];
        let mut fg = Vec::with_capacity(cloud.len());
        let mut cached: Option<[i32; 3]> = None;
        // Candidates of the cached cell: indices and a contiguous copy of their coordinates, so that the
        // distance loop over them runs on adjacent memory.
        let mut cand_idx: Vec<u32> = Vec::with_capacity(64);
        let mut cand_pts: Vec<P3> = Vec::with_capacity(64);

        for q in cloud {
            let c = grid.cell_of(q);
            if cached != Some(c) {
                grid.block_candidates(c, &mut cand_idx);
                cand_pts.clear();
                cand_pts.extend(cand_idx.iter().map(|&j| grid.points()[j as usize]));
                cached = Some(c);
            }
            let mut best = usize::MAX;
            let mut best_d2 = r2;
            for (k, b) in cand_pts.iter().enumerate() {
                let d2 = dist2(q, b);
                // Strictly nearer wins; on a tie the lower index (the older point) wins.
                if d2 < best_d2 || (d2 == best_d2 && best != usize::MAX && cand_idx[k] < cand_idx[best]) {
                    best_d2 = d2;
                    best = k;
                }
            }
            if best != usize::MAX {
                let j = cand_idx[best] as usize;
                used[j] = true;
                fg.push(self.prob[j] <= p.threshold);
            } else {
                let j = grid.insert(*q);
                self.prob.push(p.fade_in * dt);
                used.push(false);
                cand_idx.push(j);
                cand_pts.push(*q);
                fg.push(true);
            }
        }

        let all = grid.points();
        let mut points = Vec::with_capacity(all.len());
        let mut prob = Vec::with_capacity(all.len());
        for (j, &u) in used.iter().enumerate() {
            let th = if u {
                (self.prob[j] + p.fade_in * dt).min(1.0)
            } else {
                (self.prob[j] - p.fade_out * dt).max(0.0)
            };
            if th > 0.0 {
                points.push(all[j]);
                prob.push(th);
            }
        }
        self.points = points;
        self.prob = prob;
        self.last_stamp = Some(stamp);
        fg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> BackgroundParams {
        BackgroundParams { corr_dist: 0.2, threshold: 0.5, fade_in: 0.2, fade_out: 0.1, initial_probability: 0.6 }
    }

    #[test]
    fn first_frame_initialises_without_foreground() {
        let mut m = BackgroundModel::new(params());
        let fg = m.process(&[[0.05, 0.05, 0.05], [0.1, 0.1, 0.1], [1.0, 0.0, 0.0]], 0.0);
        assert_eq!(fg, vec![false; 3]);
        assert_eq!(m.len(), 2, "voxelised at corr_dist");
        assert!(m.probabilities().iter().all(|&t| t == 0.6));
    }

    #[test]
    fn equation_one_and_new_points() {
        let mut m = BackgroundModel::new(params());
        m.process(&[[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]], 0.0);
        // Frame 2 (dt 0.5): the first point is matched (0.6 > 0.5: background), the second is not seen,
        // a far point is new (foreground) and a later point of the same frame matches that new point.
        let fg = m.process(&[[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]], 0.5);
        assert_eq!(fg, vec![false, true, true]);
        let mut got: Vec<(f32, f32)> = m.points().iter().zip(m.probabilities()).map(|(p, &t)| (p[0], t)).collect();
        got.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        // matched: 0.6 + 0.2*0.5 = 0.7; unmatched: 0.6 - 0.1*0.5 = 0.55; new and matched: 0.1 + 0.1 = 0.2
        assert_eq!(got.len(), 3);
        assert!((got[0].1 - 0.7).abs() < 1e-6);
        assert!((got[1].1 - 0.55).abs() < 1e-6);
        assert!((got[2].0 - 3.0).abs() < 1e-6 && (got[2].1 - 0.2).abs() < 1e-6);
    }

    #[test]
    fn faded_points_are_removed_and_backwards_stamps_reset() {
        let mut m = BackgroundModel::new(params());
        m.process(&[[0.0, 0.0, 0.0]], 0.0);
        m.process(&[], 3.0);
        assert!((m.probabilities()[0] - 0.3).abs() < 1e-6);
        m.process(&[], 6.0);
        assert!(m.is_empty(), "0.6 - 0.1*6 = 0 removes the point");
        let fg = m.process(&[[5.0, 5.0, 5.0]], 1.0);
        assert_eq!(fg, vec![false]);
        assert_eq!(m.last_stamp(), Some(1.0));
        assert_eq!(m.len(), 1);
    }

    #[test]
    fn low_probability_match_is_foreground() {
        let mut m = BackgroundModel::new(params());
        m.process(&[[0.0, 0.0, 0.0]], 0.0);
        m.process(&[], 1.5); // 0.6 - 0.15 = 0.45 <= 0.5
        assert_eq!(m.process(&[[0.1, 0.0, 0.0]], 1.5), vec![true]);
    }
}
