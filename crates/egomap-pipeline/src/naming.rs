//! How videos and the files beside an output are named: a video by its file stem, made
//! unique within a map, and an output's companion files by its stem and a suffix.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// `OUTPUT` with its extension replaced by `suffix`.
pub fn sibling(output: &Path, suffix: &str) -> PathBuf {
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "map".into());
    output.with_file_name(format!("{stem}{suffix}"))
}

/// A video's name from its path: the file stem.
pub fn video_name(source: &str) -> String {
    Path::new(source)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| source.to_string())
}

/// `name`, or, if `used` has it already, `name-2`, `name-3`, … (the first free one); the
/// result is added to `used`. Video ids must be distinct within a map, and cameras restart
/// their file numbers on every card (two days' `GOPR0001.MP4`).
pub fn unique_video_name(used: &mut BTreeSet<String>, name: String) -> String {
    let unique = if used.contains(&name) {
        (2..)
            .map(|k| format!("{name}-{k}"))
            .find(|n| !used.contains(n))
            .unwrap_or(name)
    } else {
        name
    };
    used.insert(unique.clone());
    unique
}
