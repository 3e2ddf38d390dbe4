//! Mantis's memory on disk: one SQLite database (`mantis.db`, WAL mode) in the data dir that
//! keeps every session (kind, robot, scene, parameters, outcome, status, error, timings), the
//! tracks and sensor streams recorded during them, the models learned from them with their
//! provenance (tracks, session, settings), demonstrations and learned priors. The schema is
//! an append-only list of migrations ([`schema::MIGRATIONS`]); opening an older database
//! upgrades it, a newer one is refused. Recording goes through a [`Recorder`] that commits in
//! short transactions from its own thread, so a killed process loses at most the last
//! ~50 ms of samples and leaves a consistent database. Tracks move in and out as the
//! CONTRACT's CSV (parsed by `mantis-tracks`), the articulation stack's text logs, or JSON;
//! export names go through [`safe_export_path`]. The schema is described in `SCHEMA.md`.

mod demo_io;
mod io;
mod recorder;
pub mod schema;

use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, Transaction, TransactionBehavior, params};
use serde::{Deserialize, Serialize};
use serde_json::Value;

pub use demo_io::{DemoSeries, read_demonstration, series_of, write_demonstration_csv};
pub use io::{
    read_track_json, safe_export_path, write_model_json, write_track_csv, write_track_json,
};
pub use recorder::{FLUSH_INTERVAL, Recorder, Sample, StreamRecorder, TrackRecorder};
pub use schema::SCHEMA_VERSION;

/// File name of the database inside the data dir.
pub const DB_FILE_NAME: &str = "mantis.db";

/// Environment variable that overrides the default data dir (CONTRACT.md).
pub const DATA_DIR_ENV: &str = "MANTIS_DATA_DIR";

/// How long a connection waits for another writer before giving up.
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// Statuses a session may be stored with (the engine's `SessionStatus` names).
pub const SESSION_STATUSES: &[&str] = &[
    "starting",
    "running",
    "paused",
    "stopped",
    "completed",
    "failed",
];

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
    #[error("recorder of {what} {id} stopped: {message}")]
    RecorderStopped {
        what: &'static str,
        id: i64,
        message: String,
    },
}

pub type Result<T, E = StoreError> = std::result::Result<T, E>;

fn invalid(field: impl Into<String>, message: impl Into<String>) -> StoreError {
    StoreError::Invalid {
        field: field.into(),
        message: message.into(),
    }
}

/// `MANTIS_DATA_DIR` if set and non-empty, else `<platform user data folder>/mantis`
/// (`~/.local/share/mantis` on Linux).
pub fn default_data_dir() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os(DATA_DIR_ENV).filter(|d| !d.is_empty()) {
        return Ok(PathBuf::from(dir));
    }
    dirs::data_dir()
        .map(|d| d.join("mantis"))
        .ok_or(StoreError::NoDataDir)
}

pub(crate) fn now_unix_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Opens a connection with the settings every store connection shares.
pub(crate) fn connect(path: &Path) -> Result<Connection> {
    let open_err = |source| StoreError::Open {
        path: path.to_path_buf(),
        source,
    };
    let conn = Connection::open(path).map_err(open_err)?;
    conn.busy_timeout(BUSY_TIMEOUT).map_err(open_err)?;
    let mode: String = conn
        .pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get(0))
        .map_err(open_err)?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(open_err(rusqlite::Error::InvalidParameterName(format!(
            "journal_mode stays '{mode}', WAL is required"
        ))));
    }
    // In WAL mode NORMAL loses no committed transaction when the process dies (only on power
    // loss), and avoids an fsync per 50 ms commit.
    conn.pragma_update(None, "synchronous", "NORMAL")
        .map_err(open_err)?;
    conn.pragma_update(None, "foreign_keys", "ON")
        .map_err(open_err)?;
    Ok(conn)
}

/// A write transaction that takes the write lock up front, so it waits (busy_timeout) for a
/// recorder instead of failing when it upgrades from reading to writing.
pub(crate) fn write_tx(conn: &Connection) -> rusqlite::Result<Transaction<'_>> {
    Transaction::new_unchecked(conn, TransactionBehavior::Immediate)
}

fn migrate(conn: &Connection, path: &Path) -> Result<i64> {
    let tx = write_tx(conn).map_err(|source| StoreError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let has_version_table: bool = tx.query_row(
        "SELECT EXISTS (SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'schema_version')",
        [],
        |r| r.get(0),
    )?;
    if !has_version_table {
        let tables: i64 = tx.query_row("SELECT COUNT(*) FROM sqlite_master", [], |r| r.get(0))?;
        if tables > 0 {
            return Err(StoreError::NotAStore {
                path: path.to_path_buf(),
            });
        }
        tx.execute_batch(schema::SCHEMA_VERSION_TABLE)?;
    }
    let found: i64 = tx.query_row(
        "SELECT COALESCE(MAX(version), 0) FROM schema_version",
        [],
        |r| r.get(0),
    )?;
    if found > SCHEMA_VERSION {
        return Err(StoreError::TooNew {
            path: path.to_path_buf(),
            found,
            known: SCHEMA_VERSION,
        });
    }
    for m in schema::MIGRATIONS.iter().filter(|m| m.version > found) {
        tx.execute_batch(m.sql)?;
        tx.execute(
            "INSERT INTO schema_version (version, applied_at_unix_s, description) VALUES (?1, ?2, ?3)",
            params![m.version, now_unix_s(), m.description],
        )?;
    }
    tx.commit()?;
    Ok(found)
}

// ---------------------------------------------------------------------------------------
// Records

/// What a new session row starts with.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct NewSession {
    /// The engine's short id (`"s1"`); not unique across runs, the store's `id` is.
    pub label: Option<String>,
    pub kind: String,
    pub robot: String,
    pub scene: String,
    /// The full start request (the engine's `SessionSpec` as JSON).
    pub params: Value,
}

/// How a session ended.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SessionEnd {
    /// One of [`SESSION_STATUSES`], normally `completed`, `stopped` or `failed`.
    pub status: String,
    pub outcome: Option<Value>,
    pub error: Option<String>,
    pub sim_duration_s: Option<f64>,
}

impl SessionEnd {
    pub fn completed(outcome: Value) -> Self {
        Self {
            status: "completed".into(),
            outcome: Some(outcome),
            error: None,
            sim_duration_s: None,
        }
    }
    pub fn failed(error: impl Into<String>) -> Self {
        Self {
            status: "failed".into(),
            outcome: None,
            error: Some(error.into()),
            sim_duration_s: None,
        }
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct SessionRecord {
    pub id: i64,
    pub label: Option<String>,
    pub kind: String,
    pub robot: String,
    pub scene: String,
    pub params: Value,
    pub status: String,
    pub outcome: Option<Value>,
    pub error: Option<String>,
    pub started_at_unix_s: f64,
    pub finished_at_unix_s: Option<f64>,
    pub sim_duration_s: Option<f64>,
}

/// One pose of a track: the moving part in the frame of the fixed part (or whatever frame
/// the track's name says), metres and a unit quaternion.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub struct TrackSample {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_s: Option<f64>,
    pub position_m: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub orientation_xyzw: Option<[f64; 4]>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrackInfo {
    pub id: i64,
    pub session_id: Option<i64>,
    pub name: String,
    /// Where it came from: `recorded`, `api`, or the imported file's path.
    pub source: Option<String>,
    pub created_at_unix_s: f64,
    /// False while recording, and forever if the recording process died.
    pub complete: bool,
    pub samples: i64,
    pub with_orientation: bool,
    pub t_first_s: Option<f64>,
    pub t_last_s: Option<f64>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrackRecord {
    pub info: TrackInfo,
    pub samples: Vec<TrackSample>,
}

/// One sample of a named scalar or vector stream (a scalar is a 1-vector).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StreamSample {
    pub t_s: f64,
    pub values: Vec<f64>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StreamInfo {
    pub id: i64,
    pub session_id: i64,
    pub name: String,
    pub unit: Option<String>,
    pub created_at_unix_s: f64,
    pub complete: bool,
    pub samples: i64,
    pub t_first_s: Option<f64>,
    pub t_last_s: Option<f64>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StreamRecord {
    pub info: StreamInfo,
    pub samples: Vec<StreamSample>,
}

/// A learned model to save, with its provenance.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct NewModel {
    /// What learned it, e.g. `articulation`, `calibration`, `touch`.
    pub kind: String,
    pub name: Option<String>,
    pub session_id: Option<i64>,
    /// The tracks it was learned from.
    pub track_ids: Vec<i64>,
    /// The settings the learner ran with (e.g. `FitConfig` as JSON).
    pub settings: Value,
    /// The model itself (e.g. the articulation `FitReport` JSON).
    pub model: Value,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct ModelRecord {
    pub id: i64,
    pub kind: String,
    pub name: Option<String>,
    pub session_id: Option<i64>,
    pub track_ids: Vec<i64>,
    pub settings: Value,
    pub model: Value,
    pub created_at_unix_s: f64,
}

/// One cluster of a learned prior: a shared model and the trajectories it explains.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PriorCluster {
    /// `rigid`, `prismatic`, `rotational`, `gp`, ...
    pub model_kind: String,
    /// The cluster's model (e.g. one `ClusterReportEntry` as JSON).
    pub model: Value,
    /// Names of the member trajectories.
    pub members: Vec<String>,
    pub observations: i64,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct NewPriorSet {
    pub name: String,
    pub session_id: Option<i64>,
    pub settings: Value,
    pub clusters: Vec<PriorCluster>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct PriorSetRecord {
    pub id: i64,
    pub name: String,
    pub session_id: Option<i64>,
    pub settings: Value,
    pub created_at_unix_s: f64,
    pub clusters: Vec<PriorCluster>,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct NewDemonstration {
    pub task: String,
    pub robot: String,
    pub session_id: Option<i64>,
    pub track_ids: Vec<i64>,
    pub data: Value,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemonstrationRecord {
    pub id: i64,
    pub task: String,
    pub robot: String,
    pub session_id: Option<i64>,
    pub track_ids: Vec<i64>,
    pub data: Value,
    pub created_at_unix_s: f64,
}

// ---------------------------------------------------------------------------------------
// Sample validation shared by add_track, import and the recorders.

/// What every sample of one track must agree on.
#[derive(Default, Clone, Copy, Debug)]
#[doc(hidden)]
pub struct TrackShape {
    with_t: Option<bool>,
    with_orientation: Option<bool>,
}

pub(crate) fn check_finite(v: f64, field: &str) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(invalid(field, format!("{v} is not finite")))
    }
}

impl TrackSample {
    /// Checks the sample against the track so far; returns it with a normalised quaternion.
    pub(crate) fn checked(mut self, shape: &mut TrackShape, at: &str) -> Result<TrackSample> {
        if let Some(t) = self.t_s {
            check_finite(t, &format!("{at} t_s"))?;
        }
        for (v, n) in self.position_m.iter().zip(["x", "y", "z"]) {
            check_finite(*v, &format!("{at} {n}"))?;
        }
        if let Some(q) = self.orientation_xyzw {
            for (v, n) in q.iter().zip(["qx", "qy", "qz", "qw"]) {
                check_finite(*v, &format!("{at} {n}"))?;
            }
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > mantis_tracks::QUATERNION_NORM_TOLERANCE {
                return Err(invalid(
                    format!("{at} qx,qy,qz,qw"),
                    format!(
                        "quaternion norm {norm:.6} is not within {} of 1",
                        mantis_tracks::QUATERNION_NORM_TOLERANCE
                    ),
                ));
            }
            // Dividing by a norm that is 1 up to rounding would only perturb the last bits.
            if (norm - 1.0).abs() > 1e-12 {
                self.orientation_xyzw = Some(q.map(|c| c / norm));
            }
        }
        let with_t = self.t_s.is_some();
        if *shape.with_t.get_or_insert(with_t) != with_t {
            return Err(invalid(
                format!("{at} t_s"),
                "mixes samples with and without time",
            ));
        }
        let with_q = self.orientation_xyzw.is_some();
        if *shape.with_orientation.get_or_insert(with_q) != with_q {
            return Err(invalid(
                format!("{at} orientation"),
                "mixes samples with and without orientation",
            ));
        }
        Ok(self)
    }
}

/// Stream values are stored as JSON arrays written and read here, with Rust's shortest
/// round-trip float formatting, so a value comes back bit for bit.
pub(crate) fn values_to_json(values: &[f64]) -> String {
    let mut s = String::with_capacity(values.len() * 12 + 2);
    s.push('[');
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        s.push_str(&v.to_string());
    }
    s.push(']');
    s
}

fn values_from_json(text: &str) -> Option<Vec<f64>> {
    let inner = text.trim().strip_prefix('[')?.strip_suffix(']')?.trim();
    if inner.is_empty() {
        return Some(Vec::new());
    }
    inner.split(',').map(|t| t.trim().parse().ok()).collect()
}

fn to_json_text(v: &Value) -> String {
    v.to_string()
}

fn from_json_text(text: &str, table: &'static str, id: i64, column: &'static str) -> Result<Value> {
    serde_json::from_str(text).map_err(|e| StoreError::Corrupt {
        table,
        id,
        column,
        message: e.to_string(),
    })
}

fn check_status(status: &str) -> Result<()> {
    if SESSION_STATUSES.contains(&status) {
        Ok(())
    } else {
        Err(invalid(
            "status",
            format!("'{status}' is not one of {}", SESSION_STATUSES.join(", ")),
        ))
    }
}

// ---------------------------------------------------------------------------------------
// The store

/// An open store. `Send` (the engine runs sessions on threads) but not `Sync`: share it
/// behind a `Mutex`, or open one per thread (each is a cheap SQLite connection).
pub struct Store {
    conn: Connection,
    path: PathBuf,
}

const SESSION_COLUMNS: &str = "id, label, kind, robot, scene, params_json, status, outcome_json, \
     error_message, started_at_unix_s, finished_at_unix_s, sim_duration_s";

const TRACK_INFO_SQL: &str = "SELECT t.id, t.session_id, t.name, t.source, t.created_at_unix_s, \
     t.complete, COUNT(s.seq), MAX(s.qw IS NOT NULL), MIN(s.t_s), MAX(s.t_s) \
     FROM tracks t LEFT JOIN track_samples s ON s.track_id = t.id";

const STREAM_INFO_SQL: &str = "SELECT t.id, t.session_id, t.name, t.unit, t.created_at_unix_s, \
     t.complete, COUNT(s.seq), MIN(s.t_s), MAX(s.t_s) \
     FROM streams t LEFT JOIN stream_samples s ON s.stream_id = t.id";

impl Store {
    /// Opens (creating it and the directory if missing) `<dir>/mantis.db`.
    pub fn open(dir: impl AsRef<Path>) -> Result<Store> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|source| StoreError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        Self::open_in(dir.join(DB_FILE_NAME))
    }

    /// Opens the database file at `path`, creating it (and its directory) if missing and
    /// upgrading its schema if it is older than this build.
    pub fn open_in(path: impl AsRef<Path>) -> Result<Store> {
        let path = path.as_ref().to_path_buf();
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|source| StoreError::Io {
                path: parent.to_path_buf(),
                source,
            })?;
        }
        let conn = connect(&path)?;
        migrate(&conn, &path)?;
        Ok(Store { conn, path })
    }

    /// Opens the store in [`default_data_dir`].
    pub fn open_default() -> Result<Store> {
        Self::open(default_data_dir()?)
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn schema_version(&self) -> Result<i64> {
        Ok(self
            .conn
            .query_row("SELECT MAX(version) FROM schema_version", [], |r| r.get(0))?)
    }

    /// `PRAGMA integrity_check`: `Ok` when SQLite finds nothing wrong, else its findings.
    pub fn integrity_check(&self) -> Result<()> {
        let mut stmt = self.conn.prepare("PRAGMA integrity_check")?;
        let rows: Vec<String> = stmt
            .query_map([], |r| r.get(0))?
            .collect::<rusqlite::Result<_>>()?;
        if rows == ["ok"] {
            Ok(())
        } else {
            Err(invalid("database", rows.join("; ")))
        }
    }

    // --- sessions -------------------------------------------------------------------

    /// Records a session as `running` from now; returns its store id.
    pub fn begin_session(&self, s: &NewSession) -> Result<i64> {
        self.conn.execute(
            "INSERT INTO sessions (label, kind, robot, scene, params_json, status, started_at_unix_s) \
             VALUES (?1, ?2, ?3, ?4, ?5, 'running', ?6)",
            params![s.label, s.kind, s.robot, s.scene, to_json_text(&s.params), now_unix_s()],
        )?;
        Ok(self.conn.last_insert_rowid())
    }

    /// Updates the status of a session that goes on (e.g. `paused`).
    pub fn set_session_status(&self, id: i64, status: &str) -> Result<()> {
        check_status(status)?;
        let n = self.conn.execute(
            "UPDATE sessions SET status = ?2 WHERE id = ?1",
            params![id, status],
        )?;
        if n == 0 {
            return Err(StoreError::NotFound {
                what: "session",
                id,
            });
        }
        Ok(())
    }

    /// Stores how a session ended and when.
    pub fn finish_session(&self, id: i64, end: &SessionEnd) -> Result<()> {
        check_status(&end.status)?;
        let n = self.conn.execute(
            "UPDATE sessions SET status = ?2, outcome_json = ?3, error_message = ?4, \
             finished_at_unix_s = ?5, sim_duration_s = ?6 WHERE id = ?1",
            params![
                id,
                end.status,
                end.outcome.as_ref().map(to_json_text),
                end.error,
                now_unix_s(),
                end.sim_duration_s
            ],
        )?;
        if n == 0 {
            return Err(StoreError::NotFound {
                what: "session",
                id,
            });
        }
        Ok(())
    }

    fn session_from_row(
        r: &rusqlite::Row<'_>,
    ) -> rusqlite::Result<(SessionRecord, String, Option<String>)> {
        Ok((
            SessionRecord {
                id: r.get(0)?,
                label: r.get(1)?,
                kind: r.get(2)?,
                robot: r.get(3)?,
                scene: r.get(4)?,
                params: Value::Null,
                status: r.get(6)?,
                outcome: None,
                error: r.get(8)?,
                started_at_unix_s: r.get(9)?,
                finished_at_unix_s: r.get(10)?,
                sim_duration_s: r.get(11)?,
            },
            r.get(5)?,
            r.get(7)?,
        ))
    }

    fn finish_session_row(
        (mut s, params_json, outcome_json): (SessionRecord, String, Option<String>),
    ) -> Result<SessionRecord> {
        s.params = from_json_text(&params_json, "session", s.id, "params_json")?;
        s.outcome = outcome_json
            .map(|t| from_json_text(&t, "session", s.id, "outcome_json"))
            .transpose()?;
        Ok(s)
    }

    pub fn get_session(&self, id: i64) -> Result<SessionRecord> {
        let row = self
            .conn
            .query_row(
                &format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = ?1"),
                [id],
                Self::session_from_row,
            )
            .optional()?
            .ok_or(StoreError::NotFound {
                what: "session",
                id,
            })?;
        Self::finish_session_row(row)
    }

    /// All sessions, oldest first.
    pub fn list_sessions(&self) -> Result<Vec<SessionRecord>> {
        self.query_sessions("ORDER BY id", -1)
    }

    /// The `limit` most recent sessions, newest first.
    pub fn recent_sessions(&self, limit: u32) -> Result<Vec<SessionRecord>> {
        self.query_sessions("ORDER BY id DESC", i64::from(limit))
    }

    fn query_sessions(&self, order: &str, limit: i64) -> Result<Vec<SessionRecord>> {
        let mut stmt = self.conn.prepare_cached(&format!(
            "SELECT {SESSION_COLUMNS} FROM sessions {order} LIMIT ?1"
        ))?;
        let rows = stmt
            .query_map([limit], Self::session_from_row)?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        rows.into_iter().map(Self::finish_session_row).collect()
    }

    // --- tracks ---------------------------------------------------------------------

    fn check_session(&self, session_id: Option<i64>) -> Result<()> {
        if let Some(id) = session_id {
            let exists: bool = self.conn.query_row(
                "SELECT EXISTS (SELECT 1 FROM sessions WHERE id = ?1)",
                [id],
                |r| r.get(0),
            )?;
            if !exists {
                return Err(StoreError::NotFound {
                    what: "session",
                    id,
                });
            }
        }
        Ok(())
    }

    pub(crate) fn insert_track(
        conn: &Connection,
        session_id: Option<i64>,
        name: &str,
        source: &str,
    ) -> Result<i64> {
        if name.trim().is_empty() {
            return Err(invalid("track name", "empty"));
        }
        conn.execute(
            "INSERT INTO tracks (session_id, name, source, created_at_unix_s) VALUES (?1, ?2, ?3, ?4)",
            params![session_id, name, source, now_unix_s()],
        )?;
        Ok(conn.last_insert_rowid())
    }

    pub(crate) fn insert_track_sample(
        stmt: &mut rusqlite::CachedStatement<'_>,
        track_id: i64,
        seq: i64,
        s: &TrackSample,
    ) -> rusqlite::Result<()> {
        let q = s.orientation_xyzw;
        stmt.execute(params![
            track_id,
            seq,
            s.t_s,
            s.position_m[0],
            s.position_m[1],
            s.position_m[2],
            q.map(|q| q[0]),
            q.map(|q| q[1]),
            q.map(|q| q[2]),
            q.map(|q| q[3]),
        ])?;
        Ok(())
    }

    pub(crate) const INSERT_TRACK_SAMPLE_SQL: &'static str = "INSERT INTO track_samples \
        (track_id, seq, t_s, x_m, y_m, z_m, qx, qy, qz, qw) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)";

    /// Stores a whole track in one transaction (all or nothing); `source` says where it came
    /// from (e.g. `api`).
    pub fn add_track(
        &self,
        session_id: Option<i64>,
        name: &str,
        source: &str,
        samples: &[TrackSample],
    ) -> Result<i64> {
        self.check_session(session_id)?;
        let mut shape = TrackShape::default();
        let checked = samples
            .iter()
            .enumerate()
            .map(|(i, s)| s.checked(&mut shape, &format!("sample {i}")))
            .collect::<Result<Vec<_>>>()?;
        let tx = write_tx(&self.conn)?;
        let id = Self::insert_track(&tx, session_id, name, source)?;
        {
            let mut stmt = tx.prepare_cached(Self::INSERT_TRACK_SAMPLE_SQL)?;
            for (seq, s) in checked.iter().enumerate() {
                Self::insert_track_sample(&mut stmt, id, seq as i64, s)?;
            }
        }
        tx.execute("UPDATE tracks SET complete = 1 WHERE id = ?1", [id])?;
        tx.commit()?;
        Ok(id)
    }

    /// Starts recording a track of `session_id` (or of no session): samples pushed to the
    /// returned recorder are committed at least every [`FLUSH_INTERVAL`].
    pub fn track_recorder(&self, session_id: Option<i64>, name: &str) -> Result<TrackRecorder> {
        self.check_session(session_id)?;
        let id = Self::insert_track(&self.conn, session_id, name, "recorded")?;
        Recorder::start(&self.path, id)
    }

    /// Starts recording a named scalar or vector stream of a session (`unit` e.g. `N`, `rad`).
    pub fn stream_recorder(
        &self,
        session_id: i64,
        name: &str,
        unit: Option<&str>,
    ) -> Result<StreamRecorder> {
        self.check_session(Some(session_id))?;
        if name.trim().is_empty() {
            return Err(invalid("stream name", "empty"));
        }
        self.conn.execute(
            "INSERT INTO streams (session_id, name, unit, created_at_unix_s) VALUES (?1, ?2, ?3, ?4)",
            params![session_id, name, unit, now_unix_s()],
        )?;
        let id = self.conn.last_insert_rowid();
        Recorder::start(&self.path, id)
    }

    fn track_info_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<TrackInfo> {
        Ok(TrackInfo {
            id: r.get(0)?,
            session_id: r.get(1)?,
            name: r.get(2)?,
            source: r.get(3)?,
            created_at_unix_s: r.get(4)?,
            complete: r.get(5)?,
            samples: r.get(6)?,
            with_orientation: r.get::<_, Option<bool>>(7)?.unwrap_or(false),
            t_first_s: r.get(8)?,
            t_last_s: r.get(9)?,
        })
    }

    pub fn track_info(&self, id: i64) -> Result<TrackInfo> {
        self.conn
            .query_row(
                &format!("{TRACK_INFO_SQL} WHERE t.id = ?1 GROUP BY t.id"),
                [id],
                Self::track_info_from_row,
            )
            .optional()?
            .ok_or(StoreError::NotFound { what: "track", id })
    }

    /// Tracks (of one session, or all), oldest first.
    pub fn list_tracks(&self, session_id: Option<i64>) -> Result<Vec<TrackInfo>> {
        let mut stmt = self.conn.prepare(&format!(
            "{TRACK_INFO_SQL} WHERE ?1 IS NULL OR t.session_id = ?1 GROUP BY t.id ORDER BY t.id"
        ))?;
        Ok(stmt
            .query_map([session_id], Self::track_info_from_row)?
            .collect::<rusqlite::Result<_>>()?)
    }

    pub fn get_track(&self, id: i64) -> Result<TrackRecord> {
        let info = self.track_info(id)?;
        let mut stmt = self.conn.prepare(
            "SELECT t_s, x_m, y_m, z_m, qx, qy, qz, qw FROM track_samples WHERE track_id = ?1 ORDER BY seq",
        )?;
        let samples = stmt
            .query_map([id], |r| {
                let q: [Option<f64>; 4] = [r.get(4)?, r.get(5)?, r.get(6)?, r.get(7)?];
                Ok(TrackSample {
                    t_s: r.get(0)?,
                    position_m: [r.get(1)?, r.get(2)?, r.get(3)?],
                    orientation_xyzw: match q {
                        [Some(x), Some(y), Some(z), Some(w)] => Some([x, y, z, w]),
                        _ => None,
                    },
                })
            })?
            .collect::<rusqlite::Result<_>>()?;
        Ok(TrackRecord { info, samples })
    }

    fn stream_info_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<StreamInfo> {
        Ok(StreamInfo {
            id: r.get(0)?,
            session_id: r.get(1)?,
            name: r.get(2)?,
            unit: r.get(3)?,
            created_at_unix_s: r.get(4)?,
            complete: r.get(5)?,
            samples: r.get(6)?,
            t_first_s: r.get(7)?,
            t_last_s: r.get(8)?,
        })
    }

    pub fn list_streams(&self, session_id: i64) -> Result<Vec<StreamInfo>> {
        let mut stmt = self.conn.prepare(&format!(
            "{STREAM_INFO_SQL} WHERE t.session_id = ?1 GROUP BY t.id ORDER BY t.id"
        ))?;
        Ok(stmt
            .query_map([session_id], Self::stream_info_from_row)?
            .collect::<rusqlite::Result<_>>()?)
    }

    pub fn get_stream(&self, id: i64) -> Result<StreamRecord> {
        let info = self
            .conn
            .query_row(
                &format!("{STREAM_INFO_SQL} WHERE t.id = ?1 GROUP BY t.id"),
                [id],
                Self::stream_info_from_row,
            )
            .optional()?
            .ok_or(StoreError::NotFound { what: "stream", id })?;
        let mut stmt = self.conn.prepare(
            "SELECT seq, t_s, values_json FROM stream_samples WHERE stream_id = ?1 ORDER BY seq",
        )?;
        let rows = stmt
            .query_map([id], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, f64>(1)?,
                    r.get::<_, String>(2)?,
                ))
            })?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        let samples = rows
            .into_iter()
            .map(|(seq, t_s, text)| {
                let values = values_from_json(&text).ok_or_else(|| StoreError::Corrupt {
                    table: "stream",
                    id,
                    column: "values_json",
                    message: format!("sample {seq}: '{text}' is not an array of numbers"),
                })?;
                Ok(StreamSample { t_s, values })
            })
            .collect::<Result<_>>()?;
        Ok(StreamRecord { info, samples })
    }

    // --- models ---------------------------------------------------------------------

    fn check_tracks(&self, ids: &[i64]) -> Result<()> {
        for &id in ids {
            self.track_info(id)?;
        }
        Ok(())
    }

    pub fn save_model(&self, m: &NewModel) -> Result<i64> {
        if m.kind.trim().is_empty() {
            return Err(invalid("model kind", "empty"));
        }
        self.check_session(m.session_id)?;
        self.check_tracks(&m.track_ids)?;
        let tx = write_tx(&self.conn)?;
        tx.execute(
            "INSERT INTO models (kind, name, session_id, settings_json, model_json, created_at_unix_s) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
            params![
                m.kind,
                m.name,
                m.session_id,
                to_json_text(&m.settings),
                to_json_text(&m.model),
                now_unix_s()
            ],
        )?;
        let id = tx.last_insert_rowid();
        for t in &m.track_ids {
            tx.execute(
                "INSERT OR IGNORE INTO model_tracks (model_id, track_id) VALUES (?1, ?2)",
                [id, *t],
            )?;
        }
        tx.commit()?;
        Ok(id)
    }

    fn linked_ids(&self, sql: &str, id: i64) -> Result<Vec<i64>> {
        let mut stmt = self.conn.prepare_cached(sql)?;
        Ok(stmt
            .query_map([id], |r| r.get(0))?
            .collect::<rusqlite::Result<_>>()?)
    }

    fn model_from_row(
        &self,
        r: (
            i64,
            String,
            Option<String>,
            Option<i64>,
            String,
            String,
            f64,
        ),
    ) -> Result<ModelRecord> {
        let (id, kind, name, session_id, settings, model, created_at_unix_s) = r;
        Ok(ModelRecord {
            id,
            kind,
            name,
            session_id,
            track_ids: self.linked_ids(
                "SELECT track_id FROM model_tracks WHERE model_id = ?1 ORDER BY track_id",
                id,
            )?,
            settings: from_json_text(&settings, "model", id, "settings_json")?,
            model: from_json_text(&model, "model", id, "model_json")?,
            created_at_unix_s,
        })
    }

    const MODEL_SQL: &'static str = "SELECT id, kind, name, session_id, settings_json, model_json, created_at_unix_s FROM models";

    #[allow(clippy::type_complexity)]
    fn model_row(
        r: &rusqlite::Row<'_>,
    ) -> rusqlite::Result<(
        i64,
        String,
        Option<String>,
        Option<i64>,
        String,
        String,
        f64,
    )> {
        Ok((
            r.get(0)?,
            r.get(1)?,
            r.get(2)?,
            r.get(3)?,
            r.get(4)?,
            r.get(5)?,
            r.get(6)?,
        ))
    }

    pub fn get_model(&self, id: i64) -> Result<ModelRecord> {
        let row = self
            .conn
            .query_row(
                &format!("{} WHERE id = ?1", Self::MODEL_SQL),
                [id],
                Self::model_row,
            )
            .optional()?
            .ok_or(StoreError::NotFound { what: "model", id })?;
        self.model_from_row(row)
    }

    /// Models (of one kind, or all), oldest first.
    pub fn list_models(&self, kind: Option<&str>) -> Result<Vec<ModelRecord>> {
        let mut stmt = self.conn.prepare(&format!(
            "{} WHERE ?1 IS NULL OR kind = ?1 ORDER BY id",
            Self::MODEL_SQL
        ))?;
        let rows = stmt
            .query_map([kind], Self::model_row)?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        rows.into_iter().map(|r| self.model_from_row(r)).collect()
    }

    // --- priors ---------------------------------------------------------------------

    /// Stores a set of learned clusters (a prior) in one transaction.
    pub fn save_clusters(&self, p: &NewPriorSet) -> Result<i64> {
        if p.name.trim().is_empty() {
            return Err(invalid("prior name", "empty"));
        }
        self.check_session(p.session_id)?;
        let tx = write_tx(&self.conn)?;
        tx.execute(
            "INSERT INTO prior_sets (name, session_id, settings_json, created_at_unix_s) VALUES (?1, ?2, ?3, ?4)",
            params![p.name, p.session_id, to_json_text(&p.settings), now_unix_s()],
        )?;
        let id = tx.last_insert_rowid();
        for (i, c) in p.clusters.iter().enumerate() {
            let members = serde_json::to_string(&c.members)
                .map_err(|e| invalid(format!("cluster {i} members"), e.to_string()))?;
            tx.execute(
                "INSERT INTO prior_clusters (prior_set_id, idx, model_kind, model_json, members_json, observations) \
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                params![id, i as i64, c.model_kind, to_json_text(&c.model), members, c.observations],
            )?;
        }
        tx.commit()?;
        Ok(id)
    }

    pub fn get_prior_set(&self, id: i64) -> Result<PriorSetRecord> {
        let (name, session_id, settings, created_at_unix_s) = self
            .conn
            .query_row(
                "SELECT name, session_id, settings_json, created_at_unix_s FROM prior_sets WHERE id = ?1",
                [id],
                |r| Ok((r.get::<_, String>(0)?, r.get(1)?, r.get::<_, String>(2)?, r.get(3)?)),
            )
            .optional()?
            .ok_or(StoreError::NotFound { what: "prior set", id })?;
        let mut stmt = self.conn.prepare(
            "SELECT model_kind, model_json, members_json, observations FROM prior_clusters \
             WHERE prior_set_id = ?1 ORDER BY idx",
        )?;
        let rows = stmt
            .query_map([id], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, String>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, i64>(3)?,
                ))
            })?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        let clusters = rows
            .into_iter()
            .map(|(model_kind, model, members, observations)| {
                Ok(PriorCluster {
                    model_kind,
                    model: from_json_text(&model, "prior set", id, "model_json")?,
                    members: serde_json::from_str(&members).map_err(|e| StoreError::Corrupt {
                        table: "prior set",
                        id,
                        column: "members_json",
                        message: e.to_string(),
                    })?,
                    observations,
                })
            })
            .collect::<Result<_>>()?;
        Ok(PriorSetRecord {
            id,
            name,
            session_id,
            settings: from_json_text(&settings, "prior set", id, "settings_json")?,
            created_at_unix_s,
            clusters,
        })
    }

    /// Prior sets (with this name, or all), oldest first.
    pub fn list_prior_sets(&self, name: Option<&str>) -> Result<Vec<PriorSetRecord>> {
        let ids: Vec<i64> = {
            let mut stmt = self
                .conn
                .prepare("SELECT id FROM prior_sets WHERE ?1 IS NULL OR name = ?1 ORDER BY id")?;
            stmt.query_map([name], |r| r.get(0))?
                .collect::<rusqlite::Result<_>>()?
        };
        ids.into_iter().map(|id| self.get_prior_set(id)).collect()
    }

    // --- demonstrations -------------------------------------------------------------

    pub fn save_demonstration(&self, d: &NewDemonstration) -> Result<i64> {
        if d.task.trim().is_empty() {
            return Err(invalid("demonstration task", "empty"));
        }
        self.check_session(d.session_id)?;
        self.check_tracks(&d.track_ids)?;
        let tx = write_tx(&self.conn)?;
        tx.execute(
            "INSERT INTO demonstrations (task, robot, session_id, data_json, created_at_unix_s) \
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![
                d.task,
                d.robot,
                d.session_id,
                to_json_text(&d.data),
                now_unix_s()
            ],
        )?;
        let id = tx.last_insert_rowid();
        for t in &d.track_ids {
            tx.execute(
                "INSERT OR IGNORE INTO demonstration_tracks (demonstration_id, track_id) VALUES (?1, ?2)",
                [id, *t],
            )?;
        }
        tx.commit()?;
        Ok(id)
    }

    pub fn get_demonstration(&self, id: i64) -> Result<DemonstrationRecord> {
        let (task, robot, session_id, data, created_at_unix_s) = self
            .conn
            .query_row(
                "SELECT task, robot, session_id, data_json, created_at_unix_s FROM demonstrations WHERE id = ?1",
                [id],
                |r| Ok((r.get::<_, String>(0)?, r.get::<_, String>(1)?, r.get(2)?, r.get::<_, String>(3)?, r.get(4)?)),
            )
            .optional()?
            .ok_or(StoreError::NotFound { what: "demonstration", id })?;
        Ok(DemonstrationRecord {
            id,
            task,
            robot,
            session_id,
            track_ids: self.linked_ids(
                "SELECT track_id FROM demonstration_tracks WHERE demonstration_id = ?1 ORDER BY track_id",
                id,
            )?,
            data: from_json_text(&data, "demonstration", id, "data_json")?,
            created_at_unix_s,
        })
    }

    /// Demonstrations (of one task, or all), oldest first.
    pub fn list_demonstrations(&self, task: Option<&str>) -> Result<Vec<DemonstrationRecord>> {
        let ids: Vec<i64> = {
            let mut stmt = self.conn.prepare(
                "SELECT id FROM demonstrations WHERE ?1 IS NULL OR task = ?1 ORDER BY id",
            )?;
            stmt.query_map([task], |r| r.get(0))?
                .collect::<rusqlite::Result<_>>()?
        };
        ids.into_iter()
            .map(|id| self.get_demonstration(id))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn store_is_send() {
        fn send<T: Send>() {}
        send::<Store>();
        send::<TrackRecorder>();
        send::<StreamRecorder>();
    }

    #[test]
    fn stream_values_round_trip_bit_for_bit() {
        let v = vec![0.1, -1e-300, 1e300, 2.0, f64::MIN_POSITIVE, 1.0 / 3.0];
        assert_eq!(values_from_json(&values_to_json(&v)).unwrap(), v);
        assert_eq!(values_from_json("[]").unwrap(), Vec::<f64>::new());
        assert!(values_from_json("[1,x]").is_none());
    }
}
