//! Uniform grids over 3-D points: the one spatial index of the crate.
//!
//! Fixed-radius queries dominate the pipeline (background matching, region growing), and for those a grid
//! whose cell equals the radius beats a tree: a query visits the 3x3x3 block of cells around its own cell
//! and nothing else. Cells are kept in a dense table when the points' bounding box is small enough (a room
//! at 0.2 m is a few thousand cells) and in a hash map otherwise (outdoor LiDAR scans), so memory stays
//! proportional to the points either way. Points can be inserted after construction (the background model
//! adds points while a frame is matched), which is why cells are linked lists (`head`/`next`).

use rustc_hash::FxHashMap;

/// A point as the kernels see it: the rows of an (N,3) float32 array.
pub type P3 = [f32; 3];

const NIL: u32 = u32::MAX;
/// A dense cell table is used while it has at most this many cells per point (plus a fixed allowance).
const DENSE_CELLS_PER_POINT: usize = 8;
const DENSE_ALLOWANCE: usize = 1 << 18;

#[inline]
pub fn dist2(a: &P3, b: &P3) -> f32 {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let dz = a[2] - b[2];
    dx * dx + dy * dy + dz * dz
}

/// floor(x) as an integer without a libm call (baseline x86-64 has no rounding instruction, and
/// `f32::floor` then becomes a function call per coordinate). Saturates like `as` for huge values.
#[inline(always)]
pub(crate) fn floor_i32(x: f32) -> i32 {
    let t = x as i32;
    if (t as f32) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[inline]
pub fn cell_coord(p: &P3, inv: f32) -> [i32; 3] {
    [
        floor_i32(p[0] * inv),
        floor_i32(p[1] * inv),
        floor_i32(p[2] * inv),
    ]
}

/// Integer bounding box of cell coordinates.
#[derive(Clone, Copy, Debug)]
pub struct CellBox {
    pub lo: [i32; 3],
    pub hi: [i32; 3],
}

/// The cell of every point (computed once and shared by the passes that need it).
pub fn cell_coords(points: &[P3], inv: f32) -> Vec<[i32; 3]> {
    if crate::par::parallel_streaming(points.len()) {
        use rayon::prelude::*;
        return crate::par::install(|| points.par_iter().map(|p| cell_coord(p, inv)).collect());
    }
    points.iter().map(|p| cell_coord(p, inv)).collect()
}

impl CellBox {
    /// The bounds of the cells of `points` (finite) at `inv` cells per metre, from the points' per-axis
    /// extremes: `floor(x * inv)` never decreases as `x` grows, so the extremes' cells are the extreme cells,
    /// and only two points' cells are computed instead of every point's.
    pub fn of_points(points: &[P3], inv: f32) -> Option<CellBox> {
        let first = points.first()?;
        let (mut lo, mut hi) = (*first, *first);
        for p in points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        Some(CellBox {
            lo: cell_coord(&lo, inv),
            hi: cell_coord(&hi, inv),
        })
    }

    pub fn of_cells(cells: impl IntoIterator<Item = [i32; 3]>) -> Option<CellBox> {
        let mut it = cells.into_iter();
        let first = it.next()?;
        let mut b = CellBox {
            lo: first,
            hi: first,
        };
        for c in it {
            b.include(c);
        }
        Some(b)
    }

    pub fn include(&mut self, c: [i32; 3]) {
        for (k, &v) in c.iter().enumerate() {
            self.lo[k] = self.lo[k].min(v);
            self.hi[k] = self.hi[k].max(v);
        }
    }

    fn dims(&self) -> [usize; 3] {
        [
            (self.hi[0] as i64 - self.lo[0] as i64 + 1) as usize,
            (self.hi[1] as i64 - self.lo[1] as i64 + 1) as usize,
            (self.hi[2] as i64 - self.lo[2] as i64 + 1) as usize,
        ]
    }

    pub fn n_cells(&self) -> u128 {
        let d = self.dims();
        d[0] as u128 * d[1] as u128 * d[2] as u128
    }
}

/// Maps cell coordinates to a `u32` value (a list head or a slot), densely or hashed.
#[derive(Clone, Debug)]
pub enum CellTable {
    Dense {
        lo: [i32; 3],
        dims: [usize; 3],
        cells: Vec<u32>,
    },
    Hashed(FxHashMap<[i32; 3], u32>),
}

impl CellTable {
    /// Whether a dense table over `bounds` is cheap for `n_points` points.
    pub fn dense_fits(bounds: &CellBox, n_points: usize) -> bool {
        bounds.n_cells() <= Self::dense_budget(n_points)
    }

    /// The most cells a dense table may have for `n_points` points.
    pub fn dense_budget(n_points: usize) -> u128 {
        (n_points * DENSE_CELLS_PER_POINT + DENSE_ALLOWANCE) as u128
    }

    /// A table for cells inside `bounds`, dense when that is cheap for `n_points` points.
    pub fn new(bounds: Option<CellBox>, n_points: usize) -> CellTable {
        if let Some(b) = bounds {
            if Self::dense_fits(&b, n_points) {
                return CellTable::Dense {
                    lo: b.lo,
                    dims: b.dims(),
                    cells: vec![NIL; b.n_cells() as usize],
                };
            }
        }
        CellTable::Hashed(FxHashMap::with_capacity_and_hasher(
            n_points,
            Default::default(),
        ))
    }

    #[inline]
    fn dense_index(lo: &[i32; 3], dims: &[usize; 3], c: [i32; 3]) -> Option<usize> {
        let x = (c[0] as i64 - lo[0] as i64) as u64 as usize;
        let y = (c[1] as i64 - lo[1] as i64) as u64 as usize;
        let z = (c[2] as i64 - lo[2] as i64) as u64 as usize;
        if x < dims[0] && y < dims[1] && z < dims[2] {
            Some((z * dims[1] + y) * dims[0] + x)
        } else {
            None
        }
    }

    #[inline]
    pub fn get(&self, c: [i32; 3]) -> u32 {
        match self {
            CellTable::Dense { lo, dims, cells } => match Self::dense_index(lo, dims, c) {
                Some(i) => cells[i],
                None => NIL,
            },
            CellTable::Hashed(m) => m.get(&c).copied().unwrap_or(NIL),
        }
    }

    /// A dense table's entry of cell `c`; None outside its bounds and for a hashed table.
    #[inline]
    pub fn dense_entry(&mut self, c: [i32; 3]) -> Option<&mut u32> {
        match self {
            CellTable::Dense { lo, dims, cells } => {
                Self::dense_index(lo, dims, c).map(move |i| &mut cells[i])
            }
            CellTable::Hashed(_) => None,
        }
    }

    /// Sets the value of a cell unless it lies outside a dense table's bounds (for marks that only
    /// cells inside the bounds are ever asked about).
    pub fn set_within_bounds(&mut self, c: [i32; 3], v: u32) {
        match self {
            CellTable::Dense { lo, dims, cells } => {
                if let Some(i) = Self::dense_index(lo, dims, c) {
                    cells[i] = v;
                }
            }
            CellTable::Hashed(m) => {
                m.insert(c, v);
            }
        }
    }

    /// Sets the value of a cell; a dense table turns itself into a hashed one for a cell outside it.
    pub fn set(&mut self, c: [i32; 3], v: u32) {
        if let CellTable::Dense { lo, dims, cells } = self {
            if let Some(i) = Self::dense_index(lo, dims, c) {
                cells[i] = v;
                return;
            }
            let mut m =
                FxHashMap::with_capacity_and_hasher(cells.len() / 4 + 16, Default::default());
            for z in 0..dims[2] {
                for y in 0..dims[1] {
                    for x in 0..dims[0] {
                        let val = cells[(z * dims[1] + y) * dims[0] + x];
                        if val != NIL {
                            let cc = [lo[0] + x as i32, lo[1] + y as i32, lo[2] + z as i32];
                            m.insert(cc, val);
                        }
                    }
                }
            }
            *self = CellTable::Hashed(m);
        }
        if let CellTable::Hashed(m) = self {
            m.insert(c, v);
        }
    }
}

/// The 3x3x3 block of cells around cell `c` (z slowest, x fastest); coordinates saturate at the `i32`
/// range, where the grid's own cell computation saturates too.
#[inline]
pub fn block_around(c: [i32; 3]) -> [[i32; 3]; 27] {
    let mut out = [[0i32; 3]; 27];
    let mut k = 0;
    for dz in -1..=1 {
        for dy in -1..=1 {
            for dx in -1..=1 {
                out[k] = [
                    c[0].saturating_add(dx),
                    c[1].saturating_add(dy),
                    c[2].saturating_add(dz),
                ];
                k += 1;
            }
        }
    }
    out
}

/// A grid of points with cell size `cell`, answering queries of radius at most `cell` by visiting the
/// 27 cells around the query's own cell.
#[derive(Clone, Debug)]
pub struct Grid {
    inv: f32,
    cell: f32,
    pub(crate) heads: CellTable,
    next: Vec<u32>,
    pts: Vec<P3>,
}

impl Grid {
    /// An empty grid prepared for points inside `bounds` (points outside still work, hashed).
    pub fn with_bounds(cell: f32, bounds: Option<CellBox>, capacity: usize) -> Grid {
        Grid {
            inv: 1.0 / cell,
            cell,
            heads: CellTable::new(bounds, capacity),
            next: Vec::with_capacity(capacity),
            pts: Vec::with_capacity(capacity),
        }
    }

    /// The grid of `points`, as inserting them one after the other makes it. Each point's cell is
    /// computed once (for the bounds and for its list), and a dense table's entry is looked up once per
    /// point (inserting did both twice: a third of region growing's time went to building its grid).
    pub fn build(points: &[P3], cell: f32) -> Grid {
        let inv = 1.0 / cell;
        let cells = cell_coords(points, inv);
        let mut g = Grid::with_bounds(cell, CellBox::of_cells(cells.iter().copied()), points.len());
        g.pts.extend_from_slice(points);
        for (i, &c) in cells.iter().enumerate() {
            let i = i as u32;
            if let Some(head) = g.heads.dense_entry(c) {
                g.next.push(*head);
                *head = i;
            } else {
                let head = g.heads.get(c);
                g.next.push(head);
                g.heads.set(c, i);
            }
        }
        g
    }

    pub fn cell(&self) -> f32 {
        self.cell
    }

    pub fn len(&self) -> usize {
        self.pts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }

    pub fn points(&self) -> &[P3] {
        &self.pts
    }

    #[inline]
    pub fn cell_of(&self, p: &P3) -> [i32; 3] {
        cell_coord(p, self.inv)
    }

    /// Appends a point; returns its index.
    pub fn insert(&mut self, p: P3) -> u32 {
        let idx = self.pts.len() as u32;
        let c = self.cell_of(&p);
        let head = self.heads.get(c);
        self.next.push(head);
        self.pts.push(p);
        self.heads.set(c, idx);
        idx
    }

    /// Calls `f(index)` for every point in the 3x3x3 block of cells around cell `c`.
    #[inline]
    pub fn for_each_in_block(&self, c: [i32; 3], mut f: impl FnMut(u32)) {
        for cell in block_around(c) {
            let mut i = self.heads.get(cell);
            while i != NIL {
                f(i);
                i = self.next[i as usize];
            }
        }
    }

    /// Collects the block around cell `c` into `out` (cleared first).
    pub fn block_candidates(&self, c: [i32; 3], out: &mut Vec<u32>) {
        out.clear();
        self.for_each_in_block(c, |i| out.push(i));
    }

    /// Calls `f(index, squared distance)` for every point within `radius` of `q`.
    /// Radii larger than the cell are handled by visiting more cells.
    pub fn for_each_within(&self, q: &P3, radius: f32, mut f: impl FnMut(u32, f32)) {
        let r2 = radius * radius;
        let (lo, hi) = if radius <= self.cell {
            // The 27 cells around the query's own, widened by one cell on a side where the query lies
            // within a thousandth of a cell of its cell's face: there, rounding of `p * inv` could put a
            // neighbour exactly one radius away two cells over.
            let mut lo = [0i32; 3];
            let mut hi = [0i32; 3];
            for k in 0..3 {
                let u = q[k] * self.inv;
                let c = floor_i32(u);
                let frac = u - c as f32;
                lo[k] = c.saturating_sub(1 + (frac < 1e-3) as i32);
                hi[k] = c.saturating_add(1 + (frac > 1.0 - 1e-3) as i32);
            }
            (lo, hi)
        } else {
            let m = radius * 1.0001;
            let lo = cell_coord(&[q[0] - m, q[1] - m, q[2] - m], self.inv);
            let hi = cell_coord(&[q[0] + m, q[1] + m, q[2] + m], self.inv);
            if (CellBox { lo, hi }).n_cells() > self.pts.len() as u128 {
                // More cells to visit than points in the grid (a radius of many cells: a hang for a tiny
                // cell and a large radius): scanning the points is cheaper and finds the same set.
                self.scan_within(q, r2, f);
                return;
            }
            (lo, hi)
        };
        for z in lo[2]..=hi[2] {
            for y in lo[1]..=hi[1] {
                for x in lo[0]..=hi[0] {
                    let mut i = self.heads.get([x, y, z]);
                    while i != NIL {
                        let d2 = dist2(q, &self.pts[i as usize]);
                        if d2 <= r2 {
                            f(i, d2);
                        }
                        i = self.next[i as usize];
                    }
                }
            }
        }
    }

    /// `f(index, squared distance)` for every point within `r2` of `q`, by a scan of all points.
    fn scan_within(&self, q: &P3, r2: f32, mut f: impl FnMut(u32, f32)) {
        for (i, p) in self.pts.iter().enumerate() {
            let d2 = dist2(q, p);
            if d2 <= r2 {
                f(i as u32, d2);
            }
        }
    }

    /// Whether more than `k` points lie within `radius` of `q` (the query point itself counts when it is
    /// in the grid); stops looking as soon as it knows.
    pub fn more_than_within(&self, q: &P3, radius: f32, k: usize) -> bool {
        let r2 = radius * radius;
        let c = self.cell_of(q);
        let reach = (radius * self.inv).ceil().max(1.0) as i32;
        let side = 2 * reach as u128 + 1;
        if side * side * side > self.pts.len() as u128 {
            // A radius of many cells: fewer points than cells to visit (see `for_each_within`).
            let mut n = 0usize;
            let mut found = false;
            self.scan_within(q, r2, |_, _| {
                n += 1;
                found |= n > k;
            });
            return found;
        }
        let mut n = 0usize;
        // The query's own cell first: that is where its surface neighbours usually are.
        let own = std::iter::once([0, 0, 0]);
        let around = (-reach..=reach)
            .flat_map(|dz| {
                (-reach..=reach).flat_map(move |dy| (-reach..=reach).map(move |dx| [dx, dy, dz]))
            })
            .filter(|d| *d != [0, 0, 0]);
        for d in own.chain(around) {
            let cell = [
                c[0].saturating_add(d[0]),
                c[1].saturating_add(d[1]),
                c[2].saturating_add(d[2]),
            ];
            let mut i = self.heads.get(cell);
            while i != NIL {
                if dist2(q, &self.pts[i as usize]) <= r2 {
                    n += 1;
                    if n > k {
                        return true;
                    }
                }
                i = self.next[i as usize];
            }
        }
        false
    }

    /// The nearest point strictly closer than `radius`, as (index, distance).
    pub fn nearest_within(&self, q: &P3, radius: f32) -> Option<(u32, f32)> {
        let mut best: Option<(u32, f32)> = None;
        let mut best_d2 = radius * radius;
        self.for_each_within(q, radius, |i, d2| {
            if d2 < best_d2 || (d2 == best_d2 && best.is_some_and(|(b, _)| i < b)) {
                best_d2 = d2;
                best = Some((i, d2));
            }
        });
        best.filter(|&(_, d2)| d2 < radius * radius)
            .map(|(i, d2)| (i, d2.sqrt()))
    }

    /// Indices of all points within `radius` (inclusive) of `q`, ascending.
    pub fn within(&self, q: &P3, radius: f32) -> Vec<u32> {
        let mut out = Vec::new();
        self.for_each_within(q, radius, |i, _| out.push(i));
        out.sort_unstable();
        out
    }
}
