//! Fixtures shared by the driver's integration tests.

use std::path::Path;

use egomap_format::{write_object, DescriptorKind, Dims, FileKind, TrainingStats, Vocabulary};

/// A vocabulary of `k` pseudo-random words written to `path`: quantisation with it is
/// deterministic, which is all tests of the commands' files need (not meaningful words).
pub fn vocabulary(path: &Path, k: u32) -> Vocabulary {
    let mut x = 1u32;
    let centroids = (0..k * 128)
        .map(|_| {
            x = x.wrapping_mul(1664525).wrapping_add(1013904223);
            ((x >> 8) % 1000) as f32 / 10_000.0
        })
        .collect();
    let v = Vocabulary {
        kind: DescriptorKind::PAPER,
        dim: 128,
        k,
        centroids,
        marginals: vec![0.3; k as usize],
        seed: 1,
        stats: TrainingStats::default(),
    };
    let dims = Dims {
        descriptor_len: 128,
        vocab_size: k,
        vocab_fingerprint: v.fingerprint(),
    };
    write_object(path, FileKind::Vocabulary, "egomap tests", dims, &v).unwrap();
    v
}
