//! The reach session on the real simulator: a kitchen handle touched by the robot's own
//! arm model, its typed report and models, motion refused as another kind's command, and
//! trials run with consecutive seeds (the full sweep of every object runs in the root
//! package's `run_reach` tests).

use mantis_engine::{
    Action, Engine, EngineConfig, EngineError, Frame, ObjectModel, Outcome, ReachReport,
    SessionInfo, SessionKind, SessionReport, SessionSpec, SessionStatus,
};

async fn start(engine: &Engine, spec: SessionSpec) -> SessionInfo {
    let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await.unwrap() else {
        panic!("not a session")
    };
    info
}

fn drawer(robot: &str) -> SessionSpec {
    SessionSpec {
        object: Some("drawer".into()),
        ..SessionSpec::new(SessionKind::Reach, robot, "kitchen")
    }
}

async fn finished_report(engine: &Engine, id: &str) -> ReachReport {
    let info = engine.wait_finished(id).await.unwrap();
    assert_eq!(info.status, SessionStatus::Completed, "{:?}", info.message);
    assert_eq!(info.progress, 1.0);
    match info.result {
        Some(SessionReport::Reach(r)) => r,
        other => panic!("not a reach report: {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pr2_touches_the_drawer_handle_and_models_it() {
    let engine = Engine::new(EngineConfig::default());
    let info = start(&engine, drawer("pr2")).await;

    // Motion commands belong to teleop sessions: refused here, naming the kind that takes them.
    let err = engine
        .execute(Action::JogEndEffector {
            session: info.id.clone(),
            arm: "r_arm".into(),
            frame: Frame::Base,
            linear_m_s: [0.1, 0.0, 0.0],
            angular_rad_s: [0.0; 3],
            duration_s: 0.5,
        })
        .await
        .unwrap_err();
    assert!(
        matches!(&err, EngineError::WrongKind { kind: SessionKind::Reach, accepted_by, .. }
            if accepted_by == &[SessionKind::Teleop, SessionKind::Record]),
        "{err}"
    );
    assert!(err.is_bad_input());

    let r = finished_report(&engine, &info.id).await;
    assert_eq!((r.robot.as_str(), r.scene.as_str()), ("pr2", "kitchen"));
    assert_eq!(r.objects.len(), 1, "{r:?}");
    let o = &r.objects[0];
    assert_eq!(o.object, "drawer");
    assert!(o.reached && o.distance_m <= 0.02, "{o:?}");
    assert_eq!((r.reached_count, r.total), (1, 1));
    assert!(r.trials.is_none(), "one trial lists none");
    let json = serde_json::to_value(SessionReport::Reach(r.clone())).unwrap();
    assert_eq!(json["kind"], "reach");
    assert_eq!(json["objects"][0]["object"], "drawer");

    let Outcome::Models(models) = engine
        .execute(Action::GetModels {
            session: info.id.clone(),
        })
        .await
        .unwrap()
    else {
        panic!("not models")
    };
    assert_eq!(models.kind, SessionKind::Reach);
    let [ObjectModel::Handle(handle)] = models.objects.as_slice() else {
        panic!("one handle expected: {models:?}")
    };
    assert_eq!(handle.object, "drawer");
    assert_eq!(handle.reached, Some(true));
    assert_eq!(handle.distance_m, Some(o.distance_m));
    let facing = handle.outward[0].hypot(handle.outward[1]);
    assert!((facing - 1.0).abs() < 1e-9, "{handle:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trials_run_with_consecutive_seeds_from_the_same_scene() {
    let engine = Engine::new(EngineConfig::default());
    let spec = SessionSpec {
        seed: 5,
        trials: 2,
        ..drawer("pr2")
    };
    let info = start(&engine, spec).await;
    let r = finished_report(&engine, &info.id).await;
    let trials = r.trials.as_ref().expect("two trials listed");
    assert_eq!(
        trials.iter().map(|t| t.seed).collect::<Vec<_>>(),
        [5, 6],
        "{r:?}"
    );
    assert_eq!(
        r.objects, trials[0].objects,
        "the top level is the first trial"
    );
    for t in trials {
        // The scene is put back between trials: the drawer is reached each time.
        assert_eq!(t.reached_count, 1, "{t:?}");
        assert!(t.objects[0].distance_m <= 0.02, "{t:?}");
    }
}
