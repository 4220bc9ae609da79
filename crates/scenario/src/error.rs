//! What can go wrong with a scenario: a file that does not parse or says
//! something impossible (with the file and line), a file that cannot be
//! read, a log that cannot be written, the plant failing mid-run.

/// A scenario's error.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad scenario input, or the run failing on it: what and where.
    #[error("{0}")]
    Input(String),
    /// A file that cannot be read.
    #[error("{what}: {source}")]
    Read {
        /// Which file, and what it is for.
        what: String,
        /// The system's reason the file cannot be read.
        #[source]
        source: std::io::Error,
    },
    /// The log could not be written (nothing half-written is left).
    #[error(transparent)]
    Write(#[from] rovnet_io::atomic::WriteError),
    /// A file too large for what it is to be, or unreadable.
    #[error(transparent)]
    Limited(#[from] rovnet_io::read::ReadError),
}

/// A scenario's result.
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
