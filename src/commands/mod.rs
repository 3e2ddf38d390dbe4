//! One module per subcommand.

pub mod articulation;
pub mod bench;
pub mod bench_articulation;
pub mod bench_calibration;
pub mod bench_load;
pub mod bench_plots;
pub mod bench_teach;
pub mod run;
pub mod run_batch;
pub mod serve;
pub mod store;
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

impl GlobalArgs {
    /// The store directory: `--data-dir`, `$MANTIS_DATA_DIR`, else the platform's folder.
    pub fn data_dir(&self) -> Result<PathBuf, std::process::ExitCode> {
        match &self.data_dir {
            Some(d) => Ok(d.clone()),
            None => {
                mantis_store::default_data_dir().map_err(|e| failure(format!("--data-dir: {e}")))
            }
        }
    }

    /// The store sessions are recorded in (created on first use).
    pub fn records(
        &self,
    ) -> Result<std::sync::Arc<mantis_engine::Records>, std::process::ExitCode> {
        let dir = self.data_dir()?;
        mantis_engine::Records::open(&dir).map_err(|e| store_error(&e))
    }
}

/// A store error: a file that is not a store or a newer one is bad input (2), the rest 1.
pub fn store_error(e: &mantis_store::StoreError) -> std::process::ExitCode {
    use mantis_store::StoreError as E;
    match e {
        E::NotAStore { .. }
        | E::TooNew { .. }
        | E::NotFound { .. }
        | E::Invalid { .. }
        | E::BadExportName { .. }
        | E::Exists { .. }
        | E::Import { .. }
        | E::BadFile { .. }
        | E::ImportJson { .. } => bad_input(e),
        _ => failure(e),
    }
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
