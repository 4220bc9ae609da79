//! The library behind the `rovnet` command line: each module is one job,
//! `main.rs` only parses arguments and prints.
#![warn(missing_docs)]

pub mod arx;
pub mod atomic;
pub mod bfgs;
pub mod cli_sim;
pub mod cli_train;
pub mod data;
pub mod eval;
pub mod excitation;
pub mod figures;
pub mod pipeline;
pub mod progress;
pub mod real_log;
pub mod signals;
pub mod simulate;
pub mod ss_train;
pub mod train;
pub mod trainer;
pub mod vehicle_file;
