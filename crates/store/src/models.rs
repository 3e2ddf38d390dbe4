//! The `models` and `model_tracks` tables: learned models (articulation, calibration, touch,
//! …) with their provenance: the session, the tracks and the settings they were learned from.

use rusqlite::{OptionalExtension, params};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::connection::{Store, from_json_text, now_unix_s, to_json_text, write_tx};
use crate::error::{Result, StoreError, invalid};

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

const MODEL_SQL: &str =
    "SELECT id, kind, name, session_id, settings_json, model_json, created_at_unix_s FROM models";

/// A `models` row as read, with its JSON columns still text.
struct ModelRow {
    id: i64,
    kind: String,
    name: Option<String>,
    session_id: Option<i64>,
    settings_json: String,
    model_json: String,
    created_at_unix_s: f64,
}

fn model_row(r: &rusqlite::Row<'_>) -> rusqlite::Result<ModelRow> {
    Ok(ModelRow {
        id: r.get(0)?,
        kind: r.get(1)?,
        name: r.get(2)?,
        session_id: r.get(3)?,
        settings_json: r.get(4)?,
        model_json: r.get(5)?,
        created_at_unix_s: r.get(6)?,
    })
}

impl Store {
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

    fn decode_model(&self, r: ModelRow) -> Result<ModelRecord> {
        Ok(ModelRecord {
            id: r.id,
            kind: r.kind,
            name: r.name,
            session_id: r.session_id,
            track_ids: self.linked_ids(
                "SELECT track_id FROM model_tracks WHERE model_id = ?1 ORDER BY track_id",
                r.id,
            )?,
            settings: from_json_text(&r.settings_json, "model", r.id, "settings_json")?,
            model: from_json_text(&r.model_json, "model", r.id, "model_json")?,
            created_at_unix_s: r.created_at_unix_s,
        })
    }

    pub fn get_model(&self, id: i64) -> Result<ModelRecord> {
        let row = self
            .conn
            .query_row(&format!("{MODEL_SQL} WHERE id = ?1"), [id], model_row)
            .optional()?
            .ok_or(StoreError::NotFound { what: "model", id })?;
        self.decode_model(row)
    }

    /// Models (of one kind, or all), oldest first.
    pub fn list_models(&self, kind: Option<&str>) -> Result<Vec<ModelRecord>> {
        let mut stmt = self.conn.prepare(&format!(
            "{MODEL_SQL} WHERE ?1 IS NULL OR kind = ?1 ORDER BY id"
        ))?;
        let rows = stmt
            .query_map([kind], model_row)?
            .collect::<rusqlite::Result<Vec<_>>>()?;
        rows.into_iter().map(|r| self.decode_model(r)).collect()
    }
}
