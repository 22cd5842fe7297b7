//! `egomap calibrate`: the detector model's rates (p_detect, p_reject) estimated from the
//! user's own quantised frames, without ground truth (`egomap_map::calibrate`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use egomap_map::{estimate_detector, CalibrationParams, WindowHistogram};

use egomap_pipeline::files;

/// Flags of `egomap calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateCmd {
    /// Quantised frames (.egq), one or more videos quantised with the same vocabulary.
    #[arg(long, num_args = 1.., required = true)]
    pub frames: Vec<PathBuf>,
    /// Their segments (.egs from `egomap segment`, or annotation CSVs), one per video, same
    /// order: only frames inside visits are used.
    #[arg(long, num_args = 1.., required = true)]
    pub segments: Vec<PathBuf>,
    /// Observations per window (default 10: 2 s at `quantise --rate 5`).
    #[arg(long, default_value_t = CalibrationParams::default().window)]
    pub window: usize,
}

/// Run `egomap calibrate`.
pub fn run(cmd: &CalibrateCmd) -> Result<()> {
    if cmd.frames.len() != cmd.segments.len() {
        bail!(
            "{} frame files but {} segment files: give one segments file per video",
            cmd.frames.len(),
            cmd.segments.len()
        );
    }
    egomap_format::PathPlan::new()
        .inputs("--frames", &cmd.frames)
        .inputs("--segments", &cmd.segments)
        .check()?;
    let mut hist: Option<WindowHistogram> = None;
    let mut vocab_size = 0;
    for (fp, sp) in cmd.frames.iter().zip(&cmd.segments) {
        let (_, d, frames) = files::read_frames(fp, None)?;
        let d = d as usize;
        if hist.is_some() && d != vocab_size {
            bail!(
                "{} uses a vocabulary of {d} words, the files before it {vocab_size}",
                fp.display()
            );
        }
        vocab_size = d;
        let segments = files::load_segments(sp)?;
        let h = match &mut hist {
            Some(h) => h,
            None => hist.insert(WindowHistogram::new(d, cmd.window)?),
        };
        h.add_video(&frames, &segments)
            .with_context(|| format!("{} with {}", fp.display(), sp.display()))?;
    }
    let hist = hist.context("no frames given")?;
    let e = estimate_detector(
        &hist,
        &CalibrationParams {
            window: cmd.window,
            ..CalibrationParams::default()
        },
    )?;
    println!(
        "detector rates from {} windows of {} observations ({:.1} words per frame, \
         vocabulary {vocab_size}):",
        e.windows, cmd.window, e.words_per_frame
    );
    println!("  p_detect  P(z=1|e=1) = {:.4}", e.p_detect);
    println!("  p_reject  P(z=0|e=0) = {:.4}", e.p_reject);
    println!(
        "  words in the scene: {:.2} % of the vocabulary per window ({} EM iterations)",
        100.0 * e.present_fraction,
        e.iterations
    );
    println!(
        "use: --p-detect {:.3} --p-reject {:.3}",
        e.p_detect, e.p_reject
    );
    Ok(())
}
