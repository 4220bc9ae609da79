//! `rovnet`: simulate an underwater vehicle, identify a dynamic neural
//! network of its motion, evaluate it, and export it for the controller.
//! This file only parses the arguments, hands their plain config to the
//! library and maps errors to exit codes.

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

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
    Import(host_tools::cli::import::ImportArgs),
    Demo(host_tools::cli::demo::DemoArgs),
    BenchData(host_tools::cli::bench_data::BenchDataArgs),
}

fn main() {
    // A print to a closed pipe ends the process quietly, not in a panic.
    rovnet_io::pipe::install();
    // Every numeric flag takes a negative number (`--dt -1`), which the
    // command then refuses with a message of its own.
    let cli = host_tools::cli::negative_numbers(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&cli).unwrap_or_else(|e| e.exit());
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
        Command::Import(a) => a.config().and_then(|c| commands::import::import(&c)),
        Command::Demo(a) => host_tools::demo::demo(&a.config()),
        Command::BenchData(a) => commands::bench_data::bench_data(a.benchmark, &a.from, &a.out),
    };
    if let Err(e) = result {
        if let Some(i) = e.interrupted() {
            eprintln!("{i}");
            std::process::exit(rovnet_io::signals::EXIT_INTERRUPTED);
        }
        if e.is_broken_pipe() {
            rovnet_io::pipe::broken();
        }
        // One line, no backtrace: the message says what and where, with
        // the context it was found in.
        eprintln!("error: {}", e.chain());
        std::process::exit(1);
    }
}
