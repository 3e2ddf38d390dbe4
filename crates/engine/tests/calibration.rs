//! The calibration session on the real simulator: Zora babbles in front of its camera and
//! learns its own body from scratch (the right structure, predictions within the camera's
//! noise, the model in `GetModels`, the viewer's paths, the store); started from its
//! engineered model it notices a blocked joint, repairs the schema, and goes back to the
//! engineered model when the joint is freed; robots without markers and bad fault
//! schedules are refused by name.

use std::sync::Arc;

use mantis_engine::{
    Action, CalibrationOptions, CalibrationReport, Engine, EngineConfig, ObjectModel, Outcome,
    Records, ScheduledFault, SessionInfo, SessionKind, SessionReport, SessionSpec, SessionStatus,
    StartModel,
};
use mantis_telemetry::{MemoryTelemetry, TelemetryEvent};

fn spec(robot: &str, opts: CalibrationOptions) -> SessionSpec {
    SessionSpec {
        calibration: Some(Box::new(opts)),
        ..SessionSpec::new(SessionKind::Calibration, robot, "kitchen")
    }
}

async fn start(engine: &Engine, spec: SessionSpec) -> SessionInfo {
    let Outcome::Session(info) = engine.execute(Action::StartSession(spec)).await.unwrap() else {
        panic!("not a session")
    };
    info
}

async fn report(engine: &Engine, id: &str) -> CalibrationReport {
    let info = engine.wait_finished(id).await.unwrap();
    assert_eq!(info.status, SessionStatus::Completed, "{:?}", info.message);
    match info.result {
        Some(SessionReport::Calibration(r)) => *r,
        other => panic!("not a calibration report: {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn zora_learns_its_body_from_scratch() {
    let dir = tempfile::tempdir().unwrap();
    let telemetry = Arc::new(MemoryTelemetry::new());
    let records = Records::open(dir.path()).unwrap();
    let engine = Engine::new(EngineConfig {
        records: Some(records.clone()),
        telemetry: telemetry.clone(),
        ..EngineConfig::default()
    });
    let info = start(
        &engine,
        spec(
            "zora",
            CalibrationOptions {
                samples: 40,
                noise_pos_m: 0.01,
                noise_orient_deg: 1.0,
                ..CalibrationOptions::default()
            },
        ),
    )
    .await;
    let r = report(&engine, &info.id).await;
    assert_eq!((r.robot.as_str(), r.arm.as_str()), ("zora", "arm"));
    assert_eq!(r.parts.first().map(String::as_str), Some("base_link"));
    assert_eq!(r.parts.last().map(String::as_str), Some("tool"));
    assert_eq!(r.joints.len(), 7);
    // The tree relates every part to the next through its own joint, the tool rigidly.
    assert!(r.structure.correct, "{:#?}", r.structure);
    assert_eq!(r.structure.edges.len(), r.parts.len() - 1);
    for e in &r.structure.edges {
        assert!(e.actions.len() <= 1, "{e:?}");
        assert_eq!(e.model, "learned");
    }
    let n = r.samples_to_structure.expect("the structure settles");
    assert!(n <= 30, "structure right only after {n} samples");
    // The camera errs by about 1.6 σ (a 3-D norm); the chained prediction of the tool over
    // eight local models from 40 samples stays within a few times that.
    assert!(
        (0.012..0.02).contains(&r.observation_noise_m),
        "{}",
        r.observation_noise_m
    );
    let e = r.prediction_error_m.expect("predictions were tested");
    assert!(e < 0.08, "prediction error {e} m");
    assert!(r.control_error_m.is_some());
    assert!(r.recoveries.is_empty());
    assert_eq!(r.trials[0].curve.len(), 40);

    let Outcome::Models(models) = engine
        .execute(Action::GetModels {
            session: info.id.clone(),
        })
        .await
        .unwrap()
    else {
        panic!("not models")
    };
    let [ObjectModel::BodySchema(schema)] = models.objects.as_slice() else {
        panic!("one body schema expected: {models:?}")
    };
    assert_eq!(schema.samples, 40);
    assert_eq!(schema.edges.len(), r.parts.len() - 1);

    let events = telemetry.events();
    let has = |path: &str| events.iter().any(|e| e.entity() == path);
    for path in [
        "models/s1/body_schema/observed",
        "models/s1/body_schema/predicted",
        "models/s1/body_schema/graph/base_link-arm_1_link",
        "metrics/s1/calibration/prediction_error_m",
        "metrics/s1/calibration/valid",
    ] {
        assert!(has(path), "{path} never logged");
    }
    assert!(events.iter().any(|e| matches!(
        e,
        TelemetryEvent::Points { entity, points_m, .. }
            if entity == "models/s1/body_schema/observed" && points_m.len() >= 5
    )));

    let stored = records
        .with(|s| s.list_models(Some("body_schema")))
        .await
        .unwrap();
    assert_eq!(stored.len(), 1, "{stored:?}");
    assert_eq!(stored[0].settings["robot"], "zora");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_blocked_joint_is_noticed_repaired_and_the_engineered_model_comes_back() {
    let engine = Engine::new(EngineConfig::default());
    let faults: Vec<ScheduledFault> = ["blocked_joint:4@15", "unblock_joint:4@45"]
        .iter()
        .map(|f| f.parse().unwrap())
        .collect();
    let info = start(
        &engine,
        spec(
            "zora",
            CalibrationOptions {
                samples: 75,
                noise_pos_m: 0.01,
                noise_orient_deg: 1.0,
                start: StartModel::Nominal,
                faults,
                test_samples: 5,
                ..CalibrationOptions::default()
            },
        ),
    )
    .await;
    let r = report(&engine, &info.id).await;
    let [blocked, freed] = r.recoveries.as_slice() else {
        panic!("two recoveries expected: {:?}", r.recoveries)
    };
    assert_eq!(
        (blocked.fault.as_str(), blocked.at_sample),
        ("blocked_joint:4@15", 15)
    );
    assert!(
        blocked.flagged.iter().any(|f| f.contains("arm_4_link")),
        "{:?}",
        blocked.flagged
    );
    let n = blocked
        .samples_to_recover
        .expect("the blocked joint is repaired");
    assert!((5..=28).contains(&n), "recovered after {n} samples");
    assert!(blocked.models_sampled >= 1, "{blocked:?}");
    assert!(freed.samples_to_recover.is_some(), "{freed:?}");
    // Freed, the joint moves as designed again: the engineered model is back on its edge.
    assert!(r.structure.correct, "{:#?}", r.structure);
    assert!(
        r.structure.edges.iter().all(|e| e.model == "engineered"),
        "{:#?}",
        r.structure.edges
    );
    let e = r.prediction_error_m.unwrap();
    assert!(e < 0.005, "prediction error {e} m");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn robots_without_markers_and_bad_schedules_are_refused_by_name() {
    let engine = Engine::new(EngineConfig {
        max_sessions: 4,
        ..EngineConfig::default()
    });
    let cases = [
        (
            "pr2",
            CalibrationOptions::default(),
            "no camera that sees markers",
        ),
        (
            "zora",
            CalibrationOptions {
                faults: vec!["blocked_joint:9@3".parse().unwrap()],
                ..CalibrationOptions::default()
            },
            "no joint '9'",
        ),
        (
            "zora",
            CalibrationOptions {
                occlude: vec!["1".into()],
                ..CalibrationOptions::default()
            },
            "the trunk's",
        ),
        (
            "zora",
            CalibrationOptions {
                occlude: vec!["elbow".into()],
                ..CalibrationOptions::default()
            },
            "no marker 'elbow'",
        ),
    ];
    for (robot, opts, says) in cases {
        // Found when the robot is open: the start answers with the session's failure, or
        // the session fails at once.
        let msg = match engine
            .execute(Action::StartSession(spec(robot, opts)))
            .await
        {
            Err(e) => e.to_string(),
            Ok(Outcome::Session(info)) => {
                let done = engine.wait_finished(&info.id).await.unwrap();
                assert_eq!(done.status, SessionStatus::Failed, "{robot}: {says}");
                done.message.unwrap_or_default()
            }
            Ok(other) => panic!("not a session: {other:?}"),
        };
        assert!(msg.contains(says), "{robot}: '{msg}' should say '{says}'");
    }
    // Options checked before anything starts: past the last sample, NaN noise, wrong kind.
    for (s, says) in [
        (
            spec(
                "zora",
                CalibrationOptions {
                    samples: 10,
                    faults: vec!["tool_change:0.1@10".parse().unwrap()],
                    ..CalibrationOptions::default()
                },
            ),
            "past the last",
        ),
        (
            spec(
                "zora",
                CalibrationOptions {
                    noise_pos_m: f64::NAN,
                    ..CalibrationOptions::default()
                },
            ),
            "calibration.noise_pos_m",
        ),
        (
            SessionSpec {
                calibration: Some(Box::default()),
                ..SessionSpec::new(SessionKind::Reach, "zora", "kitchen")
            },
            "belong to calibration sessions",
        ),
    ] {
        let e = engine
            .execute(Action::StartSession(s))
            .await
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "'{e}' should say '{says}'");
    }
}
