//! `rovnet`: simulate an underwater vehicle, identify a dynamic neural
//! network of its motion, evaluate it, and export it for the controller.

use clap::{Parser, Subcommand};

/// rovnet — system identification of underwater vehicles with dynamic
/// neural networks, small enough to fly on the vehicle's controller.
#[derive(Debug, Parser)]
#[command(name = "rovnet", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Simulate a vehicle (6-DOF Fossen model with currents) and write CSV.
    Simulate(host_tools::cli_sim::SimulateArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Simulate(a) => host_tools::cli_sim::simulate(a),
    };
    if let Err(e) = result {
        // One line, no backtrace: the message says what and where.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
