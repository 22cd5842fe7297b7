//! The format crate's one error type.
use std::path::PathBuf;

use crate::FileKind;

/// Errors reading or writing an intermediate file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The operating system refused an operation on the file.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An annotation CSV is malformed.
    #[error("{path}: line {line}: {reason}")]
    Annotation {
        /// The file concerned.
        path: PathBuf,
        /// 1-based line number (the header's line for a bad header).
        line: u64,
        /// What is wrong.
        reason: String,
    },
    /// The file does not start with egomap's magic bytes.
    #[error("{path}: not an egomap intermediate file (bad magic bytes)")]
    BadMagic {
        /// The file concerned.
        path: PathBuf,
    },
    /// The file holds another kind of intermediate.
    #[error("{path}: expected a {expected} file, found a {found} file")]
    WrongKind {
        /// The file concerned.
        path: PathBuf,
        /// The kind the reader wanted.
        expected: FileKind,
        /// The kind the file declares.
        found: FileKind,
    },
    /// The file's kind tag is unknown to this version.
    #[error("{path}: unknown file kind tag {tag} (written by a newer egomap?)")]
    UnknownKind {
        /// The file concerned.
        path: PathBuf,
        /// The tag found.
        tag: u16,
    },
    /// The file was written with a newer version of its kind than this build reads.
    #[error("{path}: {kind} file version {found} is newer than this build supports ({supported}); upgrade egomap")]
    NewerVersion {
        /// The file concerned.
        path: PathBuf,
        /// Its kind (versions are per kind, [`FileKind::version`]).
        kind: FileKind,
        /// Version in the file.
        found: u32,
        /// Highest version this build reads.
        supported: u32,
    },
    /// A dimension the reader must agree with differs.
    #[error("{path}: {what} mismatch: expected {expected}, the file has {found}")]
    DimsMismatch {
        /// The file concerned.
        path: PathBuf,
        /// Which dimension ("descriptor length", "vocabulary size").
        what: &'static str,
        /// What the reader expected.
        expected: u64,
        /// What the file declares.
        found: u64,
    },
    /// The file ends before its end marker: a crash or a cut copy.
    #[error("{path}: truncated at byte {offset} ({context})")]
    Truncated {
        /// The file concerned.
        path: PathBuf,
        /// Where the data ran out.
        offset: u64,
        /// What was being read.
        context: &'static str,
    },
    /// The file's structure or checksum is wrong.
    #[error("{path}: corrupt at byte {offset}: {reason}")]
    Corrupt {
        /// The file concerned.
        path: PathBuf,
        /// Where the problem was found.
        offset: u64,
        /// What is wrong.
        reason: String,
    },
    /// A block passed its checksum but its payload does not decode as the expected type.
    #[error("{path}: cannot decode block at byte {offset}: {source}")]
    Decode {
        /// The file concerned.
        path: PathBuf,
        /// Where the block starts.
        offset: u64,
        /// The decoder's error.
        #[source]
        source: bincode::error::DecodeError,
    },
    /// A value could not be encoded.
    #[error("{path}: cannot encode: {source}")]
    Encode {
        /// The file concerned.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: bincode::error::EncodeError,
    },
    /// An input of a command is missing or cannot be read.
    #[error("{role} {path}: {source}")]
    Input {
        /// The flag (or argument) that names it.
        role: String,
        /// The path given.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An output of a command cannot be written where it was asked for.
    #[error("{role} {path}: {reason}")]
    Output {
        /// The flag (or argument) that names it.
        role: String,
        /// The path given.
        path: PathBuf,
        /// Why not.
        reason: String,
    },
    /// An output of a command is the same file as another of its paths.
    #[error(
        "{role} {path} is the same file as {other_role} {other_path}: refusing to write over it"
    )]
    SameFile {
        /// The output's flag.
        role: String,
        /// The output's path.
        path: PathBuf,
        /// The other path's flag.
        other_role: String,
        /// The other path.
        other_path: PathBuf,
    },
    /// The writer was used after a failure or after it finished.
    #[error("{path}: writer is closed")]
    Closed {
        /// The file concerned.
        path: PathBuf,
    },
}

/// Result with the format crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
