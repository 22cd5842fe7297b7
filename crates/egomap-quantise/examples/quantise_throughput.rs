//! Whole-stage throughput of quantisation (decode, grey, resize, SURF, nearest word), in
//! processed frames per second, on bikes.mp4 resized to the given sizes.
//!
//! ```text
//! cargo run --release -p egomap-quantise --example quantise_throughput -- [K] [FRAMES]
//! ```
//!
//! The vocabulary has K words (default 10,000, the paper's size): K real 128-d SURF
//! descriptors drawn from the Lomiri photos (deterministically), which costs exactly what a
//! trained vocabulary of that size costs, since the search is exact. Only real footage here
//! is 640×272, so 640×360 and 1920×1080 are bikes.mp4 resized (upscaled 1080p has fewer
//! features per pixel than native 1080p footage would).
use std::path::PathBuf;

use egomap_features::{extract, FeatureParams};
use egomap_format::{DescriptorKind, TrainingStats, Vocabulary};
use egomap_opencv::images::read_gray;
use egomap_opencv::reader::{ReaderParams, Resize, Stride};
use egomap_quantise::{quantise_video, QuantiseParams};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let k: usize = args
        .next()
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(10_000);
    let frames: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(50);
    let data = egomap_testkit::data_dir();
    let video = data.join("video/bikes.mp4");

    // K descriptors from real photos, every j-th one, as centroids.
    let mut pool: Vec<f32> = Vec::new();
    let mut dir: Vec<PathBuf> = std::fs::read_dir(data.join("photos/lomiri-16.04"))?
        .chain(std::fs::read_dir(data.join("photos/lomiri-20.04"))?)
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    dir.sort();
    for p in dir {
        let img = read_gray(&p, Some(1280))?;
        pool.extend(extract(DescriptorKind::PAPER, &FeatureParams::default(), img.view())?.data);
    }
    let available = pool.len() / 128;
    if available < k {
        return Err(format!("only {available} descriptors for {k} words").into());
    }
    let step = available / k;
    let centroids: Vec<f32> = (0..k)
        .flat_map(|i| pool[i * step * 128..(i * step + 1) * 128].to_vec())
        .collect();
    let vocab = Vocabulary {
        kind: DescriptorKind::PAPER,
        dim: 128,
        k: k as u32,
        centroids,
        marginals: vec![0.0; k],
        seed: 0,
        stats: TrainingStats::default(),
    };
    println!(
        "k = {k}, {} threads, bikes.mp4 every {} frame(s)",
        rayon::current_num_threads(),
        250 / frames.min(250)
    );
    println!("| size | parallel frames | frames | features/frame | fps |");
    println!("|---|---|---|---|---|");
    for (w, h) in [(640u32, 360u32), (1920, 1080)] {
        for parallel in [1usize, 2] {
            let params = QuantiseParams {
                reader: ReaderParams {
                    resize: Resize::Exact {
                        width: w,
                        height: h,
                    },
                    stride: Stride::EveryNth((250 / frames.clamp(1, 250)) as u32),
                    ..ReaderParams::default()
                },
                parallel_frames: parallel,
                ..QuantiseParams::default()
            };
            let r = quantise_video(&video, &vocab, &params, |_| Ok::<(), std::io::Error>(()))?;
            println!(
                "| {w}×{h} | {parallel} | {} | {:.0} | {:.2} |",
                r.frames_processed,
                r.features as f64 / r.frames_processed as f64,
                r.fps()
            );
        }
    }
    Ok(())
}
