//! What can go wrong writing or reading a demonstrations folder; each message names the
//! file, the episode or the option concerned.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parquet {
        path: PathBuf,
        #[source]
        source: parquet::errors::ParquetError,
    },
    #[error("building {what}: {source}")]
    Arrow {
        what: String,
        #[source]
        source: arrow_schema::ArrowError,
    },
    #[error("{path} exists and is not empty (use --force to replace it)")]
    Exists { path: PathBuf },
    #[error(
        "refusing to replace {path}: it is not a Mantis or LeRobot dataset folder (no manifest.json or meta/info.json), so --force will not delete it"
    )]
    NotADataset { path: PathBuf },
    #[error("{path}: {message}")]
    BadTarget { path: PathBuf, message: String },
    #[error("no demonstrations to export{0}")]
    NoEpisodes(String),
    #[error(
        "demonstrations {first_id} and {id} have different columns ({first_columns:?} vs {columns:?}); a LeRobot dataset has one state vector: export them separately (--ids or --task)"
    )]
    MixedColumns {
        first_id: i64,
        first_columns: Vec<String>,
        id: i64,
        columns: Vec<String>,
    },
    #[error("--fps {0}: must be a finite rate above 0 Hz")]
    BadFps(f64),
    #[error("cannot infer the dataset's rate: no demonstration has two samples; give --fps")]
    NoRate,
    #[error("{path}: {message}")]
    BadManifest { path: PathBuf, message: String },
    #[error(
        "{path}: Mantis demonstrations format version {found}, newer than this build of mantis reads ({known}); use a newer mantis"
    )]
    TooNew {
        path: PathBuf,
        found: u64,
        known: u64,
    },
    #[error(transparent)]
    Store(#[from] mantis_store::StoreError),
}

pub type Result<T, E = DatasetError> = std::result::Result<T, E>;

pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DatasetError {
    let path = path.into();
    move |source| DatasetError::Io { path, source }
}
