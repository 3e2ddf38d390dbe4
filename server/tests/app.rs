//! The router called directly (`tower::ServiceExt::oneshot`): routing, error shapes and
//! the OpenAPI document, with a real engine but no simulation (nothing here starts one).

use std::sync::Arc;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use http_body_util::BodyExt;
use mantis_engine::{ActionKind, Engine, EngineConfig};
use serde_json::{Value, json};
use tower::ServiceExt;

fn engine() -> Arc<Engine> {
    Engine::new(EngineConfig::default())
}

async fn call(
    engine: &Arc<Engine>,
    method: &str,
    uri: &str,
    body: Option<&str>,
) -> (StatusCode, Value) {
    let req = Request::builder()
        .method(method)
        .uri(uri)
        .header("content-type", "application/json")
        .body(body.map_or_else(Body::empty, |b| Body::from(b.to_owned())))
        .unwrap();
    let resp = mantis_server::app(engine.clone())
        .oneshot(req)
        .await
        .unwrap();
    let status = resp.status();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    let value = serde_json::from_slice(&bytes).unwrap_or_else(|e| {
        panic!(
            "{method} {uri}: body is not JSON ({e}): {}",
            String::from_utf8_lossy(&bytes)
        )
    });
    (status, value)
}

fn assert_error(v: &Value, code: &str) -> String {
    assert_eq!(v["error"]["code"], code, "{v}");
    let msg = v["error"]["message"]
        .as_str()
        .unwrap_or_default()
        .to_owned();
    assert!(!msg.is_empty(), "{v}");
    msg
}

#[tokio::test]
async fn health_reports_ok_and_the_version() {
    let e = engine();
    let (s, v) = call(&e, "GET", "/api/v1/health", None).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v["status"], "ok");
    assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
}

#[tokio::test]
async fn catalog_lists_robots_scenes_objects_and_kinds() {
    let e = engine();
    let (s, v) = call(&e, "GET", "/api/v1/robots", None).await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v["robots"], json!(mantis_backends::robots()));
    let (_, v) = call(&e, "GET", "/api/v1/scenes", None).await;
    assert!(v["scenes"].as_array().unwrap().contains(&json!("kitchen")));
    let (s, v) = call(&e, "GET", "/api/v1/scenes/kitchen/objects", None).await;
    assert_eq!(s, StatusCode::OK);
    for o in ["cabinet_door_left", "drawer", "sliding_door", "fridge_door"] {
        assert!(
            v["objects"].as_array().unwrap().contains(&json!(o)),
            "{o} in {v}"
        );
    }
    let (s, v) = call(&e, "GET", "/api/v1/scenes/moon/objects", None).await;
    assert!(s.is_client_error(), "{s}");
    let msg = assert_error(&v, "unknown_scene");
    assert!(msg.contains("kitchen"), "{msg}");
    let (_, v) = call(&e, "GET", "/api/v1/kinds", None).await;
    assert!(v["kinds"].as_array().unwrap().contains(&json!("teleop")));
}

#[tokio::test]
async fn bad_requests_answer_in_the_error_shape() {
    let e = engine();
    let (s, v) = call(
        &e,
        "POST",
        "/api/v1/sessions",
        Some("{\"kind\": \"reach\", "),
    )
    .await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert_error(&v, "invalid_json");

    let (s, v) = call(&e, "POST", "/api/v1/sessions", Some(r#"{"robot": "pr2"}"#)).await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(assert_error(&v, "invalid_body").contains("kind"));

    let (s, v) = call(
        &e,
        "POST",
        "/api/v1/sessions",
        Some(r#"{"kind": "reach", "robot": "r2d2"}"#),
    )
    .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    let msg = assert_error(&v, "unknown_robot");
    for r in ["pr2", "cody", "zora"] {
        assert!(msg.contains(r), "{msg}");
    }

    let (s, v) = call(&e, "POST", "/api/v1/sessions", Some(r#"{"kind": "fly"}"#)).await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(assert_error(&v, "unknown_kind").contains("teleop"));

    let (s, v) = call(&e, "GET", "/api/v1/sessions/s99", None).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    assert_error(&v, "unknown_session");

    let (s, v) = call(&e, "GET", "/api/v1/nowhere", None).await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    assert!(assert_error(&v, "not_found").contains("openapi.json"));

    let (s, v) = call(&e, "DELETE", "/api/v1/health", None).await;
    assert_eq!(s, StatusCode::METHOD_NOT_ALLOWED);
    assert_error(&v, "method_not_allowed");

    let (s, v) = call(
        &e,
        "POST",
        "/api/v1/sessions/s1/faults",
        Some(r#"{"fault": "melt"}"#),
    )
    .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(assert_error(&v, "invalid_body").contains("block_joint"));

    let (s, v) = call(&e, "POST", "/api/v1/actions", Some(r#"{"action": "fly"}"#)).await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(assert_error(&v, "unknown_action").contains("jog_end_effector"));

    let (s, v) = call(
        &e,
        "PUT",
        "/api/v1/stream",
        Some(r#"{"target": "carrier-pigeon"}"#),
    )
    .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert_error(&v, "invalid_argument");
}

#[tokio::test]
async fn the_generic_endpoint_runs_any_action() {
    let e = engine();
    let (s, v) = call(
        &e,
        "POST",
        "/api/v1/actions",
        Some(r#"{"action": "list_robots"}"#),
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(
        v,
        json!({"outcome": "robots", "data": mantis_backends::robots()})
    );
    let (s, v) = call(
        &e,
        "POST",
        "/api/v1/actions",
        Some(r#"{"action": "emergency_stop"}"#),
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    assert_eq!(v, json!({"outcome": "sessions", "data": []}));
    let (_, v) = call(&e, "GET", "/api/v1/actions", None).await;
    let listed: Vec<&str> = v["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["action"].as_str().unwrap())
        .collect();
    let all: Vec<&str> = ActionKind::ALL.iter().map(|k| k.as_str()).collect();
    assert_eq!(listed, all);
}

#[tokio::test]
async fn openapi_documents_every_route_and_every_action() {
    let e = engine();
    let (s, doc) = call(&e, "GET", "/api/v1/openapi.json", None).await;
    assert_eq!(s, StatusCode::OK);
    assert!(
        doc["openapi"].as_str().unwrap().starts_with("3."),
        "{}",
        doc["openapi"]
    );
    let paths = doc["paths"].as_object().unwrap();
    let has = |method: &str, path: &str| paths.get(path).is_some_and(|p| p.get(method).is_some());
    for k in ActionKind::ALL {
        let (method, path) = mantis_server::route_of(*k);
        assert!(
            has(method, path),
            "{k}: {method} {path} missing from the document"
        );
    }
    for (method, path) in [
        ("get", "/api/v1/health"),
        ("get", "/api/v1/openapi.json"),
        ("post", "/api/v1/actions"),
        ("get", "/api/v1/actions"),
        ("post", "/api/v1/articulation/fit"),
        ("post", "/api/v1/sessions/{id}/estop"),
        ("post", "/api/v1/sessions/{id}/release"),
    ] {
        assert!(
            has(method, path),
            "{method} {path} missing from the document"
        );
    }
    // Every documented operation is routed: none answers `not_found`/`method_not_allowed`.
    for (path, item) in paths {
        for method in ["get", "post", "put", "delete"] {
            if item.get(method).is_none() {
                continue;
            }
            let uri = path.replace("{id}", "s404").replace("{scene}", "kitchen");
            // Bodies are deliberately malformed: the route must still be found.
            let (_, v) = call(&e, &method.to_uppercase(), &uri, Some("{")).await;
            let code = v["error"]["code"].as_str().unwrap_or("");
            assert!(
                code != "not_found" && code != "method_not_allowed",
                "{method} {uri}: {v}"
            );
        }
    }
}

#[tokio::test]
async fn articulation_fit_selects_prismatic_for_a_straight_track() {
    let e = engine();
    let poses: Vec<Value> = (0..40)
        .map(|i| {
            let s = f64::from(i) * 0.01;
            json!([0.1 + s * 0.6, 0.2 + s * 0.8, 0.3, 0.0, 0.0, 0.0, 1.0])
        })
        .collect();
    let body = json!({"poses": poses, "sigma_pos": 0.005, "sigma_orient_deg": 5}).to_string();
    let (s, v) = call(&e, "POST", "/api/v1/articulation/fit", Some(&body)).await;
    assert_eq!(s, StatusCode::OK, "{v}");
    assert_eq!(v["selected"], "prismatic", "{v}");
    let dir: Vec<f64> = v["params"]["axis_dir"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let dot = (dir[0] * 0.6 + dir[1] * 0.8).abs();
    assert!((dot - 1.0).abs() < 1e-3, "axis {dir:?}");
    assert!(v["candidates"].as_array().unwrap().len() >= 3);
    // The API's report has the keys of the library's, at every depth.
    let observations: Vec<_> = poses
        .iter()
        .map(|p| {
            let p: Vec<f64> = serde_json::from_value(p.clone()).unwrap();
            mantis_articulation::Observation::from_slice(&p).unwrap()
        })
        .collect();
    let cfg = mantis_articulation::FitConfig {
        sigma_pos_m: 0.005,
        sigma_orient_rad: 5f64.to_radians(),
        ..mantis_articulation::FitConfig::default()
    };
    let direct = mantis_articulation::fit_report(&observations, &cfg).unwrap();
    assert_eq!(keys(&v), keys(&serde_json::to_value(&direct).unwrap()));

    let (s, v) = call(
        &e,
        "POST",
        "/api/v1/articulation/fit",
        Some(r#"{"poses": [[1, 2]]}"#),
    )
    .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(assert_error(&v, "invalid_pose").contains("poses[0]"));
}

/// Every key path of `v` (`a.b[].c`), arrays by their items.
fn keys(v: &Value) -> std::collections::BTreeSet<String> {
    fn walk(v: &Value, at: &str, out: &mut std::collections::BTreeSet<String>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let path = format!("{at}.{k}");
                    walk(x, &path, out);
                    out.insert(path);
                }
            }
            Value::Array(items) => {
                for x in items {
                    walk(x, &format!("{at}[]"), out);
                }
            }
            _ => {}
        }
    }
    let mut out = std::collections::BTreeSet::new();
    walk(v, "", &mut out);
    out
}

/// What client generators need: every operation has its own id and a tag, every answer
/// with a body names its schema (no anonymous objects, which generators name after the
/// operation and may collide), and the parameters say where they go.
#[tokio::test]
async fn every_operation_has_an_id_and_every_answer_a_named_schema() {
    let e = engine();
    let (_, doc) = call(&e, "GET", "/api/v1/openapi.json", None).await;
    let mut ids = std::collections::BTreeSet::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            let at = format!("{method} {path}");
            let id = op["operationId"]
                .as_str()
                .unwrap_or_else(|| panic!("{at}: no id"));
            assert!(ids.insert(id.to_owned()), "{at}: operation id {id} repeats");
            assert!(op["tags"][0].is_string(), "{at}: no tag");
            for (status, answer) in op["responses"].as_object().unwrap() {
                let schema = &answer["content"]["application/json"]["schema"];
                let name = schema["$ref"].as_str().unwrap_or_default();
                assert!(
                    name.starts_with("#/components/schemas/"),
                    "{at} {status}: the answer's schema is not named: {schema}"
                );
                let name = name.trim_start_matches("#/components/schemas/");
                assert!(
                    doc["components"]["schemas"][name].is_object(),
                    "{at} {status}: no schema {name}"
                );
            }
            for p in op["parameters"].as_array().into_iter().flatten() {
                let (name, place) = (p["name"].as_str().unwrap(), p["in"].as_str().unwrap());
                let in_path = path.contains(&format!("{{{name}}}"));
                assert_eq!(place == "path", in_path, "{at}: parameter {p}");
            }
        }
    }
    let limit = &doc["paths"]["/api/v1/records"]["get"]["parameters"][0];
    assert_eq!(
        (&limit["name"], &limit["in"], &limit["required"]),
        (&json!("limit"), &json!("query"), &json!(false)),
        "{limit}"
    );
    assert_eq!(
        limit["schema"]["maximum"],
        json!(mantis_engine::MAX_RECORDS_LISTED),
        "{limit}"
    );
    let trials = &doc["components"]["schemas"]["CreateSession"]["properties"]["trials"];
    assert_eq!(
        trials["maximum"],
        json!(mantis_engine::MAX_TRIALS),
        "{trials}"
    );
}

async fn call_with(
    router: axum::Router,
    method: &str,
    uri: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> (StatusCode, axum::http::HeaderMap, Value) {
    let mut req = Request::builder().method(method).uri(uri);
    for (k, v) in headers {
        req = req.header(*k, *v);
    }
    let resp = router
        .oneshot(req.body(Body::from(body)).unwrap())
        .await
        .unwrap();
    let status = resp.status();
    let headers = resp.headers().clone();
    let bytes = resp.into_body().collect().await.unwrap().to_bytes();
    let value = serde_json::from_slice(&bytes)
        .unwrap_or_else(|e| panic!("{uri}: not JSON ({e}): {}", String::from_utf8_lossy(&bytes)));
    (status, headers, value)
}

fn guarded(cfg: &mantis_server::ServerConfig) -> axum::Router {
    mantis_server::app_with(engine(), cfg, mantis_server::stderr_log())
}

#[tokio::test]
async fn a_token_server_refuses_every_request_without_it() {
    let token = "0123456789abcdef0123";
    let cfg = mantis_server::ServerConfig {
        token: Some(token.into()),
        ..Default::default()
    };
    cfg.validate().unwrap();
    let app = guarded(&cfg);
    let bearer = format!("Bearer {token}");
    let wrong = format!("Bearer {token}x");
    for (path, headers) in [
        ("/api/v1/health", vec![]),
        ("/api/v1/openapi.json", vec![]),
        ("/api/v1/sessions", vec![("authorization", wrong.as_str())]),
        ("/api/v1/robots", vec![("authorization", token)]),
        ("/no/such/route", vec![]),
    ] {
        let (s, h, v) = call_with(app.clone(), "GET", path, &headers, vec![]).await;
        assert_eq!(s, StatusCode::UNAUTHORIZED, "{path}: {v}");
        assert_eq!(h["www-authenticate"], "Bearer");
        assert_error(&v, "unauthorized");
    }
    let ok = [("authorization", bearer.as_str())];
    let (s, _, v) = call_with(app.clone(), "GET", "/api/v1/health", &ok, vec![]).await;
    assert_eq!((s, v["status"].as_str()), (StatusCode::OK, Some("ok")));
}

#[tokio::test]
async fn bodies_beyond_the_limit_answer_413_and_a_slow_request_503() {
    // The default limit: 16 MiB.
    let app = guarded(&mantis_server::ServerConfig::default());
    let mut big = br#"{"poses": ["#.to_vec();
    while big.len() <= 16 * 1024 * 1024 {
        big.extend_from_slice(b"[0.1, 0.2, 0.3],");
    }
    big.extend_from_slice(b"[0, 0, 0]]}");
    let (s, _, v) = call_with(app, "POST", "/api/v1/articulation/fit", &[], big).await;
    assert_eq!(s, StatusCode::PAYLOAD_TOO_LARGE, "{v}");
    assert_error(&v, "body_too_large");

    // A fit of 3000 poses takes far longer than 1 ms.
    let cfg = mantis_server::ServerConfig {
        request_timeout: std::time::Duration::from_millis(1),
        ..Default::default()
    };
    let poses: Vec<[f64; 3]> = (0..3000)
        .map(|i| [0.001 * i as f64, (0.01 * i as f64).sin(), 0.0])
        .collect();
    let body = serde_json::to_vec(&json!({ "poses": poses })).unwrap();
    let (s, _, v) = call_with(guarded(&cfg), "POST", "/api/v1/articulation/fit", &[], body).await;
    assert_eq!(s, StatusCode::SERVICE_UNAVAILABLE, "{v}");
    assert_error(&v, "timeout");
}

#[tokio::test]
async fn a_wrong_value_is_422_naming_its_field() {
    let e = engine();
    let cases = [
        (
            "/api/v1/actions",
            r#"{"action": "jog_end_effector", "session": "s1", "arm": "r_arm", "frame": "sideways", "linear_m_s": [0,0,0], "angular_rad_s": [0,0,0], "duration_s": 1}"#,
            "frame",
        ),
        (
            "/api/v1/articulation/fit",
            r#"{"poses": [[0, 0, 0]], "sigma_pos": "big"}"#,
            "sigma_pos",
        ),
        (
            "/api/v1/articulation/fit",
            r#"{"poses": [[0, 0, 0], [0, "x", 0]]}"#,
            "poses[1][1]",
        ),
        (
            "/api/v1/sessions",
            r#"{"kind": "reach", "seed": -1}"#,
            "seed",
        ),
        (
            "/api/v1/sessions",
            r#"{"kind": "reach", "trials": 10000000000}"#,
            "trials",
        ),
    ];
    for (path, body, field) in cases {
        let (s, v) = call(&e, "POST", path, Some(body)).await;
        assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{path} {body}: {v}");
        let msg = assert_error(&v, "invalid_body");
        assert!(msg.contains(field), "{body}: {msg}");
    }
}
