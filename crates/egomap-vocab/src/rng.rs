//! Seeded randomness that does not depend on the thread count.
//!
//! Sequential draws come from ChaCha8 with one stream per purpose, so adding a draw in one
//! phase never shifts another phase's numbers. Per-point draws inside parallel loops use a
//! counter-based hash of (seed, round, index) instead, so the result is the same however
//! rayon splits the loop.

use rand_chacha::rand_core::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ChaCha8 stream for subsampling the training points.
pub(crate) const STREAM_SUBSAMPLE: u64 = 1;
/// ChaCha8 stream for initialisation.
pub(crate) const STREAM_INIT: u64 = 2;
/// ChaCha8 stream for empty-cluster repair.
pub(crate) const STREAM_REPAIR: u64 = 3;
/// ChaCha8 stream base for per-image descriptor sampling (the image ordinal is added).
pub(crate) const STREAM_IMAGE_BASE: u64 = 1 << 32;

/// A sequential generator for one purpose.
#[derive(Debug, Clone)]
pub(crate) struct Rng(ChaCha8Rng);

impl Rng {
    pub(crate) fn new(seed: u64, stream: u64) -> Self {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(stream);
        Rng(r)
    }

    /// Uniform in [0, 1), 53 random bits.
    pub(crate) fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in [0, n) (n > 0), by rejection so there is no modulo bias.
    pub(crate) fn below(&mut self, n: u64) -> u64 {
        debug_assert!(n > 0);
        let zone = u64::MAX - (u64::MAX % n);
        loop {
            let v = self.0.next_u64();
            if v < zone {
                return v % n;
            }
        }
    }

    /// `m` distinct indices from `0..n` (m ≤ n), ascending: a partial Fisher–Yates shuffle.
    pub(crate) fn sample_indices(&mut self, n: usize, m: usize) -> Vec<usize> {
        let m = m.min(n);
        let mut idx: Vec<usize> = (0..n).collect();
        for i in 0..m {
            let j = i + self.below((n - i) as u64) as usize;
            idx.swap(i, j);
        }
        idx.truncate(m);
        idx.sort_unstable();
        idx
    }
}

/// Uniform in [0, 1) from (seed, round, index) alone: SplitMix64's finaliser over a mix of
/// the three.
pub(crate) fn hash_unit(seed: u64, round: u64, index: u64) -> f64 {
    let mut z = seed
        ^ round.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ index.wrapping_add(1).wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_indices_are_distinct_sorted_and_seeded() {
        let a = Rng::new(7, STREAM_INIT).sample_indices(100, 30);
        let b = Rng::new(7, STREAM_INIT).sample_indices(100, 30);
        let c = Rng::new(8, STREAM_INIT).sample_indices(100, 30);
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 30);
        assert!(a.windows(2).all(|w| w[0] < w[1]));
        assert!(a.iter().all(|&i| i < 100));
    }

    #[test]
    fn hash_unit_is_roughly_uniform() {
        let n = 20_000;
        let mean: f64 = (0..n).map(|i| hash_unit(42, 3, i)).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        assert!((0..n).all(|i| (0.0..1.0).contains(&hash_unit(1, 0, i))));
    }
}
