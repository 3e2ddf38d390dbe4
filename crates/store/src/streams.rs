//! The `streams` and `stream_samples` tables: named scalar or vector signals of a session
//! (joint positions, sensor readings), one dimension per stream.

use rusqlite::{Connection, OptionalExtension, params};
use serde::{Deserialize, Serialize};

use crate::connection::{Store, now_unix_s};
use crate::error::{Result, StoreError, check_finite, invalid};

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

const STREAM_INFO_SQL: &str = "SELECT t.id, t.session_id, t.name, t.unit, t.created_at_unix_s, \
     t.complete, COUNT(s.seq), MIN(s.t_s), MAX(s.t_s) \
     FROM streams t LEFT JOIN stream_samples s ON s.stream_id = t.id";

pub(crate) const INSERT_STREAM_SAMPLE_SQL: &str =
    "INSERT INTO stream_samples (stream_id, seq, t_s, values_json) VALUES (?1, ?2, ?3, ?4)";

pub(crate) const COMPLETE_STREAM_SQL: &str = "UPDATE streams SET complete = 1 WHERE id = ?1";

impl StreamSample {
    /// Checks the sample against the stream so far (`dim`: its dimension, fixed by the
    /// first sample).
    pub(crate) fn checked(self, dim: &mut Option<usize>, seq: u64) -> Result<StreamSample> {
        check_finite(self.t_s, &format!("sample {seq} t_s"))?;
        for (i, v) in self.values.iter().enumerate() {
            check_finite(*v, &format!("sample {seq} values[{i}]"))?;
        }
        if self.values.is_empty() {
            return Err(invalid(format!("sample {seq} values"), "empty"));
        }
        let want = *dim.get_or_insert(self.values.len());
        if want != self.values.len() {
            return Err(invalid(
                format!("sample {seq} values"),
                format!("{} values, but the stream has {want}", self.values.len()),
            ));
        }
        Ok(self)
    }
}

pub(crate) fn check_stream_name(name: &str) -> Result<()> {
    if name.trim().is_empty() {
        Err(invalid("stream name", "empty"))
    } else {
        Ok(())
    }
}

/// Adds an empty, incomplete stream row; returns its id.
pub(crate) fn insert_stream(
    conn: &Connection,
    session_id: i64,
    name: &str,
    unit: Option<&str>,
) -> Result<i64> {
    check_stream_name(name)?;
    conn.execute(
        "INSERT INTO streams (session_id, name, unit, created_at_unix_s) VALUES (?1, ?2, ?3, ?4)",
        params![session_id, name, unit, now_unix_s()],
    )?;
    Ok(conn.last_insert_rowid())
}

pub(crate) fn insert_stream_sample(
    stmt: &mut rusqlite::CachedStatement<'_>,
    stream_id: i64,
    seq: i64,
    s: &StreamSample,
) -> rusqlite::Result<()> {
    stmt.execute(params![stream_id, seq, s.t_s, values_to_json(&s.values)])?;
    Ok(())
}

/// Stream values are stored as JSON arrays written and read here, with Rust's shortest
/// round-trip float formatting, so a value comes back bit for bit.
fn values_to_json(values: &[f64]) -> String {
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

impl Store {
    pub fn list_streams(&self, session_id: i64) -> Result<Vec<StreamInfo>> {
        let mut stmt = self.conn.prepare(&format!(
            "{STREAM_INFO_SQL} WHERE t.session_id = ?1 GROUP BY t.id ORDER BY t.id"
        ))?;
        Ok(stmt
            .query_map([session_id], stream_info_from_row)?
            .collect::<rusqlite::Result<_>>()?)
    }

    pub fn get_stream(&self, id: i64) -> Result<StreamRecord> {
        let info = self
            .conn
            .query_row(
                &format!("{STREAM_INFO_SQL} WHERE t.id = ?1 GROUP BY t.id"),
                [id],
                stream_info_from_row,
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_values_round_trip_bit_for_bit() {
        let v = vec![0.1, -1e-300, 1e300, 2.0, f64::MIN_POSITIVE, 1.0 / 3.0];
        assert_eq!(values_from_json(&values_to_json(&v)).unwrap(), v);
        assert_eq!(values_from_json("[]").unwrap(), Vec::<f64>::new());
        assert!(values_from_json("[1,x]").is_none());
    }
}
