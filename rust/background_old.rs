//! The phase-1 scan as it was before `background_scan.rs` (one input point against a padded buffer of
//! a cell's candidates), kept for the tests: the new scan must give the same matches bit for bit.

use crate::grid::{CellBox, Grid, P3};
use crate::slots::assign_slots_of_cells;

use super::NONE;

pub(super) fn nearest_existing(
    model: &[P3],
    cloud: &[P3],
    cells: &[[i32; 3]],
    bounds: Option<CellBox>,
    r: f32,
) -> Vec<(u32, f32)> {
    let r2 = r * r;
    let mut out = vec![(NONE, r2); cloud.len()];
    if model.is_empty() || cloud.is_empty() {
        return out;
    }
    let mut grid = Grid::with_bounds(r, bounds, model.len());
    for q in model {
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
