//! One module per subcommand.

pub mod articulation;
pub mod bench;
pub mod bench_articulation;
pub mod run;
pub mod serve;
pub mod tui;

use std::path::PathBuf;

use clap::Args;

/// Options every command understands (CONTRACT.md).
#[derive(Args, Debug, Clone)]
pub struct GlobalArgs {
    /// Where the live stream goes: off, spawn, connect[=URL] or save=FILE.rrd.
    #[arg(long, global = true, default_value = "off", value_name = "SINK")]
    pub rerun: String,
    /// The store (default: $MANTIS_DATA_DIR, else the platform's user data folder).
    #[arg(long, global = true, env = "MANTIS_DATA_DIR", value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
}

/// Print a one-line reason and return exit code 2 (bad usage or input).
pub fn bad_input(msg: impl std::fmt::Display) -> std::process::ExitCode {
    eprintln!("mantis: {msg}");
    std::process::ExitCode::from(2)
}

/// Print a one-line reason and return exit code 1 (anything but bad input).
pub fn failure(msg: impl std::fmt::Display) -> std::process::ExitCode {
    eprintln!("mantis: {msg}");
    std::process::ExitCode::from(1)
}
