//! I/O that both std binaries (`rovnet`, `rovnet-sim`) share:
//!
//! * [`outputs`]: a command's inputs and outputs declared and checked
//!   before any work (no output is an input or another output, by device
//!   and inode), the outputs staged and committed together at the end or
//!   not at all.
//! * [`atomic`]: one output file written through a temporary file and a
//!   rename, so a reader or a crash sees the old file or the whole new one —
//!   and never replacing what is not a regular file: a symlink is followed
//!   (the link stays, its target is replaced), a device, FIFO, socket or
//!   open descriptor (`/dev/stdout`) is written through, a directory is an
//!   error.
//! * [`read`]: inputs read with a size limit checked first.
//! * [`pipe`]: standard output that ends quietly at a closed pipe.
//! * [`columns`]: the CSV column names of every log, in SNAME notation.
//! * [`signals`]: one handler for Ctrl-C (SIGINT), SIGTERM and SIGHUP:
//!   graceful phases stop cleanly and keep what is complete; otherwise the
//!   staged outputs are removed and the process exits with 130.
#![warn(missing_docs)]

pub mod atomic;
pub mod columns;
pub mod outputs;
pub mod pipe;
pub mod read;
pub mod signals;
