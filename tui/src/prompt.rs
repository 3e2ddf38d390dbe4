//! The `:` prompt: a small command language that reaches every engine action, so nothing
//! is out of reach for lack of a key.

use mantis_engine::{
    Action, CalibrationOptions, EpisodeCommand, Fault, Frame, ObstacleKind, ReplayOptions,
    ScheduledFault, SessionKind, SessionSpec, SimFailure, StartModel, TeachOptions,
};

/// Defaults the prompt fills in: the selected session and arm, the console's robot and
/// scene.
pub struct PromptContext<'a> {
    pub session: Option<&'a str>,
    pub arm: Option<&'a str>,
    pub frame: Frame,
    pub robot: &'a str,
    pub scene: &'a str,
}

/// What a prompt line asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum PromptCommand {
    Run(Action),
    Select(String),
    Help,
    Quit,
}

/// Parses one prompt line. Errors are one line naming what was wrong and what is valid.
pub fn parse(line: &str, ctx: &PromptContext<'_>) -> Result<PromptCommand, String> {
    let line = line.trim();
    let (verb, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
    let rest = rest.trim();
    let args: Vec<&str> = rest.split_whitespace().collect();
    let session = |i: usize| -> Result<String, String> {
        args.get(i)
            .map(|s| (*s).to_owned())
            .or_else(|| ctx.session.map(str::to_owned))
            .ok_or_else(|| "no session selected; give its id (e.g. s1)".to_owned())
    };
    let run = |a: Action| Ok(PromptCommand::Run(a));
    match verb {
        "" => Err("empty command; `help` lists the commands".into()),
        "help" | "?" => Ok(PromptCommand::Help),
        "quit" | "q" | "exit" => Ok(PromptCommand::Quit),
        "select" | "sel" => args
            .first()
            .map(|s| PromptCommand::Select((*s).to_owned()))
            .ok_or_else(|| "select needs a session id".into()),
        "robots" => run(Action::ListRobots),
        "scenes" => run(Action::ListScenes),
        "kinds" => run(Action::ListKinds),
        "objects" => run(Action::ListObjects {
            scene: args.first().copied().unwrap_or(ctx.scene).to_owned(),
        }),
        "start" => run(Action::StartSession(parse_spec(&args, ctx)?)),
        "pause" => run(Action::PauseSession {
            session: session(0)?,
        }),
        "resume" => run(Action::ResumeSession {
            session: session(0)?,
        }),
        "stop" => run(Action::StopSession {
            session: session(0)?,
        }),
        "sessions" => run(Action::ListSessions),
        "records" => match args.as_slice() {
            [] => run(Action::ListRecords { limit: Some(10) }),
            [n] => run(Action::ListRecords {
                limit: Some(
                    n.parse()
                        .map_err(|_| format!("records: '{n}' is not a count"))?,
                ),
            }),
            _ => Err("records [COUNT]".into()),
        },
        "record" => match args.as_slice() {
            [id] => run(Action::GetRecord {
                record: id
                    .parse()
                    .map_err(|_| format!("record: '{id}' is not a store id"))?,
            }),
            _ => Err("record ID (the store id of a session: `records` lists them)".into()),
        },
        // `demos [TASK]`, `demos delete ID...|task=T`, `demos trim ID... [threshold=M_S] [dry]`
        "demos" | "demo" => parse_demos(&args),
        // `replay ID [ROBOT] [speed=X] [arm=A]`
        "replay" => {
            let mut spec_args = vec!["replay"];
            let (demo, rest) = args
                .split_first()
                .ok_or("replay ID [ROBOT] [speed=X] [arm=A] (ids: `demos`)")?;
            let demo_opt = format!("demo={demo}");
            spec_args.extend(rest.iter().copied());
            spec_args.push(&demo_opt);
            run(Action::StartSession(parse_spec(&spec_args, ctx)?))
        }
        "session" | "info" => run(Action::GetSession {
            session: session(0)?,
        }),
        "state" => run(Action::GetState {
            session: session(0)?,
        }),
        "models" => run(Action::GetModels {
            session: session(0)?,
        }),
        // `obstacle box|u_shape|none [X Y Z] [ID]`
        "obstacle" => {
            let usage = "obstacle box|u_shape|none [X Y Z] [ID]";
            let obstacle = args
                .first()
                .ok_or(usage)?
                .parse::<ObstacleKind>()
                .map_err(|e| format!("obstacle: {e}"))?;
            let (at_m, id_at) = match args.get(1..4) {
                Some([x, y, z]) => (Some([number("x", x)?, number("y", y)?, number("z", z)?]), 4),
                _ => (None, 1),
            };
            run(Action::PlaceObstacle {
                session: session(id_at)?,
                obstacle,
                at_m,
            })
        }
        // `episode start|end|rerecord|discard [ID]`
        "episode" => {
            let usage = "episode start|end|rerecord|discard [ID]";
            let command = match args.first().copied() {
                Some("start") => EpisodeCommand::Start,
                Some("end") => EpisodeCommand::End,
                Some("rerecord" | "re-record") => EpisodeCommand::Rerecord,
                Some("discard") => EpisodeCommand::Discard,
                _ => return Err(usage.into()),
            };
            run(Action::Episode {
                session: session(1)?,
                command,
            })
        }
        "clear" | "clear_faults" => run(Action::ClearFaults {
            session: session(0)?,
        }),
        "estop" => run(Action::EmergencyStop {
            session: all_or_one(args.first().copied()),
        }),
        "release" => run(Action::ReleaseStop {
            session: all_or_one(args.first().copied()),
        }),
        "stream" => match args.as_slice() {
            [target] => run(Action::SetStream {
                target: (*target).to_owned(),
            }),
            _ => Err("stream needs one target: off, spawn, connect[=URL] or save=FILE.rrd".into()),
        },
        // `sensors NAME[:KIND]... [@HZ]`, `sensors off`
        "sensors" => {
            let mut rate_hz = 5.0;
            let mut sensors = Vec::new();
            for a in &args {
                if let Some(hz) = a.strip_prefix('@') {
                    rate_hz = hz
                        .parse()
                        .map_err(|_| format!("sensors: '@{hz}' is not a rate in Hz"))?;
                } else if *a != "off" {
                    sensors.push((*a).to_owned());
                }
            }
            if sensors.is_empty() && !args.contains(&"off") {
                return Err("sensors NAME[:KIND]... [@HZ], or sensors off".into());
            }
            run(Action::StreamSensors {
                session: ctx
                    .session
                    .ok_or("no session selected; `select ID` first")?
                    .to_owned(),
                sensors,
                rate_hz,
            })
        }
        "fault" => Ok(PromptCommand::Run(Action::InjectFault {
            session: ctx
                .session
                .ok_or("no session selected; `select ID` first")?
                .to_owned(),
            fault: parse_fault(&args)?,
        })),
        "gripper" => {
            let (arm, opening) = match args.as_slice() {
                [opening] => (arm_or_err(ctx)?, *opening),
                [arm, opening] => ((*arm).to_owned(), *opening),
                _ => return Err("gripper [ARM] OPENING_M".into()),
            };
            run(Action::SetGripper {
                session: session(usize::MAX)?,
                arm,
                opening_m: number("opening_m", opening)?,
            })
        }
        "base" => {
            let nums = args
                .iter()
                .map(|a| number("base velocity", a))
                .collect::<Result<Vec<_>, _>>()?;
            let (v, duration_s) = match nums.as_slice() {
                [vx, vy, wz] => ([*vx, *vy, *wz], 1.0),
                [vx, vy, wz, d] => ([*vx, *vy, *wz], *d),
                _ => return Err("base VX_M_S VY_M_S WZ_RAD_S [DURATION_S]".into()),
            };
            run(Action::DriveBase {
                session: session(usize::MAX)?,
                vx_m_s: v[0],
                vy_m_s: v[1],
                wz_rad_s: v[2],
                duration_s,
            })
        }
        "jog" => parse_jog(&args, ctx, session(usize::MAX)?).map(PromptCommand::Run),
        "action" => serde_json::from_str::<Action>(rest)
            .map(PromptCommand::Run)
            .map_err(|e| format!("action JSON: {e}")),
        other => Err(format!(
            "unknown command '{other}' (valid: start, pause, resume, stop, select, sessions, episode, obstacle, \
             session, state, models, robots, scenes, kinds, objects, jog, gripper, base, estop, \
             release, fault, clear, stream, sensors, records, record, demos, replay, action, help, quit)"
        )),
    }
}

fn all_or_one(arg: Option<&str>) -> Option<String> {
    match arg {
        None | Some("all") => None,
        Some(id) => Some(id.to_owned()),
    }
}

fn arm_or_err(ctx: &PromptContext<'_>) -> Result<String, String> {
    ctx.arm
        .map(str::to_owned)
        .ok_or_else(|| "the selected session has no arm; name one".to_owned())
}

fn number(what: &str, s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{what}: '{s}' is not a number"))
}

fn parse_spec(args: &[&str], ctx: &PromptContext<'_>) -> Result<SessionSpec, String> {
    let (options, positional): (Vec<&str>, Vec<&str>) = args.iter().partition(|a| a.contains('='));
    let mut pos = positional.into_iter();
    let kind = pos
        .next()
        .ok_or("start KIND [ROBOT] [SCENE] [OBJECT] [seed=N] [trials=N]")?
        .parse::<SessionKind>()
        .map_err(|e| format!("start: {e}"))?;
    // Teaching happens in its own scene, whatever the console's.
    let scene = match kind {
        SessionKind::Teach | SessionKind::Record | SessionKind::Replay => kind.default_scene(),
        _ => ctx.scene,
    };
    let mut spec = SessionSpec::new(kind, ctx.robot, scene);
    if let Some(r) = pos.next() {
        r.clone_into(&mut spec.robot);
    }
    if let Some(s) = pos.next() {
        s.clone_into(&mut spec.scene);
    }
    if let Some(o) = pos.next() {
        spec.object = Some(o.to_owned());
    }
    if let Some(extra) = pos.next() {
        return Err(format!("start: unexpected '{extra}'"));
    }
    for a in options {
        match a.split_once('=') {
            Some(("seed", v)) => {
                spec.seed = v
                    .parse()
                    .map_err(|_| format!("seed: '{v}' is not an integer"))?;
            }
            Some(("trials", v)) => {
                spec.trials = v
                    .parse()
                    .map_err(|_| format!("trials: '{v}' is not an integer"))?;
            }
            Some(("object", v)) => spec.object = Some(v.to_owned()),
            Some(("robot", v)) => v.clone_into(&mut spec.robot),
            Some(("scene", v)) => v.clone_into(&mut spec.scene),
            Some((k, v))
                if matches!(kind, SessionKind::Teach | SessionKind::Record)
                    && TEACH_OPTIONS.contains(&k) =>
            {
                teach_option(spec.teach.get_or_insert_with(Default::default), k, v)?;
            }
            Some((k, v)) if kind == SessionKind::Replay && REPLAY_OPTIONS.contains(&k) => {
                replay_option(&mut spec.replay, k, v)?;
            }
            Some((k, v)) if CALIBRATION_OPTIONS.contains(&k) => {
                calibration_option(spec.calibration.get_or_insert_with(Default::default), k, v)?;
            }
            Some((k, _)) => {
                return Err(format!(
                    "start: unknown option '{k}' (valid: seed, trials, object, robot, scene, {}; teach and record: {}; replay: {})",
                    CALIBRATION_OPTIONS.join(", "),
                    TEACH_OPTIONS.join(", "),
                    REPLAY_OPTIONS.join(", ")
                ));
            }
            None => {}
        }
    }
    Ok(spec)
}

/// What `start replay … KEY=VALUE` (and `replay ID …`) sets.
const REPLAY_OPTIONS: &[&str] = &["demo", "speed", "arm"];

fn replay_option(r: &mut Option<Box<ReplayOptions>>, key: &str, v: &str) -> Result<(), String> {
    let r = r.get_or_insert_with(|| {
        Box::new(ReplayOptions {
            demo: 0,
            speed: None,
            arm: None,
        })
    });
    match key {
        "demo" => {
            r.demo = v.parse().map_err(|_| {
                format!("demo: '{v}' is not a demonstration id (`demos` lists them)")
            })?;
        }
        "speed" => r.speed = Some(number("speed", v)?),
        "arm" => r.arm = Some(v.to_owned()),
        _ => return Err(format!("start: unknown replay option '{key}'")),
    }
    Ok(())
}

/// `demos [TASK]`, `demos delete ID...|task=T`, `demos trim ID... [threshold=M_S] [dry]`.
fn parse_demos(args: &[&str]) -> Result<PromptCommand, String> {
    let ids = |words: &[&str]| -> Result<Vec<i64>, String> {
        words
            .iter()
            .map(|w| {
                w.parse::<i64>()
                    .map_err(|_| format!("demos: '{w}' is not a demonstration id"))
            })
            .collect()
    };
    let run = |a: Action| Ok(PromptCommand::Run(a));
    match args {
        [] => run(Action::ListDemonstrations { task: None }),
        ["delete", rest @ ..] => {
            let (tasks, words): (Vec<&str>, Vec<&str>) =
                rest.iter().partition(|w| w.starts_with("task="));
            let task = match tasks.as_slice() {
                [] => None,
                [t] => Some(t.trim_start_matches("task=").to_owned()),
                _ => return Err("demos delete: one task= at most".into()),
            };
            // Asked first: the engine answers what would go, the console asks y/N.
            run(Action::DeleteDemonstrations {
                ids: ids(&words)?,
                task,
                confirm: false,
            })
        }
        ["trim", rest @ ..] => {
            let mut speed = None;
            let mut dry_run = false;
            let mut words = Vec::new();
            for w in rest {
                if let Some(v) = w.strip_prefix("threshold=") {
                    speed = Some(number("threshold", v)?);
                } else if *w == "dry" || *w == "dry_run" {
                    dry_run = true;
                } else {
                    words.push(*w);
                }
            }
            if words.is_empty() {
                return Err("demos trim ID... [threshold=M_S] [dry]".into());
            }
            run(Action::TrimDemonstrations {
                ids: ids(&words)?,
                speed_threshold_m_s: speed,
                dry_run,
            })
        }
        [task] => run(Action::ListDemonstrations {
            task: Some((*task).to_owned()),
        }),
        _ => Err(
            "demos [TASK] | demos delete ID...|task=T | demos trim ID... [threshold=M_S] [dry]"
                .into(),
        ),
    }
}

/// What `start calibration … KEY=VALUE` sets (`fault=` repeats; `occlude=3,5`).
const CALIBRATION_OPTIONS: &[&str] = &[
    "arm",
    "samples",
    "noise_pos",
    "noise_orient",
    "outliers",
    "occlude",
    "fault",
    "start",
];

/// What `start teach|record … KEY=VALUE` sets.
const TEACH_OPTIONS: &[&str] = &[
    "task",
    "demos",
    "source",
    "planner",
    "obstacle",
    "swap_tables",
    "board_scale",
    "joint_constraints",
    "arm",
];

fn teach_option(t: &mut TeachOptions, key: &str, v: &str) -> Result<(), String> {
    let flag = |v: &str| -> Result<bool, String> {
        match v {
            "true" | "yes" | "1" | "on" => Ok(true),
            "false" | "no" | "0" | "off" => Ok(false),
            _ => Err(format!("{key}: '{v}' is not yes or no")),
        }
    };
    match key {
        "task" => t.task = v.parse().map_err(|e| format!("task: {e}"))?,
        "demos" => {
            t.demos = v
                .parse()
                .map_err(|_| format!("demos: '{v}' is not an integer"))?;
        }
        "source" => t.source = v.parse()?,
        "planner" => t.planner = v.parse()?,
        "obstacle" => t.obstacle = v.parse()?,
        "swap_tables" => t.swap_tables = flag(v)?,
        "board_scale" => {
            t.board_scale = v
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("board_scale: '{v}' is not a number"))?;
        }
        "joint_constraints" => t.joint_constraints = flag(v)?,
        "arm" => t.arm = Some(v.to_owned()),
        _ => return Err(format!("start: unknown teach option '{key}'")),
    }
    Ok(())
}

fn calibration_option(c: &mut CalibrationOptions, key: &str, v: &str) -> Result<(), String> {
    let float = |v: &str| -> Result<f64, String> {
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("{key}: '{v}' is not a number"))
    };
    match key {
        "arm" => c.arm = Some(v.to_owned()),
        "samples" => {
            c.samples = v
                .parse()
                .map_err(|_| format!("samples: '{v}' is not an integer"))?;
        }
        "noise_pos" => c.noise_pos_m = float(v)?,
        "noise_orient" => c.noise_orient_deg = float(v)?,
        "outliers" => c.outliers = float(v)?,
        "occlude" => c.occlude.extend(v.split(',').map(str::to_owned)),
        "fault" => c.faults.push(v.parse::<ScheduledFault>()?),
        "start" => c.start = v.parse::<StartModel>()?,
        _ => return Err(format!("start: unknown calibration option '{key}'")),
    }
    Ok(())
}

fn parse_fault(args: &[&str]) -> Result<Fault, String> {
    let usage = "fault block_joint JOINT | bend_link JOINT ANGLE_RAD | swap_tool ARM LENGTH_M \
                 | sim python_exception|nan_state|thread_death";
    match args {
        ["block_joint", joint] => Ok(Fault::BlockJoint {
            joint: (*joint).to_owned(),
        }),
        ["bend_link", joint, angle] => Ok(Fault::BendLink {
            joint: (*joint).to_owned(),
            angle_rad: number("angle_rad", angle)?,
        }),
        ["swap_tool", arm, length] => Ok(Fault::SwapTool {
            arm: (*arm).to_owned(),
            length_m: number("length_m", length)?,
        }),
        ["sim", how] => {
            let failure = match *how {
                "python_exception" => SimFailure::PythonException,
                "nan_state" => SimFailure::NanState,
                "thread_death" => SimFailure::ThreadDeath,
                other => {
                    return Err(format!(
                        "sim failure '{other}' (valid: python_exception, nan_state, thread_death)"
                    ));
                }
            };
            Ok(Fault::SimulationFailure { failure })
        }
        _ => Err(usage.into()),
    }
}

fn parse_frame(s: &str) -> Result<Frame, String> {
    match s {
        "world" => Ok(Frame::World),
        "base" => Ok(Frame::Base),
        "tool" => Ok(Frame::Tool),
        other => Err(format!("frame '{other}' (valid: world, base, tool)")),
    }
}

fn parse_jog(args: &[&str], ctx: &PromptContext<'_>, session: String) -> Result<Action, String> {
    let mut arm = ctx.arm.map(str::to_owned);
    let mut frame = ctx.frame;
    let mut linear = [0.0; 3];
    let mut angular = [0.0; 3];
    let mut duration_s = 0.5;
    for a in args {
        let (k, v) = a.split_once('=').ok_or_else(|| {
            format!("jog: '{a}' is not key=value (keys: arm, frame, x, y, z, rx, ry, rz, dur)")
        })?;
        match k {
            "arm" => arm = Some(v.to_owned()),
            "frame" => frame = parse_frame(v)?,
            "x" => linear[0] = number(k, v)?,
            "y" => linear[1] = number(k, v)?,
            "z" => linear[2] = number(k, v)?,
            "rx" => angular[0] = number(k, v)?,
            "ry" => angular[1] = number(k, v)?,
            "rz" => angular[2] = number(k, v)?,
            "dur" | "duration" => duration_s = number(k, v)?,
            other => {
                return Err(format!(
                    "jog: unknown key '{other}' (keys: arm, frame, x, y, z, rx, ry, rz, dur)"
                ));
            }
        }
    }
    Ok(Action::JogEndEffector {
        session,
        arm: arm.ok_or("jog: no arm selected; give arm=NAME")?,
        frame,
        linear_m_s: linear,
        angular_rad_s: angular,
        duration_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ctx() -> PromptContext<'static> {
        PromptContext {
            session: Some("s1"),
            arm: Some("r_arm"),
            frame: Frame::Base,
            robot: "pr2",
            scene: "kitchen",
        }
    }

    fn action(line: &str) -> Action {
        match parse(line, &ctx()).unwrap() {
            PromptCommand::Run(a) => a,
            other => panic!("{line}: {other:?}"),
        }
    }

    #[test]
    fn the_documented_examples_parse() {
        let Action::StartSession(spec) = action("start reach cody kitchen") else {
            panic!()
        };
        assert_eq!(
            (spec.kind, spec.robot.as_str(), spec.scene.as_str()),
            (SessionKind::Reach, "cody", "kitchen")
        );
        assert_eq!(
            action("fault block_joint r_elbow_flex_joint"),
            Action::InjectFault {
                session: "s1".into(),
                fault: Fault::BlockJoint {
                    joint: "r_elbow_flex_joint".into()
                }
            }
        );
        assert_eq!(
            action("sensors head_camera r_gripper_l_finger_tactile:tactile @10"),
            Action::StreamSensors {
                session: "s1".into(),
                sensors: vec![
                    "head_camera".into(),
                    "r_gripper_l_finger_tactile:tactile".into()
                ],
                rate_hz: 10.0
            }
        );
        assert_eq!(
            action("sensors off"),
            Action::StreamSensors {
                session: "s1".into(),
                sensors: vec![],
                rate_hz: 5.0
            }
        );
        assert_eq!(
            action("stream save=run.rrd"),
            Action::SetStream {
                target: "save=run.rrd".into()
            }
        );
    }

    #[test]
    fn defaults_come_from_the_context_and_options_override_them() {
        let Action::StartSession(spec) = action("start reach object=drawer seed=7 trials=3") else {
            panic!()
        };
        assert_eq!(spec.robot, "pr2");
        assert_eq!(spec.object.as_deref(), Some("drawer"));
        assert_eq!((spec.seed, spec.trials), (7, 3));
        assert_eq!(
            action("pause"),
            Action::PauseSession {
                session: "s1".into()
            }
        );
        assert_eq!(
            action("stop s4"),
            Action::StopSession {
                session: "s4".into()
            }
        );
        assert_eq!(action("estop"), Action::EmergencyStop { session: None });
        assert_eq!(
            action("release s2"),
            Action::ReleaseStop {
                session: Some("s2".into())
            }
        );
        let Action::JogEndEffector {
            frame,
            linear_m_s,
            duration_s,
            arm,
            ..
        } = action("jog z=0.1 dur=2")
        else {
            panic!()
        };
        assert_eq!(
            (frame, linear_m_s, duration_s, arm.as_str()),
            (Frame::Base, [0.0, 0.0, 0.1], 2.0, "r_arm")
        );
    }

    #[test]
    fn bad_lines_say_what_is_valid() {
        let err = parse("fly away", &ctx()).unwrap_err();
        assert!(err.contains("start") && err.contains("jog"), "{err}");
        let err = parse("start fly", &ctx()).unwrap_err();
        assert!(err.contains("valid: teleop, reach"), "{err}");
        let err = parse("jog frame=moon", &ctx()).unwrap_err();
        assert!(err.contains("world, base, tool"), "{err}");
        let err = parse("base 1 x 0", &ctx()).unwrap_err();
        assert!(err.contains("not a number"), "{err}");
        let no_session = PromptContext {
            session: None,
            ..ctx()
        };
        assert!(
            parse("pause", &no_session)
                .unwrap_err()
                .contains("no session")
        );
    }

    #[test]
    fn demonstrations_are_listed_deleted_trimmed_and_replayed() {
        assert_eq!(
            action("demos wipe"),
            Action::ListDemonstrations {
                task: Some("wipe".into())
            }
        );
        assert_eq!(
            action("demos delete 5 3"),
            Action::DeleteDemonstrations {
                ids: vec![5, 3],
                task: None,
                confirm: false
            }
        );
        assert_eq!(
            action("demos delete task=wipe"),
            Action::DeleteDemonstrations {
                ids: vec![],
                task: Some("wipe".into()),
                confirm: false
            }
        );
        assert_eq!(
            action("demos trim 4 threshold=0.02 dry"),
            Action::TrimDemonstrations {
                ids: vec![4],
                speed_threshold_m_s: Some(0.02),
                dry_run: true
            }
        );
        let Action::StartSession(spec) = action("replay 7 zora speed=0.5") else {
            panic!()
        };
        assert_eq!(
            (spec.kind, spec.robot.as_str(), spec.scene.as_str()),
            (SessionKind::Replay, "zora", "workshop")
        );
        let r = spec.replay.unwrap();
        assert_eq!((r.demo, r.speed), (7, Some(0.5)));
        for bad in ["demos delete three", "demos trim", "replay", "replay x"] {
            let e = parse(bad, &ctx()).unwrap_err();
            assert!(!e.is_empty(), "{bad}");
        }
    }

    #[test]
    fn raw_action_json_reaches_anything() {
        assert_eq!(
            action(r#"action {"action":"list_kinds"}"#),
            Action::ListKinds
        );
        assert!(parse(r#"action {"action":"fly"}"#, &ctx()).is_err());
    }
}
