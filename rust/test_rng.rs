//! The Rust tests' random numbers: a 64-bit linear congruential generator (Knuth's MMIX constants),
//! reproducible from its seed, enough for scattering test points.

/// Uniform numbers in [0, 1) from `seed`: the top 24 bits of each LCG state.
pub(crate) fn uniform(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    }
}
