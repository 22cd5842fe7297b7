//! `egomap quantise`: a video to per-frame bags of visual words, streamed to a frames file.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use egomap_format::{FileKind, FrameObservation, PathPlan, StreamWriter};
use egomap_quantise::{QuantiseParams, QuantiseRun};

use egomap_pipeline::files;
use egomap_pipeline::progress::Progress;

/// Flags of `egomap quantise`.
#[derive(Debug, Args)]
pub struct QuantiseCmd {
    /// The video file (anything OpenCV+FFmpeg decodes) or image-sequence folder. Several
    /// video files: the chapters of one recording, in order, read as one video (as
    /// `egomap run --join`).
    #[arg(required = true)]
    pub videos: Vec<PathBuf>,
    /// The vocabulary file (.egv).
    #[arg(long)]
    pub vocab: PathBuf,
    /// Output frames file (.egq).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Frames per second to quantise (0: every frame).
    #[arg(long, default_value_t = 5.0, value_parser = crate::options::rate)]
    pub rate: f64,
    /// Shrink frames so that the long side is at most this many pixels (0: native size).
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Frame rate of an image-sequence folder, frames per second: its images carry none (a
    /// video's declared rate is used; this only for a video that declares none). The
    /// frames' timestamps and --rate are in seconds, so give the rate the images were
    /// taken or extracted at, the same as for `egomap segment`.
    #[arg(long, default_value_t = 25.0, value_parser = crate::options::positive_fps)]
    pub folder_fps: f64,
    /// Keep at most this many strongest features per frame (0: all).
    #[arg(long, default_value_t = 0)]
    pub max_features: usize,
    /// Also store how often each word occurs.
    #[arg(long)]
    pub counts: bool,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
}

impl QuantiseCmd {
    /// The quantisation parameters these flags describe.
    pub fn params(&self) -> QuantiseParams {
        files::quantise_params(
            self.rate,
            self.max_side,
            self.folder_fps,
            self.max_features,
            self.counts,
        )
    }
}

/// Run `egomap quantise`.
pub fn run(cmd: &QuantiseCmd) -> Result<()> {
    egomap_pipeline::interrupt::install();
    let mut plan = PathPlan::new();
    files::video_inputs(&mut plan, "VIDEO", &cmd.videos);
    plan.input("--vocab", &cmd.vocab)
        .output("-o", &cmd.output)
        .check()?;
    let vocab = files::load_vocab_for_quantising(&cmd.vocab)?;
    let run = QuantiseRun::open_chapters(&cmd.videos, &vocab, &cmd.params())?;
    let info = files::source_info(run.info());
    let mut writer = StreamWriter::<FrameObservation>::create(
        &cmd.output,
        FileKind::Frames,
        egomap_format::producer!(),
        files::vocab_dims(&vocab),
        &info,
    )?;
    let progress = Progress::new("quantise", run.expected_frames(), cmd.quiet);
    let result = run.run(
        |obs| -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
            if egomap_pipeline::interrupt::requested() {
                return Err("interrupted by a signal".into());
            }
            writer.write(&obs)?;
            progress.inc(1);
            Ok(())
        },
    );
    progress.finish();
    match result {
        Ok(report) => {
            writer.finish(&())?;
            warn_skipped(&report);
            println!(
                "wrote {}: {} frames from {} ({:.1} frames/s)",
                cmd.output.display(),
                writer_frames(&cmd.output)?,
                info.source,
                report.fps()
            );
            Ok(())
        }
        Err(failure) => {
            warn_skipped(&failure.report);
            let n = writer.records();
            let reason = failure.error.to_string();
            let partial = writer
                .finish_stopped(&(), &reason)
                .context("closing the partial output")?;
            Err(anyhow::Error::new(failure.error).context(format!(
                "quantising {} stopped after {n} frames; {} holds them and says where it \
                 stopped ({} is untouched); run the same command again to redo it",
                cmd.videos[0].display(),
                partial.display(),
                cmd.output.display()
            )))
        }
    }
}

/// Warnings for what a run skipped: folder images that did not decode, and the ends of
/// chapters that broke (printed whether the run finished or not).
fn warn_skipped(report: &egomap_quantise::RunReport) {
    for s in &report.skipped {
        eprintln!("egomap: warning: skipped frame {}: {}", s.index, s.reason);
    }
    if let Some(t) = &report.truncated {
        eprintln!(
            "egomap: warning: {}: decoder failed at frame {} ({}); the video ends at the last \
             decoded frame",
            t.path.display(),
            t.index,
            t.reason
        );
    }
    for s in &report.cut_chapters {
        eprintln!(
            "egomap: warning: {}: decoder failed at frame {} ({}); went on with the \
             next chapter",
            s.path.display(),
            s.index,
            s.reason
        );
    }
}

fn writer_frames(path: &std::path::Path) -> Result<u64> {
    let mut r = egomap_format::StreamReader::<FrameObservation>::open(path, FileKind::Frames)?;
    Ok(r.skip_to_end()?.records)
}
