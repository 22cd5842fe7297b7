//! One video's visits and transitions from its motion: the work of `egomap segment` (the
//! stage by itself; `egomap run` streams the same segmenter through its channels).

use std::path::PathBuf;

use egomap_format::{FileKind, MotionFrame, MotionSummary, PathPlan, StreamWriter};
use egomap_motion::MotionParams;
use egomap_opencv::reader::FrameReader;

use crate::error::{bail, Error, Result};
use crate::progress::Progress;
use crate::{figures, files, interrupt};

/// What to segment and where the outputs go (the flags of `egomap segment`).
#[derive(Clone, Debug)]
pub struct SegmentParams {
    /// The video, or the chapters of one recording in order, or an image-sequence folder.
    pub videos: Vec<PathBuf>,
    /// The motion file (.egs).
    pub output: PathBuf,
    /// Also the segments as an annotation CSV.
    pub csv: Option<PathBuf>,
    /// Also the β̂ plot (PNG or SVG by extension; both when neither).
    pub plot: Option<PathBuf>,
    /// Ground truth to shade on the plot (needs `plot`).
    pub gt: Option<PathBuf>,
    /// Decode with the long side capped at this many pixels.
    pub max_side: u32,
    /// Frame rate of an image-sequence folder.
    pub folder_fps: f64,
    /// The segmenter's parameters.
    pub motion: MotionParams,
    /// No progress bar.
    pub quiet: bool,
}

/// What segmenting one video did.
#[derive(Debug)]
pub struct SegmentReport {
    /// Frames segmented.
    pub frames: u64,
    /// The segments and the frames without tracking.
    pub summary: MotionSummary,
}

/// Segment one video: check every path first, read the annotation before the first
/// frame, then stream the frames through the segmenter into the motion file. A frame the
/// decoder cannot read is skipped with a warning to `warn`; a damaged file ends at its last
/// decoded frame. A signal or a failure ends it with an error naming the partial file; the
/// outputs are replaced only by complete new ones.
pub fn segment_video(p: &SegmentParams, warn: &mut dyn FnMut(&str)) -> Result<SegmentReport> {
    interrupt::install();
    p.motion.validate()?;
    if let (Some(gt), None) = (&p.gt, &p.plot) {
        bail!(
            "--gt {}: the ground truth is only drawn on the plot; give --plot too, or drop --gt",
            gt.display()
        );
    }
    let mut plan = PathPlan::new();
    files::video_inputs(&mut plan, "VIDEO", &p.videos);
    if let Some(gt) = &p.gt {
        plan.input("--gt", gt);
    }
    plan.output("-o", &p.output);
    if let Some(csv) = &p.csv {
        plan.output("--csv", csv);
    }
    if let Some(plot) = &p.plot {
        for path in files::plot_paths(plot) {
            plan.output("--plot", &path);
        }
    }
    plan.check()?;
    // The annotation is read before the first frame: a bad one fails at once.
    let truth =
        p.gt.as_deref()
            .map(egomap_motion::annotation::read_segments)
            .transpose()?;
    let reader =
        FrameReader::open_chapters(&p.videos, &files::decode_params(p.max_side, p.folder_fps))?;
    let info = reader.info().clone();
    let source = files::source_info(&info);
    let mut writer = StreamWriter::<MotionFrame>::create(
        &p.output,
        FileKind::Motion,
        crate::PRODUCER,
        egomap_format::Dims::default(),
        &source,
    )?;
    let mut seg = egomap_motion::MotionSegmenter::new(p.motion.clone(), info.processed_fps)?;
    let progress = Progress::new("segment", info.frame_count, p.quiet);
    let mut frames = Vec::new();
    let mut failure: Option<Error> = None;
    for item in reader {
        if interrupt::requested() {
            failure = Some(Error::msg("interrupted by a signal"));
            break;
        }
        let f = match item {
            Ok(f) => f,
            Err(e) if e.is_recoverable() => {
                warn(&e.to_string());
                continue;
            }
            Err(e @ egomap_opencv::Error::DecoderFailed { .. }) => {
                // As `egomap run` and `quantise`: a truncated or damaged file ends there.
                warn(&format!("{e}; the video ends at the last decoded frame"));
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
        if p.plot.is_some() {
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
        let mut kept = vec![p.output.clone()];
        kept.extend(p.csv.iter().cloned());
        kept.extend(p.plot.iter().flat_map(|plot| files::plot_paths(plot)));
        let kept: Vec<String> = kept
            .iter()
            .filter(|path| path.exists())
            .map(|path| path.display().to_string())
            .collect();
        let kept = match kept.len() {
            0 => String::new(),
            1 => format!(" ({} is untouched)", kept[0]),
            _ => format!(" ({} are untouched)", kept.join(", ")),
        };
        return Err(e.context(format!(
            "segmenting {} stopped after {n} frames; {} holds them{kept}; run the same \
             command again to redo it",
            p.videos[0].display(),
            partial.display(),
        )));
    }
    if n < 2 {
        bail!(
            "{}: {n} frame(s): motion needs at least two frames",
            p.videos[0].display()
        );
    }
    writer.finish(&summary)?;
    if let Some(csv) = &p.csv {
        egomap_motion::annotation::write_segments(csv, &summary.segments)?;
    }
    if let Some(plot) = &p.plot {
        figures::beta_plot(
            plot,
            &frames,
            &summary.segments,
            truth.as_deref(),
            &p.motion,
            info.processed_fps,
            &info.path.display().to_string(),
        )?;
    }
    Ok(SegmentReport { frames: n, summary })
}
