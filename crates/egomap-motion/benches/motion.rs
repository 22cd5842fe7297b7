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
use std::path::PathBuf;

#[path = "support/zoom_frames.rs"]
mod zoom_frames;
use zoom_frames::zoom_frames;

fn data_dir() -> PathBuf {
    let dir = zoom_frames::data_dir();
    assert!(
        dir.join("photos").exists(),
        "data missing in {}: run tools/scripts/fetch-data.sh",
        dir.display()
    );
    dir
}

fn bench_stage(c: &mut Criterion) {
    let frames = zoom_frames(&data_dir()).unwrap();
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
        let photo = data_dir().join(zoom_frames::PHOTO);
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
