//! Command-line arguments and their execution, shared by the `egomap-synth` binary and the
//! `egomap synth` subcommand.
use std::path::PathBuf;

use egomap_opencv::writer::Codec;

use crate::output::{
    annotation_csv, ground_truth, render_videos, video_stem, views_csv, VideoReport,
};
use crate::render::RenderParams;
use crate::world::World;
use crate::{Error, Result};

/// Render synthetic first-person videos with exact ground truth.
#[derive(Clone, Debug, clap::Args)]
pub struct SynthArgs {
    /// Standard world: easy-N or hard-N with N = 3..=15 stations (e.g. easy-5, hard-8, hard-15).
    #[arg(long, default_value = "hard-8")]
    pub world: String,
    /// Render this world description (a world.json) instead of a preset.
    #[arg(long, value_name = "JSON")]
    pub world_file: Option<PathBuf>,
    /// Seed of the preset world (its photos, route habits and every video's randomness).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of videos ("mornings") of the same world.
    #[arg(long, default_value_t = 1)]
    pub videos: u32,
    /// Index of the first video (to continue a series).
    #[arg(long, default_value_t = 0)]
    pub first_video: u32,
    /// Length of each video, minutes.
    #[arg(long, default_value_t = 10.0)]
    pub minutes: f64,
    /// Output folder (videos, ground-truth CSVs, world.json).
    #[arg(short = 'o', long = "output", alias = "out", value_name = "DIR")]
    pub out: PathBuf,
    /// Frame width, pixels.
    #[arg(long, default_value_t = 640)]
    pub width: u32,
    /// Frame height, pixels.
    #[arg(long, default_value_t = 360)]
    pub height: u32,
    /// Frames per second.
    #[arg(long, default_value_t = 25.0)]
    pub fps: f64,
    /// Codec: auto (H.264 if FFmpeg's encoder works, else MPEG-4, else MJPEG/AVI), h264, mpeg4, mjpeg.
    #[arg(long, default_value = "auto")]
    pub codec: String,
    /// Draw occluding hands.
    #[arg(long)]
    pub hands: bool,
    /// No motion blur.
    #[arg(long)]
    pub no_blur: bool,
    /// Sensor noise, multiples of the default (0 turns it off).
    #[arg(long, default_value_t = 1.0)]
    pub noise: f64,
    /// Write world.json and the ground-truth CSVs only (no rendering, no photos needed).
    #[arg(long)]
    pub gt_only: bool,
    /// Instead of videos, write a PNG frame every SECONDS (named by frame, kind and station)
    /// and each station's panorama: for looking at what is rendered.
    #[arg(long, value_name = "SECONDS")]
    pub snapshots: Option<f64>,
    /// Folder holding photos/ (default: $EGOMAP_DATA, else the workspace's data/).
    #[arg(long, value_name = "DIR")]
    pub data: Option<PathBuf>,
}

impl SynthArgs {
    /// The world these arguments select.
    pub fn world(&self) -> Result<World> {
        match &self.world_file {
            Some(path) => World::load(path),
            None => World::preset(&self.world, self.seed),
        }
    }

    /// The render parameters these arguments give (for video `first_video`).
    pub fn params(&self) -> Result<RenderParams> {
        let codec = match self.codec.as_str() {
            "auto" => None,
            name => Some(Codec::from_name(name).ok_or_else(|| {
                Error::InvalidParams(format!("codec {name:?} (auto, h264, mpeg4 or mjpeg)"))
            })?),
        };
        let params = RenderParams {
            width: self.width,
            height: self.height,
            fps: self.fps,
            minutes: self.minutes,
            video: self.first_video,
            data_dir: self.data.clone(),
            motion_blur: !self.no_blur,
            noise: self.noise,
            hands: self.hands,
            codec,
            ..RenderParams::default()
        };
        params.validate()?;
        Ok(params)
    }
}

/// Runs the command: writes world.json and, per video, the video and its ground truth.
/// Progress goes to stderr. Returns what was written (empty with `--gt-only`).
pub fn run(args: &SynthArgs) -> Result<Vec<VideoReport>> {
    let world = args.world()?;
    let params = args.params()?;
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    eprintln!("{}", visit_summary(&world, &params, args.videos)?);
    if args.gt_only {
        world.save(out.join("world.json"))?;
        for k in 0..args.videos {
            let p = RenderParams {
                video: params.video + k,
                ..params.clone()
            };
            let truth = ground_truth(&world, &p)?;
            let stem = video_stem(p.video);
            let a = out.join(format!("{stem}.gt.csv"));
            crate::output::write_file(&a, &annotation_csv(&truth.segments))?;
            let v = out.join(format!("{stem}.views.csv"));
            crate::output::write_file(&v, &views_csv(&world, &truth, p.fps))?;
        }
        return Ok(Vec::new());
    }
    if let Some(every) = args.snapshots {
        write_snapshots(&world, &params, args.videos, every, out)?;
        return Ok(Vec::new());
    }
    let total = params.frame_count();
    let mut progress = |video: u32, done: u64| {
        eprint!(
            "\rvideo {video}: {done}/{total} frames ({:.0} %)   ",
            100.0 * done as f64 / total as f64
        );
        if done == total {
            eprintln!();
        }
    };
    render_videos(&world, &params, args.videos, out, &mut progress)
}

/// One line on how often each station is visited over `videos` videos from
/// `params.video` on (from the ground truth, no rendering): so that one can see at once
/// whether the videos are long enough for every station to recur.
pub fn visit_summary(world: &World, params: &RenderParams, videos: u32) -> Result<String> {
    let mut counts = vec![0usize; world.stations.len()];
    for k in 0..videos {
        let p = RenderParams {
            video: params.video + k,
            ..params.clone()
        };
        for seg in ground_truth(world, &p)?.segments {
            if let Some(i) = seg.label.as_deref().and_then(|l| world.station_index(l)) {
                counts[i] += 1;
            }
        }
    }
    let list: Vec<String> = world
        .stations
        .iter()
        .zip(&counts)
        .map(|(s, n)| format!("{} {n}", s.name))
        .collect();
    let unseen = counts.iter().filter(|&&n| n == 0).count();
    let mut line = format!(
        "{} (seed {}): {} stations; visits over {videos} video(s) of {} min: {}",
        world.name,
        world.seed,
        world.stations.len(),
        params.minutes,
        list.join(", ")
    );
    if unseen > 0 {
        line.push_str(&format!(
            "; {unseen} station(s) never visited: use more or longer videos"
        ));
    }
    Ok(line)
}

fn write_snapshots(
    world: &World,
    params: &RenderParams,
    videos: u32,
    every: f64,
    out: &std::path::Path,
) -> Result<()> {
    if !(every > 0.0) {
        return Err(Error::InvalidParams(format!("--snapshots {every}")));
    }
    let assets = std::sync::Arc::new(crate::Assets::load(world, params)?);
    for (i, st) in world.stations.iter().enumerate() {
        if let Some(p) = assets.panorama(i) {
            p.write_png(out.join(format!("panorama_{i:02}_{}.png", st.name)))?;
        }
    }
    let step = ((every * params.fps).round() as u64).max(1);
    for k in 0..videos {
        let p = RenderParams {
            video: params.video + k,
            ..params.clone()
        };
        let src = crate::FrameSource::with_assets(world, &p, assets.clone())?;
        for i in (0..src.frame_count()).step_by(step as usize) {
            if let Some(f) = src.render(i) {
                let label = match f.truth.station {
                    Some(s) => world.stations[s].name.clone(),
                    None => "walk".to_string(),
                };
                let img = crate::Image {
                    width: f.width as usize,
                    height: f.height as usize,
                    data: f.bgr,
                };
                img.write_png(out.join(format!("{}_{i:06}_{label}.png", video_stem(p.video))))?;
            }
        }
    }
    Ok(())
}
