//! The intermediate types every stage exchanges: the same types travel through channels in
//! the driver and through files between stand-alone stage commands.

use serde::{Deserialize, Serialize};

/// Which local descriptor a vocabulary (and so every frame quantised with it) uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum DescriptorKind {
    /// Our SURF (Bay et al. 2008). `extended` gives 128-d descriptors (the paper's choice),
    /// otherwise 64-d; `upright` skips orientation assignment.
    Surf {
        /// 128-d descriptors (sums split by sign) instead of 64-d.
        extended: bool,
        /// No dominant orientation: faster, not rotation invariant.
        upright: bool,
    },
    /// OpenCV's SIFT, 128-d.
    Sift,
}

impl DescriptorKind {
    /// The paper's descriptor: 128-d extended SURF with orientation.
    pub const PAPER: DescriptorKind = DescriptorKind::Surf {
        extended: true,
        upright: false,
    };

    /// Length of one descriptor of this kind.
    // A descriptor length is never zero, so an `is_empty` would be meaningless.
    #[allow(clippy::len_without_is_empty)]
    pub fn len(&self) -> usize {
        match self {
            DescriptorKind::Surf { extended: true, .. } => 128,
            DescriptorKind::Surf {
                extended: false, ..
            } => 64,
            DescriptorKind::Sift => 128,
        }
    }

    /// A short human-readable name ("surf128", "surf64-upright", "sift").
    pub fn name(&self) -> String {
        match self {
            DescriptorKind::Surf { extended, upright } => format!(
                "surf{}{}",
                if *extended { 128 } else { 64 },
                if *upright { "-upright" } else { "" }
            ),
            DescriptorKind::Sift => "sift".to_string(),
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
