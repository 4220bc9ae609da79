//! The library behind the `rovnet` command line, one folder per job. A
//! model goes through them in this order:
//!
//! | job | where | what |
//! |---|---|---|
//! | arguments | [`cli`] | clap structs and the commands (`simulate`, `train`, `evaluate`) |
//! | data | [`data`] | CSV logs: read and validate ([`data`]), sequences, resampling and derived columns ([`data::sequences`]), signal names, units and ranges ([`data::signals`]) |
//! | simulation | [`simulate`] | the vehicle in the loop with an excitation ([`simulate::excitation`]), real-style logs ([`simulate::real_log`]), vehicle files ([`simulate::vehicle`]) |
//! | objective | [`identify::network`], [`identify::state_space`] | each model kind's cost and exact gradient |
//! | trainer | [`identify::trainer`], [`identify::bfgs`] | one training loop over any objective; BFGS / L-BFGS |
//! | model file | [`identify::fit`] | data → objective → trainer → boundedness check → model file with typed metadata |
//! | baseline | [`identify::arx`] | ARX with orders chosen on validation |
//! | evaluation | [`evaluate`] | models loaded in f64, free run and horizons, FIT/RMSE, boundedness, dead reckoning |
//! | report | [`report`] | the paper's figures, tables, the HTML page |
//! | demo | [`demo`] | the whole job on the built-in vehicle |
//!
//! [`atomic`] writes every output (atomic, never replacing a device or
//! symlink); [`progress`] reports on long jobs. `main.rs` only parses
//! arguments and maps errors to exit codes.
#![warn(missing_docs)]

pub mod atomic;
pub mod cli;
pub mod data;
pub mod demo;
pub mod evaluate;
pub mod identify;
pub mod progress;
pub mod report;
pub mod simulate;
