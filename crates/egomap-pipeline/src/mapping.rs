//! One video's quantised frames and segments into a new or continued map: the work of
//! `egomap map` (the stage by itself, for reusing it between other tools; `egomap run`
//! streams the same map stage through its channels).

use std::path::{Path, PathBuf};

use egomap_format::{FileKind, FrameObservation, SourceInfo, StreamReader};
use egomap_map::{Event, Map, StreamSummary};

use crate::atomic::AtomicFile;
use crate::error::{bail, Context, Result};
use crate::model::ModelParams;
use crate::naming::{sibling, video_name};
use crate::outputs::{Confidence, CsvSink, VideoSummary};
use crate::progress::Progress;
use crate::{files, interrupt};

/// What to map and where the outputs go (the flags of `egomap map`).
#[derive(Clone, Debug)]
pub struct MapVideoParams {
    /// Quantised frames (.egq).
    pub frames: PathBuf,
    /// Segments from `egomap segment` (.egs), or None with `gt`.
    pub segments: Option<PathBuf>,
    /// A ground-truth annotation CSV as the segmentation (manual segmentation).
    pub gt: Option<PathBuf>,
    /// The map to continue (its parameters are kept), or None for a new one.
    pub map: Option<PathBuf>,
    /// The vocabulary the frames were quantised with (needed for a new map).
    pub vocab: Option<PathBuf>,
    /// The output map (.egm).
    pub output: PathBuf,
    /// Per-visit CSV [default: OUTPUT with .visits.csv].
    pub visits: Option<PathBuf>,
    /// Per-frame CSV [default: OUTPUT with .localisation.csv].
    pub localisation: Option<PathBuf>,
    /// The final assignment CSV [default: OUTPUT with .final-visits.csv]; asking for it
    /// from a map that does not revise is refused.
    pub final_visits: Option<PathBuf>,
    /// The map as JSON, for people.
    pub json: Option<PathBuf>,
    /// What this video did to the map, as JSON for scripts.
    pub summary: Option<PathBuf>,
    /// A folder for the map's figures (paper Fig. 1a).
    pub figures: Option<PathBuf>,
    /// The video's name in the map [default: the frames' source name].
    pub video_id: Option<String>,
    /// No progress bar.
    pub quiet: bool,
    /// The model's parameters as asked for.
    pub model: ModelParams,
}

/// What mapping one video did.
#[derive(Debug)]
pub struct MapVideoReport {
    /// The video's name in the map.
    pub video_id: String,
    /// The map stage's totals, the revision included.
    pub summary: StreamSummary,
    /// Stations in the map now.
    pub stations: usize,
    /// How sure the video's decisions were.
    pub confidence: Confidence,
    /// The map's new-station threshold (what "close" means).
    pub threshold: egomap_map::NewStationThreshold,
    /// The files written, map first.
    pub written: Vec<PathBuf>,
    /// The final assignment CSV, when the map revises (it is among `written`).
    pub final_visits: Option<PathBuf>,
}

/// Map one video: check every path first (nothing is written when one is wrong), then
/// stream the frames through the map, then write the CSVs, the final assignment, the map
/// and the optional outputs, each replaced only by a complete new file. A signal ends it
/// with an error and nothing written. `say` receives the lines a user should see before
/// the frames (a continued map, a vocabulary warning).
pub fn map_video(p: &MapVideoParams, say: &mut dyn FnMut(&str)) -> Result<MapVideoReport> {
    // From the start, so that a signal at any point ends the command as one during the
    // frames does: nothing written, the outputs as they were.
    interrupt::install();
    let visits_path = p
        .visits
        .clone()
        .unwrap_or_else(|| sibling(&p.output, ".visits.csv"));
    let frames_path = p
        .localisation
        .clone()
        .unwrap_or_else(|| sibling(&p.output, ".localisation.csv"));
    let final_path = p
        .final_visits
        .clone()
        .unwrap_or_else(|| sibling(&p.output, ".final-visits.csv"));
    let mut plan = egomap_format::PathPlan::new();
    plan.input("--frames", &p.frames);
    for (flag, path) in [
        ("--segments", &p.segments),
        ("--gt", &p.gt),
        ("--map", &p.map),
        ("--vocab", &p.vocab),
    ] {
        if let Some(path) = path {
            plan.input(flag, path);
        }
    }
    plan.output("-o", &p.output)
        .output("--visits", &visits_path)
        .output("--localisation", &frames_path)
        .output("--final-visits", &final_path);
    if let Some(j) = &p.json {
        plan.output("--json", j);
    }
    if let Some(j) = &p.summary {
        plan.output("--summary", j);
    }
    if let Some(d) = &p.figures {
        plan.output_folder("--figures", d);
    }
    plan.check()?;
    let mut reader = StreamReader::<FrameObservation>::open(&p.frames, FileKind::Frames)?;
    let source: SourceInfo = reader.preamble()?;
    let vocab = p.vocab.as_deref().map(files::load_vocab).transpose()?;
    let mut map = match (&p.map, &vocab) {
        (Some(path), _) => {
            let m = files::load_map(path)?;
            p.model.check_continuing(&m, path)?;
            say(&format!(
                "continuing {} ({} stations); its model parameters are kept",
                path.display(),
                m.num_stations()
            ));
            m
        }
        (None, Some(v)) => {
            if let Some(w) = files::dense_vocabulary_warning(v) {
                say(&format!("warning: {w}"));
            }
            Map::new(v, p.model.map_params()?)?
        }
        (None, None) => bail!("starting a new map needs --vocab"),
    };
    if let Some(v) = &vocab {
        map.check_vocabulary(v.k as usize, egomap_map::vocabulary_fingerprint(v))
            .with_context(|| {
                format!(
                    "the map and the vocabulary {} disagree",
                    p.vocab.as_deref().unwrap_or(Path::new("?")).display()
                )
            })?;
    }
    if let Some(f) = &p.final_visits {
        if map.params().revise == egomap_map::Revise::Off {
            bail!(
                "--final-visits {}: this map does not revise its decisions (no --revise, or a \
                 continued map made without revision), so there is no final assignment to \
                 write; its visits CSV is final",
                f.display()
            );
        }
    }
    reader
        .expect_dims(&files::map_dims(&map))
        .context("the frames were quantised with another vocabulary than the map's")?;
    let seg_path = p
        .segments
        .as_ref()
        .or(p.gt.as_ref())
        .context("no segments")?;
    let segments = files::load_segments(seg_path)?;
    let video_id = p
        .video_id
        .clone()
        .unwrap_or_else(|| video_name(&source.source));

    let mut csv = CsvSink::create(&visits_path, &frames_path, None)?;
    let expected = source
        .frame_count
        .map(|n| (n as f64 * source.processed_fps / source.fps.max(1e-9)).round() as u64);
    let progress = Progress::new("map", expected, p.quiet);
    let mut sink = |e: Event| {
        match &e {
            Event::Frame(_) => progress.inc(1),
            Event::Visit(row) => progress.set_message(format!(
                "{} visits, {} stations",
                row.visit + 1,
                row.station + 1
            )),
            _ => {}
        }
        csv.event(&e);
    };
    // A signal ends the frames with an error: nothing is written (the outputs stay as
    // they were).
    let input_path = p.frames.clone();
    let frames = reader.by_ref().map(|r| {
        if interrupt::requested() {
            return Err(egomap_format::Error::Io {
                path: input_path.clone(),
                source: std::io::Error::new(
                    std::io::ErrorKind::Interrupted,
                    "stopped by a signal; no output written",
                ),
            });
        }
        r
    });
    let summary = egomap_map::run_stream(&mut map, frames, &segments, &video_id, &mut sink);
    if interrupt::requested() {
        let kept: Vec<String> = [&p.output, &visits_path, &frames_path, &final_path]
            .into_iter()
            .chain(p.json.as_ref())
            .filter(|path| path.exists())
            .map(|path| path.display().to_string())
            .collect();
        let kept = if kept.is_empty() {
            String::new()
        } else {
            format!(" (untouched: {})", kept.join(", "))
        };
        bail!(
            "mapping {} stopped by a signal: nothing written{kept}; run the same command \
             again to map it",
            p.frames.display()
        );
    }
    let summary = summary.with_context(|| format!("mapping {}", p.frames.display()))?;
    progress.finish();
    csv.end_video();
    let confidence = csv.video_confidence();
    csv.commit().context("writing the CSV outputs")?;
    // The final assignment before the map: it needs only the map in memory, and a failure
    // writing it then leaves no map that already holds this video.
    let wrote_final = files::write_final_visits(&final_path, &map)?;
    files::save_map(&p.output, &map)?;
    if let Some(j) = &p.json {
        let mut f = AtomicFile::create(j)?;
        map.write_json(&mut f)?;
        f.commit()?;
    }
    if let Some(dir) = &p.figures {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        crate::figures::map_figures(&map, dir)?;
    }
    let mut written = vec![p.output.clone(), visits_path, frames_path];
    if wrote_final {
        written.push(final_path.clone());
    }
    written.extend(p.json.iter().cloned());
    if let Some(j) = &p.summary {
        let mut doc = serde_json::to_value(VideoSummary::new(
            &video_id,
            &summary,
            map.num_stations(),
            &confidence,
        ))?;
        doc["written"] = written
            .iter()
            .map(|path| path.display().to_string())
            .collect::<Vec<_>>()
            .into();
        egomap_format::write_atomic(j, &serde_json::to_vec_pretty(&doc)?)?;
    }
    Ok(MapVideoReport {
        video_id,
        summary,
        stations: map.num_stations(),
        confidence,
        threshold: map.params().new_station,
        written,
        final_visits: wrote_final.then_some(final_path),
    })
}
