//! `egomap demo`: the embedded default. Builds a small vocabulary from the real photos
//! (cached after the first run), renders a short synthetic first-person video with exact
//! ground truth (cached too), runs the whole pipeline on it and prints what it found.

use std::ffi::OsString;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser};

/// Flags of `egomap demo`.
#[derive(Debug, Args)]
pub struct DemoCmd {
    /// Synthetic world to render (easy-N or hard-N, N = 3..=15). The default, easy-4 seed 5
    /// for 3 minutes, is a short plan with revisits (office, 3d-lab, lab, office, 3d-lab), so
    /// the demo shows recognition, not only new stations.
    #[arg(long, default_value = "easy-4")]
    pub world: String,
    /// Seed of the world.
    #[arg(long, default_value_t = 5)]
    pub seed: u64,
    /// Minutes of video (3 takes under a minute once the vocabulary and the video are cached;
    /// longer videos give more visits).
    #[arg(long, default_value_t = 3.0)]
    pub minutes: f64,
    /// Output folder.
    #[arg(short, long, default_value = "demo-output")]
    pub output: PathBuf,
    /// Words in the demo vocabulary (the paper's 10,000 takes much longer to train).
    #[arg(long, default_value_t = 1000)]
    pub k: usize,
    /// No progress bars.
    #[arg(short, long)]
    pub quiet: bool,
}

/// Run the demo.
pub fn run(cmd: &DemoCmd) -> Result<()> {
    let data = egomap_pipeline::files::data_dir();
    let photos = data.join("photos");
    if !photos.join("opencv").exists() {
        bail!(
            "the real photos are missing under {}: run `tools/scripts/fetch-data.sh` (or `make demo`, which does it)",
            photos.display()
        );
    }
    let cache = data.join("cache");
    std::fs::create_dir_all(&cache).with_context(|| format!("creating {}", cache.display()))?;

    // 1. The vocabulary, cached by its size and descriptor. The name says `isotropic`: files
    // written before vocabularies recorded the orientation method (OpenCV's Haar
    // angles) read as plain SURF, so the name, not the file, tells them apart.
    let vocab_path = cache.join(format!("demo-vocab-surf128-isotropic-k{}.egv", cmd.k));
    if !vocab_path.exists() {
        eprintln!(
            "demo: training a {}-word SURF vocabulary on the real photos (once)",
            cmd.k
        );
        let mut args: Vec<OsString> = ["opencv", "lomiri-16.04", "lomiri-20.04"]
            .iter()
            .map(|f| photos.join(f).into())
            .collect();
        args.extend([
            "-k".into(),
            cmd.k.to_string().into(),
            "--max-iter".into(),
            "15".into(),
        ]);
        args.extend(["-o".into(), vocab_path.clone().into()]);
        if cmd.quiet {
            args.push("-q".into());
        }
        crate::cmd_vocab::run(&parse::<crate::cmd_vocab::TrainCmd>(args)?)?;
    }

    // 2. The synthetic video, cached by world, seed and length.
    std::env::set_var("EGOMAP_CACHE", cache.join("synth"));
    let world = egomap_synth::World::preset(&cmd.world, cmd.seed)?;
    let params = egomap_synth::RenderParams {
        minutes: cmd.minutes,
        data_dir: Some(data.clone()),
        ..egomap_synth::RenderParams::default()
    };
    eprintln!(
        "demo: rendering {} min of world {} (seed {}) from real photos (cached)",
        cmd.minutes, cmd.world, cmd.seed
    );
    let video = egomap_synth::cached_video(&world, &params)?;

    // 3. The pipeline, with evaluation against the exact ground truth.
    let mut args: Vec<OsString> = vec![video.video.clone().into()];
    args.extend(["--vocab".into(), vocab_path.into()]);
    args.extend(["-o".into(), cmd.output.clone().into()]);
    args.extend(["--gt".into(), video.annotation.clone().into()]);
    if cmd.quiet {
        args.push("-q".into());
    }
    let run = parse::<crate::cmd_run::RunCmd>(args)?;
    let s = crate::cmd_run::run(&run)?;
    println!();
    println!(
        "egomap demo: world {} (seed {}), {:.1} min of synthetic first-person video",
        cmd.world,
        cmd.seed,
        s.video_seconds / 60.0
    );
    println!(
        "  stations found: {} (true: {})",
        s.stations,
        s.true_stations.map_or("?".into(), |n| n.to_string())
    );
    println!("  visits:         {}", s.visits);
    if let Some(a) = s.ami {
        println!("  AMI (max):      {a:.3}");
    }
    println!(
        "  speed:          {:.0} frames in {:.1} s = {:.2}x real time",
        s.frames,
        s.wall_seconds,
        s.video_seconds / s.wall_seconds.max(1e-9)
    );
    println!("  outputs in {}: map.egm, map.json, visits.csv, localisation.csv, eval.txt, *.beta.png, map.png, matching.png", s.output.display());
    Ok(())
}

/// A command's flags parsed from `args` exactly as the command line parses them, so that the
/// demo gives only what it changes and takes every other default from the command's own
/// definition.
fn parse<T: Args>(args: Vec<OsString>) -> Result<T> {
    /// One command's flags on their own.
    #[derive(Debug, Parser)]
    #[command(no_binary_name = true)]
    struct Flags<T: Args> {
        #[command(flatten)]
        inner: T,
    }
    Ok(Flags::<T>::try_parse_from(args)?.inner)
}
