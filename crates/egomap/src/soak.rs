//! `egomap soak` (hidden): the soak test ([`egomap_pipeline::soak`]) fed for a long time
//! from the in-memory synthetic source ([`egomap_synth::FrameSource`]), no video file, to
//! check that memory stays flat with video length and that no frame is lost: frames
//! rendered = decoded = through motion, and frames quantised = localised = rows in
//! `localisation.csv`.
//!
//! ```sh
//! egomap soak --vocab data/cache/demo-vocab-surf128-isotropic-k1000.egv --minutes 60 -o /tmp/soak
//! ```

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Result;
use clap::Args;
use egomap_format::SourceInfo;
use egomap_opencv::reader::GrayFrame;
use egomap_pipeline::report::{LogMode, Reporter};
use egomap_pipeline::soak::{Soak, SoakParams};

use crate::mapargs::MapArgs;

/// Flags of `egomap soak`.
#[derive(Debug, Args)]
pub struct SoakCmd {
    /// The vocabulary (.egv).
    #[arg(long)]
    pub vocab: PathBuf,
    /// Minutes of synthetic video to stream.
    #[arg(long, default_value_t = 60.0)]
    pub minutes: f64,
    /// Synthetic world (easy-N or hard-N).
    #[arg(long, default_value = "easy-5")]
    pub world: String,
    /// Seed of the world.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frame width.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Frame height.
    #[arg(long, default_value_t = 360)]
    pub height: u32,
    /// Bag-of-words rate, frames per second.
    #[arg(long, default_value_t = 5.0)]
    pub rate: f64,
    /// Output folder (map, CSVs, intermediates, soak.json).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Seconds between memory samples.
    #[arg(long, default_value_t = 2.0)]
    pub sample_seconds: f64,
    /// Print progress and the result as JSON lines.
    #[arg(long)]
    pub log_json: bool,
    #[command(flatten)]
    pub model: MapArgs,
}

impl SoakCmd {
    /// The soak these flags ask for.
    pub fn params(&self) -> SoakParams {
        SoakParams {
            vocab: self.vocab.clone(),
            output: self.output.clone(),
            rate: self.rate,
            sample_seconds: self.sample_seconds,
            model: self.model.model(),
        }
    }
}

/// Run the soak.
pub fn run(cmd: &SoakCmd) -> Result<()> {
    let reporter = Arc::new(Reporter::new(if cmd.log_json {
        LogMode::Json
    } else {
        LogMode::Human
    }));
    let soak = Soak::prepare(&cmd.params())?;
    let world = egomap_synth::World::preset(&cmd.world, cmd.seed)?;
    let params = egomap_synth::RenderParams {
        width: cmd.width,
        height: cmd.height,
        minutes: cmd.minutes,
        data_dir: Some(egomap_pipeline::files::data_dir()),
        ..egomap_synth::RenderParams::default()
    };
    let source = egomap_synth::FrameSource::new(&world, &params)?;
    let total = source.frame_count();
    let fps = params.fps;
    let name = format!("soak-{}-s{}", cmd.world, cmd.seed);
    let info = SourceInfo {
        source: format!("synthetic:{}", name),
        width: cmd.width,
        height: cmd.height,
        fps,
        frame_count: Some(total),
        processed_fps: fps,
    };
    let frames = source.map(|r| {
        r.map(|f| GrayFrame {
            index: f.index,
            timestamp: f.time,
            width: f.width,
            height: f.height,
            data: f.grey,
        })
        .map_err(|e| egomap_opencv::Error::Decode {
            path: PathBuf::from("synthetic source"),
            reason: e.to_string(),
        })
    });
    let r = soak.run(&name, info, frames, &reporter)?;
    if cmd.log_json {
        reporter.event("soak", r.json.clone());
    } else {
        println!(
            "soak: {:.1} min of video in {:.1} min ({:.2}x real time); frames {total} rendered \
             {}, decoded {}, motion {}; observations {} mapped {} rows {}; {} \
             visits, {} stations; RSS peak {:.1} MB (first half) / {:.1} MB (second half); \
             frames accounted: {}; RSS flat: {}; details in {}",
            r.video_seconds / 60.0,
            r.wall_seconds / 60.0,
            r.video_seconds / r.wall_seconds.max(1e-9),
            r.frames_rendered,
            r.frames_decoded,
            r.frames_motion,
            r.observations,
            r.observations_mapped,
            r.localisation_rows,
            r.visits,
            r.stations,
            r.rss_peak_first_half as f64 / 1048576.0,
            r.rss_peak_second_half as f64 / 1048576.0,
            r.frames_accounted,
            r.rss_flat,
            r.file.display()
        );
    }
    Ok(r.check()?)
}
