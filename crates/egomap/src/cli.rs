//! Command-line flags and dispatch.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};
use clap::{Parser, Subcommand};

const ABOUT: &str = "Unsupervised, online, hierarchical semantic mapping from first-person video \
(Suveges & McKenna, EgoMap).";

const LONG_ABOUT: &str = "\
Unsupervised, online, hierarchical semantic mapping from first-person video
(Suveges & McKenna, \"EgoMap: Hierarchical First-Person Semantic Mapping\").

From hours of head-mounted video, egomap learns a map of the stations where you stay (desk,
kitchen, meeting room) and, inside each, a graph of views; it localises you as it goes and
keeps the map across videos.

The pipeline, one subcommand per stage; each reads and writes intermediate files:

  vocab train  image folders    -> vocab.egv     SURF descriptors, k-means visual words
  quantise     video + vocab    -> frames.egq    per frame: the set of visual words present
  segment      video            -> segments.egs  Lucas-Kanade zoom: visits vs transitions
  map          frames+segments  -> map.egm       stations, view graphs, per-frame localisation
  eval         assignments + ground truth        AMI and companions, contingency table
  sweep        frames + segments + ground truth  the paper's Fig. 3 experiment

`egomap run` does all of it in one pass over each video, stages connected by channels.
`egomap demo` runs the whole thing on a synthetic first-person video rendered from real
photographs, with exact ground truth. `egomap inspect FILE` shows any intermediate file.";

/// The egomap command line.
#[derive(Debug, Parser)]
#[command(name = "egomap", version, about = ABOUT, long_about = LONG_ABOUT)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Train or show a visual vocabulary (SURF + k-means).
    #[command(subcommand)]
    Vocab(VocabCommand),
    /// Turn a video into per-frame bags of visual words.
    Quantise {
        /// The video file or image-sequence folder.
        video: PathBuf,
        /// The vocabulary file.
        #[arg(long)]
        vocab: PathBuf,
        /// Output file (.egq).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Split a video into visits and transitions from Lucas-Kanade zoom.
    Segment {
        /// The video file or image-sequence folder.
        video: PathBuf,
        /// Output file (.egs).
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Learn (or continue) a map from quantised frames and segments.
    Map(crate::cmd_map::MapCmd),
    /// Evaluate visit assignments against ground truth (AMI and companions).
    Eval(crate::cmd_eval::EvalCmd),
    /// The paper's Fig. 3 experiment: AMI against station count over a parameter sweep.
    Sweep(crate::cmd_sweep::SweepCmd),
    /// Run the whole pipeline on one or more videos.
    Run {
        /// Videos, in order; they continue one map.
        videos: Vec<PathBuf>,
        /// Output folder.
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Run the pipeline on the embedded default: a synthetic video from real photos.
    Demo,
    /// Show an intermediate file's header and a summary of its contents.
    Inspect {
        /// Any egomap intermediate file.
        file: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum VocabCommand {
    /// Train a vocabulary from image folders.
    Train(crate::cmd_vocab::TrainCmd),
    /// Show a vocabulary's training statistics.
    Info {
        /// The vocabulary file.
        file: PathBuf,
    },
}

/// Parse the command line and run it.
pub fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        Command::Inspect { file } => crate::inspect::inspect(&file)?,
        Command::Vocab(VocabCommand::Train(cmd)) => {
            crate::cmd_vocab::run(&cmd)?;
        }
        Command::Map(cmd) => crate::cmd_map::run(&cmd)?,
        Command::Eval(cmd) => crate::cmd_eval::run(&cmd)?,
        Command::Sweep(cmd) => crate::cmd_sweep::run(&cmd)?,
        Command::Vocab(VocabCommand::Info { file }) => crate::inspect::inspect(&file)?,
        other => bail!(
            "`{}` is not implemented yet in this build (see the issue tracker)",
            name_of(&other)
        ),
    }
    Ok(ExitCode::SUCCESS)
}

fn name_of(c: &Command) -> &'static str {
    match c {
        Command::Vocab(_) => "vocab train",
        Command::Quantise { .. } => "quantise",
        Command::Segment { .. } => "segment",
        Command::Map(_) => "map",
        Command::Eval(_) => "eval",
        Command::Sweep(_) => "sweep",
        Command::Run { .. } => "run",
        Command::Demo => "demo",
        Command::Inspect { .. } => "inspect",
    }
}
