//! The egomap pipeline as a library: `egomap run`'s stage graph over bounded channels, its
//! checkpoints and resume, vocabulary training from image folders, and the files, outputs,
//! naming and progress reporting that every command shares, so that the binary only parses
//! flags and prints.
#![deny(missing_docs)]

pub mod atomic;
pub mod error;
pub mod faults;
pub mod figures;
pub mod files;
pub mod interrupt;
pub mod manifest;
pub mod mapping;
pub mod model;
pub mod naming;
pub mod outputs;
pub mod page;
pub mod progress;
pub mod report;
pub mod resources;
pub mod run;
pub mod segmenting;
pub mod soak;
pub mod stages;
pub mod training;

pub use error::{chain_text, Error, Result};
pub use model::{ModelParams, ThresholdKind};

/// The producer the files of every command name in their header: the `egomap` tool and its
/// version (the workspace's), whichever crate writes them.
pub const PRODUCER: &str = concat!("egomap ", env!("CARGO_PKG_VERSION"));
