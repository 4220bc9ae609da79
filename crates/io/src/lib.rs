//! I/O that both std binaries (`rovnet`, `rovnet-sim`) share:
//!
//! * [`atomic`]: output files written through a temporary file and a
//!   rename, so a reader or a crash sees the old file or the whole new one —
//!   and never replacing what is not a regular file: a symlink is followed
//!   (the link stays, its target is replaced), a device, FIFO or socket is
//!   written through, a directory is an error.
//! * [`columns`]: the CSV column names of every log, in SNAME notation.
//! * [`signals`]: one handler for Ctrl-C (SIGINT), SIGTERM and SIGHUP. A
//!   long job that asked for a [`signals::stop_flag`] is told to stop
//!   cleanly; otherwise (or at a second signal) the temporary files of
//!   unfinished writes are removed and the process exits with 130.
#![warn(missing_docs)]

pub mod atomic;
pub mod columns;
pub mod signals;
