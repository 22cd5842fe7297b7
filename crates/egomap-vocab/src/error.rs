//! The crate's one error type.

/// What can go wrong training a vocabulary or assigning descriptors to words.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParam {
        /// The parameter's field name.
        name: &'static str,
        /// Why the value is refused.
        reason: String,
    },
    /// k = 0 words (or centroids) were asked for.
    #[error("k must be at least 1")]
    ZeroK,
    /// Descriptors (or centroids) of length 0.
    #[error("descriptor dimension must be at least 1")]
    ZeroDim,
    /// A flat slice whose length is not the expected multiple of the dimension.
    #[error("{what}: {len} values is not {rows} rows of dimension {dim}")]
    DimMismatch {
        /// Which input ("data", "centroids", "queries", ...).
        what: &'static str,
        /// Length of the slice given.
        len: usize,
        /// Rows expected (or `len / dim` rounded down when the row count is implicit).
        rows: usize,
        /// Dimension expected.
        dim: usize,
    },
    /// Fewer points than clusters.
    #[error("cannot make {k} clusters from {points} points: need at least k points")]
    TooFewPoints {
        /// Points available.
        points: usize,
        /// Clusters asked for.
        k: usize,
    },
    /// A NaN or infinite value in the input.
    #[error("{what}: non-finite value at row {row}, column {col}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row (point) index.
        row: usize,
        /// Column (dimension) index.
        col: usize,
    },
    /// Training was given no images at all.
    #[error("no training images were given")]
    NoImages,
    /// An image's descriptors do not have the vocabulary's descriptor length.
    #[error(
        "{path}: {len} descriptor values is not a whole number of {dim}-d descriptors ({kind})"
    )]
    DescriptorLength {
        /// The image's path.
        path: String,
        /// Number of values given.
        len: usize,
        /// Descriptor length of the requested kind.
        dim: usize,
        /// The requested descriptor kind's name.
        kind: String,
    },
    /// An image's descriptors contain NaN or infinity.
    #[error("{path}: descriptor {row} has a non-finite value")]
    NonFiniteDescriptor {
        /// The image's path.
        path: String,
        /// Descriptor index within the image.
        row: usize,
    },
    /// No image produced any descriptor.
    #[error("no descriptors to train on: {images_without_features} image(s) had no features and {images_skipped} were skipped")]
    NoDescriptors {
        /// Images decoded but without features.
        images_without_features: u64,
        /// Images skipped (unreadable, corrupt).
        images_skipped: usize,
    },
    /// Fewer training descriptors than words.
    #[error("only {descriptors} training descriptors from {images} image(s), fewer than k = {k} words; use more images or a smaller k")]
    TooFewDescriptors {
        /// Descriptors kept for training.
        descriptors: usize,
        /// Images that contributed.
        images: u64,
        /// Words asked for.
        k: usize,
    },
    /// The reader of the training images stopped (an interrupt); nothing was trained.
    #[error("stopped while reading the training images")]
    Stopped,
    /// The second reading of the images (for the word marginals) did not give every image
    /// of the first.
    #[error("the images were read a second time for the word marginals and gave {second} usable image(s), the first reading {first}: stopped, or files changed in between")]
    IncompleteReading {
        /// Images used in the first reading.
        first: u64,
        /// Images in the second.
        second: u64,
    },
}

/// `Result` with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
