//! `mantis bench WHAT`: benchmarks that print medians and ratios against a baseline run
//! in the same command.

use std::process::ExitCode;

use clap::Args;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// `sim` (backend stepping vs. a plain Python MuJoCo loop), `articulation` (thesis ch. 4),
    /// `calibration` (thesis ch. 3), `teach` (thesis ch. 8, in MuJoCo) or `load` (the HTTP
    /// API under 50 clients while a session runs).
    pub what: String,
    /// Extra arguments for the benchmark (`sim`: [ROBOT [SCENE [STEPS]]]; `load`: [CLIENTS
    /// [REQUESTS]]).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

pub fn run(_global: &GlobalArgs, args: BenchArgs) -> ExitCode {
    match args.what.as_str() {
        "articulation" => super::bench_articulation::run(&args.rest),
        "sim" => sim(&args.rest),
        "load" => super::bench_load::run(&args.rest),
        "calibration" => super::bench_calibration::run(&args.rest),
        "teach" => super::bench_teach::run(&args.rest),
        other => super::bad_input(format!(
            "unknown benchmark '{other}' (valid: sim, articulation, load, calibration, teach)"
        )),
    }
}

fn sim(rest: &[String]) -> ExitCode {
    let robot = rest.first().map_or("pr2", String::as_str);
    let scene = rest.get(1).map_or("kitchen", String::as_str);
    let steps = match rest.get(2).map(|s| s.parse::<usize>()) {
        None => 20_000,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => return super::bad_input("bench sim: STEPS must be a positive integer"),
    };
    match mantis_backends::bench::stepping(robot, scene, steps) {
        Ok(report) => {
            println!("{report}");
            ExitCode::SUCCESS
        }
        Err(
            e @ (mantis_backends::BackendError::UnknownRobot { .. }
            | mantis_backends::BackendError::UnknownScene { .. }
            | mantis_backends::BackendError::InvalidArgument { .. }),
        ) => super::bad_input(e),
        Err(e) => super::failure(e),
    }
}
