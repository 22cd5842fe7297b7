//! Motion segmentation (SPEC §4, paper §4): splits an egocentric video into station *visits*
//! and the *transitions* (walking) between them, from the zoom of the optical flow.
//!
//! Per frame pair: grey frames downscaled to 320 wide, a 10 × 5 grid, corners per cell
//! tracked with pyramidal Lucas–Kanade ([`egomap_opencv::lk`]), per-cell mean displacement,
//! the closed-form least-squares zoom β* over the cells that tracked ([`zoom`]), smoothing
//! to β̂ with the 25 fps time constant kept at any rate, the threshold β̂ > 1.008, and the
//! minimum-duration clean-up (visits ≥ 10 s, transitions ≥ 3 s, [`cleanup`]). Every
//! parameter is in [`MotionParams`] with its source.
//!
//! Segments are released online, as soon as they can no longer change, with a bounded lag
//! ([`online`], [`MotionSegmenter::take_segments`]); the batch result is the same.
//!
//! Segments go to and from the annotation CSV ([`annotation`]), so ground truth can
//! replace this stage ("manual segmentation"). [`plot`] draws β* and β̂ for tuning,
//! [`metrics`] scores a segmentation against ground truth.
//!
//! ```no_run
//! use egomap_motion::{GreyFrame, MotionParams, MotionSegmenter};
//! let (w, h) = (640u32, 360u32);
//! let frames: Vec<Vec<u8>> = vec![vec![0; (w * h) as usize]; 3];
//! let mut seg = MotionSegmenter::new(MotionParams::default(), 25.0)?;
//! for (i, pixels) in frames.iter().enumerate() {
//!     let out = seg.push(GreyFrame {
//!         data: pixels,
//!         width: w,
//!         height: h,
//!         frame_index: i as u64,
//!         timestamp: i as f64 / 25.0,
//!     })?;
//!     println!("{} β*={:.4} β̂={:.4} {:?}", out.frame_index, out.beta_star, out.beta_hat, out.raw_label);
//!     for s in seg.take_segments() {
//!         println!("final: {:?} {}..={}", s.kind, s.start_frame, s.end_frame);
//!     }
//! }
//! let summary = seg.finish();
//! println!("{} more segments, {} fallback frames", summary.segments.len(), summary.fallback_frames);
//! # Ok::<(), egomap_motion::Error>(())
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

pub mod annotation;
pub mod cleanup;
mod error;
pub mod metrics;
pub mod online;
mod params;
pub mod plot;
mod segmenter;
pub mod video;
pub mod zoom;

pub use error::{Error, Result};
pub use params::{Boundaries, MotionParams};
pub use segmenter::{
    gate, processing_size, segment_curve, segments_from_betas, smooth_causal, smooth_zero_phase,
    GreyFrame, MotionSegmenter,
};
