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
    /// The interactive operator console.
    Tui(commands::tui::TuiArgs),
    /// The HTTP API (loopback by default).
    Serve(commands::serve::ServeArgs),
    /// Run a headless session (reach, door, calibration, teach) and print its summary.
    Run(Box<commands::run::RunArgs>),
    /// Fit the candidate link models to one track and select one.
    Fit(commands::articulation::FitArgs),
    /// Kinematic graph of a multi-part object.
    Structure(commands::articulation::StructureArgs),
    /// Sequential clustering of tracks into shared models (learned priors).
    Cluster(commands::articulation::ClusterArgs),
    /// The store under --data-dir: sessions, tracks, models, priors; import and export.
    Store(commands::store::StoreArgs),
    /// Benchmarks: `sim` (MuJoCo stepping vs. plain Python), `articulation` (thesis ch. 4),
    /// `load` (the HTTP API under concurrent clients while a session runs).
    Bench(commands::bench::BenchArgs),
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
    let g = &cli.global;
    match cli.command {
        Command::Tui(args) => commands::tui::run(g, args),
        Command::Serve(args) => commands::serve::run(g, args),
        Command::Run(args) => commands::run::run(g, *args),
        Command::Fit(args) => commands::articulation::fit(g, args),
        Command::Structure(args) => commands::articulation::structure(g, args),
        Command::Cluster(args) => commands::articulation::cluster(g, args),
        Command::Bench(args) => commands::bench::run(g, args),
        Command::Store(args) => commands::store::run(g, args),
    }
}
