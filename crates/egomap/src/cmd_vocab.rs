//! `egomap vocab train`: the flags of training a vocabulary from image folders
//! ([`egomap_pipeline::training`]), and what it prints.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use egomap_format::{DescriptorKind, SurfDetector, SurfLayout, SurfOrientation};
use egomap_pipeline::training::{train_from_folders, TrainParams, Trained};

/// The descriptor a vocabulary is built on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Descriptor {
    /// 128-d extended SURF with orientation: the paper's choice.
    Surf128,
    /// 64-d SURF with orientation.
    Surf64,
    /// 128-d extended SURF without orientation (faster, not rotation invariant).
    Surf128Upright,
    /// 64-d SURF without orientation.
    Surf64Upright,
    /// OpenCV's SIFT, 128-d.
    Sift,
}

impl Descriptor {
    /// The format's descriptor kind, with SURF's orientation method, layout and detector
    /// (ignored for SIFT).
    pub fn kind(self, o: SurfOrientation, l: SurfLayout, d: SurfDetector) -> DescriptorKind {
        match self {
            Descriptor::Surf128 => DescriptorKind::surf(true, false, o, l, d),
            Descriptor::Surf64 => DescriptorKind::surf(false, false, o, l, d),
            Descriptor::Surf128Upright => DescriptorKind::surf(true, true, o, l, d),
            Descriptor::Surf64Upright => DescriptorKind::surf(false, true, o, l, d),
            Descriptor::Sift => DescriptorKind::Sift,
        }
    }
}

/// Flags of `egomap vocab train`.
#[derive(Debug, Args)]
pub struct TrainCmd {
    /// Image folders, walked recursively (jpg, jpeg, png, pgm, ppm, bmp, tif, tiff, webp).
    #[arg(required = true)]
    pub folders: Vec<PathBuf>,
    /// Output vocabulary (.egv).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Number of words k (the paper: 10,000).
    #[arg(short, long, default_value_t = 10_000)]
    pub k: usize,
    /// Descriptor.
    #[arg(long, value_enum, default_value_t = Descriptor::Surf128)]
    pub descriptor: Descriptor,
    /// SURF's orientation method; frames quantised with this vocabulary use the same.
    #[arg(long, value_enum, default_value_t = SurfOrientation::Isotropic)]
    pub orientation: SurfOrientation,
    /// SURF's descriptor layout; frames quantised with this vocabulary use the same.
    #[arg(long, value_enum, default_value_t = SurfLayout::Surf)]
    pub layout: SurfLayout,
    /// SURF's keypoint detector; frames quantised with this vocabulary use the same.
    /// gaussian-hessian is far more repeatable under rotation (docs/surf.md, "The
    /// detector") but costs ~1.4x the CPU per frame, finds about half the keypoints at the
    /// same --hessian-threshold and is weaker under blur.
    #[arg(long, value_enum, default_value_t = SurfDetector::FastHessian)]
    pub detector: SurfDetector,
    /// Keep at most this many descriptors per image, seeded sample (authors' code: 863).
    #[arg(long, default_value_t = 863)]
    pub per_image: usize,
    /// Sample at most this many descriptors in all, for k-means: with many images each
    /// gives fewer than --per-image (at least 1), so memory is bounded however large the
    /// collection (5,000,000 128-d descriptors are 2.6 GB; 0: no bound).
    #[arg(long, default_value_t = 5_000_000)]
    pub max_descriptors: usize,
    /// The word marginals count all of every image's descriptors: hold the full sets of
    /// sampled images while they total at most this many descriptors (2,000,000 are about
    /// 1 GB), and above it read the images a second time instead.
    #[arg(long, default_value_t = 2_000_000)]
    pub max_held: usize,
    /// Shrink images so that the long side is at most this many pixels (0: keep).
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Use at most this many images (the first ones in walk order; 0: all).
    #[arg(long, default_value_t = 0)]
    pub max_images: usize,
    /// SURF hessian threshold: keypoints with a weaker detector response are dropped
    /// [default: 100, OpenCV's].
    #[arg(long, value_parser = crate::options::non_negative)]
    pub hessian_threshold: Option<f64>,
    /// k-means iteration cap: training stops here if the assignments have not settled
    /// [default: 25].
    #[arg(long)]
    pub max_iter: Option<u32>,
    /// Seed of sampling and k-means.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// No progress bars.
    #[arg(short, long)]
    pub quiet: bool,
}

impl TrainCmd {
    /// The training these flags ask for.
    pub fn params(&self) -> TrainParams {
        TrainParams {
            folders: self.folders.clone(),
            output: self.output.clone(),
            k: self.k,
            kind: self
                .descriptor
                .kind(self.orientation, self.layout, self.detector),
            per_image: self.per_image,
            max_descriptors: self.max_descriptors,
            max_held: self.max_held,
            max_side: self.max_side,
            max_images: self.max_images,
            hessian_threshold: self.hessian_threshold,
            max_iter: self.max_iter,
            seed: self.seed,
            quiet: self.quiet,
        }
    }
}

/// Train a vocabulary; returns it (also written to `cmd.output`).
pub fn run(cmd: &TrainCmd) -> Result<egomap_format::Vocabulary> {
    let Trained { vocab, partial } = train_from_folders(&cmd.params())?;
    if let Some(partial) = partial {
        eprintln!(
            "egomap: stopped after {} k-means iterations: saved to {} ({} is untouched); run \
             the same command again to train fully",
            vocab.stats.iterations,
            partial.display(),
            cmd.output.display()
        );
        return Ok(vocab);
    }
    let s = &vocab.stats;
    println!(
        "wrote {}: k = {} {} words from {} images ({} skipped, {} without features), {} descriptors, {} iterations, inertia {:.4e}, {:.1} s",
        cmd.output.display(),
        vocab.k,
        vocab.kind,
        s.images_used,
        s.images_skipped.len(),
        s.images_without_features,
        s.descriptors_trained,
        s.iterations,
        s.final_inertia,
        s.seconds
    );
    Ok(vocab)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use egomap_pipeline::files;
    use egomap_pipeline::training::per_image_cap;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        train: TrainCmd,
    }

    fn kind_of(args: &[&str]) -> DescriptorKind {
        let cli =
            Cli::try_parse_from(["train", "photos", "-o", "v.egv"].iter().chain(args)).unwrap();
        let t = cli.train;
        t.descriptor.kind(t.orientation, t.layout, t.detector)
    }

    #[test]
    fn the_detector_flag_is_recorded_in_the_kind() {
        assert_eq!(kind_of(&[]), DescriptorKind::PAPER);
        assert_eq!(
            kind_of(&["--detector", "fast-hessian"]),
            DescriptorKind::PAPER
        );
        assert_eq!(
            kind_of(&["--detector", "gaussian-hessian"]).name(),
            "surf128-gauss"
        );
        assert_eq!(
            kind_of(&[
                "--descriptor",
                "surf64-upright",
                "--layout",
                "msurf",
                "--detector",
                "gaussian-hessian"
            ])
            .name(),
            "surf64-upright-msurf-gauss"
        );
        assert_eq!(
            kind_of(&["--orientation", "haar", "--detector", "fast-hessian"]).name(),
            "surf128-haar"
        );
        assert_eq!(
            kind_of(&[
                "--orientation",
                "gaussian",
                "--layout",
                "gaussian",
                "--detector",
                "gaussian-hessian"
            ])
            .name(),
            "surf128-gaussori-gaussdesc-gauss"
        );
        assert_eq!(
            kind_of(&[
                "--orientation",
                "gaussian",
                "--layout",
                "gaussian",
                "--detector",
                "gaussian-hessian-doubled"
            ])
            .name(),
            "surf128-gaussori-gaussdesc-gauss2x"
        );
        assert_eq!(
            kind_of(&["--detector", "gaussian-hessian-doubled"])
                .surf_settings()
                .map(|s| s.4),
            Some(SurfDetector::GaussianHessianDoubled)
        );
        // SIFT has no SURF detector: the flag changes nothing.
        assert_eq!(
            kind_of(&["--descriptor", "sift", "--detector", "gaussian-hessian"]),
            DescriptorKind::Sift
        );
        assert!(Cli::try_parse_from(["train", "p", "-o", "v", "--detector", "box"]).is_err());
    }

    #[test]
    fn a_gaussian_hessian_vocabulary_records_its_detector() {
        let dir = tempfile::tempdir().unwrap();
        let photos = crate::tests::data().join("photos/opencv");
        let train = |detector: SurfDetector, name: &str| {
            let output = dir.path().join(name);
            let vocab = run(&TrainCmd {
                folders: vec![photos.clone()],
                output: output.clone(),
                k: 8,
                descriptor: Descriptor::Surf128,
                orientation: SurfOrientation::Isotropic,
                layout: SurfLayout::Surf,
                detector,
                per_image: 1_000_000,
                max_descriptors: 5_000_000,
                max_held: 2_000_000,
                max_side: 320,
                max_images: 3,
                hessian_threshold: None,
                max_iter: Some(2),
                seed: 42,
                quiet: true,
            })
            .unwrap();
            assert_eq!(files::load_vocab(&output).unwrap(), vocab);
            vocab
        };
        let fast = train(SurfDetector::FastHessian, "fast.egv");
        let gauss = train(SurfDetector::GaussianHessian, "gauss.egv");
        assert_eq!(fast.kind, DescriptorKind::PAPER);
        assert_eq!(gauss.kind.name(), "surf128-gauss");
        assert_eq!(
            gauss.kind.surf_settings().map(|s| s.4),
            Some(SurfDetector::GaussianHessian)
        );
        // The detector really ran: fewer keypoints at the same threshold.
        assert!(
            gauss.stats.descriptors_extracted < fast.stats.descriptors_extracted,
            "{} against {}",
            gauss.stats.descriptors_extracted,
            fast.stats.descriptors_extracted
        );
    }

    /// Memory bounds change how the photos are read, not the vocabulary: a second reading
    /// for the marginals gives the vocabulary of one, and a descriptor budget lowers the
    /// per-image cap to fit.
    #[test]
    fn bounded_memory_training_reads_twice_to_the_same_vocabulary() {
        let dir = tempfile::tempdir().unwrap();
        let photos = crate::tests::data().join("photos/opencv");
        let train = |per_image: usize, max_descriptors: usize, max_held: usize| {
            run(&TrainCmd {
                folders: vec![photos.clone()],
                output: dir.path().join("v.egv"),
                k: 8,
                descriptor: Descriptor::Surf128,
                orientation: SurfOrientation::Isotropic,
                layout: SurfLayout::Surf,
                detector: SurfDetector::FastHessian,
                per_image,
                max_descriptors,
                max_held,
                max_side: 320,
                max_images: 4,
                hessian_threshold: None,
                max_iter: Some(2),
                seed: 42,
                quiet: true,
            })
            .unwrap()
        };
        let held = train(50, 0, 2_000_000);
        let reread = train(50, 0, 0);
        assert_eq!(reread.centroids, held.centroids);
        assert_eq!(reread.marginals, held.marginals);
        assert_eq!(reread.stats.descriptors_trained, 4 * 50);
        // A budget of 80 descriptors over 4 images: 20 from each.
        let budget = train(50, 80, 0);
        assert_eq!(budget.stats.descriptors_trained, 4 * 20);
        assert_eq!(per_image_cap(863, 5_000_000, 100_000), 50);
        assert_eq!(per_image_cap(863, 5_000_000, 150), 863);
        assert_eq!(per_image_cap(0, 10, 3), 3);
        assert_eq!(per_image_cap(863, 10, 100), 1);
        assert_eq!(per_image_cap(863, 0, 100), 863);
    }
}
