//! The generator's one error type.
use std::path::PathBuf;

/// Errors from the synthetic generator. Every variant that concerns a file names it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The OpenCV adapter (video encoding) failed.
    #[error(transparent)]
    Adapter(#[from] egomap_opencv::Error),
    /// A direct OpenCV call (photo decoding, resizing) failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// I/O on a path failed.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The format crate refused a file: an atomic write failed, or an annotation CSV is
    /// malformed.
    #[error(transparent)]
    Format(#[from] egomap_format::Error),
    /// A world description could not be read or written as JSON.
    #[error("{path}: {source}")]
    Json {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
    /// A photograph the world uses is missing or cannot be decoded.
    #[error("{path}: {reason} (run tools/scripts/fetch-data.sh to fetch the photos)")]
    Photo {
        /// The photo's full path.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// No standard world has this name.
    #[error("unknown world preset {0:?} (known: easy-N and hard-N for N = 3..=15, e.g. easy-5, hard-8, hard-15)")]
    UnknownPreset(String),
    /// A world description is inconsistent.
    #[error("invalid world: {0}")]
    InvalidWorld(String),
    /// Render parameters are out of range.
    #[error("invalid render parameters: {0}")]
    InvalidParams(String),
}

/// Result with the generator's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
