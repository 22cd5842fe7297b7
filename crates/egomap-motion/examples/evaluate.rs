//! Accuracy of motion segmentation on videos with ground truth (the synthetic generator's
//! `video_K.mp4` + `video_K.gt.csv`): frame F1 of the transition class and boundary errors,
//! for the default parameters and the paper's (causal boundaries, authors' clean-up order).
//!
//! ```text
//! cargo run --release -p egomap-motion --example evaluate -- DIR [DIR ...]
//! ```

use egomap_motion::cleanup::CleanupOrder;
use egomap_motion::{annotation, metrics, segments_from_betas, video, Boundaries, MotionParams};
use egomap_opencv::reader::Stride;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if dirs.is_empty() {
        return Err("usage: evaluate DIR [DIR ...]".into());
    }
    let configs: Vec<(&str, MotionParams)> = vec![
        (
            "default (zero-phase, transitions first)",
            MotionParams::default(),
        ),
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
        ("paper (causal, visits first)", MotionParams::paper()),
    ];
    let mut videos = Vec::new();
    for d in &dirs {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("mp4" | "avi")))
            .filter(|p| p.with_extension("gt.csv").exists())
            .collect();
        v.sort();
        videos.extend(v);
    }
    let mut per_config: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); configs.len()];
    println!("| video | config | frames | F1 | precision | recall | median boundary error (s) | fallbacks |");
    println!("|---|---|---|---|---|---|---|---|");
    for v in &videos {
        let gt = annotation::read_segments(&v.with_extension("gt.csv"))?;
        // Decode and track once; only the segment rules differ between configs, so the
        // stored β* is re-segmented for each.
        let t0 = std::time::Instant::now();
        let (mut idx, mut betas) = (Vec::new(), Vec::new());
        let run = video::segment_video(v, &MotionParams::default(), Stride::All, |f| {
            idx.push(f.frame_index);
            betas.push(f.beta_star);
            Ok(())
        })?;
        let secs = t0.elapsed().as_secs_f64();
        let n = idx.last().map_or(0, |i| i + 1);
        let fps = run.info.processed_fps;
        for (ci, (name, params)) in configs.iter().enumerate() {
            let segs = segments_from_betas(&idx, &betas, fps, params);
            let s = metrics::score(&segs, &gt, n, fps);
            println!(
                "| {} | {name} | {} | {:.3} | {:.3} | {:.3} | {} | {} |",
                v.file_name().unwrap_or_default().to_string_lossy(),
                run.frames,
                s.f1,
                s.precision,
                s.recall,
                s.median_boundary_error
                    .map_or("-".into(), |m| format!("{m:.2}")),
                run.summary.fallback_frames
            );
            per_config[ci].0.push(s.f1);
            per_config[ci].1.extend(s.boundary_errors);
        }
        eprintln!(
            "{}: {} frames, {:.0} frames/s",
            v.display(),
            run.frames,
            run.frames as f64 / secs
        );
    }
    println!();
    println!("| config | videos | mean F1 | min F1 | median boundary error (s) | boundaries |");
    println!("|---|---|---|---|---|---|");
    for ((name, _), (f1s, errs)) in configs.iter().zip(&per_config) {
        let mean = f1s.iter().sum::<f64>() / f1s.len().max(1) as f64;
        let min = f1s.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "| {name} | {} | {mean:.3} | {min:.3} | {} | {} |",
            f1s.len(),
            metrics::median(errs).map_or("-".into(), |m| format!("{m:.2}")),
            errs.len()
        );
    }
    Ok(())
}
