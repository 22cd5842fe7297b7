//! One video through the stage graph of `egomap run`:
//!
//! ```text
//!  source ──► fan-out ──┬─(every frame)──► motion ──(segments, as released)──┐
//!  (decoder   (this      │                  └─► motion file (.egs)            ├─► map ──► CSVs
//!   thread)    thread)   └─(bag-of-words rate)─► quantiser ──(observations)──┘
//!                                               └─► frames file (.egq)
//! ```
//!
//! Every arrow is a bounded crossbeam channel, so a slow stage holds the others back
//! instead of growing a queue. The map consumes observations and segments as they stream:
//! an observation waits only until the segment covering it is released (the motion stage's
//! bounded lag), then it is localised at once. The map makes the same calls in the same
//! order as the batch path ([`egomap_map::run_stream`]), so results are identical.
//!
//! Stopping: a stage that fails returns its error and drops its channels; the stages
//! upstream see a failed send, the stages downstream a channel closed without its end
//! marker, and both stop quietly, so only the root cause is reported (naming its stage).
//! An interrupt stops the fan-out at the next frame in the same way. In both cases the map
//! discards the visit in progress and reports the last visit boundary, from which a later
//! run resumes. Nothing waits on a stage that has stopped, so nothing can hang.
//!
//! Checkpoints inside the video ([`Checkpointing`]): between two visits the map stage
//! makes the frames file durable up to the boundary (under its partial name) and hands the
//! map, the CSVs and the boundary to the caller to save, so that a kill loses only the
//! video since then. Saving reads the map and the rows, never changes them: the results
//! are the same with or without checkpoints.

use std::collections::VecDeque;
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};

use crate::error::err;
use crossbeam_channel::{bounded, Receiver, Sender};
use egomap_format::{
    FileKind, FrameObservation, MotionFrame, MotionSummary, Segment, SourceInfo, StreamReader,
    StreamWriter, Vocabulary,
};
use egomap_map::{Event, Map, StreamPosition, StreamRunner, StreamSummary};
use egomap_motion::{MotionParams, MotionSegmenter};
use egomap_opencv::reader::{GrayFrame, Selector, Stride};
use egomap_quantise::Quantiser;

use crate::faults::{Faults, Stage, StageError};
use crate::outputs::CsvSink;
use crate::report::{Counters, Reporter};

/// Frames decoded ahead and handed between stages: a few of slack per stage (at 640 px
/// grey, 16 frames are 3.7 MB).
const MOTION_QUEUE: usize = 16;
const QUANT_QUEUE: usize = 8;
/// Messages to the map: observations are small, and the map never blocks on anything else.
const MAP_QUEUE: usize = 64;
/// JPEG quality of keyframe thumbnails: 160 px grey frames of 3-6 KB.
const THUMBNAIL_QUALITY: u8 = 80;

/// Where an interrupted video resumes.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Resume {
    /// The map's boundary in the video.
    pub position: StreamPosition,
    /// First frame of the segment at that boundary: frames before it are done.
    pub start_frame: u64,
}

/// Saves a checkpoint: the map at a visit boundary, the CSVs (rows up to it), and where
/// the video resumes from it.
pub type SaveCheckpoint<'a> =
    dyn FnMut(&Map, &mut CsvSink, Resume) -> crate::Result<()> + Send + 'a;

/// Checkpoints inside a video: at the first visit boundary after every `every` seconds of
/// video (0: at every visit boundary), counted from where the video starts or resumes.
pub struct Checkpointing<'a, 'b> {
    /// Seconds of video between checkpoints.
    pub every: f64,
    /// What saves one.
    pub save: &'a mut SaveCheckpoint<'b>,
}

impl std::fmt::Debug for Checkpointing<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Checkpointing")
            .field("every", &self.every)
            .finish_non_exhaustive()
    }
}

/// The frames file, written by the quantiser and made durable by a checkpoint in the map
/// stage; None once the quantiser has closed it.
type SharedFrames = Mutex<Option<StreamWriter<FrameObservation>>>;

/// The frames file, whatever a stage that panicked while holding it left (a whole record
/// or none: each is written under the lock).
fn lock(f: &SharedFrames) -> MutexGuard<'_, Option<StreamWriter<FrameObservation>>> {
    f.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// What to run on one video.
#[derive(Debug)]
pub struct VideoJob<'a> {
    /// The video's name in the map and the CSVs.
    pub name: &'a str,
    /// The source, as the motion file's preamble describes it.
    pub source: SourceInfo,
    /// The vocabulary.
    pub vocab: &'a Vocabulary,
    /// Frames quantised: the same choice as `egomap quantise --rate`.
    pub stride: Stride,
    /// The quantiser.
    pub quantiser: &'a Quantiser,
    /// Motion parameters.
    pub motion: &'a MotionParams,
    /// Intermediate frames file (.egq).
    pub frames_file: &'a Path,
    /// Intermediate motion file (.egs).
    pub motion_file: &'a Path,
    /// Ground-truth segments (manual segmentation) instead of the motion stage's.
    pub manual: Option<&'a [Segment]>,
    /// Resume an interrupted run of this video.
    pub resume: Option<Resume>,
    /// Failure injection (tests only).
    pub faults: &'a Faults,
    /// Keyframe selection, fed the map's events and a thumbnail of every quantised frame
    /// (None: no thumbnails are made).
    pub keyframes: Option<&'a mut egomap_report::KeyframePool>,
}

/// How a video's run ended.
#[derive(Debug)]
pub enum Outcome {
    /// Every frame was processed.
    Finished {
        /// The map's totals for the video.
        summary: StreamSummary,
        /// The motion stage's segments and fallback count.
        motion: MotionSummary,
    },
    /// Stopped (interrupt or error).
    Stopped {
        /// The boundary the map is at, where a later run resumes; None when the failure
        /// came after the last boundary (the video's outputs are then not to be saved).
        resume: Option<Resume>,
        /// The error, when it was not an interrupt.
        error: Option<StageError>,
    },
}

/// What a video's run did.
#[derive(Debug)]
pub struct VideoRun {
    /// Frames decoded.
    pub frames: u64,
    /// Frames quantised.
    pub observations: u64,
    /// How it ended.
    pub outcome: Outcome,
}

enum FrameMsg {
    Frame(Arc<GrayFrame>),
    /// The source ended normally: finish.
    End,
}

enum ToMap {
    Segment(Segment),
    Observation(FrameObservation),
    /// The thumbnail of the observation that follows it.
    Thumbnail(u64, egomap_opencv::thumbnail::Thumbnail),
    MotionEnd,
    QuantEnd,
}

/// How a producer stage ended.
enum Flow<T> {
    /// It saw the end marker and finished its output.
    Done(T),
    /// Its input closed without an end marker, or its consumer went away: stopped quietly.
    Cut,
}

fn joined<T>(stage: Stage, r: std::thread::Result<Result<T, StageError>>) -> Result<T, StageError> {
    r.unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "unknown".into());
        Err(StageError::new(stage, err!("panicked: {what}")))
    })
}

/// Run one video. `frames` is the decoded source (a video reader, or an in-memory source);
/// its recoverable errors are reported and skipped, a truncated stream ends the video with
/// what was decoded. Errors of the setup (creating the output files) come back as `Err`;
/// everything that happens once the stages run comes back in the [`Outcome`]. With
/// `checkpoints`, checkpoints are saved inside the video as it goes.
pub fn run_video<I>(
    job: VideoJob<'_>,
    frames: I,
    map: &mut Map,
    sink: &mut CsvSink,
    checkpoints: Option<Checkpointing<'_, '_>>,
    counters: &Arc<Counters>,
    reporter: &Reporter,
) -> crate::Result<VideoRun>
where
    I: Iterator<Item = Result<GrayFrame, egomap_opencv::Error>>,
{
    let motion_out = StreamWriter::<MotionFrame>::create(
        job.motion_file,
        FileKind::Motion,
        crate::PRODUCER,
        egomap_format::Dims::default(),
        &job.source,
    )?;
    let bow_source = SourceInfo {
        processed_fps: bow_fps(job.stride, job.source.fps),
        ..job.source.clone()
    };
    let start_frame = job.resume.as_ref().map_or(0, |r| r.start_frame);
    let mut frames_out = StreamWriter::<FrameObservation>::create(
        job.frames_file,
        FileKind::Frames,
        crate::PRODUCER,
        crate::files::vocab_dims(job.vocab),
        &bow_source,
    )?;
    // On resume, the observations before the boundary come from the interrupted run's
    // frames file (its partial form, `NAME.partial.egq`), streamed record by record.
    let copied_through = match &job.resume {
        Some(_) => copy_earlier(
            &egomap_format::partial_path(job.frames_file),
            job.vocab,
            start_frame,
            &mut frames_out,
            reporter,
        ),
        None => None,
    };
    let segmenter = MotionSegmenter::new(job.motion.clone(), job.source.fps)?;
    let frames_out: SharedFrames = Mutex::new(Some(frames_out));
    let frames_out = &frames_out;

    let (motion_tx, motion_rx) = bounded::<FrameMsg>(MOTION_QUEUE);
    let (quant_tx, quant_rx) = bounded::<FrameMsg>(QUANT_QUEUE);
    let (map_tx, map_rx) = bounded::<ToMap>(MAP_QUEUE);
    let faults = job.faults;
    let manual = job.manual;
    let name = job.name;
    let mut decoded = 0u64;
    // Reborrowed for the map thread, so that `map` is usable again after the scope.
    let map_mut: &mut Map = &mut *map;
    let sink_mut: &mut CsvSink = &mut *sink;

    let (decode_res, motion_res, quant_res, map_res) = std::thread::scope(|s| {
        let motion = {
            let map_tx = map_tx.clone();
            s.spawn(move || {
                motion_stage(
                    segmenter, motion_out, motion_rx, map_tx, manual, counters, faults,
                )
            })
        };
        let quant = {
            let map_tx = map_tx.clone();
            let q = job.quantiser;
            let thumbs = job.keyframes.is_some();
            s.spawn(move || {
                quant_stage(
                    q,
                    frames_out,
                    quant_rx,
                    map_tx,
                    copied_through,
                    start_frame,
                    thumbs,
                    counters,
                    faults,
                )
            })
        };
        drop(map_tx);
        let resume = job.resume.clone();
        let keyframes = job.keyframes;
        let mapper = s.spawn(move || {
            let periodic = checkpoints.map(|c| Periodic {
                every: c.every,
                save: c.save,
                frames: frames_out,
                since: None,
            });
            map_stage(
                map_mut, sink_mut, keyframes, map_rx, name, manual, resume, periodic, counters,
                faults,
            )
        });
        let d = fan_out(
            frames,
            job.stride,
            &motion_tx,
            &quant_tx,
            &mut decoded,
            counters,
            reporter,
            faults,
        );
        drop(motion_tx);
        drop(quant_tx);
        let m = joined(Stage::Motion, motion.join());
        let q = joined(Stage::Quantiser, quant.join());
        let p = joined(Stage::Map, mapper.join());
        (d, m, q, p)
    });

    // The root cause: the stages that merely saw it stop return no error.
    let map_end = match map_res {
        Ok(end) => end,
        Err(e) => {
            // The map thread panicked: its position is lost with it.
            map.abort_visit();
            MapEnd::Stopped {
                resume: None,
                error: Some(e),
            }
        }
    };
    let observations = match &quant_res {
        Ok(Flow::Done(n)) => *n,
        _ => counters
            .quantised
            .load(std::sync::atomic::Ordering::Relaxed),
    };
    let mut first_error: Option<StageError> = None;
    let mut note = |e: Option<StageError>| {
        if let Some(e) = e {
            first_error.get_or_insert(e);
        }
    };
    let interrupted = matches!(decode_res, Ok(FanOut::Interrupted));
    note(decode_res.err());
    let motion_summary = match motion_res {
        Ok(Flow::Done(s)) => Some(s),
        Ok(Flow::Cut) => None,
        Err(e) => {
            note(Some(e));
            None
        }
    };
    note(quant_res.err());
    let outcome = match map_end {
        MapEnd::Finished(summary) => match (first_error, motion_summary) {
            (None, Some(motion)) => Outcome::Finished { summary, motion },
            // Cannot happen (the map finishes only after both end markers), but if it did
            // the video is not complete.
            (e, _) => Outcome::Stopped {
                resume: None,
                error: Some(e.unwrap_or_else(|| {
                    StageError::new(Stage::Motion, err!("ended without its summary"))
                })),
            },
        },
        MapEnd::Stopped { resume, error } => {
            note(error);
            if first_error.is_none() && !interrupted {
                first_error = Some(StageError::new(
                    Stage::Decoder,
                    err!("the pipeline stopped without a cause (internal)"),
                ));
            }
            Outcome::Stopped {
                resume,
                error: first_error,
            }
        }
    };
    Ok(VideoRun {
        frames: decoded,
        observations,
        outcome,
    })
}

/// The bag-of-words rate for `stride` at the source's `fps`.
pub fn bow_fps(stride: Stride, fps: f64) -> f64 {
    match stride {
        Stride::TargetFps(r) => r.min(fps),
        Stride::EveryNth(n) => fps / f64::from(n.max(1)),
        _ => fps,
    }
}

/// Copy the observations before `start_frame` from an interrupted run's frames file into
/// `out`; returns the frame index of the last one copied. A missing or damaged file just
/// means the frames after the last record read are quantised again.
fn copy_earlier(
    path: &Path,
    vocab: &Vocabulary,
    start_frame: u64,
    out: &mut StreamWriter<FrameObservation>,
    reporter: &Reporter,
) -> Option<u64> {
    let mut last = None;
    if start_frame == 0 || !path.exists() {
        return last;
    }
    let res = (|| -> egomap_format::Result<()> {
        let mut r = StreamReader::<FrameObservation>::open(path, FileKind::Frames)?;
        r.expect_dims(&crate::files::vocab_dims(vocab))?;
        while let Some(o) = r.next_record()? {
            if o.frame_index >= start_frame {
                break;
            }
            out.write(&o)?;
            last = Some(o.frame_index);
        }
        Ok(())
    })();
    if let Err(e) = res {
        reporter.warn(&format!(
            "{}: {e}; frames after the last one read are quantised again",
            path.display()
        ));
    }
    last
}

enum FanOut {
    Ended,
    Interrupted,
    Cut,
}

/// The decoder side: pull frames from the source and hand them on. Runs on the calling
/// thread (the source decodes on its own).
#[allow(clippy::too_many_arguments)]
fn fan_out<I>(
    frames: I,
    stride: Stride,
    motion_tx: &Sender<FrameMsg>,
    quant_tx: &Sender<FrameMsg>,
    decoded: &mut u64,
    counters: &Counters,
    reporter: &Reporter,
    faults: &Faults,
) -> Result<FanOut, StageError>
where
    I: Iterator<Item = Result<GrayFrame, egomap_opencv::Error>>,
{
    // The same frame choice as `egomap quantise --rate`, so intermediates agree.
    let mut selector = Selector::new(stride);
    for item in frames {
        if crate::interrupt::requested() || faults.interrupt(*decoded) {
            return Ok(FanOut::Interrupted);
        }
        faults.check(Stage::Decoder, *decoded)?;
        let f = match item {
            Ok(f) => f,
            Err(e) if e.is_recoverable() => {
                // The message says what is skipped: a frame, or the rest of a chapter.
                reporter.warn(&e.to_string());
                continue;
            }
            Err(e @ egomap_opencv::Error::DecoderFailed { .. }) => {
                // A truncated or damaged file: what decoded is kept and the video ends
                // there, as if it were shorter.
                reporter.warn(&format!("{e}; the video ends at the last decoded frame"));
                break;
            }
            Err(e) => return Err(StageError::new(Stage::Decoder, e)),
        };
        *decoded += 1;
        Counters::bump(&counters.decoded);
        let take = selector.keep(f.index, f.timestamp);
        let f = Arc::new(f);
        // A send fails only when that stage has stopped: stop feeding; it reports why.
        if motion_tx.send(FrameMsg::Frame(Arc::clone(&f))).is_err() {
            return Ok(FanOut::Cut);
        }
        if take && quant_tx.send(FrameMsg::Frame(f)).is_err() {
            return Ok(FanOut::Cut);
        }
    }
    if *decoded < 2 {
        return Err(StageError::new(
            Stage::Decoder,
            err!("{} frame(s): too short for motion segmentation", decoded),
        ));
    }
    // Either send failing means that stage stopped; it reports why.
    if motion_tx.send(FrameMsg::End).is_err() || quant_tx.send(FrameMsg::End).is_err() {
        return Ok(FanOut::Cut);
    }
    Ok(FanOut::Ended)
}

fn motion_stage(
    mut segmenter: MotionSegmenter,
    mut out: StreamWriter<MotionFrame>,
    rx: Receiver<FrameMsg>,
    map_tx: Sender<ToMap>,
    manual: Option<&[Segment]>,
    counters: &Counters,
    faults: &Faults,
) -> Result<Flow<MotionSummary>, StageError> {
    let mut n = 0u64;
    // Every segment released, for the motion file's summary (a few dozen bytes each).
    let mut released: Vec<Segment> = Vec::new();
    // Segments go to the map as soon as the segmenter releases them (its bounded lag);
    // with manual segmentation the map has the ground truth already.
    let release = |segs: Vec<Segment>, released: &mut Vec<Segment>| -> bool {
        for s in segs {
            Counters::bump(&counters.segments);
            if manual.is_none() && map_tx.send(ToMap::Segment(s.clone())).is_err() {
                return false;
            }
            released.push(s);
        }
        true
    };
    let res = (|| -> Result<bool, StageError> {
        loop {
            match rx.recv() {
                Ok(FrameMsg::Frame(f)) => {
                    faults.check(Stage::Motion, n)?;
                    let m = segmenter
                        .push(egomap_motion::GreyFrame {
                            data: &f.data,
                            width: f.width,
                            height: f.height,
                            frame_index: f.index,
                            timestamp: f.timestamp,
                        })
                        .map_err(|e| StageError::new(Stage::Motion, e))?;
                    out.write(&m)
                        .map_err(|e| StageError::new(Stage::Writer, e))?;
                    n += 1;
                    Counters::bump(&counters.motion);
                    if !release(segmenter.take_segments(), &mut released) {
                        return Ok(false);
                    }
                }
                Ok(FrameMsg::End) => return Ok(true),
                Err(_) => return Ok(false),
            }
        }
    })();
    let whole = |segmenter: MotionSegmenter, mut released: Vec<Segment>| {
        let rest = segmenter.finish();
        released.extend(rest.segments);
        MotionSummary {
            segments: released,
            fallback_frames: rest.fallback_frames,
        }
    };
    match res {
        Err(e) => {
            let _ = out.finish_stopped(&whole(segmenter, released), &e.to_string());
            Err(e)
        }
        Ok(false) => {
            let _ = out.finish_stopped(
                &whole(segmenter, released),
                "stopped before the end of the video",
            );
            Ok(Flow::Cut)
        }
        Ok(true) => {
            let done = released.len();
            let summary = whole(segmenter, released);
            out.finish(&summary)
                .map_err(|e| StageError::new(Stage::Writer, e))?;
            let mut ignore = Vec::new();
            if !release(summary.segments[done..].to_vec(), &mut ignore)
                || map_tx.send(ToMap::MotionEnd).is_err()
            {
                return Ok(Flow::Cut);
            }
            Ok(Flow::Done(summary))
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn quant_stage(
    quantiser: &Quantiser,
    out: &SharedFrames,
    rx: Receiver<FrameMsg>,
    map_tx: Sender<ToMap>,
    copied_through: Option<u64>,
    map_from: u64,
    thumbnails: bool,
    counters: &Counters,
    faults: &Faults,
) -> Result<Flow<u64>, StageError> {
    let mut n = 0u64;
    let res = (|| -> Result<bool, StageError> {
        loop {
            match rx.recv() {
                Ok(FrameMsg::Frame(f)) => {
                    // Already in the frames file from the interrupted run.
                    if copied_through.is_some_and(|c| f.index <= c) {
                        continue;
                    }
                    faults.check(Stage::Quantiser, n)?;
                    let obs = quantiser
                        .quantise_frame(&f)
                        .map_err(|e| StageError::new(Stage::Quantiser, e))?;
                    match lock(out).as_mut() {
                        Some(w) => w.write(&obs),
                        None => Err(egomap_format::Error::Closed {
                            path: "the frames file".into(),
                        }),
                    }
                    .map_err(|e| StageError::new(Stage::Writer, e))?;
                    n += 1;
                    Counters::bump(&counters.quantised);
                    if thumbnails && obs.frame_index >= map_from {
                        // A keyframe candidate; a frame that cannot be encoded just has none.
                        let view = egomap_opencv::images::GrayView {
                            data: &f.data,
                            width: f.width,
                            height: f.height,
                            stride: f.width as usize,
                        };
                        let t = egomap_opencv::thumbnail::jpeg_thumbnail(
                            view,
                            egomap_report::keyframes::THUMBNAIL_MAX_SIDE,
                            THUMBNAIL_QUALITY,
                        );
                        if let Ok(t) = t {
                            if map_tx.send(ToMap::Thumbnail(obs.frame_index, t)).is_err() {
                                return Ok(false);
                            }
                        }
                    }
                    if obs.frame_index >= map_from && map_tx.send(ToMap::Observation(obs)).is_err()
                    {
                        return Ok(false);
                    }
                }
                Ok(FrameMsg::End) => return Ok(true),
                Err(_) => return Ok(false),
            }
        }
    })();
    let Some(out) = lock(out).take() else {
        return Err(StageError::new(
            Stage::Writer,
            err!("internal: the frames file was closed early"),
        ));
    };
    match res {
        Err(e) => {
            let _ = out.finish_stopped(&(), &e.to_string());
            Err(e)
        }
        Ok(false) => {
            let _ = out.finish_stopped(&(), "stopped before the end of the video");
            Ok(Flow::Cut)
        }
        Ok(true) => {
            out.finish(&())
                .map_err(|e| StageError::new(Stage::Writer, e))?;
            if map_tx.send(ToMap::QuantEnd).is_err() {
                return Ok(Flow::Cut);
            }
            Ok(Flow::Done(n))
        }
    }
}

/// Checkpoints in the map stage ([`Checkpointing`]).
struct Periodic<'a, 'b> {
    every: f64,
    save: &'a mut SaveCheckpoint<'b>,
    frames: &'a SharedFrames,
    /// Video time of the last checkpoint, or of the first observation mapped.
    since: Option<f64>,
}

impl Periodic<'_, '_> {
    /// A visit was just decided, and the next observation (at video time `ts`) is not yet
    /// in the map: save a checkpoint at this boundary if one is due. The frames file is
    /// made durable first: it holds every observation before the boundary, which a resumed
    /// run copies instead of quantising them again.
    fn visit_decided(
        &mut self,
        runner: &StreamRunner<'_>,
        sink: &mut CsvSink,
        ts: f64,
    ) -> Result<(), StageError> {
        let since = *self.since.get_or_insert(ts);
        if ts - since < self.every || runner.map().in_visit() {
            return Ok(());
        }
        let position = runner.position();
        if !sink.at_boundary(position.next_segment) {
            return Ok(());
        }
        let writer = |e| StageError::new(Stage::Writer, e);
        match lock(self.frames).as_mut() {
            Some(w) => {
                w.sync_partial().map_err(writer)?;
            }
            // The quantiser has finished the file: the video's own checkpoint comes next.
            None => return Ok(()),
        }
        let start_frame = boundary_start(runner);
        (self.save)(
            runner.map(),
            sink,
            Resume {
                position,
                start_frame,
            },
        )
        .map_err(|e| StageError::new(Stage::Writer, e.context("saving a checkpoint")))?;
        self.since = Some(ts);
        Ok(())
    }
}

/// The first frame after the runner's last boundary: the start of the segment there, or
/// of the one to come after the segments pushed so far.
fn boundary_start(runner: &StreamRunner<'_>) -> u64 {
    runner
        .boundary_frame()
        .or_else(|| runner.covered_until().map(|c| c + 1))
        .unwrap_or(0)
}

enum MapEnd {
    Finished(StreamSummary),
    Stopped {
        resume: Option<Resume>,
        error: Option<StageError>,
    },
}

/// One map event to the keyframe pool (with the frame's thumbnail, if it has one) and to
/// the CSVs: what every call into the stream runner passes it.
fn deliver(
    e: &Event,
    keyframes: Option<&mut egomap_report::KeyframePool>,
    candidate: &mut Option<egomap_report::Candidate>,
    sink: &mut CsvSink,
) {
    if let Some(k) = keyframes {
        k.event(e, candidate);
    }
    sink.event(e)
}

/// After the stream runner took a frame or reached a segment boundary: settle the keyframe
/// pool, surface the first write error of the CSVs, and publish the map's counts when a visit
/// was decided since `visits_before`. True when one was.
fn after_step(
    runner: &StreamRunner<'_>,
    keyframes: Option<&mut egomap_report::KeyframePool>,
    sink: &mut CsvSink,
    counters: &Counters,
    visits_before: usize,
) -> Result<bool, StageError> {
    if let Some(k) = keyframes {
        k.settle(runner.map())
            .map_err(|e| StageError::new(Stage::Map, e))?;
    }
    if let Some(e) = sink.take_error() {
        return Err(e);
    }
    let decided = runner.summary().visits != visits_before;
    if decided {
        counters.visits.store(
            runner.summary().visits as u64,
            std::sync::atomic::Ordering::Relaxed,
        );
        publish_counts(counters, runner.map());
    }
    Ok(decided)
}

/// The map's station and view counts, for the progress line.
fn publish_counts(counters: &Counters, m: &Map) {
    let st = m.num_stations();
    let views: usize = (0..st as u32).filter_map(|i| m.num_views(i).ok()).sum();
    counters
        .stations
        .store(st as u64, std::sync::atomic::Ordering::Relaxed);
    counters
        .views
        .store(views as u64, std::sync::atomic::Ordering::Relaxed);
}

#[allow(clippy::too_many_arguments)]
fn map_stage(
    map: &mut Map,
    sink: &mut CsvSink,
    mut keyframes: Option<&mut egomap_report::KeyframePool>,
    rx: Receiver<ToMap>,
    name: &str,
    manual: Option<&[Segment]>,
    resume: Option<Resume>,
    mut periodic: Option<Periodic<'_, '_>>,
    counters: &Counters,
    faults: &Faults,
) -> Result<MapEnd, StageError> {
    let map_err = |e: egomap_map::Error| StageError::new(Stage::Map, e);
    let mut runner = match &resume {
        Some(r) => StreamRunner::resume(map, name, r.position.clone()),
        None => StreamRunner::new(map, name),
    }
    .map_err(map_err)?;
    let mut n = 0u64;
    let mut pending: VecDeque<FrameObservation> = VecDeque::new();
    // Thumbnails of pending observations, by frame index (only with keyframes).
    let mut thumbs: VecDeque<(u64, egomap_opencv::thumbnail::Thumbnail)> = VecDeque::new();
    let (mut motion_done, mut quant_done) = (false, false);
    publish_counts(counters, runner.map());
    let push_segment = |runner: &mut StreamRunner<'_>, s: Segment| -> Result<(), StageError> {
        runner.push_segment(s).map_err(map_err)?;
        // A resumed video must segment as it did before the interruption.
        if let Some(r) = &resume {
            if runner.segments().len() == r.position.next_segment + 1 {
                let got = runner.segments()[r.position.next_segment].start_frame;
                if got != r.start_frame {
                    return Err(StageError::new(
                        Stage::Map,
                        err!(
                            "cannot resume: segment {} now starts at frame {got}, not {} as \
                             in the interrupted run (the video or the parameters changed)",
                            r.position.next_segment,
                            r.start_frame
                        ),
                    ));
                }
            }
        }
        Ok(())
    };
    let mut drain = |runner: &mut StreamRunner<'_>,
                     pending: &mut VecDeque<FrameObservation>,
                     thumbs: &mut VecDeque<(u64, egomap_opencv::thumbnail::Thumbnail)>,
                     all: bool|
     -> Result<(), StageError> {
        while let Some(o) = pending.front() {
            if !all && runner.covered_until().is_none_or(|c| o.frame_index > c) {
                break;
            }
            faults.check(Stage::Map, n)?;
            let visits = runner.summary().visits;
            if let Some(p) = periodic.as_mut() {
                p.since.get_or_insert(o.timestamp);
                // The visit before `o` is decided first (as `push_frame` would), so that a
                // checkpoint can be saved between the two.
                runner
                    .frames_reached(o.frame_index, &mut |e: Event| {
                        deliver(&e, keyframes.as_deref_mut(), &mut None, sink)
                    })
                    .map_err(map_err)?;
                if let Some(e) = sink.take_error() {
                    return Err(e);
                }
                if runner.summary().visits != visits {
                    p.visit_decided(runner, sink, o.timestamp)?;
                }
            }
            while thumbs.front().is_some_and(|t| t.0 < o.frame_index) {
                thumbs.pop_front();
            }
            let mut candidate = match thumbs.front() {
                Some(t) if t.0 == o.frame_index => {
                    thumbs.pop_front().map(|(_, t)| egomap_report::Candidate {
                        words: o.words.clone(),
                        jpeg: t.jpeg,
                        width: t.width,
                        height: t.height,
                    })
                }
                _ => None,
            };
            runner
                .push_frame(o, &mut |e: Event| {
                    deliver(&e, keyframes.as_deref_mut(), &mut candidate, sink)
                })
                .map_err(map_err)?;
            after_step(runner, keyframes.as_deref_mut(), sink, counters, visits)?;
            pending.pop_front();
            n += 1;
            Counters::bump(&counters.mapped);
        }
        // The next observation is past the segments it could not be placed in yet: the
        // visit before it is complete and is decided now, not when the next segment comes.
        if let Some(o) = pending.front() {
            let visits = runner.summary().visits;
            runner
                .frames_reached(o.frame_index, &mut |e: Event| {
                    deliver(&e, keyframes.as_deref_mut(), &mut None, sink)
                })
                .map_err(map_err)?;
            if after_step(runner, keyframes.as_deref_mut(), sink, counters, visits)? {
                if let Some(p) = periodic.as_mut() {
                    p.visit_decided(runner, sink, o.timestamp)?;
                }
            }
        }
        Ok(())
    };
    let res = (|| -> Result<bool, StageError> {
        if let Some(gt) = manual {
            for s in gt {
                push_segment(&mut runner, s.clone())?;
            }
        }
        while !(motion_done && quant_done) {
            let Ok(msg) = rx.recv() else {
                return Ok(false);
            };
            match msg {
                ToMap::Segment(s) => {
                    push_segment(&mut runner, s)?;
                    drain(&mut runner, &mut pending, &mut thumbs, false)?;
                }
                ToMap::Observation(o) => {
                    pending.push_back(o);
                    drain(&mut runner, &mut pending, &mut thumbs, false)?;
                }
                ToMap::Thumbnail(frame, t) => thumbs.push_back((frame, t)),
                ToMap::MotionEnd => motion_done = true,
                ToMap::QuantEnd => quant_done = true,
            }
        }
        // Every segment is in: what is left is beyond them, an error the runner names.
        drain(&mut runner, &mut pending, &mut thumbs, true)?;
        Ok(true)
    })();
    let stop = |runner: StreamRunner<'_>, sink: &mut CsvSink, error: Option<StageError>| {
        let start_frame = boundary_start(&runner);
        let position = runner.abort();
        sink.stop_video(position.next_segment);
        MapEnd::Stopped {
            resume: Some(Resume {
                position,
                start_frame,
            }),
            error,
        }
    };
    match res {
        Ok(true) => {
            let res = runner
                .finish(&mut |e: Event| deliver(&e, keyframes.as_deref_mut(), &mut None, sink));
            // Past the last boundary: a failure here leaves no position to resume from.
            if let Some(e) = sink.take_error() {
                return Ok(MapEnd::Stopped {
                    resume: None,
                    error: Some(e),
                });
            }
            match res {
                Ok(summary) => {
                    if let Some(k) = keyframes.as_deref_mut() {
                        if let Err(e) = k.settle(map) {
                            return Ok(MapEnd::Stopped {
                                resume: None,
                                error: Some(StageError::new(Stage::Map, e)),
                            });
                        }
                    }
                    sink.end_video();
                    counters
                        .visits
                        .store(summary.visits as u64, std::sync::atomic::Ordering::Relaxed);
                    publish_counts(counters, map);
                    Ok(MapEnd::Finished(summary))
                }
                Err(e) => Ok(MapEnd::Stopped {
                    resume: None,
                    error: Some(map_err(e)),
                }),
            }
        }
        Ok(false) | Err(_) => {
            // The visit in progress is dropped from the keyframes as from the map.
            if let Some(k) = keyframes {
                k.stop_video();
            }
            Ok(stop(runner, sink, res.err()))
        }
    }
}
