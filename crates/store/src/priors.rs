//! The `prior_sets` and `prior_clusters` tables: learned priors over articulation models, as
//! sets of clusters (a shared model and the trajectories it explains).

use rusqlite::{OptionalExtension, params};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::connection::{Store, from_json_text, now_unix_s, to_json_text, write_tx};
use crate::error::{Result, StoreError, invalid};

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

impl Store {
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
}
