//! OpenCV adapter: everything egomap borrows from OpenCV sits here, at the edge, so that the
//! maths crates (SURF, k-means, the map, AMI) build and test without it.
//!
//! - [`reader`]: video files and image-sequence folders to grey frames, decoded on a thread
//!   of their own ahead of the consumer.
//! - [`writer`]: video encoding (H.264/MP4 where FFmpeg's encoder exists, else MJPEG/AVI),
//!   used by the synthetic generator.
//! - [`images`]: still-image decoding to grey, for vocabulary training.
//! - [`lk`]: corner detection and pyramidal Lucas-Kanade tracking, for motion segmentation.
//! - [`sift`]: OpenCV's SIFT, the alternative descriptor.
//! - [`thumbnail`]: small JPEG thumbnails of frames, for the keyframes of a report.
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod error;
pub mod images;
pub mod lk;
pub mod reader;
pub mod sift;
pub mod thumbnail;
pub mod writer;

pub use error::{Error, Result};
