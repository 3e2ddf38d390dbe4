//! Mantis's memory on disk: one SQLite database (`mantis.db`, WAL mode) in the data dir that
//! keeps every session (kind, robot, scene, parameters, outcome, status, error, timings), the
//! tracks and sensor streams recorded during them, the models learned from them with their
//! provenance (tracks, session, settings), demonstrations and learned priors. The schema is
//! an append-only list of migrations ([`schema::MIGRATIONS`]); opening an older database
//! upgrades it, a newer one is refused. A session is recorded through one
//! [`SessionRecorder`] (one thread, one connection) that commits in short transactions, so a
//! killed process loses at most the last ~50 ms of samples and leaves a consistent database.
//! Each process that begins sessions holds a lock file beside the database, so a session
//! whose process was killed is found and marked `interrupted` by the next one to open the
//! store, while the sessions of other live processes sharing the data dir are left alone.
//! Tracks move in and out as the CONTRACT's CSV (parsed by `mantis-tracks`), the
//! articulation stack's text logs, or JSON; export names go through [`safe_export_path`].
//! The schema is described in `SCHEMA.md`.
//!
//! Files go downward: `paths` and `error` at the bottom, then `schema` and `owner` (lock
//! files), `connection` (the [`Store`] itself), one file per table (`sessions`, `tracks`,
//! `streams`, `models`, `priors`, `demonstrations`), `recorder`, and the file formats
//! (`io`, `demo_io`) on top, with `demo_trim` (pure: a demonstration's idle ends) beside them
//! and `demo_curation` (what deleting, listing and trimming demonstrations name, shared by
//! every front end).

mod connection;
mod demo_curation;
mod demo_io;
mod demo_trim;
mod demonstrations;
mod error;
mod io;
mod models;
mod owner;
mod paths;
mod priors;
mod recorder;
pub mod schema;
mod sessions;
mod streams;
mod tracks;

pub use connection::{Store, default_data_dir};
pub use demo_curation::{DemoSelection, DemoSummary, TrimResult};
pub use demo_io::{DemoSeries, read_demonstration, series_of, write_demonstration_csv};
pub use demo_trim::{DEFAULT_IDLE_SPEED, moving_span, segment_speeds, trim_idle};
pub use demonstrations::{DemonstrationRecord, NewDemonstration};
pub use error::{Result, StoreError};
pub use io::{
    read_track_json, safe_export_path, write_model_json, write_track_csv, write_track_json,
};
pub use models::{ModelRecord, NewModel};
pub use paths::{DATA_DIR_ENV, DB_FILE_NAME, LOCKS_DIR_NAME};
pub use priors::{NewPriorSet, PriorCluster, PriorSetRecord};
pub use recorder::{
    FLUSH_INTERVAL, Recorder, Sample, SessionRecorder, StreamRecorder, TrackRecorder,
};
pub use schema::SCHEMA_VERSION;
pub use sessions::{NewSession, SESSION_STATUSES, SessionEnd, SessionRecord};
pub use streams::{StreamInfo, StreamRecord, StreamSample};
pub use tracks::{TrackInfo, TrackRecord, TrackSample};
