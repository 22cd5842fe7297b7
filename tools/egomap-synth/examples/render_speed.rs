//! Rendering cost per frame, in CPU time as well as wall time, so that it can be measured
//! on a shared machine (CPU time is far less sensitive to other people's jobs than wall
//! time). Renders `N` frames of one kind spread over a 10-minute video of hard-8 seed 1,
//! as the criterion bench does, after building the assets.
//!
//! ```sh
//! cargo run --release -p egomap-synth --example render_speed -- visit|walk|mixed [N] [WIDTH]
//! RAYON_NUM_THREADS=1 ... # CPU time of one core
//! ```
use std::time::Instant;

use egomap_format::SegmentKind;
use egomap_synth::{FrameSource, RenderParams, World};

/// User + system CPU seconds of this process so far (Linux: /proc/self/stat), if known.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit(')').next()?.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    // The kernel's USER_HZ is 100 on every Linux we run on.
    Some(ticks / 100.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let kind = args.get(1).map(String::as_str).unwrap_or("mixed");
    let n: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let width: u32 = args.get(3).map(|s| s.parse()).transpose()?.unwrap_or(640);
    let height = width * 9 / 16 / 2 * 2;
    let filter = match kind {
        "visit" => Some(SegmentKind::Visit),
        "walk" => Some(SegmentKind::Transition),
        "mixed" => None,
        other => return Err(format!("kind {other:?}: visit, walk or mixed").into()),
    };
    let world = World::preset("hard-8", 1)?;
    let params = RenderParams {
        width,
        height,
        ..RenderParams::default()
    };
    let t0 = Instant::now();
    let src = FrameSource::new(&world, &params)?;
    eprintln!("assets: {:.2} s wall", t0.elapsed().as_secs_f64());
    let all: Vec<u64> = (0..src.frame_count())
        .filter(|&i| filter.is_none_or(|k| src.truth(i).map(|t| t.kind) == Some(k)))
        .collect();
    let step = (all.len() / n.max(1)).max(1);
    let frames: Vec<u64> = all.into_iter().step_by(step).take(n).collect();
    let cpu0 = cpu_seconds();
    let t0 = Instant::now();
    let mut checksum = 0u64;
    for &f in &frames {
        if let Some(frame) = src.render(f) {
            checksum = checksum.wrapping_add(frame.grey.iter().map(|&g| g as u64).sum::<u64>());
        }
    }
    let wall = t0.elapsed().as_secs_f64() / frames.len() as f64;
    let cpu = match (cpu0, cpu_seconds()) {
        (Some(a), Some(b)) => format!("{:.2} ms", 1e3 * (b - a) / frames.len() as f64),
        _ => "unknown".into(),
    };
    println!(
        "{kind} {width}x{height}: {} frames, {:.2} ms/frame wall ({:.0} frames/s), CPU {cpu}/frame (checksum {checksum})",
        frames.len(),
        1e3 * wall,
        1.0 / wall,
    );
    Ok(())
}
