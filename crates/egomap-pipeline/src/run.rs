//! `egomap run`: the whole pipeline over one or more videos, stages connected by bounded
//! channels ([`crate::stages`]), the map consuming observations and segments as the video
//! streams. Several videos continue one map.
//!
//! Checkpoints: at the end of every video, at the first visit boundary after every
//! `--checkpoint-every` seconds of video (so a kill or a power cut loses at most about
//! that much), and whenever a run stops (Ctrl-C or an error in a stage), the CSVs, the map
//! and `run-state.json` are saved together (`Checkpoints::save`); the state file records
//! how many CSV rows belong to the checkpoint, and which map file goes with it. A stopped
//! video is saved at its last visit boundary (the visit in progress is dropped), and
//! `--resume` continues it from there: decoding and motion run again from the start of the
//! video (the segmentation needs the whole past), the observations before the boundary
//! come back from the interrupted run's frames file (`NAME.partial.egq`, made durable up
//! to the boundary at each checkpoint), and the map picks up at the boundary, giving the
//! same result as an uninterrupted run.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use egomap_format::{FileKind, MotionFrame, MotionSummary, Segment, SourceInfo};
use egomap_map::Map;
use egomap_motion::MotionParams;
use egomap_opencv::reader::FrameReader;
use egomap_quantise::Quantiser;
use serde_json::json;

use crate::atomic::AtomicFile;
use crate::error::{bail, chain_text, Context, Result};
use crate::faults::{Faults, Stage};
use crate::files;
use crate::manifest::Manifest;
use crate::model::ModelParams;
use crate::outputs::{CsvRows, CsvSink};
use crate::report::{Counters, Reporter};
use crate::stages::{Outcome, Resume, VideoJob};
use egomap_report::{KeyframeBounds, KeyframePool};

/// What `egomap run` is asked to do: the videos, the vocabulary, the output folder and how
/// to process them. [`RunParams::validate`] checks it once, before any work.
#[derive(Clone, Debug)]
pub struct RunParams {
    /// Videos (or image-sequence folders), in order; they continue one map. With `join`:
    /// the video files of one recording.
    pub videos: Vec<PathBuf>,
    /// The videos are the chapters of one recording, in order, read as one video.
    pub join: bool,
    /// The vocabulary (.egv).
    pub vocab: PathBuf,
    /// Output folder.
    pub output: PathBuf,
    /// Continue this existing map.
    pub map: Option<PathBuf>,
    /// Ground-truth annotation CSVs, one per recording in order: evaluate too.
    pub gt: Vec<PathBuf>,
    /// Use the ground-truth segments instead of motion segmentation (needs `gt`).
    pub manual_segmentation: bool,
    /// Bag-of-words rate, frames per second (0: every frame; motion runs on every frame).
    pub rate: f64,
    /// Decode frames with the long side capped at this many pixels (0: native size).
    pub max_side: u32,
    /// Keep at most this many strongest features per bag-of-words frame (0: all).
    pub max_features: usize,
    /// Frame rate of an image-sequence folder, frames per second (above 0).
    pub folder_fps: f64,
    /// Keep every stage's intermediate file in OUTPUT/intermediates.
    pub keep_intermediates: bool,
    /// Continue an interrupted or failed run in the output folder, from the last visit
    /// boundary.
    pub resume: bool,
    /// Seconds of video between checkpoints, taken at the next visit boundary (0: at every
    /// visit boundary).
    pub checkpoint_every: f64,
    /// Do not write OUTPUT/report.html.
    pub no_report: bool,
    /// Motion threshold on the smoothed zoom β̂ (default: [`MotionParams`]'s).
    pub motion_threshold: Option<f64>,
    /// The map model's parameters.
    pub model: ModelParams,
}

impl RunParams {
    /// Refuse parameters no run can use, saying which and why.
    pub fn validate(&self) -> Result<()> {
        if self.videos.is_empty() {
            bail!("no videos to run on");
        }
        if self.manual_segmentation && self.gt.is_empty() {
            bail!("manual segmentation needs the ground truth (--gt)");
        }
        if !(self.rate.is_finite() && self.rate >= 0.0) {
            bail!(
                "rate {}: a rate is 0 or above, in frames per second (0: every frame)",
                self.rate
            );
        }
        if !(self.folder_fps.is_finite() && self.folder_fps > 0.0) {
            bail!("folder_fps {}: a frame rate, above 0", self.folder_fps);
        }
        if !(self.checkpoint_every.is_finite() && self.checkpoint_every >= 0.0) {
            bail!(
                "checkpoint_every {}: seconds of video, 0 or above",
                self.checkpoint_every
            );
        }
        if let Some(t) = self.motion_threshold.filter(|t| !t.is_finite()) {
            bail!("motion_threshold {t}: not a finite number");
        }
        Ok(())
    }
}

/// What one run produced, for the demo's summary.
#[derive(Debug, Default)]
pub struct RunSummary {
    /// Frames decoded over all videos.
    pub frames: u64,
    /// Frames quantised (bag-of-words observations) over all videos.
    pub observations: u64,
    /// Video seconds processed.
    pub video_seconds: f64,
    /// Wall seconds taken.
    pub wall_seconds: f64,
    /// Stations in the final map.
    pub stations: usize,
    /// Visits assigned.
    pub visits: usize,
    /// AMI against the ground truth, when given.
    pub ami: Option<f64>,
    /// Ground-truth station count, when given.
    pub true_stations: Option<usize>,
    /// Output folder.
    pub output: PathBuf,
    /// True when the run stopped at a Ctrl-C (`--resume` continues it).
    pub interrupted: bool,
}

const STATE_FILE: &str = "run-state.json";

/// The run's machine-readable summary in the output folder.
pub const SUMMARY_FILE: &str = "summary.json";

/// Write `DIR/summary.json`: every video the map holds from this run (with those of the run
/// a `--resume` continued), the map's size, the evaluation when there was ground truth,
/// and whether the run was interrupted.
fn write_summary(
    dir: &Path,
    videos: &[crate::outputs::VideoSummary],
    s: &RunSummary,
) -> Result<()> {
    let doc = json!({
        "videos": videos,
        "visits": videos.iter().map(|v| v.visits).sum::<u64>(),
        "new_stations": videos.iter().map(|v| v.new_stations).sum::<u64>(),
        "close_decisions": videos.iter().map(|v| v.close_decisions).sum::<u64>(),
        "stations": s.stations,
        "ami": s.ami,
        "true_stations": s.true_stations,
        "interrupted": s.interrupted,
        "this_invocation": {
            "frames": s.frames,
            "observations": s.observations,
            "video_seconds": s.video_seconds,
            "wall_seconds": s.wall_seconds,
        },
    });
    egomap_format::write_atomic(dir.join(SUMMARY_FILE), &serde_json::to_vec_pretty(&doc)?)?;
    Ok(())
}

/// The checkpoint: which videos are done, how many CSV rows belong to them, and where a
/// stopped video resumes.
#[derive(Debug, Default, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct RunState {
    done: Vec<String>,
    #[serde(default)]
    rows: CsvRows,
    #[serde(default)]
    partial: Option<Partial>,
    /// The recordings of the run, each as the names of its files: a `--resume` must be
    /// given the same ones (it may add more after them). Empty in state files from before
    /// `--join`, which are not checked.
    #[serde(default)]
    recordings: Vec<Vec<String>>,
    /// `map.egm` as this state knew it (None: there was none). Absent in state files from
    /// before checkpoints inside videos.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    map: Option<FileCheck>,
    /// A checkpoint that was being saved: it holds once `map.egm` is no longer `map` (the
    /// new map was written); until then this state holds ([`RunState::settle`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    next: Option<Box<RunState>>,
    /// The ground truth given (`--gt`), for `egomap report`.
    #[serde(default)]
    gt: Vec<PathBuf>,
    /// What each finished video did to the map, in order, for `summary.json`.
    #[serde(default)]
    videos: Vec<crate::outputs::VideoSummary>,
}

impl RunState {
    /// True when the state has something to continue from: a video done or stopped inside.
    fn has_progress(&self) -> bool {
        !self.done.is_empty() || self.partial.is_some()
    }

    /// The checkpoint that goes with the map file at `map`: a kill while a checkpoint was
    /// being saved leaves both the old state and the one being saved in the file, and the
    /// map tells which was reached.
    fn settle(mut self, map: &Path) -> Result<RunState> {
        let Some(next) = self.next.take() else {
            return Ok(self);
        };
        let now = FileCheck::of(map)?;
        if now == self.map {
            return Ok(self);
        }
        let mut next = *next;
        next.map = now;
        Ok(next)
    }
}

/// A file's length and CRC-32: which of two versions of a file is there.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
struct FileCheck {
    len: u64,
    crc32: u32,
}

impl FileCheck {
    /// The file at `path` (None when there is none).
    fn of(path: &Path) -> Result<Option<FileCheck>> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(crate::Error::from(e).context(format!("reading {}", path.display())))
            }
        };
        Ok(Some(FileCheck {
            len: bytes.len() as u64,
            crc32: crc32fast::hash(&bytes),
        }))
    }
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Partial {
    video: String,
    resume: Resume,
}

/// The output files of a run.
struct Outputs {
    dir: PathBuf,
    inter: PathBuf,
    map: PathBuf,
    state: PathBuf,
    visits: PathBuf,
    frames: PathBuf,
    /// With revision: every visit's final station (`files::write_final_visits`).
    final_visits: PathBuf,
}

impl Outputs {
    fn new(dir: &Path) -> Self {
        Outputs {
            dir: dir.to_path_buf(),
            inter: dir.join("intermediates"),
            map: dir.join("map.egm"),
            state: dir.join(STATE_FILE),
            visits: dir.join("visits.csv"),
            frames: dir.join("localisation.csv"),
            final_visits: dir.join("final-visits.csv"),
        }
    }
}

/// The checkpoint files of a run, and the state last saved in them.
struct Checkpoints<'a> {
    out: &'a Outputs,
    saved: RunState,
}

impl Checkpoints<'_> {
    /// Save `state` as the checkpoint, with the map and the CSVs as they are: the CSVs
    /// (going on from the saved rows), with revision the map's final assignment, then the
    /// state file naming both the last checkpoint and this one, the map, and the state file
    /// with this one alone. A kill at any point leaves a state file whose checkpoint goes
    /// with the map file there ([`RunState::settle`]), and CSVs that start with its rows.
    /// The final assignment goes before the map (it needs only the map in memory): a
    /// failure writing it must not leave a map.egm that holds the video while the state
    /// does not, or `--resume` would map the video twice. With `keyframes`, they are
    /// reconciled with the map and written after it, before the state (a resumed run
    /// reconciles them with the map it resumes from); checkpoints inside a video, taken
    /// while the map stage holds the keyframes, leave the last written ones.
    fn save(
        &mut self,
        sink: &mut CsvSink,
        map: &Map,
        keyframes: Option<&mut KeyframePool>,
        state: &mut RunState,
    ) -> Result<()> {
        state.rows = sink.rows();
        state.next = None;
        sink.save()?;
        files::write_final_visits(&self.out.final_visits, map)?;
        let under_way = RunState {
            next: Some(Box::new(state.clone())),
            ..self.saved.clone()
        };
        write_state(&self.out.state, &under_way)?;
        files::save_map(&self.out.map, map)?;
        if let Some(k) = keyframes {
            k.reconcile(map)?;
            k.write(&self.out.dir)?;
        }
        state.map = FileCheck::of(&self.out.map)?;
        write_state(&self.out.state, state)?;
        self.saved = state.clone();
        Ok(())
    }
}

fn write_state(path: &Path, state: &RunState) -> Result<()> {
    crate::atomic::write_file(path, &serde_json::to_vec_pretty(state)?)
}

/// Run `egomap run`, reporting to `reporter`, stopping at the next safe point on SIGINT or
/// SIGTERM; an error is reported too before it is returned.
pub fn run(cmd: &RunParams, reporter: &Arc<Reporter>) -> Result<RunSummary> {
    crate::interrupt::install();
    let res = run_with(cmd, &Faults::none(), reporter);
    if let Err(e) = &res {
        reporter.event("error", json!({ "message": chain_text(e) }));
    }
    res
}

/// Run `egomap run` with a fault plan (empty outside the tests), reporting to `reporter`.
pub fn run_with(cmd: &RunParams, faults: &Faults, reporter: &Arc<Reporter>) -> Result<RunSummary> {
    let t0 = std::time::Instant::now();
    cmd.validate()?;
    let recordings = recordings(cmd);
    if !cmd.gt.is_empty() && cmd.gt.len() != recordings.len() {
        if cmd.join {
            bail!(
                "--join reads the {} videos as one recording: give one --gt for it, not {}",
                cmd.videos.len(),
                cmd.gt.len()
            );
        }
        bail!(
            "{} videos but {} ground-truth files: give one --gt per video, in order",
            cmd.videos.len(),
            cmd.gt.len()
        );
    }
    let naming = if cmd.join {
        gopro_join_warning(&cmd.videos)
    } else {
        gopro_chapters_warning(&cmd.videos)
    };
    if let Some(w) = naming {
        reporter.warn(&w);
    }
    let out = Outputs::new(&cmd.output);
    check_paths(cmd, &out, &recordings)?;
    // Everything read before the first frame is decoded: a bad vocabulary or annotation
    // fails now, not after the video.
    let vocab = files::load_vocab_for_quantising(&cmd.vocab)?;
    let truths: Vec<Vec<Segment>> = cmd
        .gt
        .iter()
        .map(|p| egomap_eval::read_annotation(p).with_context(|| format!("--gt {}", p.display())))
        .collect::<Result<_>>()?;
    if !out.dir.is_dir() {
        std::fs::create_dir(&out.dir).with_context(|| format!("creating {}", out.dir.display()))?;
    }
    let mut manifest = Manifest::load(&out.dir)?;
    if !out.inter.is_dir() {
        manifest.record(&out.inter)?;
        std::fs::create_dir(&out.inter)
            .with_context(|| format!("creating {}", out.inter.display()))?;
    }
    let mut state: RunState = if cmd.resume && out.state.exists() {
        let saved: RunState = serde_json::from_slice(
            &std::fs::read(&out.state)
                .with_context(|| format!("reading {}", out.state.display()))?,
        )
        .with_context(|| format!("{}: not a run state", out.state.display()))?;
        let saved = saved.settle(&out.map)?;
        if !saved.has_progress() {
            // Killed before its first checkpoint: nothing of it to continue.
            reporter.info(&format!(
                "{} holds no checkpoint yet: starting afresh",
                out.state.display()
            ));
        }
        saved
    } else {
        if out.state.exists() {
            reporter.info(&format!(
                "{} holds an earlier run: starting afresh (--resume continues it instead)",
                out.dir.display()
            ));
        }
        RunState::default()
    };
    let resuming = cmd.resume && state.has_progress();
    if !resuming {
        state = RunState::default();
    }
    // The map file as it is now, whatever an older state file says: the next checkpoint
    // tells by it whether its own map was written.
    state.map = FileCheck::of(&out.map)?;
    // Each recording's files by name; a recording is known by its first file's.
    // The map this run continues (--map), loaded first: its videos' ids are taken.
    let input_map = cmd.map.as_deref().map(files::load_map).transpose()?;
    let mut names: Vec<Vec<String>> = recordings
        .iter()
        .map(|r| {
            r.iter()
                .map(|p| crate::naming::video_name(&p.display().to_string()))
                .collect()
        })
        .collect();
    unique_video_names(
        &mut names,
        input_map.as_ref().map(Map::video_ids).unwrap_or_default(),
    );
    if resuming && !state.recordings.is_empty() && !names.starts_with(&state.recordings) {
        // Done and partial videos are known by their first file's name only: with other
        // chapters, or --join given or dropped, a video would be skipped or mapped twice.
        bail!(
            "{} continues a run of other videos: it read {}, this run reads {}; give \
             --resume the same videos (with --join if it had it), or start afresh without \
             --resume",
            out.state.display(),
            describe_recordings(&state.recordings),
            describe_recordings(&names)
        );
    }
    state.recordings = names.clone();
    state.gt = cmd.gt.clone();
    let mut checkpoints = Checkpoints {
        out: &out,
        saved: state.clone(),
    };
    let mut map = if resuming && out.map.exists() {
        reporter.info(&format!("resuming from {}", out.map.display()));
        let m = files::load_map(&out.map)?;
        cmd.model.check_continuing(&m, &out.map)?;
        m
    } else if let (Some(m), Some(p)) = (input_map, &cmd.map) {
        cmd.model.check_continuing(&m, p)?;
        m
    } else {
        if let Some(w) = files::dense_vocabulary_warning(&vocab) {
            reporter.warn(&w);
        }
        Map::new(&vocab, cmd.model.map_params()?)?
    };
    map.check_vocabulary(vocab.k as usize, egomap_map::vocabulary_fingerprint(&vocab))?;
    if !resuming && map.params().revise == egomap_map::Revise::Off {
        // Without revision visits.csv is final and no final-visits.csv is written: one left
        // here by an earlier revising run would be taken for this run's.
        if manifest.remove_file(&out.final_visits)? {
            reporter.info(&format!(
                "removed {} of an earlier run (this run does not revise)",
                out.final_visits.display()
            ));
        } else if out.final_visits.exists() {
            reporter.warn(&format!(
                "{} was not written by a run here, so it stays; this run does not revise, \
                 and it is not this run's",
                out.final_visits.display()
            ));
        }
    } else {
        manifest.record(&out.final_visits)?;
    }
    // Keyframes of a resumed run continue from its checkpoint; visits it did not keep
    // (the one a stop dropped) are dropped by the reconciliation.
    let mut keyframes = if resuming {
        let mut k = KeyframePool::load(&out.dir, KeyframeBounds::default())?;
        k.reconcile(&map)?;
        k
    } else {
        KeyframePool::new(KeyframeBounds::default())
    };
    let mut sink = Some(CsvSink::create(
        &out.visits,
        &out.frames,
        resuming.then_some(state.rows),
    )?);
    if let Some(s) = sink.as_mut() {
        s.set_faults(faults.clone());
    }

    let qparams = files::quantise_params(
        cmd.rate,
        cmd.max_side,
        cmd.folder_fps,
        cmd.max_features,
        false,
    );
    let quantiser = Quantiser::new(&vocab, &qparams)?;
    let mut motion_params = MotionParams::default();
    if let Some(t) = cmd.motion_threshold {
        motion_params.threshold = t;
    }
    motion_params.validate()?;
    let mut summary = RunSummary {
        output: cmd.output.clone(),
        ..RunSummary::default()
    };
    for (vi, chapters) in recordings.iter().enumerate() {
        let video = &chapters[0];
        let name = names[vi][0].clone();
        if state.done.contains(&name) {
            reporter.info(&format!("{name} already done (resume), skipping"));
            continue;
        }
        if crate::interrupt::requested() {
            summary.interrupted = true;
            break;
        }
        let resume = state
            .partial
            .as_ref()
            .filter(|p| p.video == name)
            .map(|p| p.resume.clone());
        if let Some(r) = &resume {
            reporter.info(&format!(
                "{name}: resuming at frame {} (segment {}, {} visits done)",
                r.start_frame, r.position.next_segment, r.position.summary.visits
            ));
        }
        let manual: Option<&[Segment]> = if cmd.manual_segmentation {
            truths.get(vi).map(Vec::as_slice)
        } else {
            None
        };
        let reader = FrameReader::open_chapters(
            chapters,
            &files::decode_params(cmd.max_side, cmd.folder_fps),
        )
        .with_context(|| format!("opening {}", video.display()))?;
        let info = reader.info().clone();
        let frames_file = out.inter.join(format!("{name}.egq"));
        let motion_file = out.inter.join(format!("{name}.egs"));
        for f in [&frames_file, &motion_file] {
            manifest.record(f)?;
            manifest.record(&egomap_format::partial_path(f))?;
        }
        let job = VideoJob {
            name: &name,
            source: files::source_info(&info),
            vocab: &vocab,
            stride: qparams.reader.stride,
            quantiser: &quantiser,
            motion: &motion_params,
            frames_file: &frames_file,
            motion_file: &motion_file,
            manual,
            resume,
            faults,
            keyframes: Some(&mut keyframes),
        };
        let counters = Arc::new(Counters::default());
        let expected_obs = info.frame_count.map(|n| {
            (n as f64 * crate::stages::bow_fps(job.stride, info.fps) / info.fps).ceil() as u64
        });
        let watch = reporter.watch(&name, info.frame_count, expected_obs, Arc::clone(&counters));
        let mut s = sink.take().context("internal: no CSV sink")?;
        let mut save_inside = |m: &Map, csv: &mut CsvSink, r: Resume| -> Result<()> {
            let (frame, visits) = (r.start_frame, r.position.summary.visits);
            let t = std::time::Instant::now();
            state.partial = Some(Partial {
                video: name.clone(),
                resume: r,
            });
            checkpoints.save(csv, m, None, &mut state)?;
            reporter.event(
                "checkpoint",
                json!({ "video": name, "frame": frame, "visits": visits,
                        "seconds": t.elapsed().as_secs_f64() }),
            );
            Ok(())
        };
        let periodic = crate::stages::Checkpointing {
            every: cmd.checkpoint_every,
            save: &mut save_inside,
        };
        let run = crate::stages::run_video(
            job,
            reader,
            &mut map,
            &mut s,
            Some(periodic),
            &counters,
            reporter,
        )
        .with_context(|| format!("processing {}", video.display()));
        watch.finish();
        let run = run?;
        summary.frames += run.frames;
        summary.observations += run.observations;
        summary.video_seconds += run.frames as f64 / info.fps.max(1e-9);
        match run.outcome {
            Outcome::Finished {
                summary: s2,
                motion,
            } => {
                summary.visits += s2.visits;
                state.done.push(name.clone());
                state.partial = None;
                let confidence = s.video_confidence();
                state.videos.push(crate::outputs::VideoSummary::new(
                    &name,
                    &s2,
                    map.num_stations(),
                    &confidence,
                ));
                checkpoints.save(&mut s, &map, Some(&mut keyframes), &mut state)?;
                sink = Some(s);
                // The stopped run's partial intermediates this video superseded.
                for f in [&frames_file, &motion_file] {
                    manifest.remove_file(&egomap_format::partial_path(f))?;
                }
                draw_beta_plot(
                    &out.dir,
                    &name,
                    &motion_file,
                    &motion,
                    truths.get(vi).map(Vec::as_slice),
                    &motion_params,
                    info.fps,
                )?;
                reporter.info(&format!(
                    "{name}: {} frames, {} visits, map has {} stations; {}",
                    run.frames,
                    s2.visits,
                    map.num_stations(),
                    crate::outputs::confidence_line(&confidence, map.params().new_station)
                ));
                if let Some(line) = crate::outputs::revision_line(&s2) {
                    reporter.info(&format!("{name}: {line}"));
                }
                reporter.event(
                    "video",
                    json!({
                        "video": name, "frames": run.frames, "observations": run.observations,
                        "visits": s2.visits, "new_stations": s2.new_stations,
                        "stations": map.num_stations(), "segments": motion.segments.len(),
                        "fallback_frames": motion.fallback_frames,
                    }),
                );
            }
            Outcome::Stopped {
                resume: Some(r),
                error,
            } => {
                let at = r.start_frame;
                state.partial = Some(Partial {
                    video: name.clone(),
                    resume: r,
                });
                let checkpoint = checkpoints.save(&mut s, &map, Some(&mut keyframes), &mut state);
                let saved = match &checkpoint {
                    Ok(_) => {
                        let unreadable = error.as_ref().is_some_and(|e| e.stage == Stage::Decoder);
                        format!(
                            "the map and outputs are saved in {} at the last visit boundary \
                             (frame {at} of {name}, {} visits); {}: {}",
                            out.dir.display(),
                            state.rows.visits,
                            if unreadable {
                                "the video could not be read there: repair or replace it, then"
                            } else {
                                "to continue"
                            },
                            resume_command()
                        )
                    }
                    Err(ce) => {
                        format!(
                            "the checkpoint could not be saved ({}); the last one stays",
                            chain_text(ce)
                        )
                    }
                };
                if checkpoint.is_ok() {
                    summary.visits = state.rows.visits as usize;
                }
                match error {
                    Some(e) => {
                        reporter.event("stage_error", json!({ "video": name, "stage": e.stage.to_string(), "message": chain_text(&*e.cause) }));
                        return Err(crate::Error::from(e)
                            .context(format!("processing {}; {saved}", video.display())));
                    }
                    None => {
                        reporter.warn(&format!("interrupted in {name}: {saved}"));
                        reporter.event("interrupted", json!({ "video": name, "frame": at }));
                        summary.interrupted = true;
                        summary.stations = map.num_stations();
                        summary.wall_seconds = t0.elapsed().as_secs_f64();
                        write_summary(&out.dir, &state.videos, &summary)?;
                        report_summary(reporter, &summary);
                        return Ok(summary);
                    }
                }
            }
            Outcome::Stopped {
                resume: None,
                error,
            } => {
                let e = error
                    .map(crate::Error::from)
                    .unwrap_or_else(|| crate::error::err!("stopped"));
                return Err(e.context(format!(
                    "processing {}; its outputs are not saved (the last checkpoint stays)",
                    video.display()
                )));
            }
        }
    }
    if let Some(s) = sink.take() {
        s.commit()?;
    }
    let mut jf = AtomicFile::create(out.dir.join("map.json"))?;
    map.write_json(&mut jf)?;
    jf.commit()?;
    summary.stations = map.num_stations();
    crate::figures::map_figures(&map, &out.dir)?;
    if !cmd.gt.is_empty() {
        // With revision, stations may be renumbered at the end of each video, so the
        // rows of visits.csv are comparable only within a video: score the map's final
        // assignment (written at the last checkpoint) instead.
        let scored = if map.params().revise == egomap_map::Revise::Off {
            Scored {
                path: &out.visits,
                what: "the online decisions",
            }
        } else {
            Scored {
                path: &out.final_visits,
                what: "the map's final assignment after revision",
            }
        };
        evaluate(cmd, &names, &scored, &out.dir, &mut summary)?;
    }
    summary.wall_seconds = t0.elapsed().as_secs_f64();
    write_summary(&out.dir, &state.videos, &summary)?;
    if !cmd.no_report {
        let firsts: Vec<String> = names.iter().map(|r| r[0].clone()).collect();
        let truth = crate::page::truth_of(&firsts, &cmd.gt)?;
        let report = out.dir.join(egomap_report::REPORT_FILE);
        crate::page::write(
            &out.dir,
            &map,
            truth.as_ref(),
            &report,
            "What the map learnt",
        )?;
    }
    if !cmd.keep_intermediates {
        // Only what this invocation wrote: a no-op --resume of a run that kept its
        // intermediates keeps them, and files of the user's in the folder stay.
        for chapters in names.iter() {
            for ext in ["egq", "egs"] {
                let f = out.inter.join(format!("{}.{ext}", chapters[0]));
                if manifest.recorded_now(&f) {
                    manifest.remove_file(&f)?;
                }
            }
        }
        manifest.remove_empty_folder(&out.inter);
    }
    summary.wall_seconds = t0.elapsed().as_secs_f64();
    report_summary(reporter, &summary);
    Ok(summary)
}

/// Every path of the run checked before any work ([`egomap_format::PathPlan`]): the
/// inputs exist and are readable, the output folder can be written, and no file the run
/// writes in it is one of the inputs (`--map OUT/map.egm` without `--resume`, a video in
/// `OUT`).
fn check_paths(cmd: &RunParams, out: &Outputs, recordings: &[Vec<PathBuf>]) -> Result<()> {
    let mut plan = egomap_format::PathPlan::new();
    for r in recordings {
        files::video_inputs(&mut plan, "VIDEO", r);
    }
    plan.input("--vocab", &cmd.vocab);
    if let Some(m) = &cmd.map {
        plan.input("--map", m);
    }
    plan.inputs("--gt", &cmd.gt);
    plan.output_folder("-o", &out.dir);
    if out.dir.is_dir() {
        let mut written = vec![
            out.state.clone(),
            out.visits.clone(),
            out.frames.clone(),
            out.final_visits.clone(),
            out.dir.join("map.json"),
            out.dir.join("eval.txt"),
            out.dir.join(egomap_report::REPORT_FILE),
            out.dir.join(egomap_report::keyframes::INDEX_FILE),
            out.dir.join(crate::manifest::MANIFEST_FILE),
        ];
        for f in [
            "map.png",
            "map.svg",
            "map.dot",
            "matching.png",
            "matching.svg",
        ] {
            written.push(out.dir.join(f));
        }
        for r in recordings {
            let name = crate::naming::video_name(&r[0].display().to_string());
            written.extend(files::plot_paths(&out.dir.join(format!("{name}.beta"))));
        }
        // The map is an output unless this run continues it (--resume reads and rewrites
        // its own checkpoint).
        if !(cmd.resume && out.state.exists()) {
            written.push(out.map.clone());
        }
        for f in &written {
            plan.output("-o", f);
        }
    }
    Ok(plan.check()?)
}

/// The command line that continues this run: this one, with `--resume`.
fn resume_command() -> String {
    let quote = |a: String| {
        if !a.is_empty()
            && a.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@".contains(&b))
        {
            a
        } else {
            format!("'{}'", a.replace('\'', "'\\''"))
        }
    };
    let mut args: Vec<String> = std::env::args().map(quote).collect();
    if let Some(first) = args.first_mut() {
        *first = "egomap".into();
    }
    if !args.iter().any(|a| a == "--resume") {
        args.push("--resume".into());
    }
    args.join(" ")
}

fn report_summary(reporter: &Reporter, s: &RunSummary) {
    reporter.event(
        "summary",
        json!({
            "frames": s.frames, "observations": s.observations,
            "video_seconds": s.video_seconds, "wall_seconds": s.wall_seconds,
            "real_time_multiple": s.video_seconds / s.wall_seconds.max(1e-9),
            "visits": s.visits, "stations": s.stations, "ami": s.ami,
            "true_stations": s.true_stations, "interrupted": s.interrupted,
            "output": s.output.display().to_string(),
        }),
    );
}

/// The β̂ plot of a finished video, with ground truth shaded when known.
fn draw_beta_plot(
    dir: &Path,
    name: &str,
    motion_file: &Path,
    motion: &MotionSummary,
    truth: Option<&[Segment]>,
    params: &MotionParams,
    fps: f64,
) -> Result<()> {
    let (_, _, mframes, _, _): (_, SourceInfo, Vec<MotionFrame>, _, MotionSummary) =
        egomap_format::read_stream(motion_file, FileKind::Motion)?;
    crate::figures::beta_plot(
        &dir.join(format!("{name}.beta")),
        &mframes,
        &motion.segments,
        truth,
        params,
        fps,
        name,
    )
}

/// `[a] [b+c]` for recordings `a` and `b` joined with `c`.
fn describe_recordings(r: &[Vec<String>]) -> String {
    r.iter()
        .map(|v| format!("[{}]", v.join("+")))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The videos of `egomap run`, grouped into recordings: all of them in one with `--join`,
/// else one each.
fn recordings(cmd: &RunParams) -> Vec<Vec<PathBuf>> {
    if cmd.join {
        vec![cmd.videos.clone()]
    } else {
        cmd.videos.iter().map(|v| vec![v.clone()]).collect()
    }
}

/// GoPro's file names: `GOPR0042` then `GP010042`, `GP020042`, ... (HERO5 and older), or
/// `GH010042`, `GH020042`, ... (`GX` for HEVC, `GL` for the low-resolution `.LRV` proxies;
/// HERO6 and newer): the recording's number and the chapter (0 for `GOPR`).
fn gopro_chapter(path: &Path) -> Option<(String, u32)> {
    let stem = path.file_stem()?.to_str()?.to_ascii_uppercase();
    let digits = |s: &str| s.len() == 4 && s.bytes().all(|b| b.is_ascii_digit());
    if let Some(n) = stem.strip_prefix("GOPR") {
        return digits(n).then(|| (format!("GP{n}"), 0));
    }
    let (kind, rest) = stem.split_at_checked(2)?;
    if !matches!(kind, "GP" | "GH" | "GX" | "GL") || rest.len() != 6 || !rest.is_ascii() {
        return None;
    }
    let (chapter, n) = rest.split_at(2);
    if !(digits(n) && chapter.bytes().all(|b| b.is_ascii_digit())) {
        return None;
    }
    // GP01.. follow GOPR (chapter 0); GH/GX count from 01.
    Some((format!("{kind}{n}"), chapter.parse().ok()?))
}

/// `b` is the chapter after `a` in the same recording (both from [`gopro_chapter`]).
fn next_chapter(a: &(String, u32), b: &(String, u32)) -> bool {
    a.0 == b.0 && b.1 == a.1 + 1
}

/// A warning when two consecutive videos look like chapters of one GoPro recording but
/// `--join` was not given.
fn gopro_chapters_warning(videos: &[PathBuf]) -> Option<String> {
    videos.windows(2).find_map(|w| {
        let (a, b) = (gopro_chapter(&w[0])?, gopro_chapter(&w[1])?);
        next_chapter(&a, &b).then(|| {
            format!(
                "{} and {} look like chapters of one GoPro recording: --join reads a \
                 recording's chapters as one video (without it each file is a video of its \
                 own, and a visit that spans the split is cut in two)",
                w[0].display(),
                w[1].display()
            )
        })
    })
}

/// A warning when `--join` is given files named like GoPro chapters that are not the
/// consecutive chapters of one recording (out of order, a gap, or a glob that caught the
/// first chapters of several recordings).
fn gopro_join_warning(videos: &[PathBuf]) -> Option<String> {
    let chapters: Option<Vec<(String, u32)>> = videos.iter().map(|v| gopro_chapter(v)).collect();
    let chapters = chapters?;
    chapters
        .windows(2)
        .zip(videos.windows(2))
        .find_map(|(c, v)| {
            (!next_chapter(&c[0], &c[1])).then(|| {
                format!(
                    "--join: {} then {} are not consecutive chapters of one GoPro recording; the \
                 files are read in the order given, as one video",
                    v[0].display(),
                    v[1].display()
                )
            })
        })
}

/// The assignments file a run with ground truth scores, and what it holds.
struct Scored<'a> {
    path: &'a Path,
    what: &'static str,
}

/// AMI and the matching figure of the assignments in `scored` against the ground truth of
/// every recording; eval.txt says which assignments were scored.
fn evaluate(
    cmd: &RunParams,
    names: &[Vec<String>],
    scored: &Scored<'_>,
    dir: &Path,
    summary: &mut RunSummary,
) -> Result<()> {
    let predicted = egomap_eval::read_assignments(scored.path)?;
    let by_video = egomap_eval::group_by_video(predicted);
    let mut matching: Option<egomap_eval::Matching> = None;
    for (vi, files) in names.iter().enumerate() {
        let name = &files[0];
        let truth = egomap_eval::read_annotation(&cmd.gt[vi])?;
        let pred = by_video.get(name).cloned().unwrap_or_default();
        match &mut matching {
            None => matching = Some(egomap_eval::match_visits(&pred, &truth)?),
            Some(m) => m.add_video(&pred, &truth)?,
        }
    }
    if let Some(m) = matching {
        let report = egomap_eval::evaluate_matching(m)?;
        summary.ami = Some(report.ami());
        summary.true_stations = Some(report.truth_station_count());
        let name = scored.path.file_name().map_or_else(
            || scored.path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let text = format!(
            "scored: {name} ({})\n{report}\n{}\n",
            scored.what,
            report.contingency_table(30)
        );
        crate::atomic::write_file(&dir.join("eval.txt"), text.as_bytes())?;
        crate::figures::matching_figures(&report, dir)?;
    }
    Ok(())
}

/// Give every recording its own video id: a recording is known by its first file's name
/// (its video id in the map, its intermediates `{name}.egq`, and what `--resume` skips as
/// done), and cameras restart their file numbers on every card (two days' `GOPR0001.MP4`).
/// A recording whose name an earlier one has, or a video of the continued map (`taken`),
/// gets `-2`, `-3`, …; the same inputs always give the same names, so a resumed run finds
/// its videos again.
fn unique_video_names(names: &mut [Vec<String>], mut used: BTreeSet<String>) {
    for first in names.iter_mut().filter_map(|r| r.first_mut()) {
        *first = crate::naming::unique_video_name(&mut used, std::mem::take(first));
    }
}

#[cfg(test)]
mod chapter_name_tests {
    use super::*;

    #[test]
    fn gopro_names_give_recording_and_chapter() {
        let c = |s: &str| gopro_chapter(Path::new(s));
        assert_eq!(c("/media/GOPR0042.MP4"), Some(("GP0042".into(), 0)));
        assert_eq!(c("GP010042.MP4"), Some(("GP0042".into(), 1)));
        assert_eq!(c("gh020042.mp4"), Some(("GH0042".into(), 2)));
        assert_eq!(c("GX110042.MP4"), Some(("GX0042".into(), 11)));
        assert_eq!(c("GL010042.LRV"), Some(("GL0042".into(), 1)));
        for other in [
            "GH01004.MP4",
            "GH0100420.MP4",
            "GZ010042.MP4",
            "video.mp4",
            "GOPRO.MP4",
            "GH0é042.MP4",
        ] {
            assert_eq!(c(other), None, "{other}");
        }
    }

    #[test]
    fn consecutive_chapters_without_join_are_warned_about() {
        let v = |names: &[&str]| names.iter().map(PathBuf::from).collect::<Vec<_>>();
        let w = gopro_chapters_warning(&v(&["GH010042.MP4", "GH020042.MP4"])).unwrap();
        assert!(w.contains("GH010042.MP4") && w.contains("--join"), "{w}");
        assert!(gopro_chapters_warning(&v(&["GOPR0042.MP4", "GP010042.MP4"])).is_some());
        // Separate recordings, or chapters out of order: nothing to say.
        assert!(gopro_chapters_warning(&v(&["GH010042.MP4", "GH010043.MP4"])).is_none());
        assert!(gopro_chapters_warning(&v(&["GH020042.MP4", "GH010042.MP4"])).is_none());
        assert!(gopro_chapters_warning(&v(&["a.mp4", "b.mp4"])).is_none());
    }

    #[test]
    fn joined_files_that_are_not_one_recordings_chapters_are_warned_about() {
        let v = |names: &[&str]| names.iter().map(PathBuf::from).collect::<Vec<_>>();
        let ok = v(&["GOPR0042.MP4", "GP010042.MP4", "GP020042.MP4"]);
        assert!(gopro_join_warning(&ok).is_none());
        assert!(gopro_join_warning(&v(&["GH010042.MP4", "GH020042.MP4"])).is_none());
        // A glob that caught the first chapter of two recordings; out of order; a gap.
        for bad in [
            ["GH010042.MP4", "GH010043.MP4"],
            ["GH020042.MP4", "GH010042.MP4"],
            ["GH010042.MP4", "GH030042.MP4"],
        ] {
            let w = gopro_join_warning(&v(&bad)).unwrap();
            assert!(w.contains(bad[0]) && w.contains(bad[1]), "{w}");
        }
        // Other names: nothing to check.
        assert!(gopro_join_warning(&v(&["part2.mp4", "part1.mp4"])).is_none());
    }

    #[test]
    fn repeated_recording_names_are_made_unique_the_same_way_every_time() {
        let n = |v: &[&[&str]]| -> Vec<Vec<String>> {
            v.iter()
                .map(|r| r.iter().map(|s| s.to_string()).collect())
                .collect()
        };
        let input = n(&[
            &["GOPR0001"],
            &["GOPR0001", "GP010001"],
            &["GOPR0001-2"],
            &["GOPR0001"],
        ]);
        let mut names = input.clone();
        unique_video_names(&mut names, BTreeSet::new());
        let firsts: Vec<&str> = names.iter().map(|r| r[0].as_str()).collect();
        assert_eq!(
            firsts,
            ["GOPR0001", "GOPR0001-2", "GOPR0001-2-2", "GOPR0001-3"]
        );
        assert_eq!(
            names[1][1], "GP010001",
            "chapters after the first keep their names"
        );
        let mut again = input;
        unique_video_names(&mut again, BTreeSet::new());
        assert_eq!(again, names);
        // Continuing a map that already has a GOPR0001 (yesterday's card).
        let mut today = n(&[&["GOPR0001"], &["GOPR0002"]]);
        unique_video_names(&mut today, BTreeSet::from(["GOPR0001".to_string()]));
        assert_eq!(today, n(&[&["GOPR0001-2"], &["GOPR0002"]]));
    }
}

#[cfg(test)]
mod checkpoint_tests {
    use super::*;

    fn at(video: &str, frame: u64) -> RunState {
        RunState {
            partial: Some(Partial {
                video: video.into(),
                resume: Resume {
                    position: egomap_map::StreamPosition::default(),
                    start_frame: frame,
                },
            }),
            ..RunState::default()
        }
    }

    /// A kill while a checkpoint is saved leaves the last one and the one under way in the
    /// state file; the map file there says which of them it goes with.
    #[test]
    fn a_checkpoint_under_way_holds_once_its_map_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let map = dir.path().join("map.egm");
        let old_state = |map_check| RunState {
            map: map_check,
            ..at("v", 100)
        };
        let under_way = |map_check| RunState {
            next: Some(Box::new(at("v", 250))),
            ..old_state(map_check)
        };
        // No map yet, none written: the earlier state (here: before any checkpoint).
        assert_eq!(under_way(None).settle(&map).unwrap(), old_state(None));
        std::fs::write(&map, b"the map at frame 100").unwrap();
        let first = FileCheck::of(&map).unwrap();
        assert!(first.is_some());
        // The map is still the earlier one: the earlier state holds.
        assert_eq!(
            under_way(first).settle(&map).unwrap(),
            old_state(first),
            "the new map was not written"
        );
        // The new map is in place: the checkpoint under way holds, knowing its map.
        std::fs::write(&map, b"the map at frame 250").unwrap();
        let second = FileCheck::of(&map).unwrap();
        assert_ne!(first, second);
        let settled = under_way(first).settle(&map).unwrap();
        assert_eq!(
            settled,
            RunState {
                map: second,
                ..at("v", 250)
            }
        );
        assert!(settled.has_progress() && !RunState::default().has_progress());
        // A state with no checkpoint under way is what it says.
        assert_eq!(old_state(first).settle(&map).unwrap(), old_state(first));
        // The state file keeps both through a round trip.
        let text = serde_json::to_string(&under_way(first)).unwrap();
        let back: RunState = serde_json::from_str(&text).unwrap();
        assert_eq!(back, under_way(first));
        // State files of earlier versions have neither field.
        let old: RunState = serde_json::from_str(r#"{"done":["a"]}"#).unwrap();
        assert_eq!((old.map, old.next), (None, None));
    }
}
