//! Times the background model on two raw float32 frames: `cargo run --release --example bg_timing A.bin B.bin`.
use rptrack_core::background::{BackgroundModel, BackgroundParams, Matching};
use std::time::Instant;

fn load(path: &str) -> Vec<[f32; 3]> {
    let bytes = std::fs::read(path).expect("readable file");
    bytes
        .chunks_exact(12)
        .map(|c| {
            let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
            [f(0), f(4), f(8)]
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (a, b) = (load(&args[1]), load(&args[2]));
    let params = BackgroundParams {
        corr_dist: 0.2,
        threshold: 0.5,
        fade_in: 0.2,
        fade_out: 0.1,
        initial_probability: 0.6,
        matching: Matching::Reference,
    };
    let mut times = Vec::new();
    for rep in 0..40 {
        let mut m = BackgroundModel::new(params);
        m.process(&a, 0.0);
        let t = Instant::now();
        let fg = m.process(&b, 0.2);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        if rep == 0 {
            println!(
                "{} points, {} foreground, model {}",
                b.len(),
                fg.iter().filter(|&&f| f).count(),
                m.len()
            );
        }
    }
    times.sort_by(|x, y| x.partial_cmp(y).unwrap());
    println!(
        "median {:.3} ms, min {:.3} ms",
        times[times.len() / 2],
        times[0]
    );
}
