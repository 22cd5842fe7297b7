//! Synthetic first-person video with exact ground truth, rendered from real photographs.
//!
//! No labelled egocentric dataset is reachable here (SPEC §7), so this crate makes one. A
//! [`World`] is a set of stations, each a wide panorama composed from real photos with a
//! few habitual *views* (head directions), a habitual Markov route between them, corridors
//! textured with other photos, and lighting. A video ("morning") of the world is planned
//! from its seed: visits with head motion (fixations on views, saccade-like pans, jitter,
//! occasional tilt and roll), transitions as forward walking (expansion about a focus near
//! the image centre, with bob and sway), exposure and white-balance changes, motion blur,
//! sensor noise, optional occluding hands, and compression by a real codec when written.
//! The plan is the ground truth: the annotation CSV of SPEC §6 and per-frame view labels.
//!
//! ```no_run
//! use egomap_synth::{render_video, FrameSource, RenderParams, World};
//! # fn main() -> egomap_synth::Result<()> {
//! let world = World::preset("hard-8", 1)?;
//! let params = RenderParams { minutes: 1.0, ..RenderParams::default() };
//! // A file: video_0.mp4 (or .avi), video_0.gt.csv, video_0.views.csv.
//! let report = render_video(&world, &params, "out")?;
//! println!("{} frames with {}", report.frames, report.codec);
//! // Or in memory, for long runs without disk.
//! for frame in FrameSource::new(&world, &params)?.take(10) {
//!     let frame = frame?;
//!     println!("{} {:?}", frame.index, frame.truth.kind);
//! }
//! # Ok(()) }
//! ```
//!
//! Standard worlds: `easy-N` and `hard-N` for N = 3..=15 ([`STANDARD_PRESETS`] lists the
//! ones the docs use). See `docs/synthetic-data.md` for what is simulated and what is not.
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]
// `!(x > 0.0)` is deliberate in validation: it rejects NaN, which `x <= 0.0` lets through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops over channels and matrix rows read more plainly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

pub mod cli;
mod error;
mod image;
mod output;
mod plan;
mod presets;
mod render;
mod rng;
mod source;
mod texture;
mod world;

pub use egomap_opencv::writer::Codec;
pub use error::{Error, Result};
pub use image::{default_data_dir, Image};
pub use output::{
    annotation_csv, cache_root, cached_video, ground_truth, read_annotation_csv, render_video,
    render_videos, video_stem, views_csv, GroundTruth, VideoReport, ANNOTATION_HEADER,
    VIEWS_HEADER,
};
pub use plan::{sample_route, FrameTruth};
pub use presets::STANDARD_PRESETS;
pub use render::{Assets, RenderParams};
pub use source::{Frame, FrameSource};
pub use world::{
    Aliasing, Behaviour, Camera, Habit, Lighting, Patch, PhotoCrop, Piece, Station, View, World,
    WorldKind, WORLD_VERSION,
};
