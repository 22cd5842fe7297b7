//! Seeded Lloyd k-means with GEMM-shaped exact assignment.

use std::ops::ControlFlow;
use std::time::Instant;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::init::{kmeans_parallel, kmeans_plus_plus, random_points};
use crate::nearest::{check_matrix, NearestIndex};
use crate::rng::{Rng, STREAM_INIT, STREAM_REPAIR, STREAM_SUBSAMPLE};

/// Relative perturbation of a split centroid (faiss `Clustering.cpp`, `EPS = 1 / 1024`).
const SPLIT_EPS: f32 = 1.0 / 1024.0;

/// How the initial centroids are chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Init {
    /// k distinct training points, uniformly at random (what faiss does).
    Random,
    /// k-means++ (Arthur & Vassilvitskii 2007): one centre at a time, each drawn with
    /// probability ∝ D², the squared distance to the nearest centre so far. k passes over
    /// the data: fine for small problems, slow for k in the thousands.
    KMeansPlusPlus,
    /// k-means|| (Bahmani et al. 2012, "Scalable k-means++"): `rounds` GEMM-shaped passes
    /// each oversampling about `oversampling · k` candidates ∝ D², then weighted k-means++
    /// on the candidates.
    KMeansParallel {
        /// Sampling rounds (Apache Spark MLlib's default `initSteps = 2`).
        rounds: u32,
        /// Candidates per round as a multiple of k (Spark and Bahmani et al.: ℓ = 2k).
        oversampling: f64,
    },
}

impl Default for Init {
    /// k-means|| with Spark MLlib's defaults: 2 rounds, ℓ = 2k.
    fn default() -> Self {
        Init::KMeansParallel {
            rounds: 2,
            oversampling: 2.0,
        }
    }
}

/// k-means parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct KMeansParams {
    /// Number of clusters (words). Default 10,000: the paper's vocabulary size (SPEC §3).
    pub k: usize,
    /// Cap on Lloyd iterations. Default 25: faiss's `ClusteringParameters::niter`.
    pub max_iter: u32,
    /// Stop when the relative inertia decrease of an iteration, (prev − cur) / prev, is at
    /// most this. Default 1e-4 (our choice, the magnitude scikit-learn and Spark use for
    /// their tolerances). 0 disables the test: every one of `max_iter` iterations runs, as
    /// in faiss.
    pub tol: f64,
    /// Train on at most `max_points_per_centroid · k` points, a seeded uniform subsample
    /// when there are more. Default 256: faiss's `max_points_per_centroid`. 0 = no cap.
    pub max_points_per_centroid: usize,
    /// Seed of every random choice (subsample, initialisation, empty-cluster repair).
    /// Default 42 (the workspace convention, as linfa).
    pub seed: u64,
    /// Initialisation. Default [`Init::default`] (k-means||, 2 rounds, ℓ = 2k).
    pub init: Init,
}

impl Default for KMeansParams {
    fn default() -> Self {
        KMeansParams {
            k: 10_000,
            max_iter: 25,
            tol: 1e-4,
            max_points_per_centroid: 256,
            seed: 42,
            init: Init::default(),
        }
    }
}

impl KMeansParams {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<()> {
        if self.k == 0 {
            return Err(Error::ZeroK);
        }
        if self.k > u32::MAX as usize {
            return Err(Error::InvalidParam {
                name: "k",
                reason: format!("{} does not fit u32 word ids", self.k),
            });
        }
        if self.max_iter == 0 {
            return Err(Error::InvalidParam {
                name: "max_iter",
                reason: "must be at least 1".into(),
            });
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return Err(Error::InvalidParam {
                name: "tol",
                reason: format!("{} is not a finite value ≥ 0", self.tol),
            });
        }
        if let Init::KMeansParallel {
            rounds,
            oversampling,
        } = self.init
        {
            if rounds == 0 {
                return Err(Error::InvalidParam {
                    name: "init.rounds",
                    reason: "k-means|| needs at least 1 round".into(),
                });
            }
            if !(oversampling.is_finite() && oversampling > 0.0) {
                return Err(Error::InvalidParam {
                    name: "init.oversampling",
                    reason: format!("{oversampling} is not a finite value > 0"),
                });
            }
        }
        Ok(())
    }
}

/// What the progress callback hears after each complete Lloyd iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationReport {
    /// 1-based number of the iteration just completed.
    pub iteration: u32,
    /// The iteration cap.
    pub max_iter: u32,
    /// Inertia of this iteration's assignment: Σ‖x − c‖² over the training points, to the
    /// centroids the iteration started from (as faiss's `obj`).
    pub inertia: f64,
    /// (previous − current) / previous inertia; None on the first iteration.
    pub relative_change: Option<f64>,
    /// Empty clusters repaired (split from a large one) after this iteration's update.
    pub empty_clusters_repaired: usize,
    /// Seconds this iteration took.
    pub seconds: f64,
    /// Points the iterations run on (after subsampling).
    pub points: usize,
}

/// The outcome of [`kmeans`].
#[derive(Clone, Debug, PartialEq)]
pub struct KMeansResult {
    /// Centroids, row-major, `k * dim` values: the update after the last iteration.
    pub centroids: Vec<f32>,
    /// Number of clusters.
    pub k: usize,
    /// Dimension.
    pub dim: usize,
    /// Lloyd iterations completed.
    pub iterations: u32,
    /// The last iteration's inertia (`inertia_history.last()`).
    pub inertia: f64,
    /// Inertia of each iteration, see [`IterationReport::inertia`].
    pub inertia_history: Vec<f64>,
    /// Training points after subsampling.
    pub points_used: usize,
    /// Stopped because the relative inertia change fell to `tol`.
    pub converged: bool,
    /// Stopped because the progress callback asked to.
    pub interrupted: bool,
    /// Empty clusters repaired over all iterations.
    pub empty_clusters_repaired: usize,
    /// Seconds spent in initialisation (subsampling included).
    pub init_seconds: f64,
}

/// Clusters `data` (row-major, `dim` values per point, all finite) into `p.k` clusters.
///
/// Subsamples to `p.max_points_per_centroid · k` points, initialises with `p.init`, then
/// runs Lloyd iterations: exact assignment ([`NearestIndex`]), centroid update (f64 means),
/// empty-cluster repair (faiss's split of a cluster drawn ∝ its size − 1, with a symmetric
/// ±1/1024 perturbation). `progress` hears each completed iteration and may return
/// `ControlFlow::Break(())` to stop: the result then holds that iteration's update.
///
/// Every random choice comes from `p.seed` and no reduction depends on how rayon splits
/// work, so the same seed and data give bit-identical centroids on any thread count.
///
/// ```
/// use egomap_vocab::{kmeans, Init, KMeansParams};
/// use std::ops::ControlFlow;
/// // Two 1-d clumps around 0 and 10.
/// let data = [0.0f32, 0.5, 1.0, 9.0, 9.5, 10.0];
/// let p = KMeansParams { k: 2, init: Init::KMeansPlusPlus, ..KMeansParams::default() };
/// let r = kmeans(&data, 1, &p, &mut |_| ControlFlow::Continue(())).unwrap();
/// let mut c = r.centroids.clone();
/// c.sort_by(f32::total_cmp);
/// assert_eq!(c, vec![0.5, 9.5]);
/// assert!((r.inertia - 1.0).abs() < 1e-9);
/// ```
pub fn kmeans(
    data: &[f32],
    dim: usize,
    p: &KMeansParams,
    progress: &mut dyn FnMut(IterationReport) -> ControlFlow<()>,
) -> Result<KMeansResult> {
    p.validate()?;
    let n = check_matrix("data", data, None, dim)?;
    if n < p.k {
        return Err(Error::TooFewPoints { points: n, k: p.k });
    }
    let t0 = Instant::now();
    let train = subsample(data, dim, p)?;
    let train: &[f32] = train.as_deref().unwrap_or(data);
    let mut rng = Rng::new(p.seed, STREAM_INIT);
    let init = match p.init {
        Init::Random => random_points(train, dim, p.k, &mut rng),
        Init::KMeansPlusPlus => kmeans_plus_plus(train, dim, None, p.k, &mut rng),
        Init::KMeansParallel {
            rounds,
            oversampling,
        } => kmeans_parallel(train, dim, p.k, rounds, oversampling, p.seed, &mut rng)?,
    };
    let init_seconds = t0.elapsed().as_secs_f64();
    lloyd(train, dim, init, p, init_seconds, progress)
}

/// As [`kmeans`] but starting from the given centroids (`p.k × dim`, row-major) instead of
/// `p.init`: resumes a run, or compares against another implementation from the same start.
/// `data` is still subsampled as in [`kmeans`].
pub fn kmeans_from(
    data: &[f32],
    dim: usize,
    initial: &[f32],
    p: &KMeansParams,
    progress: &mut dyn FnMut(IterationReport) -> ControlFlow<()>,
) -> Result<KMeansResult> {
    p.validate()?;
    let n = check_matrix("data", data, None, dim)?;
    check_matrix("initial centroids", initial, Some(p.k), dim)?;
    if n < p.k {
        return Err(Error::TooFewPoints { points: n, k: p.k });
    }
    let t0 = Instant::now();
    let train = subsample(data, dim, p)?;
    let train: &[f32] = train.as_deref().unwrap_or(data);
    let init_seconds = t0.elapsed().as_secs_f64();
    lloyd(train, dim, initial.to_vec(), p, init_seconds, progress)
}

/// The seeded subsample (ascending original order), or None when all points are used.
fn subsample(data: &[f32], dim: usize, p: &KMeansParams) -> Result<Option<Vec<f32>>> {
    let n = data.len() / dim;
    let cap = p.max_points_per_centroid.saturating_mul(p.k);
    if p.max_points_per_centroid == 0 || n <= cap {
        return Ok(None);
    }
    let mut rng = Rng::new(p.seed, STREAM_SUBSAMPLE);
    let mut out = Vec::with_capacity(cap * dim);
    for i in rng.sample_indices(n, cap) {
        out.extend_from_slice(&data[i * dim..(i + 1) * dim]);
    }
    Ok(Some(out))
}

fn lloyd(
    data: &[f32],
    dim: usize,
    mut centroids: Vec<f32>,
    p: &KMeansParams,
    init_seconds: f64,
    progress: &mut dyn FnMut(IterationReport) -> ControlFlow<()>,
) -> Result<KMeansResult> {
    let n = data.len() / dim;
    let k = p.k;
    let mut labels = vec![0u32; n];
    let mut dists = vec![0f64; n];
    let mut history = Vec::with_capacity(p.max_iter as usize);
    let mut rng = Rng::new(p.seed, STREAM_REPAIR);
    let mut converged = false;
    let mut interrupted = false;
    let mut repaired_total = 0;
    for it in 1..=p.max_iter {
        let t = Instant::now();
        let index = NearestIndex::new(&centroids, k, dim)?;
        index.assign_into(data, n, &mut labels, &mut dists)?;
        // Sequential f64 sum: cheap next to the assignment, and order-fixed.
        let inertia: f64 = dists.iter().sum();
        let mut counts = update_centroids(data, dim, &labels, &mut centroids, k);
        let repaired = split_empty_clusters(&mut centroids, dim, &mut counts, n, &mut rng);
        repaired_total += repaired;
        let relative_change = history.last().map(|&prev: &f64| {
            if prev > 0.0 {
                (prev - inertia) / prev
            } else {
                0.0
            }
        });
        history.push(inertia);
        let report = IterationReport {
            iteration: it,
            max_iter: p.max_iter,
            inertia,
            relative_change,
            empty_clusters_repaired: repaired,
            seconds: t.elapsed().as_secs_f64(),
            points: n,
        };
        if progress(report).is_break() {
            interrupted = true;
            break;
        }
        if p.tol > 0.0 && relative_change.is_some_and(|r| r <= p.tol) {
            converged = true;
            break;
        }
    }
    Ok(KMeansResult {
        centroids,
        k,
        dim,
        iterations: history.len() as u32,
        inertia: history.last().copied().unwrap_or(f64::NAN),
        inertia_history: history,
        points_used: n,
        converged,
        interrupted,
        empty_clusters_repaired: repaired_total,
        init_seconds,
    })
}

/// Sets each non-empty cluster's centroid to the f64 mean of its points, summed in point
/// order (a counting sort groups them, so clusters are updated in parallel without
/// per-thread partial sums). Empty clusters keep their centroid. Returns the sizes.
pub(crate) fn update_centroids(
    data: &[f32],
    dim: usize,
    labels: &[u32],
    centroids: &mut [f32],
    k: usize,
) -> Vec<usize> {
    let mut counts = vec![0usize; k];
    for &l in labels {
        counts[l as usize] += 1;
    }
    let mut start = vec![0usize; k + 1];
    for j in 0..k {
        start[j + 1] = start[j] + counts[j];
    }
    let mut fill = start.clone();
    let mut order = vec![0u32; labels.len()];
    for (i, &l) in labels.iter().enumerate() {
        order[fill[l as usize]] = i as u32;
        fill[l as usize] += 1;
    }
    centroids.par_chunks_mut(dim).enumerate().for_each_init(
        || vec![0f64; dim],
        |acc, (j, c)| {
            let members = &order[start[j]..start[j + 1]];
            if members.is_empty() {
                return;
            }
            acc.fill(0.0);
            for &i in members {
                let x = &data[i as usize * dim..(i as usize + 1) * dim];
                for (a, v) in acc.iter_mut().zip(x) {
                    *a += f64::from(*v);
                }
            }
            let inv = 1.0 / members.len() as f64;
            for (cv, a) in c.iter_mut().zip(acc.iter()) {
                *cv = (*a * inv) as f32;
            }
        },
    );
    counts
}

/// faiss's empty-cluster repair: each empty cluster takes a copy of a cluster drawn with
/// probability ∝ (size − 1), the two are pushed apart by a symmetric relative perturbation
/// of ±1/1024 (alternating sign by dimension; components equal to zero move by 1/1024 of
/// the centroid's mean magnitude so copies never coincide), and the donor's count is split
/// evenly. Returns the number of clusters repaired.
pub(crate) fn split_empty_clusters(
    centroids: &mut [f32],
    dim: usize,
    counts: &mut [usize],
    n: usize,
    rng: &mut Rng,
) -> usize {
    let k = counts.len();
    let mut repaired = 0;
    for ci in 0..k {
        if counts[ci] != 0 {
            continue;
        }
        let total: u64 = counts.iter().map(|&c| c.saturating_sub(1) as u64).sum();
        if total == 0 {
            // Every cluster has at most one point: nothing can be split (n ≤ k distinct).
            break;
        }
        let mut r = rng.below(total);
        let mut cj = 0;
        for (j, &c) in counts.iter().enumerate() {
            let w = c.saturating_sub(1) as u64;
            if r < w {
                cj = j;
                break;
            }
            r -= w;
        }
        let (src, dst) = (cj * dim, ci * dim);
        let donor: Vec<f32> = centroids[src..src + dim].to_vec();
        let mean_abs = donor.iter().map(|v| v.abs()).sum::<f32>() / dim as f32;
        let floor = if mean_abs > 0.0 { mean_abs } else { 1.0 };
        for (d, &v) in donor.iter().enumerate() {
            let sign = if d % 2 == 0 { 1.0 } else { -1.0 };
            let delta = if v != 0.0 { v.abs() } else { floor } * SPLIT_EPS * sign;
            centroids[dst + d] = v + delta;
            centroids[src + d] = v - delta;
        }
        counts[ci] = counts[cj] / 2;
        counts[cj] -= counts[ci];
        repaired += 1;
    }
    debug_assert!(counts.iter().sum::<usize>() == n);
    repaired
}
