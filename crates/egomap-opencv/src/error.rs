//! The adapter's one error type.
use std::path::PathBuf;

/// Errors from the OpenCV adapter. Every variant that concerns a file names it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An OpenCV call failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// I/O on a path failed.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file could not be opened or decoded as what it should be.
    #[error("{path}: {reason}")]
    Decode {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A frame buffer does not match its stated size, or the size is unusable.
    #[error("frame {width}x{height}: {reason}")]
    FrameSize {
        /// Stated width, pixels.
        width: u32,
        /// Stated height, pixels.
        height: u32,
        /// What is wrong.
        reason: String,
    },
    /// A video file could not be encoded or written.
    #[error("{path}: {reason}")]
    Encode {
        /// The file concerned.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A parameter struct failed validation.
    #[error("invalid parameters: {0}")]
    InvalidParams(String),
    /// A video's decoder failed part-way: the stream ends after this item.
    #[error("{path}: decoder failed at frame {frame}: {reason}")]
    DecoderFailed {
        /// The video file.
        path: PathBuf,
        /// Index, in that file, of the first frame that could not be decoded.
        frame: u64,
        /// What went wrong.
        reason: String,
    },
    /// One image of an image-sequence folder could not be decoded; the stream goes on.
    #[error("{path}: frame {index} skipped: {reason}")]
    FrameSkipped {
        /// The image file.
        path: PathBuf,
        /// Its frame index in the sequence.
        index: u64,
        /// Why it was skipped.
        reason: String,
    },
    /// A chapter of a recording opened with
    /// [`FrameReader::open_chapters`](crate::reader::FrameReader::open_chapters) could not
    /// be decoded to its end; the stream goes on with the next chapter.
    #[error("{path}: decoder failed at frame {frame}: {reason}; going on with the next chapter")]
    ChapterCut {
        /// The chapter's file.
        path: PathBuf,
        /// Index, in that file, of the first frame that could not be decoded.
        frame: u64,
        /// What went wrong.
        reason: String,
    },
}

impl Error {
    /// True for an error after which a frame stream goes on ([`Error::FrameSkipped`],
    /// [`Error::ChapterCut`]); every other error ends it.
    pub fn is_recoverable(&self) -> bool {
        matches!(self, Error::FrameSkipped { .. } | Error::ChapterCut { .. })
    }
}

/// Result with the adapter's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
