//! The threads and peak memory each command needs for a given frame size, vocabulary and
//! map size (`egomap resources`), so a workflow can request them before a job runs.
//!
//! The memory figures are upper bounds built from the buffers each stage holds (frames in
//! flight, SURF's response layers, the vocabulary, the map's views and likelihood table,
//! the descriptor sample of training), plus the process's base (the binary and the OpenCV
//! and FFmpeg libraries: 85-98 MB measured for `inspect` and `segment`). The test
//! `the_resource_estimate_bounds_the_measured_peak` checks them against measured peaks.

use std::path::PathBuf;

use serde::Serialize;

use crate::error::{bail, Result};

/// What to estimate for: the vocabulary (or its size), the footage (or its frame size),
/// the decoding cap, the map's size and the training collection.
#[derive(Clone, Debug)]
pub struct ResourceParams {
    /// The vocabulary the videos will be quantised with (gives k and the descriptor).
    pub vocab: Option<PathBuf>,
    /// Words in the vocabulary, when there is no `vocab`.
    pub k: usize,
    /// A video (or image folder) of the footage: its frame size.
    pub video: Option<PathBuf>,
    /// The footage's frame size (width, height), when there is no `video`.
    pub size: (u32, u32),
    /// The long-side cap the stages decode at (0: native size).
    pub max_side: u32,
    /// Views the map will hold at most.
    pub views: usize,
    /// Hours of video a revising map will see (0: a map without revision).
    pub revise_hours: f64,
    /// Images of a vocabulary training collection.
    pub images: usize,
}

/// Bytes in a megabyte, as the figures are shown.
pub const MB: f64 = 1e6;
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

/// The needs of every command for `cmd`, and what they are for (frame sizes, k, views,
/// threads) in a line.
pub fn estimate(cmd: &ResourceParams) -> Result<(String, Vec<Need>)> {
    let (k, dim, vocab_name) = match &cmd.vocab {
        Some(p) => {
            let v = crate::files::load_vocab(p)?;
            (v.k as usize, v.dim as usize, v.kind.name())
        }
        None => (cmd.k, 128, "surf128".to_string()),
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
        None => cmd.size,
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
