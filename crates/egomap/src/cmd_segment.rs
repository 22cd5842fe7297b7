//! `egomap segment`: visits versus transitions from Lucas-Kanade zoom, with the β̂ plot and
//! the annotation-CSV export.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use egomap_format::{FileKind, MotionFrame, PathPlan, StreamWriter};
use egomap_motion::MotionParams;
use egomap_opencv::reader::FrameReader;

use egomap_pipeline::progress::Progress;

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

/// Run `egomap segment`.
pub fn run(cmd: &SegmentCmd) -> Result<()> {
    egomap_pipeline::interrupt::install();
    let mut params = MotionParams::default();
    if let Some(t) = cmd.motion_threshold {
        params.threshold = t;
    }
    params.validate()?;
    if let (Some(gt), None) = (&cmd.gt, &cmd.plot) {
        anyhow::bail!(
            "--gt {}: the ground truth is only drawn on the plot; give --plot too, or drop --gt",
            gt.display()
        );
    }
    let mut plan = PathPlan::new();
    egomap_pipeline::files::video_inputs(&mut plan, "VIDEO", &cmd.videos);
    if let Some(gt) = &cmd.gt {
        plan.input("--gt", gt);
    }
    plan.output("-o", &cmd.output);
    if let Some(csv) = &cmd.csv {
        plan.output("--csv", csv);
    }
    if let Some(p) = &cmd.plot {
        for p in egomap_pipeline::files::plot_paths(p) {
            plan.output("--plot", &p);
        }
    }
    plan.check()?;
    // The annotation is read before the first frame: a bad one fails at once.
    let truth = cmd
        .gt
        .as_deref()
        .map(egomap_motion::annotation::read_segments)
        .transpose()?;
    let reader = FrameReader::open_chapters(
        &cmd.videos,
        &egomap_pipeline::files::decode_params(cmd.max_side, cmd.folder_fps),
    )?;
    let info = reader.info().clone();
    let source = egomap_pipeline::files::source_info(&info);
    let mut writer = StreamWriter::<MotionFrame>::create(
        &cmd.output,
        FileKind::Motion,
        egomap_format::producer!(),
        egomap_format::Dims::default(),
        &source,
    )?;
    let mut seg = egomap_motion::MotionSegmenter::new(params.clone(), info.processed_fps)?;
    let progress = Progress::new("segment", info.frame_count, cmd.quiet);
    let mut frames = Vec::new();
    let mut failure: Option<anyhow::Error> = None;
    for item in reader {
        if egomap_pipeline::interrupt::requested() {
            failure = Some(anyhow::anyhow!("interrupted by a signal"));
            break;
        }
        let f = match item {
            Ok(f) => f,
            Err(e) if e.is_recoverable() => {
                eprintln!("egomap: warning: {e}");
                continue;
            }
            Err(e @ egomap_opencv::Error::DecoderFailed { .. }) => {
                // As `egomap run` and `quantise`: a truncated or damaged file ends there.
                eprintln!("egomap: warning: {e}; the video ends at the last decoded frame");
                break;
            }
            Err(e) => {
                failure = Some(e.into());
                break;
            }
        };
        let out = match seg.push(egomap_motion::GreyFrame {
            data: &f.data,
            width: f.width,
            height: f.height,
            frame_index: f.index,
            timestamp: f.timestamp,
        }) {
            Ok(o) => o,
            Err(e) => {
                failure = Some(e.into());
                break;
            }
        };
        writer.write(&out)?;
        if cmd.plot.is_some() {
            frames.push(out);
        }
        progress.inc(1);
    }
    progress.finish();
    let n = seg.frames();
    let summary = seg.finish();
    if let Some(e) = failure {
        let partial = writer.finish_stopped(&summary, &e.to_string())?;
        // The CSV and the plot are written only at the end: they stay as they were too.
        let mut kept = vec![cmd.output.clone()];
        kept.extend(cmd.csv.iter().cloned());
        kept.extend(
            cmd.plot
                .iter()
                .flat_map(|p| egomap_pipeline::files::plot_paths(p)),
        );
        let kept: Vec<String> = kept
            .iter()
            .filter(|p| p.exists())
            .map(|p| p.display().to_string())
            .collect();
        let kept = match kept.len() {
            0 => String::new(),
            1 => format!(" ({} is untouched)", kept[0]),
            _ => format!(" ({} are untouched)", kept.join(", ")),
        };
        return Err(e.context(format!(
            "segmenting {} stopped after {n} frames; {} holds them{kept}; run the same \
             command again to redo it",
            cmd.videos[0].display(),
            partial.display(),
        )));
    }
    if n < 2 {
        anyhow::bail!(
            "{}: {n} frame(s): motion needs at least two frames",
            cmd.videos[0].display()
        );
    }
    writer.finish(&summary)?;
    if let Some(csv) = &cmd.csv {
        egomap_motion::annotation::write_segments(csv, &summary.segments)?;
    }
    if let Some(p) = &cmd.plot {
        egomap_pipeline::figures::beta_plot(
            p,
            &frames,
            &summary.segments,
            truth.as_deref(),
            &params,
            info.processed_fps,
            &info.path.display().to_string(),
        )?;
    }
    let transitions = summary
        .segments
        .iter()
        .filter(|s| s.kind == egomap_format::SegmentKind::Transition)
        .count();
    println!(
        "wrote {}: {n} frames, {} segments ({transitions} transitions), {} frames without tracking",
        cmd.output.display(),
        summary.segments.len(),
        summary.fallback_frames
    );
    Ok(())
}
