//! `mantis store …`: what the store under `--data-dir` holds (sessions, tracks, streams,
//! models, priors), track import, and exports (tracks to CSV/JSON, models to JSON, a
//! session's recording to an .rrd file). Exports never overwrite without `--force` and
//! write through a temporary file, so a failed export leaves nothing half-written.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use mantis_store::{SessionRecord, Store, StoreError};
use mantis_telemetry::{SinkSpec, TelemetryEvent};
use serde_json::{Value, json};

use super::{GlobalArgs, bad_input, failure, store_error};

#[derive(Args, Debug)]
pub struct StoreArgs {
    #[command(subcommand)]
    pub command: StoreCommand,
    /// Output format of the listings.
    #[arg(long, global = true, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
}

#[derive(Subcommand, Debug)]
pub enum StoreCommand {
    /// Recorded sessions, oldest first.
    Sessions,
    /// One session: its parameters, outcome, tracks and streams.
    Show { id: i64 },
    /// Tracks (of one session, or all).
    Tracks {
        #[arg(long)]
        session: Option<i64>,
    },
    /// Learned models (of one kind, e.g. `articulation`, or all).
    Models {
        #[arg(long)]
        kind: Option<String>,
    },
    /// Learned priors (sets of clusters).
    Priors,
    /// Demonstrations (of one task, or all).
    Demos {
        #[arg(long)]
        task: Option<String>,
    },
    /// Import track files (CSV, articulation text logs, JSON), or with `--demo`
    /// demonstrations (CSV `t,…`, JSON, or the TP-GMM `*_Data.txt` layout); all or nothing
    /// per file.
    Import {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Attach them to this stored session.
        #[arg(long)]
        session: Option<i64>,
        /// The files are demonstrations, not tracks.
        #[arg(long)]
        demo: bool,
        /// The task the demonstrations show (required unless a JSON file names it).
        #[arg(long, requires = "demo")]
        task: Option<String>,
        /// The robot that was shown the demonstrations.
        #[arg(long, requires = "demo")]
        robot: Option<String>,
    },
    /// Write something stored to a file.
    Export {
        #[command(subcommand)]
        what: ExportWhat,
    },
    /// Schema version and SQLite's integrity check.
    Check,
}

#[derive(Subcommand, Debug)]
pub enum ExportWhat {
    /// A track as CSV (`t,x,y,z[,qx,qy,qz,qw]`) or JSON (by the file's extension).
    Track {
        id: i64,
        #[arg(long, value_name = "FILE")]
        to: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// A demonstration as CSV (`t,<columns>`) or JSON (by the file's extension).
    Demo {
        id: i64,
        #[arg(long, value_name = "FILE")]
        to: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// A model with its provenance, as JSON.
    Model {
        id: i64,
        #[arg(long, value_name = "FILE")]
        to: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// A session's recorded tracks and streams as a Rerun recording (`.rrd`).
    Session {
        id: i64,
        #[arg(long, value_name = "FILE.rrd")]
        to: PathBuf,
        #[arg(long)]
        force: bool,
    },
}

pub fn run(global: &GlobalArgs, args: StoreArgs) -> ExitCode {
    let dir = match global.data_dir() {
        Ok(d) => d,
        Err(code) => return code,
    };
    let store = match Store::open(&dir) {
        Ok(s) => s,
        Err(e) => return store_error(&e),
    };
    let json = args.format == "json";
    let done = match args.command {
        StoreCommand::Sessions => store.list_sessions().map(|s| print_sessions(&s, json)),
        StoreCommand::Show { id } => show(&store, id, json),
        StoreCommand::Tracks { session } => store.list_tracks(session).map(|tracks| {
            if json {
                println!("{}", json!({ "tracks": tracks }));
            } else {
                println!(
                    "{:>5}  {:>7}  {:>8}  {:<9}  name",
                    "id", "session", "samples", "complete"
                );
                for t in &tracks {
                    let session = t.session_id.map_or("-".into(), |s| s.to_string());
                    println!(
                        "{:>5}  {:>7}  {:>8}  {:<9}  {}",
                        t.id, session, t.samples, t.complete, t.name
                    );
                }
            }
        }),
        StoreCommand::Models { kind } => store.list_models(kind.as_deref()).map(|models| {
            if json {
                println!("{}", json!({ "models": models }));
            } else {
                println!(
                    "{:>5}  {:<13}  {:<10}  {:<12}  tracks",
                    "id", "kind", "selected", "name"
                );
                for m in &models {
                    let selected = m.model["selected"].as_str().unwrap_or("-");
                    println!(
                        "{:>5}  {:<13}  {:<10}  {:<12}  {:?}",
                        m.id,
                        m.kind,
                        selected,
                        m.name.as_deref().unwrap_or("-"),
                        m.track_ids
                    );
                }
            }
        }),
        StoreCommand::Priors => store.list_prior_sets(None).map(|sets| {
            if json {
                println!("{}", json!({ "priors": sets }));
            } else {
                for p in &sets {
                    println!("{:>5}  {}  {} clusters", p.id, p.name, p.clusters.len());
                }
            }
        }),
        StoreCommand::Demos { task } => store.list_demonstrations(task.as_deref()).map(|demos| {
            if json {
                println!("{}", json!({ "demonstrations": demos }));
            } else {
                println!(
                    "{:>5}  {:<16}  {:<6}  {:>6}  columns",
                    "id", "task", "robot", "steps"
                );
                for d in &demos {
                    let steps = d.data["t_s"].as_array().map_or(0, Vec::len);
                    println!(
                        "{:>5}  {:<16}  {:<6}  {:>6}  {}",
                        d.id, d.task, d.robot, steps, d.data["columns"]
                    );
                }
            }
        }),
        StoreCommand::Import {
            files,
            session,
            demo,
            task,
            robot,
        } => {
            let what = if demo { "demonstration" } else { "track" };
            let mut ids = Vec::new();
            for f in &files {
                let imported = if demo {
                    store.import_demonstration_file(f, task.as_deref(), robot.as_deref(), session)
                } else {
                    store.import_track_file(f, session)
                };
                match imported {
                    Ok(id) => ids.push(id),
                    // Earlier files stay imported; each file is its own transaction.
                    Err(e) => return store_error(&e),
                }
            }
            if json {
                println!("{}", json!({ format!("{what}s"): ids }));
            } else {
                for (f, id) in files.iter().zip(&ids) {
                    println!("imported {} as {what} {id}", f.display());
                }
            }
            Ok(())
        }
        StoreCommand::Export { what } => return export(&store, what),
        StoreCommand::Check => store.integrity_check().and_then(|()| {
            let v = store.schema_version()?;
            if json {
                println!(
                    "{}",
                    json!({"path": store.path(), "schema_version": v, "integrity": "ok"})
                );
            } else {
                println!(
                    "{}: schema version {v}, integrity ok",
                    store.path().display()
                );
            }
            Ok(())
        }),
    };
    match done {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => store_error(&e),
    }
}

fn print_sessions(sessions: &[SessionRecord], json: bool) {
    if json {
        println!("{}", json!({ "sessions": sessions }));
        return;
    }
    println!(
        "{:>5}  {:<6}  {:<8}  {:<6}  {:<8}  {:<11}  {:>9}  error",
        "id", "label", "kind", "robot", "scene", "status", "sim_s"
    );
    for s in sessions {
        println!(
            "{:>5}  {:<6}  {:<8}  {:<6}  {:<8}  {:<11}  {:>9}  {}",
            s.id,
            s.label.as_deref().unwrap_or("-"),
            s.kind,
            s.robot,
            s.scene,
            s.status,
            s.sim_duration_s.map_or("-".into(), |d| format!("{d:.2}")),
            s.error.as_deref().unwrap_or("")
        );
    }
}

fn show(store: &Store, id: i64, json: bool) -> Result<(), StoreError> {
    let session = store.get_session(id)?;
    let tracks = store.list_tracks(Some(id))?;
    let streams = store.list_streams(id)?;
    if json {
        println!(
            "{}",
            json!({"session": session, "tracks": tracks, "streams": streams})
        );
        return Ok(());
    }
    print_sessions(std::slice::from_ref(&session), false);
    println!("params: {}", session.params);
    if let Some(o) = &session.outcome {
        println!("outcome: {o}");
    }
    for t in &tracks {
        println!(
            "track {:>5}  {:<24} {:>7} samples{}",
            t.id,
            t.name,
            t.samples,
            if t.complete { "" } else { "  (incomplete)" }
        );
    }
    for s in &streams {
        println!(
            "stream {:>4}  {:<24} {:>7} samples  [{}]",
            s.id,
            s.name,
            s.samples,
            s.unit.as_deref().unwrap_or("")
        );
    }
    Ok(())
}

/// Splits `--to FILE` into the folder (which must exist) and a validated file name.
fn target(to: &Path) -> Result<(PathBuf, String), ExitCode> {
    let Some(name) = to.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Err(bad_input(format!("--to {}: not a file name", to.display())));
    };
    let dir = match to.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(bad_input(format!(
            "--to {}: the folder {} does not exist",
            to.display(),
            dir.display()
        )));
    }
    Ok((dir, name))
}

fn export(store: &Store, what: ExportWhat) -> ExitCode {
    let written = match what {
        ExportWhat::Track { id, to, force } => {
            let (dir, name) = match target(&to) {
                Ok(t) => t,
                Err(code) => return code,
            };
            if name.to_ascii_lowercase().ends_with(".json") {
                store.export_track_json(id, &dir, &name, force)
            } else {
                store.export_track_csv(id, &dir, &name, force)
            }
        }
        ExportWhat::Demo { id, to, force } => {
            let (dir, name) = match target(&to) {
                Ok(t) => t,
                Err(code) => return code,
            };
            store.export_demonstration(id, &dir, &name, force)
        }
        ExportWhat::Model { id, to, force } => {
            let (dir, name) = match target(&to) {
                Ok(t) => t,
                Err(code) => return code,
            };
            store.export_model_json(id, &dir, &name, force)
        }
        ExportWhat::Session { id, to, force } => return export_rrd(store, id, &to, force),
    };
    match written {
        Ok(path) => {
            println!("wrote {}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => store_error(&e),
    }
}

/// The recorded session as Rerun would have shown it live: tracks as transforms under
/// `world/<label>/recorded/…` and streams as scalars under `metrics/<label>/…` (joint
/// positions) and `sensors/<label>/…`, all on the `sim_time` timeline.
fn export_rrd(store: &Store, id: i64, to: &Path, force: bool) -> ExitCode {
    let (dir, name) = match target(to) {
        Ok(t) => t,
        Err(code) => return code,
    };
    if !name.to_ascii_lowercase().ends_with(".rrd") {
        return bad_input(format!(
            "--to {}: a Rerun recording ends in .rrd",
            to.display()
        ));
    }
    let path = match mantis_store::safe_export_path(&dir, &name, force) {
        Ok(p) => p,
        Err(e) => return store_error(&e),
    };
    let session = match store.get_session(id) {
        Ok(s) => s,
        Err(e) => return store_error(&e),
    };
    // The live stream's subtree name (`s1`), so a replay lines up with a live recording.
    let label = session
        .label
        .as_deref()
        .map(entity_part)
        .filter(|l| !l.is_empty() && !l.contains('/'))
        .unwrap_or_else(|| format!("r{id}"));
    // Written next to the target and renamed at the end: no half-written .rrd on failure.
    let partial = dir.join(format!(".{name}.partial"));
    let sink = match mantis_telemetry::open_sink(
        &SinkSpec::Save(partial.clone()),
        mantis_engine::TELEMETRY_APP_ID,
    ) {
        Ok(s) => s,
        Err(e) => return failure(e),
    };
    let mut events = 0usize;
    let logged = (|| -> Result<(), StoreError> {
        sink.log(TelemetryEvent::Text {
            entity: format!("world/{label}/log"),
            sim_time_s: 0.0,
            text: format!(
                "stored session {id}: {} on {} in {}, {}",
                session.kind, session.robot, session.scene, session.status
            ),
        });
        for info in store.list_tracks(Some(id))? {
            let track = store.get_track(info.id)?;
            let entity = format!("world/{label}/recorded/{}", entity_part(&info.name));
            for (k, s) in track.samples.iter().enumerate() {
                sink.log(TelemetryEvent::Transform {
                    entity: entity.clone(),
                    sim_time_s: s.t_s.unwrap_or(k as f64),
                    translation_m: s.position_m,
                    rotation_xyzw: s
                        .orientation_xyzw
                        .unwrap_or(mantis_telemetry::IDENTITY_XYZW),
                });
                events += 1;
            }
        }
        for info in store.list_streams(id)? {
            let stream = store.get_stream(info.id)?;
            let root = match info.name.strip_prefix("sensor/") {
                Some(sensor) => format!("sensors/{label}/{}", entity_part(sensor)),
                None => format!("metrics/{label}/{}", entity_part(&info.name)),
            };
            for s in &stream.samples {
                for (k, v) in s.values.iter().enumerate() {
                    sink.log(TelemetryEvent::Scalar {
                        entity: format!("{root}/{k}"),
                        sim_time_s: s.t_s,
                        value: *v,
                    });
                    events += 1;
                }
            }
        }
        Ok(())
    })();
    let flushed = sink.flush();
    drop(sink);
    let finish = || -> Result<(), String> {
        logged.map_err(|e| e.to_string())?;
        flushed.map_err(|e| e.to_string())?;
        std::fs::rename(&partial, &path).map_err(|e| format!("{}: {e}", path.display()))
    };
    match finish() {
        Ok(()) => {
            println!("wrote {} ({events} events)", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            failure(format!("export session {id}: {e}"))
        }
    }
}

/// A stored name as entity path segments (`ee/r_arm` stays two segments; anything the
/// viewer would not take becomes `_`).
fn entity_part(name: &str) -> String {
    name.split('/')
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                        c
                    } else {
                        '_'
                    }
                })
                .collect::<String>()
        })
        .collect::<Vec<_>>()
        .join("/")
}

/// `mantis cluster --save NAME`: the clusters as a learned prior, with their settings.
pub fn save_prior(
    global: &GlobalArgs,
    name: &str,
    settings: Value,
    report: &mantis_articulation::ClusterReport,
) -> Result<i64, ExitCode> {
    let dir = global.data_dir()?;
    let store = Store::open(&dir).map_err(|e| store_error(&e))?;
    let clusters = report
        .clusters
        .iter()
        .map(|c| mantis_store::PriorCluster {
            model_kind: c.model.to_owned(),
            model: serde_json::to_value(c).unwrap_or(Value::Null),
            members: c.members.clone(),
            observations: c.observations as i64,
        })
        .collect();
    store
        .save_clusters(&mantis_store::NewPriorSet {
            name: name.to_owned(),
            session_id: None,
            settings,
            clusters,
        })
        .map_err(|e| store_error(&e))
}

/// `mantis fit --save`: the track and the selected model with its settings, in the store.
pub fn save_fit(
    global: &GlobalArgs,
    file: &Path,
    settings: Value,
    report: Value,
) -> Result<(i64, i64), ExitCode> {
    let dir = global.data_dir()?;
    let store = Store::open(&dir).map_err(|e| store_error(&e))?;
    let track = store
        .import_track_file(file, None)
        .map_err(|e| store_error(&e))?;
    let model = store
        .save_model(&mantis_store::NewModel {
            kind: "articulation".into(),
            name: file.file_stem().map(|s| s.to_string_lossy().into_owned()),
            session_id: None,
            track_ids: vec![track],
            settings,
            model: report,
        })
        .map_err(|e| store_error(&e))?;
    Ok((track, model))
}
