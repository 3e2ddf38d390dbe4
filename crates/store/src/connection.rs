//! An open store: the SQLite connection with the settings every connection shares (WAL,
//! `synchronous = NORMAL`, foreign keys, busy timeout), the migrations run on open, and the
//! JSON text columns' encoding. Every table's file adds its own methods to [`Store`].

use std::cell::OnceCell;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use rusqlite::{Connection, Transaction, TransactionBehavior, params};
use serde_json::Value;

use crate::error::{Result, StoreError, invalid};
use crate::owner::{self, Owner};
use crate::paths::{DATA_DIR_ENV, DB_FILE_NAME};
use crate::schema::{self, SCHEMA_VERSION};

/// How long a connection waits for another writer before giving up.
const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// An open store. `Send` (the engine runs sessions on threads) but not `Sync`: share it
/// behind a `Mutex`, or open one per thread (each is a cheap SQLite connection).
pub struct Store {
    pub(crate) conn: Connection,
    pub(crate) path: PathBuf,
    /// Taken when this store begins its first session, held while it lives.
    owner: OnceCell<Arc<Owner>>,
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
        .map_or(0.0, |d| d.as_secs_f64())
}

/// Opens a connection with the settings every store connection shares.
pub(crate) fn connect(path: &Path) -> Result<Connection> {
    let open_err = |source| StoreError::Open {
        path: path.to_path_buf(),
        source,
    };
    let conn = Connection::open(path).map_err(open_err)?;
    conn.busy_timeout(BUSY_TIMEOUT).map_err(open_err)?;
    let mode = wal_mode(&conn).map_err(open_err)?;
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

/// Puts the database in WAL mode (persistent in the file, so only its first connection ever
/// changes it) and answers the mode it is in. Switching needs the database to itself, and
/// SQLite answers "database is locked" at once rather than waiting when another process
/// holds it (several `mantis run --jobs` children opening a new store together): retry for
/// as long as the busy timeout.
fn wal_mode(conn: &Connection) -> rusqlite::Result<String> {
    let current: String = conn.pragma_query_value(None, "journal_mode", |r| r.get(0))?;
    if current.eq_ignore_ascii_case("wal") {
        return Ok(current);
    }
    let started = std::time::Instant::now();
    loop {
        match conn.pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get(0)) {
            Err(rusqlite::Error::SqliteFailure(e, _))
                if e.code == rusqlite::ErrorCode::DatabaseBusy
                    && started.elapsed() < BUSY_TIMEOUT =>
            {
                std::thread::sleep(Duration::from_millis(50));
            }
            other => return other,
        }
    }
}

/// A write transaction that takes the write lock up front, so it waits (`busy_timeout`) for
/// a recorder instead of failing when it upgrades from reading to writing.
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

pub(crate) fn to_json_text(v: &Value) -> String {
    v.to_string()
}

pub(crate) fn from_json_text(
    text: &str,
    table: &'static str,
    id: i64,
    column: &'static str,
) -> Result<Value> {
    serde_json::from_str(text).map_err(|e| StoreError::Corrupt {
        table,
        id,
        column,
        message: e.to_string(),
    })
}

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
    /// upgrading its schema if it is older than this build. Sessions left open by processes
    /// that have ended become `interrupted`.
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
        let store = Store {
            conn,
            path,
            owner: OnceCell::new(),
        };
        store.interrupt_ended_sessions()?;
        Ok(store)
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

    /// The ids `sql` (one `?1` parameter) selects, in its order.
    pub(crate) fn linked_ids(&self, sql: &str, id: i64) -> Result<Vec<i64>> {
        let mut stmt = self.conn.prepare_cached(sql)?;
        Ok(stmt
            .query_map([id], |r| r.get(0))?
            .collect::<rusqlite::Result<_>>()?)
    }

    /// The lock that marks this store's sessions as run by a live process, taken on first use.
    pub(crate) fn owner(&self) -> Result<&Arc<Owner>> {
        if let Some(owner) = self.owner.get() {
            return Ok(owner);
        }
        let owner = Arc::new(Owner::acquire(&owner::locks_dir(&self.path))?);
        Ok(self.owner.get_or_init(|| owner))
    }

    /// This store's lock if it has begun a session, for the writers that record it.
    pub(crate) fn owner_if_any(&self) -> Option<Arc<Owner>> {
        self.owner.get().cloned()
    }

    /// Marks `interrupted` every open session (`starting`, `running`, `paused`) whose
    /// process has ended, and deletes the ended processes' lock files; returns the sessions
    /// it marked. Runs when a store opens and when it begins a session.
    pub fn interrupt_ended_sessions(&self) -> Result<Vec<i64>> {
        owner::interrupt_ended_sessions(&self.conn, &owner::locks_dir(&self.path))
    }
}
