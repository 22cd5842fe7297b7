//! Streams a long video from the in-memory [`FrameSource`] and prints the process's resident
//! memory every 10 minutes of video: it must stay flat however long the video. Small frames
//! by default so that hours stream in a reasonable time.
//!
//! ```sh
//! cargo run --release -p egomap-synth --example soak -- [HOURS] [WIDTH] [WORLD]
//! ```
use std::time::Instant;

use egomap_synth::{FrameSource, RenderParams, World};

/// Resident set size in KiB (Linux: /proc/self/status), if known.
fn rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let hours: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let width: u32 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(96);
    let world = args.get(3).map(String::as_str).unwrap_or("hard-8");
    let params = RenderParams {
        width,
        height: width * 9 / 16 / 2 * 2,
        minutes: hours * 60.0,
        ..RenderParams::default()
    };
    let world = World::preset(world, 1)?;
    let start = Instant::now();
    let source = FrameSource::new(&world, &params)?;
    let every = (600.0 * params.fps) as u64;
    let mut checksum = 0u64;
    let mut frames = 0u64;
    for frame in source {
        let frame = frame?;
        checksum = checksum.wrapping_add(frame.grey[frame.grey.len() / 2] as u64);
        frames += 1;
        if frames % every == 0 || frames == 1 {
            println!(
                "{:>6.1} min of video: RSS {} KiB ({:.0} s wall)",
                frames as f64 / params.fps / 60.0,
                rss_kib().map_or("?".into(), |k| k.to_string()),
                start.elapsed().as_secs_f64()
            );
        }
    }
    println!("{frames} frames streamed (checksum {checksum})");
    Ok(())
}
