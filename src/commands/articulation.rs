//! `mantis fit`, `mantis structure`, `mantis cluster`: articulation models on recorded tracks.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::GlobalArgs;

#[derive(Args, Debug)]
pub struct FitArgs {
    pub file: PathBuf,
}

#[derive(Args, Debug)]
pub struct StructureArgs {
    pub file: PathBuf,
}

#[derive(Args, Debug)]
pub struct ClusterArgs {
    pub files: Vec<PathBuf>,
}

pub fn fit(_global: &GlobalArgs, _args: FitArgs) -> ExitCode {
    super::failure("fit: under construction")
}

pub fn structure(_global: &GlobalArgs, _args: StructureArgs) -> ExitCode {
    super::failure("structure: under construction")
}

pub fn cluster(_global: &GlobalArgs, _args: ClusterArgs) -> ExitCode {
    super::failure("cluster: under construction")
}
