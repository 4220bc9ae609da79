//! The library behind the `rovnet` command line: each module is one job,
//! `main.rs` only parses arguments and prints.
#![warn(missing_docs)]

pub mod atomic;
pub mod cli_sim;
pub mod data;
pub mod excitation;
pub mod progress;
pub mod simulate;
pub mod train;
pub mod vehicle_file;
