//! `mantis`: the one binary. Parses the command line and hands each subcommand to its
//! module under `commands/`; every module returns an [`ExitCode`] and reports its own
//! errors once (exit 2 for bad usage or input, 1 for anything else).

mod commands;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use commands::GlobalArgs;

#[derive(Parser, Debug)]
#[command(name = "mantis", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(flatten)]
    global: GlobalArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run a headless session (reach, door, calibration, teach, ...) and print its summary.
    Run(commands::run::RunArgs),
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Run(args) => commands::run::run(&cli.global, args),
    }
}
