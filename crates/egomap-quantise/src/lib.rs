//! Quantisation (SPEC §2–3): frames to binary bags of visual words, the observation stream
//! z_t that the map consumes.
//!
//! Per processed frame: descriptors of the vocabulary's kind (128-d extended SURF by
//! default, or OpenCV SIFT) are extracted, each is assigned to its exact nearest word
//! (`egomap_vocab::NearestIndex`: GEMM-shaped, f32, equal to the brute-force argmin with the
//! lowest index winning ties), and the frame's observation is the sorted set of words present
//! ([`egomap_format::FrameObservation`], optionally with counts).
//!
//! - [`Quantiser`]: one frame at a time ([`Quantiser::quantise_frame`]), for callers that
//!   decode themselves (the in-memory pipeline, the synthetic generator).
//! - [`QuantiseRun`] / [`quantise_video`]: a whole video or image folder, decoded on its own
//!   thread ([`egomap_opencv::reader`]) and quantised several frames at a time, each
//!   observation handed to a sink in frame order. A failure part-way (a truncated video, a
//!   full disk in the sink) is a [`RunFailure`] that carries the [`RunReport`] so far: every
//!   observation before it has already reached the sink.
//!
//! ```no_run
//! use egomap_opencv::reader::{ReaderParams, Stride};
//! use egomap_quantise::{quantise_video, QuantiseParams};
//! # fn run(vocab: &egomap_format::Vocabulary) -> Result<(), Box<dyn std::error::Error>> {
//! let params = QuantiseParams {
//!     reader: ReaderParams { stride: Stride::TargetFps(5.0), ..ReaderParams::default() },
//!     ..QuantiseParams::default()
//! };
//! let mut observations = Vec::new();
//! let report = quantise_video("data/video/bikes.mp4", vocab, &params, |obs| {
//!     observations.push(obs);
//!     Ok::<(), std::io::Error>(())
//! })?;
//! println!("{} frames at {:.1} fps", report.frames_processed, report.fps());
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod error;
mod quantiser;
mod run;

pub use error::{Error, Result};
pub use quantiser::{words_and_counts, QuantiseParams, Quantiser};
pub use run::{quantise_video, QuantiseRun, RunFailure, RunReport, SkippedFrame};
