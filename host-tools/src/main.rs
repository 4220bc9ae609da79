//! `rovnet`: simulate an underwater vehicle, identify a dynamic neural
//! network of its motion, evaluate it, and export it for the controller.
//! This file only parses the arguments, hands their plain config to the
//! library and maps errors to exit codes.

use clap::{Parser, Subcommand};

/// rovnet — system identification of underwater vehicles with dynamic
/// neural networks, small enough to fly on the vehicle's controller.
#[derive(Debug, Parser)]
#[command(
    name = "rovnet",
    version,
    about,
    after_help = "Start with `rovnet demo`: it simulates the paper's vehicle, trains the paper's network,\nthe state-space model and the physics model, scores them against ARX on in-family and held-out manoeuvres,\nchecks whether the data suffice, and writes the models, figures and a report into\n./rovnet-demo. `rovnet <COMMAND> --help` explains each command."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Simulate(host_tools::cli::simulate::SimulateArgs),
    Train(Box<host_tools::cli::train::TrainArgs>),
    Evaluate(host_tools::cli::evaluate::EvalArgs),
    Demo(host_tools::cli::demo::DemoArgs),
    BenchData(host_tools::cli::bench_data::BenchDataArgs),
}

fn main() {
    let cli = Cli::parse();
    // Ctrl-C / SIGTERM: long jobs stop cleanly; otherwise no temporary
    // file is left behind.
    rovnet_io::signals::install();
    // Arguments become a plain config; the library runs it.
    use host_tools::commands;
    let result = match &cli.command {
        Command::Simulate(a) => a.config().and_then(|c| commands::simulate::simulate(&c)),
        Command::Train(a) => a.config().and_then(|c| commands::train::train(&c)),
        Command::Evaluate(a) => a
            .config()
            .and_then(|c| commands::evaluate::evaluate(&c, a.json)),
        Command::Demo(a) => host_tools::demo::demo(&a.config()),
        Command::BenchData(a) => commands::bench_data::bench_data(a.benchmark, &a.from, &a.out),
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
