//! `egomap map`: the flags of learning or continuing a map from quantised frames and
//! segments ([`egomap_pipeline::mapping`]), and what it prints.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use egomap_pipeline::mapping::{map_video, MapVideoParams};
use egomap_pipeline::outputs::{confidence_line, revision_line};

use crate::mapargs::MapArgs;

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

impl MapCmd {
    /// The mapping these flags ask for.
    pub fn params(&self) -> MapVideoParams {
        MapVideoParams {
            frames: self.frames.clone(),
            segments: self.segments.clone(),
            gt: self.gt.clone(),
            map: self.map.clone(),
            vocab: self.vocab.clone(),
            output: self.output.clone(),
            visits: self.visits.clone(),
            localisation: self.localisation.clone(),
            final_visits: self.final_visits.clone(),
            json: self.json.clone(),
            summary: self.summary.clone(),
            figures: self.figures.clone(),
            video_id: self.video_id.clone(),
            quiet: self.quiet,
            model: self.model.model(),
        }
    }
}

/// Run `egomap map` ([`egomap_pipeline::mapping::map_video`]) and say what it did.
pub fn run(cmd: &MapCmd) -> Result<()> {
    let r = map_video(&cmd.params(), &mut |line| eprintln!("egomap: {line}"))?;
    println!(
        "{}: {} frames, {} visits ({} new stations); map now has {} stations; {}",
        r.video_id,
        r.summary.frames,
        r.summary.visits,
        r.summary.new_stations,
        r.stations,
        confidence_line(&r.confidence, r.threshold)
    );
    if let Some(line) = revision_line(&r.summary) {
        println!("{}: {line}", r.video_id);
    }
    let shown: Vec<String> = r.written[..3]
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    println!(
        "wrote {}{}",
        shown.join(", "),
        match &r.final_visits {
            Some(f) => format!(", {} (revised assignment)", f.display()),
            None => String::new(),
        }
    );
    Ok(())
}
