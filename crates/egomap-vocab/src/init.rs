//! k-means initialisations: random points, k-means++ and k-means||.

use rayon::prelude::*;

use crate::error::Result;
use crate::nearest::NearestIndex;
use crate::rng::{hash_unit, Rng};

/// Points per parallel chunk in the D² updates: fixed, so partial sums (and so every
/// sampled index) do not depend on the thread count.
const CHUNK: usize = 2048;

/// Fast f32 squared distance for seeding (16 interleaved partial sums, fixed order, so it
/// is deterministic; seeding does not need the exact reference distance).
fn sq_distance_f32(a: &[f32], b: &[f32]) -> f32 {
    const L: usize = 16;
    let mut s = [0f32; L];
    let mut ca = a.chunks_exact(L);
    let mut cb = b.chunks_exact(L);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for l in 0..L {
            let d = x[l] - y[l];
            s[l] += d * d;
        }
    }
    let mut t = 0f32;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        let d = x - y;
        t += d * d;
    }
    s.iter().sum::<f32>() + t
}

/// `k` distinct points chosen uniformly (faiss's initialisation).
pub(crate) fn random_points(data: &[f32], dim: usize, k: usize, rng: &mut Rng) -> Vec<f32> {
    let n = data.len() / dim;
    let mut out = Vec::with_capacity(k * dim);
    for i in rng.sample_indices(n, k) {
        out.extend_from_slice(&data[i * dim..(i + 1) * dim]);
    }
    out
}

/// Draws an index with probability ∝ `mass[i]`, given chunk sums of `mass` over [`CHUNK`]
/// blocks; `None` when the total mass is zero.
fn draw(mass: &[f64], chunk_sums: &[f64], rng: &mut Rng) -> Option<usize> {
    let total: f64 = chunk_sums.iter().sum();
    if total <= 0.0 || !total.is_finite() {
        return None;
    }
    let mut r = rng.unit() * total;
    let mut last_positive = None;
    for (c, &cs) in chunk_sums.iter().enumerate() {
        if r < cs {
            let start = c * CHUNK;
            let end = (start + CHUNK).min(mass.len());
            for (i, &m) in mass[start..end].iter().enumerate() {
                if m > 0.0 {
                    last_positive = Some(start + i);
                }
                if r < m {
                    return Some(start + i);
                }
                r -= m;
            }
            // Rounding left r just above this chunk's sum: take its last positive point.
            return last_positive;
        }
        if cs > 0.0 {
            r -= cs;
        }
    }
    // Rounding ran past the end: the last point with mass.
    mass.iter().rposition(|&m| m > 0.0)
}

/// k-means++ (Arthur & Vassilvitskii 2007) over `points` with optional `weights`: the first
/// centre ∝ weight, each next one ∝ weight · D², D the distance to the nearest chosen centre.
/// If every point coincides with a centre before k are chosen, the rest are uniform picks.
pub(crate) fn kmeans_plus_plus(
    points: &[f32],
    dim: usize,
    weights: Option<&[f64]>,
    k: usize,
    rng: &mut Rng,
) -> Vec<f32> {
    let n = points.len() / dim;
    let w = |i: usize| weights.map_or(1.0, |w| w[i]);
    let mut out = Vec::with_capacity(k * dim);
    let mut d2 = vec![f64::INFINITY; n];
    let mut mass = vec![0f64; n];
    let mut chunk_sums: Vec<f64> = vec![0.0; n.div_ceil(CHUNK)];
    // First centre ∝ weight alone.
    for (i, m) in mass.iter_mut().enumerate() {
        *m = w(i);
    }
    for (c, cs) in chunk_sums.iter_mut().enumerate() {
        *cs = mass[c * CHUNK..((c + 1) * CHUNK).min(n)].iter().sum();
    }
    for t in 0..k {
        let pick = draw(&mass, &chunk_sums, rng).unwrap_or_else(|| rng.below(n as u64) as usize);
        let centre = &points[pick * dim..(pick + 1) * dim];
        out.extend_from_slice(centre);
        if t + 1 == k {
            break;
        }
        points
            .par_chunks(CHUNK * dim)
            .zip(d2.par_chunks_mut(CHUNK))
            .zip(mass.par_chunks_mut(CHUNK))
            .zip(chunk_sums.par_iter_mut())
            .enumerate()
            .for_each(|(c, (((p, d), m), cs))| {
                let mut sum = 0.0;
                for (l, (x, (di, mi))) in p
                    .chunks_exact(dim)
                    .zip(d.iter_mut().zip(m.iter_mut()))
                    .enumerate()
                {
                    let nd = f64::from(sq_distance_f32(x, centre));
                    if nd < *di {
                        *di = nd;
                    }
                    *mi = w(c * CHUNK + l) * *di;
                    sum += *mi;
                }
                *cs = sum;
            });
    }
    out
}

/// k-means|| (Bahmani et al. 2012, "Scalable k-means++"): one uniform centre, then `rounds`
/// rounds each keeping every point independently with probability
/// min(1, ℓ·D²/φ), ℓ = `oversampling`·k, φ = ΣD²; the candidates are weighted by the number
/// of points nearest to them and reduced to k by weighted k-means++. Distances to each
/// round's new candidates are computed GEMM-shaped with [`NearestIndex`].
pub(crate) fn kmeans_parallel(
    data: &[f32],
    dim: usize,
    k: usize,
    rounds: u32,
    oversampling: f64,
    seed: u64,
    rng: &mut Rng,
) -> Result<Vec<f32>> {
    let n = data.len() / dim;
    let first = rng.below(n as u64) as usize;
    let mut cand: Vec<usize> = vec![first];
    let c0 = &data[first * dim..(first + 1) * dim];
    let mut d2: Vec<f64> = data
        .par_chunks(dim)
        .map(|x| f64::from(sq_distance_f32(x, c0)))
        .collect();
    let mut label = vec![0u32; n];
    let ell = oversampling * k as f64;
    let mut words = vec![0u32; n];
    let mut dists = vec![0f64; n];
    for round in 0..rounds {
        let phi: f64 = d2
            .par_chunks(CHUNK)
            .map(|c| c.iter().sum::<f64>())
            .collect::<Vec<_>>()
            .iter()
            .sum();
        if phi <= 0.0 {
            break;
        }
        let new: Vec<usize> = (0..n)
            .into_par_iter()
            .filter(|&i| hash_unit(seed, u64::from(round), i as u64) < ell * d2[i] / phi)
            .collect();
        if new.is_empty() {
            continue;
        }
        let base = cand.len() as u32;
        let mut centres = Vec::with_capacity(new.len() * dim);
        for &i in &new {
            centres.extend_from_slice(&data[i * dim..(i + 1) * dim]);
        }
        cand.extend_from_slice(&new);
        let index = NearestIndex::new(&centres, new.len(), dim)?;
        index.assign_into(data, n, &mut words, &mut dists)?;
        d2.par_iter_mut()
            .zip(label.par_iter_mut())
            .zip(words.par_iter().zip(dists.par_iter()))
            .for_each(|((d, l), (w, nd))| {
                if *nd < *d {
                    *d = *nd;
                    *l = base + *w;
                }
            });
    }
    let m = cand.len();
    if m <= k {
        // Too few candidates (tiny or highly duplicated data): top up with uniform picks
        // among the other points, as Spark's k-means|| returns its candidates when ≤ k.
        let mut chosen = vec![false; n];
        for &i in &cand {
            chosen[i] = true;
        }
        let others: Vec<usize> = (0..n).filter(|&i| !chosen[i]).collect();
        for j in rng.sample_indices(others.len(), k - m) {
            cand.push(others[j]);
        }
        let mut out = Vec::with_capacity(k * dim);
        for &i in &cand {
            out.extend_from_slice(&data[i * dim..(i + 1) * dim]);
        }
        return Ok(out);
    }
    let mut weights = vec![0f64; m];
    for &l in &label {
        weights[l as usize] += 1.0;
    }
    let mut points = Vec::with_capacity(m * dim);
    for &i in &cand {
        points.extend_from_slice(&data[i * dim..(i + 1) * dim]);
    }
    Ok(kmeans_plus_plus(&points, dim, Some(&weights), k, rng))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::STREAM_INIT;

    /// Three tight, far-apart blobs of 50 points in 2-d.
    fn blobs() -> Vec<f32> {
        let mut v = Vec::new();
        for (cx, cy) in [(0.0, 0.0), (100.0, 0.0), (0.0, 100.0)] {
            for i in 0..50 {
                v.push(cx + (i % 7) as f32 * 0.1);
                v.push(cy + (i % 5) as f32 * 0.1);
            }
        }
        v
    }

    fn blob_of(c: &[f32]) -> usize {
        match (c[0] > 50.0, c[1] > 50.0) {
            (false, false) => 0,
            (true, false) => 1,
            _ => 2,
        }
    }

    #[test]
    fn plus_plus_and_parallel_cover_every_blob() {
        let data = blobs();
        for seed in 0..20 {
            let mut rng = Rng::new(seed, STREAM_INIT);
            let c = kmeans_plus_plus(&data, 2, None, 3, &mut rng);
            let mut seen: Vec<usize> = c.chunks(2).map(blob_of).collect();
            seen.sort_unstable();
            assert_eq!(seen, vec![0, 1, 2], "k-means++ seed {seed}");
            let mut rng = Rng::new(seed, STREAM_INIT);
            let c = kmeans_parallel(&data, 2, 3, 2, 2.0, seed, &mut rng).unwrap();
            let mut seen: Vec<usize> = c.chunks(2).map(blob_of).collect();
            seen.sort_unstable();
            assert_eq!(seen, vec![0, 1, 2], "k-means|| seed {seed}");
        }
    }

    #[test]
    fn plus_plus_on_identical_points_still_gives_k_centres() {
        let data = vec![1.0f32; 10 * 3];
        let mut rng = Rng::new(1, STREAM_INIT);
        let c = kmeans_plus_plus(&data, 3, None, 4, &mut rng);
        assert_eq!(c.len(), 12);
        let mut rng = Rng::new(1, STREAM_INIT);
        let c = kmeans_parallel(&data, 3, 4, 2, 2.0, 1, &mut rng).unwrap();
        assert_eq!(c.len(), 12);
    }
}
