//! The Mantis demonstrations format, version 1 (`docs/DEMONSTRATIONS.md`): a folder with a
//! `manifest.json` that names the format, its version and every episode, and one CSV per
//! episode (`t,<columns>`, shortest round-trip numbers, so a read gives back the same
//! `f64`s). It is Mantis's own archive of demonstrations: plain text that a spreadsheet,
//! pandas or a diff can read, with the extra data a demonstration carries (objects,
//! joints, kinematics, layout) kept in the manifest. A reader refuses a newer version
//! rather than guess at it.

use std::io::Write;
use std::path::{Path, PathBuf};

use mantis_store::{NewDemonstration, read_demonstration, write_demonstration_csv};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::episode::Episode;
use crate::error::{DatasetError, Result, io};
use crate::target::stage;

pub const FORMAT_NAME: &str = "mantis-demonstrations";
pub const FORMAT_VERSION: u64 = 1;
pub const MANIFEST_FILE: &str = "manifest.json";

#[derive(Serialize, Deserialize, Debug)]
struct Manifest {
    format: String,
    version: u64,
    /// The task when every episode shows the same one.
    #[serde(default)]
    task: Option<String>,
    #[serde(default)]
    tasks: Vec<String>,
    #[serde(default)]
    robots: Vec<String>,
    #[serde(default)]
    exported_by: Option<String>,
    episodes: Vec<ManifestEpisode>,
}

#[derive(Serialize, Deserialize, Debug)]
struct ManifestEpisode {
    /// The demonstration's id in the store it was exported from.
    id: i64,
    file: String,
    task: String,
    #[serde(default)]
    robot: String,
    #[serde(default)]
    session_id: Option<i64>,
    frames: usize,
    duration_s: f64,
    columns: Vec<String>,
    /// The demonstration's other data (objects, joints, kinematics, layout, rate_hz, source).
    #[serde(default)]
    data: Map<String, Value>,
}

/// What [`write_mantis`] wrote.
#[derive(Serialize, Clone, Debug)]
pub struct MantisSummary {
    pub dir: PathBuf,
    pub episodes: usize,
    pub frames: usize,
    pub tasks: Vec<String>,
}

fn distinct<'a>(names: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        if !out.iter().any(|o| o == n) {
            out.push(n.to_owned());
        }
    }
    out
}

/// Writes `episodes` as a Mantis demonstrations folder at `dir` (see the module docs);
/// an existing non-empty `dir` is replaced only with `force`, and only if it is a dataset.
pub fn write_mantis(dir: &Path, episodes: &[Episode], force: bool) -> Result<MantisSummary> {
    if episodes.is_empty() {
        return Err(DatasetError::NoEpisodes(String::new()));
    }
    let staged = stage(dir, force)?;
    let tasks = distinct(episodes.iter().map(|e| e.task.as_str()));
    let robots = distinct(episodes.iter().map(|e| e.robot.as_str()));
    let mut entries = Vec::with_capacity(episodes.len());
    for (k, e) in episodes.iter().enumerate() {
        let file = format!("episode_{k:06}.csv");
        let path = staged.file(&file)?;
        let f = std::fs::File::create(&path).map_err(io(&path))?;
        write_demonstration_csv(&e.series, std::io::BufWriter::new(f)).map_err(io(&path))?;
        entries.push(ManifestEpisode {
            id: e.id,
            file,
            task: e.task.clone(),
            robot: e.robot.clone(),
            session_id: e.session_id,
            frames: e.series.t_s.len(),
            duration_s: e.duration_s(),
            columns: e.series.columns.clone(),
            data: e.extra.clone(),
        });
    }
    let manifest = Manifest {
        format: FORMAT_NAME.into(),
        version: FORMAT_VERSION,
        task: (tasks.len() == 1).then(|| tasks[0].clone()),
        tasks: tasks.clone(),
        robots,
        exported_by: Some(format!("mantis {}", env!("CARGO_PKG_VERSION"))),
        episodes: entries,
    };
    let path = staged.file(MANIFEST_FILE)?;
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io(&path))?);
    serde_json::to_writer_pretty(&mut f, &manifest)
        .map_err(std::io::Error::from)
        .and_then(|()| writeln!(f))
        .and_then(|()| f.flush())
        .map_err(io(&path))?;
    drop(f);
    let dir = staged.finish()?;
    Ok(MantisSummary {
        dir,
        episodes: episodes.len(),
        frames: episodes.iter().map(|e| e.series.t_s.len()).sum(),
        tasks,
    })
}

/// Whether `path` is a Mantis demonstrations folder or its manifest (a `manifest.json`
/// whose `format` says so); a plain demonstration JSON file is not.
pub fn is_mantis_dataset(path: &Path) -> bool {
    let manifest = if path.is_dir() {
        path.join(MANIFEST_FILE)
    } else if path.file_name().is_some_and(|n| n == MANIFEST_FILE) {
        path.to_path_buf()
    } else {
        return false;
    };
    if path.is_dir() {
        return true;
    }
    std::fs::read_to_string(&manifest)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .is_some_and(|v| v.get("format").is_some())
}

/// Reads a Mantis demonstrations folder (or its `manifest.json`) as demonstrations ready
/// to save: every episode's CSV is read and checked against the manifest (columns, frame
/// count) before anything is returned. Each one's `data` is the manifest's extra data plus
/// the series and `imported_from` (the CSV's path); the session is not carried over (it
/// belongs to the store the episodes came from).
pub fn read_mantis(path: &Path) -> Result<Vec<NewDemonstration>> {
    let (dir, manifest_path) = if path.is_dir() {
        (path.to_path_buf(), path.join(MANIFEST_FILE))
    } else {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        (dir, path.to_path_buf())
    };
    let bad = |message: String| DatasetError::BadManifest {
        path: manifest_path.clone(),
        message,
    };
    let text = std::fs::read_to_string(&manifest_path).map_err(io(&manifest_path))?;
    let value: Value = serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
    match value.get("format").and_then(Value::as_str) {
        Some(FORMAT_NAME) => {}
        other => {
            return Err(bad(format!(
                "format is {other:?}, expected \"{FORMAT_NAME}\""
            )));
        }
    }
    let version = value
        .get("version")
        .and_then(Value::as_u64)
        .ok_or_else(|| bad("no \"version\" (a whole number)".into()))?;
    if version > FORMAT_VERSION {
        return Err(DatasetError::TooNew {
            path: manifest_path.clone(),
            found: version,
            known: FORMAT_VERSION,
        });
    }
    if version == 0 {
        return Err(bad("version 0 does not exist; the first is 1".into()));
    }
    let manifest: Manifest = serde_json::from_value(value).map_err(|e| bad(e.to_string()))?;
    if manifest.episodes.is_empty() {
        return Err(bad("no episodes".into()));
    }
    let mut demos = Vec::with_capacity(manifest.episodes.len());
    for (k, e) in manifest.episodes.into_iter().enumerate() {
        let plain = Path::new(&e.file)
            .file_name()
            .is_some_and(|n| n == e.file.as_str())
            && e.file != ".."
            && e.file.to_ascii_lowercase().ends_with(".csv");
        if !plain {
            return Err(bad(format!(
                "episodes[{k}].file '{}' must be a .csv file name inside the folder",
                e.file
            )));
        }
        if e.task.trim().is_empty() {
            return Err(bad(format!("episodes[{k}].task is empty")));
        }
        let csv = dir.join(&e.file);
        let (series, _, _) = read_demonstration(&csv)?;
        if series.columns != e.columns {
            return Err(bad(format!(
                "episodes[{k}]: {} has columns {:?}, the manifest says {:?}",
                e.file, series.columns, e.columns
            )));
        }
        if series.t_s.len() != e.frames {
            return Err(bad(format!(
                "episodes[{k}]: {} has {} frames, the manifest says {}",
                e.file,
                series.t_s.len(),
                e.frames
            )));
        }
        let mut data = e.data;
        for (key, v) in [
            ("columns", Value::from(series.columns)),
            ("t_s", Value::from(series.t_s)),
            (
                "rows",
                Value::Array(series.rows.into_iter().map(Value::from).collect()),
            ),
            ("imported_from", Value::from(csv.display().to_string())),
        ] {
            data.insert(key.into(), v);
        }
        demos.push(NewDemonstration {
            task: e.task,
            robot: e.robot,
            session_id: None,
            track_ids: vec![],
            data: Value::Object(data),
        });
    }
    Ok(demos)
}
