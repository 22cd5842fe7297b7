//! The likelihood kernel: one frame against V views, D = 10,000 words, sparse kernel (f64 and
//! f32 weights) against the dense reference, plus the memory bandwidth it is bounded by and
//! the cost of a view update and a view creation.
//!
//! `cargo bench -p egomap-map --bench likelihood` (set `EGOMAP_BENCH_QUICK=1` to skip the
//! 10,000-view tables, which need 1.2 GB).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use egomap_map::{dense_log_likelihood, Detector, LikelihoodTable, WeightStorage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const D: usize = 10_000;
const DET: Detector = Detector {
    p_detect: 0.68,
    p_reject: 0.68,
};

fn view(rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..D).map(|_| rng.random_range(0.0..0.3)).collect()
}

fn words(rng: &mut ChaCha8Rng, n: usize) -> Vec<u32> {
    let mut all: Vec<u32> = (0..D as u32).collect();
    for i in 0..n {
        let j = rng.random_range(i..D);
        all.swap(i, j);
    }
    let mut w = all[..n].to_vec();
    w.sort_unstable();
    w
}

/// Dense with precomputed log tables (view-major): the strongest dense baseline, no logs
/// per call, but still D terms per view.
struct DenseTables {
    l0: Vec<f64>,
    l1: Vec<f64>,
    n: usize,
}

impl DenseTables {
    fn new(views: &[Vec<f64>]) -> DenseTables {
        let mut l0 = Vec::with_capacity(views.len() * D);
        let mut l1 = Vec::with_capacity(views.len() * D);
        for v in views {
            l0.extend(v.iter().map(|&x| DET.q0(x).ln()));
            l1.extend(v.iter().map(|&x| DET.q1(x).ln()));
        }
        DenseTables {
            l0,
            l1,
            n: views.len(),
        }
    }

    fn eval(&self, present: &[bool], out: &mut Vec<f64>) {
        out.clear();
        for v in 0..self.n {
            let (a, b) = (&self.l0[v * D..(v + 1) * D], &self.l1[v * D..(v + 1) * D]);
            let mut s = 0.0;
            for d in 0..D {
                s += if present[d] { b[d] } else { a[d] };
            }
            out.push(s);
        }
    }
}

fn bench_likelihood(c: &mut Criterion) {
    let quick = std::env::var_os("EGOMAP_BENCH_QUICK").is_some();
    let mut g = c.benchmark_group("likelihood");
    g.sample_size(20);
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let view_counts: &[usize] = if quick {
        &[10, 100, 1000]
    } else {
        &[10, 100, 1000, 10_000]
    };
    for &nv in view_counts {
        let keep_views = nv <= 1000;
        let mut views = Vec::new();
        let mut t64 = LikelihoodTable::with_capacity(D, WeightStorage::F64, nv);
        let mut t32 = LikelihoodTable::with_capacity(D, WeightStorage::F32, nv);
        for _ in 0..nv {
            let v = view(&mut rng);
            t64.insert(&DET, &v);
            t32.insert(&DET, &v);
            if keep_views {
                views.push(v);
            }
        }
        let dense = keep_views.then(|| DenseTables::new(&views));
        for &nw in &[100usize, 500, 2000] {
            let w = words(&mut rng, nw);
            let mut out = Vec::with_capacity(nv);
            // Exactness check on the way (f64 equals dense within 1e-9 relative).
            if keep_views {
                t64.log_likelihoods(&w, &mut out).unwrap();
                for (v, &got) in views.iter().zip(&out) {
                    let want = dense_log_likelihood(&DET, v, &w);
                    assert!(((got - want) / want).abs() < 1e-9);
                }
            }
            let id = format!("{nv}views/{nw}words");
            g.throughput(Throughput::Bytes(t64.bytes_per_frame(nw) as u64));
            g.bench_function(BenchmarkId::new("sparse_f64", &id), |b| {
                b.iter(|| t64.log_likelihoods(black_box(&w), &mut out).unwrap())
            });
            g.throughput(Throughput::Bytes(t32.bytes_per_frame(nw) as u64));
            g.bench_function(BenchmarkId::new("sparse_f32", &id), |b| {
                b.iter(|| t32.log_likelihoods(black_box(&w), &mut out).unwrap())
            });
            if let Some(dense) = &dense {
                let mut present = vec![false; D];
                for &x in &w {
                    present[x as usize] = true;
                }
                g.throughput(Throughput::Elements(nv as u64));
                g.bench_function(BenchmarkId::new("dense_tables", &id), |b| {
                    b.iter(|| dense.eval(black_box(&present), &mut out))
                });
                // The reference as the authors' code computes it: D logs per view per frame.
                // Only at 500 words (the count does not change its cost) and ≤ 1000 views.
                if nw == 500 {
                    g.bench_function(BenchmarkId::new("dense_logs", &id), |b| {
                        b.iter(|| {
                            out.clear();
                            out.extend(
                                views
                                    .iter()
                                    .map(|v| dense_log_likelihood(&DET, v, black_box(&w))),
                            );
                        })
                    });
                }
            }
        }
    }
    g.finish();
}

/// Read bandwidth of one core: a streaming sum over 1 GiB (well beyond the caches the
/// 10,000-view table also overflows).
fn bench_bandwidth(c: &mut Criterion) {
    let mut g = c.benchmark_group("bandwidth");
    g.sample_size(10);
    let n = (1usize << 30) / 8;
    let buf: Vec<u64> = (0..n as u64).collect();
    g.throughput(Throughput::Bytes((n * 8) as u64));
    g.bench_function("read_1GiB", |b| {
        b.iter(|| {
            let mut acc = [0u64; 8];
            for c in black_box(&buf).chunks_exact(8) {
                for k in 0..8 {
                    acc[k] = acc[k].wrapping_add(c[k]);
                }
            }
            acc.iter().fold(0u64, |a, &x| a.wrapping_add(x))
        })
    });
    g.finish();
}

/// A view update rewrites one column (eq 12 then D weights, strided); a view creation
/// inserts one (amortised growth). Measured in a 1,000-view and a 10,000-view table.
fn bench_learning(c: &mut Criterion) {
    let quick = std::env::var_os("EGOMAP_BENCH_QUICK").is_some();
    let mut g = c.benchmark_group("learning");
    g.sample_size(20);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let sizes: &[usize] = if quick { &[1000] } else { &[1000, 10_000] };
    for &nv in sizes {
        for storage in [WeightStorage::F64, WeightStorage::F32] {
            let mut t = LikelihoodTable::with_capacity(D, storage, nv + 1);
            let v = view(&mut rng);
            for _ in 0..nv {
                t.insert(&DET, &v);
            }
            let mut u = view(&mut rng);
            let name = format!("{storage:?}/{nv}views");
            g.bench_function(BenchmarkId::new("view_update", &name), |b| {
                b.iter(|| {
                    // Eq 12 with γ = 1/2 toward a fixed posterior, then the column rewrite.
                    for x in u.iter_mut() {
                        *x = 0.5 * *x + 0.5 * 0.05;
                    }
                    t.set(black_box(nv / 2), &DET, &u)
                })
            });
            g.bench_function(BenchmarkId::new("view_create", &name), |b| {
                b.iter(|| {
                    let s = t.insert(&DET, black_box(&u));
                    t.remove(s);
                })
            });
        }
    }
    g.finish();
}

/// This thread's on-CPU time in ns (first field of /proc/thread-self/schedstat): the machine
/// is shared, so wall time includes time other processes held the core.
fn cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// `EGOMAP_BENCH_CPU=1`: per-frame wall and on-CPU time of the headline configurations, and
/// the read bandwidth in on-CPU terms, printed to stderr (criterion measures wall time only).
fn cpu_report(_: &mut Criterion) {
    if std::env::var_os("EGOMAP_BENCH_CPU").is_none() {
        return;
    }
    let time = |reps: usize, f: &mut dyn FnMut()| -> (f64, f64) {
        f();
        let (c0, t0) = (cpu_ns().unwrap_or(0), std::time::Instant::now());
        for _ in 0..reps {
            f();
        }
        let wall = t0.elapsed().as_secs_f64() / reps as f64;
        let cpu = (cpu_ns().unwrap_or(0) - c0) as f64 * 1e-9 / reps as f64;
        (wall, cpu)
    };
    let n = (1usize << 30) / 8;
    let buf: Vec<u64> = (0..n as u64).collect();
    let (w, c) = time(5, &mut || {
        let mut acc = [0u64; 8];
        for ch in black_box(&buf).chunks_exact(8) {
            for k in 0..8 {
                acc[k] = acc[k].wrapping_add(ch[k]);
            }
        }
        black_box(acc);
    });
    eprintln!(
        "bandwidth read 1 GiB: wall {:.2} GB/s, on-CPU {:.2} GB/s",
        1.0737e9 / w / 1e9,
        1.0737e9 / c / 1e9
    );
    drop(buf);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for (nv, storage) in [
        (1000, WeightStorage::F64),
        (1000, WeightStorage::F32),
        (10_000, WeightStorage::F32),
        (10_000, WeightStorage::F64),
    ] {
        let mut t = LikelihoodTable::with_capacity(D, storage, nv);
        for _ in 0..nv {
            t.insert(&DET, &view(&mut rng));
        }
        for nw in [100, 500, 2000] {
            let w = words(&mut rng, nw);
            let mut out = Vec::new();
            let reps = (2_000_000 / (nv * nw / 100)).clamp(5, 2000);
            let (wall, cpu) = time(reps, &mut || {
                t.log_likelihoods(black_box(&w), &mut out).unwrap()
            });
            eprintln!(
                "{nv} views x {nw} words {storage:?}: wall {:.1} us, on-CPU {:.1} us per frame ({} MB read)",
                wall * 1e6,
                cpu * 1e6,
                t.bytes_per_frame(nw) as f64 / 1e6
            );
        }
        let mut u = view(&mut rng);
        let (wall, cpu) = time(50, &mut || {
            for x in u.iter_mut() {
                *x = 0.5 * *x + 0.5 * 0.05;
            }
            t.set(nv / 2, &DET, &u)
        });
        eprintln!(
            "{nv} views {storage:?}: view update wall {:.0} us, on-CPU {:.0} us",
            wall * 1e6,
            cpu * 1e6
        );
    }
}

criterion_group!(
    benches,
    cpu_report,
    bench_likelihood,
    bench_bandwidth,
    bench_learning
);
criterion_main!(benches);
