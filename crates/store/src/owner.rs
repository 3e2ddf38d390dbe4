//! Who runs a session. Several processes may record into one data dir, and a process that is
//! killed cannot mark its sessions as ended; so each process that begins sessions holds an
//! exclusive OS lock (`flock`) on its own file `locks/<token>.lock` beside the database for
//! as long as it lives, and writes its token into the rows it begins. The kernel drops the
//! lock when the process dies, however it dies: a row whose owner's lock can be taken (or
//! whose lock file is gone) belongs to no live process.
//!
//! A lock file appears under its final name only once it is locked (it is locked under a
//! temporary name and renamed), so finding a `.lock` file unlocked always means its owner
//! has ended, and such a file may be deleted.

use std::fs::{File, OpenOptions, TryLockError};
use std::hash::{BuildHasher, Hasher, RandomState};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use rusqlite::Connection;

use crate::error::{Result, StoreError};
use crate::paths::LOCKS_DIR_NAME;

const LOCK_SUFFIX: &str = ".lock";

/// The statuses of a session that has not ended, as an SQL list.
pub(crate) const OPEN_STATUSES_SQL: &str = "('starting', 'running', 'paused')";

/// The `error_message` of a session whose process ended before it did.
pub(crate) const INTERRUPTED_MESSAGE: &str = "its process ended before the session did";

/// The lock a live process holds; dropping it deletes the file and releases the lock.
#[derive(Debug)]
pub(crate) struct Owner {
    token: String,
    path: PathBuf,
    _file: File,
}

/// The folder of the lock files of the database at `db_path`.
pub(crate) fn locks_dir(db_path: &Path) -> PathBuf {
    let dir = db_path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    dir.join(LOCKS_DIR_NAME)
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> StoreError + '_ {
    move |source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// A token no other process (and no other store of this process) uses: the process id and
/// 64 random bits.
fn new_token() -> String {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let mut h = RandomState::new().build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    format!("{}-{:016x}", std::process::id(), h.finish())
}

/// Tokens are what [`new_token`] makes; anything else in a row cannot name a lock file.
fn is_token(token: &str) -> bool {
    !token.is_empty()
        && token.len() <= 64
        && token.bytes().all(|b| b.is_ascii_hexdigit() || b == b'-')
}

impl Owner {
    /// Creates and locks a new lock file in `dir`.
    pub(crate) fn acquire(dir: &Path) -> Result<Owner> {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
        let token = new_token();
        let path = dir.join(format!("{token}{LOCK_SUFFIX}"));
        let pending = dir.join(format!("{token}{LOCK_SUFFIX}.new"));
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&pending)
            .map_err(io_error(&pending))?;
        let locked = file.try_lock().map_err(|e| match e {
            TryLockError::Error(source) => StoreError::Io {
                path: pending.clone(),
                source,
            },
            TryLockError::WouldBlock => StoreError::Io {
                path: pending.clone(),
                source: std::io::Error::other("a new lock file is locked by someone else"),
            },
        });
        let renamed = locked
            .and_then(|()| {
                // For whoever looks at the folder; the lock, not the text, is what counts.
                writeln!(file, "pid {}", std::process::id()).map_err(io_error(&pending))
            })
            .and_then(|()| std::fs::rename(&pending, &path).map_err(io_error(&path)));
        if let Err(e) = renamed {
            let _ = std::fs::remove_file(&pending);
            return Err(e);
        }
        Ok(Owner {
            token,
            path,
            _file: file,
        })
    }

    pub(crate) fn token(&self) -> &str {
        &self.token
    }
}

impl Drop for Owner {
    fn drop(&mut self) {
        // Deleted while still locked, so nobody can take a lock on a file that is about to
        // go; the lock itself goes with the file handle just after.
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether the process of `token` has ended. A lock file found unlocked is deleted.
pub(crate) fn has_ended(dir: &Path, token: &str) -> Result<bool> {
    if !is_token(token) {
        return Ok(true);
    }
    let path = dir.join(format!("{token}{LOCK_SUFFIX}"));
    let file = match File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(true),
        Err(source) => return Err(StoreError::Io { path, source }),
    };
    match file.try_lock() {
        Ok(()) => {
            // Its owner is gone for good (tokens are never reused): nobody will ask again.
            let _ = std::fs::remove_file(&path);
            Ok(true)
        }
        Err(TryLockError::WouldBlock) => Ok(false),
        Err(TryLockError::Error(source)) => Err(StoreError::Io { path, source }),
    }
}

/// Deletes the lock files of ended processes (those that ended with no open session leave
/// their file behind too).
pub(crate) fn remove_stale(dir: &Path) -> Result<()> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(source) => {
            return Err(StoreError::Io {
                path: dir.to_path_buf(),
                source,
            });
        }
    };
    for entry in entries {
        let entry = entry.map_err(io_error(dir))?;
        let name = entry.file_name();
        if let Some(token) = name.to_str().and_then(|n| n.strip_suffix(LOCK_SUFFIX))
            && is_token(token)
        {
            has_ended(dir, token)?;
        }
    }
    Ok(())
}

/// Marks `interrupted` the open sessions of ended owners (rows of older builds, without an
/// owner, are left to the migration that added owners); returns their ids.
pub(crate) fn interrupt_ended_sessions(conn: &Connection, dir: &Path) -> Result<Vec<i64>> {
    let owners: Vec<String> = conn
        .prepare(&format!(
            "SELECT DISTINCT owner FROM sessions WHERE owner IS NOT NULL AND status IN {OPEN_STATUSES_SQL}"
        ))?
        .query_map([], |r| r.get(0))?
        .collect::<rusqlite::Result<_>>()?;
    let mut interrupted = Vec::new();
    for token in owners {
        if !has_ended(dir, &token)? {
            continue;
        }
        let mut stmt = conn.prepare(&format!(
            "UPDATE sessions SET status = 'interrupted', error_message = COALESCE(error_message, ?2) \
             WHERE owner = ?1 AND status IN {OPEN_STATUSES_SQL} RETURNING id"
        ))?;
        let ids = stmt
            .query_map(rusqlite::params![token, INTERRUPTED_MESSAGE], |r| r.get(0))?
            .collect::<rusqlite::Result<Vec<i64>>>()?;
        interrupted.extend(ids);
    }
    remove_stale(dir)?;
    interrupted.sort_unstable();
    Ok(interrupted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_is_alive_and_a_released_one_has_ended() {
        let dir = tempfile::tempdir().unwrap();
        let a = Owner::acquire(dir.path()).unwrap();
        let b = Owner::acquire(dir.path()).unwrap();
        assert_ne!(a.token(), b.token());
        assert!(is_token(a.token()), "{}", a.token());
        // flock locks belong to open files, so this process's own second look conflicts too.
        assert!(!has_ended(dir.path(), a.token()).unwrap());
        let token = a.token().to_owned();
        drop(a);
        assert!(has_ended(dir.path(), &token).unwrap());
        assert!(!has_ended(dir.path(), b.token()).unwrap());
        assert!(has_ended(dir.path(), "../../etc/passwd").unwrap());
    }

    #[test]
    fn an_unlocked_lock_file_is_removed_and_a_held_one_kept() {
        let dir = tempfile::tempdir().unwrap();
        let live = Owner::acquire(dir.path()).unwrap();
        // What a killed process leaves: the file, no lock.
        let dead = dir.path().join(format!("{}{LOCK_SUFFIX}", new_token()));
        std::fs::write(&dead, "pid 1\n").unwrap();
        remove_stale(dir.path()).unwrap();
        assert!(!dead.exists());
        assert!(live.path.exists());
        let path = live.path.clone();
        drop(live);
        assert!(!path.exists());
    }
}
