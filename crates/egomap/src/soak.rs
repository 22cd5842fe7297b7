//! `egomap soak` (hidden): the pipeline fed for a long time from the in-memory synthetic
//! source ([`egomap_synth::FrameSource`]), no video file, to check that memory stays flat
//! with video length and that no frame is lost: frames rendered = decoded = through motion,
//! and frames quantised = localised = rows in `localisation.csv`.
//!
//! ```sh
//! egomap soak --vocab data/cache/demo-vocab-surf128-isotropic-k1000.egv --minutes 60 -o /tmp/soak
//! ```

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use egomap_format::SourceInfo;
use egomap_map::Map;
use egomap_motion::MotionParams;
use egomap_opencv::reader::GrayFrame;
use egomap_quantise::Quantiser;
use serde_json::json;

use crate::mapargs::MapArgs;
use egomap_pipeline::faults::Faults;
use egomap_pipeline::files;
use egomap_pipeline::outputs::CsvSink;
use egomap_pipeline::report::{Counters, LogMode, Reporter};
use egomap_pipeline::stages::{Outcome, VideoJob};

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

/// Resident set size of this process, bytes (Linux; None elsewhere).
pub fn rss_bytes() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Run the soak.
pub fn run(cmd: &SoakCmd) -> Result<()> {
    egomap_pipeline::interrupt::install();
    let reporter = Arc::new(Reporter::new(if cmd.log_json {
        LogMode::Json
    } else {
        LogMode::Human
    }));
    std::fs::create_dir_all(&cmd.output)
        .with_context(|| format!("creating {}", cmd.output.display()))?;
    let vocab = files::load_vocab_for_quantising(&cmd.vocab)?;
    let world = egomap_synth::World::preset(&cmd.world, cmd.seed)?;
    let params = egomap_synth::RenderParams {
        width: cmd.width,
        height: cmd.height,
        minutes: cmd.minutes,
        data_dir: Some(crate::cmd_demo::data_dir()),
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
    let rendered = AtomicU64::new(0);
    let frames = source.map(|r| {
        rendered.fetch_add(1, Ordering::Relaxed);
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

    // (The folder rate does not apply: the synthetic source carries its own.)
    let qparams = egomap_pipeline::files::quantise_params(cmd.rate, 0, 25.0, 0, false);
    let quantiser = Quantiser::new(&vocab, &qparams)?;
    let motion = MotionParams::default();
    let mut map = Map::new(&vocab, cmd.model.params()?)?;
    let visits_csv = cmd.output.join("visits.csv");
    let frames_csv = cmd.output.join("localisation.csv");
    let mut sink = CsvSink::create(&visits_csv, &frames_csv, None)?;
    let frames_file = cmd.output.join(format!("{name}.egq"));
    let motion_file = cmd.output.join(format!("{name}.egs"));
    let faults = Faults::none();
    let job = VideoJob {
        name: &name,
        source: info,
        vocab: &vocab,
        stride: qparams.reader.stride,
        quantiser: &quantiser,
        motion: &motion,
        frames_file: &frames_file,
        motion_file: &motion_file,
        manual: None,
        resume: None,
        faults: &faults,
        keyframes: None,
    };
    let counters = Arc::new(Counters::default());

    // Memory samples against video time, taken on a thread of their own.
    let done = Arc::new(AtomicBool::new(false));
    let sampler = {
        let (done, counters) = (Arc::clone(&done), Arc::clone(&counters));
        let period = Duration::from_secs_f64(cmd.sample_seconds.max(0.1));
        std::thread::spawn(move || {
            let mut samples: Vec<(f64, u64)> = Vec::new();
            while !done.load(Ordering::Relaxed) {
                if let Some(r) = rss_bytes() {
                    let t = counters.decoded.load(Ordering::Relaxed) as f64 / fps;
                    samples.push((t, r));
                }
                std::thread::sleep(period);
            }
            samples
        })
    };
    let t0 = Instant::now();
    let expected_obs = Some(
        (total as f64 * egomap_pipeline::stages::bow_fps(job.stride, fps) / fps).ceil() as u64,
    );
    let watch = reporter.watch(&name, Some(total), expected_obs, Arc::clone(&counters));
    let run = egomap_pipeline::stages::run_video(
        job, frames, &mut map, &mut sink, None, &counters, &reporter,
    );
    watch.finish();
    done.store(true, Ordering::Relaxed);
    let samples = sampler.join().unwrap_or_default();
    let run = run?;
    let wall = t0.elapsed().as_secs_f64();
    let visits = match run.outcome {
        Outcome::Finished { summary, .. } => summary.visits,
        Outcome::Stopped { error: Some(e), .. } => return Err(e.into()),
        Outcome::Stopped { error: None, .. } => bail!("interrupted"),
    };
    sink.end_video();
    let rows = sink.rows();
    sink.commit()?;
    files::save_map(&cmd.output.join("map.egm"), &map)?;

    let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
    let rendered = rendered.load(Ordering::Relaxed);
    let accounted = rendered == total
        && get(&counters.decoded) == total
        && get(&counters.motion) == total
        && run.observations == get(&counters.mapped)
        && run.observations == rows.frames;
    // Flat: the peak over the last half of the video is within 10 % (and 16 MB) of the
    // peak over the first half after a warm-up tenth.
    let video_s = total as f64 / fps;
    let peak = |lo: f64, hi: f64| {
        samples
            .iter()
            .filter(|(t, _)| *t >= lo && *t < hi)
            .map(|s| s.1)
            .max()
            .unwrap_or(0)
    };
    let early = peak(video_s * 0.1, video_s * 0.5);
    let late = peak(video_s * 0.5, f64::INFINITY);
    let flat = late <= early + (early / 10).max(16 << 20);
    let report = json!({
        "video_seconds": video_s, "wall_seconds": wall,
        "real_time_multiple": video_s / wall.max(1e-9),
        "frames_total": total, "frames_rendered": rendered,
        "frames_decoded": get(&counters.decoded), "frames_motion": get(&counters.motion),
        "observations": run.observations, "observations_mapped": get(&counters.mapped),
        "localisation_rows": rows.frames, "visits": visits, "stations": map.num_stations(),
        "rss_peak_first_half_mb": early as f64 / 1048576.0,
        "rss_peak_second_half_mb": late as f64 / 1048576.0,
        "rss_samples": samples.iter().map(|(t, r)| json!([t, r / 1024])).collect::<Vec<_>>(),
        "frames_accounted": accounted, "rss_flat": flat,
    });
    egomap_pipeline::atomic::write_file(
        &cmd.output.join("soak.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    if cmd.log_json {
        reporter.event("soak", report);
    } else {
        println!(
            "soak: {:.1} min of video in {:.1} min ({:.2}x real time); frames {total} rendered \
             {rendered}, decoded {}, motion {}; observations {} mapped {} rows {}; {visits} \
             visits, {} stations; RSS peak {:.1} MB (first half) / {:.1} MB (second half); \
             frames accounted: {accounted}; RSS flat: {flat}; details in {}",
            video_s / 60.0,
            wall / 60.0,
            video_s / wall.max(1e-9),
            get(&counters.decoded),
            get(&counters.motion),
            run.observations,
            get(&counters.mapped),
            rows.frames,
            map.num_stations(),
            early as f64 / 1048576.0,
            late as f64 / 1048576.0,
            cmd.output.join("soak.json").display()
        );
    }
    if !accounted {
        bail!(
            "frames lost: see {}",
            cmd.output.join("soak.json").display()
        );
    }
    if !flat {
        bail!(
            "memory grew with video length: see {}",
            cmd.output.join("soak.json").display()
        );
    }
    Ok(())
}
