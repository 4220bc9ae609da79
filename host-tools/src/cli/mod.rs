//! The command line: the arguments of each command (clap derive) and the
//! command that turns them into a job.

pub mod bench_data;
pub mod evaluate;
pub mod net;
pub mod simulate;
pub mod train;
