//! The commit: every staged output put into place together, or none.
//!
//! 1. Each output's target is resolved again (links followed; an output
//!    directory's files one by one) and checked once more against the
//!    inputs and the other outputs, now that every file is known (a
//!    report named like one of the figures).
//! 2. Under an exclusive lock (`flock`) on every directory written, so
//!    that two runs writing the same files commit one after the other and
//!    never interleave (a model from one, its JSON from the other), and
//!    with the signal handler held off until the commit is done:
//! 3. devices, FIFOs and descriptors are written first (a full disk or a
//!    closed pipe there stops the commit before any file is replaced);
//! 4. then the files are renamed into place in the order they were
//!    declared (a command declares last the file that records the others,
//!    its JSON report), the files of a directory in name order with JSON
//!    files last. Each file replaced is first hard-linked aside, so that if
//!    a rename fails every file renamed so far is put back.

use super::{identity, Kind, Outputs};
use crate::atomic::{open_through, target, Target, WriteError};
use std::path::{Path, PathBuf};

/// One file (or directory) to put into place.
#[derive(Debug)]
struct Action {
    /// The output it belongs to.
    slot: usize,
    /// The staged file.
    from: PathBuf,
    /// Where it goes.
    to: Target,
    /// Its final path as the user would name it.
    shown: PathBuf,
}

/// What a rename did, to undo it.
#[derive(Debug)]
enum Done {
    /// `to` existed; its old content is hard-linked at `backup` (none:
    /// the file system has no hard links).
    Replaced {
        to: PathBuf,
        backup: Option<PathBuf>,
    },
    /// `to` did not exist.
    Created { to: PathBuf },
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> WriteError + '_ {
    move |source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Sorted names in `dir`, JSON files last.
fn entries(dir: &Path) -> Result<Vec<PathBuf>, WriteError> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .map(|e| e.map(|e| e.path()))
        .collect::<Result<_, _>>()
        .map_err(io(dir))?;
    v.sort_by_key(|p| (p.extension().is_some_and(|e| e == "json"), p.clone()));
    Ok(v)
}

impl Outputs {
    /// The staged files of a directory output under `staged`, going to
    /// `final_dir` (shown as `shown`): a subdirectory the target lacks goes
    /// whole.
    fn walk(
        &self,
        slot: usize,
        staged: &Path,
        final_dir: &Path,
        shown: &Path,
        out: &mut Vec<Action>,
    ) -> Result<(), WriteError> {
        for from in entries(staged)? {
            let name = from.file_name().unwrap_or_default();
            let (to, shown) = (final_dir.join(name), shown.join(name));
            let is_dir = std::fs::symlink_metadata(&from).is_ok_and(|m| m.is_dir());
            if is_dir {
                match std::fs::metadata(&to) {
                    Ok(m) if m.is_dir() => self.walk(slot, &from, &to, &shown, out)?,
                    Ok(_) => return Err(WriteError::NotADirectory(shown)),
                    Err(_) => out.push(Action {
                        slot,
                        from,
                        to: Target::Atomic(to),
                        shown,
                    }),
                }
            } else {
                let t = match target(&to).map_err(|e| match e {
                    WriteError::IsDirectory(_) => WriteError::IsDirectory(shown.clone()),
                    e => e,
                })? {
                    Target::Atomic(p) => Target::Atomic(super::resolved(&p)?),
                    t => t,
                };
                out.push(Action {
                    slot,
                    from,
                    to: t,
                    shown,
                });
            }
        }
        Ok(())
    }

    /// Everything staged, where it goes.
    fn actions(&self) -> Result<Vec<Action>, WriteError> {
        let mut out = vec![];
        for (i, s) in self.slots.iter().enumerate() {
            if s.discarded || std::fs::symlink_metadata(&s.staged).is_err() {
                continue; // not written: the user's file stays as it is
            }
            match s.kind {
                Kind::InPlace => {}
                Kind::File => {
                    let to = match target(&s.path)? {
                        Target::Atomic(p) => Target::Atomic(super::resolved(&p)?),
                        t => t,
                    };
                    out.push(Action {
                        slot: i,
                        from: s.staged.clone(),
                        to,
                        shown: s.path.clone(),
                    });
                }
                Kind::Dir => {
                    let Target::Atomic(d) = &s.target else {
                        continue;
                    };
                    self.walk(i, &s.staged, d, &s.path, &mut out)?;
                }
            }
        }
        Ok(out)
    }

    /// Errors for an action that would replace an input, and for two that
    /// would write the same file.
    fn validate(&self, actions: &[Action]) -> Result<(), WriteError> {
        let mut seen: Vec<(PathBuf, Option<super::FileId>, usize, &Path)> = vec![];
        for a in actions {
            let flag = &self.slots[a.slot].flag;
            let id = super::target_identity(&a.to);
            if let Some(i) = id
                .as_ref()
                .and_then(|id| self.inputs.iter().find(|i| i.id == *id))
            {
                return Err(WriteError::SameAsInput {
                    output_flag: flag.clone(),
                    output: a.shown.clone(),
                    input_flag: i.flag.clone(),
                    input: i.path.clone(),
                });
            }
            let Target::Atomic(to) = &a.to else {
                continue;
            };
            let clash = seen.iter().find(|(p, pid, _, _)| {
                p == to || to.starts_with(p) || p.starts_with(to) || id.is_some() && *pid == id
            });
            if let Some((_, _, slot, shown)) = clash {
                return Err(WriteError::SameOutput {
                    first_flag: self.slots[*slot].flag.clone(),
                    first: shown.to_path_buf(),
                    second_flag: flag.clone(),
                    second: a.shown.clone(),
                });
            }
            seen.push((to.clone(), id, a.slot, &a.shown));
        }
        Ok(())
    }

    /// The staging directory that holds `from` (where a replaced file's
    /// backup link goes: the same file system).
    fn staging_of(&self, from: &Path) -> Option<&Path> {
        self.stagings
            .iter()
            .map(|s| s.tmp.path())
            .find(|d| from.starts_with(d))
    }

    /// Puts every staged output into place, or none of them (see the
    /// module docs); an output the job did not write is left as it is.
    pub fn commit(mut self) -> Result<(), WriteError> {
        let actions = self.actions()?;
        self.validate(&actions)?;
        let _held = crate::signals::committing();
        let _locks = lock_dirs(&actions);
        for a in &actions {
            if let t @ (Target::Through(_) | Target::Fd(_)) = &a.to {
                if *t == Target::Fd(1) {
                    crate::pipe::taken();
                }
                let fail = io(&a.shown);
                let mut r = std::fs::File::open(&a.from).map_err(&fail)?;
                let mut w = open_through(t).map_err(&fail)?;
                std::io::copy(&mut r, &mut w).map_err(&fail)?;
                w.flush().map_err(&fail)?;
            }
        }
        let mut done: Vec<Done> = vec![];
        for (k, a) in actions.iter().enumerate() {
            let Target::Atomic(to) = &a.to else {
                continue;
            };
            let existed = std::fs::symlink_metadata(to).is_ok();
            let backup = if existed {
                self.staging_of(&a.from).and_then(|d| {
                    let b = d.join(format!(".rovnet-old-{k}"));
                    std::fs::hard_link(to, &b).ok().map(|_| b)
                })
            } else {
                None
            };
            match std::fs::rename(&a.from, to) {
                Ok(()) => done.push(if existed {
                    Done::Replaced {
                        to: to.clone(),
                        backup,
                    }
                } else {
                    Done::Created { to: to.clone() }
                }),
                Err(e) => {
                    rollback(done);
                    return Err(io(&a.shown)(e));
                }
            }
        }
        sync_dirs(&actions);
        super::COMMITTED.store(true, std::sync::atomic::Ordering::SeqCst);
        // Directories made for the outputs now hold them.
        self.created.clear();
        Ok(())
    }
}

use std::io::Write as _;

/// Undoes the renames done so far, latest first.
fn rollback(done: Vec<Done>) {
    for d in done.into_iter().rev() {
        match d {
            Done::Replaced {
                to,
                backup: Some(b),
            } => {
                let _ = std::fs::rename(b, to);
            }
            Done::Replaced { backup: None, .. } => {}
            Done::Created { to } => {
                if std::fs::symlink_metadata(&to).is_ok_and(|m| m.is_dir()) {
                    let _ = std::fs::remove_dir_all(to);
                } else {
                    let _ = std::fs::remove_file(to);
                }
            }
        }
    }
}

/// The directories the renames write into, once each.
fn dirs(actions: &[Action]) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = actions
        .iter()
        .filter_map(|a| match &a.to {
            Target::Atomic(p) => Some(crate::atomic::dir_of(p)),
            _ => None,
        })
        .collect();
    v.sort();
    v.dedup();
    v
}

/// Exclusive locks on the directories written, taken in one order (by
/// device and inode) so that two commits never wait on each other.
fn lock_dirs(actions: &[Action]) -> Vec<std::fs::File> {
    let mut ds: Vec<(Option<super::FileId>, PathBuf)> = dirs(actions)
        .into_iter()
        .map(|d| (identity(&d), d))
        .collect();
    ds.sort();
    ds.dedup_by(|a, b| a.0.is_some() && a.0 == b.0);
    ds.into_iter()
        .filter_map(|(_, d)| {
            let f = std::fs::File::open(&d).ok()?;
            #[cfg(unix)]
            {
                // A file system without locks (some network ones) commits
                // unlocked.
                let _ = rustix::fs::flock(&f, rustix::fs::FlockOperation::LockExclusive);
            }
            Some(f)
        })
        .collect()
}

/// Makes the renames durable (a crash after the commit keeps them).
fn sync_dirs(actions: &[Action]) {
    for d in dirs(actions) {
        if let Ok(f) = std::fs::File::open(&d) {
            let _ = f.sync_all();
        }
    }
}
