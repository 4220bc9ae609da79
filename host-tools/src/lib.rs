//! The library behind the `rovnet` command line, one folder per job.
//! `rovnet train`'s arguments reach each job once, in this order:
//!
//! | job | where | what |
//! |---|---|---|
//! | arguments | [`cli`] | clap structs only, each converted into a plain config: [`cli::train::TrainArgs`] → [`commands::train::TrainConfig`] with its [`identify::recipe::Recipe`] ([`cli::net`]), [`cli::evaluate::EvalArgs`] → [`evaluate::EvalConfig`], [`cli::simulate::SimulateArgs`] → [`commands::simulate::SimulateConfig`], [`cli::demo::DemoArgs`] → [`demo::DemoConfig`] |
//! | command | [`commands`] | what each command does with its config: check the outputs, read, fit or simulate, write, print |
//! | data | [`data`] | CSV logs: read and validate ([`data`]), sequences, resampling and derived columns ([`data::sequences`]), signal names, units and ranges ([`data::signals`]); the column names are `rovnet_io::columns` |
//! | import | [`import`] | vehicle logs (DataFlash, MAVLink telemetry, ROS 2 bags) into rows: readers, the thruster map, the grid, the summary, one log read into rows ([`import::pipeline`], also what [`data`] reads a `--data LOG` with); [`cli::import::ImportArgs`] → [`import::pipeline::ImportConfig`] |
//! | leaves | [`vehicle`], [`angle`] | vehicle files (presets and TOML), angle wrapping: used by the jobs above, using none of them |
//! | simulation | [`simulate`] | the vehicle in the loop with an excitation ([`simulate::excitation`]), real-style logs ([`simulate::real_log`]), vehicle files ([`simulate::vehicle`]) |
//! | objective | [`identify::network`], [`identify::state_space`] (latent states: [`identify::state_space::encoder`]) | each model kind's cost and exact gradient |
//! | trainer | [`identify::trainer`], [`identify::bfgs`] | one training loop over any objective; BFGS / L-BFGS |
//! | model file | [`identify::fit`] | data → objective → trainer → boundedness check ([`identify::stability`], on the model loaded in f64 by [`identify::model`], scored by [`identify::metrics`]) → model file with typed metadata |
//! | baseline | [`identify::arx`] | ARX with orders chosen on validation |
//! | data sufficiency | [`identify::sufficiency`] | the recipe again on 25 % and 50 % of the data, FIT against the amount |
//! | evaluation | [`evaluate`] | models loaded in f64 ([`identify::model`]), free run, horizons, per-file and per-window scores and the horizon curve ([`identify::metrics`]), boundedness, dead reckoning; it returns the scores ([`evaluate::Evaluated`]) and the command hands them to [`report::write_evaluation`] |
//! | report | [`report`] | ticks ([`report::ticks`]), drawing ([`report::figures`]), an evaluation's figures with captions ([`report::paper`]), the page from a template ([`report::page`]), the score tables |
//! | demo | [`demo`] | the whole job on the built-in vehicle, its page in `demo`'s `page` module |
//!
//! The firmware in the loop (scenario files and the closed-loop runner)
//! is the `rovnet-scenario` library, which `rovnet-sim` uses too.
//!
//! [`error`] holds the library's typed errors (only `main` turns them
//! into a message and an exit code); [`data::bench`] turns the public
//! nonlinear benchmarks into rovnet CSV (`rovnet bench-data`).
//! Every command declares its inputs and outputs in a
//! `rovnet_io::outputs::Outputs` before any work (no output is an input
//! or another output) and commits its outputs together at the end;
//! [`atomic`] is the writer underneath (atomic, never replacing a device,
//! FIFO, symlink or descriptor); [`progress`] reports on long jobs.
//! The modules import one way (vehicle, angle ← import ← data ←
//! identify ← evaluate ← report ← commands); `.ci/cycles` fails CI on an import cycle among them.
//! `main.rs` only parses arguments, converts them into a config and maps
//! errors to exit codes (130 after a stop, 141 quietly at a closed pipe).
#![warn(missing_docs)]

pub mod angle;
pub mod atomic;
pub mod cli;
pub mod commands;
pub mod data;
pub mod demo;
pub mod error;
pub mod evaluate;
pub mod identify;
pub mod import;
pub mod progress;
pub mod report;
pub mod simulate;
pub mod vehicle;
