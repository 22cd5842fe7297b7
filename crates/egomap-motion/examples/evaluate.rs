//! Accuracy of motion segmentation on videos with ground truth (the synthetic generator's
//! `video_K.mp4` + `video_K.gt.csv`): frame F1 of the transition class and boundary errors,
//! for the default parameters, the paper's, and (with `--sweep`) a grid of smoothing and
//! threshold values.
//!
//! ```text
//! cargo run --release -p egomap-motion --example evaluate -- [--retrack] [--sweep]
//!     [--max-corners N] DIR [DIR ...]
//! cargo run --release -p egomap-motion --example evaluate -- --real SOURCE [SOURCE ...]
//! ```
//!
//! `--real`: footage without walking (videos or image folders, no ground truth): per
//! source, the segments and the peaks of the causal β̂ and of the segment curve against the
//! threshold, for the default parameters and the paper's.
//!
//! Tracking is the slow part, so each video's β* is kept in a motion file beside it
//! (`video_K.motion.egs`) and reused while it is newer than the video; `--retrack` redoes it
//! (needed after changing the tracker). Only the segment rules differ between the configs, so
//! the stored β* is re-segmented for each ([`segments_from_betas`]). `--max-corners N` tracks
//! with N corners per cell instead of the default (its own motion files, `video_K.mcN.motion.egs`).

use egomap_format::Segment;
use egomap_motion::cleanup::CleanupOrder;
use egomap_motion::{annotation, metrics, segments_from_betas, video, Boundaries, MotionParams};
use egomap_opencv::reader::Stride;
use std::path::{Path, PathBuf};

struct Video {
    path: PathBuf,
    truth: Vec<Segment>,
    indices: Vec<u64>,
    betas: Vec<f64>,
    fps: f64,
    fallbacks: u64,
}

fn newer(a: &Path, b: &Path) -> bool {
    let m = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    matches!((m(a), m(b)), (Some(x), Some(y)) if x >= y)
}

fn load(
    path: &Path,
    retrack: bool,
    max_corners: Option<i32>,
) -> Result<Video, Box<dyn std::error::Error>> {
    let truth = annotation::read_segments(&path.with_extension("gt.csv"))?;
    let mut params = MotionParams::default();
    let egs = match max_corners {
        Some(m) => {
            params.lk.max_corners = m;
            path.with_extension(format!("mc{m}.motion.egs"))
        }
        None => path.with_extension("motion.egs"),
    };
    if retrack || !newer(&egs, path) {
        let t0 = std::time::Instant::now();
        let run = video::segment_video_to_file(path, &egs, &params, Stride::All)?;
        eprintln!(
            "{}: tracked {} frames, {:.0} frames/s wall",
            path.display(),
            run.frames,
            run.frames as f64 / t0.elapsed().as_secs_f64()
        );
    }
    let (source, frames, summary) = video::read_motion_file(&egs)?;
    Ok(Video {
        path: path.to_path_buf(),
        truth,
        indices: frames.iter().map(|f| f.frame_index).collect(),
        betas: frames.iter().map(|f| f.beta_star).collect(),
        fps: source.processed_fps,
        fallbacks: summary.fallback_frames,
    })
}

/// (per-video scores, all boundary errors) of `params` over `videos`.
fn evaluate(
    videos: &[Video],
    params: &MotionParams,
) -> (Vec<metrics::SegmentationScore>, Vec<f64>) {
    let mut scores = Vec::new();
    let mut errs = Vec::new();
    for v in videos {
        let segs = segments_from_betas(&v.indices, &v.betas, v.fps, params);
        let n = v.indices.last().map_or(0, |i| i + 1);
        let s = metrics::score(&segs, &v.truth, n, v.fps);
        errs.extend(s.boundary_errors.iter().copied());
        scores.push(s);
    }
    (scores, errs)
}

fn summary_row(name: &str, videos: &[Video], params: &MotionParams) -> String {
    let (scores, errs) = evaluate(videos, params);
    let f1s: Vec<f64> = scores.iter().map(|s| s.f1).collect();
    let mean = f1s.iter().sum::<f64>() / f1s.len().max(1) as f64;
    let min = f1s.iter().copied().fold(f64::INFINITY, f64::min);
    // Frame F1 pooled over all videos (every transition frame counts once).
    let (tp, fp, fn_) = scores.iter().fold((0, 0, 0), |a, s| {
        (
            a.0 + s.true_positives,
            a.1 + s.false_positives,
            a.2 + s.false_negatives,
        )
    });
    let pooled = 2.0 * tp as f64 / (2 * tp + fp + fn_).max(1) as f64;
    format!(
        "| {name} | {} | {pooled:.3} | {mean:.3} | {min:.3} | {} | {} |",
        f1s.len(),
        metrics::median(&errs).map_or("-".into(), |m| format!("{m:.2}")),
        errs.len()
    )
}

/// Footage without walking: every frame should be visit.
fn real_footage(sources: &[PathBuf]) -> Result<(), Box<dyn std::error::Error>> {
    let d = MotionParams::default();
    println!(
        "| source | frames | fallbacks | max causal β̂ | max segment curve | transitions (default) | transitions (paper) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for src in sources {
        let mut frames = Vec::new();
        let run = video::segment_video(src, &d, Stride::All, |f| {
            frames.push(f.clone());
            Ok(())
        })?;
        let betas: Vec<f64> = frames.iter().map(|f| f.beta_star).collect();
        let idx: Vec<u64> = frames.iter().map(|f| f.frame_index).collect();
        let fps = run.info.processed_fps;
        let curve = egomap_motion::segment_curve(&betas, fps, &d);
        let max = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::NEG_INFINITY, f64::max);
        let transitions = |p: &MotionParams| {
            segments_from_betas(&idx, &betas, fps, p)
                .iter()
                .filter(|s| s.kind == egomap_format::SegmentKind::Transition)
                .count()
        };
        println!(
            "| {} | {} | {} | {:.4} | {:.4} | {} | {} |",
            src.display(),
            run.frames,
            run.summary.fallback_frames,
            max(&mut frames.iter().map(|f| f.beta_hat)),
            max(&mut curve.iter().copied()),
            transitions(&d),
            transitions(&MotionParams::paper())
        );
    }
    println!("\nthreshold {}", d.threshold);
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut retrack, mut sweep, mut real) = (false, false, false);
    let mut max_corners = None;
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--max-corners" => {
                max_corners = Some(args.next().ok_or("--max-corners needs a value")?.parse()?)
            }
            "--retrack" => retrack = true,
            "--sweep" => sweep = true,
            "--real" => real = true,
            _ => dirs.push(PathBuf::from(a)),
        }
    }
    if real {
        return real_footage(&dirs);
    }
    if dirs.is_empty() {
        return Err("usage: evaluate [--retrack] [--sweep] DIR [DIR ...]".into());
    }
    let mut paths = Vec::new();
    for d in &dirs {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("mp4" | "avi")))
            .filter(|p| p.with_extension("gt.csv").exists())
            .collect();
        v.sort();
        paths.extend(v);
    }
    let videos: Vec<Video> = paths
        .iter()
        .map(|p| load(p, retrack, max_corners))
        .collect::<Result<_, _>>()?;

    let configs: Vec<(&str, MotionParams)> = vec![
        ("default", MotionParams::default()),
        (
            "zero-phase, visits first",
            MotionParams {
                cleanup_order: CleanupOrder::VisitsFirst,
                ..MotionParams::default()
            },
        ),
        (
            "causal, transitions first",
            MotionParams {
                boundaries: Boundaries::Causal,
                ..MotionParams::default()
            },
        ),
        (
            "paper (causal, visits first, no gate)",
            MotionParams::paper(),
        ),
        (
            "default with the paper's s 0.99, T 1.008",
            MotionParams {
                smoothing: 0.99,
                threshold: 1.008,
                ..MotionParams::default()
            },
        ),
    ];
    println!("| video | GT transitions (s) | F1 | precision | recall | boundary errors (s) | fallbacks |");
    println!("|---|---|---|---|---|---|---|");
    let (scores, _) = evaluate(&videos, &MotionParams::default());
    for (v, s) in videos.iter().zip(&scores) {
        let walks: Vec<String> = v
            .truth
            .iter()
            .filter(|t| t.kind == egomap_format::SegmentKind::Transition)
            .map(|t| format!("{:.1}", (t.end_frame + 1 - t.start_frame) as f64 / v.fps))
            .collect();
        let errs: Vec<String> = s
            .boundary_errors
            .iter()
            .map(|e| format!("{e:.2}"))
            .collect();
        let name = v
            .path
            .parent()
            .and_then(|p| p.file_name())
            .unwrap_or_default()
            .to_string_lossy();
        println!(
            "| {name} | {} | {:.3} | {:.3} | {:.3} | {} | {} |",
            walks.join(", "),
            s.f1,
            s.precision,
            s.recall,
            errs.join(", "),
            v.fallbacks
        );
    }
    println!();
    println!("| config | videos | pooled F1 | mean F1 | min F1 | median boundary error (s) | boundaries |");
    println!("|---|---|---|---|---|---|---|");
    for (name, params) in &configs {
        println!("{}", summary_row(name, &videos, params));
    }
    if sweep {
        println!();
        println!("| config | videos | pooled F1 | mean F1 | min F1 | median boundary error (s) | boundaries |");
        println!("|---|---|---|---|---|---|---|");
        for smoothing in [0.98, 0.985, 0.99] {
            for threshold in [1.005, 1.006, 1.007, 1.008, 1.009] {
                let p = MotionParams {
                    smoothing,
                    threshold,
                    ..MotionParams::default()
                };
                println!(
                    "{}",
                    summary_row(&format!("s {smoothing}, T {threshold}"), &videos, &p)
                );
            }
        }
        // The full (untruncated) backward pass, to check the look-ahead changes nothing.
        let full = MotionParams {
            zero_phase_tail: 1e-12,
            ..MotionParams::default()
        };
        let (a, _) = evaluate(&videos, &MotionParams::default());
        let (b, _) = evaluate(&videos, &full);
        let same = a.iter().zip(&b).all(|(x, y)| x == y);
        println!("\nlook-ahead 1e-3 vs 1e-12: scores identical on every video: {same}");
    }
    Ok(())
}
