//! The `demonstrations` and `demonstration_tracks` tables: what a teacher showed a robot for
//! a task (the series itself is read and written by `demo_io`).

use rusqlite::{OptionalExtension, params};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::connection::{Store, from_json_text, now_unix_s, to_json_text, write_tx};
use crate::error::{Result, StoreError, invalid};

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

impl Store {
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
