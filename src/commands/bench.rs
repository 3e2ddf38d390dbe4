//! `mantis bench WHAT`: benchmarks that print medians and ratios against a baseline run
//! in the same command.

use std::process::ExitCode;

use clap::Args;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// `sim` or `articulation`.
    pub what: String,
    /// Extra arguments for the benchmark.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

pub fn run(_global: &GlobalArgs, args: BenchArgs) -> ExitCode {
    super::bad_input(format!(
        "unknown benchmark '{}' (valid: sim, articulation)",
        args.what
    ))
}
