//! Throughput of the motion stage in wall time and CPU time, for measuring on a shared
//! machine (CPU time is less sensitive to other load than wall time; the criterion bench
//! `--bench motion` is the reference on a quiet one).
//!
//! ```text
//! cargo run --profile test -p egomap-motion --example throughput -- [--reps N]
//!     [--max-corners M] [VIDEO]
//! ```
//! Without VIDEO: the stage alone on 100 frames of 640 × 360 (a zoom over a real photo, as in
//! the bench), `N` times. With VIDEO: `video::segment_video` on it (decoding included).

use egomap_motion::{video, GreyFrame, MotionParams, MotionSegmenter};
use egomap_opencv::reader::Stride;
use opencv::core::{Mat, Point2f, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::path::PathBuf;

/// User + system CPU seconds of this process so far (Linux `/proc/self/stat`, 100 ticks/s).
fn cpu_seconds() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses): utime is the 12th, stime the 13th.
    let rest = s.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn frames_640() -> Result<Vec<Vec<u8>>, Box<dyn std::error::Error>> {
    let dir = std::env::var_os("EGOMAP_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"));
    let p = dir.join("photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg");
    let src = imgcodecs::imread(
        p.to_string_lossy().into_owned(),
        imgcodecs::IMREAD_GRAYSCALE,
    )?;
    if src.empty() {
        return Err(format!("cannot read {}", p.display()).into());
    }
    let c = Point2f::new(src.cols() as f32 / 2.0, src.rows() as f32 / 2.0);
    let mut out = Vec::new();
    for t in 0..100 {
        let t = f64::from(t);
        let mut m = imgproc::get_rotation_matrix_2d(c, 0.0, 0.3 * 1.01f64.powf(t))?;
        *m.at_2d_mut::<f64>(0, 2)? += 320.0 - f64::from(c.x) + 2.0 * t;
        *m.at_2d_mut::<f64>(1, 2)? += 180.0 - f64::from(c.y);
        let mut w = Mat::default();
        imgproc::warp_affine(
            &src,
            &mut w,
            &m,
            Size::new(640, 360),
            imgproc::INTER_LINEAR,
            opencv::core::BORDER_REFLECT,
            opencv::core::Scalar::default(),
        )?;
        out.push(w.data_bytes()?.to_vec());
    }
    Ok(out)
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
            let frames = frames_640()?;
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
