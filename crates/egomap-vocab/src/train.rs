//! Vocabulary training from per-image descriptor sets.

use std::ops::ControlFlow;
use std::time::Instant;

use egomap_format::{DescriptorKind, SkippedImage, TrainingStats, Vocabulary};

use crate::error::{Error, Result};
use crate::kmeans::{kmeans, IterationReport, KMeansParams};
use crate::nearest::NearestIndex;
use crate::rng::{Rng, STREAM_IMAGE_BASE};

/// The rows of an image's descriptor set, after checking its length and values.
fn check_descriptors(
    path: String,
    descriptors: &[f32],
    dim: usize,
    kind: DescriptorKind,
) -> Result<usize> {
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
    Ok(descriptors.len() / dim)
}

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
    /// The word marginals count every descriptor of every image, not only the sample: the
    /// full sets of the images over the per-image cap are held until the centroids exist,
    /// while they total at most this many descriptors (default 2,000,000: about 1 GB of
    /// 128-d descriptors). Beyond it they are dropped and
    /// [`train_vocabulary_in_passes`] reads the images a second time, so memory stays
    /// bounded however large the collection. 0 = never hold (always a second pass).
    pub max_held_descriptors: usize,
}

impl Default for VocabParams {
    fn default() -> Self {
        VocabParams {
            kmeans: KMeansParams::default(),
            max_descriptors_per_image: 863,
            max_held_descriptors: 2_000_000,
        }
    }
}

/// Which reading of the training images [`train_vocabulary_in_passes`] asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    /// The first: descriptors are sampled for k-means.
    Sample,
    /// The second, only when the held full sets went over
    /// [`VocabParams::max_held_descriptors`]: every image again, in the same order, each
    /// quantised whole for the word marginals.
    Marginals,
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
    /// The reader was asked to stop (an interrupt): training ends at once with
    /// [`Error::Stopped`], before any k-means work.
    Stop,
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
/// descriptor sets, holding every image's full set until the centroids exist
/// ([`VocabParams::max_held_descriptors`] is not applied: the images are read once). For a
/// collection too large for that, use [`train_vocabulary_in_passes`].
///
/// Each image keeps at most `params.max_descriptors_per_image` descriptors (seeded by
/// `kmeans.seed` and the image's ordinal, so the sample does not depend on timing); k-means
/// runs on the pooled sample ([`kmeans`], `progress` hears each iteration and may stop it);
/// then **all** of every image's descriptors (not only the kept sample) are quantised with
/// the final centroids to give each word's marginal ([`word_marginals`]): P(e_d = 1) is the
/// fraction of training images in which word d occurs (SPEC §3), as a frame's observation
/// z_t is built from all of its descriptors. Images over the cap keep their full descriptor
/// sets (moved, not copied) until then, so peak memory is what the caller handed in.
pub fn train_vocabulary(
    images: impl IntoIterator<Item = TrainingImage>,
    kind: DescriptorKind,
    params: &VocabParams,
    progress: &mut dyn FnMut(IterationReport) -> ControlFlow<()>,
) -> Result<Vocabulary> {
    let params = VocabParams {
        max_held_descriptors: usize::MAX,
        ..params.clone()
    };
    let mut images = Some(images);
    train_vocabulary_in_passes(
        |_| images.take().into_iter().flatten(),
        kind,
        &params,
        progress,
    )
}

/// [`train_vocabulary`] in bounded memory: `read(Pass::Sample)` hands over the images once
/// for the sample, and, only when the full descriptor sets of the images over the per-image
/// cap total more than [`VocabParams::max_held_descriptors`], `read(Pass::Marginals)` hands
/// them over again, in the same order, for the word marginals. Memory is then the sample
/// (at most the per-image cap times the images), the held sets, and one image.
///
/// A second reading that yields fewer used images than the first (the caller stopped it, or
/// a file went unreadable in between) is refused with [`Error::IncompleteReading`].
pub fn train_vocabulary_in_passes<I: IntoIterator<Item = TrainingImage>>(
    mut read: impl FnMut(Pass) -> I,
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
    // for the marginals; emptied, and `reread` set, once they hold too many.
    let mut capped: Vec<(usize, Vec<f32>)> = Vec::new();
    let mut held = 0usize;
    let mut reread = false;
    let mut ordinal = 0u64;
    let mut any_image = false;
    for image in read(Pass::Sample) {
        any_image = true;
        match image {
            TrainingImage::Skipped(s) => stats.images_skipped.push(s),
            TrainingImage::Stop => return Err(Error::Stopped),
            TrainingImage::Decoded { path, descriptors } => {
                ordinal += 1;
                let rows = check_descriptors(path, &descriptors, dim, kind)?;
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
                    if !reread {
                        held += rows;
                        if held > params.max_held_descriptors {
                            capped = Vec::new();
                            reread = true;
                        } else {
                            capped.push((bounds.len() - 1, descriptors));
                        }
                    }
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
    let marginals = if reread {
        // The full sets were too many to hold: every image again, one at a time.
        drop(pooled);
        let mut counts = vec![0u64; k];
        let mut used = 0u64;
        // last[d] = the ordinal of the last image that counted d (as word_marginals).
        let mut last = vec![0u64; k];
        for image in read(Pass::Marginals) {
            let (path, descriptors) = match image {
                TrainingImage::Decoded { path, descriptors } => (path, descriptors),
                TrainingImage::Skipped(_) => continue,
                TrainingImage::Stop => return Err(Error::Stopped),
            };
            let rows = check_descriptors(path, &descriptors, dim, kind)?;
            if rows == 0 {
                continue;
            }
            used += 1;
            for (w, _) in index.assign(&descriptors, rows)? {
                let w = w as usize;
                if w < k && last[w] != used {
                    last[w] = used;
                    counts[w] += 1;
                }
            }
        }
        if used != stats.images_used {
            return Err(Error::IncompleteReading {
                first: stats.images_used,
                second: used,
            });
        }
        counts.iter().map(|&c| c as f64 / used as f64).collect()
    } else {
        let assigned = index.assign(&pooled, n)?;
        let sampled: Vec<u32> = assigned.into_iter().map(|(w, _)| w).collect();
        // Every image's words from all its descriptors: the sample is all of them for
        // images under the cap; the others are quantised whole.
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
        word_marginals(per_image.into_iter(), k)
    };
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
