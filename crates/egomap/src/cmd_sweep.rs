//! `egomap sweep`: the flags of the experiment of paper Fig. 3 ([`egomap_sweep`]), and
//! what it prints.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use egomap_sweep::{Sweep, SweepEnd, SweepParams};

use crate::mapargs::MapArgs;

/// A model parameter a sweep can vary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SweepParam {
    /// The new-station threshold's number (its form is --threshold-kind).
    Threshold,
    /// Detector true-positive rate P(z=1|e=1).
    PDetect,
    /// Detector true-negative rate P(z=0|e=0).
    PReject,
    /// Prior count of every view and station transition (paper §6.5: 5).
    PriorCount,
    /// Views with fewer updates are deleted (authors' code: 3).
    MinViewUpdates,
    /// Growth of the mean-field margin with the map, per √(2 ln M) (MapParams::margin_growth).
    MarginGrowth,
}

/// A method of Fig. 3.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, ValueEnum)]
pub enum Method {
    /// The full model: stations with view graphs.
    Full,
    /// The ablation of §7.4: at most one view per station.
    OneView,
    /// Offline k-means on per-visit mean binary word vectors, over k.
    Kmeans,
    /// The map's default decision, what `egomap map` does with no model flag: one run per
    /// segmentation, a row of sweep.csv and a labelled cross on the figure.
    Default,
}

/// Which segmentations to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SegChoice {
    /// The --segments files (from `egomap segment`).
    Auto,
    /// The ground-truth segments of the --gt files.
    Manual,
    /// Both (needs --segments).
    Both,
}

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

impl From<SweepParam> for egomap_sweep::SweepParam {
    fn from(p: SweepParam) -> Self {
        use egomap_sweep::SweepParam as P;
        match p {
            SweepParam::Threshold => P::Threshold,
            SweepParam::PDetect => P::PDetect,
            SweepParam::PReject => P::PReject,
            SweepParam::PriorCount => P::PriorCount,
            SweepParam::MinViewUpdates => P::MinViewUpdates,
            SweepParam::MarginGrowth => P::MarginGrowth,
        }
    }
}

impl From<Method> for egomap_sweep::Method {
    fn from(m: Method) -> Self {
        use egomap_sweep::Method as M;
        match m {
            Method::Full => M::Full,
            Method::OneView => M::OneView,
            Method::Kmeans => M::Kmeans,
            Method::Default => M::Default,
        }
    }
}

impl From<SegChoice> for egomap_sweep::SegChoice {
    fn from(c: SegChoice) -> Self {
        use egomap_sweep::SegChoice as C;
        match c {
            SegChoice::Auto => C::Auto,
            SegChoice::Manual => C::Manual,
            SegChoice::Both => C::Both,
        }
    }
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
            param: self.param.into(),
            values: self.values.clone(),
            grid: self.grid.clone(),
            methods: self.methods.iter().map(|&m| m.into()).collect(),
            segmentation: self.segmentation.map(Into::into),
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
