//! Motion segmentation of a whole video file or image folder, and the `.egs` intermediate
//! file (SPEC §2): preamble [`SourceInfo`], one [`MotionFrame`] record per processed frame,
//! summary [`MotionSummary`].
//!
//! Decoding runs on the reader's own thread ([`egomap_opencv::reader`]), which also shrinks
//! frames to [`MotionParams::process_width`] (long side), so on two cores decoding and
//! tracking overlap.

use crate::{Error, GreyFrame, MotionParams, MotionSegmenter, Result};
use egomap_format::{Dims, FileKind, MotionFrame, MotionSummary, SourceInfo, StreamWriter};
use egomap_opencv::reader::{FrameReader, ReaderParams, Resize, Stride, VideoInfo};
use std::path::Path;

/// What a run over a video produced (besides the per-frame records).
#[derive(Clone, Debug, PartialEq)]
pub struct MotionRun {
    /// The source as opened.
    pub info: VideoInfo,
    /// Frames processed.
    pub frames: u64,
    /// Image-folder entries that failed to decode and were skipped.
    pub skipped_frames: u64,
    /// The segments and the fallback count.
    pub summary: MotionSummary,
}

impl MotionRun {
    /// The source description written as a motion file's preamble.
    pub fn source_info(&self) -> SourceInfo {
        source_info(&self.info)
    }
}

fn source_info(info: &VideoInfo) -> SourceInfo {
    SourceInfo {
        source: info.path.display().to_string(),
        width: info.width,
        height: info.height,
        fps: info.fps,
        frame_count: info.frame_count,
        processed_fps: info.processed_fps,
    }
}

fn reader_params(params: &MotionParams, stride: Stride) -> ReaderParams {
    ReaderParams {
        resize: Resize::MaxSide(params.process_width),
        stride,
        ..ReaderParams::default()
    }
}

/// Segments the video or image folder at `path`, calling `on_frame` with each frame's
/// result as it is produced. `stride` selects frames (the segmenter runs at the resulting
/// rate).
///
/// Errors: the source cannot be opened or decoded (named in the message), a decoder that
/// fails mid-stream, or fewer than two frames (no frame pair, so no motion:
/// [`Error::TooShort`]). Undecodable images in a folder are skipped and counted.
pub fn segment_video(
    path: &Path,
    params: &MotionParams,
    stride: Stride,
    on_frame: impl FnMut(&MotionFrame) -> Result<()>,
) -> Result<MotionRun> {
    params.validate()?;
    let reader = FrameReader::open(path, &reader_params(params, stride))?;
    segment_reader(reader, path, params, on_frame)
}

fn segment_reader(
    reader: FrameReader,
    path: &Path,
    params: &MotionParams,
    mut on_frame: impl FnMut(&MotionFrame) -> Result<()>,
) -> Result<MotionRun> {
    let info = reader.info().clone();
    let mut seg = MotionSegmenter::new(params.clone(), info.processed_fps)?;
    let mut skipped = 0u64;
    for frame in reader {
        let frame = match frame {
            Ok(f) => f,
            Err(e) if e.is_recoverable() => {
                skipped += 1;
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let out = seg.push(GreyFrame {
            data: &frame.data,
            width: frame.width,
            height: frame.height,
            frame_index: frame.index,
            timestamp: frame.timestamp,
        })?;
        on_frame(&out)?;
    }
    let frames = seg.frames();
    if frames < 2 {
        return Err(Error::TooShort {
            path: path.to_path_buf(),
            frames,
        });
    }
    Ok(MotionRun {
        info,
        frames,
        skipped_frames: skipped,
        summary: seg.finish(),
    })
}

/// Segments `video` and writes the motion file `out`. Atomic: on any error (including a
/// video too short to segment) nothing appears under `out`.
pub fn segment_video_to_file(
    video: &Path,
    out: &Path,
    params: &MotionParams,
    stride: Stride,
) -> Result<MotionRun> {
    params.validate()?;
    let reader = FrameReader::open(video, &reader_params(params, stride))?;
    let mut writer = StreamWriter::<MotionFrame>::create(
        out,
        FileKind::Motion,
        egomap_format::producer!(),
        Dims::default(),
        &source_info(reader.info()),
    )?;
    let run = segment_reader(reader, video, params, |frame| Ok(writer.write(frame)?))?;
    writer.finish(&run.summary)?;
    Ok(run)
}

/// Reads a motion file: its source description, every frame record and the summary.
pub fn read_motion_file(path: &Path) -> Result<(SourceInfo, Vec<MotionFrame>, MotionSummary)> {
    let (_, source, frames, _, summary) = egomap_format::read_stream::<
        SourceInfo,
        MotionFrame,
        MotionSummary,
    >(path, FileKind::Motion)?;
    Ok((source, frames, summary))
}
