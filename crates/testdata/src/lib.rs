//! Where the tests, examples and benchmarks of Mantis find the recorded data (articulated
//! object tracks, robot joint tables, demonstrations): one function, so the location is
//! decided in one place. The data set sits beside the checkout (`../shared/data` from the
//! workspace root) unless the environment variable [`DATA_ENV`] names another folder.
//!
//! A missing folder is reported in one line that names the folder and the variable, both by
//! [`try_data_dir`] (for examples, which print it and exit) and by [`data_dir`] (for tests,
//! which fail with it).

use std::fmt;
use std::path::{Path, PathBuf};

/// Overrides the folder of the recorded data set.
pub const DATA_ENV: &str = "MANTIS_SHARED_DATA";

/// The recorded data set is not where it was looked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MissingData {
    /// The folder (or file) that does not exist.
    pub path: PathBuf,
    /// Whether the path came from [`DATA_ENV`].
    pub from_env: bool,
}

impl fmt::Display for MissingData {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let origin = if self.from_env {
            format!("set by {DATA_ENV}")
        } else {
            format!("the default beside the checkout; set {DATA_ENV} to the data folder")
        };
        write!(
            f,
            "recorded data not found at {} ({origin})",
            self.path.display()
        )
    }
}

impl std::error::Error for MissingData {}

fn workspace_root() -> &'static Path {
    // This crate sits at `crates/testdata` of the workspace.
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// The folder of the recorded data set, or why it is missing.
///
/// # Errors
/// [`MissingData`] when the folder does not exist.
pub fn try_data_dir() -> Result<PathBuf, MissingData> {
    let (path, from_env) = match std::env::var_os(DATA_ENV) {
        Some(dir) if !dir.is_empty() => (PathBuf::from(dir), true),
        _ => (workspace_root().join("../shared/data"), false),
    };
    if path.is_dir() {
        Ok(path)
    } else {
        Err(MissingData { path, from_env })
    }
}

/// A file or folder of the recorded data set (`rel` relative to its root), or why it is
/// missing.
///
/// # Errors
/// [`MissingData`] when the data set or `rel` inside it does not exist.
pub fn try_data(rel: impl AsRef<Path>) -> Result<PathBuf, MissingData> {
    let root = try_data_dir()?;
    let path = root.join(rel);
    if path.exists() {
        Ok(path)
    } else {
        Err(MissingData {
            path,
            from_env: std::env::var_os(DATA_ENV).is_some_and(|d| !d.is_empty()),
        })
    }
}

/// A file or folder of the recorded data set, for tests: a missing one fails the test with
/// the one-line [`MissingData`] message.
///
/// # Panics
/// When the data set or `rel` inside it does not exist.
#[must_use]
pub fn data(rel: impl AsRef<Path>) -> PathBuf {
    try_data(rel).unwrap_or_else(|e| panic!("{e}"))
}

/// The root of the recorded data set, for tests.
///
/// # Panics
/// When the folder does not exist.
#[must_use]
pub fn data_dir() -> PathBuf {
    try_data_dir().unwrap_or_else(|e| panic!("{e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_file_names_the_path_and_the_variable() {
        let Err(e) = try_data("no/such/file.log") else {
            // Only reachable when the data set is absent: then the root itself is named.
            panic!("a file that does not exist was found");
        };
        let line = e.to_string();
        assert!(
            line.contains("no/such/file.log") || line.contains("shared/data"),
            "{line}"
        );
        assert!(line.contains(DATA_ENV), "{line}");
        assert!(!line.contains('\n'), "{line}");
    }
}
