//! `mantis run KIND`: a headless session.

use std::process::ExitCode;

use clap::Args;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Session kind: reach (more kinds arrive with later steps).
    pub kind: String,
    #[arg(long, default_value = "pr2")]
    pub robot: String,
    #[arg(long, default_value = "kitchen")]
    pub scene: String,
    #[arg(long)]
    pub object: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub trials: u32,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
}

pub fn run(_global: &GlobalArgs, args: RunArgs) -> ExitCode {
    super::bad_input(format!("unknown session kind '{}'", args.kind))
}
