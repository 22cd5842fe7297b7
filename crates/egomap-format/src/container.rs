//! The container every intermediate file uses.
//!
//! Layout (all integers little-endian):
//!
//! ```text
//! prefix   magic "EGOMAP\0\x1a" (8) | kind tag u16 | file version u32 | header length u32
//! header   bincode(HeaderBody) | crc32 u32 over prefix + header
//!            (version 1 had no vocabulary fingerprint in `Dims`; still read)
//! blocks   tag u8 | payload length u32 | crc32 u32 over (tag, length, payload) | payload
//!            tag 1: the preamble (for object files: the object itself), exactly one, first
//!            tag 2: one per-frame record, any number
//!            tag 3: the end block, bincode(Trailer), exactly one, last
//! ```
//!
//! Why this shape: records are framed one by one, so a reader streams a four-hour video's
//! records without holding the file; each block has its own checksum, so corruption is found
//! where it is; the end block carries the record count and how the run ended, so a truncated
//! file (a crash, a cut copy) is told apart from a complete one, and a run stopped by an error
//! still leaves a valid file that says where it stopped. Every declared length is checked
//! against the bytes actually left in the file before anything is allocated.
//!
//! Versions are per kind ([`FileKind::version`]): the number in a file's prefix fixes the
//! container layout and that kind's payload together, so a payload change bumps its own kind
//! only and older builds keep reading the other kinds' new files. Versions 1 and 2 were
//! container changes shared by every kind; 3 exists for maps only (the map crate's payload
//! gained a visit log and two parameters; container as in 2). Versions from 2 up have the
//! container layout of [`FORMAT_VERSION`]; a future change of the container itself must take
//! a number above every kind's version, for every kind.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::safety::AtomicFile;

/// The first eight bytes of every egomap intermediate file. The trailing `\x1a` (as in PNG)
/// makes text-mode transfers and `cat`-ing fail visibly.
pub const MAGIC: [u8; 8] = *b"EGOMAP\0\x1a";

/// The newest container layout (prefix, header, block framing) this build knows, and the
/// version of every kind whose payload has not changed since (see [`FileKind::version`]).
/// Version 2 added [`Dims::vocab_fingerprint`]; version-1 files read with it 0.
pub const FORMAT_VERSION: u32 = 2;

/// Decoding never accepts a single value claiming more than this many bytes.
const DECODE_LIMIT: usize = 1 << 31;
/// The header is small; anything larger is corruption.
const MAX_HEADER_LEN: u32 = 1 << 16;

const PREFIX_LEN: usize = 8 + 2 + 4 + 4;
const TAG_PREAMBLE: u8 = 1;
const TAG_RECORD: u8 = 2;
const TAG_END: u8 = 3;
const BLOCK_HEAD_LEN: u64 = 1 + 4 + 4;

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<DECODE_LIMIT>()
}

/// What an intermediate file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum FileKind {
    /// A visual vocabulary (`.egv`): one [`crate::Vocabulary`].
    Vocabulary,
    /// Quantised frames (`.egq`): preamble [`crate::SourceInfo`], records
    /// [`crate::FrameObservation`].
    Frames,
    /// Motion segmentation (`.egs`): preamble [`crate::SourceInfo`], records
    /// [`crate::MotionFrame`], summary [`crate::MotionSummary`].
    Motion,
    /// A learned map (`.egm`), defined by the map crate.
    Map,
}

impl FileKind {
    /// Every kind, for tools that try them all.
    pub const ALL: [FileKind; 4] = [
        FileKind::Vocabulary,
        FileKind::Frames,
        FileKind::Motion,
        FileKind::Map,
    ];

    fn tag(self) -> u16 {
        match self {
            FileKind::Vocabulary => 1,
            FileKind::Frames => 2,
            FileKind::Motion => 3,
            FileKind::Map => 4,
        }
    }

    fn from_tag(tag: u16) -> Option<Self> {
        FileKind::ALL.into_iter().find(|k| k.tag() == tag)
    }

    /// The version this build writes for files of this kind, and the newest it reads: the
    /// container layout ([`FORMAT_VERSION`]) and the kind's payload numbered together, per kind
    /// so that a payload change leaves the other kinds' files readable by older builds.
    /// Maps are at 4: version 3 added the map's visit log and two parameters, version 4 where
    /// the detector rates come from (the map crate reads versions 1 to 3 by converting
    /// them); every other kind is at 2.
    pub const fn version(self) -> u32 {
        match self {
            FileKind::Vocabulary | FileKind::Frames | FileKind::Motion => FORMAT_VERSION,
            FileKind::Map => 4,
        }
    }

    /// The file name extension egomap uses for this kind.
    pub fn extension(self) -> &'static str {
        match self {
            FileKind::Vocabulary => "egv",
            FileKind::Frames => "egq",
            FileKind::Motion => "egs",
            FileKind::Map => "egm",
        }
    }
}

impl std::fmt::Display for FileKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FileKind::Vocabulary => "vocabulary",
            FileKind::Frames => "quantised frames",
            FileKind::Motion => "motion segmentation",
            FileKind::Map => "map",
        })
    }
}

/// The dimensions a reader must agree with. Zero means "not applicable to this file".
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dims {
    /// Length of one descriptor (64 or 128).
    pub descriptor_len: u32,
    /// Number of visual words D.
    pub vocab_size: u32,
    /// [`crate::Vocabulary::fingerprint`] of the vocabulary the file was made with, so that
    /// frames quantised with one vocabulary are not mapped with another of the same size.
    /// Zero: not recorded (files of format version 1, or files no vocabulary applies to).
    pub vocab_fingerprint: u64,
}

/// `Dims` as format version 1 wrote them.
#[derive(Deserialize)]
struct DimsV1 {
    descriptor_len: u32,
    vocab_size: u32,
}

#[derive(Deserialize)]
struct HeaderBodyV1 {
    producer: String,
    dims: DimsV1,
}

/// An intermediate file's header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Header {
    /// What the file holds.
    pub kind: FileKind,
    /// The version it was written with: its kind's [`FileKind::version`] in the build that
    /// wrote it. Readers of payloads that changed (maps) pick the layout by it.
    pub format_version: u32,
    /// The crate and version that wrote it, e.g. "egomap-quantise 0.1.0".
    pub producer: String,
    /// Dimensions a reader must agree with.
    pub dims: Dims,
}

#[derive(Serialize, Deserialize)]
struct HeaderBody {
    producer: String,
    dims: Dims,
}

impl Header {
    /// Refuse the file unless every non-zero dimension in `expected` matches. The
    /// vocabulary fingerprint is checked only when the file records one (version-1 files
    /// do not).
    pub fn expect_dims(&self, path: &Path, expected: &Dims) -> Result<()> {
        let checks = [
            (
                "descriptor length",
                expected.descriptor_len.into(),
                self.dims.descriptor_len.into(),
            ),
            (
                "vocabulary size",
                expected.vocab_size.into(),
                self.dims.vocab_size.into(),
            ),
            (
                "vocabulary fingerprint",
                if self.dims.vocab_fingerprint == 0 {
                    0
                } else {
                    expected.vocab_fingerprint
                },
                self.dims.vocab_fingerprint,
            ),
        ];
        for (what, want, have) in checks {
            if want != 0 && want != have {
                return Err(Error::DimsMismatch {
                    path: path.to_path_buf(),
                    what,
                    expected: want,
                    found: have,
                });
            }
        }
        Ok(())
    }
}

/// How the run that wrote a stream ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EndStatus {
    /// Every input was processed.
    Complete,
    /// The run stopped early (an input error, an interrupt); the records before it are valid.
    Stopped {
        /// Why it stopped, for people.
        reason: String,
    },
}

/// The end block of a file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Trailer {
    /// Number of records in the file.
    pub records: u64,
    /// How the writing run ended.
    pub status: EndStatus,
    summary: Vec<u8>,
}

/// The crate name and version of the caller, for [`StreamWriter::create`]'s `producer`.
#[macro_export]
macro_rules! producer {
    () => {
        concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"))
    };
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn encode<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<Vec<u8>> {
    bincode::serde::encode_to_vec(value, config()).map_err(|source| Error::Encode {
        path: path.to_path_buf(),
        source,
    })
}

fn decode<T: DeserializeOwned>(path: &Path, offset: u64, bytes: &[u8]) -> Result<T> {
    let (value, used) =
        bincode::serde::decode_from_slice(bytes, config()).map_err(|source| Error::Decode {
            path: path.to_path_buf(),
            offset,
            source,
        })?;
    if used != bytes.len() {
        return Err(Error::Corrupt {
            path: path.to_path_buf(),
            offset,
            reason: format!(
                "block payload has {} trailing bytes after its value",
                bytes.len() - used
            ),
        });
    }
    Ok(value)
}

fn block_crc(tag: u8, payload: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&[tag]);
    h.update(&(payload.len() as u32).to_le_bytes());
    h.update(payload);
    h.finalize()
}

/// Writes a stream file atomically ([`crate::AtomicFile`]): everything goes to a temporary
/// file beside the target, which is fsync'ed and renamed over the target only by
/// [`StreamWriter::finish`]; [`StreamWriter::finish_stopped`] puts a stopped run's file
/// under [`crate::partial_path`] instead, leaving the target as it was. Dropped unfinished,
/// the temporary file is removed and the target is untouched.
#[derive(Debug)]
pub struct StreamWriter<R> {
    path: PathBuf,
    out: Option<AtomicFile>,
    records: u64,
    _record: PhantomData<fn(&R)>,
}

impl<R: Serialize> StreamWriter<R> {
    /// Start a file of `kind` at `path`, with its preamble (source description or object).
    pub fn create<P: Serialize + ?Sized>(
        path: impl AsRef<Path>,
        kind: FileKind,
        producer: &str,
        dims: Dims,
        preamble: &P,
    ) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = AtomicFile::create(&path)?;
        let mut w = StreamWriter {
            path,
            out: Some(file),
            records: 0,
            _record: PhantomData,
        };
        let body = encode(
            &w.path,
            &HeaderBody {
                producer: producer.to_string(),
                dims,
            },
        )?;
        let mut head = Vec::with_capacity(PREFIX_LEN + body.len() + 4);
        head.extend_from_slice(&MAGIC);
        head.extend_from_slice(&kind.tag().to_le_bytes());
        head.extend_from_slice(&kind.version().to_le_bytes());
        head.extend_from_slice(&(body.len() as u32).to_le_bytes());
        head.extend_from_slice(&body);
        let crc = crc32fast::hash(&head);
        head.extend_from_slice(&crc.to_le_bytes());
        w.raw(&head)?;
        let pre = encode(&w.path, preamble)?;
        w.block(TAG_PREAMBLE, &pre)?;
        Ok(w)
    }

    fn raw(&mut self, bytes: &[u8]) -> Result<()> {
        let out = self.out.as_mut().ok_or_else(|| Error::Closed {
            path: self.path.clone(),
        })?;
        out.write_all(bytes).map_err(io_err(&self.path))
    }

    fn block(&mut self, tag: u8, payload: &[u8]) -> Result<()> {
        if payload.len() > u32::MAX as usize {
            return Err(Error::Corrupt {
                path: self.path.clone(),
                offset: 0,
                reason: format!("a block of {} bytes exceeds the 4 GiB limit", payload.len()),
            });
        }
        let mut head = [0u8; BLOCK_HEAD_LEN as usize];
        head[0] = tag;
        head[1..5].copy_from_slice(&(payload.len() as u32).to_le_bytes());
        head[5..9].copy_from_slice(&block_crc(tag, payload).to_le_bytes());
        self.raw(&head)?;
        self.raw(payload)
    }

    /// Append one record.
    pub fn write(&mut self, record: &R) -> Result<()> {
        let bytes = encode(&self.path, record)?;
        self.block(TAG_RECORD, &bytes)?;
        self.records += 1;
        Ok(())
    }

    /// Records written so far.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// The final path the file will have.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Close a complete run: write the end block with `summary`, fsync, rename into place.
    pub fn finish<S: Serialize + ?Sized>(self, summary: &S) -> Result<()> {
        self.end(summary, EndStatus::Complete)?.commit()
    }

    /// Make the records written so far durable under [`crate::partial_path`] of the target,
    /// and go on writing ([`crate::AtomicFile::sync_partial`]): after a kill, that file
    /// holds at least these records (it has no end block, so a reader stops with
    /// [`Error::Truncated`] after the last whole record). Returns that path.
    pub fn sync_partial(&mut self) -> Result<PathBuf> {
        let out = self.out.as_mut().ok_or_else(|| Error::Closed {
            path: self.path.clone(),
        })?;
        out.sync_partial()
    }

    /// Close a run that stopped early: the records so far stay valid and the file says why.
    /// It goes under [`crate::partial_path`] of the target, which keeps what it held (an
    /// earlier complete file is not replaced by a partial one); returns that path.
    pub fn finish_stopped<S: Serialize + ?Sized>(
        self,
        summary: &S,
        reason: &str,
    ) -> Result<PathBuf> {
        let file = self.end(
            summary,
            EndStatus::Stopped {
                reason: reason.to_string(),
            },
        )?;
        file.commit_partial()
    }

    /// Write the end block; the file is then ready to commit.
    fn end<S: Serialize + ?Sized>(mut self, summary: &S, status: EndStatus) -> Result<AtomicFile> {
        let trailer = Trailer {
            records: self.records,
            status,
            summary: encode(&self.path, summary)?,
        };
        let bytes = encode(&self.path, &trailer)?;
        self.block(TAG_END, &bytes)?;
        self.out.take().ok_or_else(|| Error::Closed {
            path: self.path.clone(),
        })
    }
}

/// Reads a stream file record by record, checking everything as it goes.
#[derive(Debug)]
pub struct StreamReader<R> {
    path: PathBuf,
    input: BufReader<File>,
    file_len: u64,
    offset: u64,
    header: Header,
    preamble: Vec<u8>,
    preamble_offset: u64,
    trailer: Option<Trailer>,
    records_read: u64,
    failed: bool,
    _record: PhantomData<fn() -> R>,
}

impl<R: DeserializeOwned> StreamReader<R> {
    /// Open `path`, check its magic, kind, version and header checksum, and read its preamble.
    pub fn open(path: impl AsRef<Path>, kind: FileKind) -> Result<Self> {
        let r = Self::open_any(path)?;
        if r.header.kind != kind {
            return Err(Error::WrongKind {
                path: r.path,
                expected: kind,
                found: r.header.kind,
            });
        }
        Ok(r)
    }

    /// Open a file of any kind (for `egomap inspect`).
    pub fn open_any(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        let file = File::open(&path).map_err(io_err(&path))?;
        let file_len = file.metadata().map_err(io_err(&path))?.len();
        let mut input = BufReader::with_capacity(1 << 16, file);
        let mut prefix = [0u8; PREFIX_LEN];
        let got = read_full(&mut input, &mut prefix).map_err(io_err(&path))?;
        if got < MAGIC.len() || prefix[..8] != MAGIC {
            // A short file that is a prefix of the magic is a truncated egomap file.
            if got < MAGIC.len() && prefix[..got] == MAGIC[..got] && got > 0 {
                return Err(Error::Truncated {
                    path,
                    offset: got as u64,
                    context: "magic bytes",
                });
            }
            return Err(Error::BadMagic { path });
        }
        if got < PREFIX_LEN {
            return Err(Error::Truncated {
                path,
                offset: got as u64,
                context: "header",
            });
        }
        let tag = u16::from_le_bytes([prefix[8], prefix[9]]);
        let version = u32::from_le_bytes([prefix[10], prefix[11], prefix[12], prefix[13]]);
        let body_len = u32::from_le_bytes([prefix[14], prefix[15], prefix[16], prefix[17]]);
        if body_len > MAX_HEADER_LEN {
            return Err(Error::Corrupt {
                path,
                offset: 14,
                reason: format!("header length {body_len} exceeds {MAX_HEADER_LEN}"),
            });
        }
        let mut rest = vec![0u8; body_len as usize + 4];
        let got = read_full(&mut input, &mut rest).map_err(io_err(&path))?;
        if got < rest.len() {
            return Err(Error::Truncated {
                path,
                offset: (PREFIX_LEN + got) as u64,
                context: "header",
            });
        }
        let (body, crc) = rest.split_at(body_len as usize);
        let mut h = crc32fast::Hasher::new();
        h.update(&prefix);
        h.update(body);
        if h.finalize().to_le_bytes() != crc {
            return Err(Error::Corrupt {
                path,
                offset: 0,
                reason: "header checksum mismatch".into(),
            });
        }
        // The checksum passed, so tag and version are what the writer wrote.
        let kind = FileKind::from_tag(tag).ok_or_else(|| Error::UnknownKind {
            path: path.clone(),
            tag,
        })?;
        if version > kind.version() {
            return Err(Error::NewerVersion {
                path,
                kind,
                found: version,
                supported: kind.version(),
            });
        }
        let body: HeaderBody = if version < 2 {
            let v1: HeaderBodyV1 = decode(&path, PREFIX_LEN as u64, body)?;
            HeaderBody {
                producer: v1.producer,
                dims: Dims {
                    descriptor_len: v1.dims.descriptor_len,
                    vocab_size: v1.dims.vocab_size,
                    vocab_fingerprint: 0,
                },
            }
        } else {
            decode(&path, PREFIX_LEN as u64, body)?
        };
        let header = Header {
            kind,
            format_version: version,
            producer: body.producer,
            dims: body.dims,
        };
        let offset = (PREFIX_LEN + rest.len()) as u64;
        let mut r = StreamReader {
            path,
            input,
            file_len,
            offset,
            header,
            preamble: Vec::new(),
            preamble_offset: offset,
            trailer: None,
            records_read: 0,
            failed: false,
            _record: PhantomData,
        };
        match r.read_block()? {
            (TAG_PREAMBLE, at, payload) => {
                r.preamble = payload;
                r.preamble_offset = at;
            }
            (tag, at, _) => {
                return Err(Error::Corrupt {
                    path: r.path,
                    offset: at,
                    reason: format!("expected the preamble block, found block tag {tag}"),
                })
            }
        }
        Ok(r)
    }

    /// The file's header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Refuse the file unless every non-zero dimension in `expected` matches.
    pub fn expect_dims(&self, expected: &Dims) -> Result<()> {
        self.header.expect_dims(&self.path, expected)
    }

    /// Decode the preamble.
    pub fn preamble<P: DeserializeOwned>(&self) -> Result<P> {
        decode(&self.path, self.preamble_offset, &self.preamble)
    }

    /// The preamble's bytes, undecoded (checksum checked): for a payload whose layout
    /// depends on [`Header::format_version`], decoded by the crate that defines it (maps).
    pub fn preamble_bytes(&self) -> &[u8] {
        &self.preamble
    }

    /// Records read so far.
    pub fn records_read(&self) -> u64 {
        self.records_read
    }

    /// The end block, once the last record has been read.
    pub fn trailer(&self) -> Option<&Trailer> {
        self.trailer.as_ref()
    }

    /// The summary from the end block, once the last record has been read.
    pub fn summary<S: DeserializeOwned>(&self) -> Result<Option<S>> {
        match &self.trailer {
            None => Ok(None),
            Some(t) => decode(&self.path, self.offset, &t.summary).map(Some),
        }
    }

    /// Read the next record; `Ok(None)` after the end block, which is then checked.
    pub fn next_record(&mut self) -> Result<Option<R>> {
        if self.trailer.is_some() {
            return Ok(None);
        }
        if self.failed {
            return Err(Error::Closed {
                path: self.path.clone(),
            });
        }
        let res = self.next_inner();
        if res.is_err() {
            self.failed = true;
        }
        res
    }

    fn next_inner(&mut self) -> Result<Option<R>> {
        let (tag, at, payload) = self.read_block()?;
        match tag {
            TAG_RECORD => {
                let rec = decode(&self.path, at, &payload)?;
                self.records_read += 1;
                Ok(Some(rec))
            }
            TAG_END => {
                self.accept_end(at, &payload)?;
                Ok(None)
            }
            other => Err(Error::Corrupt {
                path: self.path.clone(),
                offset: at,
                reason: format!("unexpected block tag {other}"),
            }),
        }
    }

    /// Skip the remaining records without decoding them (checksums still checked) and
    /// return the end block.
    pub fn skip_to_end(&mut self) -> Result<&Trailer> {
        while self.trailer.is_none() {
            let (tag, at, payload) = self.read_block()?;
            match tag {
                TAG_RECORD => self.records_read += 1,
                TAG_END => self.accept_end(at, &payload)?,
                other => {
                    return Err(Error::Corrupt {
                        path: self.path.clone(),
                        offset: at,
                        reason: format!("unexpected block tag {other}"),
                    })
                }
            }
        }
        self.trailer.as_ref().ok_or_else(|| Error::Closed {
            path: self.path.clone(),
        })
    }

    /// Check the end block read at `at` (its record count, nothing after it) and keep it.
    fn accept_end(&mut self, at: u64, payload: &[u8]) -> Result<()> {
        let trailer: Trailer = decode(&self.path, at, payload)?;
        if trailer.records != self.records_read {
            return Err(Error::Corrupt {
                path: self.path.clone(),
                offset: at,
                reason: format!(
                    "end block counts {} records, the file has {}",
                    trailer.records, self.records_read
                ),
            });
        }
        if self.offset != self.file_len {
            return Err(Error::Corrupt {
                path: self.path.clone(),
                offset: self.offset,
                reason: format!("{} bytes after the end block", self.file_len - self.offset),
            });
        }
        self.trailer = Some(trailer);
        Ok(())
    }

    /// Read one framed block: (tag, offset of the block, payload).
    fn read_block(&mut self) -> Result<(u8, u64, Vec<u8>)> {
        let at = self.offset;
        let mut head = [0u8; BLOCK_HEAD_LEN as usize];
        let got = read_full(&mut self.input, &mut head).map_err(io_err(&self.path))?;
        if got < head.len() {
            return Err(Error::Truncated {
                path: self.path.clone(),
                offset: at + got as u64,
                context: "no end block: the writer did not finish",
            });
        }
        let tag = head[0];
        if !(TAG_PREAMBLE..=TAG_END).contains(&tag) {
            return Err(Error::Corrupt {
                path: self.path.clone(),
                offset: at,
                reason: format!("unknown block tag {tag}"),
            });
        }
        let len = u32::from_le_bytes([head[1], head[2], head[3], head[4]]) as u64;
        let crc = u32::from_le_bytes([head[5], head[6], head[7], head[8]]);
        let left = self.file_len.saturating_sub(at + BLOCK_HEAD_LEN);
        if len > left {
            // Never allocate what the file cannot hold.
            return Err(Error::Truncated {
                path: self.path.clone(),
                offset: self.file_len,
                context: "a block declares more bytes than the file has left",
            });
        }
        let mut payload = vec![0u8; len as usize];
        let got = read_full(&mut self.input, &mut payload).map_err(io_err(&self.path))?;
        if got < payload.len() {
            return Err(Error::Truncated {
                path: self.path.clone(),
                offset: at + BLOCK_HEAD_LEN + got as u64,
                context: "block payload",
            });
        }
        if block_crc(tag, &payload) != crc {
            return Err(Error::Corrupt {
                path: self.path.clone(),
                offset: at,
                reason: "block checksum mismatch".into(),
            });
        }
        self.offset = at + BLOCK_HEAD_LEN + len;
        Ok((tag, at, payload))
    }

    /// Rewind to the first record (the preamble and header are kept).
    pub fn rewind(&mut self) -> Result<()> {
        let first = self.preamble_offset + BLOCK_HEAD_LEN + self.preamble.len() as u64;
        self.input
            .seek(SeekFrom::Start(first))
            .map_err(io_err(&self.path))?;
        self.offset = first;
        self.trailer = None;
        self.records_read = 0;
        self.failed = false;
        Ok(())
    }
}

impl<R: DeserializeOwned> Iterator for StreamReader<R> {
    type Item = Result<R>;
    fn next(&mut self) -> Option<Result<R>> {
        if self.failed {
            return None;
        }
        self.next_record().transpose()
    }
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// Write a single-object file (vocabulary, map) atomically.
pub fn write_object<T: Serialize + ?Sized>(
    path: impl AsRef<Path>,
    kind: FileKind,
    producer: &str,
    dims: Dims,
    value: &T,
) -> Result<()> {
    let w = StreamWriter::<()>::create(path, kind, producer, dims, value)?;
    w.finish(&())
}

/// Read a single-object file of `kind`, checking it whole.
pub fn read_object<T: DeserializeOwned>(
    path: impl AsRef<Path>,
    kind: FileKind,
) -> Result<(Header, T)> {
    let mut r = StreamReader::<()>::open(path, kind)?;
    let value = r.preamble()?;
    r.skip_to_end()?;
    Ok((r.header.clone(), value))
}

/// Read every record of a stream file into memory, with its preamble and summary.
/// For tests and small files; stages stream with [`StreamReader`] instead.
pub fn read_stream<P: DeserializeOwned, R: DeserializeOwned, S: DeserializeOwned>(
    path: impl AsRef<Path>,
    kind: FileKind,
) -> Result<(Header, P, Vec<R>, Trailer, S)> {
    let mut r = StreamReader::<R>::open(path, kind)?;
    let pre = r.preamble()?;
    let mut recs = Vec::new();
    while let Some(x) = r.next_record()? {
        recs.push(x);
    }
    let trailer = r.trailer.clone().ok_or_else(|| Error::Closed {
        path: r.path.clone(),
    })?;
    let summary = decode(&r.path, r.offset, &trailer.summary)?;
    Ok((r.header.clone(), pre, recs, trailer, summary))
}
