//! The `sessions` table: one row per session the engine ran, from `running` to how it
//! ended, tagged with the process that runs it (see [`crate::owner`]).

use rusqlite::{OptionalExtension, params};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::connection::{Store, from_json_text, now_unix_s, to_json_text};
use crate::error::{Result, StoreError, invalid};

/// Statuses a session may be stored with: the engine's `SessionStatus` names, and
/// `interrupted` for a session whose process ended before it did.
pub const SESSION_STATUSES: &[&str] = &[
    "starting",
    "running",
    "paused",
    "stopped",
    "completed",
    "failed",
    "interrupted",
];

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

const SESSION_COLUMNS: &str = "id, label, kind, robot, scene, params_json, status, outcome_json, \
     error_message, started_at_unix_s, finished_at_unix_s, sim_duration_s";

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

/// A row as read, with its JSON columns still text.
type SessionRow = (SessionRecord, String, Option<String>);

fn session_from_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<SessionRow> {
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

fn decode_session((mut s, params_json, outcome_json): SessionRow) -> Result<SessionRecord> {
    s.params = from_json_text(&params_json, "session", s.id, "params_json")?;
    s.outcome = outcome_json
        .map(|t| from_json_text(&t, "session", s.id, "outcome_json"))
        .transpose()?;
    Ok(s)
}

impl Store {
    /// Records a session as `running` from now, owned by this process; returns its store id.
    /// Sessions of processes that have ended are marked `interrupted` first.
    pub fn begin_session(&self, s: &NewSession) -> Result<i64> {
        let owner = self.owner()?.token().to_owned();
        self.interrupt_ended_sessions()?;
        self.conn.execute(
            "INSERT INTO sessions (label, kind, robot, scene, params_json, status, started_at_unix_s, owner) \
             VALUES (?1, ?2, ?3, ?4, ?5, 'running', ?6, ?7)",
            params![
                s.label,
                s.kind,
                s.robot,
                s.scene,
                to_json_text(&s.params),
                now_unix_s(),
                owner
            ],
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

    pub fn get_session(&self, id: i64) -> Result<SessionRecord> {
        let row = self
            .conn
            .query_row(
                &format!("SELECT {SESSION_COLUMNS} FROM sessions WHERE id = ?1"),
                [id],
                session_from_row,
            )
            .optional()?
            .ok_or(StoreError::NotFound {
                what: "session",
                id,
            })?;
        decode_session(row)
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
            .query_map([limit], session_from_row)?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        rows.into_iter().map(decode_session).collect()
    }

    /// `NotFound` unless `session_id` is `None` or a stored session.
    pub(crate) fn check_session(&self, session_id: Option<i64>) -> Result<()> {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_statuses_are_the_statuses_that_have_not_ended() {
        let open: Vec<&str> = SESSION_STATUSES
            .iter()
            .copied()
            .filter(|s| crate::owner::OPEN_STATUSES_SQL.contains(&format!("'{s}'")))
            .collect();
        assert_eq!(open, ["starting", "running", "paused"]);
        assert!(check_status("interrupted").is_ok());
    }
}
