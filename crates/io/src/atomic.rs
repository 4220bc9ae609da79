//! Atomic output files that never replace a device, FIFO, symlink or
//! open descriptor.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Why an output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The output path is a directory.
    #[error("cannot write {0}: it is a directory")]
    IsDirectory(PathBuf),
    /// An output directory's path is a file.
    #[error("cannot write into {0}: it is not a directory")]
    NotADirectory(PathBuf),
    /// Symbolic links nest too deep (or loop).
    #[error("cannot write {0}: too many levels of symbolic links")]
    LinkLoop(PathBuf),
    /// The directory does not take a new file.
    #[error("cannot write {path}: cannot create a file in {dir}")]
    Create {
        /// The file that was to be written.
        path: PathBuf,
        /// The directory (of `path`) that refused a new file.
        dir: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// An output directory could not be made.
    #[error("{flag} {}: cannot create the directory", .path.display())]
    CreateDir {
        /// The output's flag, e.g. `--plots`.
        flag: String,
        /// The directory as given.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// Writing, syncing or renaming failed.
    #[error("cannot write {path}")]
    Io {
        /// The file that was to be written.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// An output is one of the command's inputs (the same file, by device
    /// and inode, whatever the names).
    #[error("{output_flag} {} is the same file as {input_flag} {}: an output never replaces an input (choose another {output_flag})", .output.display(), .input.display())]
    SameAsInput {
        /// The output's flag, e.g. `--out`.
        output_flag: String,
        /// The output as given.
        output: PathBuf,
        /// The input's flag, e.g. `--data`.
        input_flag: String,
        /// The input as given.
        input: PathBuf,
    },
    /// Two outputs of one command are the same file.
    #[error("{first_flag} {} and {second_flag} {} are the same file: each output needs its own", .first.display(), .second.display())]
    SameOutput {
        /// The first output's flag.
        first_flag: String,
        /// The first output as given.
        first: PathBuf,
        /// The second output's flag.
        second_flag: String,
        /// The second output as given.
        second: PathBuf,
    },
}

impl WriteError {
    /// Whether the output was a pipe whose reader has gone (a quiet end, as
    /// `head` expects, not an error to report).
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, WriteError::Io { source, .. } if source.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// Where the bytes for an output path go.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A regular file (or none yet): written atomically at this path (a
    /// symlink's final target).
    Atomic(PathBuf),
    /// A device, FIFO or socket: written through, in place.
    Through(PathBuf),
    /// One of this process's open file descriptors, named through
    /// `/proc/self/fd` (`/dev/stdout`, `/dev/stderr`, `/dev/fd/N`, `-` for a
    /// CSV): written through that descriptor, at its offset and with its
    /// flags (appending after `>>`), never replaced, whatever file is
    /// behind it.
    Fd(i32),
}

/// The descriptor `p` names when it is an entry of this process's
/// `/proc/self/fd` (under any of its names: `/dev/fd/N`, `/proc/PID/fd/N`).
fn own_fd(p: &Path) -> Option<i32> {
    let n: i32 = p.file_name()?.to_str()?.parse().ok()?;
    let parent = p.parent()?;
    let fd_dirs = [
        PathBuf::from("/proc/self/fd"),
        PathBuf::from("/dev/fd"),
        PathBuf::from(format!("/proc/{}/fd", std::process::id())),
    ];
    if fd_dirs.iter().any(|d| d == parent) {
        return Some(n);
    }
    let real = std::fs::canonicalize(parent).ok()?;
    fd_dirs.contains(&real).then_some(n)
}

/// Follows symlinks from `path` and says how to write there.
pub fn target(path: &Path) -> Result<Target, WriteError> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        if let Some(fd) = own_fd(&p) {
            return Ok(Target::Fd(fd));
        }
        let meta = match std::fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(_) => return Ok(Target::Atomic(p)),
        };
        let ft = meta.file_type();
        if ft.is_symlink() {
            let link = std::fs::read_link(&p).map_err(|source| WriteError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            p = if link.is_absolute() {
                link
            } else {
                p.parent().unwrap_or(Path::new(".")).join(link)
            };
            continue;
        }
        if ft.is_dir() {
            return Err(WriteError::IsDirectory(path.to_path_buf()));
        }
        return Ok(if ft.is_file() {
            Target::Atomic(p)
        } else {
            Target::Through(p)
        });
    }
    Err(WriteError::LinkLoop(path.to_path_buf()))
}

/// Opens a device, FIFO or own descriptor for writing through (never
/// truncating: a descriptor keeps its offset and flags).
pub(crate) fn open_through(t: &Target) -> std::io::Result<Box<dyn Write>> {
    Ok(match t {
        Target::Fd(1) => Box::new(std::io::stdout()),
        Target::Fd(2) => Box::new(std::io::stderr()),
        Target::Fd(n) => Box::new(
            std::fs::OpenOptions::new()
                .append(true)
                .open(format!("/proc/self/fd/{n}"))?,
        ),
        Target::Through(p) | Target::Atomic(p) => {
            Box::new(std::fs::OpenOptions::new().write(true).open(p)?)
        }
    })
}

/// Temporary files of writes in progress, removed by the signal handler.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Removes the temporary files and staging directories of unfinished
/// writes (the signal handler calls this before exiting).
pub fn remove_temporaries() {
    if let Ok(mut live) = LIVE.lock() {
        for p in live.drain(..) {
            if std::fs::symlink_metadata(&p).is_ok_and(|m| m.is_dir()) {
                let _ = std::fs::remove_dir_all(p);
            } else {
                let _ = std::fs::remove_file(p);
            }
        }
    }
}

/// Records (`on`) or forgets a temporary file or staging directory that a
/// stop must remove.
pub(crate) fn track(p: &Path, on: bool) {
    if let Ok(mut live) = LIVE.lock() {
        if on {
            live.push(p.to_path_buf());
        } else {
            live.retain(|q| q != p);
        }
    }
}

/// Checks, before long work, that `path` can be written: its directory
/// takes a new file (created and removed at once), or it is a device or
/// FIFO that opens for writing... without writing to it.
pub fn check_writable(path: &Path) -> Result<(), WriteError> {
    match target(path)? {
        Target::Through(_) | Target::Fd(_) => Ok(()),
        Target::Atomic(p) => {
            let dir = dir_of(&p);
            tempfile::Builder::new()
                .prefix(".rovnet-check-")
                .tempfile_in(&dir)
                .map(drop)
                .map_err(|e| WriteError::Create {
                    path: path.to_path_buf(),
                    dir,
                    source: plain(e),
                })
        }
    }
}

/// The system's reason without tempfile's "at path …" of a temporary
/// file the user never named.
pub(crate) fn plain(e: std::io::Error) -> std::io::Error {
    if e.get_ref().is_none() {
        return e;
    }
    match e.kind() {
        std::io::ErrorKind::NotFound => {
            std::io::Error::new(e.kind(), "the directory does not exist")
        }
        kind => std::io::Error::from(kind),
    }
}

pub(crate) fn dir_of(p: &Path) -> PathBuf {
    match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes whatever `fill` produces to `path`: atomically for a regular
/// file (mode 0666 less the umask, as any new file), through for a
/// device or FIFO; a symlink is followed, never replaced.
pub fn write_with<F>(path: &Path, fill: F) -> Result<(), WriteError>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let io = |e| WriteError::Io {
        path: path.to_path_buf(),
        source: plain(e),
    };
    match target(path)? {
        t @ (Target::Through(_) | Target::Fd(_)) => {
            let f = open_through(&t).map_err(io)?;
            let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
            fill(&mut w).map_err(io)?;
            w.flush().map_err(io)
        }
        Target::Atomic(p) => {
            let dir = dir_of(&p);
            let mut b = tempfile::Builder::new();
            b.prefix(".rovnet-").suffix(".tmp");
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                b.permissions(std::fs::Permissions::from_mode(0o666));
            }
            let tmp = b.tempfile_in(&dir).map_err(|e| WriteError::Create {
                path: path.to_path_buf(),
                dir: dir.clone(),
                source: plain(e),
            })?;
            let tmp_path = tmp.path().to_path_buf();
            track(&tmp_path, true);
            let result = (|| {
                {
                    let mut w = std::io::BufWriter::with_capacity(1 << 16, tmp.as_file());
                    fill(&mut w)?;
                    w.flush()?;
                }
                tmp.as_file().sync_all()?;
                tmp.persist(&p).map(drop).map_err(|e| e.error)
            })();
            track(&tmp_path, false);
            result.map_err(io)
        }
    }
}

/// Writes `bytes` to `path` ([`write_with`]).
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_with(path, |w| w.write_all(bytes))
}

/// Writes `rows` of numbers under a CSV `header`, atomically, each value
/// in the shortest form that reads back to the same `f64` (the log format
/// of both `rovnet` and `rovnet-sim`).
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<(), WriteError> {
    write_with(path, |w| {
        writeln!(w, "{}", header.join(","))?;
        let mut buf = ryu::Buffer::new();
        let mut line = String::with_capacity(header.len() * 12);
        for row in rows {
            line.clear();
            for (j, v) in row.iter().enumerate() {
                if j > 0 {
                    line.push(',');
                }
                line.push_str(buf.format(*v));
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_file_is_replaced_whole_and_a_symlink_is_followed() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("model.rvnt");
        write_bytes(&f, b"one").unwrap();
        write_bytes(&f, b"two").unwrap();
        assert_eq!(std::fs::read(&f).unwrap(), b"two");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&f).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode & 0o644, 0o644, "{mode:o}: readable like any new file");
            let link = d.path().join("link.rvnt");
            std::os::unix::fs::symlink("model.rvnt", &link).unwrap();
            write_bytes(&link, b"three").unwrap();
            assert!(std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink());
            assert_eq!(std::fs::read(&f).unwrap(), b"three");
            // A dangling link creates its target.
            let dangling = d.path().join("dangling");
            std::os::unix::fs::symlink("made.csv", &dangling).unwrap();
            write_bytes(&dangling, b"x").unwrap();
            assert!(std::fs::symlink_metadata(&dangling)
                .unwrap()
                .file_type()
                .is_symlink());
            assert_eq!(std::fs::read(d.path().join("made.csv")).unwrap(), b"x");
            // A loop is an error.
            let a = d.path().join("a");
            std::os::unix::fs::symlink("b", &a).unwrap();
            std::os::unix::fs::symlink("a", d.path().join("b")).unwrap();
            assert!(matches!(
                write_bytes(&a, b"x"),
                Err(WriteError::LinkLoop(_))
            ));
        }
        // Nothing is left behind.
        let names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    }

    #[test]
    fn a_directory_is_an_error_and_a_device_is_written_through() {
        let d = tempfile::tempdir().unwrap();
        let e = write_bytes(d.path(), b"x").unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        #[cfg(unix)]
        {
            let null = Path::new("/dev/null");
            assert_eq!(target(null).unwrap(), Target::Through(null.to_path_buf()));
            write_bytes(null, b"discarded").unwrap();
            assert!(!std::fs::metadata(null).unwrap().file_type().is_file());
        }
    }

    #[test]
    fn a_missing_directory_is_found_before_any_work() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("nodir/model.rvnt");
        let e = check_writable(&p).unwrap_err().to_string();
        assert!(e.contains("nodir"), "{e}");
        assert!(check_writable(&d.path().join("ok.rvnt")).is_ok());
        assert!(!d.path().join("ok.rvnt").exists());
    }
}
