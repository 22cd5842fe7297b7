//! The crate's one error type.

/// Everything that can go wrong building, running, saving or loading a map.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is out of its valid range.
    #[error("invalid map parameter `{name}`: {reason}")]
    InvalidParam {
        /// The field of [`crate::MapParams`].
        name: &'static str,
        /// Why it was refused.
        reason: String,
    },
    /// The vocabulary given to build a map is unusable (no words, bad marginals).
    #[error("invalid vocabulary: {0}")]
    InvalidVocabulary(String),
    /// A frame contains a word id outside the map's vocabulary.
    #[error("frame {frame_index}: word id {word} is out of range for a vocabulary of {vocab_size} words")]
    WordOutOfRange {
        /// The frame's index in its video.
        frame_index: u64,
        /// The offending word id.
        word: u32,
        /// The map's vocabulary size D.
        vocab_size: usize,
    },
    /// A frame's word list is not sorted and unique.
    #[error(
        "frame {frame_index}: word ids are not sorted and unique (word {word} follows {previous})"
    )]
    UnsortedWords {
        /// The frame's index in its video.
        frame_index: u64,
        /// The word that broke the order.
        word: u32,
        /// The word before it.
        previous: u32,
    },
    /// Observations (or a map) come from a different vocabulary than the map's.
    #[error("vocabulary mismatch: the map was built with a vocabulary of {expected_size} words (fingerprint {expected_fingerprint:016x}), the input uses {found_size} words (fingerprint {found_fingerprint:016x})")]
    VocabularyMismatch {
        /// The map's vocabulary size.
        expected_size: usize,
        /// The map's vocabulary fingerprint.
        expected_fingerprint: u64,
        /// The input's vocabulary size.
        found_size: usize,
        /// The input's vocabulary fingerprint.
        found_fingerprint: u64,
    },
    /// Segments are not ordered, overlap, or do not cover the frames.
    #[error("segments do not match the frames: {0}")]
    SegmentMismatch(String),
    /// Frames are not in increasing frame-index order.
    #[error("frame {frame_index} follows frame {previous}: frames must be in increasing order")]
    FramesOutOfOrder {
        /// The frame that came out of order.
        frame_index: u64,
        /// The frame before it.
        previous: u64,
    },
    /// An API call that needs a visit in progress (or none) came at the wrong time.
    #[error("{0}")]
    VisitState(&'static str),
    /// A revising map was given a new video under an id it already has visits of: its final
    /// assignment tells visits apart by video and frame, so the two would mix.
    #[error(
        "video id {0:?} already has visits in this map, and a revising map tells visits apart \
         by video and frame: give each video its own id (egomap map --video-id; egomap run names a \
         repeated file name NAME-2); if a run stopped just after saving its map, start it afresh"
    )]
    RepeatedVideo(String),
    /// The detector rates cannot be estimated from these frames (`calibrate`).
    #[error("detector calibration: {0}")]
    Calibration(String),
    /// A visit ended without a single observed frame.
    #[error("the visit has no frames: nothing to localise or learn")]
    EmptyVisit,
    /// A station id that the map does not have.
    #[error("no station {0} in the map")]
    NoSuchStation(u32),
    /// A saved map could not be encoded.
    #[error("cannot encode the map")]
    Encode(#[from] bincode::error::EncodeError),
    /// A saved map could not be decoded.
    #[error("cannot decode the map")]
    Decode(#[from] bincode::error::DecodeError),
    /// A saved map's layout version is not one this build reads (newer, or not a version).
    #[error("map file version {found} is not one this build reads (1 to {supported}); a newer egomap wrote it?")]
    MapVersion {
        /// The version the file declares.
        found: u32,
        /// The newest version this build reads ([`crate::MAP_FILE_VERSION`]).
        supported: u32,
    },
    /// A decoded map is internally inconsistent.
    #[error("corrupt map: {0}")]
    CorruptMap(String),
    /// JSON export failed.
    #[error("cannot write the map as JSON")]
    Json(#[from] serde_json::Error),
    /// Writing CSV output failed.
    #[error("cannot write CSV output")]
    Csv(#[from] csv::Error),
    /// An earlier CSV output to continue is not of the expected shape.
    #[error("cannot continue the earlier CSV: {0}")]
    CsvShape(String),
    /// Reading the frame stream failed (the reader's error is kept as the source).
    #[error("cannot read the frame stream")]
    Frames(#[source] Box<dyn std::error::Error + Send + Sync + 'static>),
}

/// The crate's result alias.
pub type Result<T> = std::result::Result<T, Error>;
