//! The `demonstrations` and `demonstration_tracks` tables: what a teacher showed a robot for
//! a task (the series itself is read and written by `demo_io`). Demonstrations are the one
//! kind of row a user curates by hand (a bad take is deleted, an idle start trimmed), so
//! deleting and rewriting them are store operations: deletes are all or nothing and touch
//! only the named rows and their track links (never the tracks, sessions or other demos).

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

/// One demonstration and its track links, inside the caller's transaction.
fn insert(tx: &rusqlite::Transaction<'_>, d: &NewDemonstration) -> Result<i64> {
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
    Ok(id)
}

impl Store {
    pub fn save_demonstration(&self, d: &NewDemonstration) -> Result<i64> {
        if d.task.trim().is_empty() {
            return Err(invalid("demonstration task", "empty"));
        }
        self.check_session(d.session_id)?;
        self.check_tracks(&d.track_ids)?;
        let tx = write_tx(&self.conn)?;
        let id = insert(&tx, d)?;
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

    /// Saves several demonstrations in one transaction: all are stored or none. Each one's
    /// `data` must be a valid series (as an import checks it).
    pub fn save_demonstrations(&self, demos: &[NewDemonstration]) -> Result<Vec<i64>> {
        for (i, d) in demos.iter().enumerate() {
            if d.task.trim().is_empty() {
                return Err(invalid(format!("demonstration {i} task"), "empty"));
            }
            crate::demo_io::checked_series(&d.data, &format!("demonstration {i} data"))?;
            self.check_session(d.session_id)?;
            self.check_tracks(&d.track_ids)?;
        }
        let tx = write_tx(&self.conn)?;
        let mut ids = Vec::with_capacity(demos.len());
        for d in demos {
            ids.push(insert(&tx, d)?);
        }
        tx.commit()?;
        Ok(ids)
    }

    /// Deletes demonstration `id` and its track links (not the tracks).
    pub fn delete_demonstration(&self, id: i64) -> Result<()> {
        self.delete_demonstrations(&[id]).map(|_| ())
    }

    /// Deletes the demonstrations `ids` and their track links, all or nothing: an unknown
    /// id is `NotFound` and nothing is deleted. Repeated ids count once. Returns how many
    /// rows were deleted.
    pub fn delete_demonstrations(&self, ids: &[i64]) -> Result<usize> {
        let tx = write_tx(&self.conn)?;
        let mut deleted = 0;
        let mut seen = std::collections::BTreeSet::new();
        for &id in ids {
            if !seen.insert(id) {
                continue;
            }
            tx.execute(
                "DELETE FROM demonstration_tracks WHERE demonstration_id = ?1",
                [id],
            )?;
            let n = tx.execute("DELETE FROM demonstrations WHERE id = ?1", [id])?;
            if n == 0 {
                // Dropping the transaction rolls back the rows deleted before this one.
                return Err(StoreError::NotFound {
                    what: "demonstration",
                    id,
                });
            }
            deleted += n;
        }
        tx.commit()?;
        Ok(deleted)
    }

    /// Replaces demonstration `id`'s `data`, which must be a valid series (as an import
    /// checks it); the task, robot, session and track links stay.
    pub fn update_demonstration_data(&self, id: i64, data: &Value) -> Result<()> {
        crate::demo_io::checked_series(data, &format!("demonstration {id} data"))?;
        let n = write_tx(&self.conn).and_then(|tx| {
            let n = tx.execute(
                "UPDATE demonstrations SET data_json = ?1 WHERE id = ?2",
                params![to_json_text(data), id],
            )?;
            tx.commit()?;
            Ok(n)
        })?;
        if n == 0 {
            return Err(StoreError::NotFound {
                what: "demonstration",
                id,
            });
        }
        Ok(())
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
