//! What the map learnt, for people: keyframes chosen by the model while it maps, and one
//! self-contained HTML report of a run (station gallery, map graph, timelines, evaluation).
//!
//! The crate works on the map, the run's CSVs and JPEG bytes; it decodes and encodes no
//! pixels itself (the binary makes thumbnails through `egomap-opencv`).
//!
//! ```
//! use egomap_map::{Map, MapParams};
//! use egomap_report::{render, ReportInputs};
//!
//! # fn main() -> egomap_report::Result<()> {
//! let map = Map::from_marginals(vec![0.1; 50], 0, MapParams::default())?;
//! let html = render(&map, &ReportInputs::default(), "An empty map")?;
//! assert!(html.starts_with("<!DOCTYPE html>") && html.contains("0 stations"));
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod error;
mod html;
mod inputs;
pub mod keyframes;

pub use error::{Error, Result};
pub use html::{render, station_colour};
pub use inputs::{evaluate, read_visits, Evaluation, MotionCurve, ReportInputs, Truth, VisitLine};
pub use keyframes::{Candidate, Keyframe, KeyframeBounds, KeyframeIndex, KeyframePool, Role};

/// The report's file name in a run's output folder.
pub const REPORT_FILE: &str = "report.html";
