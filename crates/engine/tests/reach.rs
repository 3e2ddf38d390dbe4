//! The reach session on the real simulator: a kitchen handle touched by the robot's own
//! arm model (the full sweep of every object runs in the root package's `run_reach` tests).

use mantis_engine::{Action, Engine, EngineConfig, Outcome, SessionSpec, SessionStatus};

async fn reach(robot: &str, object: &str) -> serde_json::Value {
    let engine = Engine::new(EngineConfig::default());
    let mut spec = SessionSpec::new("reach", robot, "kitchen");
    spec.object = Some(object.to_owned());
    let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await.unwrap() else {
        panic!("not a session")
    };
    let info = engine.wait_finished(&info.id).await.unwrap();
    assert_eq!(info.status, SessionStatus::Completed, "{:?}", info.message);
    assert_eq!(info.progress, 1.0);
    info.result.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pr2_touches_the_drawer_handle() {
    let r = reach("pr2", "drawer").await;
    assert_eq!(r["kind"], "reach");
    let objects = r["objects"].as_array().unwrap();
    assert_eq!(objects.len(), 1, "{r}");
    assert_eq!(objects[0]["object"], "drawer");
    assert_eq!(objects[0]["reached"], true, "{r}");
    assert!(objects[0]["distance_m"].as_f64().unwrap() <= 0.02, "{r}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "a report, not a check: run with --ignored --nocapture"]
async fn reach_report() {
    let robot = std::env::var("REACH_ROBOT").unwrap_or_else(|_| "zora".into());
    let engine = Engine::new(EngineConfig::default());
    let spec = SessionSpec::new("reach", &robot, "kitchen");
    let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await.unwrap() else {
        panic!("not a session")
    };
    let info = engine.wait_finished(&info.id).await.unwrap();
    for line in &engine.snapshot().sessions[0].log {
        eprintln!("{line}");
    }
    eprintln!("{}", serde_json::to_string(&info.result).unwrap());
}
