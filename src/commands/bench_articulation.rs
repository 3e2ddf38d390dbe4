//! `mantis bench articulation`: reproduction of the thesis's chapter-4 experiments.

use std::process::ExitCode;

pub fn run(_rest: &[String]) -> ExitCode {
    super::failure("bench articulation: under construction")
}
