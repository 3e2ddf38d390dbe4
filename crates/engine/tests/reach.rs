//! The reach session on the real simulator: every kitchen handle, touched by the robot's
//! own arm model.

use mantis_engine::{Action, Engine, EngineConfig, Outcome, SessionSpec, SessionStatus};

async fn reach(robot: &str, object: Option<&str>) -> serde_json::Value {
    let engine = Engine::new(EngineConfig::default());
    let mut spec = SessionSpec::new("reach", robot, "kitchen");
    spec.object = object.map(str::to_owned);
    let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await.unwrap() else {
        panic!("not a session")
    };
    let info = engine.wait_finished(&info.id).await.unwrap();
    assert_eq!(info.status, SessionStatus::Completed, "{:?}", info.message);
    let snap = engine.snapshot();
    for line in &snap.sessions[0].log {
        eprintln!("{line}");
    }
    info.result.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pr2_reaches_one_handle() {
    let r = reach(&std::env::var("REACH_ROBOT").unwrap_or("pr2".into()), std::env::var("REACH_OBJECT").ok().as_deref()).await;
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
}
