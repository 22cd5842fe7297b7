//! The crate's error: each dependency's error as it is, a message, or a message giving the
//! context of an underlying error. Its `Display` and `source` chain read exactly as the
//! command line prints them (outermost first, joined by ": ").

use std::fmt;

use crate::faults::StageError;

/// Everything that can go wrong in the pipeline and the files it shares.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading or writing a file, or another operating-system failure.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// An egomap file (header, object, stream) or a path check.
    #[error(transparent)]
    Format(#[from] egomap_format::Error),
    /// The map model.
    #[error(transparent)]
    Map(#[from] egomap_map::Error),
    /// Motion segmentation.
    #[error(transparent)]
    Motion(#[from] egomap_motion::Error),
    /// Feature extraction.
    #[error(transparent)]
    Features(#[from] egomap_features::Error),
    /// Vocabulary training.
    #[error(transparent)]
    Vocab(#[from] egomap_vocab::Error),
    /// Quantisation to bags of words.
    #[error(transparent)]
    Quantise(#[from] egomap_quantise::Error),
    /// Video decoding.
    #[error(transparent)]
    Video(#[from] egomap_opencv::Error),
    /// Evaluation against ground truth (boxed, as the largest of the errors held here).
    #[error(transparent)]
    Eval(Box<egomap_eval::Error>),
    /// The HTML report and its keyframes (boxed, as the evaluation's).
    #[error(transparent)]
    Report(Box<egomap_report::Error>),
    /// JSON (the run state, summaries).
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// Worker threads could not be started.
    #[error(transparent)]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// A value given as text that is not a number.
    #[error(transparent)]
    Number(#[from] std::num::ParseFloatError),
    /// A count given as text that is not a whole number.
    #[error(transparent)]
    Count(#[from] std::num::ParseIntError),
    /// A stage of the pipeline failed.
    #[error(transparent)]
    Stage(#[from] StageError),
    /// Any other error, as it is.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
    /// A failure described by its message alone.
    #[error("{0}")]
    Message(String),
    /// What was being done (naming the file) when `source` happened.
    #[error("{what}")]
    Context {
        /// What was being done.
        what: String,
        /// Why it failed.
        #[source]
        source: Box<Error>,
    },
}

impl From<egomap_eval::Error> for Error {
    fn from(e: egomap_eval::Error) -> Self {
        Error::Eval(Box::new(e))
    }
}

impl From<egomap_report::Error> for Error {
    fn from(e: egomap_report::Error) -> Self {
        Error::Report(Box::new(e))
    }
}

/// The crate's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An error of `message` alone.
    pub fn msg(message: impl fmt::Display) -> Self {
        Error::Message(message.to_string())
    }

    /// This error as the cause of `what`.
    pub fn context(self, what: impl fmt::Display) -> Self {
        Error::Context {
            what: what.to_string(),
            source: Box::new(self),
        }
    }
}

/// The whole chain of `err`, outermost first, joined by ": " (the text scripts and the
/// log show for an error).
pub fn chain_text(err: &(dyn std::error::Error + 'static)) -> String {
    let mut out = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        out.push_str(": ");
        out.push_str(&c.to_string());
        cause = c.source();
    }
    out
}

/// Context for a failure: what was being done when it happened.
pub trait Context<T> {
    /// Wrap the error (or a `None`) in `what`.
    fn context(self, what: impl fmt::Display) -> Result<T>;
    /// Wrap the error (or a `None`) in the message `f` makes, made only on failure.
    fn with_context<D: fmt::Display, F: FnOnce() -> D>(self, f: F) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, what: impl fmt::Display) -> Result<T> {
        self.map_err(|e| e.into().context(what))
    }

    fn with_context<D: fmt::Display, F: FnOnce() -> D>(self, f: F) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, what: impl fmt::Display) -> Result<T> {
        self.ok_or_else(|| Error::msg(what))
    }

    fn with_context<D: fmt::Display, F: FnOnce() -> D>(self, f: F) -> Result<T> {
        self.ok_or_else(|| Error::msg(f()))
    }
}

/// Return an [`Error::Message`] made by `format!`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::Error::Message(format!($($arg)*)))
    };
}

/// An [`Error::Message`] made by `format!`.
macro_rules! err {
    ($($arg:tt)*) => {
        $crate::error::Error::Message(format!($($arg)*))
    };
}

pub(crate) use {bail, err};
