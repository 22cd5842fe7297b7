//! Speed of the exact expected mutual information on large labelings.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use egomap_eval::{expected_mutual_info, Contingency};

fn labels(n: u32, k: u32, mult: u32) -> Vec<u32> {
    (0..n).map(|i| (i.wrapping_mul(mult) >> 3) % k).collect()
}

fn emi(c: &mut Criterion) {
    let mut g = c.benchmark_group("expected_mutual_info");
    for &(n, k1, k2) in &[(1000u32, 10u32, 10u32), (5000, 50, 200), (5000, 5000, 20)] {
        let (table, _, _) =
            Contingency::from_labels(&labels(n, k1, 2_654_435_761), &labels(n, k2, 40_503))
                .expect("same length");
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(
            BenchmarkId::from_parameter(format!("n{n}_k{k1}x{k2}")),
            &table,
            |b, t| b.iter(|| expected_mutual_info(t)),
        );
    }
    g.finish();
}

criterion_group!(benches, emi);
criterion_main!(benches);
