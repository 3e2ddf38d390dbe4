//! Import and export: track files (CSV and the articulation stack's text logs through
//! `mantis-tracks`, or JSON) into the store in one transaction each, and tracks and models
//! out to files whose names are checked by [`safe_export_path`] and which appear whole or
//! not at all (written beside the target, then linked or renamed into place).

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::connection::{Store, write_tx};
use crate::error::{Result, StoreError};
use crate::models::ModelRecord;
use crate::tracks::{
    COMPLETE_TRACK_SQL, INSERT_TRACK_SAMPLE_SQL, TrackRecord, TrackSample, TrackShape,
    insert_track, insert_track_sample,
};

/// Longest accepted export file name, in bytes (the usual file system limit).
const MAX_NAME_BYTES: usize = 255;

/// `dir/name` if `name` is a plain file name (not empty, not `.`/`..`, no `..`, no path
/// separator, drive colon or control character, at most 255 bytes) and, unless `force`,
/// no file of that name exists yet.
pub fn safe_export_path(dir: &Path, name: &str, force: bool) -> Result<PathBuf> {
    let reject = |reason: &str| StoreError::BadExportName {
        name: name.escape_debug().to_string(),
        reason: reason.into(),
    };
    if name.is_empty() {
        return Err(reject("empty"));
    }
    if name.len() > MAX_NAME_BYTES {
        return Err(reject("longer than 255 bytes"));
    }
    if name.chars().any(char::is_control) {
        return Err(reject("contains a control character"));
    }
    if name.contains('/') || name.contains('\\') || name.contains(':') {
        return Err(reject(
            "must be a file name, not a path (no '/', '\\' or ':')",
        ));
    }
    if name == "." || name.contains("..") {
        return Err(reject("must not contain '..'"));
    }
    if name.trim() != name {
        return Err(reject("starts or ends with white space"));
    }
    let path = dir.join(name);
    if !force && path.symlink_metadata().is_ok() {
        return Err(StoreError::Exists { path });
    }
    Ok(path)
}

/// The CONTRACT's track CSV: header `t,x,y,z[,qx,qy,qz,qw]` (without `t` when the track has
/// no times), shortest round-trip decimal numbers.
pub fn write_track_csv(track: &TrackRecord, mut w: impl Write) -> std::io::Result<()> {
    let with_t = track.samples.first().is_some_and(|s| s.t_s.is_some());
    let with_q = track
        .samples
        .first()
        .is_some_and(|s| s.orientation_xyzw.is_some());
    let mut header = vec![];
    if with_t {
        header.push("t");
    }
    header.extend(["x", "y", "z"]);
    if with_q {
        header.extend(["qx", "qy", "qz", "qw"]);
    }
    writeln!(w, "{}", header.join(","))?;
    for s in &track.samples {
        let mut fields: Vec<f64> = Vec::with_capacity(8);
        if with_t {
            fields.push(s.t_s.unwrap_or(f64::NAN));
        }
        fields.extend(s.position_m);
        if with_q && let Some(q) = s.orientation_xyzw {
            fields.extend(q);
        }
        let line: Vec<String> = fields.iter().map(f64::to_string).collect();
        writeln!(w, "{}", line.join(","))?;
    }
    w.flush()
}

/// The track as JSON: `{"info": {...}, "samples": [{"t_s", "position_m", "orientation_xyzw"}]}`.
pub fn write_track_json(track: &TrackRecord, mut w: impl Write) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut w, track)?;
    writeln!(w)?;
    w.flush()
}

/// The model with its provenance as JSON (the [`ModelRecord`] fields).
pub fn write_model_json(model: &ModelRecord, mut w: impl Write) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut w, model)?;
    writeln!(w)?;
    w.flush()
}

#[derive(Deserialize)]
struct TrackJsonInfo {
    name: String,
}

/// What a JSON track file may hold: our export (`info.name`), or just `name` and `samples`.
#[derive(Deserialize)]
struct TrackJson {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    info: Option<TrackJsonInfo>,
    samples: Vec<TrackSample>,
}

fn field_error(path: &Path, e: StoreError) -> StoreError {
    match e {
        StoreError::Invalid { field, message } => StoreError::ImportJson {
            path: path.to_path_buf(),
            line: 0,
            column: 0,
            message: format!("{field}: {message}"),
        },
        other => other,
    }
}

/// Reads and validates a JSON track file: its name (if it has one) and its samples.
pub fn read_track_json(path: &Path) -> Result<(Option<String>, Vec<TrackSample>)> {
    let file = File::open(path).map_err(|source| StoreError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let parsed: TrackJson =
        serde_json::from_reader(BufReader::new(file)).map_err(|e| StoreError::ImportJson {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
    if parsed.samples.is_empty() {
        return Err(StoreError::ImportJson {
            path: path.to_path_buf(),
            line: 0,
            column: 0,
            message: "no samples".into(),
        });
    }
    let mut shape = TrackShape::default();
    let samples = parsed
        .samples
        .into_iter()
        .enumerate()
        .map(|(i, s)| s.checked(&mut shape, &format!("samples[{i}]")))
        .collect::<Result<Vec<_>>>()
        .map_err(|e| field_error(path, e))?;
    Ok((parsed.name.or(parsed.info.map(|i| i.name)), samples))
}

/// Writes `path` whole or not at all: into a hidden temporary beside it, then moved in
/// place (hard-linked when `force` is off, so an existing file is never replaced).
pub(crate) fn write_atomically(
    path: &Path,
    force: bool,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let io_err = |p: &Path| {
        let p = p.to_path_buf();
        move |source| StoreError::Io { path: p, source }
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp).map_err(io_err(&tmp))?);
        write(&mut w).map_err(io_err(&tmp))?;
        w.into_inner()
            .map_err(std::io::IntoInnerError::into_error)
            .and_then(|f| f.sync_all())
            .map_err(io_err(&tmp))?;
        if force {
            std::fs::rename(&tmp, path).map_err(io_err(path))
        } else {
            std::fs::hard_link(&tmp, path).map_err(|source| {
                if source.kind() == std::io::ErrorKind::AlreadyExists {
                    StoreError::Exists {
                        path: path.to_path_buf(),
                    }
                } else {
                    StoreError::Io {
                        path: path.to_path_buf(),
                        source,
                    }
                }
            })
        }
    })();
    let _ = std::fs::remove_file(&tmp);
    result
}

pub(crate) fn export_path(dir: &Path, name: &str, force: bool) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|source| StoreError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    safe_export_path(dir, name, force)
}

impl Store {
    /// Imports a one-link track file in one transaction: `.json` as JSON, anything else
    /// through `mantis-tracks` (CSV with a header, or the articulation stack's text logs).
    /// The track is named after the file (or its JSON name). On any error nothing is stored
    /// and the error names the file, line and field.
    pub fn import_track_file(&self, path: &Path, session_id: Option<i64>) -> Result<i64> {
        self.check_session(session_id)?;
        let stem = path
            .file_stem()
            .map_or_else(|| "track".into(), |s| s.to_string_lossy().into_owned());
        let source = path.display().to_string();
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        if is_json {
            let (name, samples) = read_track_json(path)?;
            return self.add_track(
                session_id,
                name.as_deref().unwrap_or(&stem),
                &source,
                &samples,
            );
        }
        let file = File::open(path).map_err(|source| StoreError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let tx = write_tx(&self.conn)?;
        let id = insert_track(&tx, session_id, &stem, &source)?;
        let mut shape = TrackShape::default();
        let mut seq = 0i64;
        {
            let mut stmt = tx.prepare_cached(INSERT_TRACK_SAMPLE_SQL)?;
            for rec in mantis_tracks::LinkReader::new(BufReader::new(file)) {
                let rec = rec.map_err(|source| StoreError::Import {
                    path: path.to_path_buf(),
                    source,
                })?;
                let line = rec.line;
                let sample = TrackSample {
                    t_s: rec.t_s,
                    position_m: rec.position_m,
                    orientation_xyzw: rec.orientation_xyzw,
                }
                .checked(&mut shape, "")
                .map_err(|e| match e {
                    StoreError::Invalid { field, message } => StoreError::Import {
                        path: path.to_path_buf(),
                        source: mantis_tracks::TrackError::Field {
                            line,
                            field: field.trim().to_string(),
                            message,
                        },
                    },
                    other => other,
                })?;
                insert_track_sample(&mut stmt, id, seq, &sample)?;
                seq += 1;
            }
        }
        if seq == 0 {
            return Err(StoreError::Import {
                path: path.to_path_buf(),
                source: mantis_tracks::TrackError::Empty { line: 1 },
            });
        }
        tx.execute(COMPLETE_TRACK_SQL, [id])?;
        tx.commit()?;
        Ok(id)
    }

    /// Writes track `id` as CSV to `dir/name`; returns the path.
    pub fn export_track_csv(
        &self,
        id: i64,
        dir: &Path,
        name: &str,
        force: bool,
    ) -> Result<PathBuf> {
        let track = self.get_track(id)?;
        let path = export_path(dir, name, force)?;
        write_atomically(&path, force, |w| write_track_csv(&track, w))?;
        Ok(path)
    }

    /// Writes track `id` as JSON to `dir/name`; returns the path.
    pub fn export_track_json(
        &self,
        id: i64,
        dir: &Path,
        name: &str,
        force: bool,
    ) -> Result<PathBuf> {
        let track = self.get_track(id)?;
        let path = export_path(dir, name, force)?;
        write_atomically(&path, force, |w| write_track_json(&track, w))?;
        Ok(path)
    }

    /// Writes model `id` (with its provenance) as JSON to `dir/name`; returns the path.
    pub fn export_model_json(
        &self,
        id: i64,
        dir: &Path,
        name: &str,
        force: bool,
    ) -> Result<PathBuf> {
        let model = self.get_model(id)?;
        let path = export_path(dir, name, force)?;
        write_atomically(&path, force, |w| write_model_json(&model, w))?;
        Ok(path)
    }
}
