//! `egomap segment`: the flags of finding visits and transitions from Lucas-Kanade zoom
//! ([`egomap_pipeline::segmenting`]), with the β̂ plot and the annotation-CSV export, and
//! what it prints.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use egomap_motion::MotionParams;
use egomap_pipeline::segmenting::{segment_video, SegmentParams};

/// Flags of `egomap segment`.
#[derive(Debug, Args)]
pub struct SegmentCmd {
    /// The video file or image-sequence folder. Several video files: the chapters of one
    /// recording, in order, read as one video (as `egomap run --join`).
    #[arg(required = true)]
    pub videos: Vec<PathBuf>,
    /// Output motion file (.egs): per-frame β*, β̂, label, and the segments.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also export the segments as an annotation CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Also draw β̂ and β* over time (PNG or SVG by extension; both when neither).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Ground-truth annotation CSV to shade on the plot.
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Decode frames with the long side capped at this many pixels (as `egomap run` and
    /// `egomap quantise` do, so the files agree); the segmenter then shrinks them to its
    /// processing width.
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Frame rate of an image-sequence folder, frames per second: its images carry none (a
    /// video's declared rate is used; this only for a video that declares none). The
    /// smoothing and the minimum visit and transition durations are in seconds, so give
    /// the rate the images were taken or extracted at.
    #[arg(long, default_value_t = 25.0, value_parser = crate::options::positive_fps)]
    pub folder_fps: f64,
    /// Motion threshold: frames whose smoothed zoom β̂ exceeds it are transitions (paper
    /// §5: 1.008) [default: 1.008]. (The map's threshold, which decides new stations, is
    /// another one.)
    #[arg(long, value_parser = crate::options::finite)]
    pub motion_threshold: Option<f64>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

impl SegmentCmd {
    /// The segmentation these flags ask for.
    pub fn params(&self) -> SegmentParams {
        let mut motion = MotionParams::default();
        if let Some(t) = self.motion_threshold {
            motion.threshold = t;
        }
        SegmentParams {
            videos: self.videos.clone(),
            output: self.output.clone(),
            csv: self.csv.clone(),
            plot: self.plot.clone(),
            gt: self.gt.clone(),
            max_side: self.max_side,
            folder_fps: self.folder_fps,
            motion,
            quiet: self.quiet,
        }
    }
}

/// Run `egomap segment` ([`egomap_pipeline::segmenting::segment_video`]) and say what it
/// did.
pub fn run(cmd: &SegmentCmd) -> Result<()> {
    let r = segment_video(&cmd.params(), &mut |w| eprintln!("egomap: warning: {w}"))?;
    let transitions = r
        .summary
        .segments
        .iter()
        .filter(|s| s.kind == egomap_format::SegmentKind::Transition)
        .count();
    println!(
        "wrote {}: {} frames, {} segments ({transitions} transitions), {} frames without tracking",
        cmd.output.display(),
        r.frames,
        r.summary.segments.len(),
        r.summary.fallback_frames
    );
    Ok(())
}
