//! The report crate's one error type.
use std::path::PathBuf;

/// Errors from keyframe selection and report building. Every variant that concerns a file
/// names it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The map refused a query (an unknown station, words outside the vocabulary).
    #[error(transparent)]
    Map(#[from] egomap_map::Error),
    /// Evaluation against the ground truth failed.
    #[error(transparent)]
    Eval(#[from] egomap_eval::Error),
    /// An intermediate file could not be read.
    #[error(transparent)]
    Format(#[from] egomap_format::Error),
    /// I/O on a path failed.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A JSON file could not be read or written.
    #[error("{path}: {source}")]
    Json {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: serde_json::Error,
    },
    /// A CSV file could not be read.
    #[error("{path}: {source}")]
    Csv {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        source: csv::Error,
    },
    /// A file holds something other than what it should.
    #[error("{path}: {reason}")]
    Invalid {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
}

impl Error {
    pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
        move |source| Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Result with the report crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
