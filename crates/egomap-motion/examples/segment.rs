//! Segments a video into visits and transitions, like `egomap segment`.
//!
//! ```text
//! cargo run --release -p egomap-motion --example segment -- VIDEO [-o out.egs] [--csv out.csv]
//!     [--plot out.png|out.svg] [--truth gt.csv] [--paper] [--threshold T]
//! ```
//! With `--truth`, the ground-truth transitions are shaded in the plot and the frame F1 and
//! boundary errors are printed.

use egomap_motion::{annotation, metrics, plot, video, MotionParams};
use egomap_opencv::reader::Stride;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut input, mut out, mut csv, mut plot_path, mut truth) = (None, None, None, None, None);
    let mut params = MotionParams::default();
    while let Some(a) = args.next() {
        let mut val = || {
            args.next()
                .map(PathBuf::from)
                .ok_or(format!("{a} needs a value"))
        };
        match a.as_str() {
            "-o" => out = Some(val()?),
            "--csv" => csv = Some(val()?),
            "--plot" => plot_path = Some(val()?),
            "--truth" => truth = Some(val()?),
            "--paper" => {
                params = MotionParams {
                    threshold: params.threshold,
                    ..MotionParams::paper()
                }
            }
            "--threshold" => params.threshold = val()?.to_string_lossy().parse()?,
            _ if input.is_none() => input = Some(PathBuf::from(a)),
            _ => return Err(format!("unexpected argument {a}").into()),
        }
    }
    let input = input.ok_or(
        "usage: segment VIDEO [-o out.egs] [--csv out.csv] [--plot p.png] [--truth gt.csv]",
    )?;
    let t0 = std::time::Instant::now();
    let mut frames = Vec::new();
    let run = match &out {
        Some(o) => {
            let run = video::segment_video_to_file(&input, o, &params, Stride::All)?;
            frames = video::read_motion_file(o)?.1;
            run
        }
        None => video::segment_video(&input, &params, Stride::All, |f| {
            frames.push(f.clone());
            Ok(())
        })?,
    };
    let secs = t0.elapsed().as_secs_f64();
    let fps = run.info.processed_fps;
    eprintln!(
        "{}: {} frames in {secs:.1} s ({:.0} frames/s), {} fallback frames, {} segments",
        input.display(),
        run.frames,
        run.frames as f64 / secs,
        run.summary.fallback_frames,
        run.summary.segments.len()
    );
    for s in &run.summary.segments {
        println!("{},{},{}", s.start_frame, s.end_frame, s.kind.as_str());
    }
    if let Some(c) = &csv {
        annotation::write_segments(c, &run.summary.segments)?;
    }
    let gt = truth
        .as_deref()
        .map(annotation::read_segments)
        .transpose()?;
    if let Some(gt) = &gt {
        let n = frames.last().map_or(0, |f| f.frame_index + 1);
        let s = metrics::score(&run.summary.segments, gt, n, fps);
        println!(
            "transition F1 {:.3} (precision {:.3}, recall {:.3}), median boundary error {:?} s, errors {:?}",
            s.f1, s.precision, s.recall, s.median_boundary_error, s.boundary_errors
        );
    }
    if let Some(p) = &plot_path {
        let title = format!(
            "{} — threshold {}",
            input.file_name().unwrap_or_default().to_string_lossy(),
            params.threshold
        );
        let curve = (params.boundaries == egomap_motion::Boundaries::ZeroPhase).then(|| {
            let betas: Vec<f64> = frames.iter().map(|f| f.beta_star).collect();
            egomap_motion::segment_curve(&betas, fps, &params)
        });
        plot::plot(
            p,
            &plot::PlotInput {
                frames: &frames,
                predicted: &run.summary.segments,
                truth: gt.as_deref(),
                fps,
                segment_curve: curve.as_deref(),
                threshold: params.threshold,
                title: &title,
            },
            1400,
            500,
        )?;
    }
    Ok(())
}
