//! A command's outputs, committed together or not at all.
//!
//! A command declares its inputs and outputs before any work
//! ([`Outputs::inputs`], [`Outputs::file`], [`Outputs::dir`]): each output
//! is checked then — its directory takes a new file, it is none of the
//! inputs and no other output (by device and inode after links are
//! resolved, not by name; the error names both flags). The command writes
//! each output at its *staged* path ([`Outputs::path`]: the same file name
//! in a private `.rovnet-*.tmp` directory beside the target, on the same
//! file system; for a device, FIFO or descriptor, in the system's
//! temporary directory) and reads it back from there if it needs to.
//! [`Outputs::commit`] renames everything into place once the whole
//! command has succeeded (all or none: `outputs/commit.rs`); dropping an
//! [`Outputs`] instead — an error, a stop — removes every staged file, so
//! the user's earlier files stay exactly as they were, and a signal that
//! ends the process removes them too.
//!
//! A checkpoint is the exception ([`Outputs::in_place`]): it is checked
//! like any output but written in place (atomically) while the job runs,
//! since one that appeared only at the end could not resume a job that
//! was killed.

mod commit;

/// Whether this process has committed outputs (what a stop then says).
static COMMITTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether this process has committed any outputs.
pub fn committed() -> bool {
    COMMITTED.load(std::sync::atomic::Ordering::SeqCst)
}

use crate::atomic::{dir_of, plain, target, track, Target, WriteError};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file's identity: device and inode of what a path names after links
/// are followed (on other systems than Unix: its canonical path).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct FileId(#[cfg(unix)] (u64, u64), #[cfg(not(unix))] PathBuf);

/// The identity of the file `p` names, if it exists.
pub(crate) fn identity(p: &Path) -> Option<FileId> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(p)
            .ok()
            .map(|m| FileId((m.dev(), m.ino())))
    }
    #[cfg(not(unix))]
    {
        std::fs::canonicalize(p).ok().map(FileId)
    }
}

/// The identity of what a write target names, if it exists.
fn target_identity(t: &Target) -> Option<FileId> {
    match t {
        Target::Atomic(p) | Target::Through(p) => identity(p),
        Target::Fd(n) => identity(Path::new(&format!("/proc/self/fd/{n}"))),
    }
}

/// One declared output, by index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Out(usize);

#[derive(Debug)]
struct Input {
    flag: String,
    path: PathBuf,
    id: FileId,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// One file, staged.
    File,
    /// A directory of files, staged as a directory.
    Dir,
    /// Written in place by the job (a checkpoint): checked only.
    InPlace,
}

#[derive(Debug)]
struct Slot {
    flag: String,
    /// As the user gave it (what messages show).
    path: PathBuf,
    kind: Kind,
    /// Where the job writes it.
    staged: PathBuf,
    /// The final path (a regular file's or directory's, links resolved,
    /// its directory canonical), or the device or descriptor.
    target: Target,
    discarded: bool,
}

/// What a staging directory stages.
#[derive(Debug, PartialEq, Eq)]
enum Stages {
    /// The output files of this (canonical) directory; it is in it.
    FilesIn(PathBuf),
    /// Devices, FIFOs and descriptors; it is in the system's temporary
    /// directory.
    Streams,
    /// One output directory's files; it is in that directory.
    Directory,
}

/// A private staging directory.
#[derive(Debug)]
struct Staging {
    stages: Stages,
    tmp: tempfile::TempDir,
}

/// The inputs and outputs of one command (see the module docs).
#[derive(Debug, Default)]
pub struct Outputs {
    inputs: Vec<Input>,
    slots: Vec<Slot>,
    stagings: Vec<Staging>,
    /// Directories created for output directories' missing parents,
    /// removed again (when empty) if nothing is committed.
    created: Vec<PathBuf>,
}

impl Drop for Outputs {
    fn drop(&mut self) {
        for s in self.stagings.drain(..) {
            track(s.tmp.path(), false);
            drop(s.tmp);
        }
        for d in self.created.drain(..).rev() {
            let _ = std::fs::remove_dir(d);
        }
    }
}

/// The canonical form of `p`'s directory joined with its name: the same
/// file under every name of its directory.
fn resolved(p: &Path) -> Result<PathBuf, WriteError> {
    let dir = dir_of(p);
    let real = std::fs::canonicalize(&dir).map_err(|e| WriteError::Create {
        path: p.to_path_buf(),
        dir: dir.clone(),
        source: if e.kind() == std::io::ErrorKind::NotFound {
            std::io::Error::new(e.kind(), "the directory does not exist")
        } else {
            e
        },
    })?;
    Ok(match p.file_name() {
        Some(n) => real.join(n),
        None => real,
    })
}

impl Outputs {
    /// No inputs or outputs yet.
    pub fn new() -> Outputs {
        Outputs::default()
    }

    /// Records the files given with `flag` as inputs: no output may be one
    /// of them. A path that does not exist is skipped (reading it is the
    /// error).
    pub fn inputs<P: AsRef<Path>>(&mut self, flag: &str, paths: impl IntoIterator<Item = P>) {
        for p in paths {
            let p = p.as_ref();
            if let Some(id) = identity(p) {
                self.inputs.push(Input {
                    flag: flag.into(),
                    path: p.to_path_buf(),
                    id,
                });
            }
        }
    }

    /// The staging directory for output files in the canonical directory
    /// `dir` (`None`: streams), made on first use.
    fn staging(&mut self, dir: Option<&Path>, path: &Path) -> Result<PathBuf, WriteError> {
        let stages = dir.map_or(Stages::Streams, |d| Stages::FilesIn(d.to_path_buf()));
        if let Some(s) = self.stagings.iter().find(|s| s.stages == stages) {
            return Ok(s.tmp.path().to_path_buf());
        }
        let mut b = tempfile::Builder::new();
        b.prefix(".rovnet-").suffix(".tmp");
        let made = match dir {
            Some(d) => b.tempdir_in(d),
            None => b.tempdir(),
        };
        let tmp = made.map_err(|e| WriteError::Create {
            path: path.to_path_buf(),
            dir: dir.map_or_else(std::env::temp_dir, Path::to_path_buf),
            source: plain(e),
        })?;
        track(tmp.path(), true);
        let p = tmp.path().to_path_buf();
        self.stagings.push(Staging { stages, tmp });
        Ok(p)
    }

    /// An error when the output `path` (given with `flag`, resolved to `t`)
    /// is an input, or (a file or directory, not a stream) another output.
    fn check_new(&self, flag: &str, path: &Path, t: &Target) -> Result<(), WriteError> {
        let id = target_identity(t);
        if let Some(i) = id
            .as_ref()
            .and_then(|id| self.inputs.iter().find(|i| i.id == *id))
        {
            return Err(WriteError::SameAsInput {
                output_flag: flag.into(),
                output: path.to_path_buf(),
                input_flag: i.flag.clone(),
                input: i.path.clone(),
            });
        }
        let Target::Atomic(final_path) = t else {
            // A stream takes several outputs one after another.
            return Ok(());
        };
        for s in &self.slots {
            let Target::Atomic(other) = &s.target else {
                continue;
            };
            // A file inside an output directory is checked against that
            // directory's files at the commit, when they are known.
            if other == final_path || id.is_some() && id == identity(other) {
                return Err(WriteError::SameOutput {
                    first_flag: s.flag.clone(),
                    first: s.path.clone(),
                    second_flag: flag.into(),
                    second: path.to_path_buf(),
                });
            }
        }
        Ok(())
    }

    /// Declares the output file `path` (given with `flag`), checked: its
    /// directory takes a new file, and it is no input and no other output.
    pub fn file(&mut self, flag: &str, path: &Path) -> Result<Out, WriteError> {
        let t = match target(path)? {
            Target::Atomic(p) => Target::Atomic(resolved(&p)?),
            t => t,
        };
        self.check_new(flag, path, &t)?;
        let name = path
            .file_name()
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("output"));
        let staged = match &t {
            Target::Atomic(p) => {
                let dir = dir_of(p);
                self.staging(Some(&dir), path)?
                    .join(p.file_name().unwrap_or_default())
            }
            _ => {
                // Streams: one subdirectory per output, the name kept.
                let sub = self.staging(None, path)?.join(self.slots.len().to_string());
                std::fs::create_dir(&sub).map_err(|source| WriteError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
                sub.join(name)
            }
        };
        self.slots.push(Slot {
            flag: flag.into(),
            path: path.to_path_buf(),
            kind: Kind::File,
            staged,
            target: t,
            discarded: false,
        });
        Ok(Out(self.slots.len() - 1))
    }

    /// [`Outputs::file`] for a CSV: `-` is standard output.
    pub fn csv(&mut self, flag: &str, path: &Path) -> Result<Out, WriteError> {
        if path == Path::new("-") {
            return self.file(flag, Path::new("/dev/stdout"));
        }
        self.file(flag, path)
    }

    /// Declares the output directory `path` (given with `flag`; made, with
    /// any missing parent, if missing — and removed again if nothing is
    /// committed): the job writes its files under [`Outputs::path`], and
    /// the commit puts each at the same place under `path`, beside what
    /// the directory already holds.
    pub fn dir(&mut self, flag: &str, path: &Path) -> Result<Out, WriteError> {
        match std::fs::metadata(path) {
            Ok(m) if !m.is_dir() => return Err(WriteError::NotADirectory(path.to_path_buf())),
            Ok(_) => {}
            Err(_) if std::fs::symlink_metadata(path).is_ok() => {
                return Err(WriteError::NotADirectory(path.to_path_buf()))
            }
            Err(_) => {
                let mut missing = vec![];
                let mut a = path;
                while !a.as_os_str().is_empty() && std::fs::symlink_metadata(a).is_err() {
                    missing.push(a.to_path_buf());
                    a = a.parent().unwrap_or(Path::new(""));
                }
                // Recorded first: a parent made before a failure goes too.
                self.created.extend(missing.into_iter().rev());
                std::fs::create_dir_all(path).map_err(|source| WriteError::CreateDir {
                    flag: flag.into(),
                    path: path.to_path_buf(),
                    source,
                })?;
            }
        }
        let real = std::fs::canonicalize(path).map_err(|source| WriteError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        if let Some(i) = self
            .inputs
            .iter()
            .find(|i| std::fs::canonicalize(&i.path).is_ok_and(|p| p == real))
        {
            return Err(WriteError::SameAsInput {
                output_flag: flag.into(),
                output: path.to_path_buf(),
                input_flag: i.flag.clone(),
                input: i.path.clone(),
            });
        }
        for s in &self.slots {
            if let Target::Atomic(other) = &s.target {
                let nested =
                    s.kind == Kind::Dir && (other.starts_with(&real) || real.starts_with(other));
                if *other == real || nested {
                    return Err(WriteError::SameOutput {
                        first_flag: s.flag.clone(),
                        first: s.path.clone(),
                        second_flag: flag.into(),
                        second: path.to_path_buf(),
                    });
                }
            }
        }
        // Inside it: the same file system as the files it will hold.
        let tmp = tempfile::Builder::new()
            .prefix(".rovnet-")
            .suffix(".tmp")
            .tempdir_in(&real)
            .map_err(|e| WriteError::Create {
                path: path.to_path_buf(),
                dir: path.to_path_buf(),
                source: plain(e),
            })?;
        track(tmp.path(), true);
        let staged = tmp.path().to_path_buf();
        self.stagings.push(Staging {
            stages: Stages::Directory,
            tmp,
        });
        self.slots.push(Slot {
            flag: flag.into(),
            path: path.to_path_buf(),
            kind: Kind::Dir,
            staged,
            target: Target::Atomic(real),
            discarded: false,
        });
        Ok(Out(self.slots.len() - 1))
    }

    /// Checks the output `path` that the job writes in place (a checkpoint:
    /// see the module docs) as [`Outputs::file`] checks one; it may be an
    /// input given with the same `flag` (a checkpoint resumed from is read,
    /// then rewritten).
    pub fn in_place(&mut self, flag: &str, path: &Path) -> Result<(), WriteError> {
        let t = match target(path)? {
            Target::Atomic(p) => Target::Atomic(resolved(&p)?),
            t => t,
        };
        let id = target_identity(&t);
        let own: Vec<Input> = {
            let (own, rest): (Vec<Input>, Vec<Input>) = std::mem::take(&mut self.inputs)
                .into_iter()
                .partition(|i| i.flag == flag && Some(&i.id) == id.as_ref());
            self.inputs = rest;
            own
        };
        let checked = self.check_new(flag, path, &t);
        self.inputs.extend(own);
        checked?;
        crate::atomic::check_writable(path)?;
        self.slots.push(Slot {
            flag: flag.into(),
            path: path.to_path_buf(),
            kind: Kind::InPlace,
            staged: path.to_path_buf(),
            target: t,
            discarded: false,
        });
        Ok(())
    }

    /// Where the job writes (and may read back) the output `o`.
    pub fn path(&self, o: Out) -> &Path {
        &self.slots[o.0].staged
    }

    /// The path as the user gave it of output `o`.
    pub fn given(&self, o: Out) -> &Path {
        &self.slots[o.0].path
    }

    /// Whether output `o` goes to a regular file (not a device, FIFO or
    /// descriptor).
    pub fn is_file(&self, o: Out) -> bool {
        matches!(self.slots[o.0].target, Target::Atomic(_))
    }

    /// `p` as the user will find it: a staged path (or one under a staged
    /// directory) becomes the output's path as given; any other path is
    /// returned as it is.
    pub fn shown(&self, p: &Path) -> PathBuf {
        for s in &self.slots {
            if s.kind == Kind::InPlace {
                continue;
            }
            if let Ok(rest) = p.strip_prefix(&s.staged) {
                return if rest.as_os_str().is_empty() {
                    s.path.clone()
                } else {
                    s.path.join(rest)
                };
            }
        }
        p.to_path_buf()
    }

    /// Writes output `o` (staged) with what `fill` produces; a second write
    /// replaces the first.
    pub fn write_with<F>(&self, o: Out, fill: F) -> Result<(), WriteError>
    where
        F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
    {
        crate::atomic::write_with(self.path(o), fill)
    }

    /// Writes `bytes` as output `o` (staged).
    pub fn write(&self, o: Out, bytes: &[u8]) -> Result<(), WriteError> {
        self.write_with(o, |w| w.write_all(bytes))
    }

    /// Drops output `o` from this run: what was staged for it is removed,
    /// and the commit leaves the user's file as it is.
    pub fn discard(&mut self, o: Out) {
        let s = &mut self.slots[o.0];
        if s.kind == Kind::InPlace {
            return;
        }
        s.discarded = true;
        if s.kind == Kind::Dir {
            let _ = std::fs::remove_dir_all(&s.staged);
        } else {
            let _ = std::fs::remove_file(&s.staged);
        }
    }
}

#[cfg(test)]
mod tests;
