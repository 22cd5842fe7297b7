//! Exact nearest-word assignment, GEMM-shaped.
//!
//! The squared distance ‖x − c‖² = ‖x‖² − 2 x·c + ‖c‖² turns the search for every query's
//! nearest centroid into one matrix product (faer, f32) plus a scan. For the argmin the
//! ‖x‖² term is constant per query, so the scan ranks the scores s = ½‖c‖² − x·c.
//!
//! The f32 product rounds, so the GEMM winner can differ from the true nearest centroid
//! when two centroids are almost equally close. Every query's score gap (second best minus
//! best) is therefore compared with a rigorous bound on the rounding error of the scores
//! (Higham's γₙ bound for an n-term dot product, see [`NearestIndex::assign`]); when the gap
//! is smaller, every centroid within the bound of the best score is re-checked with the
//! reference distance [`sq_distance`] (f64 accumulation). The answer is then exactly what
//! [`assign_brute_force`] returns: the argmin of [`sq_distance`], lowest index on ties.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};
use rayon::prelude::*;

use crate::error::{Error, Result};

/// Scan lanes: the best/second-best scan keeps this many independent minima so the compiler
/// can vectorise it.
const LANES: usize = 16;
/// At most this many queries share one GEMM block.
const MAX_QUERY_BLOCK: usize = 256;
/// Score values one block may hold (1 Mi f32 = 4 MiB per worker), so memory stays bounded
/// whatever k is: a block has `max(1, SCORE_BUDGET / k)` queries.
const SCORE_BUDGET: usize = 1 << 20;
/// Unit roundoff of f32 (round to nearest).
const F32_U: f64 = 1.0 / 16_777_216.0; // 2^-24
/// Unit roundoff of f64.
const F64_U: f64 = 1.0 / 9_007_199_254_740_992.0; // 2^-53
/// Beyond this norm the f32 scores could overflow; such queries are searched exactly.
const MAX_SAFE_NORM: f64 = 1e18;

/// The reference squared Euclidean distance: differences and squares in f64, summed in
/// four interleaved partial sums (index mod 4) combined as `(s0 + s1) + (s2 + s3)`.
///
/// For f32 inputs the differences are exact in f64 and the result is within about
/// `(dim + 2) · 2⁻⁵³` relative of the true distance. It is the distance both
/// [`NearestIndex::assign`] and [`assign_brute_force`] report, and the one k-means' inertia
/// sums. `a` and `b` must have the same length (extra values of the longer are ignored).
pub fn sq_distance(a: &[f32], b: &[f32]) -> f64 {
    let mut s = [0.0f64; 4];
    let mut ca = a.chunks_exact(4);
    let mut cb = b.chunks_exact(4);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..4 {
            let d = f64::from(x[l]) - f64::from(y[l]);
            s[l] += d * d;
        }
    }
    for (l, (x, y)) in ca.remainder().iter().zip(cb.remainder()).enumerate() {
        let d = f64::from(*x) - f64::from(*y);
        s[l] += d * d;
    }
    (s[0] + s[1]) + (s[2] + s[3])
}

/// Checks a row-major `rows × dim` matrix given as a flat slice: the length and that every
/// value is finite. With `rows = None` the row count is `len / dim` and is returned.
pub(crate) fn check_matrix(
    what: &'static str,
    values: &[f32],
    rows: Option<usize>,
    dim: usize,
) -> Result<usize> {
    if dim == 0 {
        return Err(Error::ZeroDim);
    }
    let n = rows.unwrap_or(values.len() / dim);
    if n.checked_mul(dim) != Some(values.len()) {
        return Err(Error::DimMismatch {
            what,
            len: values.len(),
            rows: n,
            dim,
        });
    }
    if let Some(pos) = values.iter().position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            what,
            row: pos / dim,
            col: pos % dim,
        });
    }
    Ok(n)
}

/// Obviously-correct reference: for each query, the centroid with the smallest
/// [`sq_distance`], lowest index on ties, with that distance (rounded to f32).
///
/// `centroids` is row-major `k × dim`, `queries` row-major `n × dim`. O(n·k·dim) with no
/// blocking; use it in tests, not in production.
pub fn assign_brute_force(
    centroids: &[f32],
    k: usize,
    dim: usize,
    queries: &[f32],
    n: usize,
) -> Result<Vec<(u32, f32)>> {
    if k == 0 {
        return Err(Error::ZeroK);
    }
    check_matrix("centroids", centroids, Some(k), dim)?;
    check_matrix("queries", queries, Some(n), dim)?;
    Ok(queries
        .chunks_exact(dim)
        .map(|x| {
            let mut best = (0u32, f64::INFINITY);
            for (j, c) in centroids.chunks_exact(dim).enumerate() {
                let d = sq_distance(x, c);
                // Strictly less: the first (lowest-index) minimum stays.
                if d < best.1 {
                    best = (j as u32, d);
                }
            }
            (best.0, best.1 as f32)
        })
        .collect())
}

/// A set of centroids ready for repeated exact nearest-centroid queries.
///
/// Built once (it copies the centroids and precomputes ½‖c‖² and the largest ‖c‖); queries
/// are then answered in parallel (rayon) GEMM blocks whose size depends only on k, so the
/// results never depend on the thread count.
///
/// ```
/// use egomap_vocab::NearestIndex;
/// // Two 2-d words: (0, 0) and (10, 0).
/// let index = NearestIndex::new(&[0.0, 0.0, 10.0, 0.0], 2, 2).unwrap();
/// let out = index.assign(&[1.0, 1.0, 9.0, 0.0, 5.0, 0.0], 3).unwrap();
/// assert_eq!(out[0], (0, 2.0));
/// assert_eq!(out[1], (1, 1.0));
/// // (5, 0) is equally far from both: the lowest index wins.
/// assert_eq!(out[2], (0, 25.0));
/// ```
#[derive(Clone, Debug)]
pub struct NearestIndex {
    k: usize,
    dim: usize,
    /// Row-major `k × dim`.
    centroids: Vec<f32>,
    /// ½‖c_j‖², rounded to f32.
    half_norms: Vec<f32>,
    /// max_j ‖c_j‖, for the rounding bound.
    max_norm: f64,
}

/// Per-query outcome of the fast scan.
struct Scan {
    best: f32,
    best_index: u32,
    second: f32,
}

impl NearestIndex {
    /// Indexes `k` centroids of dimension `dim`, row-major in `centroids` (`k * dim` values,
    /// all finite).
    pub fn new(centroids: &[f32], k: usize, dim: usize) -> Result<Self> {
        if k == 0 {
            return Err(Error::ZeroK);
        }
        if k > u32::MAX as usize {
            return Err(Error::InvalidParam {
                name: "k",
                reason: format!("{k} centroids do not fit u32 word ids"),
            });
        }
        check_matrix("centroids", centroids, Some(k), dim)?;
        let mut max_norm = 0.0f64;
        let half_norms = centroids
            .chunks_exact(dim)
            .map(|c| {
                let nn: f64 = c.iter().map(|v| f64::from(*v) * f64::from(*v)).sum();
                max_norm = max_norm.max(nn.sqrt());
                (0.5 * nn) as f32
            })
            .collect();
        Ok(NearestIndex {
            k,
            dim,
            centroids: centroids.to_vec(),
            half_norms,
            max_norm,
        })
    }

    /// Number of centroids (words).
    pub fn k(&self) -> usize {
        self.k
    }

    /// Dimension of the centroids.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The indexed centroids, row-major `k × dim`.
    pub fn centroids(&self) -> &[f32] {
        &self.centroids
    }

    /// For each of the `n` queries (row-major `n × dim`, finite), its nearest centroid and
    /// the squared distance to it, exactly as [`assign_brute_force`] would answer: the
    /// smallest [`sq_distance`], lowest index on ties.
    ///
    /// Why the fast path is exact: let ŝⱼ be the f32 score ½‖cⱼ‖² − x·cⱼ from the GEMM. Each
    /// error |ŝⱼ − sⱼ| is at most e = (γ_dim + 2u)(‖x‖ + maxⱼ‖cⱼ‖)², with u = 2⁻²⁴ and
    /// γₙ = nu/(1 − nu) (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1,
    /// for any summation order). The reference winner j* then satisfies
    /// ŝ_{j*} ≤ minⱼ ŝⱼ + 2e + e_ref, where e_ref bounds the f64 reference's own error; so
    /// when the second-best score is more than twice that margin above the best, the best
    /// is the reference winner, and otherwise every centroid within the margin is re-checked
    /// with [`sq_distance`]. Queries with norms beyond 10¹⁸ (where f32 scores could
    /// overflow) are searched exactly.
    pub fn assign(&self, queries: &[f32], n: usize) -> Result<Vec<(u32, f32)>> {
        let mut words = vec![0u32; n];
        let mut dists = vec![0f64; n];
        self.assign_into(queries, n, &mut words, &mut dists)?;
        Ok(words
            .into_iter()
            .zip(dists)
            .map(|(w, d)| (w, d as f32))
            .collect())
    }

    /// As [`NearestIndex::assign`], writing word ids and f64 distances into the given
    /// slices (each of length `n`), without allocating per query.
    pub fn assign_into(
        &self,
        queries: &[f32],
        n: usize,
        words: &mut [u32],
        dists: &mut [f64],
    ) -> Result<()> {
        check_matrix("queries", queries, Some(n), self.dim)?;
        if words.len() != n || dists.len() != n {
            return Err(Error::DimMismatch {
                what: "output slices",
                len: words.len().min(dists.len()),
                rows: n,
                dim: 1,
            });
        }
        if n == 0 {
            return Ok(());
        }
        let qb = self.query_block();
        let dim = self.dim;
        queries
            .par_chunks(qb * dim)
            .zip(words.par_chunks_mut(qb))
            .zip(dists.par_chunks_mut(qb))
            .for_each_init(
                || vec![0f32; self.k * qb],
                |buf, ((q, w), d)| self.assign_block(q, w, d, buf),
            );
        Ok(())
    }

    /// Queries per GEMM block: bounded by [`SCORE_BUDGET`] values of scores.
    fn query_block(&self) -> usize {
        (SCORE_BUDGET / self.k).clamp(1, MAX_QUERY_BLOCK)
    }

    /// One block of queries: GEMM, scan, exact re-check where the gap is within the bound.
    fn assign_block(&self, q: &[f32], words: &mut [u32], dists: &mut [f64], buf: &mut [f32]) {
        let (k, dim) = (self.k, self.dim);
        let rows = q.len() / dim;
        let scores = &mut buf[..k * rows];
        {
            // scores (k × rows, column-major: one query's scores are contiguous) = C · Qᵀ.
            let dst = MatMut::from_column_major_slice_mut(scores, k, rows);
            let lhs = MatRef::from_row_major_slice(&self.centroids, k, dim);
            let rhs = MatRef::from_row_major_slice(q, rows, dim).transpose();
            matmul(dst, Accum::Replace, lhs, rhs, 1.0f32, Par::Seq);
        }
        let gamma = {
            let nu = dim as f64 * F32_U;
            if nu < 0.5 {
                nu / (1.0 - nu)
            } else {
                f64::INFINITY
            }
        };
        for (i, x) in q.chunks_exact(dim).enumerate() {
            let col = &scores[i * k..(i + 1) * k];
            let xnorm = x
                .iter()
                .map(|v| f64::from(*v) * f64::from(*v))
                .sum::<f64>()
                .sqrt();
            let r = xnorm + self.max_norm;
            let r2 = r * r;
            let e = (gamma + 2.0 * F32_U) * r2 + dim as f64 * 1e-44;
            let e_ref = (dim as f64 + 2.0) * F64_U * r2;
            // Twice the proven bound 2e + e_ref, for headroom.
            let margin = 2.0 * (2.0 * e + e_ref);
            let exact_only = !(margin.is_finite()) || r > MAX_SAFE_NORM;
            let scan = scan_scores(col, &self.half_norms);
            let best = f64::from(scan.best);
            let unique = !exact_only && best.is_finite() && f64::from(scan.second) - best > margin;
            let (w, d) = if unique {
                let j = scan.best_index as usize;
                (
                    scan.best_index,
                    sq_distance(x, &self.centroids[j * dim..(j + 1) * dim]),
                )
            } else {
                let threshold = if exact_only || !best.is_finite() {
                    f64::INFINITY
                } else {
                    best + margin
                };
                self.recheck(x, col, threshold)
            };
            words[i] = w;
            dists[i] = d;
        }
    }

    /// Exact search among the centroids whose score is within `threshold` (all of them for
    /// an infinite threshold; NaN scores are always re-checked).
    fn recheck(&self, x: &[f32], col: &[f32], threshold: f64) -> (u32, f64) {
        let dim = self.dim;
        let mut best = (0u32, f64::INFINITY);
        for (j, (c, (s, h))) in self
            .centroids
            .chunks_exact(dim)
            .zip(col.iter().zip(&self.half_norms))
            .enumerate()
        {
            let score = f64::from(*h - *s);
            if score > threshold {
                continue;
            }
            let d = sq_distance(x, c);
            if d < best.1 {
                best = (j as u32, d);
            }
        }
        best
    }
}

/// Best score (lowest), its index (first of equal lanes' minima) and the second-best score
/// over `s_j = half[j] − col[j]`. NaN scores are ignored here (the caller's threshold test
/// re-checks them when the gap test fails; with finite inputs below the norm guard they do
/// not occur).
fn scan_scores(col: &[f32], half: &[f32]) -> Scan {
    let mut b1 = [f32::INFINITY; LANES];
    let mut b2 = [f32::INFINITY; LANES];
    let mut id = [0u32; LANES];
    let mut cc = col.chunks_exact(LANES);
    let mut hc = half.chunks_exact(LANES);
    let mut base = 0u32;
    for (c, h) in (&mut cc).zip(&mut hc) {
        for l in 0..LANES {
            let s = h[l] - c[l];
            let lt = s < b1[l];
            let m2 = if s < b2[l] { s } else { b2[l] };
            b2[l] = if lt { b1[l] } else { m2 };
            id[l] = if lt { base + l as u32 } else { id[l] };
            b1[l] = if lt { s } else { b1[l] };
        }
        base += LANES as u32;
    }
    let mut best = f32::INFINITY;
    let mut best_index = 0u32;
    let mut second = f32::INFINITY;
    let mut push = |s: f32, j: u32| {
        if s < best || (s == best && j < best_index) {
            second = best;
            best = s;
            best_index = j;
        } else if s < second {
            second = s;
        }
    };
    for (l, (c, h)) in cc.remainder().iter().zip(hc.remainder()).enumerate() {
        push(*h - *c, base + l as u32);
    }
    for l in 0..LANES {
        push(b1[l], id[l]);
    }
    // A lane's second best never beats the overall best, so it only competes for second.
    let lane_second = b2
        .iter()
        .fold(f32::INFINITY, |m, &v| if v < m { v } else { m });
    if lane_second < second {
        second = lane_second;
    }
    Scan {
        best,
        best_index,
        second,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_finds_best_and_second() {
        let half = vec![0.0f32; 40];
        let mut col: Vec<f32> = (0..40).map(|j| -(j as f32)).collect();
        // Scores are j; make j = 33 the best and j = 7 the second.
        col[33] = 10.0;
        col[7] = 9.5;
        let s = scan_scores(&col, &half);
        assert_eq!(s.best, -10.0);
        assert_eq!(s.best_index, 33);
        assert_eq!(s.second, -9.5);
    }

    #[test]
    fn scan_second_can_be_in_same_lane_or_tail() {
        let half = vec![0.0f32; 35];
        let col = vec![0.0f32; 35];
        let mut c = col.clone();
        c[3] = 5.0;
        c[3 + LANES] = 4.0;
        let s = scan_scores(&c, &half);
        assert_eq!((s.best, s.best_index, s.second), (-5.0, 3, -4.0));
        let mut c = col;
        c[34] = 5.0;
        c[2] = 4.0;
        let s = scan_scores(&c, &half);
        assert_eq!((s.best, s.best_index, s.second), (-5.0, 34, -4.0));
    }

    #[test]
    fn sq_distance_matches_naive_sum() {
        let a: Vec<f32> = (0..11).map(|i| i as f32 * 0.5).collect();
        let b: Vec<f32> = (0..11).map(|i| (i * i) as f32 * 0.25).collect();
        let naive: f64 = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2))
            .sum();
        assert!((sq_distance(&a, &b) - naive).abs() <= 1e-12 * naive);
    }
}
