//! Files: the annotation CSV of SPEC §6, the per-frame view CSV, video files, and a cache of
//! rendered videos for tests.
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use egomap_format::Segment;
use egomap_opencv::writer::{best_codec, Codec, VideoWriter};

use crate::plan::{FrameTruth, Plan};
use crate::render::{Assets, RenderParams};
use crate::source::FrameSource;
use crate::world::World;
use crate::{Error, Result};

/// Header of the annotation CSV (SPEC §6): frames inclusive, station empty for transitions
/// (the format crate's [`egomap_format::annotation::HEADER`]).
pub const ANNOTATION_HEADER: &str = "start_frame,end_frame,kind,station";
/// Header of the per-frame CSV: station and view empty for transitions.
pub const VIEWS_HEADER: &str = "frame,time,kind,station,view";

/// The ground truth of one video, computed without rendering.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundTruth {
    /// Visits and transitions, covering every frame.
    pub segments: Vec<Segment>,
    /// One entry per frame.
    pub frames: Vec<FrameTruth>,
}

/// The ground truth of video `params.video` of `world` (route, segments and per-frame
/// views); cheap: no photo is read.
pub fn ground_truth(world: &World, params: &RenderParams) -> Result<GroundTruth> {
    world.validate()?;
    params.validate()?;
    let plan = Plan::new(world, params.video, params.fps, params.frame_count());
    Ok(GroundTruth {
        segments: plan.segments(world),
        frames: (0..plan.frames).map(|f| plan.truth(f)).collect(),
    })
}

/// The annotation CSV text of `segments` (the format crate's codec).
pub fn annotation_csv(segments: &[Segment]) -> String {
    egomap_format::annotation::to_csv(segments)
}

/// The per-frame CSV text: `frame,time,kind,station,view`, time in seconds with 6 decimals.
pub fn views_csv(world: &World, truth: &GroundTruth, fps: f64) -> String {
    let mut s = String::with_capacity(40 * truth.frames.len() + 40);
    s.push_str(VIEWS_HEADER);
    s.push('\n');
    for t in &truth.frames {
        let (station, view) = match (t.station, t.view) {
            (Some(st), Some(v)) => (
                world.stations[st].name.as_str(),
                world.stations[st].views[v].name.as_str(),
            ),
            _ => ("", ""),
        };
        s.push_str(&format!(
            "{},{:.6},{},{},{}\n",
            t.frame,
            t.frame as f64 / fps,
            t.kind.as_str(),
            station,
            view
        ));
    }
    s
}

/// Reads a ground-truth annotation CSV (the format crate's codec: every visit labelled).
pub fn read_annotation_csv(path: impl AsRef<Path>) -> Result<Vec<Segment>> {
    Ok(egomap_format::annotation::read(
        path,
        egomap_format::annotation::Labels::Required,
    )?)
}

/// Write a text file whole or not at all (the format crate's atomic writer), so a killed
/// render never leaves half a ground truth under its name.
pub(crate) fn write_file(path: &Path, text: &str) -> Result<()> {
    Ok(egomap_format::write_atomic(path, text.as_bytes())?)
}

/// What [`render_video`] wrote.
#[derive(Clone, Debug)]
pub struct VideoReport {
    /// The video file.
    pub video: PathBuf,
    /// The annotation CSV.
    pub annotation: PathBuf,
    /// The per-frame views CSV.
    pub views: PathBuf,
    /// The codec used.
    pub codec: Codec,
    /// Frames written.
    pub frames: u64,
    /// Wall-clock seconds spent rendering and encoding.
    pub seconds: f64,
}

impl VideoReport {
    /// Frames per second achieved (render + encode).
    pub fn fps(&self) -> f64 {
        self.frames as f64 / self.seconds.max(1e-9)
    }
}

/// File stem of video `k`: `video_k`.
pub fn video_stem(k: u32) -> String {
    format!("video_{k}")
}

/// Renders video `params.video` of `world` into `out_dir`: `video_K.mp4` (or `.avi` when
/// only MJPEG works), `video_K.gt.csv` and `video_K.views.csv`.
pub fn render_video(
    world: &World,
    params: &RenderParams,
    out_dir: impl AsRef<Path>,
) -> Result<VideoReport> {
    let assets = Arc::new(Assets::load(world, params)?);
    render_video_with(world, params, assets, out_dir.as_ref(), &mut |_, _| {})
}

/// Renders `count` videos (indices `params.video ..`) sharing one set of assets, and writes
/// `world.json`. `progress(video, frames_done)` is called every 250 frames.
pub fn render_videos(
    world: &World,
    params: &RenderParams,
    count: u32,
    out_dir: impl AsRef<Path>,
    progress: &mut dyn FnMut(u32, u64),
) -> Result<Vec<VideoReport>> {
    let out_dir = out_dir.as_ref();
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    world.save(out_dir.join("world.json"))?;
    let assets = Arc::new(Assets::load(world, params)?);
    (0..count)
        .map(|k| {
            let p = RenderParams {
                video: params.video + k,
                ..params.clone()
            };
            render_video_with(world, &p, assets.clone(), out_dir, progress)
        })
        .collect()
}

fn render_video_with(
    world: &World,
    params: &RenderParams,
    assets: Arc<Assets>,
    out_dir: &Path,
    progress: &mut dyn FnMut(u32, u64),
) -> Result<VideoReport> {
    let start = Instant::now();
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;
    let codec = match params.codec {
        Some(c) => c,
        None => best_codec()?,
    };
    let stem = video_stem(params.video);
    let truth = ground_truth(world, params)?;
    let annotation = out_dir.join(format!("{stem}.gt.csv"));
    let views = out_dir.join(format!("{stem}.views.csv"));
    write_file(&annotation, &annotation_csv(&truth.segments))?;
    write_file(&views, &views_csv(world, &truth, params.fps))?;
    let video = out_dir.join(format!("{stem}.{}", codec.extension()));
    let source = FrameSource::with_assets(world, params, assets)?;
    let mut writer = VideoWriter::create(&video, codec, params.width, params.height, params.fps)?;
    // Render the next frame on another thread while this one encodes.
    let (tx, rx) = std::sync::mpsc::sync_channel::<Result<crate::Frame>>(2);
    let n = source.frame_count();
    let result = std::thread::scope(|s| -> Result<u64> {
        let producer = s.spawn(move || {
            for frame in source {
                if tx.send(frame).is_err() {
                    break;
                }
            }
        });
        // Owned here, so an early error return drops it and unblocks the producer.
        let rx = rx;
        let mut written = 0;
        for frame in rx.iter() {
            writer.write_bgr(&frame?.bgr)?;
            written += 1;
            if written % 250 == 0 {
                progress(params.video, written);
            }
        }
        // The producer only stops early when the receiver is gone.
        let _ = producer.join();
        Ok(written)
    });
    let written = result?;
    writer.finish()?;
    if written != n {
        return Err(Error::io(
            &video,
            std::io::Error::other(format!("wrote {written} of {n} frames")),
        ));
    }
    progress(params.video, written);
    Ok(VideoReport {
        video,
        annotation,
        views,
        codec,
        frames: written,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Root of the video cache: `$EGOMAP_CACHE`, else `target/egomap-cache` in the workspace.
pub fn cache_root() -> PathBuf {
    match std::env::var_os("EGOMAP_CACHE") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/egomap-cache"),
    }
}

/// Renders video `params.video` of `world` into the cache unless it is already there, and
/// returns its files. The cache key covers the world, the parameters, this crate's version
/// and the renderer's version, so a change to any of them renders afresh. For tests of
/// other stages.
pub fn cached_video(world: &World, params: &RenderParams) -> Result<VideoReport> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let text = format!(
        "{}|{:?}|{}|render{}",
        world.to_json(),
        params,
        env!("CARGO_PKG_VERSION"),
        crate::render::RENDER_VERSION
    );
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let dir = cache_root().join(format!(
        "{}-s{}-v{}-{}x{}-{}fps-{}s-{:016x}",
        world.name,
        world.seed,
        params.video,
        params.width,
        params.height,
        params.fps,
        (params.minutes * 60.0).round(),
        h
    ));
    let stem = video_stem(params.video);
    let done = dir.join("done");
    if let Ok(text) = std::fs::read_to_string(&done) {
        let mut lines = text.lines();
        if let (Some(name), Some(frames)) =
            (lines.next(), lines.next().and_then(|l| l.parse().ok()))
        {
            if let Some(codec) = Codec::from_name(name) {
                return Ok(VideoReport {
                    video: dir.join(format!("{stem}.{}", codec.extension())),
                    annotation: dir.join(format!("{stem}.gt.csv")),
                    views: dir.join(format!("{stem}.views.csv")),
                    codec,
                    frames,
                    seconds: 0.0,
                });
            }
        }
    }
    // Render into a private folder, then move it into place: concurrent test binaries
    // never see half a video.
    let tmp = cache_root().join(format!(".tmp-{}-{:016x}", std::process::id(), h));
    let _ = std::fs::remove_dir_all(&tmp);
    let report = render_video(world, params, &tmp)?;
    world.save(tmp.join("world.json"))?;
    let mut f = std::fs::File::create(tmp.join("done")).map_err(|e| Error::io(&tmp, e))?;
    writeln!(f, "{}\n{}", report.codec.name(), report.frames).map_err(|e| Error::io(&tmp, e))?;
    match std::fs::rename(&tmp, &dir) {
        Ok(()) => {}
        // Someone else finished first: use theirs.
        Err(_) if done.exists() => {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        Err(e) => return Err(Error::io(&dir, e)),
    }
    Ok(VideoReport {
        video: dir.join(report.video.file_name().unwrap_or_default()),
        annotation: dir.join(format!("{stem}.gt.csv")),
        views: dir.join(format!("{stem}.views.csv")),
        ..report
    })
}
