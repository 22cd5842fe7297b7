//! The crate's error: each dependency's error as it is, a message, or a message giving the
//! context of an underlying error. Its `Display` and `source` chain read exactly as the
//! command line prints them (outermost first, joined by ": ").

use std::fmt;

/// Everything that can go wrong in a sweep.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The shared files and outputs (frames, segments, vocabulary, model parameters).
    #[error(transparent)]
    Pipeline(Box<egomap_pipeline::Error>),
    /// An egomap file or a path check.
    #[error(transparent)]
    Format(#[from] egomap_format::Error),
    /// The map model.
    #[error(transparent)]
    Map(#[from] egomap_map::Error),
    /// Evaluation, the k-means baseline and the figures.
    #[error(transparent)]
    Eval(#[from] egomap_eval::Error),
    /// The worker threads could not be started.
    #[error(transparent)]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// A value of a range that is not a number.
    #[error(transparent)]
    Number(#[from] std::num::ParseFloatError),
    /// A count of a range that is not a whole number.
    #[error(transparent)]
    Count(#[from] std::num::ParseIntError),
    /// A failure described by its message alone.
    #[error("{0}")]
    Message(String),
    /// What was being done when `source` happened.
    #[error("{what}")]
    Context {
        /// What was being done.
        what: String,
        /// Why it failed.
        #[source]
        source: Box<Error>,
    },
}

impl From<egomap_pipeline::Error> for Error {
    fn from(e: egomap_pipeline::Error) -> Self {
        Error::Pipeline(Box::new(e))
    }
}

/// The crate's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Context for a failure: what was being done when it happened.
pub(crate) trait Context<T> {
    /// Wrap the error in `what`.
    fn context(self, what: impl fmt::Display) -> Result<T>;
    /// Wrap the error in the message `f` makes, made only on failure.
    fn with_context<D: fmt::Display, F: FnOnce() -> D>(self, f: F) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, what: impl fmt::Display) -> Result<T> {
        self.map_err(|e| Error::Context {
            what: what.to_string(),
            source: Box::new(e.into()),
        })
    }

    fn with_context<D: fmt::Display, F: FnOnce() -> D>(self, f: F) -> Result<T> {
        self.map_err(|e| Error::Context {
            what: f().to_string(),
            source: Box::new(e.into()),
        })
    }
}

/// Return an [`Error::Message`] made by `format!`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::Error::Message(format!($($arg)*)))
    };
}

/// Return an [`Error::Message`] made by `format!` unless `cond` holds.
macro_rules! ensure {
    ($cond:expr, $($arg:tt)*) => {
        if !$cond {
            $crate::error::bail!($($arg)*);
        }
    };
}

pub(crate) use {bail, ensure};
