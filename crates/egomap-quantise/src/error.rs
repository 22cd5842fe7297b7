//! The crate's one error type.
use egomap_format::DescriptorKind;

/// What can go wrong quantising frames.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Descriptor extraction failed.
    #[error(transparent)]
    Features(#[from] egomap_features::Error),
    /// Nearest-word assignment failed (bad centroids or descriptors).
    #[error("nearest-word assignment: {0}")]
    Vocab(#[from] egomap_vocab::Error),
    /// The video or image folder could not be opened or decoded (the error names the file,
    /// and for a decoder failure part-way, the frame).
    #[error(transparent)]
    Video(#[from] egomap_opencv::Error),
    /// The vocabulary is inconsistent in itself (descriptor length, centroid count).
    #[error("vocabulary: {0}")]
    BadVocabulary(String),
    /// The vocabulary holds another descriptor kind than the one asked for.
    #[error("vocabulary holds {found} descriptors, but {expected} were asked for")]
    KindMismatch {
        /// The kind asked for ([`crate::QuantiseParams::descriptor`]).
        expected: DescriptorKind,
        /// The vocabulary's kind.
        found: DescriptorKind,
    },
    /// A parameter is out of range.
    #[error("invalid parameters: {0}")]
    InvalidParams(String),
    /// The consumer of the observations (the sink) failed, e.g. writing the output file.
    #[error("output: {0}")]
    Sink(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
