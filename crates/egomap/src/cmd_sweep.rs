//! `egomap sweep`: the flags of the experiment of paper Fig. 3 ([`egomap_sweep`]), and
//! what it prints.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use egomap_sweep::{Method, SegChoice, Sweep, SweepEnd, SweepParam, SweepParams};

use crate::mapargs::MapArgs;

/// Flags of `egomap sweep`.
#[derive(Debug, Args)]
pub struct SweepCmd {
    /// Quantised frames (.egq), one per video, in the order they continue one map.
    #[arg(long, num_args = 1.., required = true)]
    pub frames: Vec<PathBuf>,
    /// Ground-truth annotation CSVs, one per video (same order as --frames).
    #[arg(long, num_args = 1.., required = true)]
    pub gt: Vec<PathBuf>,
    /// Automatic segments (.egs from `egomap segment`, or an annotation .csv), one per video.
    #[arg(long, num_args = 1..)]
    pub segments: Vec<PathBuf>,
    /// The vocabulary the frames were quantised with.
    #[arg(long)]
    pub vocab: PathBuf,
    /// Output folder (created): sweep.csv, sweep.png, sweep.svg, heat maps for a grid.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The model parameter to sweep.
    #[arg(long, value_enum, default_value_t = SweepParam::Threshold)]
    pub param: SweepParam,
    /// Its values: FROM:TO:COUNT (evenly spaced, ends included) or a list a,b,c
    /// [default: chosen per parameter and threshold kind to span one to many stations;
    /// see docs/sweep.md].
    #[arg(long, allow_hyphen_values = true)]
    pub values: Option<String>,
    /// A second parameter and its values, PARAM=RANGE (RANGE as --values, or empty for the
    /// default): runs the full grid and draws heat maps of AMI and station count.
    #[arg(long, allow_hyphen_values = true)]
    pub grid: Option<String>,
    /// Methods to run.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [Method::Full, Method::OneView, Method::Kmeans, Method::Default])]
    pub methods: Vec<Method>,
    /// Segmentations to run [default: both with --segments, else manual].
    #[arg(long, value_enum)]
    pub segmentation: Option<SegChoice>,
    /// Largest k of the k-means baseline [default: the larger of twice the true station
    /// count and the most stations a model run learned, at most the number of visits].
    #[arg(long)]
    pub kmeans_max: Option<usize>,
    /// Seed of the k-means baseline.
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Parallel runs [default: one per core].
    #[arg(short, long)]
    pub jobs: Option<usize>,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    #[command(flatten)]
    pub model: MapArgs,
}

impl SweepCmd {
    /// The sweep these flags ask for.
    pub fn params(&self) -> SweepParams {
        SweepParams {
            frames: self.frames.clone(),
            gt: self.gt.clone(),
            segments: self.segments.clone(),
            vocab: self.vocab.clone(),
            output: self.output.clone(),
            param: self.param,
            values: self.values.clone(),
            grid: self.grid.clone(),
            methods: self.methods.clone(),
            segmentation: self.segmentation,
            kmeans_max: self.kmeans_max,
            seed: self.seed,
            jobs: self.jobs,
            quiet: self.quiet,
            model: self.model.model(),
        }
    }
}

/// Run `egomap sweep`.
pub fn run(cmd: &SweepCmd) -> Result<()> {
    let sweep = Sweep::prepare(&cmd.params())?;
    eprintln!("egomap: {}", sweep.announcement());
    let report = sweep.run()?;
    print!("{}", report.summary);
    match report.end {
        SweepEnd::Interrupted {
            skipped,
            partial_csv,
        } => println!(
            "interrupted: {skipped} run(s) not made; {} holds the runs that finished (no \
             figures drawn; an earlier sweep.csv is untouched); run the same command again \
             for the whole sweep",
            partial_csv.display()
        ),
        SweepEnd::Complete { written } => println!(
            "wrote {}",
            written
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
    Ok(())
}
