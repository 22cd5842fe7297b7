//! What every egomap command does with the files it is given, in one place:
//!
//! * [`PathPlan`]: every input and output path of a command is declared with its role
//!   (the flag that names it) and checked before any work starts: inputs exist and are
//!   readable; an output's folder exists and is writable, and an output is not the same
//!   file as an input or another output (by canonical path and by device and inode, so
//!   symlinks and hard links are caught).
//! * [`AtomicFile`]: an output is written to a temporary file in its folder, fsync'ed and
//!   renamed over the target only when complete ([`AtomicFile::commit`]); a stopped run's
//!   result goes under [`partial_path`] instead ([`AtomicFile::commit_partial`]), so an
//!   earlier complete output is never replaced by a partial one. Dropped uncommitted, the
//!   temporary file is removed; temporary files of processes that died (`.NAME.tmp-PID`
//!   with PID no longer running) are removed by the next writer in that folder. A long
//!   write can also make what it holds so far durable under [`partial_path`] while it goes
//!   on ([`AtomicFile::sync_partial`]), so that a kill loses only what came after.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The marker in a temporary file's name: `.NAME.tmp-PID`.
const TMP_MARK: &str = ".tmp-";

/// `dir/name.partial.ext` for `dir/name.ext` (`name.partial` without an extension): where a
/// stopped or failed command puts its partial result, leaving the complete file alone.
pub fn partial_path(path: &Path) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let name = match path.extension() {
        Some(ext) => format!("{stem}.partial.{}", ext.to_string_lossy()),
        None => format!("{stem}.partial"),
    };
    path.with_file_name(name)
}

/// The folder a path lies in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// True unless the process `pid` is known to have ended.
#[cfg(unix)]
fn process_alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return true;
    };
    // SAFETY: signal 0 only checks that the process exists; it sends nothing.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

#[cfg(not(unix))]
fn process_alive(_pid: u32) -> bool {
    true
}

/// The PID in a temporary file's name `.NAME.tmp-PID`, if it is one.
fn temp_owner(name: &str) -> Option<u32> {
    if !name.starts_with('.') {
        return None;
    }
    let (_, pid) = name.rsplit_once(TMP_MARK)?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Remove the temporary files `.NAME.tmp-PID` in `dir` whose process has ended (a crash or
/// a kill left them); returns the files removed. Errors are ignored: this is tidying.
pub fn clean_stale_temps(dir: &Path) -> Vec<PathBuf> {
    let mut removed = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return removed;
    };
    let me = std::process::id();
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = temp_owner(&name) else {
            continue;
        };
        if pid == me || process_alive(pid) {
            continue;
        }
        if e.file_type().is_ok_and(|t| t.is_file()) && std::fs::remove_file(e.path()).is_ok() {
            removed.push(e.path());
        }
    }
    removed
}

/// fsync a folder, so that a rename in it is durable; not every platform can open one.
fn sync_folder(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// A file being written: a temporary file beside the target, which
/// [`AtomicFile::commit`] renames over it when complete. Dropped before, the temporary
/// file is removed and the target is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    /// Where the bytes are being written: the temporary file, or [`partial_path`] once
    /// [`AtomicFile::sync_partial`] has put them there.
    tmp: PathBuf,
    out: Option<BufWriter<File>>,
    /// The file lies under [`partial_path`] (a checkpoint's data): it is kept, not removed,
    /// when the writer is dropped or fails.
    published: bool,
}

impl AtomicFile {
    /// Start writing `path`; stale temporary files of dead processes in its folder go.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        clean_stale_temps(folder_of(&path));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let tmp = path.with_file_name(format!(".{name}{TMP_MARK}{}", std::process::id()));
        let file = File::create(&tmp).map_err(io_err(&tmp))?;
        Ok(AtomicFile {
            path,
            tmp,
            out: Some(BufWriter::with_capacity(1 << 16, file)),
            published: false,
        })
    }

    /// Make everything written so far durable under [`partial_path`] and go on writing
    /// there: flush and fsync, and the first time rename the temporary file to that name
    /// (replacing an earlier partial file). A kill then leaves the bytes up to this call in
    /// the partial file; [`commit`](Self::commit) still renames the whole file over the
    /// target. Returns the partial path.
    pub fn sync_partial(&mut self) -> Result<PathBuf> {
        let out = self.out.as_mut().ok_or_else(|| Error::Closed {
            path: self.path.clone(),
        })?;
        out.flush().map_err(io_err(&self.tmp))?;
        out.get_ref().sync_data().map_err(io_err(&self.tmp))?;
        let to = partial_path(&self.path);
        if !self.published {
            std::fs::rename(&self.tmp, &to).map_err(io_err(&to))?;
            sync_folder(folder_of(&to));
            self.tmp = to.clone();
            self.published = true;
        }
        Ok(to)
    }

    /// The path the file gets when committed.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flush, fsync, rename over the target, fsync the folder.
    pub fn commit(self) -> Result<()> {
        let to = self.path.clone();
        self.commit_to(&to)
    }

    /// Put an incomplete result in place under [`partial_path`] (the target stays as it
    /// was); returns that path.
    pub fn commit_partial(self) -> Result<PathBuf> {
        let to = partial_path(&self.path);
        self.commit_to(&to)?;
        Ok(to)
    }

    fn commit_to(mut self, to: &Path) -> Result<()> {
        let out = self.out.take().ok_or_else(|| Error::Closed {
            path: self.path.clone(),
        })?;
        let res = (|| {
            let file = out.into_inner().map_err(|e| Error::Io {
                path: self.tmp.clone(),
                source: e.into_error(),
            })?;
            file.sync_all().map_err(io_err(&self.tmp))?;
            drop(file);
            if self.tmp != to {
                std::fs::rename(&self.tmp, to).map_err(io_err(to))?;
            }
            sync_folder(folder_of(to));
            Ok(())
        })();
        if res.is_err() && !self.published {
            let _ = std::fs::remove_file(&self.tmp);
        }
        res
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.out.take().is_some() && !self.published {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self.out.as_mut() {
            Some(w) => w.write(buf),
            None => Err(std::io::Error::other("file already committed")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self.out.as_mut() {
            Some(w) => w.flush(),
            None => Ok(()),
        }
    }
}

/// Write a whole small file atomically.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let mut f = AtomicFile::create(path.as_ref())?;
    f.write_all(bytes).map_err(io_err(path.as_ref()))?;
    f.commit()
}

/// What a declared path is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Use {
    /// Read: a file, or a folder (an image sequence, training images).
    Input,
    /// A file written (replaced only when complete).
    Output,
    /// A folder written into (created when missing, its parent must exist).
    OutputFolder,
}

#[derive(Debug)]
struct Entry {
    role: String,
    path: PathBuf,
    usage: Use,
    /// Canonical path (of the parent plus the name, for an output not there yet).
    canonical: PathBuf,
    /// Device and inode, for a path that exists.
    id: Option<(u64, u64)>,
}

#[cfg(unix)]
fn file_id(m: &std::fs::Metadata) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    Some((m.dev(), m.ino()))
}

#[cfg(not(unix))]
fn file_id(_m: &std::fs::Metadata) -> Option<(u64, u64)> {
    None
}

/// The paths of one command, checked together before it does any work: see the module
/// documentation. Declare every path with the flag that names it, then call
/// [`PathPlan::check`].
#[derive(Debug, Default)]
pub struct PathPlan {
    entries: Vec<Entry>,
    error: Option<Error>,
}

impl PathPlan {
    /// No paths yet.
    pub fn new() -> Self {
        PathPlan::default()
    }

    fn fail(&mut self, e: Error) {
        self.error.get_or_insert(e);
    }

    /// A file or folder the command reads: it must exist and be readable.
    pub fn input(&mut self, role: &str, path: &Path) -> &mut Self {
        if self.error.is_some() {
            return self;
        }
        let m = match std::fs::metadata(path) {
            Ok(m) => m,
            Err(e) => {
                self.fail(Error::Input {
                    role: role.into(),
                    path: path.into(),
                    source: e,
                });
                return self;
            }
        };
        let readable = if m.is_dir() {
            std::fs::read_dir(path).map(|_| ())
        } else {
            File::open(path).map(|_| ())
        };
        if let Err(e) = readable {
            self.fail(Error::Input {
                role: role.into(),
                path: path.into(),
                source: e,
            });
            return self;
        }
        match std::fs::canonicalize(path) {
            Ok(canonical) => self.entries.push(Entry {
                role: role.into(),
                path: path.into(),
                usage: Use::Input,
                canonical,
                id: file_id(&m),
            }),
            Err(e) => self.fail(Error::Input {
                role: role.into(),
                path: path.into(),
                source: e,
            }),
        }
        self
    }

    /// Each of `paths` as an input of `role`.
    pub fn inputs<P: AsRef<Path>>(&mut self, role: &str, paths: &[P]) -> &mut Self {
        for p in paths {
            self.input(role, p.as_ref());
        }
        self
    }

    /// A file the command writes: its folder must exist and be writable, and it must not
    /// be a folder nor the same file as another path of the command.
    pub fn output(&mut self, role: &str, path: &Path) -> &mut Self {
        self.declare_output(role, path, Use::Output)
    }

    /// A folder the command writes into, created when missing (its parent must exist).
    pub fn output_folder(&mut self, role: &str, path: &Path) -> &mut Self {
        self.declare_output(role, path, Use::OutputFolder)
    }

    fn declare_output(&mut self, role: &str, path: &Path, usage: Use) -> &mut Self {
        if self.error.is_some() {
            return self;
        }
        let existing = std::fs::metadata(path).ok();
        let wrong_type = match (&existing, usage) {
            (Some(m), Use::Output) if m.is_dir() => Some("is a folder, not a file"),
            (Some(m), Use::OutputFolder) if !m.is_dir() => Some("is a file, not a folder"),
            _ => None,
        };
        if let Some(what) = wrong_type {
            self.fail(Error::Output {
                role: role.into(),
                path: path.into(),
                reason: what.into(),
            });
            return self;
        }
        // The folder that must exist and take new files: the output's own for a folder
        // that exists, else its parent.
        let folder = match (&existing, usage) {
            (Some(_), Use::OutputFolder) => path,
            _ => folder_of(path),
        };
        match std::fs::metadata(folder) {
            Ok(m) if m.is_dir() => {}
            Ok(_) => {
                self.fail(Error::Output {
                    role: role.into(),
                    path: path.into(),
                    reason: format!("{} is not a folder", folder.display()),
                });
                return self;
            }
            Err(e) => {
                self.fail(Error::Output {
                    role: role.into(),
                    path: path.into(),
                    reason: format!("its folder {} cannot be used: {e}", folder.display()),
                });
                return self;
            }
        }
        if let Err(e) = probe_writable(folder) {
            self.fail(Error::Output {
                role: role.into(),
                path: path.into(),
                reason: format!("cannot write in {}: {e}", folder.display()),
            });
            return self;
        }
        let canonical = match (&existing, std::fs::canonicalize(path)) {
            (Some(_), Ok(c)) => c,
            _ => match (std::fs::canonicalize(folder_of(path)), path.file_name()) {
                (Ok(dir), Some(name)) => dir.join(name),
                (Err(e), _) => {
                    self.fail(Error::Output {
                        role: role.into(),
                        path: path.into(),
                        reason: format!("its folder cannot be resolved: {e}"),
                    });
                    return self;
                }
                (_, None) => {
                    self.fail(Error::Output {
                        role: role.into(),
                        path: path.into(),
                        reason: "has no file name".into(),
                    });
                    return self;
                }
            },
        };
        self.entries.push(Entry {
            role: role.into(),
            path: path.into(),
            usage,
            canonical,
            id: existing.as_ref().and_then(file_id),
        });
        self
    }

    /// The first problem found: a path that cannot be used, or an output that is the same
    /// file as another path of the command (two output folders may be one: `--figures
    /// OUT`).
    pub fn check(&mut self) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        // Each output against every input and every output declared before it: linear in
        // the inputs, which may be thousands of images.
        for (i, a) in self.entries.iter().enumerate() {
            if a.usage == Use::Input {
                continue;
            }
            for (j, b) in self.entries.iter().enumerate() {
                let earlier_output = b.usage != Use::Input && j < i;
                if !(b.usage == Use::Input || earlier_output)
                    || (a.usage == Use::OutputFolder && b.usage == Use::OutputFolder)
                {
                    continue;
                }
                if a.canonical == b.canonical || (a.id.is_some() && a.id == b.id) {
                    return Err(Error::SameFile {
                        role: a.role.clone(),
                        path: a.path.clone(),
                        other_role: b.role.clone(),
                        other_path: b.path.clone(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// Create and remove a probe file in `dir`: the one sure test that files can be created
/// there (permissions, a read-only file system, quotas).
fn probe_writable(dir: &Path) -> std::io::Result<()> {
    let probe = dir.join(format!(".egomap-probe{TMP_MARK}{}", std::process::id()));
    File::create(&probe)?;
    std::fs::remove_file(&probe)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_names_say_partial() {
        assert_eq!(
            partial_path(Path::new("a/b.egq")),
            PathBuf::from("a/b.partial.egq")
        );
        assert_eq!(partial_path(Path::new("x")), PathBuf::from("x.partial"));
    }

    #[test]
    fn temp_names_are_recognised() {
        assert_eq!(temp_owner(".map.egm.tmp-123"), Some(123));
        assert_eq!(temp_owner("map.egm.tmp-123"), None);
        assert_eq!(temp_owner(".map.egm.tmp-12a"), None);
        assert_eq!(temp_owner(".map.egm"), None);
    }

    #[test]
    fn stale_temps_of_dead_processes_are_removed_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        // A PID beyond Linux's maximum (2^22) cannot be running.
        let dead = dir.path().join(".v.egv.tmp-999999999");
        let mine = dir
            .path()
            .join(format!(".w.egv.tmp-{}", std::process::id()));
        let other = dir.path().join("notes.tmp-1");
        for p in [&dead, &mine, &other] {
            std::fs::write(p, b"x").unwrap();
        }
        let f = AtomicFile::create(dir.path().join("v.egv")).unwrap();
        assert!(!dead.exists());
        assert!(mine.exists() && other.exists());
        drop(f);
        assert!(!dir
            .path()
            .join(format!(".v.egv.tmp-{}", std::process::id()))
            .exists());
    }

    #[test]
    fn an_atomic_file_replaces_only_when_complete() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        std::fs::write(&p, b"old").unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"new").unwrap();
        drop(f);
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"part").unwrap();
        let at = f.commit_partial().unwrap();
        assert_eq!(at, dir.path().join("out.partial.csv"));
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        write_atomic(&p, b"new").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 2, "no temporary file is left: {names:?}");
    }

    #[test]
    fn a_synced_file_is_kept_under_its_partial_name_until_committed() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.egq");
        let partial = dir.path().join("out.partial.egq");
        std::fs::write(&p, b"old").unwrap();
        std::fs::write(&partial, b"an earlier partial").unwrap();
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"first").unwrap();
        assert_eq!(f.sync_partial().unwrap(), partial);
        assert_eq!(std::fs::read(&partial).unwrap(), b"first");
        f.write_all(b" second").unwrap();
        f.sync_partial().unwrap();
        assert_eq!(std::fs::read(&partial).unwrap(), b"first second");
        assert_eq!(
            std::fs::read(&p).unwrap(),
            b"old",
            "the target waits for commit"
        );
        f.write_all(b" end").unwrap();
        f.commit().unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"first second end");
        assert!(
            !partial.exists(),
            "committing moves the partial file into place"
        );
        // Dropped after a sync (a run that stopped), the partial file stays.
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"kept").unwrap();
        f.sync_partial().unwrap();
        f.write_all(b" and more").unwrap();
        drop(f);
        assert!(std::fs::read(&partial).unwrap().starts_with(b"kept"));
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"again").unwrap();
        f.sync_partial().unwrap();
        assert_eq!(f.commit_partial().unwrap(), partial);
        assert_eq!(std::fs::read(&partial).unwrap(), b"again");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 2, "no temporary file is left: {names:?}");
    }

    fn err(plan: &mut PathPlan) -> String {
        plan.check().unwrap_err().to_string()
    }

    #[test]
    fn an_output_onto_an_input_is_refused_by_name_symlink_and_hard_link() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let gt = d.join("ann.csv");
        std::fs::write(&gt, b"start,end\n").unwrap();
        let e = err(PathPlan::new().input("--gt", &gt).output("--csv", &gt));
        assert!(
            e.contains("--csv") && e.contains("--gt") && e.contains("ann.csv"),
            "{e}"
        );
        // Named another way.
        let other = d.join(".").join("ann.csv");
        assert!(PathPlan::new()
            .input("--gt", &gt)
            .output("--csv", &other)
            .check()
            .is_err());
        #[cfg(unix)]
        {
            let link = d.join("link.csv");
            std::os::unix::fs::symlink(&gt, &link).unwrap();
            assert!(PathPlan::new()
                .input("--gt", &gt)
                .output("--csv", &link)
                .check()
                .is_err());
            let hard = d.join("hard.csv");
            std::fs::hard_link(&gt, &hard).unwrap();
            assert!(PathPlan::new()
                .input("--gt", &gt)
                .output("--csv", &hard)
                .check()
                .is_err());
        }
        // The output declared first, the input after.
        assert!(PathPlan::new()
            .output("-o", &gt)
            .input("--gt", &gt)
            .check()
            .is_err());
        // Two outputs not there yet, the same.
        let new = d.join("new.egm");
        let e = err(PathPlan::new().output("-o", &new).output("--json", &new));
        assert!(e.starts_with("--json") && e.contains("-o"), "{e}");
        // Distinct paths are fine.
        PathPlan::new()
            .input("--gt", &gt)
            .output("-o", &new)
            .output("--csv", &d.join("seg.csv"))
            .check()
            .unwrap();
    }

    #[test]
    fn missing_inputs_and_folders_are_refused_naming_them() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let e = err(PathPlan::new().input("--gt", &d.join("missing.csv")));
        assert!(e.contains("--gt") && e.contains("missing.csv"), "{e}");
        let e = err(PathPlan::new().output("-o", &d.join("nodir/x.egv")));
        assert!(e.contains("-o") && e.contains("nodir"), "{e}");
        let e = err(PathPlan::new().output("-o", d));
        assert!(e.contains("is a folder"), "{e}");
        PathPlan::new()
            .output_folder("-o", &d.join("new"))
            .check()
            .unwrap();
        let e = err(PathPlan::new().output_folder("-o", &d.join("a/b")));
        assert!(e.contains("-o"), "{e}");
    }
}
