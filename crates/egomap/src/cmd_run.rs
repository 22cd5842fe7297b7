//! `egomap run`: the flags of the whole pipeline over one or more videos
//! ([`egomap_pipeline::run`]).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Result;
use clap::Args;
use egomap_pipeline::report::{LogMode, Reporter};
use egomap_pipeline::run::{RunParams, RunSummary};

use crate::mapargs::MapArgs;

/// Flags of `egomap run`.
#[derive(Debug, Args)]
pub struct RunCmd {
    /// Videos (or image-sequence folders), in order; they continue one map. With --join:
    /// the video files of one recording.
    #[arg(required = true)]
    pub videos: Vec<PathBuf>,
    /// The videos are the chapters of one recording, in order, and are read as one video:
    /// frame numbers and times run on across the files, and a visit that spans a split stays
    /// one visit. For cameras that split long recordings into files (GoPros start a new one
    /// every 4 GB: GH010042.MP4, GH020042.MP4, ...). One --gt then covers the whole
    /// recording; for several recordings, run once per recording, continuing with --map.
    /// A --resume must be given the same videos, joined or not, as the run it continues.
    #[arg(long)]
    pub join: bool,
    /// The vocabulary (.egv).
    #[arg(long)]
    pub vocab: PathBuf,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Continue this existing map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Ground-truth annotation CSVs, one per video in the same order (one for the whole
    /// recording with --join): evaluate too.
    #[arg(long, num_args = 1..)]
    pub gt: Vec<PathBuf>,
    /// Use the ground-truth segments instead of motion segmentation (manual segmentation).
    #[arg(long, requires = "gt")]
    pub manual_segmentation: bool,
    /// Bag-of-words rate, frames per second (0: every frame; motion runs on every frame).
    #[arg(long, default_value_t = 5.0, value_parser = crate::options::rate)]
    pub rate: f64,
    /// Decode frames with the long side capped at this many pixels.
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Keep at most this many strongest features per bag-of-words frame (0: all). The
    /// nearest-word search and SURF's descriptors cost in proportion: on feature-rich
    /// footage a cap halves the run's CPU (docs/benchmarks.md).
    #[arg(long, default_value_t = 0)]
    pub max_features: usize,
    /// Frame rate of an image-sequence folder, frames per second: its images carry none (a
    /// video's declared rate is used; this only for a video that declares none). Times are
    /// in seconds throughout (the motion smoothing, the minimum visit and transition
    /// durations, --rate), so give the rate the images were taken or extracted at.
    #[arg(long, default_value_t = 25.0, value_parser = crate::options::positive_fps)]
    pub folder_fps: f64,
    /// Keep every stage's intermediate file in OUTPUT/intermediates.
    #[arg(long)]
    pub keep_intermediates: bool,
    /// Continue an interrupted or failed run in OUTPUT: from the last visit boundary.
    #[arg(long)]
    pub resume: bool,
    /// Save a checkpoint at the first visit boundary after every this many seconds of video
    /// (0: at every visit boundary), so that a kill or a power cut loses at most about this
    /// much video (`--resume` continues from it). A checkpoint saves the map and the CSVs,
    /// about as long as a few frames take at 2 minutes' interval; the results are the same
    /// whatever the interval.
    #[arg(long, default_value_t = 120.0, value_parser = crate::options::non_negative)]
    pub checkpoint_every: f64,
    /// No progress bars (warnings still go to stderr).
    #[arg(short, long)]
    pub quiet: bool,
    /// Print progress and results as JSON objects, one per line, on stdout (for scripts).
    #[arg(long, conflicts_with = "quiet")]
    pub log_json: bool,
    /// Do not write OUTPUT/report.html, the page showing what the map learnt (`egomap
    /// report OUTPUT` writes it later; keyframes are kept either way).
    #[arg(long)]
    pub no_report: bool,
    /// Motion threshold on the smoothed zoom β̂: frames above it are transitions (paper §5)
    /// [default: 1.008, as `egomap segment --motion-threshold`]. A --resume must be given
    /// the same value as the run it continues.
    #[arg(long, value_parser = crate::options::finite)]
    pub motion_threshold: Option<f64>,
    #[command(flatten)]
    pub model: MapArgs,
}

impl RunCmd {
    /// The reporting mode these flags ask for.
    pub fn log_mode(&self) -> LogMode {
        if self.log_json {
            LogMode::Json
        } else if self.quiet {
            LogMode::Quiet
        } else {
            LogMode::Human
        }
    }

    /// The run these flags ask for.
    pub fn params(&self) -> RunParams {
        RunParams {
            videos: self.videos.clone(),
            join: self.join,
            vocab: self.vocab.clone(),
            output: self.output.clone(),
            map: self.map.clone(),
            gt: self.gt.clone(),
            manual_segmentation: self.manual_segmentation,
            rate: self.rate,
            max_side: self.max_side,
            max_features: self.max_features,
            folder_fps: self.folder_fps,
            keep_intermediates: self.keep_intermediates,
            resume: self.resume,
            checkpoint_every: self.checkpoint_every,
            no_report: self.no_report,
            motion_threshold: self.motion_threshold,
            model: self.model.model(),
        }
    }
}

/// Run `egomap run`.
pub fn run(cmd: &RunCmd) -> Result<RunSummary> {
    let reporter = Arc::new(Reporter::new(cmd.log_mode()));
    Ok(egomap_pipeline::run::run(&cmd.params(), &reporter)?)
}

/// Run `egomap run` with a fault plan, reporting to `reporter`.
#[cfg(test)]
pub fn run_with(
    cmd: &RunCmd,
    faults: &egomap_pipeline::faults::Faults,
    reporter: &Arc<Reporter>,
) -> Result<RunSummary> {
    Ok(egomap_pipeline::run::run_with(
        &cmd.params(),
        faults,
        reporter,
    )?)
}
