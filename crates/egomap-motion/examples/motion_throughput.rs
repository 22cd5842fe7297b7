//! Throughput of the motion stage in wall time and CPU time, for measuring on a shared
//! machine (CPU time is less sensitive to other load than wall time; the criterion bench
//! `--bench motion` is the reference on a quiet one).
//!
//! ```text
//! cargo run --profile test -p egomap-motion --example motion_throughput -- [--reps N]
//!     [--max-corners M] [VIDEO]
//! ```
//! Without VIDEO: the stage alone on 100 frames of 640 × 360 (a zoom over a real photo, as in
//! the bench), `N` times. With VIDEO: `video::segment_video` on it (decoding included).

use egomap_motion::{video, GreyFrame, MotionParams, MotionSegmenter};
use egomap_opencv::reader::Stride;
use std::path::PathBuf;

#[path = "../benches/support/zoom_frames.rs"]
mod zoom_frames;

/// User + system CPU seconds of this process so far (Linux `/proc/self/stat`, 100 ticks/s).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses): utime is the 12th, stime the 13th.
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut reps, mut input) = (10usize, None);
    let mut params = MotionParams::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--reps" => reps = args.next().ok_or("--reps needs a value")?.parse()?,
            "--max-corners" => {
                params.lk.max_corners = args.next().ok_or("--max-corners needs a value")?.parse()?
            }
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let (frames, wall, cpu) = match input {
        None => {
            let frames = zoom_frames::zoom_frames(&zoom_frames::data_dir())?;
            let (t0, c0) = (std::time::Instant::now(), cpu_seconds());
            for _ in 0..reps {
                let mut seg = MotionSegmenter::new(params.clone(), 25.0)?;
                for (i, f) in frames.iter().enumerate() {
                    seg.push(GreyFrame {
                        data: f,
                        width: 640,
                        height: 360,
                        frame_index: i as u64,
                        timestamp: i as f64 / 25.0,
                    })?;
                }
                seg.finish();
            }
            (
                (frames.len() * reps) as f64,
                t0.elapsed().as_secs_f64(),
                cpu_seconds() - c0,
            )
        }
        Some(path) => {
            let (t0, c0) = (std::time::Instant::now(), cpu_seconds());
            let mut n = 0u64;
            for _ in 0..reps {
                n += video::segment_video(&path, &params, Stride::All, |_| Ok(()))?.frames;
            }
            (n as f64, t0.elapsed().as_secs_f64(), cpu_seconds() - c0)
        }
    };
    println!(
        "{frames} frames: {:.1} frames/s wall, {:.2} ms CPU per frame ({:.0} frames/s per CPU-second)",
        frames / wall,
        1000.0 * cpu / frames,
        frames / cpu
    );
    Ok(())
}
