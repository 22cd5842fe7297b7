//! The `egomap` binary: parses flags and hands over to [`cli::run`].
#![deny(missing_docs)]

mod cli;
mod inspect;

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
