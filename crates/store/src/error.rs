//! What can go wrong in the store, as one error type whose messages name the file, table,
//! row or field concerned.

use std::path::PathBuf;

use crate::paths::DATA_DIR_ENV;

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("cannot open the store {path}: {source}")]
    Open {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    #[error(
        "the store {path} has schema version {found}, newer than this build of mantis knows ({known}); use a newer mantis or another --data-dir"
    )]
    TooNew {
        path: PathBuf,
        found: i64,
        known: i64,
    },
    #[error("{path} is not a mantis store: it has tables but no schema_version table")]
    NotAStore { path: PathBuf },
    #[error("store database error: {0}")]
    Sqlite(#[from] rusqlite::Error),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Import {
        path: PathBuf,
        #[source]
        source: mantis_tracks::TrackError,
    },
    #[error("{path}:{at} {message}")]
    BadFile {
        path: PathBuf,
        /// ` line N:` or empty.
        at: String,
        message: String,
    },
    #[error("{path}: line {line}, column {column}: {message}")]
    ImportJson {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{what} {id} not found in the store")]
    NotFound { what: &'static str, id: i64 },
    #[error("invalid {field}: {message}")]
    Invalid { field: String, message: String },
    #[error("export name '{name}' rejected: {reason}")]
    BadExportName { name: String, reason: String },
    #[error("{path} already exists (use --force to overwrite)")]
    Exists { path: PathBuf },
    #[error("no data directory: set {DATA_DIR_ENV} or pass --data-dir")]
    NoDataDir,
    #[error("stored {table} {id} has invalid {column}: {message}")]
    Corrupt {
        table: &'static str,
        id: i64,
        column: &'static str,
        message: String,
    },
    /// A recording that can take no more samples. The writer's own error arrives as text:
    /// it is shared by every recorder of the session, and an error can be owned only once.
    #[error("recorder of {what} '{name}' stopped: {message}")]
    RecorderStopped {
        what: &'static str,
        name: String,
        message: String,
    },
}

pub type Result<T, E = StoreError> = std::result::Result<T, E>;

pub(crate) fn invalid(field: impl Into<String>, message: impl Into<String>) -> StoreError {
    StoreError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

pub(crate) fn check_finite(v: f64, field: &str) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(field, format!("{v} is not finite")))
    }
}
