//! The `egomap` binary: parses flags and hands over to [`cli::run`].
#![deny(missing_docs)]

mod cli;
mod cmd_calibrate;
mod cmd_demo;
mod cmd_eval;
mod cmd_map;
mod cmd_quantise;
mod cmd_report;
mod cmd_resources;
mod cmd_run;
mod cmd_segment;
mod cmd_sweep;
mod cmd_vocab;
mod inspect;
mod mapargs;
mod options;
#[cfg(test)]
mod report_tests;
mod soak;
#[cfg(test)]
mod tests;

use std::process::ExitCode;

fn main() -> ExitCode {
    default_sigpipe();
    let res = cli::run();
    // A command a signal stopped reports it in its status (130 SIGINT, 143 SIGTERM), after
    // saving what it could, whether it then returned normally or with an error.
    let stopped = egomap_pipeline::interrupt::exit_status();
    match res {
        Ok(code) => stopped.map_or(code, ExitCode::from),
        Err(err) => {
            eprintln!("egomap: error: {}", error_report(&err));
            ExitCode::from(stopped.unwrap_or(1))
        }
    }
}

/// The error and its causes, outermost first, joined by ": ". A cause whose text the message
/// before it already quotes is left out: the library errors name their file and include
/// the operating system's reason in their own text, so `{:#}` printed that reason twice.
fn error_report(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

/// A closed pipe (`egomap vocab info FILE | head`) ends the process quietly, as it does for
/// other command-line tools. Rust starts programs with SIGPIPE ignored, so a write to a
/// closed pipe fails with EPIPE instead and `println!` panics on it.
#[cfg(unix)]
fn default_sigpipe() {
    // SAFETY: called first thing in `main`, before any other thread exists, with a valid
    // signal number and disposition; nothing else in the program installs a SIGPIPE handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn default_sigpipe() {}
