//! Seeded randomness. Only `next_u64` of ChaCha8 is taken from `rand`; every distribution
//! is derived here, so committed ground truth does not change when `rand` changes its own
//! sampling algorithms.
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// splitmix64's finaliser: a good 64-bit mixer.
pub(crate) fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 64-bit key from a seed, a stream name and two numbers.
pub(crate) fn key(seed: u64, stream: &str, a: u64, b: u64) -> u64 {
    // FNV-1a over the name, then mixed with the numbers.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for byte in stream.bytes() {
        h ^= byte as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    mix(mix(mix(seed ^ h) ^ a) ^ b.rotate_left(17))
}

/// A uniform number in [-1, 1) from a key.
fn unit_signed(k: u64) -> f64 {
    (k >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// Smooth value noise in about [-1, 1]: cubic (Catmull-Rom) interpolation of random
/// lattice values at integer `t`. A pure function of (key, t), so any frame can be rendered
/// without replaying the ones before it.
pub(crate) fn smooth_noise(k: u64, t: f64) -> f64 {
    let i = t.floor();
    let f = t - i;
    let i = i as i64;
    let p = |d: i64| unit_signed(mix(k ^ (i + d) as u64));
    let (p0, p1, p2, p3) = (p(-1), p(0), p(1), p(2));
    let v = p1
        + 0.5
            * f
            * (p2 - p0
                + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)));
    v.clamp(-1.5, 1.5)
}

/// The generator's random stream.
#[derive(Debug, Clone)]
pub(crate) struct Rng(ChaCha8Rng);

impl Rng {
    /// A stream keyed by a seed, a purpose and a number (e.g. the video index).
    pub(crate) fn new(seed: u64, stream: &str, n: u64) -> Self {
        Rng(ChaCha8Rng::seed_from_u64(key(seed, stream, n, 0)))
    }

    pub(crate) fn u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in [0, 1).
    pub(crate) fn f64(&mut self) -> f64 {
        (self.u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub(crate) fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.f64()
    }

    /// Uniform integer in 0..n (n > 0); the bias of the multiply-shift is below 2^-32.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (((self.u64() >> 32) * n as u64) >> 32) as usize
    }

    pub(crate) fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// Standard normal (Box-Muller).
    pub(crate) fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.f64(); // (0, 1]
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Log-normal with the given median and log-sd.
    pub(crate) fn log_normal(&mut self, median: f64, log_sd: f64) -> f64 {
        median * (log_sd * self.normal()).exp()
    }

    /// An index drawn with probability proportional to `weights` (non-negative, not all 0).
    pub(crate) fn categorical(&mut self, weights: &[f64]) -> usize {
        let total: f64 = weights.iter().sum();
        let mut u = self.f64() * total;
        for (i, &w) in weights.iter().enumerate() {
            if u < w {
                return i;
            }
            u -= w;
        }
        // Rounding left u just above the last bucket: take the last non-zero one.
        weights.iter().rposition(|&w| w > 0.0).unwrap_or(0)
    }

    /// Fisher-Yates.
    pub(crate) fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i + 1);
            v.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_noise_is_continuous_and_bounded() {
        let k = key(1, "t", 0, 0);
        let mut prev = smooth_noise(k, 0.0);
        let mut max_abs: f64 = 0.0;
        for i in 1..10_000 {
            let v = smooth_noise(k, i as f64 * 0.001);
            assert!((v - prev).abs() < 0.01, "jump at {i}");
            max_abs = max_abs.max(v.abs());
            prev = v;
        }
        assert!(max_abs > 0.2 && max_abs <= 1.5);
    }

    #[test]
    fn categorical_follows_weights() {
        let mut r = Rng::new(3, "c", 0);
        let w = [0.1, 0.0, 0.6, 0.3];
        let mut counts = [0usize; 4];
        for _ in 0..100_000 {
            counts[r.categorical(&w)] += 1;
        }
        assert_eq!(counts[1], 0);
        for i in 0..4 {
            let p = counts[i] as f64 / 1e5;
            assert!((p - w[i]).abs() < 0.01, "{i}: {p}");
        }
    }

    #[test]
    fn normal_has_unit_variance() {
        let mut r = Rng::new(4, "n", 0);
        let xs: Vec<f64> = (0..50_000).map(|_| r.normal()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.03,
            "{mean} {var}"
        );
    }
}
