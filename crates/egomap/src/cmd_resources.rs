//! `egomap resources`: the threads and peak memory each command needs for a given frame
//! size, vocabulary and map size, so a workflow can request them before a job runs.
//!
//! The memory figures are upper bounds built from the buffers each stage holds (frames in
//! flight, SURF's response layers, the vocabulary, the map's views and likelihood table,
//! the descriptor sample of training), plus the process's base (the binary and the OpenCV
//! and FFmpeg libraries: 85-98 MB measured for `inspect` and `segment`). The test
//! `the_resource_estimate_bounds_the_measured_peak` checks them against measured peaks.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use serde::Serialize;

/// Flags of `egomap resources`.
#[derive(Debug, Args)]
pub struct ResourcesCmd {
    /// The vocabulary the videos will be quantised with (gives k and the descriptor).
    #[arg(long)]
    pub vocab: Option<PathBuf>,
    /// Words in the vocabulary, when no --vocab is given [default: 10000].
    #[arg(long, conflicts_with = "vocab")]
    pub k: Option<usize>,
    /// A video (or image folder) of the footage: its frame size.
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// The footage's frame size, WIDTHxHEIGHT, when no --video is given [default: 1920x1080].
    #[arg(long, conflicts_with = "video", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// The long-side cap the stages decode at (as their --max-side) [default: 640].
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Views the map will hold at most (stations × views per station) [default: 600, 50
    /// stations of 12 views].
    #[arg(long, default_value_t = 600)]
    pub views: usize,
    /// Hours of video the map will see: for its revision at each video's end it keeps every
    /// visit's words, about 80 MB an hour of feature-rich video [default: 10; 0 for a map
    /// made with --revise off].
    #[arg(long, default_value_t = 10.0, value_parser = crate::options::non_negative)]
    pub revise_hours: f64,
    /// Images of a vocabulary training collection [default: 100000].
    #[arg(long, default_value_t = 100_000)]
    pub images: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s}: expected WIDTHxHEIGHT, e.g. 1920x1080"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| *v > 0)
            .ok_or_else(|| format!("{s}: {v} is not a size in pixels"))
    };
    Ok((n(w)?, n(h)?))
}

const MB: f64 = 1e6;
/// The process before any stage: binary, OpenCV and FFmpeg (measured 85-98 MB).
const BASE: f64 = 100.0 * MB;
/// What a decoding stage holds besides its frames: OpenCV's and FFmpeg's work buffers and
/// thread pools (measured 9-12 MB above the base for `segment` and `quantise` at 320×180).
const STAGE_WORK: f64 = 16.0 * MB;
/// What the map stage holds besides its views: the CSV writers, a visit's frames until it
/// ends, the allocator's arenas.
const MAP_WORK: f64 = 8.0 * MB;
/// Decoded frames in flight in `run` (the motion and quantiser queues, 16 + 8, and the one
/// each stage works on).
const FRAMES_IN_FLIGHT: f64 = 28.0;
/// Bytes per source pixel the decoder holds (its BGR frame and FFmpeg's reference frames).
const DECODER_BYTES_PER_SOURCE_PIXEL: f64 = 30.0;
/// Bytes per processed pixel of SURF's integral image and response layers, per thread.
const SURF_BYTES_PER_PIXEL: f64 = 64.0;
/// Bytes of a view per vocabulary word: its probabilities and its likelihood-table column
/// (f64 each), times two for the table's growth by doubling.
const VIEW_BYTES_PER_WORD: f64 = 32.0;
/// Views in the table besides the map's: the prior, the mean field and a visit's own station.
const EXTRA_VIEWS: usize = 24;
/// Words a feature-rich frame holds (about 1,100 at 640×360), 4 bytes each, at 5 frames a
/// second, for the words a revising map keeps.
const REVISE_BYTES_PER_HOUR: f64 = 3600.0 * 5.0 * 1100.0 * 4.0;

/// One command's needs.
#[derive(Debug, Serialize)]
pub struct Need {
    /// The command.
    pub command: &'static str,
    /// Threads it keeps busy.
    pub threads: usize,
    /// Peak memory, an upper bound, bytes.
    pub memory_bytes: u64,
    /// What the figure is made of.
    pub note: String,
}

/// The needs of every command for these flags.
pub fn estimate(cmd: &ResourcesCmd) -> Result<(String, Vec<Need>)> {
    let (k, dim, vocab_name) = match &cmd.vocab {
        Some(p) => {
            let v = egomap_pipeline::files::load_vocab(p)?;
            (v.k as usize, v.dim as usize, v.kind.name())
        }
        None => (cmd.k.unwrap_or(10_000), 128, "surf128".to_string()),
    };
    if k == 0 {
        bail!("--k 0: a vocabulary has at least one word");
    }
    let (sw, sh) = match &cmd.video {
        Some(v) => {
            let params = egomap_opencv::reader::ReaderParams::default();
            let r = egomap_opencv::reader::FrameReader::open(v, &params)?;
            (r.info().width, r.info().height)
        }
        None => cmd.size.unwrap_or((1920, 1080)),
    };
    let scale = if cmd.max_side > 0 {
        (f64::from(cmd.max_side) / f64::from(sw.max(sh))).min(1.0)
    } else {
        1.0
    };
    let (w, h) = (f64::from(sw) * scale, f64::from(sh) * scale);
    let threads = rayon::current_num_threads();
    let source = f64::from(sw) * f64::from(sh) * DECODER_BYTES_PER_SOURCE_PIXEL;
    let frames = FRAMES_IN_FLIGHT * w * h;
    let surf = threads as f64 * SURF_BYTES_PER_PIXEL * w * h;
    // The centroids, the nearest-word index's copy and norms, and the quantiser's own.
    let vocab = 4.0 * (k * dim * 4) as f64;
    let map = ((cmd.views + EXTRA_VIEWS) * k) as f64 * VIEW_BYTES_PER_WORD;
    let revise = cmd.revise_hours * REVISE_BYTES_PER_HOUR;
    // Training: the sample (at most 5 M descriptors), the held full sets (2 M), k-means'
    // centroids, sums and counts, and an assignment per sampled point.
    let sample = (cmd.images.saturating_mul(863)).min(5_000_000) as f64;
    let train = (sample + 2_000_000.0) * (dim * 4) as f64
        + 4.0 * (k * dim * 4) as f64
        + sample * 12.0
        + surf;
    let mb = |b: f64| format!("{:.0} MB", b / MB);
    let needs = vec![
        Need {
            command: "segment",
            threads: 1,
            memory_bytes: (BASE + STAGE_WORK + source + 4.0 * w * h * 8.0) as u64,
            note: format!("decoder {}, LK pyramids", mb(source)),
        },
        Need {
            command: "quantise",
            threads,
            memory_bytes: (BASE + STAGE_WORK + source + surf + vocab + 4.0 * w * h) as u64,
            note: format!(
                "decoder {}, SURF {}, vocabulary {}",
                mb(source),
                mb(surf),
                mb(vocab)
            ),
        },
        Need {
            command: "map",
            threads: 1,
            memory_bytes: (BASE + MAP_WORK + map + revise) as u64,
            note: format!(
                "{} views {}{}",
                cmd.views,
                mb(map),
                if revise > 0.0 {
                    format!(", revision {}", mb(revise))
                } else {
                    String::new()
                }
            ),
        },
        Need {
            command: "run",
            threads,
            memory_bytes: (BASE
                + STAGE_WORK
                + MAP_WORK
                + source
                + frames
                + surf
                + vocab
                + map
                + revise) as u64,
            note: format!(
                "all stages at once: frames in flight {}, map {}",
                mb(frames),
                mb(map + revise)
            ),
        },
        Need {
            command: "vocab train",
            threads,
            memory_bytes: (BASE + train) as u64,
            note: format!(
                "{} images: a sample of {:.1} M descriptors and 2 M held (--max-descriptors, \
                 --max-held)",
                cmd.images,
                sample / 1e6
            ),
        },
    ];
    let what = format!(
        "{sw}x{sh} footage decoded at {:.0}x{:.0}, k = {k} ({vocab_name}), {} views, {threads} \
         threads",
        w, h, cmd.views
    );
    Ok((what, needs))
}

/// Run `egomap resources`.
pub fn run(cmd: &ResourcesCmd) -> Result<()> {
    let (what, needs) = estimate(cmd)?;
    if cmd.json {
        let doc = serde_json::json!({ "for": what, "commands": needs });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!("{what}:");
    println!(
        "{:<12} {:>7} {:>10}  made of",
        "command", "threads", "memory"
    );
    for n in &needs {
        println!(
            "{:<12} {:>7} {:>7.0} MB  {}",
            n.command,
            n.threads,
            n.memory_bytes as f64 / MB,
            n.note
        );
    }
    println!("(memory: peak upper bounds; threads: RAYON_NUM_THREADS or the cores)");
    Ok(())
}
