//! The record of what `egomap run` created in its output folder, so that it only ever
//! removes its own files: `OUT/run-manifest.json` lists, relative to OUT, every file and
//! folder a run there created that a later step may remove (the intermediates, their
//! partial forms, the intermediates folder, `final-visits.csv`). A path is recorded before
//! it is created, so a crash can only leave a name recorded whose file is missing, never a
//! file of ours unrecorded. Anything not listed (a video kept in `OUT/intermediates`, the
//! user's notes) is never removed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::error::{Context, Result};

/// The manifest's file name in the output folder.
pub const MANIFEST_FILE: &str = "run-manifest.json";

#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct Stored {
    /// Paths relative to the output folder, `/`-separated.
    created: BTreeSet<String>,
}

/// The manifest of one output folder, and what this process wrote in it.
#[derive(Debug)]
pub struct Manifest {
    dir: PathBuf,
    stored: Stored,
    /// Recorded by this process (so written, or about to be, by this invocation).
    now: BTreeSet<String>,
}

impl Manifest {
    /// The manifest of `dir` (empty when there is none yet).
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(MANIFEST_FILE);
        let stored = match std::fs::read(&path) {
            Ok(bytes) => serde_json::from_slice(&bytes)
                .with_context(|| format!("{}: not a run manifest", path.display()))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Stored::default(),
            Err(e) => {
                return Err(crate::Error::from(e).context(format!("reading {}", path.display())))
            }
        };
        Ok(Manifest {
            dir: dir.to_path_buf(),
            stored,
            now: BTreeSet::new(),
        })
    }

    fn key(&self, path: &Path) -> Option<String> {
        let rel = path.strip_prefix(&self.dir).ok()?;
        let parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        (!parts.is_empty()).then(|| parts.join("/"))
    }

    /// Record that this run creates `path` (inside the folder), saving the manifest first
    /// when the name is new to it.
    pub fn record(&mut self, path: &Path) -> Result<()> {
        let Some(key) = self.key(path) else {
            crate::error::bail!(
                "internal: {} is outside {}",
                path.display(),
                self.dir.display()
            );
        };
        self.now.insert(key.clone());
        if self.stored.created.insert(key) {
            let bytes = serde_json::to_vec_pretty(&self.stored)?;
            crate::atomic::write_file(&self.dir.join(MANIFEST_FILE), &bytes)?;
        }
        Ok(())
    }

    /// True when a run in this folder created `path`.
    pub fn created(&self, path: &Path) -> bool {
        self.key(path)
            .is_some_and(|k| self.stored.created.contains(&k))
    }

    /// True when this invocation recorded `path`.
    pub fn recorded_now(&self, path: &Path) -> bool {
        self.key(path).is_some_and(|k| self.now.contains(&k))
    }

    /// Remove the file `path` if a run here created it; true when it was removed.
    pub fn remove_file(&self, path: &Path) -> Result<bool> {
        if !self.created(path) {
            return Ok(false);
        }
        match std::fs::remove_file(path) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
            Err(e) => Err(crate::Error::from(e).context(format!("removing {}", path.display()))),
        }
    }

    /// Remove the folder `path` if a run here created it and it is empty (a folder with
    /// anything else in it stays, with it).
    pub fn remove_empty_folder(&self, path: &Path) {
        if self.created(path) {
            let _ = std::fs::remove_dir(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_recorded_files_are_removed_and_the_record_survives() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let inter = d.join("intermediates");
        std::fs::create_dir(&inter).unwrap();
        let ours = inter.join("v.egq");
        let theirs = inter.join("v.mp4");
        let mut m = Manifest::load(d).unwrap();
        m.record(&inter).unwrap();
        m.record(&ours).unwrap();
        std::fs::write(&ours, b"q").unwrap();
        std::fs::write(&theirs, b"video").unwrap();
        assert!(m.recorded_now(&ours));
        let again = Manifest::load(d).unwrap();
        assert!(again.created(&ours) && !again.recorded_now(&ours));
        assert!(!again.remove_file(&theirs).unwrap());
        assert!(again.remove_file(&ours).unwrap());
        again.remove_empty_folder(&inter);
        assert_eq!(std::fs::read(&theirs).unwrap(), b"video");
        assert!(
            inter.is_dir(),
            "a folder holding a file of the user's stays"
        );
        assert!(m.record(Path::new("/elsewhere/x")).is_err());
    }
}
