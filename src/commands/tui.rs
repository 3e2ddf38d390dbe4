//! `mantis tui`.

use std::process::ExitCode;

use clap::Args;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct TuiArgs {
    #[arg(long, default_value = "pr2")]
    pub robot: String,
    #[arg(long, default_value = "kitchen")]
    pub scene: String,
}

pub fn run(_global: &GlobalArgs, _args: TuiArgs) -> ExitCode {
    super::failure("tui: under construction")
}
