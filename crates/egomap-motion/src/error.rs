//! The crate's one error type.
use std::path::PathBuf;

/// Errors from motion segmentation. Variants about a file name it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The OpenCV adapter failed (tracking, resizing, decoding).
    #[error(transparent)]
    OpenCv(#[from] egomap_opencv::Error),
    /// A parameter is out of range.
    #[error("invalid motion parameters: {0}")]
    InvalidParams(String),
    /// A frame came with an index not after the previous frame's.
    #[error("frame index {got} does not follow {previous}")]
    FrameOrder {
        /// The previous frame's index.
        previous: u64,
        /// The offending index.
        got: u64,
    },
    /// A frame buffer does not match its stated size.
    #[error("frame {frame_index}: buffer of {len} bytes for {width}x{height}")]
    FrameBuffer {
        /// The frame concerned.
        frame_index: u64,
        /// Stated width.
        width: u32,
        /// Stated height.
        height: u32,
        /// Actual buffer length.
        len: usize,
    },
    /// I/O on a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An annotation CSV is malformed.
    #[error("{path}: line {line}: {reason}")]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number (1 is the header).
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// A motion file could not be written or read.
    #[error(transparent)]
    Format(#[from] egomap_format::Error),
    /// A video or folder with fewer than two frames: there is no frame pair to measure.
    #[error("{path}: {frames} frame(s) decoded; motion needs at least two")]
    TooShort {
        /// The source.
        path: PathBuf,
        /// Frames decoded.
        frames: u64,
    },
    /// Drawing a plot failed.
    #[error("{path}: plot: {reason}")]
    Plot {
        /// The output file.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
