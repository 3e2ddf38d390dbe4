//! `mantis store …`: what the store under `--data-dir` holds (sessions, tracks, streams,
//! models, priors), track import, and exports (tracks to CSV/JSON, models to JSON, a
//! session's recording to an .rrd file). Exports never overwrite without `--force` and
//! write through a temporary file, so a failed export leaves nothing half-written.
//! Demonstrations are also curated here (`delete-demo`, which asks first and has no
//! "delete all"; `trim-demo`) and leave as whole data sets (`export-demos`: the Mantis
//! format or LeRobot v3, through `mantis-dataset`), which `import --demo DIR` reads back.

use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Subcommand};
use mantis_dataset::{DatasetError, Episode, LerobotOptions};
use mantis_store::{DemonstrationRecord, SessionRecord, Store, StoreError};
use mantis_telemetry::{SinkSpec, TelemetryEvent};
use serde_json::{Value, json};

use super::{GlobalArgs, bad_input, failure, store_error};

#[derive(Args, Debug)]
pub struct StoreArgs {
    #[command(subcommand)]
    pub command: StoreCommand,
    // One flag for both: clap gives a subcommand no flag of its own under a global one's name.
    /// Output format of the listings (text, json); for `export-demos`, the data set's
    /// format (mantis, lerobot).
    #[arg(long, global = true, default_value = "text", value_parser = ["text", "json", "mantis", "lerobot"])]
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
    /// demonstrations (CSV `t,…`, JSON, the TP-GMM `*_Data.txt` layout, or a Mantis
    /// demonstrations folder or its manifest.json); all or nothing per file or folder.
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
    /// Delete demonstrations by id, or a whole task with `--task T --all`; asks first
    /// unless `--yes` (and refuses without a terminal to ask on). All or nothing.
    DeleteDemo {
        ids: Vec<i64>,
        /// With `--all`: every demonstration of this task.
        #[arg(long, requires = "all", conflicts_with = "ids")]
        task: Option<String>,
        /// Delete every demonstration of `--task` (there is no delete-all across tasks).
        #[arg(long, requires = "task")]
        all: bool,
        /// Do not ask.
        #[arg(long, short = 'y')]
        yes: bool,
    },
    /// Cut the idle start and end of demonstrations (where the hand, or without hand
    /// columns every column, moves slower than the threshold), keeping one still frame on
    /// each side.
    TrimDemo {
        #[arg(required = true)]
        ids: Vec<i64>,
        /// Idle below this speed (m/s, or data units per second).
        #[arg(long, value_name = "M_S", default_value_t = mantis_store::DEFAULT_IDLE_SPEED)]
        speed_threshold: f64,
        /// Only print what would be cut.
        #[arg(long)]
        dry_run: bool,
    },
    /// Write demonstrations (all, one task's, or the given ids) as a data set folder,
    /// `--format mantis` or `--format lerobot`: the Mantis format (manifest.json + one CSV per episode, reads back with `import --demo`)
    /// or a LeRobot v3.0 dataset (Parquet, state only).
    ExportDemos {
        #[arg(long, conflicts_with = "ids")]
        task: Option<String>,
        #[arg(long, value_delimiter = ',', num_args = 1..)]
        ids: Vec<i64>,
        /// The folder to write (new, empty, or with --force a data set to replace).
        #[arg(long, value_name = "DIR")]
        to: PathBuf,
        #[arg(long)]
        force: bool,
        /// LeRobot only: the dataset's rate (default: the median rate, whole hertz).
        #[arg(long, value_name = "HZ")]
        fps: Option<f64>,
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
    let dataset_format = matches!(args.format.as_str(), "mantis" | "lerobot");
    let exporting = matches!(args.command, StoreCommand::ExportDemos { .. });
    if dataset_format && !exporting {
        return bad_input(format!(
            "--format {} is a data set format, for `store export-demos`; listings are text or json",
            args.format
        ));
    }
    if exporting && !dataset_format {
        return bad_input("export-demos needs --format mantis or --format lerobot");
    }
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
            let mut lines = Vec::new();
            for f in &files {
                if demo && mantis_dataset::is_mantis_dataset(f) {
                    if task.is_some() || robot.is_some() || session.is_some() {
                        return bad_input(format!(
                            "{}: a Mantis demonstrations folder names its own tasks and robots; drop --task, --robot and --session",
                            f.display()
                        ));
                    }
                    let saved = mantis_dataset::read_mantis(f)
                        .and_then(|demos| Ok(store.save_demonstrations(&demos)?));
                    match saved {
                        Ok(new) => {
                            lines.push(format!(
                                "imported {} ({} episodes) as demonstrations {}",
                                f.display(),
                                new.len(),
                                id_list(&new)
                            ));
                            ids.extend(new);
                        }
                        Err(e) => return dataset_error(&e),
                    }
                    continue;
                }
                let imported = if demo {
                    store.import_demonstration_file(f, task.as_deref(), robot.as_deref(), session)
                } else {
                    store.import_track_file(f, session)
                };
                match imported {
                    Ok(id) => {
                        lines.push(format!("imported {} as {what} {id}", f.display()));
                        ids.push(id);
                    }
                    // Earlier files stay imported; each file is its own transaction.
                    Err(e) => return store_error(&e),
                }
            }
            if json {
                println!("{}", json!({ format!("{what}s"): ids }));
            } else {
                for l in &lines {
                    println!("{l}");
                }
            }
            Ok(())
        }
        StoreCommand::Export { what } => return export(&store, what),
        StoreCommand::DeleteDemo {
            ids,
            task,
            all,
            yes,
        } => return delete_demos(&store, &ids, task.as_deref(), all, yes, json),
        StoreCommand::TrimDemo {
            ids,
            speed_threshold,
            dry_run,
        } => return trim_demos(&store, &ids, speed_threshold, dry_run, json),
        StoreCommand::ExportDemos {
            task,
            ids,
            to,
            force,
            fps,
        } => {
            return export_demos(&store, &args.format, task.as_deref(), &ids, &to, force, fps);
        }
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

fn id_list(ids: &[i64]) -> String {
    ids.iter()
        .map(i64::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// A data set error: a store error as the store decides, files that cannot be written or
/// encoded 1, everything else (the target, the options, a bad manifest) bad input (2).
fn dataset_error(e: &DatasetError) -> ExitCode {
    match e {
        DatasetError::Store(e) => store_error(e),
        DatasetError::Io { .. } | DatasetError::Parquet { .. } | DatasetError::Arrow { .. } => {
            failure(e)
        }
        _ => bad_input(e),
    }
}

/// The demonstrations named by ids (each must exist), in the given order.
fn demos_by_id(store: &Store, ids: &[i64]) -> Result<Vec<DemonstrationRecord>, StoreError> {
    ids.iter().map(|id| store.get_demonstration(*id)).collect()
}

fn tasks_of(demos: &[DemonstrationRecord]) -> String {
    let mut tasks: Vec<&str> = demos.iter().map(|d| d.task.as_str()).collect();
    tasks.sort_unstable();
    tasks.dedup();
    tasks.join(", ")
}

fn steps(d: &DemonstrationRecord) -> usize {
    d.data["t_s"].as_array().map_or(0, Vec::len)
}

/// `store delete-demo`: ids, or `--task T --all`; never everything at once.
fn delete_demos(
    store: &Store,
    ids: &[i64],
    task: Option<&str>,
    all: bool,
    yes: bool,
    json: bool,
) -> ExitCode {
    if all != task.is_some() {
        return bad_input("delete-demo: --all and --task go together (there is no delete-all)");
    }
    let demos = match mantis_store::DemoSelection::new(ids, task)
        .and_then(|sel| store.select_demonstrations(&sel))
    {
        Ok(d) => d,
        Err(e) => return store_error(&e),
    };
    let question = format!(
        "delete {} demonstration{} (task {})? [y/N] ",
        demos.len(),
        if demos.len() == 1 { "" } else { "s" },
        tasks_of(&demos)
    );
    if !yes {
        if !std::io::stdin().is_terminal() {
            return bad_input(format!(
                "not deleting {} demonstrations: stdin is not a terminal to confirm on; pass --yes to delete them",
                demos.len()
            ));
        }
        eprint!("{question}");
        let _ = std::io::stderr().flush();
        let mut answer = String::new();
        if std::io::stdin().lock().read_line(&mut answer).is_err()
            || !matches!(answer.trim().to_ascii_lowercase().as_str(), "y" | "yes")
        {
            eprintln!("nothing deleted");
            return ExitCode::from(1);
        }
    }
    let ids: Vec<i64> = demos.iter().map(|d| d.id).collect();
    if let Err(e) = store.delete_demonstrations(&ids) {
        return store_error(&e);
    }
    if json {
        println!("{}", json!({ "deleted": ids }));
    } else {
        for d in &demos {
            println!(
                "deleted demonstration {} (task {}, robot {}, {} steps)",
                d.id,
                d.task,
                if d.robot.is_empty() { "-" } else { &d.robot },
                steps(d)
            );
        }
    }
    ExitCode::SUCCESS
}

/// `store trim-demo`: every demonstration is checked and trimmed before any is stored.
fn trim_demos(
    store: &Store,
    ids: &[i64],
    speed_threshold: f64,
    dry_run: bool,
    json: bool,
) -> ExitCode {
    if !(speed_threshold.is_finite() && speed_threshold > 0.0) {
        return bad_input(format!(
            "--speed-threshold {speed_threshold}: must be a finite speed above 0"
        ));
    }
    let results = match store.trim_demonstrations(ids, speed_threshold, dry_run) {
        Ok(r) => r,
        Err(e) => return store_error(&e),
    };
    if json {
        println!(
            "{}",
            json!({"dry_run": dry_run, "speed_threshold_m_s": speed_threshold, "trimmed": results})
        );
    } else {
        let verb = if dry_run { "would remove" } else { "removed" };
        for r in &results {
            if r.moving {
                println!(
                    "demonstration {}: {verb} {} frames at the front, {} at the back ({} -> {} frames)",
                    r.id, r.trimmed_front, r.trimmed_back, r.frames_before, r.frames_after
                );
            } else {
                println!(
                    "demonstration {}: nothing moves at {speed_threshold} m/s or faster; left whole ({} frames)",
                    r.id, r.frames_before
                );
            }
        }
    }
    ExitCode::SUCCESS
}

/// `store export-demos`: the chosen demonstrations as a Mantis or LeRobot data set.
fn export_demos(
    store: &Store,
    format: &str,
    task: Option<&str>,
    ids: &[i64],
    to: &Path,
    force: bool,
    fps: Option<f64>,
) -> ExitCode {
    if fps.is_some() && format != "lerobot" {
        return bad_input(
            "--fps applies to --format lerobot (the Mantis format keeps every sample)",
        );
    }
    let demos = if ids.is_empty() {
        store.list_demonstrations(task)
    } else {
        demos_by_id(store, ids)
    };
    let demos = match demos {
        Ok(d) => d,
        Err(e) => return store_error(&e),
    };
    if demos.is_empty() {
        return dataset_error(&DatasetError::NoEpisodes(
            task.map_or(" (the store has none)".into(), |t| {
                format!(" of task '{t}'")
            }),
        ));
    }
    let episodes = match demos
        .iter()
        .map(Episode::from_record)
        .collect::<Result<Vec<_>, _>>()
    {
        Ok(e) => e,
        Err(e) => return dataset_error(&e),
    };
    let written = if format == "lerobot" {
        mantis_dataset::write_lerobot(to, &episodes, &LerobotOptions { fps }, force).map(|s| {
            format!(
                "wrote {} (LeRobot {}, {} episodes, {} frames at {} fps, {} tasks; state {}, action {})",
                s.dir.display(),
                mantis_dataset::CODEBASE_VERSION,
                s.episodes,
                s.frames,
                s.fps,
                s.tasks.len(),
                s.state_names.join(","),
                s.action_names.join(",")
            )
        })
    } else {
        mantis_dataset::write_mantis(to, &episodes, force).map(|s| {
            format!(
                "wrote {} (Mantis demonstrations v{}, {} episodes, {} frames, {} tasks)",
                s.dir.display(),
                mantis_dataset::FORMAT_VERSION,
                s.episodes,
                s.frames,
                s.tasks.len()
            )
        })
    };
    match written {
        Ok(line) => {
            println!("{line}");
            ExitCode::SUCCESS
        }
        Err(e) => dataset_error(&e),
    }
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
