//! Curating demonstrations by hand, the same from every front end (`mantis store`, the
//! console, the HTTP API): which demonstrations a delete names (ids, or one whole task,
//! never every task at once by accident), what a demonstration looks like in a list, and
//! trimming the idle ends of several of them at once, checked whole before any is written.

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::connection::Store;
use crate::demo_io::series_of;
use crate::demo_trim::{moving_span, trim_idle};
use crate::demonstrations::DemonstrationRecord;
use crate::error::{Result, invalid};

/// Which demonstrations a destructive operation names. There is no "all of them": a whole
/// set goes one task at a time.
#[derive(Clone, Debug, PartialEq)]
pub enum DemoSelection {
    /// These ids (each must exist; repeats count once), in ascending order.
    Ids(Vec<i64>),
    /// Every demonstration of this task (there must be one).
    Task(String),
}

impl DemoSelection {
    /// From the two ways a user names demonstrations: ids, or a task (exactly one of them).
    pub fn new(ids: &[i64], task: Option<&str>) -> Result<DemoSelection> {
        match (ids.is_empty(), task) {
            (false, None) => {
                let mut unique = ids.to_vec();
                unique.sort_unstable();
                unique.dedup();
                Ok(DemoSelection::Ids(unique))
            }
            (true, Some(task)) if !task.trim().is_empty() => {
                Ok(DemoSelection::Task(task.to_owned()))
            }
            (false, Some(_)) => Err(invalid(
                "demonstrations",
                "name them by ids or by a task, not both",
            )),
            _ => Err(invalid(
                "demonstrations",
                "name them by ids, or a whole task by its name (there is no delete-all)",
            )),
        }
    }
}

/// A demonstration as a list shows it.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemoSummary {
    pub id: i64,
    pub task: String,
    /// The robot it was shown to (empty: imported without one).
    pub robot: String,
    /// The recording session it came from.
    pub session_id: Option<i64>,
    pub frames: usize,
    /// From its first frame to its last (s).
    pub duration_s: f64,
    /// The objects it tracks (`mug`, `table_a`, …).
    pub objects: Vec<String>,
    /// The joints it recorded (`q.<joint>` columns), when it recorded any.
    pub joints: Vec<String>,
    /// Where it came from: a recording session's episode name, `generated`, an imported
    /// file's name.
    pub source: Option<String>,
    pub created_at_unix_s: f64,
}

impl DemoSummary {
    pub fn of(d: &DemonstrationRecord) -> DemoSummary {
        let strings = |key: &str| -> Vec<String> {
            d.data[key]
                .as_array()
                .map(|a| {
                    a.iter()
                        .filter_map(|v| v.as_str().map(str::to_owned))
                        .collect()
                })
                .unwrap_or_default()
        };
        let columns = strings("columns");
        let t: Vec<f64> = d.data["t_s"]
            .as_array()
            .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default();
        let mut objects: Vec<String> = Vec::new();
        for c in &columns {
            if let Some(o) = c.strip_suffix(".x")
                && o != "hand"
                && !o.is_empty()
                && !objects.iter().any(|x| x == o)
            {
                objects.push(o.to_owned());
            }
        }
        DemoSummary {
            id: d.id,
            task: d.task.clone(),
            robot: d.robot.clone(),
            session_id: d.session_id,
            frames: t.len(),
            duration_s: match (t.first(), t.last()) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            },
            objects,
            joints: columns
                .iter()
                .filter_map(|c| c.strip_prefix("q."))
                .map(str::to_owned)
                .collect(),
            source: ["name", "source"]
                .iter()
                .find_map(|k| d.data[*k].as_str().map(str::to_owned)),
            created_at_unix_s: d.created_at_unix_s,
        }
    }
}

/// What trimming did (or, on a dry run, would do) to one demonstration.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct TrimResult {
    pub id: i64,
    pub frames_before: usize,
    pub frames_after: usize,
    pub trimmed_front: usize,
    pub trimmed_back: usize,
    /// False: nothing moves at the threshold or faster, and the demonstration was left whole.
    pub moving: bool,
}

impl Store {
    /// The demonstrations `sel` names, all of which exist (else `NotFound`, or `Invalid` for
    /// a task without any).
    pub fn select_demonstrations(&self, sel: &DemoSelection) -> Result<Vec<DemonstrationRecord>> {
        match sel {
            DemoSelection::Ids(ids) => ids.iter().map(|id| self.get_demonstration(*id)).collect(),
            DemoSelection::Task(task) => {
                let demos = self.list_demonstrations(Some(task))?;
                if demos.is_empty() {
                    return Err(invalid(
                        "task",
                        format!("no demonstrations of task '{task}'"),
                    ));
                }
                Ok(demos)
            }
        }
    }

    /// Cuts the idle start and end of the demonstrations `ids` (see
    /// [`trim_idle`](crate::trim_idle)); every one is read and trimmed before any is written,
    /// so a bad id or series changes nothing. A dry run only reports.
    pub fn trim_demonstrations(
        &self,
        ids: &[i64],
        speed_threshold: f64,
        dry_run: bool,
    ) -> Result<Vec<TrimResult>> {
        if !(speed_threshold.is_finite() && speed_threshold > 0.0) {
            return Err(invalid(
                "speed_threshold",
                format!("{speed_threshold}: must be a finite speed above 0"),
            ));
        }
        if ids.is_empty() {
            return Err(invalid("ids", "name the demonstrations to trim"));
        }
        let mut planned = Vec::with_capacity(ids.len());
        for &id in ids {
            let d = self.get_demonstration(id)?;
            let series = series_of(&d)?;
            let (trimmed, front, back) = trim_idle(&series, speed_threshold);
            let mut data = d.data.clone();
            data["t_s"] = json!(trimmed.t_s);
            data["rows"] = json!(trimmed.rows);
            planned.push((
                TrimResult {
                    id,
                    frames_before: series.t_s.len(),
                    frames_after: trimmed.t_s.len(),
                    trimmed_front: front,
                    trimmed_back: back,
                    moving: moving_span(&series, speed_threshold).is_some(),
                },
                data,
            ));
        }
        if !dry_run {
            for (r, data) in &planned {
                if r.trimmed_front + r.trimmed_back > 0 {
                    self.update_demonstration_data(r.id, data)?;
                }
            }
        }
        Ok(planned.into_iter().map(|(r, _)| r).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demonstrations::NewDemonstration;
    use crate::error::StoreError;

    fn demo(task: &str, xs: &[f64]) -> NewDemonstration {
        NewDemonstration {
            task: task.into(),
            robot: "pr2".into(),
            session_id: None,
            track_ids: Vec::new(),
            data: json!({
                "columns": ["hand.x", "hand.y", "hand.z", "gripper", "q.j1", "mug.x", "mug.y", "mug.z"],
                "t_s": (0..xs.len()).map(|i| i as f64 * 0.1).collect::<Vec<_>>(),
                "rows": xs.iter().map(|x| vec![*x, 0.0, 0.0, 0.0, 0.1, 0.5, 0.0, 0.75]).collect::<Vec<_>>(),
                "name": "episode 1",
            }),
        }
    }

    #[test]
    fn a_selection_names_ids_or_one_task_never_everything() {
        assert_eq!(
            DemoSelection::new(&[3, 1, 3], None).unwrap(),
            DemoSelection::Ids(vec![1, 3])
        );
        assert_eq!(
            DemoSelection::new(&[], Some("wipe")).unwrap(),
            DemoSelection::Task("wipe".into())
        );
        for (ids, task) in [
            (&[][..], None),
            (&[][..], Some(" ")),
            (&[1][..], Some("wipe")),
        ] {
            let e = DemoSelection::new(ids, task).unwrap_err();
            assert!(e.to_string().contains("demonstrations"), "{e}");
        }
    }

    #[test]
    fn selecting_reports_a_missing_id_or_an_empty_task() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let id = store
            .save_demonstration(&demo("wipe", &[0.0, 0.1]))
            .unwrap();
        let got = store
            .select_demonstrations(&DemoSelection::Ids(vec![id]))
            .unwrap();
        assert_eq!(got[0].id, id);
        let e = store
            .select_demonstrations(&DemoSelection::Ids(vec![id, id + 7]))
            .unwrap_err();
        assert!(
            matches!(
                e,
                StoreError::NotFound {
                    what: "demonstration",
                    ..
                }
            ),
            "{e}"
        );
        let e = store
            .select_demonstrations(&DemoSelection::Task("pick_place".into()))
            .unwrap_err();
        assert!(e.to_string().contains("pick_place"), "{e}");
    }

    #[test]
    fn a_summary_names_objects_joints_and_source() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let id = store
            .save_demonstration(&demo("pick_place", &[0.0, 0.1, 0.2]))
            .unwrap();
        let s = DemoSummary::of(&store.get_demonstration(id).unwrap());
        assert_eq!(s.frames, 3);
        assert!((s.duration_s - 0.2).abs() < 1e-12);
        assert_eq!(s.objects, vec!["mug".to_owned()]);
        assert_eq!(s.joints, vec!["j1".to_owned()]);
        assert_eq!(s.source.as_deref(), Some("episode 1"));
    }

    #[test]
    fn trimming_is_checked_whole_before_anything_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let idle = [0.0, 0.0, 0.0, 0.1, 0.2, 0.3, 0.3, 0.3];
        let a = store.save_demonstration(&demo("wipe", &idle)).unwrap();
        // A bad id after a good one: nothing is trimmed.
        assert!(store.trim_demonstrations(&[a, a + 9], 0.01, false).is_err());
        assert_eq!(
            DemoSummary::of(&store.get_demonstration(a).unwrap()).frames,
            8
        );
        let dry = store.trim_demonstrations(&[a], 0.01, true).unwrap();
        assert_eq!((dry[0].trimmed_front, dry[0].trimmed_back), (2, 2));
        assert_eq!(
            DemoSummary::of(&store.get_demonstration(a).unwrap()).frames,
            8
        );
        let done = store.trim_demonstrations(&[a], 0.01, false).unwrap();
        assert_eq!(done[0].frames_after, 4);
        assert_eq!(
            DemoSummary::of(&store.get_demonstration(a).unwrap()).frames,
            4
        );
        for bad in [0.0, -1.0, f64::NAN] {
            assert!(store.trim_demonstrations(&[a], bad, true).is_err());
        }
    }
}
