//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in evaluation, CSV input/output and figure rendering.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be opened, created or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Writing a file through the format crate's atomic writer failed (the message names
    /// the file).
    #[error("{source}")]
    Format {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: egomap_format::Error,
    },
    /// A CSV file could not be parsed or written (bad header, bad field, ...).
    #[error("{}: {source}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// The underlying error (it carries the line number where known).
        #[source]
        source: csv::Error,
    },
    /// A CSV row parsed but its content is invalid (unknown kind, start after end, a
    /// transition with a station, overlapping segments, ...).
    #[error("{}: line {line}: {message}", path.display())]
    InvalidRow {
        /// The file.
        path: PathBuf,
        /// 1-based line number in the file (the header is line 1).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// Two labelings that must describe the same samples have different lengths.
    #[error("labelings differ in length: {left} vs {right}")]
    LengthMismatch {
        /// Length of the first labeling.
        left: usize,
        /// Length of the second labeling.
        right: usize,
    },
    /// A ground-truth visit segment has no station label.
    #[error(
        "ground-truth visit #{index} (frames {start_frame}..={end_frame}) has no station label"
    )]
    MissingLabel {
        /// Index of the segment in the ground-truth list.
        index: usize,
        /// Its first frame.
        start_frame: u64,
        /// Its last frame.
        end_frame: u64,
    },
    /// No predicted visit overlaps any ground-truth visit: there is nothing to score.
    #[error(
        "no predicted visit overlaps a ground-truth visit ({predicted} predicted, {ground_truth} ground-truth visits): nothing to score"
    )]
    NoOverlap {
        /// Number of predicted visits.
        predicted: usize,
        /// Number of ground-truth visits.
        ground_truth: usize,
    },
    /// A parameter or input is out of range.
    #[error("invalid {name}: {message}")]
    Invalid {
        /// The parameter or input.
        name: &'static str,
        /// Why it is invalid.
        message: String,
    },
    /// The font that PNG text needs could not be loaded.
    #[error(
        "cannot load font {}: {reason} (install Debian's fonts-dejavu-core, or set EGOMAP_FONT to a .ttf file)",
        path.display()
    )]
    Font {
        /// The font file tried.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// Drawing a figure failed.
    #[error("rendering {}: {source}", path.display())]
    Plot {
        /// The figure file.
        path: PathBuf,
        /// The plotting library's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
