//! The HTTP API end to end: the `mantis` binary serving on a free loopback port, driven by
//! a real HTTP client (ureq), with real MuJoCo sessions behind it.

mod surfaces_support;

use std::time::Duration;

use mantis_engine::ActionKind;
use serde_json::{Value, json};
use surfaces_support::{Client, Server};

fn start_teleop(c: &Client, robot: &str) -> String {
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "teleop", "robot": robot, "scene": "kitchen"}),
    );
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().expect("id").to_owned();
    c.wait_for(
        &format!("/api/v1/sessions/{id}"),
        Duration::from_mins(1),
        |v| v["status"] == "running",
    );
    id
}

fn base_of(c: &Client, id: &str) -> [f64; 3] {
    let (s, v) = c.get(&format!("/api/v1/sessions/{id}/state"));
    assert_eq!(s, 200, "{v}");
    let b = &v["base"];
    [
        b["x_m"].as_f64().unwrap(),
        b["y_m"].as_f64().unwrap(),
        b["yaw_rad"].as_f64().unwrap(),
    ]
}

#[test]
fn health_and_the_document_of_every_route() {
    let server = Server::start();
    let c = Client::new(&server);
    let (s, v) = c.get("/api/v1/health");
    assert_eq!((s, v["status"].as_str()), (200, Some("ok")));
    assert!(v["version"].is_string());
    let (s, doc) = c.get("/api/v1/openapi.json");
    assert_eq!(s, 200);
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    for k in ActionKind::ALL {
        let (method, path) = mantis_server::route_of(*k);
        assert!(
            doc["paths"][path][method].is_object(),
            "{k}: {method} {path} not documented"
        );
    }
    assert!(doc["paths"]["/api/v1/articulation/fit"]["post"].is_object());
}

#[test]
fn errors_have_one_shape() {
    let server = Server::start();
    let c = Client::new(&server);
    let (s, v) = c.post_raw("/api/v1/sessions", "{\"kind\": ");
    assert_eq!(s, 400, "{v}");
    assert_eq!(v["error"]["code"], "invalid_json");
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "teleop", "robot": "r2d2"}),
    );
    assert_eq!(s, 422, "{v}");
    assert_eq!(v["error"]["code"], "unknown_robot");
    let msg = v["error"]["message"].as_str().unwrap();
    assert!(
        msg.contains("pr2") && msg.contains("cody") && msg.contains("zora"),
        "{msg}"
    );
    let (s, v) = c.get("/api/v1/sessions/s77/state");
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (404, Some("unknown_session"))
    );
    let (s, v) = c.get("/api/v1/no/such/route");
    assert_eq!((s, v["error"]["code"].as_str()), (404, Some("not_found")));
}

/// Two clients on two threads, each driving its own session at the same time: each
/// sees its own robot move, and only its own.
#[test]
fn two_clients_drive_two_sessions_at_once() {
    let server = Server::start();
    let base = server.base.clone();
    let drive = |robot: &'static str, body: Value| {
        let base = base.clone();
        std::thread::spawn(move || {
            let c = Client::for_base(&base);
            let id = start_teleop(&c, robot);
            let before = base_of(&c, &id);
            let (s, v) = c.post(&format!("/api/v1/sessions/{id}/base"), &body);
            assert_eq!(s, 200, "{v}");
            std::thread::sleep(Duration::from_millis(1500));
            let after = base_of(&c, &id);
            (c, id, before, after)
        })
    };
    let forward = drive("pr2", json!({"vx_m_s": 0.3, "duration_s": 1.0}));
    let turning = drive("cody", json!({"wz_rad_s": 0.5, "duration_s": 1.0}));
    let (c1, id1, b1, a1) = forward.join().unwrap();
    let (c2, id2, b2, a2) = turning.join().unwrap();
    assert_ne!(id1, id2);
    // pr2 drove forward (its heading is along +x at start) and did not turn.
    let moved1 = ((a1[0] - b1[0]).powi(2) + (a1[1] - b1[1]).powi(2)).sqrt();
    assert!(moved1 > 0.1, "pr2 moved {moved1} m: {b1:?} -> {a1:?}");
    assert!((a1[2] - b1[2]).abs() < 0.1, "pr2 turned: {b1:?} -> {a1:?}");
    // cody turned in place.
    assert!(a2[2] - b2[2] > 0.2, "cody did not turn: {b2:?} -> {a2:?}");
    let moved2 = ((a2[0] - b2[0]).powi(2) + (a2[1] - b2[1]).powi(2)).sqrt();
    assert!(moved2 < 0.05, "cody drifted {moved2} m");
    let (_, list) = c1.get("/api/v1/sessions");
    let ids: Vec<&str> = list["sessions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    assert!(
        ids.contains(&id1.as_str()) && ids.contains(&id2.as_str()),
        "{list}"
    );
    for (c, id) in [(&c1, &id1), (&c2, &id2)] {
        let (s, v) = c.post(&format!("/api/v1/sessions/{id}/stop"), &json!({}));
        assert_eq!((s, v["status"].as_str()), (200, Some("stopped")), "{v}");
    }
}

/// E-stop freezes motion commands until released; faults and state work on the way.
#[test]
fn emergency_stop_refuses_motion_until_released() {
    let server = Server::start();
    let c = Client::new(&server);
    let id = start_teleop(&c, "pr2");
    let jog =
        json!({"arm": "r_arm", "frame": "base", "linear_m_s": [0.0, 0.0, 0.05], "duration_s": 0.2});
    let jog_path = format!("/api/v1/sessions/{id}/jog");
    assert_eq!(c.post(&jog_path, &jog).0, 200);
    let (s, v) = c.post("/api/v1/estop", &json!({}));
    assert_eq!(s, 200, "{v}");
    assert!(
        v["sessions"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["estopped"] == true),
        "{v}"
    );
    let (s, v) = c.post(&jog_path, &jog);
    assert_eq!(
        (s, v["error"]["code"].as_str()),
        (409, Some("emergency_stopped")),
        "{v}"
    );
    let (s, v) = c.post(&format!("/api/v1/sessions/{id}/release"), &json!({}));
    assert_eq!((s, v["estopped"].as_bool()), (200, Some(false)), "{v}");
    assert_eq!(c.post(&jog_path, &jog).0, 200);
    let (s, v) = c.post(
        &format!("/api/v1/sessions/{id}/faults"),
        &json!({"fault": "block_joint", "joint": "r_elbow_flex_joint"}),
    );
    assert_eq!(s, 200, "{v}");
    assert_eq!(c.delete(&format!("/api/v1/sessions/{id}/faults")).0, 200);
    let (s, v) = c.post(
        &format!("/api/v1/sessions/{id}/gripper"),
        &json!({"arm": "r_arm", "opening_m": 0.05}),
    );
    assert_eq!(s, 200, "{v}");
    let (s, v) = c.get(&format!("/api/v1/sessions/{id}/models"));
    assert_eq!(s, 200, "{v}");
    let (s, v) = c.post(
        "/api/v1/actions",
        &json!({"action": "get_session", "session": id}),
    );
    assert_eq!((s, v["outcome"].as_str()), (200, Some("session")), "{v}");
}

/// A reach session over HTTP runs to completion and reports the contract's result.
#[test]
fn reach_session_completes_with_a_result() {
    let server = Server::start();
    let c = Client::new(&server);
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "reach", "robot": "pr2", "scene": "kitchen", "object": "drawer"}),
    );
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_owned();
    let done = c.wait_for(
        &format!("/api/v1/sessions/{id}"),
        Duration::from_mins(2),
        |v| v["status"] == "completed" || v["status"] == "failed",
    );
    assert_eq!(done["status"], "completed", "{done}");
    assert_eq!(done["progress"].as_f64(), Some(1.0), "{done}");
    let result = &done["result"];
    assert_eq!(result["kind"], "reach", "{done}");
    let objects = result["objects"].as_array().unwrap();
    assert_eq!(objects[0]["object"], "drawer", "{done}");
    assert!(objects[0]["distance_m"].is_number(), "{done}");
}

/// The keys of `api` (a dedicated route's answer) are those of `engine` (the same value
/// as the engine's outcome), at every depth: the API's types drop nothing and invent
/// nothing.
fn same_keys(api: &Value, engine: &Value, at: &str) {
    match (api, engine) {
        (Value::Object(a), Value::Object(e)) => {
            let keys = |m: &serde_json::Map<String, Value>| {
                m.keys().cloned().collect::<std::collections::BTreeSet<_>>()
            };
            assert_eq!(keys(a), keys(e), "keys of {at}");
            for (k, v) in a {
                same_keys(v, &e[k], &format!("{at}.{k}"));
            }
        }
        (Value::Array(a), Value::Array(e)) => {
            for (i, (x, y)) in a.iter().zip(e).enumerate() {
                same_keys(x, y, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(_) | Value::Array(_), _) | (_, Value::Object(_) | Value::Array(_)) => {
            panic!("{at}: {api} where the engine has {engine}")
        }
        _ => {}
    }
}

/// Every dedicated route answers what the engine's outcome holds, key for key, as the
/// generic endpoint shows it.
#[test]
fn dedicated_routes_answer_the_engines_outcome() {
    let server = Server::start();
    let c = Client::new(&server);
    let id = start_teleop(&c, "pr2");
    let (s, v) = c.post(
        &format!("/api/v1/sessions/{id}/jog"),
        &json!({"arm": "r_arm", "linear_m_s": [0.0, 0.0, 0.02], "duration_s": 0.2}),
    );
    assert_eq!(s, 200, "{v}");
    std::thread::sleep(Duration::from_millis(300));
    let (_, info) = c.get(&format!("/api/v1/sessions/{id}"));
    let record = info["record"].as_i64().expect("a store id");
    let cases = [
        (
            format!("/api/v1/sessions/{id}"),
            json!({"action": "get_session", "session": id}),
            None,
        ),
        (
            "/api/v1/sessions".to_owned(),
            json!({"action": "list_sessions"}),
            Some("sessions"),
        ),
        (
            format!("/api/v1/sessions/{id}/state"),
            json!({"action": "get_state", "session": id}),
            None,
        ),
        (
            format!("/api/v1/sessions/{id}/models"),
            json!({"action": "get_models", "session": id}),
            None,
        ),
        (
            "/api/v1/records".to_owned(),
            json!({"action": "list_records"}),
            Some("records"),
        ),
        (
            format!("/api/v1/records/{record}"),
            json!({"action": "get_record", "record": record}),
            None,
        ),
    ];
    for (path, action, list) in cases {
        let (s, api) = c.get(&path);
        assert_eq!(s, 200, "{path}: {api}");
        let (s, outcome) = c.post("/api/v1/actions", &action);
        assert_eq!(s, 200, "{action}: {outcome}");
        let engine = &outcome["data"];
        let api = list.map_or(&api, |name| &api[name]);
        same_keys(api, engine, &path);
    }
    let (s, v) = c.post(&format!("/api/v1/sessions/{id}/stop"), &json!({}));
    assert_eq!((s, v["status"].as_str()), (200, Some("stopped")), "{v}");
}

#[test]
fn an_open_address_needs_a_token_and_the_token_is_checked() {
    let serve = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_mantis"))
            .arg("serve")
            .args(args)
            .env(
                "MANTIS_DATA_DIR",
                std::env::temp_dir().join("mantis-http-token-data"),
            )
            .output()
            .expect("mantis runs")
    };
    let out = serve(&["--bind", "0.0.0.0:0"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--token-file"), "{stderr}");

    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short");
    std::fs::write(&short, "abc\n").unwrap();
    let out = serve(&[
        "--bind",
        "0.0.0.0:0",
        "--token-file",
        short.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("at least 16"), "{stderr}");
    let out = serve(&["--token-file", "/nonexistent/token"]);
    assert_eq!(out.status.code(), Some(2));

    let token = "s3cret-token-for-the-test-0001";
    let file = dir.path().join("token");
    std::fs::write(&file, format!("{token}\n")).unwrap();
    let server = Server::start_with(&["--token-file", file.to_str().unwrap()]);
    let c = Client::new(&server);
    let (s, v) = c.get("/api/v1/health");
    assert_eq!(s, 401, "{v}");
    assert_eq!(v["error"]["code"], "unauthorized");
    let (s, _) = c.get_with_token("/api/v1/sessions", "wrong-token-of-some-length");
    assert_eq!(s, 401);
    let (s, v) = c.get_with_token("/api/v1/health", token);
    assert_eq!((s, v["status"].as_str()), (200, Some("ok")), "{v}");
}

#[test]
fn a_broken_simulation_fails_only_its_session_and_its_data_stays() {
    let server = Server::start();
    let c = Client::new(&server);
    let id = start_teleop(&c, "zora");
    std::thread::sleep(Duration::from_millis(300));
    let (s, v) = c.post(
        &format!("/api/v1/sessions/{id}/faults"),
        &json!({"fault": "simulation_failure", "failure": "thread_death"}),
    );
    assert_eq!(s, 200, "{v}");
    let failed = c.wait_for(
        &format!("/api/v1/sessions/{id}"),
        Duration::from_secs(20),
        |v| v["status"] == "failed",
    );
    assert!(
        failed["message"].as_str().unwrap().contains("stopped"),
        "{failed}"
    );
    let record = failed["record"]
        .as_i64()
        .expect("the session has a store id");

    // The server goes on: health, and a new session on another robot.
    let (s, _) = c.get("/api/v1/health");
    assert_eq!(s, 200);
    let next = start_teleop(&c, "pr2");
    let (s, v) = c.post(&format!("/api/v1/sessions/{next}/stop"), &json!({}));
    assert_eq!(s, 200, "{v}");

    // The store, read while the server runs, kept what the failed session recorded.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(["store", "show", &record.to_string(), "--format", "json"])
        .env("MANTIS_DATA_DIR", server.data_dir.path())
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let shown: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(shown["session"]["status"], "failed", "{shown}");
    assert_eq!(shown["session"]["robot"], "zora");
    let tracks = shown["tracks"].as_array().unwrap();
    let arm = tracks
        .iter()
        .find(|t| t["name"] == "ee/arm")
        .expect("tool track");
    assert!(arm["samples"].as_i64().unwrap() >= 5, "{arm}");
    assert_eq!(arm["complete"], true);
}

#[test]
fn a_killed_server_loses_at_most_the_last_100_ms_of_its_recording() {
    let mut server = Server::start();
    let c = Client::new(&server);
    let id = start_teleop(&c, "pr2");
    std::thread::sleep(Duration::from_millis(1500));
    let (_, info) = c.get(&format!("/api/v1/sessions/{id}"));
    let record = info["record"].as_i64().expect("a store id");
    let (s, state) = c.get(&format!("/api/v1/sessions/{id}/state"));
    assert_eq!(s, 200);
    let seen_s = state["sim_time_s"].as_f64().unwrap();
    server.kill();

    let store = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_mantis"))
            .arg("store")
            .args(args)
            .args(["--format", "json"])
            .env("MANTIS_DATA_DIR", server.data_dir.path())
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<Value>(&out.stdout).unwrap()
    };
    assert_eq!(store(&["check"])["integrity"], "ok");
    let shown = store(&["show", &record.to_string()]);
    // The killed server could not mark the end: the next process to open the store found
    // its owner gone and marked the session interrupted; the tracks stay incomplete.
    assert_eq!(shown["session"]["status"], "interrupted", "{shown}");
    let ee = shown["tracks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "ee/r_arm")
        .expect("the tool track")
        .clone();
    assert_eq!(ee["complete"], false, "{ee}");
    let last_s = ee["t_last_s"].as_f64().unwrap();
    // The state read just before the kill was recorded, give or take the 100 ms allowed
    // (teleop runs at real time, so simulated and wall seconds agree).
    assert!(
        last_s >= seen_s - 0.1,
        "recorded up to {last_s:.3} s, but {seen_s:.3} s had been reached before the kill"
    );
}

#[test]
fn a_door_session_over_http_opens_the_drawer_and_answers_its_model_in_the_fit_shape() {
    let server = Server::start();
    let c = Client::new(&server);
    // Bad door options: refused by name, nothing started.
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "door", "robot": "cody", "scene": "kitchen", "object": "drawer",
                "door": {"stiffness": 3.0}}),
    );
    assert_eq!(s, 422, "{v}");
    assert!(
        v["error"]["message"]
            .as_str()
            .unwrap()
            .contains("door.stiffness"),
        "{v}"
    );
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "door", "robot": "cody", "scene": "kitchen", "object": "drawer",
                "door": {"handle_noise_m": 0.005}}),
    );
    assert_eq!(s, 201, "{v}");
    assert_eq!(v["spec"]["door"]["handle_noise_m"], 0.005);
    assert_eq!(
        v["spec"]["door"]["stiffness"], 0.1,
        "defaults filled in: {v}"
    );
    let id = v["id"].as_str().unwrap().to_owned();
    let done = c.wait_ended(&id, Duration::from_mins(3));
    assert_eq!(done["status"], "completed", "{done}");
    let r = &done["result"];
    assert_eq!(r["kind"], "door");
    assert_eq!(r["trials"][0]["object"], "drawer");
    assert_eq!(r["trials"][0]["success"], true, "{r}");
    let (s, m) = c.get(&format!("/api/v1/sessions/{id}/models"));
    assert_eq!(s, 200, "{m}");
    assert_eq!(m["kind"], "door");
    let model = &m["objects"][0];
    assert_eq!(model["model"], "articulation");
    assert_eq!(model["fit"]["selected"], "prismatic", "{m}");
    assert!(model["fit"]["candidates"].is_array());
}

#[test]
fn a_calibration_session_over_http_learns_zora_and_reports_its_fault() {
    let server = Server::start();
    let c = Client::new(&server);
    // A fault the engine cannot read, a robot without markers: refused, nothing started.
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "calibration", "robot": "zora",
                "calibration": {"faults": ["melt:2@4"]}}),
    );
    assert_eq!(s, 422, "{v}");
    let msg = v["error"]["message"].as_str().unwrap();
    assert!(
        msg.contains("calibration.faults") && msg.contains("unknown kind 'melt'"),
        "{v}"
    );
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "calibration", "robot": "pr2"}),
    );
    assert_eq!(s, 422, "{v}");
    assert!(
        v["error"]["message"]
            .as_str()
            .unwrap()
            .contains("no camera that sees markers"),
        "{v}"
    );
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "calibration", "robot": "zora",
                "calibration": {"samples": 16, "noise_pos_m": 0.01, "noise_orient_deg": 1,
                                "start": "nominal", "faults": ["tool_change:0.15@8"],
                                "test_samples": 3}}),
    );
    assert_eq!(s, 201, "{v}");
    assert_eq!(v["spec"]["calibration"]["faults"][0], "tool_change:0.15@8");
    assert_eq!(
        v["spec"]["calibration"]["outliers"], 0.0,
        "defaults filled in: {v}"
    );
    let id = v["id"].as_str().unwrap().to_owned();
    let done = c.wait_ended(&id, Duration::from_mins(3));
    assert_eq!(done["status"], "completed", "{done}");
    let r = &done["result"];
    assert_eq!(r["kind"], "calibration");
    assert_eq!(r["samples"], 16);
    assert_eq!(r["recoveries"][0]["fault"], "tool_change:0.15@8");
    assert!(
        r["recoveries"][0]["flagged"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f.as_str().unwrap().contains("tool")),
        "the tool's edge is flagged: {r}"
    );
    let (s, m) = c.get(&format!("/api/v1/sessions/{id}/models"));
    assert_eq!(s, 200, "{m}");
    assert_eq!(m["kind"], "calibration");
    assert_eq!(m["objects"][0]["model"], "body_schema");
    assert_eq!(m["objects"][0]["edges"].as_array().unwrap().len(), 8);
}

/// A recording session's episode command.
fn episode(c: &Client, rec: &str, cmd: &str) -> (u16, Value) {
    c.post(
        &format!("/api/v1/sessions/{rec}/episode"),
        &json!({"command": cmd}),
    )
}

/// A recording session with its first episode started (once its robot is up): the
/// session's id and the episode's status.
fn record_first_episode(c: &Client) -> (String, Value) {
    let (s, v) = c.post("/api/v1/sessions", &json!({"kind": "record"}));
    assert_eq!(s, 201, "{v}");
    let rec = v["id"].as_str().unwrap().to_owned();
    let start = std::time::Instant::now();
    let (s, v) = loop {
        let (s, v) = episode(c, &rec, "start");
        if s == 200 || start.elapsed() > Duration::from_mins(1) {
            break (s, v);
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert_eq!(s, 200, "{v}");
    (rec, v)
}

#[test]
fn teach_and_record_sessions_over_http() {
    let server = Server::start();
    let c = Client::new(&server);
    // Options only a teach session takes, on the wrong kind or out of range: 422, by name.
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "teach", "teach": {"task": "pick_place", "board_scale": 1.4}}),
    );
    assert_eq!(s, 422, "{v}");
    assert!(
        v["error"]["message"]
            .as_str()
            .unwrap()
            .contains("teach.board_scale"),
        "{v}"
    );
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "teach", "teach": {"planner": "rrt"}}),
    );
    assert_eq!(s, 422, "{v}");
    // The scene defaults to the workshop for teaching.
    let (s, v) = c.post(
        "/api/v1/sessions",
        &json!({"kind": "teach", "seed": 1, "teach": {"task": "wipe", "demos": 2}}),
    );
    assert_eq!(s, 201, "{v}");
    assert_eq!(v["spec"]["scene"], "workshop");
    assert_eq!(
        v["spec"]["teach"]["planner"], "incremental",
        "defaults filled in: {v}"
    );
    let id = v["id"].as_str().unwrap().to_owned();
    let done = c.wait_ended(&id, Duration::from_mins(3));
    assert_eq!(done["status"], "completed", "{done}");
    let r = &done["result"];
    assert_eq!(
        (r["kind"].as_str(), r["task"].as_str()),
        (Some("teach"), Some("wipe"))
    );
    assert!(r["trials"][0]["coverage"].as_f64().unwrap() > 0.3, "{r}");
    let (s, m) = c.get(&format!("/api/v1/sessions/{id}/models"));
    assert_eq!(s, 200, "{m}");
    assert_eq!(m["objects"][0]["model"], "task");

    // A recording session: the episode route answers where the episodes stand.
    let (rec, v) = record_first_episode(&c);
    let episode = |cmd: &str| episode(&c, &rec, cmd);
    assert_eq!(
        (v["episode"].as_u64(), v["recording"].as_bool()),
        (Some(1), Some(true))
    );
    let (s, v) = episode("start");
    assert_eq!(s, 422, "already recording: {v}");
    let (s, v) = episode("discard");
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["discarded"], 1);
    let (s, v) = episode("juggle");
    assert_eq!(s, 422, "{v}");
    // A teach session cannot take episode commands.
    let (s, v) = c.post(
        &format!("/api/v1/sessions/{id}/episode"),
        &json!({"command": "end"}),
    );
    assert!(s == 409 || s == 422, "{s} {v}");
    let (s, _) = c.post(&format!("/api/v1/sessions/{rec}/stop"), &json!({}));
    assert_eq!(s, 200);
}

#[test]
fn demonstrations_are_listed_replayed_trimmed_and_deleted_over_http() {
    let server = Server::start();
    let c = Client::new(&server);
    // One demonstration by teleoperation: an episode while the arm jogs.
    let (rec, _) = record_first_episode(&c);
    let episode = |cmd: &str| episode(&c, &rec, cmd);
    let start = std::time::Instant::now();
    let jog = json!({"arm": "r_arm", "linear_m_s": [0.0, 0.05, 0.03], "duration_s": 2.0});
    assert_eq!(c.post(&format!("/api/v1/sessions/{rec}/jog"), &jog).0, 200);
    let (s, v) = loop {
        std::thread::sleep(Duration::from_millis(500));
        let (s, v) = episode("end");
        if s == 200 || start.elapsed() > Duration::from_mins(2) {
            break (s, v);
        }
    };
    assert_eq!(s, 200, "{v}");
    let demo = v["saved"][0].as_i64().unwrap();
    assert_eq!(
        c.post(&format!("/api/v1/sessions/{rec}/stop"), &json!({}))
            .0,
        200
    );

    let (s, v) = c.get("/api/v1/demonstrations?task=pick_place");
    assert_eq!(s, 200, "{v}");
    let listed = &v["demonstrations"][0];
    assert_eq!(listed["id"], demo, "{v}");
    assert_eq!(listed["source"], "teleop");
    assert_eq!(listed["robot"], "pr2");
    assert!(listed["frames"].as_u64().unwrap() >= 10, "{v}");
    assert!(!listed["joints"].as_array().unwrap().is_empty(), "{v}");

    // Replayed on the robot that recorded it: its own joint angles, closely followed.
    let (s, v) = c.post(&format!("/api/v1/demonstrations/{demo}/replay"), &json!({}));
    assert_eq!(s, 201, "{v}");
    assert_eq!(v["spec"]["kind"], "replay");
    assert_eq!(v["spec"]["scene"], "workshop");
    let id = v["id"].as_str().unwrap().to_owned();
    let done = c.wait_ended(&id, Duration::from_mins(2));
    assert_eq!(done["status"], "completed", "{done}");
    let r = &done["result"];
    assert_eq!(
        (r["kind"].as_str(), r["mode"].as_str()),
        (Some("replay"), Some("joints")),
        "{r}"
    );
    assert_eq!(r["demo"], demo);
    assert!(
        r["tracking_error_median_m"].as_f64().unwrap() < 0.02,
        "the arm did not follow its own recording: {r}"
    );
    let (s, v) = c.post("/api/v1/demonstrations/99999/replay", &json!({}));
    assert_eq!(s, 404, "{v}");
    assert_eq!(v["error"]["code"], "unknown_demonstration");
    let (s, v) = c.post(
        &format!("/api/v1/demonstrations/{demo}/replay"),
        &json!({"speed": 40.0}),
    );
    assert_eq!(s, 422, "{v}");
    assert!(
        v["error"]["message"]
            .as_str()
            .unwrap()
            .contains("replay.speed"),
        "{v}"
    );

    // Trimming: a dry run writes nothing; bad input is named.
    let (s, v) = c.post(
        "/api/v1/demonstrations/trim",
        &json!({"ids": [demo], "dry_run": true}),
    );
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["trimmed"][0]["id"], demo);
    let before = v["trimmed"][0]["frames_before"].clone();
    let (s, v) = c.post(
        "/api/v1/demonstrations/trim",
        &json!({"ids": [demo], "speed_threshold_m_s": -1.0}),
    );
    assert_eq!(s, 422, "{v}");
    let (_, v) = c.get("/api/v1/demonstrations");
    assert_eq!(
        v["demonstrations"][0]["frames"], before,
        "a dry run wrote: {v}"
    );

    // Deleting asks first, never takes everything, and is all or nothing.
    let (s, v) = c.delete(&format!("/api/v1/demonstrations?ids={demo}"));
    assert_eq!(s, 409, "{v}");
    assert_eq!(v["error"]["code"], "confirmation_required");
    assert!(
        v["error"]["message"].as_str().unwrap().contains(&format!(
            "would delete 1 demonstration of pick_place (ids {demo})"
        )),
        "{v}"
    );
    let (s, v) = c.delete("/api/v1/demonstrations?confirm=true");
    assert_eq!(s, 422, "no delete-all: {v}");
    let (s, v) = c.delete(&format!(
        "/api/v1/demonstrations?ids={demo},99999&confirm=true"
    ));
    assert_eq!(s, 404, "{v}");
    let (s, v) = c.delete("/api/v1/demonstrations?ids=three&confirm=true");
    assert_eq!(s, 400, "{v}");
    let (_, v) = c.get("/api/v1/demonstrations");
    assert_eq!(v["demonstrations"].as_array().unwrap().len(), 1, "{v}");
    let (s, v) = c.delete(&format!("/api/v1/demonstrations?ids={demo}&confirm=true"));
    assert_eq!(s, 200, "{v}");
    assert_eq!(v["deleted"][0]["id"], demo);
    let (_, v) = c.get("/api/v1/demonstrations");
    assert_eq!(v, json!({"demonstrations": []}));
}
