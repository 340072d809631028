//! Connected components of the radius graph (points joined when within `radius`, inclusive), without
//! growing regions point by point.
//!
//! Region growing visits every point's neighbours: on 5 cm voxels and a 20 cm radius that is a few
//! hundred candidates per point, about 20 ms for a ToF frame's 16k voxels, and the whole-cloud shape
//! search (every point foreground: every cluster is a whole component) paid it every frame while a robot
//! had no track. Here points are put in cells of edge `radius`/√3 (less a margin): any two points of one
//! cell are within `radius` of each other, so a cell is connected by itself, and only pairs of
//! occupied cells up to two cells apart need one pair of points within `radius` (the first found
//! suffices) for a union. The components are the same as growing's, numbered by their lowest index.

use crate::grid::{cell_coords, dist2, CellBox, CellTable, P3};

const NIL: u32 = u32::MAX;
/// The cell edge is radius/√3 times this: rounding of a coordinate's cell never puts two points of
/// one cell farther apart than `radius`.
const EDGE_MARGIN: f32 = 0.999;

/// Whether [`components`] gives exactly the components for these points. A coordinate's cell comes
/// from `p / edge` rounded in float32, so a point may sit up to about 6e-8·|p| outside its cell; with
/// two such points and the rounding of the squared distance, two points of a cell stay within `radius`
/// while that is well inside the margin the cell edge leaves (|p| up to ~1000 radii: 200 m at 0.2 m).
pub fn exact_for(points: &[P3], radius: f32) -> bool {
    let max_abs = points
        .iter()
        .flat_map(|p| p.iter())
        .fold(0f32, |m, v| m.max(v.abs()));
    radius.is_finite() && radius > 0.0 && max_abs * 2.5e-7 < 0.5 * (1.0 - EDGE_MARGIN) * radius
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let p = parent[a as usize];
        parent[a as usize] = parent[p as usize]; // path halving
        a = parent[a as usize];
    }
    a
}

/// Each occupied cell's occupied neighbours among `offsets` (CSR: the neighbours of slot `s` are
/// `list[start[s]..start[s + 1]]`, in the order of `offsets`).
struct Neighbours {
    start: Vec<u32>,
    list: Vec<u32>,
}

impl Neighbours {
    /// Slot `s`'s neighbours: `at(s, k)` for each of the `n_offsets` offsets, where it is not NIL.
    fn collect(
        n_slots: usize,
        n_offsets: usize,
        mut at: impl FnMut(usize, usize) -> u32,
    ) -> Neighbours {
        let mut start = Vec::with_capacity(n_slots + 1);
        let mut list = Vec::new();
        start.push(0);
        for s in 0..n_slots {
            list.extend((0..n_offsets).map(|k| at(s, k)).filter(|&t| t != NIL));
            start.push(list.len() as u32);
        }
        Neighbours { start, list }
    }

    fn of(&self, s: usize) -> &[u32] {
        &self.list[self.start[s] as usize..self.start[s + 1] as usize]
    }
}

type Slots = (Vec<u32>, Vec<[i32; 3]>, Neighbours);

/// A dense table over the cells' bounds widened by the two cells a neighbour may lie away, so that a
/// neighbour is one fixed offset from its cell's entry (no bounds checks, no coordinate arithmetic).
struct Padded {
    lo: [i64; 3],
    dims: [usize; 3],
}

impl Padded {
    fn over(b: CellBox, n_points: usize) -> Option<Padded> {
        let lo = [0, 1, 2].map(|k| b.lo[k] as i64 - 2);
        let dims = [0, 1, 2].map(|k| (b.hi[k] as i64 + 2 - lo[k] + 1) as usize);
        let n = dims[0] as u128 * dims[1] as u128 * dims[2] as u128;
        (n <= CellTable::dense_budget(n_points)).then_some(Padded { lo, dims })
    }

    fn index(&self, c: [i32; 3]) -> usize {
        let [x, y, z] = [0, 1, 2].map(|k| (c[k] as i64 - self.lo[k]) as usize);
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// Slots numbered in order of first appearance, as [`hashed_slots`] numbers them.
    fn slots(&self, cells: &[[i32; 3]], offsets: &[[i32; 3]]) -> Slots {
        let mut table = vec![NIL; self.dims.iter().product()];
        let mut cell_of_slot: Vec<[i32; 3]> = Vec::new();
        let mut entry_of_slot: Vec<usize> = Vec::new();
        let slot = cells
            .iter()
            .map(|&c| {
                let e = self.index(c);
                if table[e] == NIL {
                    table[e] = cell_of_slot.len() as u32;
                    cell_of_slot.push(c);
                    entry_of_slot.push(e);
                }
                table[e]
            })
            .collect();
        let (dx, dy) = (self.dims[0] as isize, self.dims[1] as isize);
        let deltas: Vec<isize> = offsets
            .iter()
            .map(|d| (d[2] as isize * dy + d[1] as isize) * dx + d[0] as isize)
            .collect();
        let neighbours = Neighbours::collect(entry_of_slot.len(), deltas.len(), |s, k| {
            table[(entry_of_slot[s] as isize + deltas[k]) as usize]
        });
        (slot, cell_of_slot, neighbours)
    }
}

/// [`Padded::slots`] through a [`CellTable`], for bounds too large for a dense table.
fn hashed_slots(cells: &[[i32; 3]], bounds: Option<CellBox>, offsets: &[[i32; 3]]) -> Slots {
    let mut table = CellTable::new(bounds, cells.len());
    let mut cell_of_slot: Vec<[i32; 3]> = Vec::new();
    let mut slot = Vec::with_capacity(cells.len());
    for &c in cells {
        let mut s = table.get(c);
        if s == NIL {
            s = cell_of_slot.len() as u32;
            table.set(c, s);
            cell_of_slot.push(c);
        }
        slot.push(s);
    }
    let neighbours = Neighbours::collect(cell_of_slot.len(), offsets.len(), |s, k| {
        let (c, d) = (cell_of_slot[s], offsets[k]);
        table.get([0, 1, 2].map(|i| c[i].saturating_add(d[i])))
    });
    (slot, cell_of_slot, neighbours)
}

/// Component label per point (0, 1, ... in order of each component's lowest index) and each
/// component's size.
pub fn components(points: &[P3], radius: f32) -> (Vec<i32>, Vec<u32>) {
    if points.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let r2 = radius * radius;
    let inv = 1.0 / (radius / 3f32.sqrt() * EDGE_MARGIN);
    let cells = cell_coords(points, inv);
    let bounds = CellBox::of_cells(cells.iter().copied());
    // The offsets to the cells after this one (half of the 5x5x5 block: each pair of cells once).
    let offsets: Vec<[i32; 3]> = (-2..=2)
        .flat_map(|z| (-2..=2).flat_map(move |y| (-2..=2).map(move |x| [x, y, z])))
        .filter(|&[x, y, z]| (z, y, x) > (0, 0, 0))
        .collect();
    let (slot, cell_of_slot, neighbours) = match bounds.and_then(|b| Padded::over(b, points.len()))
    {
        Some(padded) => padded.slots(&cells, &offsets),
        None => hashed_slots(&cells, bounds, &offsets),
    };
    let n_slots = cell_of_slot.len();
    // Members of each cell, contiguous (counting sort by slot).
    let mut start = vec![0u32; n_slots + 1];
    for &s in &slot {
        start[s as usize + 1] += 1;
    }
    for k in 0..n_slots {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut members = vec![[0f32; 3]; points.len()];
    for (p, &s) in points.iter().zip(&slot) {
        members[fill[s as usize] as usize] = *p;
        fill[s as usize] += 1;
    }
    let of = |s: u32| &members[start[s as usize] as usize..start[s as usize + 1] as usize];
    // Roots are always a set's lowest slot (the higher root is hung below the lower), so the labels do
    // not depend on the order of the unions or on path halving, and a slot's root only changes by its own
    // unions: it is found once per slot and kept up to date.
    let mut parent: Vec<u32> = (0..n_slots as u32).collect();
    for s in 0..n_slots as u32 {
        let mut a = find(&mut parent, s);
        for &t in neighbours.of(s as usize) {
            let b = find(&mut parent, t);
            if a == b {
                continue;
            }
            let near = of(s)
                .iter()
                .any(|p| of(t).iter().any(|q| dist2(p, q) <= r2));
            if near {
                parent[a.max(b) as usize] = a.min(b);
                a = a.min(b);
            }
        }
    }
    let mut label_of_root = vec![-1i32; n_slots];
    let mut sizes: Vec<u32> = Vec::new();
    let labels = slot
        .iter()
        .map(|&s| {
            let r = find(&mut parent, s) as usize;
            if label_of_root[r] < 0 {
                label_of_root[r] = sizes.len() as i32;
                sizes.push(0);
            }
            let l = label_of_root[r];
            sizes[l as usize] += 1;
            l
        })
        .collect();
    (labels, sizes)
}

/// Indices of the points connected to `seed` by chains of neighbours within `radius`, ascending: the
/// same set as growing a region from the seed (`cluster::grow_from_seed`), from [`components`] where
/// that is exact for these points. On a robot's full-resolution crop (a few hundred points within a
/// 0.2 m radius of one another) growing compares every point with nearly every other (1-1.7 ms a
/// robot and frame in the default profile's refinement); the cells join in a few dozen comparisons.
pub fn component_of(points: &[P3], seed: usize, radius: f32) -> Vec<u32> {
    if seed >= points.len() {
        return Vec::new();
    }
    if !exact_for(points, radius) {
        let grid = crate::grid::Grid::build(points, radius);
        return crate::cluster::grow_from_seed(&grid, seed, radius);
    }
    let (labels, _) = components(points, radius);
    let own = labels[seed];
    (0..points.len() as u32)
        .filter(|&i| labels[i as usize] == own)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the components of the radius graph, numbered by their lowest index.
    fn brute(pts: &[P3], radius: f32) -> Vec<i32> {
        let mut comp = vec![-1i32; pts.len()];
        let mut n = 0;
        for s in 0..pts.len() {
            if comp[s] >= 0 {
                continue;
            }
            comp[s] = n;
            let mut stack = vec![s];
            while let Some(i) = stack.pop() {
                for j in 0..pts.len() {
                    if comp[j] < 0 && dist2(&pts[i], &pts[j]) <= radius * radius {
                        comp[j] = n;
                        stack.push(j);
                    }
                }
            }
            n += 1;
        }
        comp
    }

    #[test]
    fn equal_to_brute_force() {
        let mut u = crate::test_rng::uniform(3u64);
        let mut r = || u() - 0.3;
        for case in 0..30 {
            let n = 50 + case * 40;
            let spread = 0.5 + case as f32 * 0.1;
            let pts: Vec<P3> = (0..n)
                .map(|_| [r() * spread, r() * spread, r() * 0.5])
                .collect();
            for radius in [0.03f32, 0.07, 0.2] {
                assert!(exact_for(&pts, radius));
                let (labels, sizes) = components(&pts, radius);
                assert_eq!(labels, brute(&pts, radius), "case {case}, radius {radius}");
                assert_eq!(sizes.iter().sum::<u32>() as usize, n);
            }
        }
    }

    #[test]
    fn a_hashed_table_gives_the_dense_tables_components() {
        // A second group 300 m away makes the cells' bounds too large for the padded dense table.
        let mut u = crate::test_rng::uniform(5u64);
        let near: Vec<P3> = (0..400)
            .map(|_| [u() * 2.4, u() * 1.6, u() * 0.6])
            .collect();
        let far: Vec<P3> = near
            .iter()
            .map(|p| [p[0] + 300.0, p[1] + 290.0, p[2] + 80.0])
            .collect();
        let both: Vec<P3> = near.iter().chain(&far).copied().collect();
        let b = CellBox::of_points(&both, 1.0 / (0.2 / 3f32.sqrt() * EDGE_MARGIN)).unwrap();
        assert!(
            Padded::over(b, both.len()).is_none(),
            "the far group must force the hashed table"
        );
        assert!(exact_for(&both, 0.2));
        let (labels, _) = components(&both, 0.2);
        assert_eq!(labels, brute(&both, 0.2));
        let (alone, _) = components(&near, 0.2);
        assert_eq!(alone, brute(&near, 0.2));
        assert!(
            Padded::over(CellBox::of_points(&near, 1.0 / 0.1153).unwrap(), near.len()).is_some()
        );
    }

    #[test]
    fn a_seeds_component_is_what_growing_from_it_finds() {
        let mut u = crate::test_rng::uniform(11u64);
        for case in 0..20 {
            let n = 30 + case * 50;
            let pts: Vec<P3> = (0..n).map(|_| [u() * 0.8, u() * 0.6, u() * 0.4]).collect();
            for radius in [0.04f32, 0.09, 0.2] {
                let grid = crate::grid::Grid::build(&pts, radius);
                for seed in [0, n / 2, n - 1] {
                    let grown = crate::cluster::grow_from_seed(&grid, seed, radius);
                    assert_eq!(
                        component_of(&pts, seed, radius),
                        grown,
                        "case {case}, radius {radius}"
                    );
                }
            }
        }
        assert!(component_of(&[[0.0; 3]], 1, 0.1).is_empty());
        // Far from the origin the cells are not exact: growing answers.
        let far = [[1.0e7, 0.0, 0.0], [1.0e7, 0.05, 0.0], [1.0e7, 0.5, 0.0]];
        assert_eq!(component_of(&far, 0, 0.1), vec![0, 1]);
    }

    #[test]
    fn points_exactly_one_radius_apart_are_joined() {
        let pts = vec![[0.0, -1.3125, 0.0], [0.0, -0.875, 0.0], [0.0, 0.0, 0.0]];
        assert_eq!(components(&pts, 0.4375), (vec![0, 0, 1], vec![2, 1]));
        assert!(components(&[], 0.1).0.is_empty());
        assert!(!exact_for(&[[1.0e7, 0.0, 0.0]], 0.2));
    }
}
