//! Helpers the workspace's tests share, as a dev-dependency only: where the real data
//! (`tools/scripts/fetch-data.sh`: photos from Debian packages, a real video) is, and a
//! clear failure when it was not fetched. Nothing here is part of any library.

use std::path::{Path, PathBuf};

/// The data folder: `EGOMAP_DATA` (which `make` sets), else the workspace's `data/`.
pub fn data_dir() -> PathBuf {
    std::env::var_os("EGOMAP_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data"))
}

/// `rel` under the data folder. Panics, saying how to fetch the data, when it is missing:
/// a test that needs real data must not pass without it.
pub fn data_file(rel: &str) -> PathBuf {
    let p = data_dir().join(rel);
    assert!(
        p.exists(),
        "test data {} missing: run tools/scripts/fetch-data.sh (or set EGOMAP_DATA)",
        p.display()
    );
    p
}

/// The data folder, after checking that every one of `rels` is in it (see [`data_file`]).
pub fn data_with(rels: &[&str]) -> PathBuf {
    for rel in rels {
        data_file(rel);
    }
    data_dir()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[should_panic(expected = "run tools/scripts/fetch-data.sh")]
    fn a_missing_file_fails_saying_how_to_fetch_it() {
        data_file("no/such/file-anywhere.bin");
    }
}
