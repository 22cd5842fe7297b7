//! `egomap run`: the whole pipeline over one or more videos, stages connected by bounded
//! channels.
//!
//! Per video: one decoder thread (the OpenCV adapter's reader); the main thread fans frames
//! out to the motion stage (every frame) and to the quantisation stage (frames at the
//! bag-of-words rate), each on its own thread behind a bounded channel, so a slow stage
//! applies backpressure to the decoder instead of growing a queue. Both stages stream their
//! records to intermediate files as they go (memory stays flat whatever the video length).
//! When the video's segmentation is final, the map stage streams the observations back and
//! localises and learns visit by visit. Several videos continue one map.
//!
//! The map runs after a video's motion stage because the minimum-duration clean-up of the
//! segmentation (visits ≥ 10 s, transitions ≥ 3 s) needs the future; see
//! `docs/architecture.md`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{anyhow, bail, Context, Result};
use clap::Args;
use crossbeam_channel::bounded;
use egomap_format::{
    FileKind, FrameObservation, MotionFrame, MotionSummary, Segment, SourceInfo, StreamReader,
    StreamWriter, Vocabulary,
};
use egomap_map::{Event, FrameCsvWriter, Map, VisitCsvWriter};
use egomap_motion::MotionParams;
use egomap_opencv::reader::{FrameReader, GrayFrame, ReaderParams, Resize, Selector, Stride};
use egomap_quantise::Quantiser;

use crate::atomic::AtomicFile;
use crate::files;
use crate::mapargs::MapArgs;
use crate::progress::Progress;

/// Flags of `egomap run`.
#[derive(Debug, Args)]
pub struct RunCmd {
    /// Videos, in order; they continue one map.
    #[arg(required = true)]
    pub videos: Vec<PathBuf>,
    /// The vocabulary (.egv).
    #[arg(long)]
    pub vocab: PathBuf,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Continue this existing map.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Ground-truth annotation CSVs, one per video, in the same order: evaluate too.
    #[arg(long, num_args = 1..)]
    pub gt: Vec<PathBuf>,
    /// Use the ground-truth segments instead of motion segmentation (manual segmentation).
    #[arg(long, requires = "gt")]
    pub manual_segmentation: bool,
    /// Bag-of-words rate, frames per second (motion runs on every frame).
    #[arg(long, default_value_t = 5.0)]
    pub rate: f64,
    /// Decode frames with the long side capped at this many pixels.
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Keep every stage's intermediate file in OUTPUT/intermediates.
    #[arg(long)]
    pub keep_intermediates: bool,
    /// Continue an interrupted run in OUTPUT: videos already done are skipped.
    #[arg(long)]
    pub resume: bool,
    /// No progress bars.
    #[arg(short, long)]
    pub quiet: bool,
    #[command(flatten)]
    pub model: MapArgs,
}

/// What one run produced, for the demo's summary.
#[derive(Debug, Default)]
pub struct RunSummary {
    /// Frames decoded over all videos.
    pub frames: u64,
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
}

const STATE_FILE: &str = "run-state.json";

#[derive(serde::Serialize, serde::Deserialize, Default)]
struct RunState {
    done: Vec<String>,
}

/// Run `egomap run`.
pub fn run(cmd: &RunCmd) -> Result<RunSummary> {
    crate::interrupt::install();
    let t0 = std::time::Instant::now();
    if !cmd.gt.is_empty() && cmd.gt.len() != cmd.videos.len() {
        bail!(
            "{} videos but {} ground-truth files: give one --gt per video, in order",
            cmd.videos.len(),
            cmd.gt.len()
        );
    }
    std::fs::create_dir_all(&cmd.output)
        .with_context(|| format!("creating {}", cmd.output.display()))?;
    let inter = cmd.output.join("intermediates");
    std::fs::create_dir_all(&inter).with_context(|| format!("creating {}", inter.display()))?;
    let vocab = files::load_vocab(&cmd.vocab)?;
    let map_path = cmd.output.join("map.egm");
    let state_path = cmd.output.join(STATE_FILE);
    let mut state: RunState = if cmd.resume && state_path.exists() {
        serde_json::from_slice(&std::fs::read(&state_path)?)
            .with_context(|| format!("reading {}", state_path.display()))?
    } else {
        RunState::default()
    };
    let mut map = if cmd.resume && map_path.exists() {
        eprintln!("egomap: resuming from {}", map_path.display());
        files::load_map(&map_path)?
    } else if let Some(p) = &cmd.map {
        files::load_map(p)?
    } else {
        Map::new(&vocab, cmd.model.params()?)?
    };
    map.check_vocabulary(vocab.k as usize, egomap_map::vocabulary_fingerprint(&vocab))?;

    // Per-visit and per-frame CSVs accumulate over videos; on resume they are re-read and
    // rewritten, so the final files cover every video.
    let visits_path = cmd.output.join("visits.csv");
    let frames_path = cmd.output.join("localisation.csv");
    let old_visits = if cmd.resume && visits_path.exists() {
        std::fs::read_to_string(&visits_path).ok()
    } else {
        None
    };
    let old_frames = if cmd.resume && frames_path.exists() {
        std::fs::read_to_string(&frames_path).ok()
    } else {
        None
    };
    let mut visits_csv = VisitCsvWriter::new(AtomicFile::create(&visits_path)?)?;
    let mut frames_csv = FrameCsvWriter::new(AtomicFile::create(&frames_path)?)?;
    let mut extra_visits = String::new();
    let mut extra_frames = String::new();
    if let Some(s) = old_visits {
        extra_visits = s.lines().skip(1).map(|l| format!("{l}\n")).collect();
    }
    if let Some(s) = old_frames {
        extra_frames = s.lines().skip(1).map(|l| format!("{l}\n")).collect();
    }

    let mut summary = RunSummary {
        output: cmd.output.clone(),
        ..RunSummary::default()
    };
    let motion_params = MotionParams::default();
    for (vi, video) in cmd.videos.iter().enumerate() {
        let name = crate::cmd_map::video_name(&video.display().to_string());
        if state.done.contains(&name) {
            eprintln!("egomap: {name} already done (resume), skipping");
            continue;
        }
        if crate::interrupt::requested() {
            break;
        }
        let frames_file = inter.join(format!("{name}.egq"));
        let motion_file = inter.join(format!("{name}.egs"));
        let stages = run_stages(
            video,
            &vocab,
            cmd,
            &motion_params,
            &frames_file,
            &motion_file,
        )
        .with_context(|| format!("processing {}", video.display()))?;
        summary.frames += stages.frames;
        summary.video_seconds += stages.seconds;
        let segments: Vec<Segment> = if cmd.manual_segmentation {
            egomap_eval::read_annotation(&cmd.gt[vi])?
        } else {
            stages.motion.segments.clone()
        };
        // The β̂ plot, with ground truth shaded when known.
        let truth = cmd
            .gt
            .get(vi)
            .map(egomap_eval::read_annotation)
            .transpose()?;
        let (_, _, mframes, _, _): (_, SourceInfo, Vec<MotionFrame>, _, MotionSummary) =
            egomap_format::read_stream(&motion_file, FileKind::Motion)?;
        crate::cmd_segment::draw_plot(
            &cmd.output.join(format!("{name}.beta")),
            &mframes,
            &stages.motion.segments,
            truth.as_deref(),
            &motion_params,
            stages.fps,
            &name,
        )?;
        drop(mframes);
        if stages.interrupted {
            eprintln!("egomap: interrupted in {name}: the map keeps the videos before it; run again with --resume");
            break;
        }
        // The map stage: stream the observations back.
        let reader = StreamReader::<FrameObservation>::open(&frames_file, FileKind::Frames)?;
        let progress = Progress::new("map", Some(stages.observations), cmd.quiet);
        let mut sink_err: Option<anyhow::Error> = None;
        let mut sink = |e: Event| {
            let res = match &e {
                Event::Frame(row) => {
                    progress.inc(1);
                    frames_csv.write(row)
                }
                Event::Visit(row) => {
                    progress.set_message(format!("{} visits", row.visit + 1));
                    visits_csv.write(row)
                }
                _ => Ok(()),
            };
            if let Err(err) = res {
                sink_err.get_or_insert(err.into());
            }
        };
        let s = egomap_map::run_stream(&mut map, reader, &segments, &name, &mut sink)
            .with_context(|| format!("map stage on {name}"))?;
        progress.finish();
        if let Some(e) = sink_err {
            return Err(e.context("writing CSV outputs"));
        }
        summary.visits += s.visits;
        files::save_map(&map_path, &map)?;
        state.done.push(name.clone());
        crate::atomic::write_file(&state_path, &serde_json::to_vec_pretty(&state)?)?;
        if !cmd.quiet {
            eprintln!(
                "egomap: {name}: {} frames, {} visits, map has {} stations",
                stages.frames,
                s.visits,
                map.num_stations()
            );
        }
    }
    // Finish the CSVs (rows of earlier, resumed runs first).
    let v = visits_csv.finish()?;
    let f = frames_csv.finish()?;
    v.commit()?;
    f.commit()?;
    if !extra_visits.is_empty() {
        prepend_rows(&visits_path, &extra_visits)?;
    }
    if !extra_frames.is_empty() {
        prepend_rows(&frames_path, &extra_frames)?;
    }
    files::save_map(&map_path, &map)?;
    let json = cmd.output.join("map.json");
    let mut jf = AtomicFile::create(&json)?;
    map.write_json(&mut jf)?;
    jf.commit()?;
    summary.stations = map.num_stations();
    crate::figures::map_figures(&map, &cmd.output)?;

    if !cmd.gt.is_empty() {
        let predicted = egomap_eval::read_assignments(&visits_path)?;
        let by_video = egomap_eval::group_by_video(predicted);
        let mut matching: Option<egomap_eval::Matching> = None;
        for (vi, video) in cmd.videos.iter().enumerate() {
            let name = crate::cmd_map::video_name(&video.display().to_string());
            let truth = egomap_eval::read_annotation(&cmd.gt[vi])?;
            let pred = by_video.get(&name).cloned().unwrap_or_default();
            match &mut matching {
                None => matching = Some(egomap_eval::match_visits(&pred, &truth)?),
                Some(m) => m.add_video(&pred, &truth)?,
            }
        }
        if let Some(m) = matching {
            let report = egomap_eval::evaluate_matching(m)?;
            summary.ami = Some(report.ami());
            summary.true_stations = Some(report.truth_station_count());
            let text = format!("{report}\n{}\n", report.contingency_table(30));
            crate::atomic::write_file(&cmd.output.join("eval.txt"), text.as_bytes())?;
            let circle = egomap_eval::MatchingCircle::from_report(&report);
            let opts = egomap_eval::FigureOptions::default();
            circle.render(cmd.output.join("matching.png"), &opts)?;
            crate::atomic::write_file(
                &cmd.output.join("matching.svg"),
                circle.to_svg(&opts)?.as_bytes(),
            )?;
        }
    }
    if !cmd.keep_intermediates {
        let _ = std::fs::remove_dir_all(&inter);
    }
    summary.wall_seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}

fn prepend_rows(path: &Path, rows: &str) -> Result<()> {
    let now = std::fs::read_to_string(path)?;
    let mut lines = now.lines();
    let header = lines.next().unwrap_or_default();
    let mut out = format!("{header}\n{rows}");
    for l in lines {
        out.push_str(l);
        out.push('\n');
    }
    crate::atomic::write_file(path, out.as_bytes())
}

struct StageOutput {
    frames: u64,
    observations: u64,
    seconds: f64,
    fps: f64,
    motion: MotionSummary,
    interrupted: bool,
}

/// Decode once; motion and quantisation concurrently; both stream to their files.
fn run_stages(
    video: &Path,
    vocab: &Vocabulary,
    cmd: &RunCmd,
    motion_params: &MotionParams,
    frames_file: &Path,
    motion_file: &Path,
) -> Result<StageOutput> {
    let qparams = crate::cmd_quantise::quantise_params(cmd.rate, cmd.max_side, 0, false);
    let quantiser = Quantiser::new(vocab, &qparams)?;
    let reader = FrameReader::open(
        video,
        &ReaderParams {
            resize: if cmd.max_side > 0 {
                Resize::MaxSide(cmd.max_side)
            } else {
                Resize::Native
            },
            stride: Stride::All,
            ..ReaderParams::default()
        },
    )?;
    let info = reader.info().clone();
    let source = SourceInfo {
        source: info.path.display().to_string(),
        width: info.out_width,
        height: info.out_height,
        fps: info.fps,
        frame_count: info.frame_count,
        processed_fps: info.fps,
    };
    let bow_source = SourceInfo {
        processed_fps: if cmd.rate > 0.0 {
            cmd.rate.min(info.fps)
        } else {
            info.fps
        },
        ..source.clone()
    };
    let mut motion_out = StreamWriter::<MotionFrame>::create(
        motion_file,
        FileKind::Motion,
        egomap_format::producer!(),
        egomap_format::Dims::default(),
        &source,
    )?;
    let mut frames_out = StreamWriter::<FrameObservation>::create(
        frames_file,
        FileKind::Frames,
        egomap_format::producer!(),
        files::vocab_dims(vocab),
        &bow_source,
    )?;
    let mut segmenter = egomap_motion::MotionSegmenter::new(motion_params.clone(), info.fps)?;
    let progress = Progress::new("decode", info.frame_count, cmd.quiet);

    // Bounded queues: a few frames of slack per stage.
    let (motion_tx, motion_rx) = bounded::<Arc<GrayFrame>>(16);
    let (quant_tx, quant_rx) = bounded::<Arc<GrayFrame>>(8);
    let mut frames = 0u64;
    let mut interrupted = false;
    let mut decode_error: Option<anyhow::Error> = None;

    let (motion_res, quant_res) = std::thread::scope(|s| {
        let motion = s.spawn(|| -> Result<()> {
            for f in motion_rx.iter() {
                let out = segmenter.push(egomap_motion::GreyFrame {
                    data: &f.data,
                    width: f.width,
                    height: f.height,
                    frame_index: f.index,
                    timestamp: f.timestamp,
                })?;
                motion_out.write(&out)?;
            }
            Ok(())
        });
        let quant = s.spawn(|| -> Result<u64> {
            let mut n = 0u64;
            for f in quant_rx.iter() {
                let obs = quantiser.quantise_frame(&f)?;
                frames_out.write(&obs)?;
                n += 1;
            }
            Ok(n)
        });
        // The same frame choice as `egomap quantise --rate`, so intermediates agree.
        let mut selector = Selector::new(qparams.reader.stride);
        for item in reader {
            if crate::interrupt::requested() {
                interrupted = true;
                break;
            }
            let f = match item {
                Ok(f) => f,
                Err(e) if e.is_recoverable() => {
                    eprintln!("egomap: warning: {e}; frame skipped");
                    continue;
                }
                Err(e) => {
                    decode_error = Some(anyhow!(e).context("decoder"));
                    break;
                }
            };
            frames += 1;
            progress.inc(1);
            let f = Arc::new(f);
            let take = selector.keep(f.index, f.timestamp);
            // A send fails only when the stage has stopped on an error: stop feeding and
            // let the join below report it.
            if motion_tx.send(Arc::clone(&f)).is_err() {
                break;
            }
            if take && quant_tx.send(f).is_err() {
                break;
            }
        }
        drop(motion_tx);
        drop(quant_tx);
        let m = motion
            .join()
            .map_err(|_| anyhow!("the motion stage panicked"))
            .and_then(|r| r.context("motion stage"));
        let q = quant
            .join()
            .map_err(|_| anyhow!("the quantisation stage panicked"))
            .and_then(|r| r.context("quantisation stage"));
        (m, q)
    });
    progress.finish();
    let motion_summary = segmenter.finish();
    let first_error = decode_error
        .or(motion_res.err())
        .or(quant_res.as_ref().err().map(|e| anyhow!("{e:#}")));
    if let Some(e) = first_error {
        let reason = format!("{e:#}");
        motion_out.finish_stopped(&motion_summary, &reason)?;
        frames_out.finish_stopped(&(), &reason)?;
        return Err(e);
    }
    let observations = quant_res.unwrap_or(0);
    if interrupted {
        motion_out.finish_stopped(&motion_summary, "interrupted by the user")?;
        frames_out.finish_stopped(&(), "interrupted by the user")?;
    } else {
        if frames < 2 {
            bail!(
                "{}: {frames} frame(s): too short for motion segmentation",
                video.display()
            );
        }
        motion_out.finish(&motion_summary)?;
        frames_out.finish(&())?;
    }
    Ok(StageOutput {
        frames,
        observations,
        seconds: frames as f64 / info.fps.max(1e-9),
        fps: info.fps,
        motion: motion_summary,
        interrupted,
    })
}
