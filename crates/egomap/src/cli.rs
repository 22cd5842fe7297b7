//! Command-line flags and dispatch.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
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
  report       a run's output folder -> report.html: what the map learnt, with keyframes
  resources    threads and peak memory of each command, for a workflow's job requests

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
    Quantise(crate::cmd_quantise::QuantiseCmd),
    /// Split a video into visits and transitions from Lucas-Kanade zoom.
    Segment(crate::cmd_segment::SegmentCmd),
    /// Learn (or continue) a map from quantised frames and segments.
    Map(crate::cmd_map::MapCmd),
    /// Estimate the detector model's rates from quantised frames (no ground truth needed).
    Calibrate(crate::cmd_calibrate::CalibrateCmd),
    /// Evaluate visit assignments against ground truth (AMI and companions).
    Eval(crate::cmd_eval::EvalCmd),
    /// The paper's Fig. 3 experiment: AMI against station count over a parameter sweep.
    Sweep(crate::cmd_sweep::SweepCmd),
    /// Run the whole pipeline on one or more videos.
    Run(crate::cmd_run::RunCmd),
    /// Write report.html for a run's output folder: stations with keyframes, the map graph,
    /// timelines and the evaluation.
    Report(crate::cmd_report::ReportCmd),
    /// Run the pipeline on the embedded default: a synthetic video from real photos.
    Demo(crate::cmd_demo::DemoCmd),
    /// Render synthetic first-person video with exact ground truth from real photos.
    Synth(egomap_synth::cli::SynthArgs),
    /// Soak test: hours of in-memory synthetic video through the pipeline (flat memory, no
    /// lost frames).
    #[command(hide = true)]
    Soak(crate::soak::SoakCmd),
    /// Threads and peak memory each command needs for a frame size, vocabulary and map
    /// size, for a workflow's job requests.
    Resources(crate::cmd_resources::ResourcesCmd),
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
        Command::Quantise(cmd) => crate::cmd_quantise::run(&cmd)?,
        Command::Segment(cmd) => crate::cmd_segment::run(&cmd)?,
        Command::Soak(cmd) => crate::soak::run(&cmd)?,
        Command::Run(cmd) => {
            let s = crate::cmd_run::run(&cmd)?;
            if cmd.log_json {
                return Ok(if s.interrupted {
                    ExitCode::from(egomap_pipeline::interrupt::exit_status().unwrap_or(130))
                } else {
                    ExitCode::SUCCESS
                });
            }
            println!(
                "{} frames ({:.1} min of video) in {:.1} s; {} visits, {} stations; outputs in {}",
                s.frames,
                s.video_seconds / 60.0,
                s.wall_seconds,
                s.visits,
                s.stations,
                s.output.display()
            );
            if let Some(a) = s.ami {
                println!(
                    "AMI {a:.3} against {} true stations",
                    s.true_stations.unwrap_or(0)
                );
            }
            if s.interrupted {
                return Ok(ExitCode::from(
                    egomap_pipeline::interrupt::exit_status().unwrap_or(130),
                ));
            }
        }
        Command::Demo(cmd) => crate::cmd_demo::run(&cmd)?,
        Command::Report(cmd) => crate::cmd_report::run(&cmd)?,
        Command::Synth(args) => {
            for r in egomap_synth::cli::run(&args)? {
                println!(
                    "wrote {} ({} frames, {})",
                    r.video.display(),
                    r.frames,
                    r.codec
                );
            }
        }
        Command::Map(cmd) => crate::cmd_map::run(&cmd)?,
        Command::Eval(cmd) => crate::cmd_eval::run(&cmd)?,
        Command::Calibrate(cmd) => crate::cmd_calibrate::run(&cmd)?,
        Command::Resources(cmd) => crate::cmd_resources::run(&cmd)?,
        Command::Sweep(cmd) => crate::cmd_sweep::run(&cmd)?,
        Command::Vocab(VocabCommand::Info { file }) => crate::inspect::inspect(&file)?,
    }
    Ok(ExitCode::SUCCESS)
}
