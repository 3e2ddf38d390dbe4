//! Property test of `POST /api/v1/articulation/fit` through the real router: whatever the
//! body (poses of any length and width, numbers of any size, wrong types, bad noise
//! settings, unknown model names, garbage bytes), the answer is 200 with the `fit` keys
//! or a 4xx in the API's error shape, never a 5xx or a panic.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use http_body_util::BodyExt;
use mantis_engine::{Engine, EngineConfig};
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngSeed, TestRunner};
use serde_json::{Value, json};
use tower::ServiceExt;

fn number() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => (-2.0f64..2.0).prop_map(|v| json!(v)),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(1e-320), Just(0.0)].prop_map(|v| json!(v)),
        1 => any::<i64>().prop_map(|v| json!(v)),
        1 => prop_oneof![Just(json!(null)), Just(json!("1.0")), Just(json!([])), Just(json!(true))],
    ]
}

fn pose() -> impl Strategy<Value = Value> {
    prop_oneof![
        6 => prop::collection::vec(-2.0f64..2.0, 3).prop_map(|v| json!(v)),
        3 => (prop::collection::vec(-2.0f64..2.0, 3), prop::collection::vec(-1.0f64..1.0, 4))
            .prop_map(|(p, q)| json!([p[0], p[1], p[2], q[0], q[1], q[2], q[3]])),
        2 => prop::collection::vec(number(), 0..10).prop_map(Value::Array),
        1 => Just(json!("x y z")),
    ]
}

fn body() -> impl Strategy<Value = Vec<u8>> {
    let poses = prop_oneof![
        // A real mechanism most of the time, so the fitting itself runs.
        3 => (2usize..60, 0.0f64..0.3).prop_map(|(n, noise)| {
            let p: Vec<Value> = (0..n)
                .map(|i| {
                    let a = i as f64 * 0.05;
                    json!([0.4 * a.cos() + noise * (i as f64).sin(), 0.4 * a.sin(), 0.1])
                })
                .collect();
            Value::Array(p)
        }),
        3 => prop::collection::vec(pose(), 0..40).prop_map(Value::Array),
        1 => number(),
    ];
    let models = prop_oneof![
        Just(None),
        Just(Some(json!(["rigid", "prismatic"]))),
        Just(Some(json!(["revolute", "gp", "helical"]))),
        Just(Some(json!([]))),
        "[a-z]{0,8}".prop_map(|s| Some(json!([s]))),
        Just(Some(json!("rigid"))),
    ];
    let sigma = prop_oneof![3 => Just(None), 1 => number().prop_map(Some)];
    let extra = prop_oneof![4 => Just(None), 1 => "[a-z]{1,6}".prop_map(Some)];
    let json_body = (
        poses,
        models,
        sigma.clone(),
        sigma,
        prop::option::of(any::<u64>()),
        extra,
    )
        .prop_map(|(poses, models, sp, so, seed, extra)| {
            let mut b = json!({ "poses": poses });
            if let Some(m) = models {
                b["models"] = m;
            }
            if let Some(s) = sp {
                b["sigma_pos"] = s;
            }
            if let Some(s) = so {
                b["sigma_orient_deg"] = s;
            }
            if let Some(s) = seed {
                b["seed"] = json!(s);
            }
            if let Some(k) = extra {
                b[k] = json!(1);
            }
            serde_json::to_vec(&b).unwrap()
        });
    prop_oneof![
        8 => json_body,
        1 => prop::collection::vec(any::<u8>(), 0..200),
        1 => "\\{\"poses\": \\[\\[[0-9., e+-]{0,40}\\]\\]\\}".prop_map(String::into_bytes),
    ]
}

#[test]
fn the_fit_endpoint_answers_every_body_without_a_server_error() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let app = rt.block_on(async { mantis_server::app(Engine::new(EngineConfig::default())) });
    let config = ProptestConfig {
        cases: 300,
        rng_seed: RngSeed::Fixed(0x6669_7421),
        // A failing body is saved beside this file and replayed first on every later run;
        // the saved cases are committed with the fix.
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource(
            "proptest-regressions",
        ))),
        source_file: Some(file!()),
        ..ProptestConfig::default()
    };
    let mut runner = TestRunner::new(config);
    let fitted = std::cell::Cell::new(0usize);
    runner
        .run(&body(), |bytes| {
            let req = Request::builder()
                .method("POST")
                .uri("/api/v1/articulation/fit")
                .header("content-type", "application/json")
                .body(Body::from(bytes.clone()))
                .unwrap();
            let (status, value) = rt.block_on(async {
                let resp = app.clone().oneshot(req).await.unwrap();
                let status = resp.status();
                let bytes = resp.into_body().collect().await.unwrap().to_bytes();
                (status, serde_json::from_slice::<Value>(&bytes))
            });
            let body_text = String::from_utf8_lossy(&bytes);
            let value = value.map_err(|e| {
                TestCaseError::fail(format!(
                    "{status}: answer is not JSON ({e}) for {body_text}"
                ))
            })?;
            if status == StatusCode::OK {
                fitted.set(fitted.get() + 1);
                prop_assert!(value["selected"].is_string(), "{value}");
                prop_assert!(value["candidates"].is_array(), "{value}");
            } else {
                prop_assert!(
                    [StatusCode::BAD_REQUEST, StatusCode::UNPROCESSABLE_ENTITY].contains(&status),
                    "{status} for {body_text}: {value}"
                );
                prop_assert!(value["error"]["code"].is_string(), "{value}");
                prop_assert!(
                    !value["error"]["message"]
                        .as_str()
                        .unwrap_or_default()
                        .is_empty(),
                    "{value}"
                );
            }
            Ok(())
        })
        .unwrap();
    // The generator is not all garbage: real fits ran.
    assert!(
        fitted.get() >= 20,
        "only {} bodies were fitted",
        fitted.get()
    );
}
