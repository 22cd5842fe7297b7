//! Training a vocabulary from image folders (`egomap vocab train`): walk the folders,
//! extract every image's descriptors, train k-means on a bounded sample and count the word
//! marginals, with progress bars and a stop at the next safe point on a signal.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use egomap_features::{extract, FeatureParams};
use egomap_format::{DescriptorKind, SkippedImage, Vocabulary};
use egomap_vocab::{train_vocabulary_in_passes, KMeansParams, Pass, TrainingImage, VocabParams};

use crate::error::{bail, Context, Result};
use crate::files;
use crate::progress::Progress;

/// What to train a vocabulary from, and how.
#[derive(Clone, Debug)]
pub struct TrainParams {
    /// Image folders, walked recursively.
    pub folders: Vec<PathBuf>,
    /// Output vocabulary (.egv).
    pub output: PathBuf,
    /// Number of words k.
    pub k: usize,
    /// The descriptor (with SURF's orientation, layout and detector).
    pub kind: DescriptorKind,
    /// At most this many descriptors per image, seeded sample (0: all).
    pub per_image: usize,
    /// At most this many descriptors in all for k-means (0: no bound); with many images
    /// each gives fewer than `per_image` (at least 1).
    pub max_descriptors: usize,
    /// Hold the full descriptor sets of sampled images while they total at most this
    /// many; above it the images are read a second time for the marginals.
    pub max_held: usize,
    /// Shrink images so that the long side is at most this many pixels (0: keep).
    pub max_side: u32,
    /// Use at most this many images, the first in walk order (0: all).
    pub max_images: usize,
    /// SURF's hessian threshold (default: the feature parameters').
    pub hessian_threshold: Option<f64>,
    /// k-means iteration cap (default: k-means' own).
    pub max_iter: Option<u32>,
    /// Seed of sampling and k-means.
    pub seed: u64,
    /// No progress bars nor notes (warnings still go to stderr).
    pub quiet: bool,
}

/// A trained vocabulary, and where it was saved.
#[derive(Debug)]
pub struct Trained {
    /// The vocabulary.
    pub vocab: Vocabulary,
    /// None: saved to the output. Some: a signal stopped k-means, and the vocabulary of the
    /// iterations done went to this partial file (the output is untouched).
    pub partial: Option<PathBuf>,
}

/// The image extensions a training folder's files are taken by.
pub const EXTENSIONS: &[&str] = &[
    "jpg", "jpeg", "png", "pgm", "ppm", "pbm", "pnm", "bmp", "tif", "tiff", "webp",
];

/// Every image file under `dir`, recursively, in sorted order (hidden entries skipped).
pub fn walk_images(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading folder {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            !p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    entries.sort();
    for p in entries {
        // Follow symlinks: data folders are often links into package trees.
        if p.is_dir() {
            walk_images(&p, out)?;
        } else if p
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .is_some_and(|e| EXTENSIONS.contains(&e.as_str()))
        {
            out.push(p);
        }
    }
    Ok(())
}

/// The per-image descriptor cap: `per_image` (0: all), lowered so that `images` images
/// give at most `budget` descriptors in all (0: no budget), and at least 1.
pub fn per_image_cap(per_image: usize, budget: usize, images: usize) -> usize {
    if budget == 0 || images == 0 {
        return per_image;
    }
    let share = (budget / images).max(1);
    if per_image == 0 {
        share
    } else {
        per_image.min(share)
    }
}

/// One training image read and described: its descriptors, or why it was skipped (with a
/// warning when `warn`).
fn read_image(
    path: &Path,
    kind: DescriptorKind,
    features: &FeatureParams,
    max_side: Option<u32>,
    warn: bool,
) -> TrainingImage {
    let name = path.display().to_string();
    let skipped = |reason: String| {
        if warn {
            eprintln!("egomap: warning: skipping {name}: {reason}");
        }
        TrainingImage::Skipped(SkippedImage {
            path: name.clone(),
            reason,
        })
    };
    match egomap_opencv::images::read_gray(path, max_side) {
        Err(e) => skipped(e.to_string()),
        Ok(img) => match extract(kind, features, img.view()) {
            Ok(d) => TrainingImage::Decoded {
                path: name.clone(),
                descriptors: d.data,
            },
            Err(e) => skipped(format!("feature extraction failed: {e}")),
        },
    }
}

/// Train a vocabulary as `cmd` says and save it: to `cmd.output`, or, when a signal
/// stopped k-means, to its partial file.
pub fn train_from_folders(cmd: &TrainParams) -> Result<Trained> {
    crate::interrupt::install();
    let mut images = Vec::new();
    for f in &cmd.folders {
        if !f.is_dir() {
            bail!("{}: not a folder", f.display());
        }
        walk_images(f, &mut images)?;
    }
    if images.is_empty() {
        bail!(
            "no images found under {} (looked for {})",
            cmd.folders
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
            EXTENSIONS.join(", ")
        );
    }
    if cmd.max_images > 0 {
        images.truncate(cmd.max_images);
    }
    // Before any work: the output's folder is there and writable, and the output is none
    // of the training images (it may lie in a training folder).
    egomap_format::PathPlan::new()
        .inputs("FOLDER", &cmd.folders)
        .inputs("FOLDER", &images)
        .output("-o", &cmd.output)
        .check()?;
    let kind = cmd.kind;
    let mut features = FeatureParams::default();
    if let Some(h) = cmd.hessian_threshold {
        features.surf.hessian_threshold = h;
    }
    features.validate(kind)?;
    let max_side = (cmd.max_side > 0).then_some(cmd.max_side);

    let defaults = KMeansParams::default();
    let per_image = per_image_cap(cmd.per_image, cmd.max_descriptors, images.len());
    if per_image != cmd.per_image && !cmd.quiet {
        eprintln!(
            "egomap: {} images: at most {per_image} descriptors from each (--max-descriptors {})",
            images.len(),
            cmd.max_descriptors
        );
    }
    let params = VocabParams {
        kmeans: KMeansParams {
            k: cmd.k,
            seed: cmd.seed,
            max_iter: cmd.max_iter.unwrap_or(defaults.max_iter),
            ..defaults
        },
        max_descriptors_per_image: per_image,
        max_held_descriptors: cmd.max_held,
    };
    // The k-means bar appears with its first iteration, after the images' bars.
    let mut km: Option<Progress> = None;
    let mut on_iter = |r: egomap_vocab::IterationReport| {
        let bar = km.get_or_insert_with(|| {
            Progress::with_unit(
                "k-means",
                Some(u64::from(r.max_iter)),
                "iterations",
                cmd.quiet,
            )
        });
        bar.inc(1);
        bar.set_message(format!("inertia {:.4e} on {} points", r.inertia, r.points));
        if crate::interrupt::requested() {
            eprintln!(
                "egomap: stopping k-means after iteration {}; the vocabulary keeps it",
                r.iteration
            );
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    };
    let features = &features;
    let images = &images;
    let read = |pass: Pass| {
        let (stage, warn) = match pass {
            Pass::Sample => ("features", true),
            Pass::Marginals => ("marginals", false),
        };
        if pass == Pass::Marginals && !cmd.quiet {
            eprintln!(
                "egomap: reading the {} images again for the word marginals (their full \
                 descriptor sets were more than --max-held {})",
                images.len(),
                cmd.max_held
            );
        }
        let bar = Progress::with_unit(stage, Some(images.len() as u64), "images", cmd.quiet);
        let mut stopped = false;
        images.iter().map_while(move |path| {
            if stopped {
                bar.finish();
                return None;
            }
            if crate::interrupt::requested() {
                stopped = true;
                return Some(TrainingImage::Stop);
            }
            let item = read_image(path, kind, features, max_side, warn);
            bar.inc(1);
            Some(item)
        })
    };
    let vocab = match train_vocabulary_in_passes(read, kind, &params, &mut on_iter) {
        Err(egomap_vocab::Error::Stopped) => bail!(
            "interrupted while extracting features: nothing written ({} is untouched); \
             run the same command again to train",
            cmd.output.display()
        ),
        r => r.with_context(|| "training the vocabulary")?,
    };
    if let Some(bar) = &km {
        bar.finish();
    }
    if crate::interrupt::requested() {
        // A stopped k-means is a usable vocabulary, but not the one asked for: it goes
        // under a name that says so, and an earlier vocabulary at the output stays.
        let partial = egomap_format::partial_path(&cmd.output);
        files::save_vocab(&partial, &vocab)?;
        return Ok(Trained {
            vocab,
            partial: Some(partial),
        });
    }
    files::save_vocab(&cmd.output, &vocab)?;
    Ok(Trained {
        vocab,
        partial: None,
    })
}
