//! k-means and nearest-word benches (criterion).
//!
//! - `lloyd_iteration/200000x128_k1000`: one Lloyd iteration (assignment, update, repair)
//!   of 200,000 × 128 points to k = 1,000, from fixed centroids.
//! - `assign/1000x128_k10000`: exact nearest word of 1,000 × 128 queries among 10,000
//!   words.
//!
//! Data: if `EGOMAP_VOCAB_BENCH_DATA` names a raw little-endian f32 file of at least
//! 200,000 × 128 values (as `tools/scripts/kmeans_compare.py` writes under
//! `.cache/vocab-bench/`; relative to the workspace root), the bench uses it; otherwise it generates seeded
//! descriptor-like data (non-negative, unit length, clustered). The faiss comparison itself
//! is in the scripts; this bench tracks our own figures. Threads: `RAYON_NUM_THREADS`.

use std::hint::black_box;
use std::ops::ControlFlow;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use egomap_vocab::{kmeans_from, KMeansParams, NearestIndex};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DIM: usize = 128;

fn descriptor_like(n: usize, clusters: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let centres: Vec<f32> = (0..clusters * DIM)
        .map(|_| {
            let u: f32 = rng.random_range(0.0..1.0);
            u * u * u
        })
        .collect();
    let mut out = Vec::with_capacity(n * DIM);
    for _ in 0..n {
        let c = rng.random_range(0..clusters);
        let v: Vec<f32> = (0..DIM)
            .map(|d| {
                let noise: f32 = (0..3).map(|_| rng.random_range(-0.05f32..0.05)).sum();
                (centres[c * DIM + d] + noise).max(0.0)
            })
            .collect();
        let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
        out.extend(v.iter().map(|x| x / norm));
    }
    out
}

fn data(n: usize) -> Vec<f32> {
    if let Ok(path) = std::env::var("EGOMAP_VOCAB_BENCH_DATA") {
        // Relative paths are taken from the workspace root (benches run in the crate dir).
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .join(path)
            .display()
            .to_string();
        let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        assert!(
            bytes.len() >= n * DIM * 4,
            "{path}: fewer than {n} × {DIM} f32 values"
        );
        return bytes[..n * DIM * 4]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
    }
    descriptor_like(n, 3000, 42)
}

fn lloyd(c: &mut Criterion) {
    let (n, k) = (200_000, 1000);
    let x = data(n);
    // Every 200th point as the starting centroids: a fixed, spread-out start.
    let init: Vec<f32> = (0..k)
        .flat_map(|j| x[j * 200 * DIM..(j * 200 + 1) * DIM].iter().copied())
        .collect();
    let p = KMeansParams {
        k,
        max_iter: 1,
        tol: 0.0,
        ..KMeansParams::default()
    };
    let mut g = c.benchmark_group("lloyd_iteration");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function(BenchmarkId::from_parameter("200000x128_k1000"), |b| {
        b.iter(|| {
            black_box(kmeans_from(&x, DIM, &init, &p, &mut |_| ControlFlow::Continue(())).unwrap())
        })
    });
    g.finish();
}

fn assign(c: &mut Criterion) {
    let words = descriptor_like(10_000, 3000, 1);
    let queries = descriptor_like(1000, 3000, 2);
    let index = NearestIndex::new(&words, 10_000, DIM).unwrap();
    let mut g = c.benchmark_group("assign");
    g.throughput(Throughput::Elements(1000));
    g.bench_function(BenchmarkId::from_parameter("1000x128_k10000"), |b| {
        b.iter(|| black_box(index.assign(black_box(&queries), 1000).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, assign, lloyd);
criterion_main!(benches);
