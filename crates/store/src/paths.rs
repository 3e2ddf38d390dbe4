//! The names the store gives to things on disk, inside the data dir.

/// File name of the database inside the data dir.
pub const DB_FILE_NAME: &str = "mantis.db";

/// Environment variable that overrides the default data dir (CONTRACT.md).
pub const DATA_DIR_ENV: &str = "MANTIS_DATA_DIR";

/// Folder beside the database that holds one lock file per process recording sessions.
pub const LOCKS_DIR_NAME: &str = "locks";
