//! The offline baseline of paper §7.4: k-means on per-visit mean feature vectors.
//!
//! Visits are few (hundreds), so this is a small dense Lloyd's algorithm with greedy
//! k-means++ seeding and restarts, self-contained here rather than the vocabulary crate's
//! large-scale k-means (which is shaped for millions of 128-d descriptors).

use egomap_format::{FrameObservation, Segment};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Error, Result};

/// Parameters of the k-means baseline.
#[derive(Clone, Debug, PartialEq)]
pub struct KMeansParams {
    /// Number of clusters (learned stations). Default 5; the sweep varies it.
    pub k: usize,
    /// Seed of the k-means++ sampling. Default 42 (linfa's default).
    pub seed: u64,
    /// Independent restarts; the lowest inertia wins. Default 10 (scikit-learn's
    /// `n_init` for k-means++ before its 1.4 `"auto"`): visits are few, restarts are
    /// cheap, and the baseline should not lose to a bad draw.
    pub n_init: usize,
    /// Lloyd iterations per restart at most. Default 300 (scikit-learn).
    pub max_iter: usize,
    /// Convergence: stop when the squared centroid shift falls below `tol` times the
    /// data's mean per-dimension variance. Default 1e-4 (scikit-learn).
    pub tol: f64,
}

impl Default for KMeansParams {
    fn default() -> Self {
        KMeansParams {
            k: 5,
            seed: 42,
            n_init: 10,
            max_iter: 300,
            tol: 1e-4,
        }
    }
}

impl KMeansParams {
    /// Checks the parameters against a data set of `n` vectors.
    pub fn validate(&self, n: usize) -> Result<()> {
        let bad = |name, message: String| Err(Error::Invalid { name, message });
        if self.k == 0 {
            return bad("k", "k must be at least 1".into());
        }
        if self.k > n {
            return bad(
                "k",
                format!("k = {} exceeds the number of visits ({n})", self.k),
            );
        }
        if self.n_init == 0 {
            return bad("n_init", "at least one run".into());
        }
        if self.max_iter == 0 {
            return bad("max_iter", "at least one iteration".into());
        }
        if !(self.tol >= 0.0 && self.tol.is_finite()) {
            return bad("tol", format!("{} (must be finite and >= 0)", self.tol));
        }
        Ok(())
    }
}

/// A k-means clustering.
#[derive(Clone, Debug, PartialEq)]
pub struct KMeansResult {
    /// Cluster of each input vector, 0..k.
    pub labels: Vec<usize>,
    /// The k centroids.
    pub centroids: Vec<Vec<f64>>,
    /// Sum of squared distances of the vectors to their centroids.
    pub inertia: f64,
    /// Lloyd iterations of the winning restart.
    pub iterations: usize,
}

/// The paper's baseline with default settings: clusters the per-visit mean vectors into
/// `k` stations and returns each visit's cluster. If vectors repeat, fewer than `k`
/// clusters may be non-empty.
///
/// ```
/// use egomap_eval::kmeans_baseline;
/// let v = vec![vec![0.0, 0.1], vec![0.1, 0.0], vec![5.0, 5.1], vec![5.1, 5.0]];
/// let labels = kmeans_baseline(&v, 2, 7).unwrap();
/// assert_eq!(labels[0], labels[1]);
/// assert_ne!(labels[0], labels[2]);
/// ```
pub fn kmeans_baseline(visit_vectors: &[Vec<f64>], k: usize, seed: u64) -> Result<Vec<usize>> {
    let p = KMeansParams {
        k,
        seed,
        ..KMeansParams::default()
    };
    Ok(kmeans(visit_vectors, &p)?.labels)
}

/// k-means (Lloyd) with greedy k-means++ seeding, `n_init` restarts, reproducible for a
/// seed. All vectors must have the same length.
pub fn kmeans(vectors: &[Vec<f64>], params: &KMeansParams) -> Result<KMeansResult> {
    params.validate(vectors.len())?;
    let dim = vectors[0].len();
    if let Some((i, v)) = vectors.iter().enumerate().find(|(_, v)| v.len() != dim) {
        return Err(Error::Invalid {
            name: "visit vectors",
            message: format!("vector {i} has length {}, vector 0 has {dim}", v.len()),
        });
    }
    if vectors.iter().flatten().any(|x| !x.is_finite()) {
        return Err(Error::Invalid {
            name: "visit vectors",
            message: "non-finite value".into(),
        });
    }
    let threshold = params.tol * mean_variance(vectors, dim);
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut best: Option<KMeansResult> = None;
    for _ in 0..params.n_init {
        let init = kmeans_plus_plus(vectors, params.k, &mut rng);
        let r = lloyd(vectors, init, params.max_iter, threshold);
        if best.as_ref().is_none_or(|b| r.inertia < b.inertia) {
            best = Some(r);
        }
    }
    best.ok_or(Error::Invalid {
        name: "n_init",
        message: "no run".into(),
    })
}

fn sq_dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

fn mean_variance(v: &[Vec<f64>], dim: usize) -> f64 {
    let n = v.len() as f64;
    let mut total = 0.0;
    for d in 0..dim {
        let mean = v.iter().map(|x| x[d]).sum::<f64>() / n;
        total += v.iter().map(|x| (x[d] - mean).powi(2)).sum::<f64>() / n;
    }
    if dim == 0 {
        0.0
    } else {
        total / dim as f64
    }
}

/// Draws an index with probability proportional to `w` (uniformly if all are zero).
fn sample_weighted(w: &[f64], rng: &mut ChaCha8Rng) -> usize {
    let total: f64 = w.iter().sum();
    if total <= 0.0 {
        return rng.random_range(0..w.len());
    }
    let mut u = rng.random::<f64>() * total;
    for (i, &x) in w.iter().enumerate() {
        if u < x {
            return i;
        }
        u -= x;
    }
    w.len() - 1
}

/// Greedy k-means++ (Arthur & Vassilvitskii 2007; scikit-learn's 2 + ln k local trials).
fn kmeans_plus_plus(v: &[Vec<f64>], k: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let first = rng.random_range(0..v.len());
    let mut centres = vec![v[first].clone()];
    let mut closest: Vec<f64> = v.iter().map(|x| sq_dist(x, &v[first])).collect();
    let trials = 2 + (k as f64).ln() as usize;
    while centres.len() < k {
        let mut best: Option<(f64, usize, Vec<f64>)> = None;
        for _ in 0..trials {
            let c = sample_weighted(&closest, rng);
            let d: Vec<f64> = v
                .iter()
                .zip(&closest)
                .map(|(x, &m)| sq_dist(x, &v[c]).min(m))
                .collect();
            let pot: f64 = d.iter().sum();
            if best.as_ref().is_none_or(|b| pot < b.0) {
                best = Some((pot, c, d));
            }
        }
        if let Some((_, c, d)) = best {
            centres.push(v[c].clone());
            closest = d;
        }
    }
    centres
}

fn assign(v: &[Vec<f64>], centres: &[Vec<f64>], labels: &mut [usize], dist: &mut [f64]) {
    for (i, x) in v.iter().enumerate() {
        let (mut bj, mut bd) = (0, f64::INFINITY);
        for (j, c) in centres.iter().enumerate() {
            let d = sq_dist(x, c);
            if d < bd {
                bj = j;
                bd = d;
            }
        }
        labels[i] = bj;
        dist[i] = bd;
    }
}

fn lloyd(
    v: &[Vec<f64>],
    mut centres: Vec<Vec<f64>>,
    max_iter: usize,
    threshold: f64,
) -> KMeansResult {
    let (n, k, dim) = (v.len(), centres.len(), v[0].len());
    let mut labels = vec![0usize; n];
    let mut dist = vec![0f64; n];
    let mut iterations = 0;
    for _ in 0..max_iter {
        iterations += 1;
        assign(v, &centres, &mut labels, &mut dist);
        let mut sums = vec![vec![0f64; dim]; k];
        let mut counts = vec![0usize; k];
        for (x, &l) in v.iter().zip(&labels) {
            counts[l] += 1;
            for (s, a) in sums[l].iter_mut().zip(x) {
                *s += a;
            }
        }
        // An empty cluster takes the point farthest from its centroid, so k stays k.
        for j in 0..k {
            if counts[j] == 0 {
                let far = (0..n)
                    .filter(|&i| counts[labels[i]] > 1)
                    .max_by(|&a, &b| dist[a].total_cmp(&dist[b]));
                if let Some(i) = far {
                    let old = labels[i];
                    counts[old] -= 1;
                    for (s, a) in sums[old].iter_mut().zip(&v[i]) {
                        *s -= a;
                    }
                    labels[i] = j;
                    dist[i] = 0.0;
                    counts[j] = 1;
                    sums[j] = v[i].clone();
                }
            }
        }
        let mut shift = 0.0;
        for j in 0..k {
            if counts[j] == 0 {
                continue;
            }
            let new: Vec<f64> = sums[j].iter().map(|s| s / counts[j] as f64).collect();
            shift += sq_dist(&new, &centres[j]);
            centres[j] = new;
        }
        if shift <= threshold {
            break;
        }
    }
    assign(v, &centres, &mut labels, &mut dist);
    KMeansResult {
        labels,
        centroids: centres,
        inertia: dist.iter().sum(),
        iterations,
    }
}

/// Turns one label per visit (a k-means clustering, say) into predicted visits for
/// [`evaluate`](crate::evaluate): visit i gets station `labels[i]`.
pub fn predicted_from_labels(
    visits: &[Segment],
    labels: &[usize],
) -> Result<Vec<crate::PredictedVisit>> {
    if visits.len() != labels.len() {
        return Err(Error::LengthMismatch {
            left: visits.len(),
            right: labels.len(),
        });
    }
    Ok(visits
        .iter()
        .zip(labels)
        .map(|(v, l)| crate::PredictedVisit {
            video: None,
            start_frame: v.start_frame,
            end_frame: v.end_frame,
            station: l.to_string(),
        })
        .collect())
}

/// Per-visit mean feature vectors: the mean over a visit's frames of the binary
/// bag-of-words vector z_t (length `vocab_size`), the paper's baseline representation.
/// Frames outside every visit are skipped. Returns the vectors and each visit's frame
/// count; a visit with no processed frame gets the zero vector and count 0.
pub fn visit_mean_vectors<'a>(
    frames: impl IntoIterator<Item = &'a FrameObservation>,
    visits: &[Segment],
    vocab_size: usize,
) -> Result<(Vec<Vec<f64>>, Vec<usize>)> {
    let mut order: Vec<usize> = (0..visits.len()).collect();
    order.sort_by_key(|&i| visits[i].start_frame);
    let starts: Vec<u64> = order.iter().map(|&i| visits[i].start_frame).collect();
    let mut sums = vec![vec![0f64; vocab_size]; visits.len()];
    let mut counts = vec![0usize; visits.len()];
    for f in frames {
        // The last visit starting at or before this frame, if it still covers it.
        let pos = starts.partition_point(|&s| s <= f.frame_index);
        if pos == 0 {
            continue;
        }
        let vi = order[pos - 1];
        if f.frame_index > visits[vi].end_frame {
            continue;
        }
        for &w in &f.words {
            let slot = sums[vi].get_mut(w as usize).ok_or_else(|| Error::Invalid {
                name: "frame words",
                message: format!(
                    "frame {}: word {w} >= vocabulary size {vocab_size}",
                    f.frame_index
                ),
            })?;
            *slot += 1.0;
        }
        counts[vi] += 1;
    }
    for (s, &c) in sums.iter_mut().zip(&counts) {
        if c > 0 {
            s.iter_mut().for_each(|x| *x /= c as f64);
        }
    }
    Ok((sums, counts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use egomap_format::SegmentKind;

    fn blobs(
        seed: u64,
        per: usize,
        centres: &[[f64; 3]],
        spread: f64,
    ) -> (Vec<Vec<f64>>, Vec<usize>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut v = Vec::new();
        let mut truth = Vec::new();
        for (c, centre) in centres.iter().enumerate() {
            for _ in 0..per {
                v.push(
                    centre
                        .iter()
                        .map(|x| x + spread * (rng.random::<f64>() - 0.5))
                        .collect(),
                );
                truth.push(c);
            }
        }
        (v, truth)
    }

    #[test]
    fn recovers_separated_blobs() {
        let centres = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [0.0, 4.0, 0.0],
            [0.0, 0.0, 4.0],
        ];
        let (v, truth) = blobs(1, 25, &centres, 1.0);
        let labels = kmeans_baseline(&v, 4, 3).unwrap();
        let s = crate::Scores::from_labels(&truth, &labels).unwrap();
        assert!((s.ami.max - 1.0).abs() < 1e-12, "AMI {}", s.ami.max);
    }

    #[test]
    fn seeded_and_reproducible() {
        let centres = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let (v, _) = blobs(2, 30, &centres, 1.5);
        let p = KMeansParams {
            k: 3,
            seed: 9,
            n_init: 3,
            ..Default::default()
        };
        let a = kmeans(&v, &p).unwrap();
        let b = kmeans(&v, &p).unwrap();
        assert_eq!(a, b);
        // Inertia equals the sum of squared distances to the assigned centroids.
        let inertia: f64 = v
            .iter()
            .zip(&a.labels)
            .map(|(x, &l)| sq_dist(x, &a.centroids[l]))
            .sum();
        assert!((inertia - a.inertia).abs() < 1e-9);
        // More restarts never end worse than one of them.
        let one = kmeans(
            &v,
            &KMeansParams {
                n_init: 1,
                ..p.clone()
            },
        )
        .unwrap();
        assert!(a.inertia <= one.inertia + 1e-12);
    }

    #[test]
    fn k_equals_n_and_errors() {
        let v = vec![vec![0.0], vec![1.0], vec![3.0]];
        let labels = kmeans_baseline(&v, 3, 0).unwrap();
        let mut l = labels.clone();
        l.sort();
        assert_eq!(l, [0, 1, 2]);
        assert!(kmeans_baseline(&v, 4, 0).is_err());
        assert!(kmeans_baseline(&v, 0, 0).is_err());
        assert!(kmeans_baseline(&[vec![0.0], vec![1.0, 2.0]], 1, 0).is_err());
        assert!(kmeans_baseline(&[vec![f64::NAN]], 1, 0).is_err());
        // Repeated vectors: k clusters requested, all points still labelled in range.
        let same = vec![vec![1.0, 1.0]; 5];
        assert!(kmeans_baseline(&same, 3, 1).unwrap().iter().all(|&l| l < 3));
    }

    #[test]
    fn mean_vectors_average_binary_words() {
        let frame = |i: u64, words: Vec<u32>| FrameObservation {
            frame_index: i,
            timestamp: i as f64 / 25.0,
            words,
            counts: None,
            features: 0,
        };
        let frames = vec![
            frame(0, vec![0, 1]),
            frame(1, vec![1]),
            frame(2, vec![2]), // in the transition
            frame(5, vec![0, 3]),
            frame(6, vec![3]),
        ];
        let seg = |s, e| Segment {
            start_frame: s,
            end_frame: e,
            kind: SegmentKind::Visit,
            label: None,
        };
        // Visits given out of order; the third has no frame.
        let visits = vec![seg(5, 6), seg(0, 1), seg(10, 12)];
        let (v, c) = visit_mean_vectors(&frames, &visits, 4).unwrap();
        assert_eq!(c, [2, 2, 0]);
        assert_eq!(v[0], [0.5, 0.0, 0.0, 1.0]);
        assert_eq!(v[1], [0.5, 1.0, 0.0, 0.0]);
        assert_eq!(v[2], [0.0; 4]);
        assert!(visit_mean_vectors(&frames, &visits, 3).is_err());
        let p = predicted_from_labels(&visits, &[4, 0, 4]).unwrap();
        assert_eq!(
            (p[0].start_frame, p[0].end_frame, p[0].station.as_str()),
            (5, 6, "4")
        );
        assert!(predicted_from_labels(&visits, &[1]).is_err());
    }

    #[test]
    fn baseline_end_to_end_scores_against_truth() {
        // Three stations, visits of noisy word sets: k-means at k = 3 recovers them.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let vocab = 60;
        let mut frames = Vec::new();
        let mut visits = Vec::new();
        let mut truth = Vec::new();
        for v in 0..18u64 {
            let station = (v * 7 % 3) as u32;
            let start = v * 50;
            for f in start..start + 30 {
                let words: Vec<u32> = (0..vocab as u32)
                    .filter(|w| {
                        let own = w / 20 == station;
                        rng.random::<f64>() < if own { 0.6 } else { 0.05 }
                    })
                    .collect();
                frames.push(FrameObservation {
                    frame_index: f,
                    timestamp: 0.0,
                    words,
                    counts: None,
                    features: 0,
                });
            }
            visits.push(Segment {
                start_frame: start,
                end_frame: start + 29,
                kind: SegmentKind::Visit,
                label: None,
            });
            truth.push(Segment {
                start_frame: start,
                end_frame: start + 29,
                kind: SegmentKind::Visit,
                label: Some(format!("s{station}")),
            });
        }
        let (vectors, counts) = visit_mean_vectors(&frames, &visits, vocab).unwrap();
        assert!(counts.iter().all(|&c| c == 30));
        let labels = kmeans_baseline(&vectors, 3, 42).unwrap();
        let report =
            crate::evaluate(&predicted_from_labels(&visits, &labels).unwrap(), &truth).unwrap();
        assert!((report.ami() - 1.0).abs() < 1e-12, "AMI {}", report.ami());
        // k = 1 puts everything in one station: AMI 0.
        let one = kmeans_baseline(&vectors, 1, 42).unwrap();
        let r1 = crate::evaluate(&predicted_from_labels(&visits, &one).unwrap(), &truth).unwrap();
        assert_eq!(r1.ami(), 0.0);
    }
}
