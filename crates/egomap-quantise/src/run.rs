//! A whole video (or image folder) to a stream of observations, handed to a sink in frame
//! order, with a report of how far it got.
use std::path::{Path, PathBuf};
use std::time::Instant;

use egomap_format::{FrameObservation, SourceInfo, Vocabulary};
use egomap_opencv::reader::{FrameReader, GrayFrame, VideoInfo};
use rayon::prelude::*;

use crate::{Error, QuantiseParams, Quantiser, Result};

/// An image of a folder, or the rest of a chapter of a recording, that could not be decoded
/// and was skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedFrame {
    /// Its frame index (for a chapter: in that file, the first frame not decoded).
    pub index: u64,
    /// The image or chapter file.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

/// How a run went, as far as it got.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RunReport {
    /// Observations handed to the sink (all of them, in frame order).
    pub frames_processed: u64,
    /// Of those, frames in which no feature was detected (observations with no words).
    pub frames_without_features: u64,
    /// Features detected over all processed frames.
    pub features: u64,
    /// Images of a folder that did not decode (a video never skips a frame: a decoder
    /// failure ends the run, or, in a chapter of a recording, the rest of that chapter:
    /// [`RunReport::cut_chapters`]).
    pub skipped: Vec<SkippedFrame>,
    /// Chapters of a recording ([`QuantiseRun::open_chapters`]) whose decoder failed
    /// part-way; the run went on with the next chapter.
    pub cut_chapters: Vec<SkippedFrame>,
    /// A video whose decoder failed part-way (a truncated or damaged file): the run ended
    /// there with what decoded, as `egomap run` does, so both give the same frames.
    pub truncated: Option<SkippedFrame>,
    /// Frame index of the last observation handed to the sink.
    pub last_frame: Option<u64>,
    /// Its timestamp, seconds.
    pub last_timestamp: Option<f64>,
    /// Wall-clock seconds of the run.
    pub seconds: f64,
}

impl RunReport {
    /// Processed frames per second of wall-clock time.
    pub fn fps(&self) -> f64 {
        if self.seconds > 0.0 {
            self.frames_processed as f64 / self.seconds
        } else {
            0.0
        }
    }

    fn record(&mut self, features: u32, frame_index: u64, timestamp: f64) {
        self.frames_processed += 1;
        self.features += u64::from(features);
        if features == 0 {
            self.frames_without_features += 1;
        }
        self.last_frame = Some(frame_index);
        self.last_timestamp = Some(timestamp);
    }
}

/// A run that stopped early: the error, and the report up to it. Every observation before
/// the failure has been handed to the sink, so an output written by the sink is complete up
/// to `report.last_frame`.
#[derive(Debug, thiserror::Error)]
#[error("{error} (stopped after {} processed frames{})", report.frames_processed,
        report.last_frame.map(|f| format!(", the last at frame {f}")).unwrap_or_default())]
pub struct RunFailure {
    /// What stopped the run.
    #[source]
    pub error: Error,
    /// What was done before (boxed: keeps `Result<_, RunFailure>` small).
    pub report: Box<RunReport>,
}

impl From<Error> for RunFailure {
    fn from(error: Error) -> Self {
        RunFailure {
            error,
            report: Box::default(),
        }
    }
}

/// An opened source and a vocabulary, ready to run. Opening first lets the caller see the
/// source's [`VideoInfo`] (size, rate, frame count for a progress bar) and write a file
/// header before the first observation arrives.
#[derive(Debug)]
pub struct QuantiseRun {
    quantiser: Quantiser,
    reader: FrameReader,
    batch: usize,
}

impl QuantiseRun {
    /// Checks the vocabulary and parameters, opens the video or image folder and starts
    /// decoding. Errors: a vocabulary that is inconsistent or of the wrong kind, invalid
    /// parameters, a missing file, a file that is not a video, a folder without images.
    pub fn open(
        path: impl AsRef<Path>,
        vocab: &Vocabulary,
        params: &QuantiseParams,
    ) -> Result<Self> {
        Self::open_chapters(&[path], vocab, params)
    }

    /// [`QuantiseRun::open`] for the chapters of one recording, read as one video
    /// ([`FrameReader::open_chapters`]: indices and timestamps run on across the files).
    pub fn open_chapters<P: AsRef<Path>>(
        paths: &[P],
        vocab: &Vocabulary,
        params: &QuantiseParams,
    ) -> Result<Self> {
        // The vocabulary first: no decoding starts for a run that cannot succeed.
        let quantiser = Quantiser::new(vocab, params)?;
        let reader = FrameReader::open_chapters(paths, &params.reader)?;
        Ok(QuantiseRun {
            quantiser,
            reader,
            batch: params.batch(),
        })
    }

    /// What is known about the source.
    pub fn info(&self) -> &VideoInfo {
        self.reader.info()
    }

    /// The source description for a frame file's preamble (output size of the frames).
    pub fn source_info(&self) -> SourceInfo {
        let i = self.reader.info();
        SourceInfo {
            source: i.path.display().to_string(),
            width: i.out_width,
            height: i.out_height,
            fps: i.fps,
            frame_count: i.frame_count,
            processed_fps: i.processed_fps,
        }
    }

    /// Frames the run will process, when the source's frame count is known: an estimate
    /// for a progress bar (a video may hold fewer frames than its container declares).
    pub fn expected_frames(&self) -> Option<u64> {
        let i = self.reader.info();
        let n = i.frame_count?;
        Some(((n as f64) * i.processed_fps / i.fps).ceil() as u64)
    }

    /// The quantiser in use.
    pub fn quantiser(&self) -> &Quantiser {
        &self.quantiser
    }

    /// Quantises every frame the reader yields and hands each observation to `sink`, in
    /// frame order, as soon as it and all earlier ones are done. Up to
    /// [`QuantiseParams::parallel_frames`] frames are quantised at once while the decoder
    /// thread reads ahead; memory stays bounded whatever the video's length.
    ///
    /// Folder images that fail to decode are skipped and listed in the report, and so are
    /// chapters of a recording whose decoder fails part-way (the next chapter goes on); a
    /// decoder failure part-way through the (last) video ends the run with what decoded
    /// ([`RunReport::truncated`]). The run stops at the first other error (an extraction
    /// error, or an error from the sink) with a [`RunFailure`] carrying the report so far.
    pub fn run<F, E>(self, mut sink: F) -> std::result::Result<RunReport, RunFailure>
    where
        F: FnMut(FrameObservation) -> std::result::Result<(), E>,
        E: Into<Box<dyn std::error::Error + Send + Sync>>,
    {
        let t0 = Instant::now();
        let QuantiseRun {
            quantiser,
            mut reader,
            batch,
        } = self;
        let mut report = RunReport::default();
        let fail = |error: Error, mut report: RunReport| {
            report.seconds = t0.elapsed().as_secs_f64();
            RunFailure {
                error,
                report: Box::new(report),
            }
        };
        let mut frames: Vec<GrayFrame> = Vec::with_capacity(batch);
        loop {
            frames.clear();
            let mut stop: Option<Error> = None;
            let mut ended = false;
            while frames.len() < batch {
                match reader.next() {
                    None => {
                        ended = true;
                        break;
                    }
                    Some(Ok(f)) => frames.push(f),
                    Some(Err(egomap_opencv::Error::FrameSkipped {
                        path,
                        index,
                        reason,
                    })) => report.skipped.push(SkippedFrame {
                        index,
                        path,
                        reason,
                    }),
                    Some(Err(egomap_opencv::Error::ChapterCut {
                        path,
                        frame,
                        reason,
                    })) => report.cut_chapters.push(SkippedFrame {
                        index: frame,
                        path,
                        reason,
                    }),
                    Some(Err(egomap_opencv::Error::DecoderFailed {
                        path,
                        frame,
                        reason,
                    })) => {
                        report.truncated = Some(SkippedFrame {
                            index: frame,
                            path,
                            reason,
                        });
                        ended = true;
                        break;
                    }
                    Some(Err(e)) => {
                        stop = Some(e.into());
                        break;
                    }
                }
            }
            let results: Vec<Result<FrameObservation>> = if frames.len() > 1 {
                frames
                    .par_iter()
                    .map(|f| quantiser.quantise_frame(f))
                    .collect()
            } else {
                frames.iter().map(|f| quantiser.quantise_frame(f)).collect()
            };
            for r in results {
                match r {
                    Ok(obs) => {
                        let (features, index, t) = (obs.features, obs.frame_index, obs.timestamp);
                        if let Err(e) = sink(obs) {
                            // Not taken, so not counted: the report describes the output.
                            return Err(fail(Error::Sink(e.into()), report));
                        }
                        report.record(features, index, t);
                    }
                    Err(e) => return Err(fail(e, report)),
                }
            }
            if let Some(e) = stop {
                return Err(fail(e, report));
            }
            if ended {
                break;
            }
        }
        report.seconds = t0.elapsed().as_secs_f64();
        Ok(report)
    }
}

/// Opens `path` and quantises it with `vocab`: [`QuantiseRun::open`] then
/// [`QuantiseRun::run`]. An error before the first frame comes as a [`RunFailure`] with an
/// empty report.
pub fn quantise_video<F, E>(
    path: impl AsRef<Path>,
    vocab: &Vocabulary,
    params: &QuantiseParams,
    sink: F,
) -> std::result::Result<RunReport, RunFailure>
where
    F: FnMut(FrameObservation) -> std::result::Result<(), E>,
    E: Into<Box<dyn std::error::Error + Send + Sync>>,
{
    QuantiseRun::open(path, vocab, params)?.run(sink)
}
