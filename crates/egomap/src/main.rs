//! The `egomap` binary: parses flags and hands over to [`cli::run`].
#![deny(missing_docs)]

mod atomic;
mod cli;
mod cmd_calibrate;
mod cmd_demo;
mod cmd_eval;
mod cmd_map;
mod cmd_quantise;
mod cmd_segment;
mod cmd_sweep;
mod cmd_vocab;
mod faults;
mod figures;
mod files;
mod inspect;
mod interrupt;
mod mapargs;
mod outputs;
mod pipeline;
mod progress;
mod report;
mod soak;
mod stages;
#[cfg(test)]
mod tests;

use std::process::ExitCode;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(err) => {
            eprintln!("egomap: error: {err:#}");
            ExitCode::from(1)
        }
    }
}
