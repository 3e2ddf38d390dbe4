//! The `tracks` and `track_samples` tables: pose trajectories of one link, recorded during a
//! session or imported from files, and the checks every sample passes on the way in.

use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};

use crate::connection::{Store, now_unix_s, write_tx};
use crate::error::{Result, StoreError, check_finite, invalid};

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

/// What every sample of one track must agree on (public only as the recorders' sealed
/// sample shape; not reachable from outside the crate).
#[derive(Default, Clone, Copy, Debug)]
pub struct TrackShape {
    with_t: Option<bool>,
    with_orientation: Option<bool>,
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

const TRACK_INFO_SQL: &str = "SELECT t.id, t.session_id, t.name, t.source, t.created_at_unix_s, \
     t.complete, COUNT(s.seq), MAX(s.qw IS NOT NULL), MIN(s.t_s), MAX(s.t_s) \
     FROM tracks t LEFT JOIN track_samples s ON s.track_id = t.id";

pub(crate) const INSERT_TRACK_SAMPLE_SQL: &str = "INSERT INTO track_samples \
    (track_id, seq, t_s, x_m, y_m, z_m, qx, qy, qz, qw) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)";

pub(crate) const COMPLETE_TRACK_SQL: &str = "UPDATE tracks SET complete = 1 WHERE id = ?1";

/// Adds an empty, incomplete track row; returns its id.
pub(crate) fn insert_track(
    conn: &Connection,
    session_id: Option<i64>,
    name: &str,
    source: &str,
) -> Result<i64> {
    check_track_name(name)?;
    conn.execute(
        "INSERT INTO tracks (session_id, name, source, created_at_unix_s) VALUES (?1, ?2, ?3, ?4)",
        params![session_id, name, source, now_unix_s()],
    )?;
    Ok(conn.last_insert_rowid())
}

pub(crate) fn check_track_name(name: &str) -> Result<()> {
    if name.trim().is_empty() {
        Err(invalid("track name", "empty"))
    } else {
        Ok(())
    }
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

impl Store {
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
        let id = insert_track(&tx, session_id, name, source)?;
        {
            let mut stmt = tx.prepare_cached(INSERT_TRACK_SAMPLE_SQL)?;
            for (seq, s) in checked.iter().enumerate() {
                insert_track_sample(&mut stmt, id, seq as i64, s)?;
            }
        }
        tx.execute(COMPLETE_TRACK_SQL, [id])?;
        tx.commit()?;
        Ok(id)
    }

    pub fn track_info(&self, id: i64) -> Result<TrackInfo> {
        self.conn
            .query_row(
                &format!("{TRACK_INFO_SQL} WHERE t.id = ?1 GROUP BY t.id"),
                [id],
                track_info_from_row,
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
            .query_map([session_id], track_info_from_row)?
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

    /// `NotFound` for the first id that is not a stored track.
    pub(crate) fn check_tracks(&self, ids: &[i64]) -> Result<()> {
        for &id in ids {
            self.track_info(id)?;
        }
        Ok(())
    }
}
