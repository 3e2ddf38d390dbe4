//! The console's screens rendered into a `TestBackend` and compared with committed
//! snapshots (insta). The engine snapshot is built by hand, so every number is fixed and
//! the layout is what is under test; `live.rs` renders a real engine's session.

use std::f64::consts::FRAC_1_SQRT_2;
use std::sync::Arc;

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use mantis_backends::api::{
    BaseKind, BasePose, EndEffectorInfo, JointInfo, JointKind, ObjectInfo, ObjectState, Pose,
    SensorInfo, SensorKind,
};
use mantis_engine::{
    Approach, ArticulationModel, BodySchemaModel, CalibrationReport, CalibrationTrial, DoorReport,
    DoorTrial, EngineSnapshot, Models, ObjectModel, ReachObject, ReachReport, ReachTrial,
    RobotDescription, RobotState, SchemaEdge, SensorReading, SensorStreams, SessionInfo,
    SessionKind, SessionReport, SessionSpec, SessionStatus, SessionView, Structure,
};
use mantis_tui::{App, ServeStatus, ui};
use ratatui::Terminal;
use ratatui::backend::TestBackend;

fn joint(name: &str, group: &str, limits: Option<[f64; 2]>) -> JointInfo {
    JointInfo {
        name: name.into(),
        kind: JointKind::Revolute,
        group: group.into(),
        limits,
        max_velocity: Some(1.0),
        max_effort: Some(10.0),
    }
}

fn description() -> RobotDescription {
    let arm = [
        ("r_shoulder_pan_joint", Some([-2.28, 0.71])),
        ("r_shoulder_lift_joint", Some([-0.52, 1.39])),
        ("r_upper_arm_roll_joint", Some([-3.9, 0.8])),
        ("r_elbow_flex_joint", Some([-2.32, 0.0])),
        ("r_forearm_roll_joint", None),
        ("r_wrist_flex_joint", Some([-2.18, 0.0])),
        ("r_wrist_roll_joint", None),
    ];
    let mut joints: Vec<JointInfo> = arm.iter().map(|(n, l)| joint(n, "r_arm", *l)).collect();
    joints.push(JointInfo {
        kind: JointKind::Prismatic,
        ..joint("r_gripper_joint", "r_gripper", Some([0.0, 0.09]))
    });
    joints.push(JointInfo {
        kind: JointKind::Prismatic,
        ..joint("torso_lift_joint", "torso", Some([0.0, 0.33]))
    });
    RobotDescription {
        robot: "pr2".into(),
        scene: "kitchen".into(),
        base: BaseKind::Holonomic,
        end_effectors: vec![
            EndEffectorInfo {
                arm: "r_arm".into(),
                tool: "gripper".into(),
                chain_joints: arm.iter().map(|(n, _)| (*n).to_owned()).collect(),
                ready_q: vec![],
            },
            EndEffectorInfo {
                arm: "l_arm".into(),
                tool: "gripper".into(),
                chain_joints: vec![],
                ready_q: vec![],
            },
        ],
        joints,
        links: vec!["base_link".into(), "torso_lift_link".into()],
        sensors: vec![
            SensorInfo {
                name: "head_camera".into(),
                kind: SensorKind::RgbCamera,
                shape: vec![480, 640, 3],
                units: "u8 rgb".into(),
            },
            SensorInfo {
                name: "r_gripper_accel".into(),
                kind: SensorKind::Accelerometer,
                shape: vec![3],
                units: "m/s^2".into(),
            },
        ],
        objects: vec![ObjectInfo {
            name: "drawer".into(),
            kind: JointKind::Prismatic,
            limits: [0.0, 0.4],
            world_from_handle: Pose::IDENTITY,
            axis_world: [-1.0, 0.0, 0.0],
            anchor_world_m: [1.79, 1.0, 0.72],
        }],
        geoms: vec![],
        markers: vec![],
        timestep_s: 0.002,
    }
}

fn state() -> RobotState {
    RobotState {
        sim_time_s: 12.5,
        q: vec![-0.5, 0.3, -1.0, -1.2, 0.4, -0.1, 2.0, 0.045, 0.1],
        qd: vec![0.0; 9],
        effort: vec![0.0; 9],
        base: BasePose {
            x_m: 0.25,
            y_m: -0.5,
            yaw_rad: 0.1,
        },
        world_from_links: vec![],
        world_from_bodies: vec![],
        world_from_ee: vec![(
            "r_arm".into(),
            Pose {
                position_m: [0.6, -0.2, 0.9],
                orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
            },
        )],
        objects: vec![ObjectState {
            name: "drawer".into(),
            q: 0.12,
            world_from_handle: Pose::IDENTITY,
        }],
    }
}

fn info(id: &str, kind: SessionKind, status: SessionStatus, progress: f64) -> SessionInfo {
    SessionInfo {
        record: None,
        id: id.into(),
        spec: SessionSpec::new(kind, "pr2", "kitchen"),
        status,
        progress,
        message: None,
        estopped: false,
        result: None,
        started_at_sim_s: 0.0,
        sim_time_s: 12.5,
        wall_elapsed_s: 13.0,
    }
}

fn reached(object: &str, distance_m: f64, outward: [f64; 2]) -> ReachObject {
    ReachObject {
        object: object.into(),
        reached: distance_m <= 0.02,
        distance_m,
        arm: Some("r_arm".into()),
        approach: Some(Approach::Pose),
        base: Some(BasePose::default()),
        ik_pos_error_m: Some(2.5e-4),
        outward: Some(outward),
        note: (distance_m > 0.02).then(|| {
            "IK solved; the tool stopped 0.031 m from the handle site (in contact with the \
             handle or the scene)"
                .into()
        }),
    }
}

/// A finished reach over three handles, one missed.
fn reach_report() -> SessionReport {
    let objects = vec![
        reached(
            "drawer",
            0.004_2,
            [-0.999_998_963_139_966_8, -0.001_440_041_315_848_546],
        ),
        reached("cabinet_door_right", 0.011_9, [0.0, -1.0]),
        reached("fridge_door", 0.031, [-FRAC_1_SQRT_2, FRAC_1_SQRT_2]),
    ];
    SessionReport::Reach(ReachReport::from_trials(
        "pr2",
        "kitchen",
        vec![ReachTrial {
            seed: 0,
            reached_count: 2,
            objects,
        }],
    ))
}

fn snapshot(estopped: bool) -> EngineSnapshot {
    let mut teleop = info("s1", SessionKind::Teleop, SessionStatus::Running, 0.0);
    teleop.estopped = estopped;
    let mut reach = info("s2", SessionKind::Reach, SessionStatus::Completed, 1.0);
    reach.message = Some("done".into());
    reach.result = Some(reach_report());
    let d = Arc::new(description());
    EngineSnapshot {
        sessions: vec![
            SessionView {
                info: teleop,
                state: Some(Arc::new(state())),
                description: Some(d.clone()),
                log: vec![],
                sensors: vec![
                    SensorReading {
                        name: "r_wrist_ft".into(),
                        kind: SensorKind::ForceTorque,
                        sim_time_s: 1.0,
                        values: vec![0.5, -1.25, 9.81, 0.01, 0.0, -0.02],
                    },
                    SensorReading {
                        name: "r_gripper_l_finger_tactile".into(),
                        kind: SensorKind::Tactile,
                        sim_time_s: 1.0,
                        values: vec![2.5, 0.75, 4.0],
                    },
                ],
                streams: SensorStreams {
                    sensors: vec!["head_camera:rgb_camera".into()],
                    rate_hz: 5.0,
                },
            },
            SessionView {
                info: reach,
                state: Some(Arc::new(state())),
                description: Some(d),
                log: vec![],
                sensors: vec![],
                streams: SensorStreams::default(),
            },
        ],
        stream: "off".into(),
        log: vec![],
    }
}

fn app(snap: &EngineSnapshot) -> App {
    let mut app = App::new("pr2", "kitchen");
    app.serve = ServeStatus::Listening("127.0.0.1:7878".into());
    app.redraw_hz = 25.0;
    app.sync(snap);
    app.selected = Some("s1".into());
    app.sync(snap);
    app.push_log("teleop s1 on pr2: running");
    app.push_log("[s2] reach drawer: 0.004 m");
    app
}

fn render(app: &App, snap: &EngineSnapshot) -> String {
    let mut terminal = Terminal::new(TestBackend::new(120, 36)).unwrap();
    terminal.draw(|f| ui::draw(f, app, snap)).unwrap();
    let buf = terminal.backend().buffer().clone();
    let mut out = String::new();
    for y in 0..buf.area.height {
        let row: String = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
        out.push_str(row.trim_end());
        out.push('\n');
    }
    out
}

fn key(c: char) -> KeyEvent {
    KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE)
}

#[test]
fn main_screen() {
    let snap = snapshot(false);
    let app = app(&snap);
    let screen = render(&app, &snap);
    assert!(screen.contains("r_elbow_flex_joint"), "{screen}");
    assert!(!screen.contains("E-STOP"));
    insta::assert_snapshot!("main", screen);
}

#[test]
fn estop_banner_after_space() {
    let snap = snapshot(true);
    let mut app = app(&snap);
    let effects = app.handle_key(&key(' '));
    assert_eq!(
        effects,
        vec![mantis_tui::Effect::Execute(
            mantis_engine::Action::EmergencyStop { session: None }
        )]
    );
    let screen = render(&app, &snap);
    assert!(screen.contains("E-STOP"), "{screen}");
    insta::assert_snapshot!("estop", screen);
}

#[test]
fn help_overlay_lists_every_key() {
    let snap = snapshot(false);
    let mut app = app(&snap);
    app.handle_key(&key('?'));
    let screen = render(&app, &snap);
    for b in mantis_tui::keymap::BINDINGS
        .iter()
        .filter(|b| !b.label.is_empty())
    {
        assert!(screen.contains(b.help), "help lacks '{}'\n{screen}", b.help);
    }
    insta::assert_snapshot!("help", screen);
}

#[test]
fn prompt_and_release_confirmation() {
    let snap = snapshot(true);
    let mut app = app(&snap);
    app.handle_key(&key(':'));
    for c in "start reach cody".chars() {
        app.handle_key(&key(c));
    }
    insta::assert_snapshot!("prompt", render(&app, &snap));
    app.handle_key(&KeyEvent::new(KeyCode::Esc, KeyModifiers::NONE));
    app.handle_key(&key('x'));
    let screen = render(&app, &snap);
    assert!(screen.contains("Release the emergency stop?"), "{screen}");
    insta::assert_snapshot!("confirm_release", screen);
}

/// The results pane of a reach session at the smallest screen: an aligned table in
/// millimetres and degrees, never the report's raw JSON.
#[test]
fn reach_results_are_a_table_at_80_by_24() {
    let snap = snapshot(false);
    let mut app = app(&snap);
    app.selected = Some("s2".into());
    app.sync(&snap);
    let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
    terminal.draw(|f| ui::draw(f, &app, &snap)).unwrap();
    let buf = terminal.backend().buffer().clone();
    let screen: String = (0..buf.area.height)
        .map(|y| {
            let row: String = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
            row.trim_end().to_owned() + "\n"
        })
        .collect();
    assert!(screen.contains("2/3 handles reached"), "{screen}");
    assert!(screen.contains("distance_mm"), "{screen}");
    assert!(
        !screen.contains("0.9999") && !screen.contains("outward=["),
        "{screen}"
    );
    insta::assert_snapshot!("reach_results_80x24", screen);
}

/// Each kind's pane, at the width of the results pane in an 80-column terminal.
#[test]
fn each_kind_has_its_pane() {
    let snap = snapshot(false);
    let text = |view: &SessionView, width: usize| -> Vec<String> {
        mantis_tui::panes::lines(view, None, width)
            .iter()
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .collect()
    };
    let teleop = text(&snap.sessions[0], 31);
    assert!(
        teleop.iter().any(|l| l.contains("runs until stopped")),
        "{teleop:?}"
    );
    let reach = text(&snap.sessions[1], 31);
    assert_eq!(reach[0], "2/3 handles reached by pr2 in…");
    assert_eq!(reach[1], "object              distance_mm");
    assert_eq!(reach[2], "drawer                      4.2");
    assert!(reach.iter().all(|l| l.chars().count() <= 31), "{reach:?}");
    let wide = text(&snap.sessions[1], 100);
    let row = wide.iter().find(|l| l.starts_with("fridge_door")).unwrap();
    let cells: Vec<&str> = row.split_whitespace().take(6).collect();
    assert_eq!(cells, ["fridge_door", "31.0", "no", "r_arm", "pose", "135"]);
}

/// The door pane follows the live model while the session pulls, then shows the trials
/// with the units people read (degrees, centimetres).
#[test]
fn the_door_pane_shows_the_live_model_then_the_trials() {
    let text = |view: &SessionView, models: Option<&Models>, width: usize| -> Vec<String> {
        mantis_tui::panes::lines(view, models, width)
            .iter()
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .collect()
    };
    let mut running = info("s3", SessionKind::Door, SessionStatus::Running, 0.25);
    running.message = Some("opening drawer (seed 0)".into());
    let mut view = SessionView {
        info: running,
        state: None,
        description: None,
        log: vec![],
        sensors: vec![],
        streams: SensorStreams::default(),
    };
    let fit: serde_json::Value = serde_json::from_str(
        r#"{"selected": "prismatic", "candidates": [{"model": "prismatic", "bic": -120.4},
            {"model": "revolute", "bic": -109.6}]}"#,
    )
    .unwrap();
    let models = Models {
        session: "s3".into(),
        kind: SessionKind::Door,
        robot: "cody".into(),
        objects: vec![ObjectModel::Articulation(ArticulationModel {
            object: "drawer".into(),
            phase: "pulling".into(),
            fit: Some(fit),
            driving_model: Some("prismatic".into()),
            used_prior: false,
            opening_estimate: Some(0.12),
            samples: 14,
            force_n: 6.5,
        })],
    };
    let live = text(&view, Some(&models), 100);
    assert_eq!(live[0], "door running 25 %: opening drawer (seed 0)");
    let row = live.iter().find(|l| l.starts_with("drawer")).unwrap();
    let cells: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(
        cells,
        [
            "drawer",
            "pulling",
            "prismatic",
            "0.12",
            "14",
            "6.5",
            "prismatic",
            "-120,",
            "revolute",
            "-110"
        ]
    );
    view.info.status = SessionStatus::Completed;
    view.info.result = Some(SessionReport::Door(DoorReport::new(
        "cody",
        "kitchen",
        vec![DoorTrial {
            object: "cabinet_door_left".into(),
            success: true,
            opened: 1.12,
            opened_unit: "rad".into(),
            opened_fraction: 0.56,
            model: Some("revolute".into()),
            radius_error_m: Some(0.0097),
            axis_error_deg: Some(7.7),
            model_error_m: Some(0.0027),
            duration_s: 24.0,
            arm: Some("r_arm".into()),
            samples: 60,
            periods: 60,
            peak_force_n: 34.0,
            refit_ms_median: 2.0,
            refit_ms_max: 5.0,
            control_hz: 150.0,
            real_time_factor: 10.0,
            ..DoorTrial::default()
        }],
        0,
        vec![],
    )));
    let done = text(&view, None, 31);
    assert_eq!(done[0], "1/1 opened (100 %) by cody in…");
    assert!(done.iter().all(|l| l.chars().count() <= 31), "{done:?}");
    let wide = text(&view, None, 100);
    let row = wide
        .iter()
        .find(|l| l.starts_with("cabinet_door_left"))
        .unwrap();
    let cells: Vec<&str> = row.split_whitespace().take(6).collect();
    assert_eq!(
        cells,
        ["cabinet_door_left", "64°", "yes", "revolute", "9.7", "7.7"]
    );
}

/// The calibration pane follows the body schema while the robot babbles (valid or not, the
/// current error, the faults and what was flagged, the graph), then shows the report.
#[test]
fn the_calibration_pane_shows_the_graph_the_error_and_the_faults_then_the_report() {
    let text = |view: &SessionView, models: Option<&Models>, width: usize| -> Vec<String> {
        mantis_tui::panes::lines(view, models, width)
            .iter()
            .map(|l| l.spans.iter().map(|s| s.content.as_ref()).collect())
            .collect()
    };
    let mut running = info("s4", SessionKind::Calibration, SessionStatus::Running, 0.4);
    running.message = Some("sample 41 of 100 (trial 1 of 1)".into());
    let mut view = SessionView {
        info: running,
        state: None,
        description: None,
        log: vec!["sample 30: blocked_joint:4@30".into()],
        sensors: vec![],
        streams: SensorStreams::default(),
    };
    let edge = |parent: &str, child: &str, actions: &[&str]| SchemaEdge {
        parent: parent.into(),
        child: child.into(),
        actions: actions.iter().map(|a| (*a).to_owned()).collect(),
        quality: Some(-11.0),
        model: "learned".into(),
        residual_m: Some(0.021),
        residual_deg: Some(1.5),
    };
    let models = Models {
        session: "s4".into(),
        kind: SessionKind::Calibration,
        robot: "zora".into(),
        objects: vec![ObjectModel::BodySchema(BodySchemaModel {
            robot: "zora".into(),
            arm: "arm".into(),
            samples: 41,
            valid: false,
            edges: vec![
                edge("base_link", "arm_1_link", &["arm_1"]),
                edge("arm_7_link", "tool", &[]),
            ],
            prediction_error_m: Some(0.187),
            faults: vec!["blocked_joint:4@30".into()],
            flagged: vec!["arm_3_link -> arm_4_link flagged (Position)".into()],
        })],
    };
    let live = text(&view, Some(&models), 80);
    assert_eq!(
        live[0],
        "calibration running 40 %: sample 41 of 100 (trial 1 of 1)"
    );
    for want in [
        "body schema after 41 samples: NOT valid: repairing",
        "tool prediction error now 187.0 mm",
        "faults: blocked_joint:4@30",
        "flagged: arm_3_link -> arm_4_link flagged (Position)",
        "  base_link -> arm_1_link  [arm_1] learned 21.0 mm",
        "  arm_7_link -> tool  [rigid] learned 21.0 mm",
        "sample 30: blocked_joint:4@30",
    ] {
        assert!(live.iter().any(|l| l == want), "{want} missing: {live:#?}");
    }
    assert!(
        text(&view, Some(&models), 31)
            .iter()
            .all(|l| l.chars().count() <= 31)
    );

    view.info.status = SessionStatus::Completed;
    let trial = CalibrationTrial {
        seed: 0,
        structure: Structure {
            edges: vec![edge("base_link", "arm_1_link", &["arm_1"])],
            correct: true,
        },
        samples: 100,
        samples_to_structure: Some(12),
        observation_noise_m: 0.016,
        prediction_error_m: Some(0.0123),
        prediction_error_deg: Some(0.8),
        control_error_m: Some(0.02),
        ..CalibrationTrial::default()
    };
    view.info.result = Some(SessionReport::Calibration(Box::new(
        CalibrationReport::new(
            "zora",
            "arm",
            vec!["base_link".into(), "arm_1_link".into()],
            vec!["arm_1".into()],
            "scratch",
            vec![trial],
        ),
    )));
    let done = text(&view, None, 100);
    assert!(
        done[0].starts_with("1/1 structures right for zora arm"),
        "{done:?}"
    );
    let row = done.iter().find(|l| l.starts_with('0')).unwrap();
    let cells: Vec<&str> = row.split_whitespace().take(5).collect();
    assert_eq!(cells, ["0", "right", "12", "12.3", "0.80"]);
}
