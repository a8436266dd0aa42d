//! `danced`: makes a servo robot dance to any song. See the README for the commands.

use clap::{Parser, Subcommand};
use danced::cli;
use std::process::ExitCode;

#[derive(Debug, Parser)]
#[command(
    name = "danced",
    version,
    about = "Makes a servo robot dance to any song",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    main: cli::main_job::Args,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Find the beats of a song.
    Beats(cli::beats::Args),
    /// Analyse BVH motion capture into figures, transitions and moves.
    Analyze(cli::analyze::Args),
    /// Plan a dance for a song.
    Plan(cli::plan::Args),
    /// Export the servo trajectory of a planned dance.
    Export(cli::export::Args),
    /// List the servos that answer on a port.
    Scan(cli::scan::Args),
    /// Run as a daemon that takes orders over a local socket.
    Serve(cli::serve::Args),
    /// Give a new servo its joint's id, the bus's baud rate and no return delay.
    Setup(cli::setup::Args),
    /// Check everything a first dance needs, with the fix for what is wrong.
    Doctor(cli::doctor::Args),
    /// Zero offsets from a held pose (or the servo and sound latencies).
    Calibrate(cli::calibrate::Args),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("DANCED_LOG")
                // symphonia logs its probing failures as errors; the decode error we return says it.
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,symphonia=off")),
        )
        .without_time()
        .init();
    let args = Cli::parse();
    let result = match args.command {
        Some(Command::Beats(a)) => cli::beats::run(a),
        Some(Command::Analyze(a)) => cli::analyze::run(a),
        Some(Command::Plan(a)) => cli::plan::run(a),
        Some(Command::Export(a)) => cli::export::run(a),
        Some(Command::Scan(a)) => cli::scan::run(a),
        Some(Command::Serve(a)) => cli::serve::run(a),
        Some(Command::Setup(a)) => cli::setup::run(a),
        Some(Command::Doctor(a)) => cli::doctor::run(a),
        Some(Command::Calibrate(a)) => cli::calibrate::run(a),
        None => cli::main_job::run(args.main),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("danced: {e:#}");
            ExitCode::FAILURE
        }
    }
}
