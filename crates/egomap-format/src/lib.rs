//! The intermediate types every egomap stage exchanges, and the file format that carries
//! them between stand-alone stage commands.
//!
//! The same types travel through channels inside the driver and through files between
//! `egomap quantise`, `egomap segment`, `egomap map` and friends. Every file starts with a
//! header (magic bytes, [`FileKind`], format version, producing crate, [`Dims`]); per-frame
//! records are streamed one checksummed block at a time, so a reader never holds the whole
//! file; writes are atomic (temporary file, fsync, rename).
//!
//! ```
//! use egomap_format::{Dims, FileKind, FrameObservation, SourceInfo, StreamReader, StreamWriter};
//! # fn main() -> egomap_format::Result<()> {
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("frames.egq");
//! let dims = Dims { descriptor_len: 128, vocab_size: 1000, vocab_fingerprint: 0 };
//! let mut w = StreamWriter::create(&path, FileKind::Frames, egomap_format::producer!(), dims,
//!                                  &SourceInfo::default())?;
//! w.write(&FrameObservation { frame_index: 0, timestamp: 0.0, words: vec![3, 17],
//!                             counts: None, features: 2 })?;
//! w.finish(&())?;
//!
//! let mut r = StreamReader::<FrameObservation>::open(&path, FileKind::Frames)?;
//! r.expect_dims(&dims)?;
//! let first = r.next_record()?.unwrap();
//! assert_eq!(first.words, vec![3, 17]);
//! assert!(r.next_record()?.is_none());
//! # Ok(()) }
//! ```
#![deny(missing_docs)]
#![cfg_attr(not(test), warn(clippy::unwrap_used))]

pub mod annotation;
mod container;
mod error;
mod names;
mod number;
mod safety;
mod types;

pub use container::{
    read_object, read_stream, write_object, Dims, EndStatus, FileKind, Header, StreamReader,
    StreamWriter, Trailer, FORMAT_VERSION, MAGIC,
};
pub use error::{Error, Result};
pub use names::natural_cmp;
pub use number::decimal;
pub use safety::{clean_stale_temps, partial_path, write_atomic, AtomicFile, PathPlan};
pub use types::{
    DescriptorKind, FrameObservation, MotionFrame, MotionSummary, Segment, SegmentKind,
    SkippedImage, SourceInfo, SurfDetector, SurfLayout, SurfOrientation, TrainingStats, Vocabulary,
};
