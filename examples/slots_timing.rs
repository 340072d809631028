//! A/B timing of one- and two-level slot tables on a raw float32 frame:
//! `cargo run --release --example slots_timing FRAME.bin [leaf]`.
use rptrack_core::grid::{cell_coords, CellBox};
use rptrack_core::slots::{assign_slots_one_level, assign_slots_two_level};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let bytes = std::fs::read(&args[1]).expect("readable file");
    let pts: Vec<[f32; 3]> = bytes
        .chunks_exact(12)
        .map(|c| {
            let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
            [f(0), f(4), f(8)]
        })
        .collect();
    let leaf: f32 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.05);
    let cells = cell_coords(&pts, 1.0 / leaf);
    let b = CellBox::of_cells(cells.iter().copied()).unwrap();
    for round in 0..3 {
        let mut t1 = Vec::new();
        let mut t2 = Vec::new();
        for _ in 0..30 {
            let t = Instant::now();
            let a = assign_slots_one_level(&cells, Some(b));
            t1.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            let c = assign_slots_two_level(&cells, b);
            t2.push(t.elapsed().as_secs_f64() * 1e3);
            assert_eq!(a.1, c.1);
        }
        t1.sort_by(|x, y| x.partial_cmp(y).unwrap());
        t2.sort_by(|x, y| x.partial_cmp(y).unwrap());
        println!(
            "round {round}: {} points, {} cells in bounds: one level {:.3} ms, two levels {:.3} ms",
            pts.len(),
            b.n_cells(),
            t1[15],
            t2[15]
        );
    }
}
