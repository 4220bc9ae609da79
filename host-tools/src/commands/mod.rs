//! What each command does with its plain config: read, fit or simulate,
//! write, print. `main` converts the parsed arguments ([`crate::cli`])
//! into a config and calls one of these; the demo is [`crate::demo`].

pub mod bench_data;
pub mod evaluate;
pub mod import;
pub mod simulate;
pub mod train;
