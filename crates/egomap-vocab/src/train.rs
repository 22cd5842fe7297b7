//! Vocabulary training from per-image descriptor sets.

use std::ops::ControlFlow;
use std::time::Instant;

use egomap_format::{DescriptorKind, SkippedImage, TrainingStats, Vocabulary};

use crate::error::{Error, Result};
use crate::kmeans::{kmeans, IterationReport, KMeansParams};
use crate::nearest::NearestIndex;
use crate::rng::{Rng, STREAM_IMAGE_BASE};

/// Vocabulary-training parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct VocabParams {
    /// k-means settings; `kmeans.k` is the vocabulary size and `kmeans.seed` also seeds the
    /// per-image sampling. Default [`KMeansParams::default`] (k = 10,000).
    pub kmeans: KMeansParams,
    /// Keep at most this many descriptors per image, a seeded uniform sample without
    /// replacement when an image has more. Default 863: the authors' vocabulary script
    /// (`stamas02/EgoMap`, SPEC §3; their code samples with replacement, we do not, so no
    /// descriptor is counted twice). 0 = keep all.
    pub max_descriptors_per_image: usize,
}

impl Default for VocabParams {
    fn default() -> Self {
        VocabParams {
            kmeans: KMeansParams::default(),
            max_descriptors_per_image: 863,
        }
    }
}

impl VocabParams {
    /// Checks every field's range (those of `kmeans` included).
    pub fn validate(&self) -> Result<()> {
        self.kmeans.validate()
    }
}

/// One training image as the image walker hands it over.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum TrainingImage {
    /// The image decoded; its descriptors, row-major, `kind.len()` values each. An empty
    /// set is counted as an image without features.
    Decoded {
        /// The image's path, for messages.
        path: String,
        /// Descriptors, row-major.
        descriptors: Vec<f32>,
    },
    /// The image could not be used (unreadable, corrupt): counted and reported.
    Skipped(SkippedImage),
}

/// P(e_d = 1) for each word d < `k`: the fraction of images whose word list contains d
/// (each image counts once per word, however often the word occurs in it). Word ids ≥ `k`
/// are ignored. With no images every marginal is 0.
pub fn word_marginals<'a>(per_image_words: impl Iterator<Item = &'a [u32]>, k: usize) -> Vec<f64> {
    let mut count = vec![0u64; k];
    // last_image[d] = 1 + ordinal of the last image that counted d: dedups without sorting.
    let mut last_image = vec![0u64; k];
    let mut images = 0u64;
    for words in per_image_words {
        images += 1;
        for &w in words {
            let w = w as usize;
            if w < k && last_image[w] != images {
                last_image[w] = images;
                count[w] += 1;
            }
        }
    }
    if images == 0 {
        return vec![0.0; k];
    }
    count
        .into_iter()
        .map(|c| c as f64 / images as f64)
        .collect()
}

/// Trains a vocabulary of `params.kmeans.k` words of descriptor `kind` from per-image
/// descriptor sets.
///
/// Each image keeps at most `params.max_descriptors_per_image` descriptors (seeded by
/// `kmeans.seed` and the image's ordinal, so the sample does not depend on timing); k-means
/// runs on the pooled sample ([`kmeans`], `progress` hears each iteration and may stop it);
/// then **all** of every image's descriptors (not only the kept sample) are quantised with
/// the final centroids to give each word's marginal ([`word_marginals`]): P(e_d = 1) is the
/// fraction of training images in which word d occurs (SPEC §3), as a frame's observation
/// z_t is built from all of its descriptors. Images over the cap keep their full descriptor
/// sets (moved, not copied) until then, so peak memory is what the caller handed in.
///
/// Errors: invalid parameters (k = 0 among them), no images, an image whose descriptor
/// count is not a multiple of `kind.len()` or that holds NaN/∞ (named by path), no
/// descriptors at all, fewer descriptors than k.
pub fn train_vocabulary(
    images: impl IntoIterator<Item = TrainingImage>,
    kind: DescriptorKind,
    params: &VocabParams,
    progress: &mut dyn FnMut(IterationReport) -> ControlFlow<()>,
) -> Result<Vocabulary> {
    params.validate()?;
    let t0 = Instant::now();
    let dim = kind.len();
    let k = params.kmeans.k;
    let mut stats = TrainingStats::default();
    let mut pooled: Vec<f32> = Vec::new();
    // Descriptor-row offsets of each used image in `pooled`.
    let mut bounds: Vec<usize> = vec![0];
    // Images with more descriptors than the cap: (index among used images, all of them),
    // for the marginals.
    let mut capped: Vec<(usize, Vec<f32>)> = Vec::new();
    let mut ordinal = 0u64;
    let mut any_image = false;
    for image in images {
        any_image = true;
        match image {
            TrainingImage::Skipped(s) => stats.images_skipped.push(s),
            TrainingImage::Decoded { path, descriptors } => {
                ordinal += 1;
                if descriptors.len() % dim != 0 {
                    return Err(Error::DescriptorLength {
                        path,
                        len: descriptors.len(),
                        dim,
                        kind: kind.name(),
                    });
                }
                if let Some(pos) = descriptors.iter().position(|v| !v.is_finite()) {
                    return Err(Error::NonFiniteDescriptor {
                        path,
                        row: pos / dim,
                    });
                }
                let rows = descriptors.len() / dim;
                if rows == 0 {
                    stats.images_without_features += 1;
                    continue;
                }
                stats.images_used += 1;
                stats.descriptors_extracted += rows as u64;
                let cap = params.max_descriptors_per_image;
                if cap == 0 || rows <= cap {
                    pooled.extend_from_slice(&descriptors);
                } else {
                    let mut rng = Rng::new(params.kmeans.seed, STREAM_IMAGE_BASE + ordinal);
                    for i in rng.sample_indices(rows, cap) {
                        pooled.extend_from_slice(&descriptors[i * dim..(i + 1) * dim]);
                    }
                    capped.push((bounds.len() - 1, descriptors));
                }
                bounds.push(pooled.len() / dim);
            }
        }
    }
    if !any_image {
        return Err(Error::NoImages);
    }
    let n = pooled.len() / dim;
    if n == 0 {
        return Err(Error::NoDescriptors {
            images_without_features: stats.images_without_features,
            images_skipped: stats.images_skipped.len(),
        });
    }
    if n < k {
        return Err(Error::TooFewDescriptors {
            descriptors: n,
            images: stats.images_used,
            k,
        });
    }
    let result = kmeans(&pooled, dim, &params.kmeans, progress)?;
    let index = NearestIndex::new(&result.centroids, k, dim)?;
    let assigned = index.assign(&pooled, n)?;
    let sampled: Vec<u32> = assigned.into_iter().map(|(w, _)| w).collect();
    // Every image's words from all its descriptors: the sample is all of them for images
    // under the cap; the others are quantised whole.
    let mut per_image: Vec<&[u32]> = bounds.windows(2).map(|b| &sampled[b[0]..b[1]]).collect();
    let mut full_words: Vec<(usize, Vec<u32>)> = Vec::with_capacity(capped.len());
    for (image, descriptors) in capped {
        let rows = descriptors.len() / dim;
        let words = index.assign(&descriptors, rows)?;
        full_words.push((image, words.into_iter().map(|(w, _)| w).collect()));
    }
    for (image, words) in &full_words {
        per_image[*image] = words;
    }
    let marginals = word_marginals(per_image.into_iter(), k);
    stats.descriptors_trained = result.points_used as u64;
    stats.iterations = result.iterations;
    stats.final_inertia = result.inertia;
    stats.inertia_history = result.inertia_history;
    stats.seconds = t0.elapsed().as_secs_f64();
    Ok(Vocabulary {
        kind,
        dim: dim as u32,
        k: k as u32,
        centroids: result.centroids,
        marginals,
        seed: params.kmeans.seed,
        stats,
    })
}
