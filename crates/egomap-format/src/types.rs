//! The intermediate types every stage exchanges: the same types travel through channels in
//! the driver and through files between stand-alone stage commands.

use serde::{Deserialize, Serialize};

/// How our SURF measures a keypoint's dominant orientation (`egomap_surf::Orientation`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[non_exhaustive]
pub enum SurfOrientation {
    /// Scharr-weighted gradients at s/2 (egomap-surf's default; more
    /// rotation invariant than OpenCV's, docs/surf.md).
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Scharr gradients at s/2, 1° window steps: more rotation invariant (docs/surf.md)"
        )
    )]
    #[default]
    Isotropic,
    /// OpenCV's Haar wavelets.
    #[cfg_attr(
        feature = "clap",
        value(help = "OpenCV's Haar wavelets (OpenCV's angles)")
    )]
    Haar,
    /// Gradients of the Gaussian pyramid at 1.5s (egomap-surf's `Orientation::Gaussian`):
    /// the most rotation invariant, with [`SurfLayout::Gaussian`] (docs/surf.md). Last, so
    /// that files written before it keep their meaning.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Gradients of a Gaussian pyramid at 1.5s: the most rotation invariant, with `--layout gaussian` (matching at 15-135° 0.83-0.87 of the 0° score on building, 0.94 on graf1, docs/surf.md); with the Gaussian detector about 2.5x Fast-Hessian's CPU time"
        )
    )]
    Gaussian,
}

/// Which descriptor our SURF computes from the oriented window (`egomap_surf::Descriptor`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[non_exhaustive]
pub enum SurfLayout {
    /// SURF's 4x4 disjoint subregions (Bay et al. 2008, as OpenCV).
    #[cfg_attr(
        feature = "clap",
        value(help = "SURF's 4x4 disjoint subregions (Bay et al., as OpenCV)")
    )]
    #[default]
    Surf,
    /// M-SURF's overlapping Gaussian-weighted subregions (Agrawal et al. 2008, as OpenSURF).
    #[cfg_attr(
        feature = "clap",
        value(
            help = "M-SURF: overlapping Gaussian-weighted subregions (Agrawal et al. 2008); matches better under viewpoint change, blur and noise, ~1.2x the time (docs/surf.md)"
        )
    )]
    #[cfg_attr(feature = "clap", value(name = "msurf"))]
    MSurf,
    /// SURF's subregions on gradients of the Gaussian pyramid at the keypoint's scale,
    /// sampled on the rotated grid (egomap-surf's `Descriptor::Gaussian`). Last, as above.
    #[cfg_attr(
        feature = "clap",
        value(
            help = "SURF's subregions on Gaussian-pyramid gradients sampled on the rotated grid; use with `--orientation gaussian` (and best with `--detector gaussian-hessian`)"
        )
    )]
    Gaussian,
}

/// Which detector our SURF finds keypoints with (`egomap_surf::Detector`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[non_exhaustive]
pub enum SurfDetector {
    /// SURF's Fast-Hessian box filters (Bay et al. 2008; OpenCV's keypoints).
    #[cfg_attr(
        feature = "clap",
        value(
            help = "SURF's Fast-Hessian box filters: OpenCV's keypoints, what every result in docs/results.md used"
        )
    )]
    #[default]
    FastHessian,
    /// Retired: the first Gaussian-Hessian detector, whose Hessian came from
    /// plain `[1, -2, 1]` stencils. Its keypoints are no longer computed, so a vocabulary that
    /// records it is refused (retrain it) rather than fed different keypoints. Named
    /// "-gauss1".
    #[cfg_attr(feature = "clap", value(skip))]
    GaussianHessianV1,
    /// The determinant of the Hessian from Gaussian derivatives on a Gaussian pyramid, with
    /// rotation-covariant stencils: much more repeatable under rotation, ~1.4x the CPU, fewer
    /// keypoints at the same threshold, weaker under blur (docs/surf.md, "The detector").
    /// (Index 2: index 1 is the retired first version.)
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Gaussian-derivative Hessian: repeatability at 15-135° rotations 0.83-0.86 instead of 0.42-0.55 on building and graf1 (docs/surf.md), at ~1.4x the CPU, about half the keypoints at the same --hessian-threshold, and weaker under blur"
        )
    )]
    GaussianHessian,
    /// [`SurfDetector::GaussianHessian`] on the image doubled first (SIFT's doubled base):
    /// the same scales sampled twice as finely, other keypoints, more rotation invariant on
    /// natively rotated images, ~4x the detector's pixels (docs/surf.md, "The doubled base").
    /// Index 3, named "-gauss2x".
    #[cfg_attr(
        feature = "clap",
        value(
            help = "Gaussian-derivative Hessian on the image doubled first (SIFT's doubled base): the same scales sampled twice as finely; with --orientation gaussian --layout gaussian the most rotation invariant (docs/surf.md, \"The doubled base\"), at ~4x the detector's pixels"
        )
    )]
    GaussianHessianDoubled,
}

/// Which local descriptor a vocabulary (and so every frame quantised with it) uses. Frames
/// are quantised with exactly the features their vocabulary was trained on, so everything
/// that changes a descriptor is recorded here.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum DescriptorKind {
    /// Our SURF (Bay et al. 2008) with the default orientation ([`SurfOrientation::Isotropic`])
    /// and layout ([`SurfLayout::Surf`]). `extended` gives 128-d descriptors (the paper's
    /// choice), otherwise 64-d; `upright` skips orientation assignment.
    Surf {
        /// 128-d descriptors (sums split by sign) instead of 64-d.
        extended: bool,
        /// No dominant orientation: faster, not rotation invariant.
        upright: bool,
    },
    /// OpenCV's SIFT, 128-d.
    Sift,
    /// Our SURF with another orientation method or descriptor layout. Build it with
    /// [`DescriptorKind::surf`], which gives [`DescriptorKind::Surf`] for the defaults, so
    /// that one set of features has one kind. (A variant of its own, after the others,
    /// keeps vocabulary files written before it readable: they hold `Surf` or `Sift`.)
    SurfVariant {
        /// 128-d descriptors instead of 64-d.
        extended: bool,
        /// No dominant orientation (the orientation method then changes nothing).
        upright: bool,
        /// How the dominant orientation is measured.
        orientation: SurfOrientation,
        /// Which descriptor is computed.
        layout: SurfLayout,
    },
    /// Our SURF on keypoints from another detector than Fast-Hessian. Build it with
    /// [`DescriptorKind::surf`], which gives this variant only for a detector other than
    /// [`SurfDetector::FastHessian`], so that every Fast-Hessian kind keeps the form (and the
    /// bytes, name and vocabulary fingerprint) it had before detectors were recorded. (Last,
    /// for the same reason as `SurfVariant`.)
    SurfDetected {
        /// 128-d descriptors instead of 64-d.
        extended: bool,
        /// No dominant orientation (the orientation method then changes nothing).
        upright: bool,
        /// How the dominant orientation is measured.
        orientation: SurfOrientation,
        /// Which descriptor is computed.
        layout: SurfLayout,
        /// Which detector finds the keypoints.
        detector: SurfDetector,
    },
}

impl DescriptorKind {
    /// The paper's descriptor: 128-d extended SURF with orientation.
    pub const PAPER: DescriptorKind = DescriptorKind::Surf {
        extended: true,
        upright: false,
    };

    /// Our SURF with these settings, in its one canonical form: `Surf` for the default
    /// orientation, layout and detector, `SurfVariant` for another orientation or layout with
    /// Fast-Hessian, `SurfDetected` for any other detector. Upright keypoints have no
    /// orientation, so the method is recorded as the default then.
    pub fn surf(
        extended: bool,
        upright: bool,
        orientation: SurfOrientation,
        layout: SurfLayout,
        detector: SurfDetector,
    ) -> DescriptorKind {
        let orientation = if upright {
            SurfOrientation::default()
        } else {
            orientation
        };
        if detector != SurfDetector::FastHessian {
            DescriptorKind::SurfDetected {
                extended,
                upright,
                orientation,
                layout,
                detector,
            }
        } else if orientation == SurfOrientation::default() && layout == SurfLayout::default() {
            DescriptorKind::Surf { extended, upright }
        } else {
            DescriptorKind::SurfVariant {
                extended,
                upright,
                orientation,
                layout,
            }
        }
    }

    /// For our SURF kinds: `(extended, upright, orientation, layout, detector)`; `None` for
    /// SIFT.
    pub fn surf_settings(&self) -> Option<(bool, bool, SurfOrientation, SurfLayout, SurfDetector)> {
        match *self {
            DescriptorKind::Surf { extended, upright } => Some((
                extended,
                upright,
                SurfOrientation::default(),
                SurfLayout::default(),
                SurfDetector::FastHessian,
            )),
            DescriptorKind::SurfVariant {
                extended,
                upright,
                orientation,
                layout,
            } => Some((
                extended,
                upright,
                orientation,
                layout,
                SurfDetector::FastHessian,
            )),
            DescriptorKind::SurfDetected {
                extended,
                upright,
                orientation,
                layout,
                detector,
            } => Some((extended, upright, orientation, layout, detector)),
            DescriptorKind::Sift => None,
        }
    }

    /// Length of one descriptor of this kind.
    // A descriptor length is never zero, so an `is_empty` would be meaningless.
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        match self.surf_settings() {
            Some((true, ..)) => 128,
            Some((false, ..)) => 64,
            None => 128,
        }
    }

    /// A short human-readable name ("surf128", "surf64-upright", "surf128-haar",
    /// "surf128-msurf", "surf128-gauss", "surf128-gaussori-gaussdesc-gauss", "sift").
    pub fn name(&self) -> String {
        match self.surf_settings() {
            Some((extended, upright, orientation, layout, detector)) => format!(
                "surf{}{}{}{}{}",
                if extended { 128 } else { 64 },
                if upright { "-upright" } else { "" },
                match orientation {
                    SurfOrientation::Isotropic => "",
                    SurfOrientation::Haar => "-haar",
                    SurfOrientation::Gaussian => "-gaussori",
                },
                match layout {
                    SurfLayout::Surf => "",
                    SurfLayout::MSurf => "-msurf",
                    SurfLayout::Gaussian => "-gaussdesc",
                },
                match detector {
                    SurfDetector::FastHessian => "",
                    SurfDetector::GaussianHessian => "-gauss",
                    SurfDetector::GaussianHessianV1 => "-gauss1",
                    SurfDetector::GaussianHessianDoubled => "-gauss2x",
                }
            ),
            None => "sift".to_string(),
        }
    }
}

impl std::fmt::Display for DescriptorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

/// Why an image was left out of vocabulary training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkippedImage {
    /// The image's path as given.
    pub path: String,
    /// What went wrong ("cannot decode: ...", "no features").
    pub reason: String,
}

/// Statistics of a vocabulary's training run, kept in the vocabulary file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingStats {
    /// Images that contributed descriptors.
    pub images_used: u64,
    /// Images skipped, with the reason for each.
    pub images_skipped: Vec<SkippedImage>,
    /// Images decoded fine but with no features (counted, not used).
    pub images_without_features: u64,
    /// Descriptors extracted in total (before sampling).
    pub descriptors_extracted: u64,
    /// Descriptors k-means was trained on (after sampling / subsampling).
    pub descriptors_trained: u64,
    /// Lloyd iterations run.
    pub iterations: u32,
    /// Final inertia (sum of squared distances to the assigned centroid).
    pub final_inertia: f64,
    /// Inertia after each iteration.
    pub inertia_history: Vec<f64>,
    /// Wall-clock seconds of training.
    pub seconds: f64,
}

/// A visual vocabulary: k centroids of one descriptor kind plus each word's training
/// marginal P(e_d = 1), which the map uses as the appearance prior of a new view.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Vocabulary {
    /// The descriptor the centroids live in.
    pub kind: DescriptorKind,
    /// Descriptor length (equals `kind.len()`).
    pub dim: u32,
    /// Number of words k.
    pub k: u32,
    /// Centroids, row-major, `k * dim` values.
    pub centroids: Vec<f32>,
    /// P(e_d = 1) for each word d: the fraction of training images in which d occurs.
    pub marginals: Vec<f64>,
    /// The seed training used.
    pub seed: u64,
    /// How training went.
    pub stats: TrainingStats,
}

impl Vocabulary {
    /// FNV-1a 64 over the size, descriptor, centroids and marginals: identifies the
    /// vocabulary in the files made with it ([`crate::Dims::vocab_fingerprint`]) and in maps.
    /// Never 0 in practice (0 means "not recorded" in file headers).
    pub fn fingerprint(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut eat = |bytes: &[u8]| {
            for &b in bytes {
                h ^= b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        };
        eat(&self.k.to_le_bytes());
        eat(&self.dim.to_le_bytes());
        eat(self.kind.name().as_bytes());
        for c in &self.centroids {
            eat(&c.to_bits().to_le_bytes());
        }
        for m in &self.marginals {
            eat(&m.to_bits().to_le_bytes());
        }
        h
    }
}

/// One processed frame's observation z_t: the set of visual words present.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameObservation {
    /// Index of the frame in the source video (0-based, counting every decoded frame).
    pub frame_index: u64,
    /// Presentation time in seconds from the start of the video.
    pub timestamp: f64,
    /// Sorted, unique word ids present in the frame.
    pub words: Vec<u32>,
    /// Optional per-word counts, parallel to `words` (None when not requested).
    pub counts: Option<Vec<u32>>,
    /// Number of local features detected in the frame.
    pub features: u32,
}

/// Description of the source a per-frame stream came from (the preamble of frame files).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SourceInfo {
    /// Path or name of the video / image folder.
    pub source: String,
    /// Width of decoded frames, pixels.
    pub width: u32,
    /// Height of decoded frames, pixels.
    pub height: u32,
    /// Native frame rate of the source, frames per second.
    pub fps: f64,
    /// Frame count reported by the container, when known.
    pub frame_count: Option<u64>,
    /// Rate at which frames were processed, frames per second (after striding).
    pub processed_fps: f64,
}

/// Visit or transition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SegmentKind {
    /// The user stays at a station.
    Visit,
    /// The user walks between stations.
    Transition,
}

impl SegmentKind {
    /// "visit" or "transition", as in the annotation CSV.
    pub fn as_str(&self) -> &'static str {
        match self {
            SegmentKind::Visit => "visit",
            SegmentKind::Transition => "transition",
        }
    }
}

/// A contiguous run of frames of one kind. Frames are inclusive at both ends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// First frame index of the segment.
    pub start_frame: u64,
    /// Last frame index of the segment (inclusive).
    pub end_frame: u64,
    /// Visit or transition.
    pub kind: SegmentKind,
    /// Station label (ground truth) for visits; None for transitions and predictions.
    pub label: Option<String>,
}

/// Per-frame output of motion segmentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionFrame {
    /// Index of the frame (the second frame of the tracked pair).
    pub frame_index: u64,
    /// Timestamp, seconds.
    pub timestamp: f64,
    /// Fitted zoom β*_t of this frame pair.
    pub beta_star: f64,
    /// Smoothed zoom β̂_t.
    pub beta_hat: f64,
    /// Grid cells whose corners tracked (0 means β* fell back).
    pub tracked_cells: u16,
    /// Raw (pre-clean-up) label: β̂ above the threshold means transition.
    pub raw_label: SegmentKind,
}

/// Summary written at the end of a motion file: the cleaned-up segments.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MotionSummary {
    /// Visits and transitions after the minimum-duration clean-up, covering every frame.
    pub segments: Vec<Segment>,
    /// Frame pairs where no cell tracked and β* fell back to 1.
    pub fallback_frames: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surf_kinds_have_one_canonical_form_and_a_name() {
        use SurfDetector as D;
        use SurfLayout as L;
        use SurfOrientation as O;
        assert_eq!(
            DescriptorKind::surf(true, false, O::Isotropic, L::Surf, D::FastHessian),
            DescriptorKind::PAPER
        );
        // Upright keypoints have no orientation: the method is not part of the kind.
        assert_eq!(
            DescriptorKind::surf(false, true, O::Haar, L::Surf, D::FastHessian),
            DescriptorKind::Surf {
                extended: false,
                upright: true
            }
        );
        let haar = DescriptorKind::surf(true, false, O::Haar, L::Surf, D::FastHessian);
        let msurf = DescriptorKind::surf(true, false, O::Isotropic, L::MSurf, D::FastHessian);
        assert!(matches!(haar, DescriptorKind::SurfVariant { .. }));
        assert_ne!(haar, DescriptorKind::PAPER);
        assert_ne!(haar, msurf);
        assert_eq!(
            haar.surf_settings(),
            Some((true, false, O::Haar, L::Surf, D::FastHessian))
        );
        let names: Vec<String> = [
            DescriptorKind::PAPER,
            haar,
            msurf,
            DescriptorKind::surf(false, true, O::Isotropic, L::MSurf, D::FastHessian),
            DescriptorKind::Sift,
        ]
        .iter()
        .map(|k| k.name())
        .collect();
        assert_eq!(
            names,
            [
                "surf128",
                "surf128-haar",
                "surf128-msurf",
                "surf64-upright-msurf",
                "sift"
            ]
        );
        assert_eq!(msurf.len(), 128);
        assert_eq!(
            DescriptorKind::surf(false, false, O::Haar, L::MSurf, D::FastHessian).len(),
            64
        );
    }

    #[test]
    fn the_detector_is_part_of_the_kind_only_when_not_fast_hessian() {
        use SurfDetector as D;
        use SurfLayout as L;
        use SurfOrientation as O;
        let gauss = DescriptorKind::surf(true, false, O::Isotropic, L::Surf, D::GaussianHessian);
        assert_eq!(
            gauss,
            DescriptorKind::SurfDetected {
                extended: true,
                upright: false,
                orientation: O::Isotropic,
                layout: L::Surf,
                detector: D::GaussianHessian,
            }
        );
        assert_ne!(gauss, DescriptorKind::PAPER);
        assert_eq!(
            gauss.surf_settings(),
            Some((true, false, O::Isotropic, L::Surf, D::GaussianHessian))
        );
        assert_eq!(
            DescriptorKind::PAPER.surf_settings().map(|s| s.4),
            Some(D::FastHessian)
        );
        // Upright: the orientation method is still dropped.
        assert_eq!(
            DescriptorKind::surf(false, true, O::Haar, L::MSurf, D::GaussianHessian),
            DescriptorKind::surf(false, true, O::Isotropic, L::MSurf, D::GaussianHessian)
        );
        let names: Vec<String> = [
            gauss,
            DescriptorKind::surf(true, false, O::Haar, L::MSurf, D::GaussianHessian),
            DescriptorKind::surf(false, true, O::Haar, L::Surf, D::GaussianHessian),
            DescriptorKind::surf(true, false, O::Isotropic, L::MSurf, D::GaussianHessian),
        ]
        .iter()
        .map(|k| k.name())
        .collect();
        assert_eq!(
            names,
            [
                "surf128-gauss",
                "surf128-haar-msurf-gauss",
                "surf64-upright-gauss",
                "surf128-msurf-gauss"
            ]
        );
        assert_eq!(gauss.len(), 128);
        assert_eq!(
            DescriptorKind::surf(false, false, O::Haar, L::Surf, D::GaussianHessian).len(),
            64
        );
        // Every Fast-Hessian kind keeps its pre-detector form, so its bytes, name and the
        // fingerprint of vocabularies made with it do not change.
        for extended in [false, true] {
            for upright in [false, true] {
                for o in [O::Isotropic, O::Haar] {
                    for l in [L::Surf, L::MSurf] {
                        let k = DescriptorKind::surf(extended, upright, o, l, D::FastHessian);
                        assert!(!matches!(k, DescriptorKind::SurfDetected { .. }), "{k}");
                        assert!(!k.name().contains("gauss"), "{k}");
                        let g = DescriptorKind::surf(extended, upright, o, l, D::GaussianHessian);
                        assert_eq!(g.name(), format!("{k}-gauss"));
                        assert_eq!(g.len(), k.len());
                    }
                }
            }
        }
    }

    /// Vocabulary files written before `SurfVariant` existed hold this enum: they must
    /// decode to the same kinds, and today's `Surf` and `Sift` must encode to the same bytes.
    #[derive(Serialize, Deserialize)]
    enum KindBeforeVariants {
        Surf { extended: bool, upright: bool },
        Sift,
    }

    #[test]
    fn files_from_before_the_variants_still_read() {
        let cfg = bincode::config::standard();
        let pairs = [
            (
                KindBeforeVariants::Surf {
                    extended: true,
                    upright: false,
                },
                DescriptorKind::PAPER,
            ),
            (
                KindBeforeVariants::Surf {
                    extended: false,
                    upright: true,
                },
                DescriptorKind::Surf {
                    extended: false,
                    upright: true,
                },
            ),
            (KindBeforeVariants::Sift, DescriptorKind::Sift),
        ];
        for (old, new) in pairs {
            let bytes = bincode::serde::encode_to_vec(&old, cfg).unwrap();
            assert_eq!(bytes, bincode::serde::encode_to_vec(new, cfg).unwrap());
            let (back, _): (DescriptorKind, usize) =
                bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
            assert_eq!(back, new);
        }
        let v = DescriptorKind::surf(
            true,
            false,
            SurfOrientation::Haar,
            SurfLayout::MSurf,
            SurfDetector::FastHessian,
        );
        let bytes = bincode::serde::encode_to_vec(v, cfg).unwrap();
        let (back, _): (DescriptorKind, usize) =
            bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!(back, v);
    }

    /// Vocabulary files written after `SurfVariant` and before detectors were recorded hold
    /// this enum (its variants and fields, in this order).
    #[derive(Serialize, Deserialize)]
    enum KindBeforeDetectors {
        Surf {
            extended: bool,
            upright: bool,
        },
        Sift,
        SurfVariant {
            extended: bool,
            upright: bool,
            orientation: OrientationBeforeDetectors,
            layout: LayoutBeforeDetectors,
        },
    }

    #[derive(Serialize, Deserialize, Clone, Copy)]
    enum OrientationBeforeDetectors {
        Isotropic,
        Haar,
    }

    #[derive(Serialize, Deserialize, Clone, Copy)]
    enum LayoutBeforeDetectors {
        Surf,
        MSurf,
    }

    #[test]
    fn files_from_before_the_detectors_still_read() {
        use LayoutBeforeDetectors as OL;
        use OrientationBeforeDetectors as OO;
        let cfg = bincode::config::standard();
        let mut pairs = vec![(KindBeforeDetectors::Sift, DescriptorKind::Sift)];
        for extended in [false, true] {
            for upright in [false, true] {
                pairs.push((
                    KindBeforeDetectors::Surf { extended, upright },
                    DescriptorKind::Surf { extended, upright },
                ));
                for (oo, o) in [
                    (OO::Isotropic, SurfOrientation::Isotropic),
                    (OO::Haar, SurfOrientation::Haar),
                ] {
                    for (ol, l) in [(OL::Surf, SurfLayout::Surf), (OL::MSurf, SurfLayout::MSurf)] {
                        if upright && matches!(oo, OO::Haar) {
                            continue; // never written: `surf` drops upright orientations
                        }
                        let new = DescriptorKind::surf(
                            extended,
                            upright,
                            o,
                            l,
                            SurfDetector::FastHessian,
                        );
                        let old = match new {
                            DescriptorKind::Surf { .. } => {
                                KindBeforeDetectors::Surf { extended, upright }
                            }
                            _ => KindBeforeDetectors::SurfVariant {
                                extended,
                                upright,
                                orientation: oo,
                                layout: ol,
                            },
                        };
                        pairs.push((old, new));
                    }
                }
            }
        }
        for (old, new) in pairs {
            let bytes = bincode::serde::encode_to_vec(&old, cfg).unwrap();
            // Today's Fast-Hessian kinds encode to exactly the old bytes ...
            assert_eq!(
                bytes,
                bincode::serde::encode_to_vec(new, cfg).unwrap(),
                "{new}"
            );
            // ... and the old bytes decode to them.
            let (back, used): (DescriptorKind, usize) =
                bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
            assert_eq!((back, used), (new, bytes.len()));
        }
        // The new variant: index 3 (after Surf, Sift, SurfVariant), fields in order; the
        // detector's index 2 (index 1 is the retired first Gaussian detector).
        let g = DescriptorKind::surf(
            true,
            false,
            SurfOrientation::Haar,
            SurfLayout::MSurf,
            SurfDetector::GaussianHessian,
        );
        let bytes = bincode::serde::encode_to_vec(g, cfg).unwrap();
        assert_eq!(bytes, [3, 1, 0, 1, 1, 2]);
        let (back, _): (DescriptorKind, usize) =
            bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!(back, g);
        // Files of the first Gaussian detector (index 1) read as the retired variant, not as
        // today's detector.
        let (old, _): (DescriptorKind, usize) =
            bincode::serde::decode_from_slice(&[3, 1, 0, 1, 1, 1], cfg).unwrap();
        assert_eq!(
            old.surf_settings().map(|s| s.4),
            Some(SurfDetector::GaussianHessianV1)
        );
        assert_eq!(old.name(), "surf128-haar-msurf-gauss1");
        // A detector this build does not know (index 4) is a decode error, not a wrong kind.
        assert!(
            bincode::serde::decode_from_slice::<DescriptorKind, _>(&[3, 1, 0, 1, 1, 4], cfg)
                .is_err()
        );
    }

    /// The Gaussian orientation and layout came after every file so far: they take the next
    /// variant index (2), so older files keep their meaning, and they are named.
    #[test]
    fn the_gaussian_methods_take_new_indices_and_names() {
        use SurfDetector as D;
        use SurfLayout as L;
        use SurfOrientation as O;
        let cfg = bincode::config::standard();
        let all = DescriptorKind::surf(true, false, O::Gaussian, L::Gaussian, D::GaussianHessian);
        assert_eq!(all.name(), "surf128-gaussori-gaussdesc-gauss");
        assert_eq!(
            bincode::serde::encode_to_vec(all, cfg).unwrap(),
            [3, 1, 0, 2, 2, 2]
        );
        let fast = DescriptorKind::surf(false, false, O::Gaussian, L::Surf, D::FastHessian);
        assert!(matches!(fast, DescriptorKind::SurfVariant { .. }));
        assert_eq!(fast.name(), "surf64-gaussori");
        assert_eq!(fast.len(), 64);
        assert_eq!(
            bincode::serde::encode_to_vec(fast, cfg).unwrap(),
            [2, 0, 0, 2, 0]
        );
        for k in [all, fast] {
            let bytes = bincode::serde::encode_to_vec(k, cfg).unwrap();
            let (back, _): (DescriptorKind, usize) =
                bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
            assert_eq!(back, k);
        }
        // Upright: no orientation, so a Gaussian one is not recorded; the layout is.
        assert_eq!(
            DescriptorKind::surf(true, true, O::Gaussian, L::Gaussian, D::FastHessian).name(),
            "surf128-upright-gaussdesc"
        );
    }

    /// The doubled-base detector came after every file so far: it takes the next detector
    /// index (3), so index 2 keeps meaning the undoubled one, and it is named "-gauss2x".
    #[test]
    fn the_doubled_base_detector_takes_the_next_index_and_a_name() {
        use SurfDetector as D;
        use SurfLayout as L;
        use SurfOrientation as O;
        let cfg = bincode::config::standard();
        let doubled = DescriptorKind::surf(
            true,
            false,
            O::Gaussian,
            L::Gaussian,
            D::GaussianHessianDoubled,
        );
        assert!(matches!(doubled, DescriptorKind::SurfDetected { .. }));
        assert_eq!(doubled.name(), "surf128-gaussori-gaussdesc-gauss2x");
        assert_eq!(doubled.len(), 128);
        let bytes = bincode::serde::encode_to_vec(doubled, cfg).unwrap();
        assert_eq!(bytes, [3, 1, 0, 2, 2, 3]);
        let (back, used): (DescriptorKind, usize) =
            bincode::serde::decode_from_slice(&bytes, cfg).unwrap();
        assert_eq!((back, used), (doubled, bytes.len()));
        // Another kind than the undoubled detector's, by value, name and bytes.
        let plain = DescriptorKind::surf(true, false, O::Gaussian, L::Gaussian, D::GaussianHessian);
        assert_ne!(doubled, plain);
        assert_ne!(doubled.name(), plain.name());
        assert_eq!(
            bincode::serde::encode_to_vec(plain, cfg).unwrap(),
            [3, 1, 0, 2, 2, 2]
        );
        assert_eq!(
            DescriptorKind::surf(false, true, O::Haar, L::Surf, D::GaussianHessianDoubled).name(),
            "surf64-upright-gauss2x"
        );
    }
}
