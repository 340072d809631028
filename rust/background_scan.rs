//! Phase 1 of background matching: each input point's nearest point of the model as it stood at the
//! start of the frame, within `corr_dist`.
//!
//! The input is visited cell by cell (cells of `corr_dist`: the 27 cells around a point's own hold all
//! its candidates). Where the bounds of the input and the model make a small dense table of cells,
//! both are grouped by cell with counting sorts, so that a cell's candidates are nine contiguous
//! ranges (one per row of the block) and no per-point table look-up is left; otherwise the model is
//! searched through its hashed grid. A cell's candidates are gathered once and its input points are
//! copied into contiguous coordinate arrays (structure of arrays), so that the scan runs over
//! [`LANES`] input points at a time against one candidate after another: each lane keeps its best
//! distance and index with branch-free selects, which the compiler turns into vector instructions. The
//! previous layout (`background_old.rs`, kept for a test) scanned one input point against a padded
//! buffer of candidates and then searched that buffer again for the minimum's position; with the few
//! candidates a voxelised model has per block (about one per cell) that spent most of its time on
//! per-point overhead and on walking the grid's lists (benches/bench_kernels.py, "background seq").
//!
//! The result is that of a sequential scan: a lane moves to a candidate that is strictly nearer, or
//! as near with a lower index, so the nearest candidate wins and on a tie the lowest index whatever
//! the order of the candidates, with the squared distance computed by the same expression as
//! everywhere else in the module.

use crate::grid::{cell_coord, CellBox, Grid, P3};
use crate::slots::assign_slots_of_cells;

use super::NONE;

/// Input points scanned together; eight f32 lanes fill an AVX register, two SSE registers.
const LANES: usize = 8;

/// The buffers of phase 1, kept by the model from frame to frame: a frame's input is about as large as
/// the last one's, and allocating them afresh cost page faults on every frame (a tenth of the kernel's
/// time in a profile of 45k-point frames).
#[derive(Clone, Debug, Default)]
pub(super) struct Scratch {
    keys: Vec<u32>,
    start: Vec<u32>,
    fill: Vec<u32>,
    order: Vec<u32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    best: Vec<(u32, f32)>,
    out: Vec<(u32, f32)>,
    model_start: Vec<u32>,
    model_order: Vec<u32>,
    model_pts: Vec<P3>,
}

/// `v` as `n` copies of `x`, in its own allocation when that is large enough.
fn refill<T: Copy>(v: &mut Vec<T>, n: usize, x: T) {
    v.clear();
    v.resize(n, x);
}

impl Scratch {
    /// For every point of `cloud` (whose cells at `1 / r` are `cells`, inside `bounds`), the nearest
    /// point of `model` within `r` (inclusive) as (index, squared distance), or (NONE, r²).
    pub(super) fn nearest_existing(
        &mut self,
        model: &[P3],
        cloud: &[P3],
        cells: &[[i32; 3]],
        bounds: Option<CellBox>,
        r: f32,
    ) -> &[(u32, f32)] {
        let r2 = r * r;
        refill(&mut self.out, cloud.len(), (NONE, r2));
        if model.is_empty() || cloud.is_empty() {
            return &self.out;
        }
        // Dense tables over the bounds where they are small: the input and the model grouped by
        // cell with counting sorts; a hashed grid of the model otherwise.
        let dense = bounds.filter(|b| b.n_cells() <= (4 * cloud.len() + (1 << 16)) as u128);
        let model_grid = match dense {
            Some(_) => None,
            None => {
                let mut grid = Grid::with_bounds(r, bounds, model.len());
                for q in model {
                    grid.insert(*q);
                }
                Some(grid)
            }
        };
        if let Some(b) = dense {
            let inv = 1.0 / r;
            let model_cells: Vec<[i32; 3]> = model.iter().map(|p| cell_coord(p, inv)).collect();
            counting_sort(
                &mut self.keys,
                &model_cells,
                b,
                &mut self.fill,
                &mut self.model_start,
                &mut self.model_order,
            );
            self.model_pts.clear();
            self.model_pts
                .extend(self.model_order.iter().map(|&j| model[j as usize]));
        }
        // The input grouped by cell, as coordinate arrays.
        self.group_by_cell(cells, bounds, dense);
        let Scratch {
            start,
            order,
            xs,
            ys,
            zs,
            best,
            out,
            model_start,
            model_order,
            model_pts,
            ..
        } = self;
        let index = match (&model_grid, dense) {
            (Some(grid), _) => ModelIndex::Grid(grid),
            (None, Some(b)) => ModelIndex::Dense {
                lo: b.lo,
                dims: dims_of(&b),
                start: model_start,
                order: model_order,
                pts: model_pts,
            },
            (None, None) => unreachable!("a grid is made unless the bounds are dense"),
        };

        let n_slots = start.len() - 1;
        for (v, k) in [(&mut *xs, 0), (&mut *ys, 1), (&mut *zs, 2)] {
            v.clear();
            v.extend(order.iter().map(|&i| cloud[i as usize][k]));
        }
        let (start, order, xs, ys, zs) = (&*start, &*order, &*xs, &*ys, &*zs);

        // `best[k]` is the match of the input point at position `k` of `order`, for positions from
        // `start[slots.start]` on.
        let scan = |slots: std::ops::Range<usize>, best: &mut [(u32, f32)]| {
            let base = start[slots.start] as usize;
            let mut cand = Candidates::default();
            for s in slots {
                let (a, b) = (start[s] as usize, start[s + 1] as usize);
                if a == b {
                    continue;
                }
                cand.gather(&index, cells[order[a] as usize]);
                if !cand.idx.is_empty() {
                    let run = [&xs[a..b], &ys[a..b], &zs[a..b]];
                    cand.nearest_of_run(run, r2, &mut best[a - base..b - base]);
                }
            }
        };
        refill(best, cloud.len(), (NONE, r2));
        if crate::par::parallel_for(cloud.len()) {
            // Slots split into runs of about equal numbers of input points, a few per worker; each
            // run scans as the sequential loop does, into its own part of `best`.
            use rayon::prelude::*;
            let parts = 4 * crate::par::workers();
            let cuts: Vec<usize> = crate::par::chunks(cloud.len(), parts)
                .iter()
                .map(|r| start.partition_point(|&p| (p as usize) < r.start))
                .chain(std::iter::once(n_slots))
                .collect();
            let mut jobs = Vec::with_capacity(cuts.len());
            let mut rest: &mut [(u32, f32)] = best;
            for w in cuts.windows(2) {
                let len = (start[w[1]] - start[w[0]]) as usize;
                let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
                jobs.push((w[0]..w[1], head));
                rest = tail;
            }
            crate::par::install(|| jobs.into_par_iter().for_each(|(s, b)| scan(s, b)));
        } else {
            scan(0..n_slots, best);
        }
        for (&i, &m) in order.iter().zip(best.iter()) {
            out[i as usize] = m;
        }
        out
    }

    /// The input points grouped by cell: group `s` is `order[start[s]..start[s + 1]]` (ascending,
    /// some groups empty). A counting sort keyed by the cell's index in the dense table over `bounds`
    /// where there is one (`dense`); by the cells' slots otherwise.
    fn group_by_cell(
        &mut self,
        cells: &[[i32; 3]],
        bounds: Option<CellBox>,
        dense: Option<CellBox>,
    ) {
        match dense {
            Some(b) => counting_sort(
                &mut self.keys,
                cells,
                b,
                &mut self.fill,
                &mut self.start,
                &mut self.order,
            ),
            None => {
                let (slots, n) = assign_slots_of_cells(cells, bounds);
                self.keys = slots;
                sort_by_keys(
                    &self.keys,
                    n,
                    &mut self.fill,
                    &mut self.start,
                    &mut self.order,
                );
            }
        }
    }
}

/// The dimensions of a cell box.
fn dims_of(b: &CellBox) -> [i64; 3] {
    std::array::from_fn(|k| b.hi[k] as i64 - b.lo[k] as i64 + 1)
}

/// Items grouped by their cell in the dense table over `b` (which holds every cell): the items of
/// table entry `e` are `order[start[e]..start[e + 1]]`, ascending. `keys` and `fill` are scratch.
fn counting_sort(
    keys: &mut Vec<u32>,
    cells: &[[i32; 3]],
    b: CellBox,
    fill: &mut Vec<u32>,
    start: &mut Vec<u32>,
    order: &mut Vec<u32>,
) {
    let d = dims_of(&b);
    let key = |c: &[i32; 3]| {
        let x = c[0] as i64 - b.lo[0] as i64;
        let y = c[1] as i64 - b.lo[1] as i64;
        let z = c[2] as i64 - b.lo[2] as i64;
        ((z * d[1] + y) * d[0] + x) as u32
    };
    keys.clear();
    keys.extend(cells.iter().map(key));
    sort_by_keys(keys, b.n_cells() as usize, fill, start, order);
}

/// Items `0..keys.len()` grouped by key (keys below `n`), ascending within a group.
fn sort_by_keys(
    keys: &[u32],
    n: usize,
    fill: &mut Vec<u32>,
    start: &mut Vec<u32>,
    order: &mut Vec<u32>,
) {
    refill(start, n + 1, 0);
    for &k in keys {
        start[k as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    fill.clear();
    fill.extend_from_slice(start);
    refill(order, keys.len(), 0);
    for (i, &k) in keys.iter().enumerate() {
        order[fill[k as usize] as usize] = i as u32;
        fill[k as usize] += 1;
    }
}

/// Where a cell's candidates come from: the model grouped by cell in a dense table (the 3 cells of a
/// row of the block are then one contiguous range), or a grid of it.
enum ModelIndex<'a> {
    Dense {
        lo: [i32; 3],
        dims: [i64; 3],
        start: &'a [u32],
        order: &'a [u32],
        pts: &'a [P3],
    },
    Grid(&'a Grid),
}

/// One cell's candidates: the model points of the 27 cells around it (in no particular order: the
/// scan breaks ties by index), with their coordinates.
#[derive(Default)]
struct Candidates {
    idx: Vec<u32>,
    xyz: Vec<P3>,
}

impl Candidates {
    fn gather(&mut self, index: &ModelIndex, cell: [i32; 3]) {
        match *index {
            ModelIndex::Grid(grid) => {
                grid.block_candidates(cell, &mut self.idx);
                self.xyz.clear();
                self.xyz
                    .extend(self.idx.iter().map(|&j| grid.points()[j as usize]));
            }
            ModelIndex::Dense {
                lo,
                dims: d,
                start,
                order,
                pts,
            } => {
                self.idx.clear();
                self.xyz.clear();
                // The cell lies inside the table; its block, clipped to the table, holds every model
                // point of the block (the table covers the model).
                let c: [i64; 3] = std::array::from_fn(|k| cell[k] as i64 - lo[k] as i64);
                let (x0, x1) = ((c[0] - 1).max(0), (c[0] + 1).min(d[0] - 1));
                for z in (c[2] - 1).max(0)..=(c[2] + 1).min(d[2] - 1) {
                    for y in (c[1] - 1).max(0)..=(c[1] + 1).min(d[1] - 1) {
                        let row = (z * d[1] + y) * d[0];
                        let a = start[(row + x0) as usize] as usize;
                        let b = start[(row + x1 + 1) as usize] as usize;
                        self.idx.extend_from_slice(&order[a..b]);
                        self.xyz.extend_from_slice(&pts[a..b]);
                    }
                }
            }
        }
    }

    /// The nearest candidate within `r2` (squared) of each point of a run of one cell's input points
    /// (coordinate arrays of equal length), written to `best` where there is one.
    ///
    /// Compiled twice: for AVX2 where the processor has it (eight lanes in one register, blends and
    /// unsigned minima in one instruction each) and for the baseline. Both do the same IEEE operations
    /// in the same order (Rust never fuses a multiply and an add on its own), so the results are the
    /// same bit for bit.
    fn nearest_of_run(&self, run: [&[f32]; 3], r2: f32, best: &mut [(u32, f32)]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.nearest_of_run_avx2(run, r2, best) };
        }
        self.nearest_of_run_body(run, r2, best)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn nearest_of_run_avx2(&self, run: [&[f32]; 3], r2: f32, best: &mut [(u32, f32)]) {
        self.nearest_of_run_body(run, r2, best)
    }

    #[inline(always)]
    fn nearest_of_run_body(&self, run: [&[f32]; 3], r2: f32, best: &mut [(u32, f32)]) {
        let [xs, ys, zs] = run;
        for (c, out) in best.chunks_mut(LANES).enumerate() {
            let lanes = c * LANES..c * LANES + out.len();
            // The lanes past the run's end hold 0 (a finite point whose result is dropped).
            let load = |v: &[f32]| -> [f32; LANES] {
                let mut a = [0.0f32; LANES];
                a[..out.len()].copy_from_slice(&v[lanes.clone()]);
                a
            };
            let (qx, qy, qz) = (load(xs), load(ys), load(zs));
            let mut bd = [f32::INFINITY; LANES];
            let mut bj = [NONE; LANES];
            for (&j, b) in self.idx.iter().zip(&self.xyz) {
                for l in 0..LANES {
                    let (dx, dy, dz) = (b[0] - qx[l], b[1] - qy[l], b[2] - qz[l]);
                    let d2 = dx * dx + dy * dy + dz * dz;
                    // Nearer, or as near with a lower index; as a bit mask, so that the
                    // selects stay in vector registers (a bool select was done lane by lane).
                    let take = (d2 < bd[l]) | ((d2 == bd[l]) & (j < bj[l]));
                    let m = (take as u32).wrapping_neg();
                    bd[l] = f32::from_bits((d2.to_bits() & m) | (bd[l].to_bits() & !m));
                    bj[l] = (j & m) | (bj[l] & !m);
                }
            }
            for (l, o) in out.iter_mut().enumerate() {
                if bd[l] <= r2 {
                    *o = (bj[l], bd[l]);
                }
            }
        }
    }
}
