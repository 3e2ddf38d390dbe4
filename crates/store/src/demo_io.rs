//! Demonstrations to and from files. A demonstration is a time series of a vector (a
//! tool pose, joint angles, a 2-D pen position): `t_s` plus one row of `columns` per step.
//! Stored as the demonstration's `data` JSON: `{"columns": [...], "t_s": [...], "rows":
//! [[...], ...], "source": "..."}`.
//!
//! Files read:
//! - CSV with a header whose first column is `t` (seconds), then one named column per
//!   dimension, one row per step (what `export demo … --to F.csv` writes);
//! - JSON, `{"columns", "t_s", "rows"}` (what `--to F.json` writes; `task` and `robot`
//!   are taken from it when present);
//! - the task-parameterized GMM demonstrations' `*_Data.txt` layout: no header, one
//!   comma-separated row per quantity, the first row time, one column per step.
//!
//! Every number must be finite, every row as wide as the header, times strictly
//! increasing; an error names the file, the line and the column.

use std::io::{BufRead, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::connection::Store;
use crate::demonstrations::{DemonstrationRecord, NewDemonstration};
use crate::error::{Result, StoreError, invalid};

/// A demonstration's samples, as stored in its `data` JSON.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DemoSeries {
    pub columns: Vec<String>,
    pub t_s: Vec<f64>,
    pub rows: Vec<Vec<f64>>,
}

/// `line` 0: the whole file (a JSON value, or a check across lines).
fn bad(path: &Path, line: usize, message: impl Into<String>) -> StoreError {
    StoreError::BadFile {
        path: path.to_path_buf(),
        at: if line == 0 {
            String::new()
        } else {
            format!(" line {line}:")
        },
        message: message.into(),
    }
}

fn number(path: &Path, line: usize, what: &str, text: &str) -> Result<f64> {
    let v: f64 = text.trim().parse().map_err(|_| {
        bad(
            path,
            line,
            format!("{what}: '{}' is not a number", text.trim()),
        )
    })?;
    if !v.is_finite() {
        return Err(bad(path, line, format!("{what}: {v} is not finite")));
    }
    Ok(v)
}

impl DemoSeries {
    /// Checks the shape and the numbers; errors name `path`.
    pub fn validate(&self, path: &Path) -> Result<()> {
        if self.columns.is_empty() {
            return Err(bad(path, 1, "no data columns besides t"));
        }
        if self.t_s.is_empty() {
            return Err(bad(path, 1, "no samples"));
        }
        if self.rows.len() != self.t_s.len() {
            return Err(bad(
                path,
                0,
                format!("{} times but {} rows", self.t_s.len(), self.rows.len()),
            ));
        }
        for (i, (t, row)) in self.t_s.iter().zip(&self.rows).enumerate() {
            if row.len() != self.columns.len() {
                return Err(bad(
                    path,
                    0,
                    format!(
                        "rows[{i}] has {} values, the columns are {}",
                        row.len(),
                        self.columns.len()
                    ),
                ));
            }
            if !t.is_finite() || row.iter().any(|v| !v.is_finite()) {
                return Err(bad(path, 0, format!("rows[{i}]: a value is not finite")));
            }
            if i > 0 && *t <= self.t_s[i - 1] {
                return Err(bad(path, 0, format!("t_s[{i}] = {t} does not increase")));
            }
        }
        Ok(())
    }
}

/// CSV with a `t,...` header.
fn read_csv(path: &Path, lines: Vec<String>) -> Result<DemoSeries> {
    let header: Vec<String> = lines[0].split(',').map(|s| s.trim().to_owned()).collect();
    if header.first().map(String::as_str) != Some("t") {
        return Err(bad(
            path,
            1,
            "the header's first column must be `t` (seconds)",
        ));
    }
    if let Some(i) = header.iter().position(String::is_empty) {
        return Err(bad(path, 1, format!("header column {} has no name", i + 1)));
    }
    let columns = header[1..].to_vec();
    let (mut t_s, mut rows) = (Vec::new(), Vec::new());
    for (k, text) in lines.iter().enumerate().skip(1) {
        let line = k + 1;
        if text.trim().is_empty() || text.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = text.split(',').collect();
        if fields.len() != header.len() {
            return Err(bad(
                path,
                line,
                format!("{} fields, the header has {}", fields.len(), header.len()),
            ));
        }
        let t = number(path, line, "t", fields[0])?;
        if let Some(prev) = t_s.last()
            && t <= *prev
        {
            return Err(bad(
                path,
                line,
                format!("t: {t} does not increase (previous {prev})"),
            ));
        }
        t_s.push(t);
        rows.push(
            fields[1..]
                .iter()
                .zip(&columns)
                .map(|(f, c)| number(path, line, c, f))
                .collect::<Result<Vec<_>>>()?,
        );
    }
    Ok(DemoSeries { columns, t_s, rows })
}

/// One quantity per line, the first line time, one column per step.
fn read_transposed(path: &Path, lines: Vec<String>) -> Result<DemoSeries> {
    let mut quantities: Vec<Vec<f64>> = Vec::new();
    for (k, text) in lines.iter().enumerate() {
        if text.trim().is_empty() {
            continue;
        }
        let what = if quantities.is_empty() {
            "t".to_owned()
        } else {
            format!("x{}", quantities.len())
        };
        let row = text
            .split(',')
            .map(|f| number(path, k + 1, &what, f))
            .collect::<Result<Vec<_>>>()?;
        if let Some(first) = quantities.first()
            && row.len() != first.len()
        {
            return Err(bad(
                path,
                k + 1,
                format!("{} steps, the time line has {}", row.len(), first.len()),
            ));
        }
        quantities.push(row);
    }
    if quantities.len() < 2 {
        return Err(bad(path, 1, "needs a time line and at least one data line"));
    }
    let t_s = quantities[0].clone();
    let rows = (0..t_s.len())
        .map(|j| quantities[1..].iter().map(|q| q[j]).collect())
        .collect();
    let columns = (1..quantities.len()).map(|i| format!("x{i}")).collect();
    Ok(DemoSeries { columns, t_s, rows })
}

#[derive(Deserialize)]
struct DemoJson {
    #[serde(default)]
    task: Option<String>,
    #[serde(default)]
    robot: Option<String>,
    #[serde(flatten)]
    series: DemoSeries,
}

/// Reads a demonstration file (CSV, JSON or the transposed layout; see the module docs).
/// Returns the series and the task and robot a JSON file names.
pub fn read_demonstration(path: &Path) -> Result<(DemoSeries, Option<String>, Option<String>)> {
    let io = |source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        let parsed: DemoJson =
            serde_json::from_reader(std::io::BufReader::new(file)).map_err(|e| {
                StoreError::ImportJson {
                    path: path.to_path_buf(),
                    line: e.line(),
                    column: e.column(),
                    message: e.to_string(),
                }
            })?;
        parsed.series.validate(path)?;
        return Ok((parsed.series, parsed.task, parsed.robot));
    }
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<std::io::Result<_>>()
        .map_err(io)?;
    let Some(first) = lines.iter().find(|l| !l.trim().is_empty()) else {
        return Err(bad(path, 1, "empty file"));
    };
    let first = first.trim_start_matches('\u{feff}').trim_start();
    let series = if first.starts_with(|c: char| c.is_ascii_alphabetic()) {
        read_csv(path, lines)?
    } else {
        read_transposed(path, lines)?
    };
    series.validate(path)?;
    Ok((series, None, None))
}

/// The demonstration as CSV (`t,<columns>`), shortest round-trip numbers.
pub fn write_demonstration_csv(series: &DemoSeries, mut w: impl Write) -> std::io::Result<()> {
    writeln!(w, "t,{}", series.columns.join(","))?;
    for (t, row) in series.t_s.iter().zip(&series.rows) {
        let values: Vec<String> = row.iter().map(f64::to_string).collect();
        writeln!(w, "{t},{}", values.join(","))?;
    }
    w.flush()
}

/// `data` as a series, checked as an import checks a file; errors name `what`.
pub(crate) fn checked_series(data: &Value, what: &str) -> Result<DemoSeries> {
    let series: DemoSeries = serde_json::from_value(data.clone()).map_err(|e| {
        invalid(
            what,
            format!("not a demonstration series ({{\"columns\", \"t_s\", \"rows\"}}): {e}"),
        )
    })?;
    series
        .validate(Path::new(what))
        .map_err(|e| invalid(what, e.to_string()))?;
    Ok(series)
}

/// The series of a stored demonstration.
pub fn series_of(d: &DemonstrationRecord) -> Result<DemoSeries> {
    serde_json::from_value(d.data.clone()).map_err(|e| StoreError::Corrupt {
        table: "demonstrations",
        id: d.id,
        column: "data_json",
        message: format!("not a demonstration series: {e}"),
    })
}

impl Store {
    /// Imports one demonstration file for `task` (a JSON file may name its own task and
    /// robot); nothing is stored if any line is bad.
    pub fn import_demonstration_file(
        &self,
        path: &Path,
        task: Option<&str>,
        robot: Option<&str>,
        session_id: Option<i64>,
    ) -> Result<i64> {
        let (series, file_task, file_robot) = read_demonstration(path)?;
        let task = task
            .map(str::to_owned)
            .or(file_task)
            .ok_or_else(|| invalid("task", "give --task (the file names none)"))?;
        let mut data = serde_json::to_value(&series).unwrap_or(Value::Null);
        data["source"] = Value::String(path.display().to_string());
        self.save_demonstration(&NewDemonstration {
            task,
            robot: robot.map(str::to_owned).or(file_robot).unwrap_or_default(),
            session_id,
            track_ids: vec![],
            data,
        })
    }

    /// Writes demonstration `id` to `dir/name`: CSV, or JSON when the name ends in `.json`.
    pub fn export_demonstration(
        &self,
        id: i64,
        dir: &Path,
        name: &str,
        force: bool,
    ) -> Result<std::path::PathBuf> {
        let d = self.get_demonstration(id)?;
        let series = series_of(&d)?;
        let path = crate::io::export_path(dir, name, force)?;
        if name.to_ascii_lowercase().ends_with(".json") {
            let doc = serde_json::json!({
                "task": d.task,
                "robot": d.robot,
                "columns": series.columns,
                "t_s": series.t_s,
                "rows": series.rows,
            });
            crate::io::write_atomically(&path, force, |w| {
                serde_json::to_writer_pretty(&mut *w, &doc)?;
                writeln!(w)?;
                w.flush()
            })?;
        } else {
            crate::io::write_atomically(&path, force, |w| write_demonstration_csv(&series, w))?;
        }
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn csv_json_and_transposed_files_read_the_same_series() {
        let dir = tempfile::tempdir().unwrap();
        let csv = file(dir.path(), "d.csv", "t,x,y\n0,1,2\n0.5,1.5,2.5\n1,2,3\n");
        let tr = file(dir.path(), "d_Data.txt", "0,0.5,1\n1,1.5,2\n2,2.5,3\n");
        let (a, _, _) = read_demonstration(&csv).unwrap();
        let (b, _, _) = read_demonstration(&tr).unwrap();
        assert_eq!(a.t_s, b.t_s);
        assert_eq!(a.rows, b.rows);
        assert_eq!(a.columns, ["x", "y"]);
        let store = Store::open(dir.path().join("store")).unwrap();
        let id = store
            .import_demonstration_file(&csv, Some("wipe"), Some("zora"), None)
            .unwrap();
        let out = store
            .export_demonstration(id, dir.path(), "again.json", false)
            .unwrap();
        let (c, task, robot) = read_demonstration(&out).unwrap();
        assert_eq!(c, a);
        assert_eq!(
            (task.as_deref(), robot.as_deref()),
            (Some("wipe"), Some("zora"))
        );
        let out = store
            .export_demonstration(id, dir.path(), "again.csv", false)
            .unwrap();
        assert_eq!(read_demonstration(&out).unwrap().0, a);
        assert!(matches!(
            store.export_demonstration(id, dir.path(), "again.csv", false),
            Err(StoreError::Exists { .. })
        ));
    }

    #[test]
    fn bad_lines_are_named_and_store_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path().join("store")).unwrap();
        for (name, text, line) in [
            ("ragged.csv", "t,x,y\n0,1,2\n1,2\n", 3),
            ("nan.csv", "t,x\n0,1\n1,nan\n", 3),
            ("back.csv", "t,x\n0,1\n2,1\n1,1\n", 4),
            ("steps_Data.txt", "0,1,2\n5,6\n", 2),
            ("word_Data.txt", "0,1,2\n5,x,7\n", 2),
        ] {
            let p = file(dir.path(), name, text);
            let e = store
                .import_demonstration_file(&p, Some("t"), None, None)
                .unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.contains(&format!("line {line}")) && msg.contains(name),
                "{msg}"
            );
        }
        let p = file(dir.path(), "notask.csv", "t,x\n0,1\n");
        assert!(
            store
                .import_demonstration_file(&p, None, None, None)
                .is_err()
        );
        assert!(store.list_demonstrations(None).unwrap().is_empty());
    }
}
