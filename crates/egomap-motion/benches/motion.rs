//! Speed of the motion stage.
//!
//! - `motion_640x360`: the stage alone (downscale to 320 wide, corners, Lucas–Kanade, fit,
//!   smoothing) on 640 × 360 grey frames already in memory. Target ≥ 300 frames/s.
//! - `decode_and_motion_1080p`: `video::segment_video` on a 1920 × 1080 H.264 file: decoding
//!   with OpenCV (FFmpeg), grey and the downscale on the reader's thread, the stage on the
//!   caller's (the two overlap on two cores). Target ≥ 25 frames/s. The file is made once
//!   with ffmpeg (zoompan over a real photo) under `$CARGO_TARGET_DIR/bench-data` (or
//!   `target/bench-data`).
//!
//! Run: `cargo bench -p egomap-motion --bench motion`.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use egomap_motion::{video, GreyFrame, MotionParams, MotionSegmenter};
use egomap_opencv::reader::Stride;
use opencv::core::{Mat, Point2f, Size};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    let dir = std::env::var_os("EGOMAP_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data"));
    assert!(
        dir.join("photos").exists(),
        "data missing in {}: run tools/scripts/fetch-data.sh",
        dir.display()
    );
    dir
}

const PHOTO: &str = "photos/lomiri-16.04/Bridge_by_Sander_Klootwijk.jpg";

/// 100 frames of 640 × 360: a zoom with a little pan, from a real photo.
fn frames_640() -> Vec<Vec<u8>> {
    let p = data_dir().join(PHOTO);
    let src = imgcodecs::imread(p.to_str().unwrap(), imgcodecs::IMREAD_GRAYSCALE).unwrap();
    let c = Point2f::new(src.cols() as f32 / 2.0, src.rows() as f32 / 2.0);
    (0..100)
        .map(|t| {
            let t = t as f64;
            let mut m = imgproc::get_rotation_matrix_2d(c, 0.0, 0.3 * 1.01f64.powf(t)).unwrap();
            *m.at_2d_mut::<f64>(0, 2).unwrap() += 320.0 - f64::from(c.x) + 2.0 * t;
            *m.at_2d_mut::<f64>(1, 2).unwrap() += 180.0 - f64::from(c.y);
            let mut out = Mat::default();
            imgproc::warp_affine(
                &src,
                &mut out,
                &m,
                Size::new(640, 360),
                imgproc::INTER_LINEAR,
                opencv::core::BORDER_REFLECT,
                opencv::core::Scalar::default(),
            )
            .unwrap();
            out.data_bytes().unwrap().to_vec()
        })
        .collect()
}

fn bench_stage(c: &mut Criterion) {
    let frames = frames_640();
    let mut g = c.benchmark_group("motion");
    g.throughput(Throughput::Elements(frames.len() as u64));
    g.sample_size(20);
    g.bench_function("motion_640x360", |b| {
        b.iter(|| {
            let mut seg = MotionSegmenter::new(MotionParams::default(), 25.0).unwrap();
            for (i, f) in frames.iter().enumerate() {
                seg.push(GreyFrame {
                    data: f,
                    width: 640,
                    height: 360,
                    frame_index: i as u64,
                    timestamp: 0.0,
                })
                .unwrap();
            }
            seg.finish()
        })
    });
    g.finish();
}

/// A 1080p H.264 clip of `n` frames, made once with ffmpeg.
fn video_1080p(n: usize) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/bench-data");
    let dir = std::env::var_os("CARGO_TARGET_DIR")
        .map(|d| PathBuf::from(d).join("bench-data"))
        .unwrap_or(dir);
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join(format!("zoom1080p-{n}.mp4"));
    if !out.exists() {
        let photo = data_dir().join(PHOTO);
        let tmp = dir.join("tmp.mp4");
        let status = std::process::Command::new("ffmpeg")
            .args(["-y", "-loglevel", "error", "-loop", "1", "-i"])
            .arg(&photo)
            .args([
                "-vf",
                &format!(
                    "scale=3840:-2,zoompan=z='1+0.002*on':d={n}:s=1920x1080:fps=25,format=yuv420p"
                ),
                "-frames:v",
                &n.to_string(),
                "-c:v",
                "libx264",
                "-preset",
                "medium",
                "-crf",
                "20",
            ])
            .arg(&tmp)
            .status()
            .expect("ffmpeg must be installed for this benchmark");
        assert!(status.success(), "ffmpeg failed");
        std::fs::rename(&tmp, &out).unwrap();
    }
    out
}

fn bench_decode(c: &mut Criterion) {
    let n = 100;
    let path = video_1080p(n);
    let mut g = c.benchmark_group("motion");
    g.throughput(Throughput::Elements(n as u64));
    g.sample_size(10);
    g.bench_function("decode_and_motion_1080p", |b| {
        b.iter(|| {
            // The product path (`egomap segment`): decoding, grey and the downscale on the
            // reader's thread, tracking on this one.
            let run =
                video::segment_video(&path, &MotionParams::default(), Stride::All, |_| Ok(()))
                    .unwrap();
            assert_eq!(run.frames, n as u64);
            run.summary
        })
    });
    g.finish();
}

criterion_group!(benches, bench_stage, bench_decode);
criterion_main!(benches);
