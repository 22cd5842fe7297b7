//! `egomap map`: learn or continue a map from quantised frames and segments.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use egomap_format::{FileKind, FrameObservation, SourceInfo, StreamReader};
use egomap_map::{Event, Map};

use crate::mapargs::MapArgs;
use egomap_pipeline::atomic::AtomicFile;
use egomap_pipeline::files;
use egomap_pipeline::naming::{sibling, video_name};
use egomap_pipeline::outputs::CsvSink;
use egomap_pipeline::progress::Progress;

/// Flags of `egomap map`.
#[derive(Debug, Args)]
pub struct MapCmd {
    /// Quantised frames (.egq) from `egomap quantise`.
    #[arg(long)]
    pub frames: PathBuf,
    /// Segments from `egomap segment` (.egs): automatic segmentation.
    #[arg(long, conflicts_with = "gt", required_unless_present = "gt")]
    pub segments: Option<PathBuf>,
    /// Ground-truth annotation CSV: manual segmentation (paper Fig. 3b).
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Continue this existing map (its parameters are kept).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// The vocabulary the frames were quantised with (needed to start a new map).
    #[arg(long, required_unless_present = "map")]
    pub vocab: Option<PathBuf>,
    /// Output map (.egm).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Per-visit assignments CSV [default: OUTPUT with .visits.csv].
    #[arg(long)]
    pub visits: Option<PathBuf>,
    /// Per-frame localisation CSV [default: OUTPUT with .localisation.csv, as `egomap run`
    /// writes localisation.csv].
    #[arg(long)]
    pub localisation: Option<PathBuf>,
    /// With revision (--revise, or a continued map that revises): every visit of the map
    /// with its final station, for `egomap eval --assignments` [default: OUTPUT with
    /// .final-visits.csv].
    #[arg(long)]
    pub final_visits: Option<PathBuf>,
    /// Also write the map as JSON for people.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also write what this video did to the map as JSON, for scripts and workflows:
    /// frames, visits, new stations, the map's stations, the close decisions and the
    /// stations they made or joined, and the files written.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Also draw the learned map (paper Fig. 1a) as `map.png`, `map.svg` and `map.dot` in
    /// this folder (created).
    #[arg(long)]
    pub figures: Option<PathBuf>,
    /// Name of this video in the map's visit history [default: the frames' source name].
    #[arg(long)]
    pub video_id: Option<String>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    #[command(flatten)]
    pub model: MapArgs,
}

/// Run `egomap map`.
pub fn run(cmd: &MapCmd) -> Result<()> {
    // From the start, so that a signal at any point ends the command as one during the
    // frames does: nothing written, the outputs as they were, exit 130 or 143.
    egomap_pipeline::interrupt::install();
    let visits_path = cmd
        .visits
        .clone()
        .unwrap_or_else(|| sibling(&cmd.output, ".visits.csv"));
    let frames_path = cmd
        .localisation
        .clone()
        .unwrap_or_else(|| sibling(&cmd.output, ".localisation.csv"));
    let final_path = cmd
        .final_visits
        .clone()
        .unwrap_or_else(|| sibling(&cmd.output, ".final-visits.csv"));
    let mut plan = egomap_format::PathPlan::new();
    plan.input("--frames", &cmd.frames);
    for (flag, p) in [
        ("--segments", &cmd.segments),
        ("--gt", &cmd.gt),
        ("--map", &cmd.map),
        ("--vocab", &cmd.vocab),
    ] {
        if let Some(p) = p {
            plan.input(flag, p);
        }
    }
    plan.output("-o", &cmd.output)
        .output("--visits", &visits_path)
        .output("--localisation", &frames_path)
        .output("--final-visits", &final_path);
    if let Some(j) = &cmd.json {
        plan.output("--json", j);
    }
    if let Some(j) = &cmd.summary {
        plan.output("--summary", j);
    }
    if let Some(d) = &cmd.figures {
        plan.output_folder("--figures", d);
    }
    plan.check()?;
    let mut reader = StreamReader::<FrameObservation>::open(&cmd.frames, FileKind::Frames)?;
    let source: SourceInfo = reader.preamble()?;
    let vocab = cmd.vocab.as_deref().map(files::load_vocab).transpose()?;
    let mut map = match (&cmd.map, &vocab) {
        (Some(p), _) => {
            let m = files::load_map(p)?;
            cmd.model.model().check_continuing(&m, p)?;
            eprintln!(
                "egomap: continuing {} ({} stations); its model parameters are kept",
                p.display(),
                m.num_stations()
            );
            m
        }
        (None, Some(v)) => {
            if let Some(w) = files::dense_vocabulary_warning(v) {
                eprintln!("egomap: warning: {w}");
            }
            Map::new(v, cmd.model.params()?)?
        }
        (None, None) => bail!("starting a new map needs --vocab"),
    };
    if let Some(v) = &vocab {
        map.check_vocabulary(v.k as usize, egomap_map::vocabulary_fingerprint(v))
            .with_context(|| {
                format!(
                    "the map and the vocabulary {} disagree",
                    cmd.vocab.as_deref().unwrap_or(Path::new("?")).display()
                )
            })?;
    }
    if let Some(p) = &cmd.final_visits {
        if map.params().revise == egomap_map::Revise::Off {
            bail!(
                "--final-visits {}: this map does not revise its decisions (no --revise, or a \
                 continued map made without revision), so there is no final assignment to \
                 write; its visits CSV is final",
                p.display()
            );
        }
    }
    reader
        .expect_dims(&files::map_dims(&map))
        .context("the frames were quantised with another vocabulary than the map's")?;
    let seg_path = cmd
        .segments
        .as_ref()
        .or(cmd.gt.as_ref())
        .context("no segments")?;
    let segments = files::load_segments(seg_path)?;
    let video_id = cmd
        .video_id
        .clone()
        .unwrap_or_else(|| video_name(&source.source));

    let mut csv = CsvSink::create(&visits_path, &frames_path, None)?;

    let expected = source
        .frame_count
        .map(|n| (n as f64 * source.processed_fps / source.fps.max(1e-9)).round() as u64);
    let progress = Progress::new("map", expected, cmd.quiet);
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
    // they were) and the command exits 130 or 143.
    let input_path = cmd.frames.clone();
    let frames = reader.by_ref().map(|r| {
        if egomap_pipeline::interrupt::requested() {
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
    if egomap_pipeline::interrupt::requested() {
        let kept: Vec<String> = [&cmd.output, &visits_path, &frames_path, &final_path]
            .into_iter()
            .chain(cmd.json.as_ref())
            .filter(|p| p.exists())
            .map(|p| p.display().to_string())
            .collect();
        let kept = if kept.is_empty() {
            String::new()
        } else {
            format!(" (untouched: {})", kept.join(", "))
        };
        bail!(
            "mapping {} stopped by a signal: nothing written{kept}; run the same command \
             again to map it",
            cmd.frames.display()
        );
    }
    let summary = summary.with_context(|| format!("mapping {}", cmd.frames.display()))?;
    progress.finish();
    csv.end_video();
    let confidence = csv.video_confidence();
    csv.commit().context("writing the CSV outputs")?;
    // The final assignment before the map: it needs only the map in memory, and a failure
    // writing it then leaves no map that already holds this video.
    let wrote_final = files::write_final_visits(&final_path, &map)?;
    files::save_map(&cmd.output, &map)?;
    if let Some(j) = &cmd.json {
        let mut f = AtomicFile::create(j)?;
        map.write_json(&mut f)?;
        f.commit()?;
    }
    if let Some(dir) = &cmd.figures {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        egomap_pipeline::figures::map_figures(&map, dir)?;
    }
    if let Some(j) = &cmd.summary {
        let mut written = vec![&cmd.output, &visits_path, &frames_path];
        if wrote_final {
            written.push(&final_path);
        }
        written.extend(cmd.json.as_ref());
        let mut doc = serde_json::to_value(egomap_pipeline::outputs::VideoSummary::new(
            &video_id,
            &summary,
            map.num_stations(),
            &confidence,
        ))?;
        doc["written"] = written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .into();
        egomap_format::write_atomic(j, &serde_json::to_vec_pretty(&doc)?)?;
    }
    println!(
        "{video_id}: {} frames, {} visits ({} new stations); map now has {} stations; {}",
        summary.frames,
        summary.visits,
        summary.new_stations,
        map.num_stations(),
        egomap_pipeline::outputs::confidence_line(&confidence, map.params().new_station)
    );
    if let Some(line) = egomap_pipeline::outputs::revision_line(&summary) {
        println!("{video_id}: {line}");
    }
    println!(
        "wrote {}, {}, {}{}",
        cmd.output.display(),
        visits_path.display(),
        frames_path.display(),
        if wrote_final {
            format!(", {} (revised assignment)", final_path.display())
        } else {
            String::new()
        }
    );
    Ok(())
}
