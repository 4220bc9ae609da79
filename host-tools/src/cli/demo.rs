//! `rovnet demo`: its arguments and their conversion into a
//! [`DemoConfig`].

pub use crate::demo::DemoConfig;
use std::path::PathBuf;

/// Run the whole job on the built-in vehicle: simulate zak110 in currents,
/// train the paper's dynamic network and the state-space model with BFGS,
/// score both against ARX on unseen manoeuvres of the training families
/// and of a held-out family (a survey pattern in a 3-D current), check
/// whether the data suffice, fly both in the firmware emulator, and write
/// the models and a report.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// The directory to write the data, models and report into.
    #[arg(long, default_value = "rovnet-demo")]
    pub out: PathBuf,
    /// A short run (small data, few iterations) for tests and a first look.
    #[arg(long)]
    pub quick: bool,
}

impl DemoArgs {
    /// The demo these flags ask for.
    pub fn config(&self) -> DemoConfig {
        DemoConfig {
            out: self.out.clone(),
            quick: self.quick,
        }
    }
}
