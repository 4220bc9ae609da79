//! `rovnet`: simulate an underwater vehicle, identify a dynamic neural
//! network of its motion, evaluate it, and export it for the controller.

use clap::{Parser, Subcommand};

/// rovnet — system identification of underwater vehicles with dynamic
/// neural networks, small enough to fly on the vehicle's controller.
#[derive(Debug, Parser)]
#[command(
    name = "rovnet",
    version,
    about,
    after_help = "Start with `rovnet demo`: it simulates the paper's vehicle, trains the paper's network\nand the state-space model, scores both against ARX on in-family and held-out manoeuvres,\nchecks whether the data suffice, and writes the models, figures and a report into\n./rovnet-demo. `rovnet <COMMAND> --help` explains each command."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Simulate(host_tools::cli::simulate::SimulateArgs),
    Train(host_tools::cli::train::TrainArgs),
    Evaluate(host_tools::cli::evaluate::EvalArgs),
    Demo(host_tools::demo::DemoArgs),
    BenchData(host_tools::cli::bench_data::BenchDataArgs),
}

fn main() {
    let cli = Cli::parse();
    // Ctrl-C / SIGTERM: long jobs stop cleanly; otherwise no temporary
    // file is left behind.
    rovnet_io::signals::install();
    let result = match &cli.command {
        Command::Simulate(a) => host_tools::cli::simulate::simulate(a),
        Command::Train(a) => host_tools::cli::train::train_cmd(a),
        Command::Evaluate(a) => host_tools::cli::evaluate::evaluate_cmd(a),
        Command::Demo(a) => host_tools::demo::demo(a),
        Command::BenchData(a) => host_tools::cli::bench_data::bench_data(a),
    };
    if let Err(e) = result {
        if let Some(i) = e.interrupted() {
            eprintln!("{i}");
            std::process::exit(130);
        }
        // One line, no backtrace: the message says what and where, with
        // the context it was found in.
        eprintln!("error: {}", e.chain());
        std::process::exit(1);
    }
}
