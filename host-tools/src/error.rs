//! The library's errors, typed (`thiserror`): bad input in the user's
//! terms (what and where), the data reader's, the model file's and the
//! writer's errors, a stopped job, and context added on the way up. Only
//! `main` turns them into a message and an exit code.

use std::fmt::Display;
use std::path::PathBuf;

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input or arguments, or a job that cannot run on them: the
    /// message says what and where, in the user's terms.
    #[error("{0}")]
    Input(String),
    /// A command-line flag whose value is out of its range or does not fit
    /// the other flags: the flag, then what is wrong with it.
    #[error("{flag} {msg}")]
    Flag {
        /// The flag as the user types it (`--dt`).
        flag: &'static str,
        /// What it must be, and the value given (`must be > 0 s (got -1)`).
        msg: String,
    },
    /// A data file could not be read (file, line, column).
    #[error(transparent)]
    Data(#[from] DataError),
    /// An output could not be written (nothing half-written is left).
    #[error(transparent)]
    Write(#[from] rovnet_io::atomic::WriteError),
    /// An input could not be read, or is larger than any file of its kind.
    #[error(transparent)]
    Read(#[from] rovnet_io::read::ReadError),
    /// Reading or listing a file.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// A JSON report or model metadata.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A model file that does not load.
    #[error(transparent)]
    Load(#[from] dynnet::LoadError),
    /// Parameters that do not make a model.
    #[error(transparent)]
    Net(#[from] dynnet::NetError),
    /// The report's template.
    #[error(transparent)]
    Template(#[from] minijinja::Error),
    /// A scenario or the closed loop (`rovnet-scenario`).
    #[error(transparent)]
    Scenario(#[from] rovnet_scenario::error::Error),
    /// A job stopped by Ctrl-C, and what it kept.
    #[error(transparent)]
    Interrupted(#[from] Interrupted),
    /// An error with what was being done when it happened.
    #[error("{context}: {source}")]
    Context {
        /// What was being done.
        context: String,
        /// The error that happened while doing it.
        #[source]
        source: Box<Error>,
    },
}

/// A job stopped by Ctrl-C: what it kept. `rovnet` exits with 130
/// (128 + SIGINT) for it, so a script can tell an interrupted run from a
/// finished one.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted (Ctrl-C): {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

impl Error {
    /// The message with every cause below it that it does not already say
    /// (e.g. the system's reason a file could not be created): what `main`
    /// prints.
    pub fn chain(&self) -> String {
        let mut s = self.to_string();
        let mut cur = std::error::Error::source(self);
        while let Some(e) = cur {
            let m = e.to_string();
            if !s.contains(&m) {
                s += ": ";
                s += &m;
            }
            cur = e.source();
        }
        s
    }

    /// Whether this error is an output that was a pipe whose reader has
    /// gone (`rovnet simulate --out - | head`): a quiet end, not an error.
    pub fn is_broken_pipe(&self) -> bool {
        match self {
            Error::Write(w) => w.is_broken_pipe(),
            Error::Io(e) => e.kind() == std::io::ErrorKind::BrokenPipe,
            Error::Context { source, .. } => source.is_broken_pipe(),
            _ => false,
        }
    }

    /// The Ctrl-C stop inside this error's chain, if it is one.
    pub fn interrupted(&self) -> Option<&Interrupted> {
        match self {
            Error::Interrupted(i) => Some(i),
            Error::Context { source, .. } => source.interrupted(),
            _ => None,
        }
    }
}

/// The library's result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An [`Error::Input`] from a format string.
macro_rules! err_ {
    ($($t:tt)*) => {
        $crate::error::Error::Input(format!($($t)*))
    };
}
pub(crate) use err_ as err;

/// Returns an [`Error::Input`] from a format string.
macro_rules! bail_ {
    ($($t:tt)*) => {
        return Err($crate::error::Error::Input(format!($($t)*)))
    };
}
pub(crate) use bail_ as bail;

/// Returns an [`Error::Flag`]: the flag, then a format string saying what
/// is wrong with its value.
macro_rules! flag_bail_ {
    ($flag:literal, $($t:tt)*) => {
        return Err($crate::error::Error::Flag {
            flag: $flag,
            msg: format!($($t)*),
        })
    };
}
pub(crate) use flag_bail_ as flag_bail;

/// Context for an error on the way up: what was being done.
pub trait Context<T> {
    /// With the context `c`.
    fn context<C: Display>(self, c: C) -> Result<T>;
    /// With the context `f()`, computed only on an error.
    fn with_context<C: Display, F: FnOnce() -> C>(self, f: F) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context<C: Display>(self, c: C) -> Result<T> {
        self.map_err(|e| Error::Context {
            context: c.to_string(),
            source: Box::new(e.into()),
        })
    }
    fn with_context<C: Display, F: FnOnce() -> C>(self, f: F) -> Result<T> {
        self.map_err(|e| Error::Context {
            context: f().to_string(),
            source: Box::new(e.into()),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn context<C: Display>(self, c: C) -> Result<T> {
        self.ok_or_else(|| Error::Input(c.to_string()))
    }
    fn with_context<C: Display, F: FnOnce() -> C>(self, f: F) -> Result<T> {
        self.ok_or_else(|| Error::Input(f().to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn context_keeps_the_chain_and_a_stop_is_found_inside_it() {
        let e: Result<()> = Err(Interrupted("kept m.rvnt".into()).into());
        let e = e.context("training").unwrap_err();
        assert_eq!(e.to_string(), "training: interrupted (Ctrl-C): kept m.rvnt");
        assert!(e.interrupted().is_some());
        let e: Result<()> = Err(err!("--dt must be > 0 s (got {})", -1));
        let e = e.with_context(|| "reading a.csv").unwrap_err();
        assert_eq!(e.to_string(), "reading a.csv: --dt must be > 0 s (got -1)");
        assert!(e.interrupted().is_none());
        let f = || -> Result<()> { flag_bail!("--dt", "must be > 0 s (got {})", -1) };
        let e = f().unwrap_err();
        assert!(matches!(e, Error::Flag { flag: "--dt", .. }), "{e:?}");
        assert_eq!(e.to_string(), "--dt must be > 0 s (got -1)");
        assert!(None::<u8>.context("no model given").is_err());
        // The system's reason below a writer's error is printed once.
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file or directory");
        let w = rovnet_io::atomic::WriteError::Create {
            path: "/x/y/m.rvnt".into(),
            dir: "/x/y".into(),
            source: io,
        };
        let e: Result<()> = Err(Error::from(w));
        let e = e.context("writing the model").unwrap_err();
        assert_eq!(
            e.chain(),
            "writing the model: cannot write /x/y/m.rvnt: cannot create a file in /x/y: No such file or directory"
        );
    }
}

/// A bad data file, with where.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The data file.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// A problem at a line (and maybe a column).
    #[error("{path}:{line}:{}{msg}", column.as_ref().map(|c| format!(" column `{c}`:")).unwrap_or_default())]
    At {
        /// The data file.
        path: PathBuf,
        /// The line of the file, counting from 1.
        line: u64,
        /// Column name, when one is to blame.
        column: Option<String>,
        /// What is wrong.
        msg: String,
    },
    /// A vehicle log given as data that `rovnet import`'s defaults cannot
    /// read.
    #[error("{path}: read as a vehicle log with rovnet import's defaults: {msg} (run rovnet import with the options it needs)")]
    Log {
        /// The vehicle log given as data.
        path: PathBuf,
        /// What the import could not read, and why.
        msg: String,
    },
    /// Columns a command needs are absent.
    #[error("{path}: missing column(s) {missing} (the file has: {have})")]
    MissingColumns {
        /// The data file.
        path: PathBuf,
        /// The absent columns' names, comma-separated.
        missing: String,
        /// Comma-separated names present.
        have: String,
    },
}
