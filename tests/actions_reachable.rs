//! Every engine action is reachable from the console (keys, or the `:` prompt typed key
//! by key) and from HTTP (its dedicated route and `POST /api/v1/actions`). A new
//! `ActionKind` without a way in fails here.

mod surfaces_support;

use mantis_engine::{
    Action, ActionKind, EpisodeCommand, Fault, Frame, ObstacleKind, SessionKind, SessionSpec,
};
use mantis_tui::crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use mantis_tui::{App, Effect};
use serde_json::{Value, json};
use surfaces_support::{Client, Server};

fn key(code: KeyCode) -> KeyEvent {
    KeyEvent::new(code, KeyModifiers::NONE)
}

fn chr(c: char) -> KeyEvent {
    key(KeyCode::Char(c))
}

/// The prompt, typed: `:` then the line then Enter.
fn typed(line: &str) -> Vec<KeyEvent> {
    let mut keys = vec![chr(':')];
    keys.extend(line.chars().map(chr));
    keys.push(key(KeyCode::Enter));
    keys
}

/// How an operator asks for each action in the console.
fn console_input(kind: ActionKind) -> Vec<KeyEvent> {
    match kind {
        ActionKind::ListRobots => typed("robots"),
        ActionKind::ListScenes => typed("scenes"),
        ActionKind::ListObjects => typed("objects kitchen"),
        ActionKind::ListKinds => typed("kinds"),
        ActionKind::StartSession => vec![chr('n')],
        ActionKind::PauseSession => vec![chr('p')],
        ActionKind::ResumeSession => typed("resume"),
        ActionKind::StopSession => vec![chr('S')],
        ActionKind::ListSessions => typed("sessions"),
        ActionKind::GetSession => typed("session"),
        ActionKind::GetState => vec![chr('v')],
        ActionKind::JogEndEffector => vec![chr('w')],
        ActionKind::SetGripper => vec![chr('g')],
        ActionKind::DriveBase => vec![key(KeyCode::Up)],
        ActionKind::EmergencyStop => vec![chr(' ')],
        ActionKind::ReleaseStop => vec![chr('x'), key(KeyCode::Enter)],
        ActionKind::InjectFault => typed("fault block_joint r_elbow_flex_joint"),
        ActionKind::ClearFaults => vec![chr('c')],
        ActionKind::GetModels => vec![chr('m')],
        ActionKind::Episode => typed("episode end"),
        ActionKind::PlaceObstacle => typed("obstacle box"),
        ActionKind::SetStream => typed("stream off"),
        ActionKind::StreamSensors => typed("sensors off"),
        ActionKind::ListRecords => typed("records"),
        ActionKind::GetRecord => typed("record 1"),
        ActionKind::ListDemonstrations => typed("demos"),
        ActionKind::DeleteDemonstrations => typed("demos delete 1"),
        ActionKind::TrimDemonstrations => typed("demos trim 1"),
    }
}

#[test]
fn every_action_is_reachable_from_the_console() {
    for kind in ActionKind::ALL {
        let mut app = App::new("pr2", "kitchen");
        app.session_ids = vec!["s1".into()];
        app.selected = Some("s1".into());
        app.arms = vec!["r_arm".into(), "l_arm".into()];
        let effects: Vec<Effect> = console_input(*kind)
            .iter()
            .flat_map(|k| app.handle_key(k))
            .collect();
        let kinds: Vec<ActionKind> = effects
            .iter()
            .filter_map(|e| match e {
                Effect::Execute(a) => Some(a.kind()),
                Effect::Quit => None,
            })
            .collect();
        assert_eq!(
            kinds,
            vec![*kind],
            "{kind}: the console produced {effects:?}; log {:?}",
            app.log
        );
    }
}

/// One action of each kind, aimed at a session that does not exist (or a robot that does
/// not), so the engine answers without starting a simulation.
fn sample(kind: ActionKind) -> Action {
    let session = "s404".to_owned();
    match kind {
        ActionKind::ListRobots => Action::ListRobots,
        ActionKind::ListScenes => Action::ListScenes,
        ActionKind::ListObjects => Action::ListObjects {
            scene: "kitchen".into(),
        },
        ActionKind::ListKinds => Action::ListKinds,
        ActionKind::StartSession => {
            Action::StartSession(SessionSpec::new(SessionKind::Reach, "r2d2", "kitchen"))
        }
        ActionKind::PauseSession => Action::PauseSession { session },
        ActionKind::ResumeSession => Action::ResumeSession { session },
        ActionKind::StopSession => Action::StopSession { session },
        ActionKind::ListSessions => Action::ListSessions,
        ActionKind::GetSession => Action::GetSession { session },
        ActionKind::GetState => Action::GetState { session },
        ActionKind::JogEndEffector => Action::JogEndEffector {
            session,
            arm: "r_arm".into(),
            frame: Frame::Tool,
            linear_m_s: [0.01, 0.0, 0.0],
            angular_rad_s: [0.0; 3],
            duration_s: 0.1,
        },
        ActionKind::SetGripper => Action::SetGripper {
            session,
            arm: "r_arm".into(),
            opening_m: 0.02,
        },
        ActionKind::DriveBase => Action::DriveBase {
            session,
            vx_m_s: 0.1,
            vy_m_s: 0.0,
            wz_rad_s: 0.0,
            duration_s: 0.1,
        },
        ActionKind::EmergencyStop => Action::EmergencyStop { session: None },
        ActionKind::ReleaseStop => Action::ReleaseStop { session: None },
        ActionKind::InjectFault => Action::InjectFault {
            session,
            fault: Fault::BlockJoint {
                joint: "r_elbow_flex_joint".into(),
            },
        },
        ActionKind::ClearFaults => Action::ClearFaults { session },
        ActionKind::GetModels => Action::GetModels { session },
        ActionKind::Episode => Action::Episode {
            session,
            command: EpisodeCommand::End,
        },
        ActionKind::PlaceObstacle => Action::PlaceObstacle {
            session,
            obstacle: ObstacleKind::Box,
            at_m: None,
        },
        ActionKind::SetStream => Action::SetStream {
            target: "off".into(),
        },
        ActionKind::StreamSensors => Action::StreamSensors {
            session,
            sensors: vec!["head_camera".into()],
            rate_hz: 5.0,
        },
        ActionKind::ListRecords => Action::ListRecords { limit: Some(5) },
        ActionKind::GetRecord => Action::GetRecord { record: 404 },
        ActionKind::ListDemonstrations => Action::ListDemonstrations { task: None },
        ActionKind::DeleteDemonstrations => Action::DeleteDemonstrations {
            ids: vec![404],
            task: None,
            confirm: false,
        },
        ActionKind::TrimDemonstrations => Action::TrimDemonstrations {
            ids: vec![404],
            speed_threshold_m_s: None,
            dry_run: true,
        },
    }
}

/// The engine answered (success, or one of its own errors), not the router.
fn engine_answered(status: u16, v: &Value) -> bool {
    let code = v["error"]["code"].as_str().unwrap_or("");
    status < 300
        || matches!(
            code,
            "unknown_session" | "unknown_robot" | "unknown_record" | "unknown_demonstration"
        )
}

#[test]
fn every_action_is_reachable_over_http() {
    let server = Server::start();
    let c = Client::new(&server);
    for kind in ActionKind::ALL {
        let action = sample(*kind);
        let json = serde_json::to_value(&action).unwrap();
        let (status, v) = c.post("/api/v1/actions", &json);
        assert!(
            engine_answered(status, &v),
            "{kind} via /actions: {status} {v}"
        );

        let (method, path) = mantis_server::route_of(*kind);
        let path = path
            .replace("{id}", "s404")
            .replace("{scene}", "kitchen")
            .replace("{record}", "404");
        // The delete names its demonstrations in the query (a DELETE has no body).
        let path = if *kind == ActionKind::DeleteDemonstrations {
            format!("{path}?ids=404")
        } else {
            path
        };
        let mut body = json.clone();
        if let Some(obj) = body.as_object_mut() {
            obj.remove("action");
            obj.remove("session");
        }
        if *kind == ActionKind::InjectFault {
            body = json["fault"].clone();
        }
        let (status, v) = c.send(method, &path, &body);
        assert!(
            engine_answered(status, &v),
            "{kind} via {method} {path}: {status} {v}"
        );
    }
    let (_, v) = c.get("/api/v1/sessions");
    assert_eq!(v, json!({"sessions": []}), "no sample may start a session");
}
