//! `mantis run KIND`: a headless session through the actions engine (`--trials N --seed S`
//! runs N trials with seeds S, S+1, …), then its report: the kind's JSON, or its tables.

use std::path::PathBuf;
use std::process::ExitCode;
use std::str::FromStr;

use clap::Args;
use mantis_engine::{
    Action, CalibrationOptions, DoorOptions, Engine, EngineConfig, EngineError, Outcome,
    ReplayOptions, ScheduledFault, SessionKind, SessionReport, SessionSpec, SessionStatus,
    StartModel, TeachOptions,
};
use mantis_telemetry::SinkSpec;

use super::GlobalArgs;
use super::run_batch::{self, Shard};

#[derive(Args, Debug)]
pub struct RunArgs {
    /// Session kind: one that ends by itself (reach, door, calibration, teach, replay).
    pub kind: String,
    /// The robot: `pr2` by default, `zora` for calibration (the robot with a camera on its
    /// markers).
    #[arg(long)]
    pub robot: Option<String>,
    /// The scene: `kitchen` by default, `workshop` for teach.
    #[arg(long)]
    pub scene: Option<String>,
    /// One object of the scene, or `all` (the default).
    #[arg(long)]
    pub object: Option<String>,
    /// Door sessions: perception error of the handle position (m, per axis).
    #[arg(long)]
    pub handle_noise: Option<f64>,
    /// Door sessions: odometry error of the base after its approach (m, per axis).
    #[arg(long)]
    pub odometry_noise: Option<f64>,
    /// Door sessions: heading error of the base after its approach (degrees).
    #[arg(long)]
    pub odometry_noise_deg: Option<f64>,
    /// Door sessions: do not learn or use priors from earlier openings.
    #[arg(long)]
    pub no_priors: bool,
    /// Calibration: the arm to calibrate (the robot's first arm when absent). Teach: the
    /// arm that reproduces the task (the first with a gripper when absent).
    #[arg(long)]
    pub arm: Option<String>,
    /// Calibration: motor-babbling samples (default 100).
    #[arg(long)]
    pub samples: Option<u32>,
    /// Calibration: the camera's position noise per axis (m; default 0.044).
    #[arg(long, value_name = "M")]
    pub noise_pos: Option<f64>,
    /// Calibration: the camera's orientation noise per axis (degrees; default 5).
    #[arg(long, value_name = "DEG")]
    pub noise_orient: Option<f64>,
    /// Calibration: share of marker observations that are outliers, 0 to 0.5.
    #[arg(long, value_name = "F")]
    pub outliers: Option<f64>,
    /// Calibration: markers the camera never sees, by number from the base (1 = the
    /// trunk's) or by name; repeat or separate with commas.
    #[arg(long, value_delimiter = ',', value_name = "MARKER")]
    pub occlude: Vec<String>,
    /// Calibration: a fault at a sample, `KIND:ARGS@SAMPLE` (`blocked_joint:4@100`,
    /// `unblock_joint:4@200`, `tool_change:0.1@100`, `tool_restore@200`,
    /// `bent_link:3:45@100`, `unbend_link:3@200`); repeat for several.
    #[arg(long, value_name = "KIND:ARGS@SAMPLE")]
    pub fault: Vec<String>,
    /// Calibration: start from the robot's engineered model (`nominal`) or from nothing.
    #[arg(long, value_parser = ["scratch", "nominal"])]
    pub start: Option<String>,
    /// Teach: the task, `pick_place` (default) or `wipe`.
    #[arg(long)]
    pub task: Option<String>,
    /// Teach: demonstrations to learn from (default 4).
    #[arg(long)]
    pub demos: Option<u32>,
    /// Teach: `generated` demonstrations (the seeded human-like teacher, default) or the
    /// store's latest `stored` ones.
    #[arg(long, value_parser = ["generated", "stored"])]
    pub source: Option<String>,
    /// Teach: `incremental` (default), `global`, or the `tpgmm` baseline.
    #[arg(long, value_parser = ["incremental", "global", "tpgmm"])]
    pub planner: Option<String>,
    /// Teach: an obstacle the teacher never saw, `none` (default), `box` or `u_shape`.
    #[arg(long, value_parser = ["none", "box", "u_shape"])]
    pub obstacle: Option<String>,
    /// Teach (pick_place): the tables exchange places at reproduction.
    #[arg(long)]
    pub swap_tables: bool,
    /// Teach (wipe): the area inside the markers scaled by this factor (0.5 to 2).
    #[arg(long, value_name = "F")]
    pub board_scale: Option<f64>,
    /// Teach: follow the teacher's joint angles too (same kinematics only).
    #[arg(long)]
    pub joint_constraints: bool,
    /// Replay: the store id of the demonstration to replay (`mantis store demos` lists them).
    #[arg(long, value_name = "ID")]
    pub demo: Option<i64>,
    /// Replay: the demonstration's pace times this (0.1 to 4; default 1 for joint angles
    /// recorded on this robot, 0.5 when the arm follows the hand).
    #[arg(long, value_name = "X")]
    pub speed: Option<f64>,
    /// Trials to run (1 to 1000); trial k runs with seed `--seed` + k.
    #[arg(long, default_value_t = 1)]
    pub trials: u32,
    /// The seed of the first trial.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value = "text", value_parser = ["text", "json"])]
    pub format: String,
    /// Sensors to stream to `--rerun` under `sensors/<session>/…`: names or `name:kind`,
    /// comma-separated (e.g. `head_camera,r_gripper_l_finger_tactile`).
    #[arg(long, value_delimiter = ',')]
    pub sensors: Vec<String>,
    /// Sensor readings per simulated second.
    #[arg(long, default_value_t = 5.0)]
    pub sensor_rate_hz: f64,
    /// Run only the K-th of N contiguous slices of the trials' seeds (1 <= K <= N <=
    /// trials), for a batch scheduler's array of tasks; `--merge` joins their JSON.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Door: run the trials as N slices in N processes on this machine, then merge them.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub jobs: u32,
    /// Door: join the JSON summaries of slices (`--shard`) into one; runs nothing.
    #[arg(long, num_args = 1.., value_name = "FILE")]
    pub merge: Vec<PathBuf>,
}

impl RunArgs {
    /// The scene named, or the kind's usual one.
    fn scene_for(&self, kind: SessionKind) -> String {
        self.scene
            .clone()
            .unwrap_or_else(|| kind.default_scene().to_owned())
    }

    /// The robot named, or the kind's usual one.
    fn robot_for(&self, kind: SessionKind) -> String {
        self.robot.clone().unwrap_or_else(|| {
            if kind == SessionKind::Calibration {
                "zora".into()
            } else {
                "pr2".into()
            }
        })
    }
}

/// Session kinds that end by themselves (a headless run waits for them).
fn headless_kinds() -> Vec<SessionKind> {
    SessionKind::ALL
        .iter()
        .copied()
        .filter(|k| k.ends_by_itself())
        .collect()
}

/// The kind named on the command line, if a headless run can wait for it.
fn headless_kind(name: &str) -> Result<SessionKind, String> {
    let kinds = headless_kinds();
    match name.parse::<SessionKind>() {
        Ok(kind) if kinds.contains(&kind) => Ok(kind),
        _ => {
            let names: Vec<&str> = kinds.iter().map(|k| k.as_str()).collect();
            Err(format!(
                "unknown session kind '{name}' for `mantis run` (valid: {})",
                names.join(", ")
            ))
        }
    }
}

/// The door options the command line sets (none for other kinds, which refuse them).
fn door_options(kind: SessionKind, args: &RunArgs) -> Option<DoorOptions> {
    let set = args.handle_noise.is_some()
        || args.odometry_noise.is_some()
        || args.odometry_noise_deg.is_some()
        || args.no_priors;
    if kind != SessionKind::Door && !set {
        return None;
    }
    let d = DoorOptions::default();
    Some(DoorOptions {
        handle_noise_m: args.handle_noise.unwrap_or(d.handle_noise_m),
        odometry_noise_m: args.odometry_noise.unwrap_or(d.odometry_noise_m),
        odometry_noise_deg: args.odometry_noise_deg.unwrap_or(d.odometry_noise_deg),
        priors: !args.no_priors,
        ..d
    })
}

/// The calibration options the command line sets (none for other kinds, which refuse them).
fn calibration_options(
    kind: SessionKind,
    args: &RunArgs,
) -> Result<Option<Box<CalibrationOptions>>, String> {
    let set = (args.arm.is_some() && !matches!(kind, SessionKind::Teach | SessionKind::Replay))
        || args.samples.is_some()
        || args.noise_pos.is_some()
        || args.noise_orient.is_some()
        || args.outliers.is_some()
        || !args.occlude.is_empty()
        || !args.fault.is_empty()
        || args.start.is_some();
    if kind != SessionKind::Calibration && !set {
        return Ok(None);
    }
    let d = CalibrationOptions::default();
    let faults = args
        .fault
        .iter()
        .map(|f| {
            f.parse::<ScheduledFault>()
                .map_err(|e| format!("--fault {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let start = match args.start.as_deref() {
        Some(s) => s
            .parse::<StartModel>()
            .map_err(|e| format!("--start: {e}"))?,
        None => d.start,
    };
    Ok(Some(Box::new(CalibrationOptions {
        arm: args.arm.clone(),
        samples: args.samples.unwrap_or(d.samples),
        noise_pos_m: args.noise_pos.unwrap_or(d.noise_pos_m),
        noise_orient_deg: args.noise_orient.unwrap_or(d.noise_orient_deg),
        outliers: args.outliers.unwrap_or(d.outliers),
        occlude: args.occlude.clone(),
        faults,
        start,
        ..d
    })))
}

/// The teach options the command line sets (none for other kinds, which refuse them).
fn teach_options(kind: SessionKind, args: &RunArgs) -> Result<Option<Box<TeachOptions>>, String> {
    let set = args.task.is_some()
        || args.demos.is_some()
        || args.source.is_some()
        || args.planner.is_some()
        || args.obstacle.is_some()
        || args.swap_tables
        || args.board_scale.is_some()
        || args.joint_constraints;
    if kind != SessionKind::Teach && !set {
        return Ok(None);
    }
    let d = TeachOptions::default();
    let task = match &args.task {
        Some(t) => t.parse().map_err(|e| format!("--task: {e}"))?,
        None => d.task,
    };
    Ok(Some(Box::new(TeachOptions {
        task,
        demos: args.demos.unwrap_or(d.demos),
        source: match &args.source {
            Some(s) => s.parse().map_err(|e| format!("--source: {e}"))?,
            None => d.source,
        },
        planner: match &args.planner {
            Some(s) => s.parse().map_err(|e| format!("--planner: {e}"))?,
            None => d.planner,
        },
        obstacle: match &args.obstacle {
            Some(s) => s.parse().map_err(|e| format!("--obstacle: {e}"))?,
            None => d.obstacle,
        },
        swap_tables: args.swap_tables,
        board_scale: args.board_scale.unwrap_or(d.board_scale),
        joint_constraints: args.joint_constraints,
        arm: if kind == SessionKind::Teach {
            args.arm.clone()
        } else {
            None
        },
    })))
}

/// Prints a report as JSON or as its tables.
fn print_report(result: &SessionReport, format: &str) -> ExitCode {
    if format == "json" {
        match serde_json::to_string(result) {
            Ok(json) => println!("{json}"),
            Err(e) => return super::failure(format!("cannot serialise the report: {e}")),
        }
    } else {
        let tables: Vec<String> = result.tables().iter().map(ToString::to_string).collect();
        print!("{}", tables.join("\n"));
    }
    ExitCode::SUCCESS
}

/// `--merge` and `--jobs`: door batches (see `run_batch`).
fn door_batch(global: &GlobalArgs, args: &RunArgs, kind: SessionKind) -> Option<ExitCode> {
    if args.merge.is_empty() && args.jobs <= 1 {
        return None;
    }
    if kind != SessionKind::Door {
        return Some(super::bad_input(format!(
            "--merge and --jobs batch door trials, not {kind} sessions"
        )));
    }
    if args.jobs == 0 {
        return Some(super::bad_input("--jobs: must be at least 1"));
    }
    let merged = if args.merge.is_empty() {
        if args.shard.is_some() {
            return Some(super::bad_input("--jobs and --shard: give one of them"));
        }
        if global.rerun != "off" {
            return Some(super::bad_input(
                "--jobs runs several processes, which cannot share one --rerun sink",
            ));
        }
        if !(1..=mantis_engine::MAX_TRIALS).contains(&args.trials) {
            return Some(super::bad_input(format!(
                "trials: must be in 1..={}, got {}",
                mantis_engine::MAX_TRIALS,
                args.trials
            )));
        }
        run_batch::run_jobs(
            args.jobs,
            args.seed,
            args.trials,
            &child_args(args),
            global.data_dir.as_ref(),
        )
        .map_err(|e| (e, false))
    } else {
        args.merge
            .iter()
            .map(|p| run_batch::read_door(p).map(|r| (p.display().to_string(), r)))
            .collect::<Result<Vec<_>, String>>()
            .and_then(run_batch::merge)
            .map_err(|e| (e, true))
    };
    Some(match merged {
        Ok(r) => print_report(&SessionReport::Door(r), &args.format),
        Err((e, true)) => super::bad_input(e),
        Err((e, false)) => super::failure(e),
    })
}

/// The `run` arguments a `--jobs` child repeats (its seeds, trials and format are its own).
fn child_args(args: &RunArgs) -> Vec<String> {
    let mut out = vec![
        args.kind.clone(),
        "--robot".into(),
        args.robot_for(SessionKind::Door),
        "--scene".into(),
        args.scene_for(SessionKind::Door),
    ];
    if let Some(o) = &args.object {
        out.extend(["--object".into(), o.clone()]);
    }
    for (flag, v) in [
        ("--handle-noise", args.handle_noise),
        ("--odometry-noise", args.odometry_noise),
        ("--odometry-noise-deg", args.odometry_noise_deg),
    ] {
        if let Some(v) = v {
            out.push(format!("{flag}={v}"));
        }
    }
    if args.no_priors {
        out.push("--no-priors".into());
    }
    out
}

pub fn run(global: &GlobalArgs, args: RunArgs) -> ExitCode {
    let kind = match headless_kind(&args.kind) {
        Ok(kind) => kind,
        Err(e) => return super::bad_input(e),
    };
    if let Some(code) = door_batch(global, &args, kind) {
        return code;
    }
    let (seed, trials) = match args.shard {
        Some(shard) if shard.n > args.trials => {
            return super::bad_input(format!(
                "--shard {}/{}: {} trials cannot be cut into {} slices",
                shard.k, shard.n, args.trials, shard.n
            ));
        }
        Some(shard) => shard.slice(args.seed, args.trials),
        None => (args.seed, args.trials),
    };
    let calibration = match calibration_options(kind, &args) {
        Ok(c) => c,
        Err(e) => return super::bad_input(e),
    };
    let teach = match teach_options(kind, &args) {
        Ok(t) => t,
        Err(e) => return super::bad_input(e),
    };
    let replay = match (kind, args.demo) {
        (SessionKind::Replay, Some(demo)) => Some(Box::new(ReplayOptions {
            demo,
            speed: args.speed,
            arm: args.arm.clone(),
        })),
        (SessionKind::Replay, None) => {
            return super::bad_input(
                "replay needs --demo ID (`mantis store demos` lists the stored demonstrations)",
            );
        }
        (_, None) if args.speed.is_none() => None,
        (other, _) => {
            return super::bad_input(format!(
                "--demo and --speed belong to replay sessions, not {other}"
            ));
        }
    };
    let sink_spec = match SinkSpec::from_str(&global.rerun) {
        Ok(s) => s,
        Err(e) => return super::bad_input(e),
    };
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => return super::failure(format!("cannot start the async runtime: {e}")),
    };
    let telemetry = match mantis_telemetry::open_sink(&sink_spec, mantis_engine::TELEMETRY_APP_ID) {
        Ok(t) => t,
        Err(e) => return super::failure(e),
    };
    let spec = SessionSpec {
        kind,
        robot: args.robot_for(kind),
        scene: args.scene_for(kind),
        object: args.object.clone().filter(|o| o != "all"),
        seed,
        trials,
        door: door_options(kind, &args),
        calibration,
        teach,
        replay,
    };
    let records = match global.records() {
        Ok(r) => r,
        Err(code) => return code,
    };
    let procedural = kind == SessionKind::Door && args.scene.as_deref() == Some(PROCEDURAL);
    if procedural
        && let Some(o) = spec
            .object
            .as_ref()
            .filter(|o| *o != mantis_backends::procedural::OBJECT)
    {
        return super::bad_input(format!(
            "--object {o}: a procedural scene has one object, `{}`",
            mantis_backends::procedural::OBJECT
        ));
    }
    let outcome = runtime.block_on(async {
        let engine = Engine::new(EngineConfig {
            telemetry: telemetry.clone(),
            max_sessions: 1,
            records: Some(records),
            ..EngineConfig::default()
        });
        engine.set_stream_label(sink_spec.to_string());
        if procedural {
            return procedural_doors(&engine, spec).await;
        }
        let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await? else {
            return Err(EngineError::InvalidArgument {
                field: "start_session".into(),
                reason: "the engine did not answer with a session".into(),
            });
        };
        if !args.sensors.is_empty() {
            let streamed = engine
                .execute(Action::StreamSensors {
                    session: info.id.clone(),
                    sensors: args.sensors.clone(),
                    rate_hz: args.sensor_rate_hz,
                })
                .await;
            if let Err(e) = streamed {
                // Bad sensor names are bad input: do not leave the session running.
                let _ = engine
                    .execute(Action::StopSession {
                        session: info.id.clone(),
                    })
                    .await;
                return Err(e);
            }
        }
        engine.wait_finished(&info.id).await
    });
    let flushed = telemetry.flush();
    let info = match outcome {
        Ok(info) => info,
        Err(e) if e.is_bad_input() => return super::bad_input(e),
        Err(e) => return super::failure(one_line(&e)),
    };
    if let Err(e) = flushed {
        eprintln!("mantis: telemetry: {e}");
    }
    // The session never waits for the viewer: say so when the stream is incomplete.
    let dropped = telemetry.dropped_events();
    if dropped > 0 {
        eprintln!(
            "mantis: telemetry: {dropped} events were dropped (the viewer or file could not keep up); the recording is incomplete"
        );
    }
    if info.status == SessionStatus::Failed {
        return super::failure(info.message.unwrap_or_else(|| "session failed".into()));
    }
    let Some(result) = info.result else {
        return super::failure(format!("session ended {} without a result", info.status));
    };
    print_report(&result, &args.format)
}

/// `--scene procedural`: every trial's seed generates its own mechanism.
const PROCEDURAL: &str = "procedural";

/// One door session per seed, each in the scene its seed generates (`procedural-<seed>`,
/// whose mechanism the trial's JSON describes), joined into one summary of the
/// `procedural` scene. Priors learned from the earlier mechanisms carry over through the
/// store, as between the objects of one scene.
async fn procedural_doors(
    engine: &Engine,
    spec: SessionSpec,
) -> Result<mantis_engine::SessionInfo, EngineError> {
    let mut reports = Vec::new();
    let mut last = None;
    for seed in spec.trial_seeds() {
        let one = SessionSpec {
            scene: format!("{PROCEDURAL}-{seed}"),
            object: None,
            seed,
            trials: 1,
            ..spec.clone()
        };
        let Outcome::Session(info) = engine.execute(Action::StartSession(one)).await? else {
            return Err(EngineError::InvalidArgument {
                field: "start_session".into(),
                reason: "the engine did not answer with a session".into(),
            });
        };
        let info = engine.wait_finished(&info.id).await?;
        match &info.result {
            Some(SessionReport::Door(r)) => {
                let mut r = r.clone();
                r.scene = PROCEDURAL.into();
                reports.push((format!("seed {seed}"), r));
            }
            _ => {
                return Err(EngineError::InvalidArgument {
                    field: "scene".into(),
                    reason: format!(
                        "the door session of {PROCEDURAL}-{seed} ended {} without a report: {}",
                        info.status,
                        info.message.clone().unwrap_or_default()
                    ),
                });
            }
        }
        last = Some(info);
    }
    let merged = run_batch::merge(reports).map_err(|reason| EngineError::InvalidArgument {
        field: "trials".into(),
        reason,
    })?;
    let mut info = last.ok_or_else(|| EngineError::InvalidArgument {
        field: "trials".into(),
        reason: "no trials".into(),
    })?;
    info.result = Some(SessionReport::Door(merged));
    Ok(info)
}

fn one_line(e: &EngineError) -> String {
    e.to_string().lines().collect::<Vec<_>>().join(" ")
}
