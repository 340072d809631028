//! The probabilistic background model of the paper (Algorithm 1, Equation 1), in two variants
//! ([`Matching`]) that differ in how a frame's input points find their background point and in what
//! becomes of the points a frame adds. Common to both:
//!
//! * The first cloud (and the first after the stamps went backwards) initialises the model: it is
//!   voxelised at `corr_dist` and every voxel centroid becomes a background point with
//!   `initial_probability`.
//! * An input point matched to a background point within `corr_dist` (inclusive) marks that point used,
//!   and is foreground when its θ <= `threshold`. An input point matched to nothing becomes a new
//!   background point with θ = `fade_in`·Δt, visible to the later points of the same frame, and is
//!   foreground.
//! * At the end of the frame every used point gains `fade_in`·Δt (at most 1) and every other point loses
//!   `fade_out`·Δt (at least 0). Points at 0 are removed, which keeps the model's size bounded by what
//!   the sensor keeps seeing.
//!
//! [`Matching::Reference`] is what the reference code (`background_removal.cpp` of RP_Tracking) does, and
//! what the `paper` profile runs: an input point takes the nearest point of the model *as it stood at the
//! start of the frame* whenever one is within `corr_dist`; only without one does it look at the points
//! added in this frame, and a match there only keeps it from adding another point (it is foreground
//! either way, and that point is not marked used). Points added in a frame get no Equation 1 update at
//! its end (the reference sizes its list of points to update before the loop), and keep θ = `fade_in`·Δt
//! even above 1. The first frame is matched too, against the model just made from it (Δt = 0): its points
//! farther than `corr_dist` from every voxel centroid become new points with `initial_probability`, and
//! are foreground.
//!
//! [`Matching::Nearest`] is the literal reading of Algorithm 1, which the `default` profile keeps (it
//! measured as good as the reference's order on the simulated accuracy set): the nearest of old and new
//! points wins, new points are updated by Equation 1 in their own frame like the others (θ at most 1),
//! and the first frame has no foreground.
//!
//! Matching runs in two phases with the same result as the sequential algorithm. Phase 1 finds each
//! input point's nearest point of the model as it stood at the start of the frame, visiting the input
//! cell by cell (a grid with cells of `corr_dist`: the 27 cells around a point hold all candidates).
//! Phase 2 walks the input in order and only looks at the points added so far in this frame, and only
//! where one was added nearby: usually a few hundred points, so it costs one table look-up per point.

use crate::grid::{block_around, cell_coord, cell_coords, dist2, CellBox, CellTable, Grid, P3};
use crate::voxel::voxel_downsample;

#[path = "background_scan.rs"]
mod scan;
#[cfg(test)]
#[path = "background_old.rs"]
mod scan_old;

const NONE: u32 = u32::MAX;

/// How an input point finds its background point (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Matching {
    /// The reference code: the model at the frame's start first, this frame's points only without a
    /// match there; no Equation 1 for points added in the frame; the first frame matched too.
    Reference,
    /// Algorithm 1 read literally: the nearest of old and new points; every point updated.
    Nearest,
}

#[derive(Clone, Copy, Debug)]
pub struct BackgroundParams {
    pub corr_dist: f32,
    pub threshold: f32,
    pub fade_in: f32,
    pub fade_out: f32,
    pub initial_probability: f32,
    pub matching: Matching,
}

#[derive(Clone, Debug)]
pub struct BackgroundModel {
    pub params: BackgroundParams,
    points: Vec<P3>,
    prob: Vec<f32>,
    last_stamp: Option<f64>,
    /// Buffers reused from frame to frame (no state: each frame overwrites them).
    cells: Vec<[i32; 3]>,
    scan: scan::Scratch,
}

impl BackgroundModel {
    pub fn new(params: BackgroundParams) -> BackgroundModel {
        BackgroundModel {
            params,
            points: Vec::new(),
            prob: Vec::new(),
            last_stamp: None,
            cells: Vec::new(),
            scan: scan::Scratch::default(),
        }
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

    /// The cells of a frame's points (cells of `corr_dist`), into `cells`, and the bounds of those and
    /// the model's.
    fn cells_of(&self, cloud: &[P3], cells: &mut Vec<[i32; 3]>) -> Option<CellBox> {
        let inv = 1.0 / self.params.corr_dist;
        if crate::par::parallel_streaming(cloud.len()) {
            *cells = cell_coords(cloud, inv);
        } else {
            cells.clear();
            cells.extend(cloud.iter().map(|p| cell_coord(p, inv)));
        }
        let mut bounds = CellBox::of_points(&self.points, inv);
        if let Some(cb) = CellBox::of_cells(cells.iter().copied()) {
            match bounds.as_mut() {
                Some(b) => {
                    b.include(cb.lo);
                    b.include(cb.hi);
                }
                None => bounds = Some(cb),
            }
        }
        bounds
    }

    /// Matches one frame against the model and updates it; returns the foreground mask of `cloud`.
    pub fn process(&mut self, cloud: &[P3], stamp: f64) -> Vec<bool> {
        let p = self.params;
        let reference = p.matching == Matching::Reference;
        let (dt, first) = match self.last_stamp {
            Some(t) if stamp >= t => ((stamp - t) as f32, false),
            _ => {
                self.initialize(cloud, stamp);
                if !reference {
                    return vec![false; cloud.len()];
                }
                (0.0, true)
            }
        };
        // θ of a point added in this frame: the reference keeps fade_in·Δt as it is (it gets no update
        // in its frame); Algorithm 1 read literally caps it like every other θ.
        let new_theta = match (first, reference) {
            (true, _) => p.initial_probability,
            (false, true) => p.fade_in * dt,
            (false, false) => (p.fade_in * dt).min(1.0),
        };
        let r2 = p.corr_dist * p.corr_dist;

        let mut cells = std::mem::take(&mut self.cells);
        let bounds = self.cells_of(cloud, &mut cells);
        let n_old = self.points.len();
        let mut scan = std::mem::take(&mut self.scan);
        let nearest_old = scan.nearest_existing(&self.points, cloud, &cells, bounds, p.corr_dist);

        // Phase 2, in input order: the points added during this frame. Only cells next to an added
        // point ("dirty") can find one, so every other input point keeps its phase-1 match untouched.
        let mut added = Grid::with_bounds(p.corr_dist, bounds, 64);
        let mut dirty = CellTable::new(bounds, 64);
        let mut used = vec![false; n_old];
        let mut fg = Vec::with_capacity(cloud.len());
        for (i, q) in cloud.iter().enumerate() {
            let (mut best, mut best_d2) = nearest_old[i];
            let c = cells[i];
            let near_added = dirty.get(c) != NONE;
            let mut covered = false; // reference: a point added in this frame lies within corr_dist
            if reference {
                if best == NONE && near_added {
                    added.for_each_in_block(c, |j| {
                        covered |= dist2(q, &added.points()[j as usize]) <= r2;
                    });
                }
            } else if near_added {
                added.for_each_in_block(c, |j| {
                    let d2 = dist2(q, &added.points()[j as usize]);
                    let j = n_old as u32 + j;
                    // Strictly nearer wins; on a tie the older point (lower index) wins.
                    if d2 <= r2 && (best == NONE || d2 < best_d2 || (d2 == best_d2 && j < best)) {
                        best_d2 = d2;
                        best = j;
                    }
                });
            }
            if best != NONE {
                used[best as usize] = true;
                fg.push(self.prob[best as usize] <= p.threshold);
            } else {
                if !covered {
                    added.insert(*q);
                    self.prob.push(new_theta);
                    used.push(false);
                    for cell in block_around(c) {
                        dirty.set_within_bounds(cell, 1); // queries never leave the bounds
                    }
                }
                fg.push(true);
            }
        }

        let all = self.points.iter().chain(added.points());
        let mut points = Vec::with_capacity(n_old + added.len());
        let mut prob = Vec::with_capacity(n_old + added.len());
        for (k, ((q, &u), &th)) in all.zip(&used).zip(&self.prob).enumerate() {
            let th = if reference && k >= n_old {
                th
            } else if u {
                (th + p.fade_in * dt).min(1.0)
            } else {
                (th - p.fade_out * dt).max(0.0)
            };
            if th > 0.0 {
                points.push(*q);
                prob.push(th);
            }
        }
        self.points = points;
        self.prob = prob;
        self.last_stamp = Some(stamp);
        self.cells = cells;
        self.scan = scan;
        fg
    }
}

#[cfg(test)]
#[path = "background_tests.rs"]
mod tests;
