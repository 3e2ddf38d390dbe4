//! `mantis serve`.

use std::process::ExitCode;

use clap::Args;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct ServeArgs {
    #[arg(long, default_value = "127.0.0.1:7878")]
    pub bind: String,
}

pub fn run(_global: &GlobalArgs, _args: ServeArgs) -> ExitCode {
    super::failure("serve: under construction")
}
