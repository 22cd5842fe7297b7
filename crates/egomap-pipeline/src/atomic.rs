//! Output files written atomically, with the one writer every crate uses
//! ([`egomap_format::AtomicFile`]: a temporary name beside the target, renamed into place
//! only when complete), so an interrupted run never leaves a half file under its name.

use std::path::Path;

use crate::error::Result;

pub use egomap_format::AtomicFile;

/// Write a whole small file atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(egomap_format::write_atomic(path, bytes)?)
}
