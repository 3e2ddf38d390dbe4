//! A LeRobot v3.0 dataset of the demonstrations, state only (no camera, so no videos):
//!
//! ```text
//! meta/info.json                          codebase_version "v3.0", fps, totals, features
//! meta/stats.json                         per feature: mean, std, min, max, count
//! meta/tasks.parquet                      task_index, task (pandas index: task)
//! meta/episodes/chunk-000/file-000.parquet  one row per episode: its task, length,
//!                                         where its frames are, its stats
//! data/chunk-000/file-000.parquet         one row per frame
//! ```
//!
//! A frame is `observation.state` (every column, float32), `action` (the next frame's
//! `hand.x/.y/.z` and `gripper` under the teaching convention, else the next frame's
//! state; the last frame's repeats its own), `timestamp` (s from the episode's start),
//! `frame_index`, `episode_index`, `index` (over the dataset) and `task_index`. Every
//! episode is resampled to the dataset's `fps` first (`resample`). All frames go into one
//! data file: demonstrations are kilobytes, far below LeRobot's 100 MB file size.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::{ListBuilder, StringBuilder};
use arrow_array::types::{Float64Type, Int64Type};
use arrow_array::{
    Array, ArrayRef, FixedSizeListArray, Float32Array, Int64Array, ListArray, RecordBatch,
    StringArray,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde::Serialize;
use serde_json::{Value, json};

use crate::episode::{Episode, action_columns};
use crate::error::{DatasetError, Result, io};
use crate::resample::{default_fps, resample};
use crate::target::stage;

pub const CODEBASE_VERSION: &str = "v3.0";
/// Episodes per chunk folder, LeRobot's default.
pub const CHUNKS_SIZE: usize = 1000;
const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";
const DATA_FILE: &str = "data/chunk-000/file-000.parquet";
const EPISODES_FILE: &str = "meta/episodes/chunk-000/file-000.parquet";
const TASKS_FILE: &str = "meta/tasks.parquet";

#[derive(Clone, Debug, Default)]
pub struct LerobotOptions {
    /// The dataset's rate (Hz); `None`: the demonstrations' median rate, rounded.
    pub fps: Option<f64>,
}

/// What [`write_lerobot`] wrote.
#[derive(Serialize, Clone, Debug)]
pub struct LerobotSummary {
    pub dir: PathBuf,
    pub fps: f64,
    pub episodes: usize,
    pub frames: usize,
    pub tasks: Vec<String>,
    pub state_names: Vec<String>,
    pub action_names: Vec<String>,
}

/// The frames of the whole dataset, feature by feature, as `f64` rows.
struct Frames {
    state: Vec<Vec<f64>>,
    action: Vec<Vec<f64>>,
    timestamp: Vec<f64>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
    task_index: Vec<i64>,
}

/// mean, std (population), min, max, count of each dimension of `rows`.
#[derive(Serialize)]
struct Stats {
    mean: Vec<f64>,
    std: Vec<f64>,
    min: Vec<f64>,
    max: Vec<f64>,
    count: Vec<i64>,
}

fn stats<'a>(rows: impl Iterator<Item = &'a [f64]> + Clone) -> Stats {
    let dim = rows.clone().next().map_or(0, <[f64]>::len);
    let n = rows.clone().count();
    let mut s = Stats {
        mean: vec![0.0; dim],
        std: vec![0.0; dim],
        min: vec![f64::INFINITY; dim],
        max: vec![f64::NEG_INFINITY; dim],
        count: vec![n as i64],
    };
    for r in rows.clone() {
        for (d, v) in r.iter().enumerate() {
            s.mean[d] += v / n as f64;
            s.min[d] = s.min[d].min(*v);
            s.max[d] = s.max[d].max(*v);
        }
    }
    for r in rows {
        for (d, v) in r.iter().enumerate() {
            s.std[d] += (v - s.mean[d]).powi(2) / n as f64;
        }
    }
    for v in &mut s.std {
        *v = v.sqrt();
    }
    s
}

/// The features in LeRobot's order, each with its per-frame values in `range`.
fn feature_rows(f: &Frames, range: std::ops::Range<usize>) -> Vec<(&'static str, Vec<Vec<f64>>)> {
    let scalar = |v: &[f64]| v[range.clone()].iter().map(|x| vec![*x]).collect();
    let int = |v: &[i64]| v[range.clone()].iter().map(|x| vec![*x as f64]).collect();
    let index: Vec<i64> = (range.start as i64..range.end as i64).collect();
    vec![
        ("observation.state", f.state[range.clone()].to_vec()),
        ("action", f.action[range.clone()].to_vec()),
        ("timestamp", scalar(&f.timestamp)),
        ("frame_index", int(&f.frame_index)),
        ("episode_index", int(&f.episode_index)),
        ("index", index.iter().map(|x| vec![*x as f64]).collect()),
        ("task_index", int(&f.task_index)),
    ]
}

fn arrow(what: &str) -> impl FnOnce(arrow_schema::ArrowError) -> DatasetError + '_ {
    move |source| DatasetError::Arrow {
        what: what.to_owned(),
        source,
    }
}

fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<()> {
    let pq = |source| DatasetError::Parquet {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io(path))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let mut w = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(pq)?;
    w.write(batch).map_err(pq)?;
    w.close().map_err(pq)?;
    Ok(())
}

fn float32_vectors(rows: &[Vec<f64>], dim: usize, what: &str) -> Result<(Field, ArrayRef)> {
    let item = Arc::new(Field::new("item", DataType::Float32, true));
    let values = Float32Array::from(rows.iter().flatten().map(|v| *v as f32).collect::<Vec<_>>());
    let list = FixedSizeListArray::try_new(item.clone(), dim as i32, Arc::new(values), None)
        .map_err(arrow(what))?;
    Ok((
        Field::new(what, DataType::FixedSizeList(item, dim as i32), false),
        Arc::new(list),
    ))
}

fn int64(name: &str, v: Vec<i64>) -> (Field, ArrayRef) {
    (
        Field::new(name, DataType::Int64, false),
        Arc::new(Int64Array::from(v)),
    )
}

fn batch(
    columns: Vec<(Field, ArrayRef)>,
    metadata: Option<(String, String)>,
    what: &str,
) -> Result<RecordBatch> {
    let (fields, arrays): (Vec<Field>, Vec<ArrayRef>) = columns.into_iter().unzip();
    let mut schema = Schema::new(fields);
    if let Some((k, v)) = metadata {
        schema = schema.with_metadata([(k, v)].into_iter().collect());
    }
    RecordBatch::try_new(Arc::new(schema), arrays).map_err(arrow(what))
}

/// Writes `episodes` as a LeRobot v3.0 dataset at `dir` (see the module docs); an
/// existing non-empty `dir` is replaced only with `force`, and only if it is a dataset.
/// Every episode must have the same columns (the state vector has one layout).
pub fn write_lerobot(
    dir: &Path,
    episodes: &[Episode],
    options: &LerobotOptions,
    force: bool,
) -> Result<LerobotSummary> {
    if let Some(f) = options.fps.filter(|f| !(f.is_finite() && *f > 0.0)) {
        return Err(DatasetError::BadFps(f));
    }
    let Some(first) = episodes.first() else {
        return Err(DatasetError::NoEpisodes(String::new()));
    };
    for e in episodes {
        if e.series.columns != first.series.columns {
            return Err(DatasetError::MixedColumns {
                first_id: first.id,
                first_columns: first.series.columns.clone(),
                id: e.id,
                columns: e.series.columns.clone(),
            });
        }
    }
    let fps = match options.fps {
        Some(f) => f,
        None => default_fps(episodes.iter().map(|e| &e.series)).ok_or(DatasetError::NoRate)?,
    };
    let state_names = first.series.columns.clone();
    let action = action_columns(&state_names);
    let action_names: Vec<String> = action.iter().map(|(_, n)| n.clone()).collect();
    let mut tasks: Vec<String> = Vec::new();
    let mut frames = Frames {
        state: vec![],
        action: vec![],
        timestamp: vec![],
        frame_index: vec![],
        episode_index: vec![],
        task_index: vec![],
    };
    let mut ranges = Vec::with_capacity(episodes.len());
    for (k, e) in episodes.iter().enumerate() {
        let task = tasks.iter().position(|t| *t == e.task).unwrap_or_else(|| {
            tasks.push(e.task.clone());
            tasks.len() - 1
        });
        let (times, rows) = resample(&e.series, fps);
        let from = frames.state.len();
        for (i, (t, row)) in times.iter().zip(&rows).enumerate() {
            let next = rows.get(i + 1).unwrap_or(row);
            frames
                .action
                .push(action.iter().map(|(c, _)| next[*c]).collect());
            frames.state.push(row.clone());
            frames.timestamp.push(*t);
            frames.frame_index.push(i as i64);
            frames.episode_index.push(k as i64);
            frames.task_index.push(task as i64);
        }
        ranges.push((from, frames.state.len(), task));
    }
    let total = frames.state.len();
    let staged = stage(dir, force)?;

    // data/chunk-000/file-000.parquet
    let data = batch(
        vec![
            float32_vectors(&frames.state, state_names.len(), "observation.state")?,
            float32_vectors(&frames.action, action_names.len(), "action")?,
            (
                Field::new("timestamp", DataType::Float32, false),
                Arc::new(Float32Array::from(
                    frames
                        .timestamp
                        .iter()
                        .map(|t| *t as f32)
                        .collect::<Vec<_>>(),
                )),
            ),
            int64("frame_index", frames.frame_index.clone()),
            int64("episode_index", frames.episode_index.clone()),
            int64("index", (0..total as i64).collect()),
            int64("task_index", frames.task_index.clone()),
        ],
        None,
        "the frames",
    )?;
    write_parquet(&staged.file(DATA_FILE)?, &data)?;

    // meta/tasks.parquet: pandas reads `task` as the index, as LeRobot writes it.
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null},
        ],
        "creator": {"library": "mantis", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0",
    });
    let tasks_batch = batch(
        vec![
            int64("task_index", (0..tasks.len() as i64).collect()),
            (
                Field::new("task", DataType::Utf8, false),
                Arc::new(StringArray::from(tasks.clone())),
            ),
        ],
        Some(("pandas".into(), pandas.to_string())),
        "the tasks",
    )?;
    write_parquet(&staged.file(TASKS_FILE)?, &tasks_batch)?;

    // meta/episodes/chunk-000/file-000.parquet
    let mut task_lists = ListBuilder::new(StringBuilder::new());
    for (_, _, task) in &ranges {
        task_lists.values().append_value(&tasks[*task]);
        task_lists.append(true);
    }
    let n = episodes.len();
    let mut columns = vec![
        int64("episode_index", (0..n as i64).collect()),
        {
            let a = task_lists.finish();
            (
                Field::new("tasks", a.data_type().clone(), false),
                Arc::new(a) as ArrayRef,
            )
        },
        int64(
            "length",
            ranges.iter().map(|(a, b, _)| (b - a) as i64).collect(),
        ),
        int64("data/chunk_index", vec![0; n]),
        int64("data/file_index", vec![0; n]),
        int64(
            "dataset_from_index",
            ranges.iter().map(|r| r.0 as i64).collect(),
        ),
        int64(
            "dataset_to_index",
            ranges.iter().map(|r| r.1 as i64).collect(),
        ),
        int64("meta/episodes/chunk_index", vec![0; n]),
        int64("meta/episodes/file_index", vec![0; n]),
    ];
    let per_episode: Vec<Vec<(&str, Stats)>> = ranges
        .iter()
        .map(|(a, b, _)| {
            feature_rows(&frames, *a..*b)
                .into_iter()
                .map(|(name, rows)| (name, stats(rows.iter().map(Vec::as_slice))))
                .collect()
        })
        .collect();
    for (f, (name, _)) in per_episode[0].iter().enumerate() {
        type Pick = fn(&Stats) -> &Vec<f64>;
        let picks: [(&str, Pick); 4] = [
            ("min", |s| &s.min),
            ("max", |s| &s.max),
            ("mean", |s| &s.mean),
            ("std", |s| &s.std),
        ];
        for (stat, pick) in picks {
            let a = ListArray::from_iter_primitive::<Float64Type, _, _>(
                per_episode
                    .iter()
                    .map(|e| Some(pick(&e[f].1).iter().map(|v| Some(*v)).collect::<Vec<_>>())),
            );
            columns.push((
                Field::new(format!("stats/{name}/{stat}"), a.data_type().clone(), true),
                Arc::new(a),
            ));
        }
        let a = ListArray::from_iter_primitive::<Int64Type, _, _>(
            per_episode
                .iter()
                .map(|e| Some(e[f].1.count.iter().map(|v| Some(*v)).collect::<Vec<_>>())),
        );
        columns.push((
            Field::new(format!("stats/{name}/count"), a.data_type().clone(), true),
            Arc::new(a),
        ));
    }
    columns.push(int64(
        "mantis/demonstration_id",
        episodes.iter().map(|e| e.id).collect(),
    ));
    columns.push((
        Field::new("mantis/robot", DataType::Utf8, false),
        Arc::new(StringArray::from(
            episodes.iter().map(|e| e.robot.clone()).collect::<Vec<_>>(),
        )),
    ));
    let episodes_batch = batch(columns, None, "the episodes")?;
    write_parquet(&staged.file(EPISODES_FILE)?, &episodes_batch)?;

    // meta/stats.json over every frame.
    let all: BTreeMap<&str, Stats> = feature_rows(&frames, 0..total)
        .into_iter()
        .map(|(name, rows)| (name, stats(rows.iter().map(Vec::as_slice))))
        .collect();
    write_json(
        &staged.file("meta/stats.json")?,
        &serde_json::to_value(&all).unwrap_or(Value::Null),
    )?;

    // meta/info.json
    let robots: Vec<&str> = {
        let mut r: Vec<&str> = episodes.iter().map(|e| e.robot.as_str()).collect();
        r.sort_unstable();
        r.dedup();
        r
    };
    let robot_type = match robots.as_slice() {
        [one] if !one.is_empty() => (*one).to_owned(),
        [_] | [] => "unknown".to_owned(),
        _ => "mixed".to_owned(),
    };
    let vector =
        |names: &[String]| json!({"dtype": "float32", "shape": [names.len()], "names": names});
    let int = json!({"dtype": "int64", "shape": [1], "names": null});
    let fps_json = if fps.fract() == 0.0 && fps < 1e9 {
        json!(fps as i64)
    } else {
        json!(fps)
    };
    let info = json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type,
        "total_episodes": n,
        "total_frames": total,
        "total_tasks": tasks.len(),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": fps_json,
        "splits": {"train": format!("0:{n}")},
        "data_path": DATA_PATH,
        "video_path": null,
        "features": {
            "observation.state": vector(&state_names),
            "action": vector(&action_names),
            "timestamp": {"dtype": "float32", "shape": [1], "names": null},
            "frame_index": int,
            "episode_index": int,
            "index": int,
            "task_index": int,
        },
    });
    write_json(&staged.file("meta/info.json")?, &info)?;
    let dir = staged.finish()?;
    Ok(LerobotSummary {
        dir,
        fps,
        episodes: n,
        frames: total,
        tasks,
        state_names,
        action_names,
    })
}

fn write_json(path: &Path, value: &Value) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).unwrap_or_default();
    text.push('\n');
    std::fs::write(path, text).map_err(io(path))
}
