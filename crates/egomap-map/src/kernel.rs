//! The detector model and the naive-Bayes view likelihood (eqs 1, 6, 7): the sparse kernel
//! the map runs on every frame, and the dense reference it is tested against.
//!
//! With q0_d = P(z_d = 0 | v) and q1_d = P(z_d = 1 | v),
//! `log P(z | v) = Σ_d log q0_d + Σ_{d ∈ z} (log q1_d − log q0_d)`: a per-view constant plus a
//! sum over the present words. [`LikelihoodTable`] stores the weights `w_{d,v} = log q1 − log q0`
//! word-major (row d holds word d's weight for every view, contiguous), so a frame reads only
//! its present words' rows, each a contiguous run across all views, and accumulates in f64.

use serde::{Deserialize, Serialize};

use crate::{Error, Result, WeightStorage};

/// The detector model (eq 1): how feature existence e_d relates to detection z_d.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detector {
    /// P(z_d = 1 | e_d = 1).
    pub p_detect: f64,
    /// P(z_d = 0 | e_d = 0).
    pub p_reject: f64,
}

impl Detector {
    /// P(z_d = 1 | v) for a view with P(e_d = 1) = `v` (eq 7 with z_d = 1).
    #[inline]
    pub fn q1(&self, v: f64) -> f64 {
        self.p_detect * v + (1.0 - self.p_reject) * (1.0 - v)
    }

    /// P(z_d = 0 | v) for a view with P(e_d = 1) = `v` (eq 7 with z_d = 0).
    #[inline]
    pub fn q0(&self, v: f64) -> f64 {
        (1.0 - self.p_detect) * v + self.p_reject * (1.0 - v)
    }

    /// P(e_d = 1 | z_d = 1) with prior P(e_d = 1) = `prior` (Bayes on eq 1); used by eqs 12, 16.
    #[inline]
    pub fn posterior_present(&self, prior: f64) -> f64 {
        self.p_detect * prior / self.q1(prior)
    }

    /// P(e_d = 1 | z_d = 0) with prior P(e_d = 1) = `prior`.
    #[inline]
    pub fn posterior_absent(&self, prior: f64) -> f64 {
        (1.0 - self.p_detect) * prior / self.q0(prior)
    }

    /// The largest |log q1 − log q0| any view can have: the per-word weight bound used in the
    /// f32 error bound. q1 and q0 are convex combinations of the detector's rates, so the
    /// extremes sit at v = 0 or v = 1.
    pub fn max_abs_weight(&self) -> f64 {
        let w0 = (self.q1(0.0) / self.q0(0.0)).ln().abs();
        let w1 = (self.q1(1.0) / self.q0(1.0)).ln().abs();
        w0.max(w1)
    }
}

/// Check that a frame's words are strictly increasing and below `vocab_size`.
pub fn check_words(frame_index: u64, words: &[u32], vocab_size: usize) -> Result<()> {
    let mut previous: Option<u32> = None;
    for &w in words {
        if w as usize >= vocab_size {
            return Err(Error::WordOutOfRange {
                frame_index,
                word: w,
                vocab_size,
            });
        }
        if let Some(p) = previous {
            if w <= p {
                return Err(Error::UnsortedWords {
                    frame_index,
                    word: w,
                    previous: p,
                });
            }
        }
        previous = Some(w);
    }
    Ok(())
}

/// The dense reference: `Σ_d log P(z_d | v)` over every word, one log per word, no tricks.
/// `words` must be valid for `view.len()` (see [`check_words`]).
pub fn dense_log_likelihood(detector: &Detector, view: &[f64], words: &[u32]) -> f64 {
    let mut present = vec![false; view.len()];
    for &w in words {
        present[w as usize] = true;
    }
    view.iter()
        .zip(&present)
        .map(|(&v, &z)| {
            if z {
                detector.q1(v).ln()
            } else {
                detector.q0(v).ln()
            }
        })
        .sum()
}

#[derive(Clone, Debug)]
enum Weights {
    F64(Vec<f64>),
    F32(Vec<f32>),
}

/// Word-major weight table over a set of view columns ("slots").
///
/// Row `d` holds `w_{d,v}` for every slot, contiguous, with row stride `capacity`; each slot
/// also has its constant `Σ_d log q0_{d,v}` in f64. Slots are reused after [`remove`]
/// (lowest-numbered last-freed first), so callers keep their own slot ids.
///
/// [`remove`]: LikelihoodTable::remove
#[derive(Clone, Debug)]
pub struct LikelihoodTable {
    vocab_size: usize,
    capacity: usize,
    len: usize,
    weights: Weights,
    consts: Vec<f64>,
    free: Vec<usize>,
    live: Vec<bool>,
}

/// Columns per block: the f64 accumulator of a block (16 KiB) stays in a 32 KiB L1 while
/// every present word's row segment (8 KiB of f32) streams past it. Segments this long keep
/// the hardware prefetcher ahead: 512 columns (2 KiB segments) read a 10,000-view table at
/// two thirds of the speed (`docs/benchmarks.md`). A column's additions are in word order
/// whatever the block, so the block size does not change a bit of the result.
const BLOCK: usize = 2048;

impl LikelihoodTable {
    /// An empty table for a vocabulary of `vocab_size` words.
    pub fn new(vocab_size: usize, storage: WeightStorage) -> LikelihoodTable {
        LikelihoodTable::with_capacity(vocab_size, storage, 0)
    }

    /// An empty table with room for `capacity` slots before it must grow.
    pub fn with_capacity(
        vocab_size: usize,
        storage: WeightStorage,
        capacity: usize,
    ) -> LikelihoodTable {
        let n = vocab_size * capacity;
        let weights = match storage {
            WeightStorage::F64 => Weights::F64(vec![0.0; n]),
            WeightStorage::F32 => Weights::F32(vec![0.0; n]),
        };
        LikelihoodTable {
            vocab_size,
            capacity,
            len: 0,
            weights,
            consts: Vec::with_capacity(capacity),
            free: Vec::new(),
            live: Vec::with_capacity(capacity),
        }
    }

    /// Vocabulary size D.
    pub fn vocab_size(&self) -> usize {
        self.vocab_size
    }

    /// Number of slots (live or free) a likelihood call returns.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the table has no slots.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The storage the weights use.
    pub fn storage(&self) -> WeightStorage {
        match self.weights {
            Weights::F64(_) => WeightStorage::F64,
            Weights::F32(_) => WeightStorage::F32,
        }
    }

    /// Bytes the kernel reads per frame: one row segment per present word over all slots.
    pub fn bytes_per_frame(&self, present_words: usize) -> usize {
        let width = match self.weights {
            Weights::F64(_) => 8,
            Weights::F32(_) => 4,
        };
        present_words * self.len * width
    }

    fn grow(&mut self) {
        let new_cap = (self.capacity * 2).max(16);
        let d = self.vocab_size;
        let old_cap = self.capacity;
        let len = self.len;
        fn regrow<T: Copy + Default>(
            old: &[T],
            d: usize,
            old_cap: usize,
            new_cap: usize,
            len: usize,
        ) -> Vec<T> {
            let mut new = vec![T::default(); d * new_cap];
            for row in 0..d {
                new[row * new_cap..row * new_cap + len]
                    .copy_from_slice(&old[row * old_cap..row * old_cap + len]);
            }
            new
        }
        self.weights = match &self.weights {
            Weights::F64(w) => Weights::F64(regrow(w, d, old_cap, new_cap, len)),
            Weights::F32(w) => Weights::F32(regrow(w, d, old_cap, new_cap, len)),
        };
        self.capacity = new_cap;
    }

    /// Add a view (a D-vector of P(e_d = 1)) and return its slot.
    pub fn insert(&mut self, detector: &Detector, view: &[f64]) -> usize {
        let slot = match self.free.pop() {
            Some(s) => s,
            None => {
                if self.len == self.capacity {
                    self.grow();
                }
                self.len += 1;
                self.consts.push(0.0);
                self.live.push(true);
                self.len - 1
            }
        };
        self.live[slot] = true;
        self.set(slot, detector, view);
        slot
    }

    /// Rewrite a slot's column from its view (after an eq 12 update): O(D) strided writes.
    pub fn set(&mut self, slot: usize, detector: &Detector, view: &[f64]) {
        debug_assert_eq!(view.len(), self.vocab_size);
        let cap = self.capacity;
        let mut c = 0.0;
        match &mut self.weights {
            Weights::F64(w) => {
                for (d, &v) in view.iter().enumerate() {
                    let l0 = detector.q0(v).ln();
                    c += l0;
                    w[d * cap + slot] = detector.q1(v).ln() - l0;
                }
            }
            Weights::F32(w) => {
                for (d, &v) in view.iter().enumerate() {
                    let l0 = detector.q0(v).ln();
                    c += l0;
                    w[d * cap + slot] = (detector.q1(v).ln() - l0) as f32;
                }
            }
        }
        self.consts[slot] = c;
    }

    /// Free a slot; its column is zeroed and it is reused by a later insert.
    pub fn remove(&mut self, slot: usize) {
        if slot >= self.len || !self.live[slot] {
            return;
        }
        let cap = self.capacity;
        match &mut self.weights {
            Weights::F64(w) => (0..self.vocab_size).for_each(|d| w[d * cap + slot] = 0.0),
            Weights::F32(w) => (0..self.vocab_size).for_each(|d| w[d * cap + slot] = 0.0),
        }
        self.consts[slot] = 0.0;
        self.live[slot] = false;
        self.free.push(slot);
    }

    /// log P(z | v) for every slot (free slots give 0). `words` must be valid (see
    /// [`check_words`]); invalid ids are refused.
    pub fn log_likelihoods(&self, words: &[u32], out: &mut Vec<f64>) -> Result<()> {
        check_words(0, words, self.vocab_size)?;
        self.log_likelihoods_unchecked(words, out);
        Ok(())
    }

    /// [`log_likelihoods`](Self::log_likelihoods) without the word check (the map checks
    /// each frame once). Word ids must be below D: a larger id panics on the slice bound.
    pub(crate) fn log_likelihoods_unchecked(&self, words: &[u32], out: &mut Vec<f64>) {
        out.clear();
        out.extend_from_slice(&self.consts[..self.len]);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above. The AVX2 build performs the
            // same IEEE additions in the same order (Rust never contracts to FMA), so results
            // are bit-identical to the portable path.
            unsafe {
                match &self.weights {
                    Weights::F64(w) => {
                        accumulate_avx2(w, self.capacity, self.len, words, out, |x| x)
                    }
                    Weights::F32(w) => {
                        accumulate_avx2(w, self.capacity, self.len, words, out, |x| x as f64)
                    }
                }
            }
            return;
        }
        match &self.weights {
            Weights::F64(w) => accumulate(w, self.capacity, self.len, words, out, |x| x),
            Weights::F32(w) => accumulate(w, self.capacity, self.len, words, out, |x| x as f64),
        }
    }

    /// log P(z | v) for one slot: a strided gather, for the few views of one station. Adds
    /// in the same order as the block kernel, so both give the same bits.
    pub(crate) fn log_likelihood_slot(&self, words: &[u32], slot: usize) -> f64 {
        match &self.weights {
            Weights::F64(w) => self.gather(w, words, slot, |x| x),
            Weights::F32(w) => self.gather(w, words, slot, |x| x as f64),
        }
    }

    #[inline]
    fn gather<T: Copy>(&self, w: &[T], words: &[u32], slot: usize, f: impl Fn(T) -> f64) -> f64 {
        let cap = self.capacity;
        let at = |d: u32| f(w[d as usize * cap + slot]);
        let mut acc = self.consts[slot];
        let mut chunks = words.chunks_exact(4);
        for c in &mut chunks {
            acc += (at(c[0]) + at(c[1])) + (at(c[2]) + at(c[3]));
        }
        for &d in chunks.remainder() {
            acc += at(d);
        }
        acc
    }
}

/// [`accumulate`] compiled for AVX2 (4 f64 lanes instead of SSE2's 2).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn accumulate_avx2<T: Copy>(
    w: &[T],
    stride: usize,
    len: usize,
    words: &[u32],
    out: &mut [f64],
    f: impl Fn(T) -> f64 + Copy,
) {
    accumulate(w, stride, len, words, out, f)
}

/// out[j] += Σ_{d ∈ words} w[d·stride + j] for j < len, column block by column block, four
/// rows at a time. Each column's additions happen in the same order whatever its position, so
/// a view's likelihood does not depend on which slot it occupies.
#[inline(always)]
fn accumulate<T: Copy>(
    w: &[T],
    stride: usize,
    len: usize,
    words: &[u32],
    out: &mut [f64],
    f: impl Fn(T) -> f64 + Copy,
) {
    let mut b0 = 0;
    while b0 < len {
        let b1 = (b0 + BLOCK).min(len);
        let acc = &mut out[b0..b1];
        let n = b1 - b0;
        let row = |d: u32| {
            let s = d as usize * stride + b0;
            &w[s..s + n]
        };
        let mut chunks = words.chunks_exact(4);
        for c in &mut chunks {
            let (r0, r1, r2, r3) = (row(c[0]), row(c[1]), row(c[2]), row(c[3]));
            for j in 0..n {
                acc[j] += (f(r0[j]) + f(r1[j])) + (f(r2[j]) + f(r3[j]));
            }
        }
        for &d in chunks.remainder() {
            let r = row(d);
            for j in 0..n {
                acc[j] += f(r[j]);
            }
        }
        b0 = b1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_view(rng: &mut ChaCha8Rng, d: usize) -> Vec<f64> {
        (0..d).map(|_| rng.random::<f64>()).collect()
    }

    fn random_words(rng: &mut ChaCha8Rng, d: usize, n: usize) -> Vec<u32> {
        let mut w: Vec<u32> = (0..n).map(|_| rng.random_range(0..d as u32)).collect();
        w.sort_unstable();
        w.dedup();
        w
    }

    #[test]
    fn sparse_f64_matches_dense_reference() {
        let det = Detector {
            p_detect: 0.68,
            p_reject: 0.68,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let d = 3000;
        let mut table = LikelihoodTable::new(d, WeightStorage::F64);
        // More slots than one block and a capacity growth on the way.
        let views: Vec<Vec<f64>> = (0..700).map(|_| random_view(&mut rng, d)).collect();
        for v in &views {
            table.insert(&det, v);
        }
        let mut out = Vec::new();
        for n in [0, 1, 5, 300, 3000] {
            let words = random_words(&mut rng, d, n);
            table.log_likelihoods(&words, &mut out).unwrap();
            for (v, &got) in views.iter().zip(&out) {
                let want = dense_log_likelihood(&det, v, &words);
                assert!(((got - want) / want).abs() < 1e-9, "{got} vs {want}");
            }
        }
    }

    #[test]
    fn f32_error_within_stated_bound() {
        let det = Detector {
            p_detect: 0.9,
            p_reject: 0.95,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let d = 2000;
        let mut t64 = LikelihoodTable::new(d, WeightStorage::F64);
        let mut t32 = LikelihoodTable::new(d, WeightStorage::F32);
        let views: Vec<Vec<f64>> = (0..50).map(|_| random_view(&mut rng, d)).collect();
        for v in &views {
            t64.insert(&det, v);
            t32.insert(&det, v);
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for n in [10, 500, 2000] {
            let words = random_words(&mut rng, d, n);
            t64.log_likelihoods(&words, &mut a).unwrap();
            t32.log_likelihoods(&words, &mut b).unwrap();
            // f32 rounding is at most half an ulp, 2^-24 relative, per stored weight; f64
            // accumulation adds far less.
            let bound = words.len() as f64 * det.max_abs_weight() * 2f64.powi(-24) + 1e-9;
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= bound, "{x} vs {y}, bound {bound}");
            }
        }
    }

    #[test]
    fn slots_are_reused_and_results_do_not_depend_on_slot() {
        let det = Detector {
            p_detect: 0.68,
            p_reject: 0.68,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let d = 100;
        let mut t = LikelihoodTable::new(d, WeightStorage::F64);
        let a = random_view(&mut rng, d);
        let b = random_view(&mut rng, d);
        let sa = t.insert(&det, &a);
        let sb = t.insert(&det, &b);
        let words = random_words(&mut rng, d, 30);
        let mut out = Vec::new();
        t.log_likelihoods(&words, &mut out).unwrap();
        let lb = out[sb];
        t.remove(sa);
        let sb2 = t.insert(&det, &b);
        assert_eq!(sb2, sa);
        t.log_likelihoods(&words, &mut out).unwrap();
        assert_eq!(out[sb2].to_bits(), lb.to_bits());
        assert_eq!(t.log_likelihood_slot(&words, sb).to_bits(), lb.to_bits());
    }

    #[test]
    fn bad_words_are_refused() {
        let t = LikelihoodTable::new(10, WeightStorage::F64);
        let mut out = Vec::new();
        assert!(matches!(
            t.log_likelihoods(&[3, 10], &mut out),
            Err(Error::WordOutOfRange { word: 10, .. })
        ));
        assert!(matches!(
            t.log_likelihoods(&[3, 3], &mut out),
            Err(Error::UnsortedWords { .. })
        ));
    }

    #[test]
    fn detector_posteriors_follow_bayes() {
        let det = Detector {
            p_detect: 0.7,
            p_reject: 0.9,
        };
        let m = 0.2;
        let p1 = det.posterior_present(m);
        let p0 = det.posterior_absent(m);
        // P(e=1) = Σ_z P(e=1|z) P(z): the posterior averages back to the prior.
        let back = p1 * det.q1(m) + p0 * det.q0(m);
        assert!((back - m).abs() < 1e-15);
        assert!(p1 > m && p0 < m);
    }
}
