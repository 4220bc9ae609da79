//! Output files: atomic, and never replacing a device, FIFO or symlink
//! (shared with `rovnet-sim`, see [`rovnet_io::atomic`]).

pub use rovnet_io::atomic::*;
