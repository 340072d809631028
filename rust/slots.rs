//! Slots: every point's index among the occupied cells of a grid, in order of first appearance, the
//! building block of voxel grids (each slot one voxel) and of grouping a frame's points by cell.
//!
//! Cells live in the dense table of [`CellTable`] where the bounds allow; a large scene at a fine
//! voxel is grouped in blocks of 4x4x4 cells first (see [`assign_slots_of_cells`]).

use crate::grid::{cell_coords, CellBox, CellTable, P3};

const NIL: u32 = u32::MAX;

/// Gives every point the index of its cell among the occupied cells, in order of first appearance.
/// Returns (slot per point, number of slots). The building block of voxel grids.
pub fn assign_slots(points: &[P3], inv: f32) -> (Vec<u32>, usize) {
    let cells = cell_coords(points, inv);
    assign_slots_of_cells(&cells, CellBox::of_cells(cells.iter().copied()))
}

/// [`assign_slots`] for cells already computed, with their bounds (or wider ones).
///
/// Where a dense table over the bounds would be too large for the points (fine voxels over a large scene,
/// which would otherwise fall back to hashing every point), cells are grouped in blocks of 4x4x4: a
/// table 64 times smaller maps each occupied block to a run of 64 entries, one per cell in it. The block
/// and the cell within it come from integer shifts of the cell coordinate, so both agree exactly with
/// the one-level table (measured on a 57k-point room at 2 cm: 1.06 ms against 1.16 ms hashed; at 5 cm
/// the one-level dense table wins, 0.45 ms against 0.76 ms, and is kept).
pub fn assign_slots_of_cells(cells: &[[i32; 3]], bounds: Option<CellBox>) -> (Vec<u32>, usize) {
    match bounds {
        Some(b) if !CellTable::dense_fits(&b, cells.len()) => assign_slots_two_level(cells, b),
        _ => assign_slots_one_level(cells, bounds),
    }
}

/// Each cell's slot from `slot_of` (which numbers a new cell), asked only where a cell differs from the one
/// before it: scans are ordered, so a point is often in the cell of the point before it.
fn slots_by(cells: &[[i32; 3]], mut slot_of: impl FnMut([i32; 3]) -> u32) -> Vec<u32> {
    let mut slots = Vec::with_capacity(cells.len());
    let mut last: Option<([i32; 3], u32)> = None;
    for &c in cells {
        let s = match last {
            Some((lc, ls)) if lc == c => ls,
            _ => slot_of(c),
        };
        slots.push(s);
        last = Some((c, s));
    }
    slots
}

pub fn assign_slots_two_level(cells: &[[i32; 3]], bounds: CellBox) -> (Vec<u32>, usize) {
    let block = |c: [i32; 3]| [c[0] >> 2, c[1] >> 2, c[2] >> 2];
    let coarse = CellBox {
        lo: block(bounds.lo),
        hi: block(bounds.hi),
    };
    let mut blocks = CellTable::new(Some(coarse), cells.len() / 16 + 1);
    let mut runs: Vec<u32> = Vec::new(); // 64 entries per occupied block: the slot of each cell, or NIL
    let mut n = 0u32;
    let slots = slots_by(cells, |c| {
        let b = block(c);
        let mut run = blocks.get(b);
        if run == NIL {
            run = (runs.len() / 64) as u32;
            runs.resize(runs.len() + 64, NIL);
            blocks.set(b, run);
        }
        let within = ((c[2] & 3) * 16 + (c[1] & 3) * 4 + (c[0] & 3)) as usize;
        let e = &mut runs[run as usize * 64 + within];
        if *e == NIL {
            *e = n;
            n += 1;
        }
        *e
    });
    (slots, n as usize)
}

pub fn assign_slots_one_level(cells: &[[i32; 3]], bounds: Option<CellBox>) -> (Vec<u32>, usize) {
    let mut table = CellTable::new(bounds, cells.len());
    let mut n = 0u32;
    let slots = slots_by(cells, |c| {
        // A dense table's entry is looked up once; a hashed table (or a cell outside the bounds, which
        // turns the table into one) goes through get and set.
        match table.dense_entry(c) {
            Some(e) => {
                if *e == NIL {
                    *e = n;
                    n += 1;
                }
                *e
            }
            None => {
                let mut s = table.get(c);
                if s == NIL {
                    table.set(c, n);
                    s = n;
                    n += 1;
                }
                s
            }
        }
    });
    (slots, n as usize)
}
