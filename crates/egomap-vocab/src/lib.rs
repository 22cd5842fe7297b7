//! Visual vocabulary training and exact nearest-word assignment.
//!
//! - [`kmeans`]: seeded, reproducible Lloyd k-means (k-means|| or k-means++ initialisation,
//!   subsampling to a number of points per centroid, empty-cluster repair, convergence on
//!   the relative inertia change, a per-iteration callback that can stop it).
//! - [`NearestIndex`]: the exact nearest-centroid kernel shared with quantisation:
//!   distances GEMM-shaped (‖x‖² − 2x·c + ‖c‖², faer, f32) in blocks of bounded memory,
//!   with a rounding-error bound that decides when a query is re-checked exactly, so the
//!   answer always equals [`assign_brute_force`] (lowest index wins ties).
//! - [`train_vocabulary`]: per-image descriptor sets in, an
//!   [`egomap_format::Vocabulary`] out (centroids, word marginals, training statistics).
//!
//! ```
//! use egomap_vocab::{kmeans, Init, KMeansParams, NearestIndex};
//! use std::ops::ControlFlow;
//! // 200 2-d points in four clumps.
//! let data: Vec<f32> = (0..200)
//!     .flat_map(|i| {
//!         let (cx, cy) = [(0.0, 0.0), (8.0, 0.0), (0.0, 8.0), (8.0, 8.0)][i % 4];
//!         [cx + (i % 7) as f32 * 0.05, cy + (i % 5) as f32 * 0.05]
//!     })
//!     .collect();
//! let p = KMeansParams { k: 4, ..KMeansParams::default() };
//! let mut seen = 0;
//! let r = kmeans(&data, 2, &p, &mut |rep| {
//!     seen = rep.iteration; // a progress bar would show rep.inertia here
//!     ControlFlow::Continue(())
//! })
//! .unwrap();
//! assert_eq!(r.iterations, seen);
//! let index = NearestIndex::new(&r.centroids, r.k, r.dim).unwrap();
//! let words = index.assign(&data, 200).unwrap();
//! // Points of the same clump share a word; different clumps do not.
//! assert_eq!(words[0].0, words[4].0);
//! assert_ne!(words[0].0, words[1].0);
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod error;
mod init;
mod kmeans;
mod nearest;
mod rng;
mod train;

pub use error::{Error, Result};
pub use kmeans::{kmeans, kmeans_from, Init, IterationReport, KMeansParams, KMeansResult};
pub use nearest::{assign_brute_force, sq_distance, NearestIndex};
pub use train::{
    train_vocabulary, train_vocabulary_in_passes, word_marginals, Pass, TrainingImage, VocabParams,
};
