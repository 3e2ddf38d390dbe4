//! One demonstration as an episode of a dataset: its series and everything else its `data`
//! carries (objects, joints, kinematics, layout, rate, source), which the Mantis format
//! keeps and LeRobot has no place for.

use mantis_store::{DemoSeries, DemonstrationRecord, series_of};
use serde_json::{Map, Value};

use crate::error::Result;

/// The teaching convention's action: where the hand goes and how closed the gripper is.
pub const ACTION_COLUMNS: [&str; 4] = ["hand.x", "hand.y", "hand.z", "gripper"];

/// The keys of a demonstration's `data` that hold the series itself.
const SERIES_KEYS: [&str; 3] = ["columns", "t_s", "rows"];

#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// The stored demonstration's id.
    pub id: i64,
    pub task: String,
    pub robot: String,
    pub session_id: Option<i64>,
    pub series: DemoSeries,
    /// The rest of the demonstration's `data`.
    pub extra: Map<String, Value>,
}

impl Episode {
    pub fn from_record(d: &DemonstrationRecord) -> Result<Episode> {
        let series = series_of(d)?;
        let mut extra = d.data.as_object().cloned().unwrap_or_default();
        for k in SERIES_KEYS {
            extra.remove(k);
        }
        Ok(Episode {
            id: d.id,
            task: d.task.clone(),
            robot: d.robot.clone(),
            session_id: d.session_id,
            series,
            extra,
        })
    }

    /// The demonstration's `data` again: the extra keys and the series.
    pub fn data(&self) -> Value {
        let mut data = self.extra.clone();
        data.insert("columns".into(), Value::from(self.series.columns.clone()));
        data.insert("t_s".into(), Value::from(self.series.t_s.clone()));
        data.insert(
            "rows".into(),
            Value::Array(
                self.series
                    .rows
                    .iter()
                    .map(|r| Value::from(r.clone()))
                    .collect(),
            ),
        );
        Value::Object(data)
    }

    pub fn duration_s(&self) -> f64 {
        match (self.series.t_s.first(), self.series.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// The columns of the action (and their indices in `columns`): the teaching convention's
/// hand and gripper when the hand columns are there, else every column.
pub(crate) fn action_columns(columns: &[String]) -> Vec<(usize, String)> {
    let at = |name: &str| columns.iter().position(|c| c == name);
    let hand: Vec<_> = ACTION_COLUMNS[..3].iter().map(|c| at(c)).collect();
    if hand.iter().all(Option::is_some) {
        ACTION_COLUMNS
            .iter()
            .filter_map(|c| at(c).map(|i| (i, (*c).to_owned())))
            .collect()
    } else {
        columns.iter().cloned().enumerate().collect()
    }
}
