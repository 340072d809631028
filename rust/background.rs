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

use crate::grid::{
    assign_slots_of_cells, block_around, cell_coords, dist2, CellBox, CellTable, Grid, P3,
};

const NONE: u32 = u32::MAX;
use crate::voxel::voxel_downsample;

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
}

impl BackgroundModel {
    pub fn new(params: BackgroundParams) -> BackgroundModel {
        BackgroundModel {
            params,
            points: Vec::new(),
            prob: Vec::new(),
            last_stamp: None,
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
        let inv = 1.0 / p.corr_dist;

        let cells = cell_coords(cloud, inv);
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
        let n_old = self.points.len();
        let nearest_old = self.nearest_existing(cloud, &cells, bounds);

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
        fg
    }

    /// Phase 1: for every input point, the nearest background point of the model as it was at the start
    /// of the frame within `corr_dist` (index, squared distance), or (NONE, r²). Input points are visited cell by cell, so
    /// each cell's candidates are gathered once and scanned from a contiguous copy; the scan order does
    /// not change the result.
    fn nearest_existing(
        &self,
        cloud: &[P3],
        cells: &[[i32; 3]],
        bounds: Option<CellBox>,
    ) -> Vec<(u32, f32)> {
        let r = self.params.corr_dist;
        let r2 = r * r;
        let mut out = vec![(NONE, r2); cloud.len()];
        if self.points.is_empty() || cloud.is_empty() {
            return out;
        }
        let mut grid = Grid::with_bounds(r, bounds, self.points.len());
        for q in &self.points {
            grid.insert(*q);
        }
        let (slots, n_slots) = assign_slots_of_cells(cells, bounds);
        let mut start = vec![0u32; n_slots + 1];
        for &s in &slots {
            start[s as usize + 1] += 1;
        }
        for k in 0..n_slots {
            start[k + 1] += start[k];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; cloud.len()];
        for (i, &s) in slots.iter().enumerate() {
            order[fill[s as usize] as usize] = i as u32;
            fill[s as usize] += 1;
        }
        let scan = |slots: std::ops::Range<usize>, found: &mut dyn FnMut(u32, u32, f32)| {
            let mut buf = ScanBuffers::default();
            for s in slots {
                let members = &order[start[s] as usize..start[s + 1] as usize];
                buf.gather(&grid, cells[members[0] as usize]);
                if buf.idx.is_empty() {
                    continue;
                }
                for &i in members {
                    if let Some((j, m)) = buf.nearest(&cloud[i as usize], r2) {
                        found(i, j, m);
                    }
                }
            }
        };
        if crate::par::parallel_for(cloud.len()) {
            // Slots split into runs of about equal numbers of input points, a few per worker; each run
            // scans as the sequential loop does and the matches are written back afterwards.
            use rayon::prelude::*;
            let parts = 4 * crate::par::workers();
            let bounds: Vec<usize> = crate::par::chunks(cloud.len(), parts)
                .iter()
                .map(|r| start.partition_point(|&p| (p as usize) < r.start))
                .chain(std::iter::once(n_slots))
                .collect();
            let found: Vec<Vec<(u32, u32, f32)>> = crate::par::install(|| {
                bounds
                    .par_windows(2)
                    .map(|w| {
                        let mut v = Vec::with_capacity(start[w[1]] as usize - start[w[0]] as usize);
                        scan(w[0]..w[1], &mut |i, j, m| v.push((i, j, m)));
                        v
                    })
                    .collect()
            });
            for (i, j, m) in found.into_iter().flatten() {
                out[i as usize] = (j, m);
            }
        } else {
            scan(0..n_slots, &mut |i, j, m| out[i as usize] = (j, m));
        }
        out
    }
}

const LANES: usize = 8;

/// One cell's candidates for phase 1, gathered once and laid out by coordinate for the scan.
#[derive(Default)]
struct ScanBuffers {
    idx: Vec<u32>,
    cx: Vec<f32>,
    cy: Vec<f32>,
    cz: Vec<f32>,
    d2: Vec<f32>,
}

impl ScanBuffers {
    /// The model points of the 27 cells around `cell`, ascending by index, padded to whole lanes.
    fn gather(&mut self, grid: &Grid, cell: [i32; 3]) {
        grid.block_candidates(cell, &mut self.idx);
        if self.idx.is_empty() {
            return;
        }
        self.idx.sort_unstable(); // the first minimum found is then the lowest index
        self.cx.clear();
        self.cy.clear();
        self.cz.clear();
        for &j in &self.idx {
            let b = grid.points()[j as usize];
            self.cx.push(b[0]);
            self.cy.push(b[1]);
            self.cz.push(b[2]);
        }
        // Pad to whole lanes with points at infinity (their distance is +inf, never a match).
        while !self.cx.len().is_multiple_of(LANES) {
            self.cx.push(f32::INFINITY);
            self.cy.push(f32::INFINITY);
            self.cz.push(f32::INFINITY);
        }
    }

    /// The nearest candidate of `q` within `r2` (squared), lowest index on a tie: (index, squared distance).
    #[inline]
    fn nearest(&mut self, q: &P3, r2: f32) -> Option<(u32, f32)> {
        self.d2.clear();
        self.d2.extend(
            self.cx
                .iter()
                .zip(&self.cy)
                .zip(&self.cz)
                .map(|((x, y), z)| {
                    let (dx, dy, dz) = (x - q[0], y - q[1], z - q[2]);
                    dx * dx + dy * dy + dz * dz
                }),
        );
        let m = min_of(&self.d2);
        if m <= r2 {
            let k = self.d2.iter().position(|&v| v == m).unwrap_or(0);
            Some((self.idx[k], m))
        } else {
            None
        }
    }
}

/// The smallest value of a slice whose length is a multiple of [`LANES`]. Independent accumulators
/// break the chain of dependent comparisons that a plain fold makes, and let the loop vectorise.
#[inline]
fn min_of(v: &[f32]) -> f32 {
    let mut acc = [f32::INFINITY; LANES];
    for c in v.chunks_exact(LANES) {
        for k in 0..LANES {
            acc[k] = if c[k] < acc[k] { c[k] } else { acc[k] };
        }
    }
    let lo = |a: f32, b: f32| if b < a { b } else { a };
    lo(
        lo(lo(acc[0], acc[1]), lo(acc[2], acc[3])),
        lo(lo(acc[4], acc[5]), lo(acc[6], acc[7])),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(matching: Matching) -> BackgroundParams {
        BackgroundParams {
            corr_dist: 0.2,
            threshold: 0.5,
            fade_in: 0.2,
            fade_out: 0.1,
            initial_probability: 0.6,
            matching,
        }
    }

    fn by_x(m: &BackgroundModel) -> Vec<(f32, f32)> {
        let mut got: Vec<(f32, f32)> = m
            .points()
            .iter()
            .zip(m.probabilities())
            .map(|(p, &t)| (p[0], t))
            .collect();
        got.sort_by(|a, b| a.0.total_cmp(&b.0));
        got
    }

    #[test]
    fn first_frame_initialises_without_foreground() {
        let mut m = BackgroundModel::new(params(Matching::Nearest));
        let fg = m.process(&[[0.05, 0.05, 0.05], [0.1, 0.1, 0.1], [1.0, 0.0, 0.0]], 0.0);
        assert_eq!(fg, vec![false; 3]);
        assert_eq!(m.len(), 2, "voxelised at corr_dist");
        assert!(m.probabilities().iter().all(|&t| t == 0.6));
    }

    #[test]
    fn reference_matches_the_first_frame_against_its_voxels() {
        // Nine points near a voxel's corner and one at its far corner: the centroid (0.028 on each axis)
        // is 0.28 from the far point, which then becomes a point of its own (θ = initial) and foreground.
        let mut cloud = vec![[0.01f32, 0.01, 0.01]; 9];
        cloud.push([0.19, 0.19, 0.19]);
        cloud.push([1.05, 0.05, 0.05]);
        let mut m = BackgroundModel::new(params(Matching::Reference));
        let fg = m.process(&cloud, 0.0);
        let mut want = vec![false; 11];
        want[9] = true;
        assert_eq!(fg, want);
        assert_eq!(m.len(), 3);
        assert!(m.probabilities().iter().all(|&t| t == 0.6));
        assert_eq!(m.points()[2], [0.19, 0.19, 0.19]);
    }

    #[test]
    fn equation_one_and_new_points() {
        let mut m = BackgroundModel::new(params(Matching::Nearest));
        m.process(&[[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]], 0.0);
        // Frame 2 (dt 0.5): the first point is matched (0.6 > 0.5: background), the second is not seen,
        // a far point is new (foreground) and a later point of the same frame matches that new point.
        let fg = m.process(&[[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]], 0.5);
        assert_eq!(fg, vec![false, true, true]);
        let got = by_x(&m);
        // matched: 0.6 + 0.2*0.5 = 0.7; unmatched: 0.6 - 0.1*0.5 = 0.55; new and matched: 0.1 + 0.1 = 0.2
        assert_eq!(got.len(), 3);
        assert!((got[0].1 - 0.7).abs() < 1e-6);
        assert!((got[1].1 - 0.55).abs() < 1e-6);
        assert!((got[2].0 - 3.0).abs() < 1e-6 && (got[2].1 - 0.2).abs() < 1e-6);
    }

    #[test]
    fn reference_leaves_new_points_as_they_were_added() {
        let mut m = BackgroundModel::new(params(Matching::Reference));
        m.process(&[[0.05, 0.05, 0.05], [1.05, 0.05, 0.05]], 0.0);
        let fg = m.process(&[[0.06, 0.05, 0.05], [3.0, 0.0, 0.0], [3.1, 0.0, 0.0]], 0.5);
        assert_eq!(fg, vec![false, true, true]);
        // The new point keeps fade_in·Δt = 0.1; 3.1 only found it (no second point, no gain).
        let got = by_x(&m);
        assert_eq!(got.len(), 3);
        assert!((got[0].1 - 0.7).abs() < 1e-6 && (got[1].1 - 0.55).abs() < 1e-6);
        assert!((got[2].0 - 3.0).abs() < 1e-6 && (got[2].1 - 0.1).abs() < 1e-6);
    }

    #[test]
    fn reference_prefers_the_old_model_to_a_nearer_new_point() {
        // One old point at 0 (θ 0.6). Frame 2 (Δt 0.1): 0.35 finds nothing old and is added (θ 0.02);
        // 0.18 is 0.17 from it but 0.18 from the old point: the reference takes the old one (background,
        // it gains 0.02), the literal reading the new one (foreground; the old point loses 0.01).
        let frame: [P3; 2] = [[0.35, 0.0, 0.0], [0.18, 0.0, 0.0]];
        let mut r = BackgroundModel::new(params(Matching::Reference));
        r.process(&[[0.0, 0.0, 0.0]], 0.0);
        assert_eq!(r.process(&frame, 0.1), vec![true, false]);
        let got = by_x(&r);
        assert!((got[0].1 - 0.62).abs() < 1e-6 && (got[1].1 - 0.02).abs() < 1e-6);
        let mut n = BackgroundModel::new(params(Matching::Nearest));
        n.process(&[[0.0, 0.0, 0.0]], 0.0);
        assert_eq!(n.process(&frame, 0.1), vec![true, true]);
        let got = by_x(&n);
        assert!((got[0].1 - 0.59).abs() < 1e-6 && (got[1].1 - 0.04).abs() < 1e-6);
    }

    #[test]
    fn faded_points_are_removed_and_backwards_stamps_reset() {
        for matching in [Matching::Reference, Matching::Nearest] {
            let mut m = BackgroundModel::new(params(matching));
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
    }

    #[test]
    fn low_probability_match_is_foreground() {
        for matching in [Matching::Reference, Matching::Nearest] {
            let mut m = BackgroundModel::new(params(matching));
            m.process(&[[0.0, 0.0, 0.0]], 0.0);
            m.process(&[], 1.5); // 0.6 - 0.15 = 0.45 <= 0.5
            assert_eq!(m.process(&[[0.1, 0.0, 0.0]], 1.5), vec![true]);
        }
    }

    /// The sequential algorithm, brute force: each point against every point of the model so far
    /// (`first`: the frame that made the model, matched with Δt = 0 by the reference).
    fn sequential(
        m: &mut (Vec<P3>, Vec<f32>),
        cloud: &[P3],
        dt: f32,
        p: &BackgroundParams,
        first: bool,
    ) -> Vec<bool> {
        let reference = p.matching == Matching::Reference;
        let r2 = p.corr_dist * p.corr_dist;
        let n_old = m.0.len();
        let mut used = vec![false; n_old];
        let mut fg = Vec::new();
        for q in cloud {
            let nearest = |pts: &[P3], offset: usize| {
                let mut best: Option<(usize, f32)> = None;
                for (j, b) in pts.iter().enumerate() {
                    let d2 = dist2(q, b);
                    if d2 <= r2 && best.is_none_or(|(_, bd)| d2 < bd) {
                        best = Some((j + offset, d2));
                    }
                }
                best
            };
            let best = if reference {
                nearest(&m.0[..n_old], 0)
            } else {
                nearest(&m.0, 0)
            };
            match best {
                Some((j, _)) => {
                    used[j] = true;
                    fg.push(m.1[j] <= p.threshold);
                }
                None => {
                    if !(reference && nearest(&m.0[n_old..], n_old).is_some()) {
                        m.0.push(*q);
                        m.1.push(match (first, reference) {
                            (true, _) => p.initial_probability,
                            (false, true) => p.fade_in * dt,
                            (false, false) => (p.fade_in * dt).min(1.0),
                        });
                        used.push(false);
                    }
                    fg.push(true);
                }
            }
        }
        let (mut pts, mut pr) = (Vec::new(), Vec::new());
        for (j, &u) in used.iter().enumerate() {
            let th = if reference && j >= n_old {
                m.1[j]
            } else if u {
                (m.1[j] + p.fade_in * dt).min(1.0)
            } else {
                (m.1[j] - p.fade_out * dt).max(0.0)
            };
            if th > 0.0 {
                pts.push(m.0[j]);
                pr.push(th);
            }
        }
        *m = (pts, pr);
        fg
    }

    #[test]
    fn threads_do_not_change_the_result() {
        // Large enough frames (past par::MIN_PARALLEL) that the parallel phase 1 runs.
        let mut s = 5u64;
        let mut r = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let frames: Vec<Vec<P3>> = (0..4)
            .map(|f| {
                (0..30_000)
                    .map(|_| [r() * 6.0 + 0.1 * f as f32, r() * 4.0, r() * 2.0])
                    .collect()
            })
            .collect();
        for matching in [Matching::Reference, Matching::Nearest] {
            let run = |threads: usize| {
                let mut m = BackgroundModel::new(params(matching));
                let masks: Vec<Vec<bool>> = frames
                    .iter()
                    .enumerate()
                    .map(|(k, f)| crate::par::run_with(threads, || m.process(f, 0.2 * k as f64)))
                    .collect();
                (masks, m.points().to_vec(), m.probabilities().to_vec())
            };
            let one = run(1);
            assert!(one.0[1].iter().any(|&f| f) && one.0[1].iter().any(|&f| !f));
            assert_eq!(run(2), one);
            assert_eq!(run(3), one);
        }
    }

    #[test]
    fn two_phase_matching_equals_the_sequential_algorithm() {
        for matching in [Matching::Reference, Matching::Nearest] {
            let mut s = 99u64;
            let mut r = || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 40) as f32 / (1u64 << 24) as f32
            };
            let p = params(matching);
            let mut fast = BackgroundModel::new(p);
            let first: Vec<P3> = (0..300).map(|_| [r() * 2.0, r() * 2.0, r()]).collect();
            let got = fast.process(&first, 0.0);
            let voxels = voxel_downsample(&first, p.corr_dist);
            let mut slow = (voxels.clone(), vec![p.initial_probability; voxels.len()]);
            if matching == Matching::Reference {
                assert_eq!(got, sequential(&mut slow, &first, 0.0, &p, true));
            }
            assert_eq!(fast.points(), &slow.0[..]);
            for f in 1..12 {
                // A drifting blob (new points each frame) over a noisy static part.
                let mut cloud: Vec<P3> = (0..200).map(|_| [r() * 2.0, r() * 2.0, r()]).collect();
                cloud.extend(
                    (0..150).map(|_| [2.5 + 0.1 * f as f32 + r() * 0.5, r() * 0.5, r() * 0.5]),
                );
                let dt = 0.2 + 0.3 * r();
                let stamp = fast.last_stamp().unwrap() + dt as f64;
                let dt = (stamp - fast.last_stamp().unwrap()) as f32;
                let got = fast.process(&cloud, stamp);
                let want = sequential(&mut slow, &cloud, dt, &p, false);
                assert_eq!(got, want, "{matching:?} frame {f}");
                assert_eq!(fast.points(), &slow.0[..]);
                assert_eq!(fast.probabilities(), &slow.1[..]);
            }
        }
    }
}
