//! `egomap-synth`: render synthetic first-person videos with exact ground truth.
use std::process::ExitCode;

use clap::Parser;
use egomap_synth::cli::{run, SynthArgs};

#[derive(Parser)]
#[command(
    name = "egomap-synth",
    version,
    about = "Synthetic first-person video with exact ground truth, rendered from real photographs"
)]
struct Cli {
    #[command(flatten)]
    args: SynthArgs,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli.args) {
        Ok(reports) => {
            for r in &reports {
                println!(
                    "{}: {} frames, codec {}, {:.1} s ({:.0} frames/s); ground truth {}",
                    r.video.display(),
                    r.frames,
                    r.codec,
                    r.seconds,
                    r.fps(),
                    r.annotation.display()
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            let e = anyhow::Error::new(e);
            eprintln!("egomap-synth: {e:#}");
            ExitCode::FAILURE
        }
    }
}
