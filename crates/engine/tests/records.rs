//! Sessions recorded into a real SQLite store on disk: what a teleop session leaves behind
//! (its row, tool and base tracks, joint and sensor streams), and the faults that kill a
//! simulation (a Python exception, a NaN state, the thread's death): the session ends
//! `failed` with a message, the data recorded so far stays readable, and the engine starts
//! the next session as if nothing happened.

use std::sync::Arc;
use std::time::Duration;

use mantis_engine::{
    Action, Engine, EngineConfig, Fault, Frame, Outcome, Records, SessionInfo, SessionKind,
    SessionSpec, SessionStatus, SimFailure,
};
use mantis_store::Store;

async fn start(engine: &Engine) -> SessionInfo {
    match engine
        .execute(Action::StartSession(SessionSpec::new(
            SessionKind::Teleop,
            "pr2",
            "kitchen",
        )))
        .await
        .unwrap()
    {
        Outcome::Session(info) => info,
        other => panic!("unexpected {other:?}"),
    }
}

async fn sim_time(engine: &Engine, id: &str) -> f64 {
    match engine
        .execute(Action::GetState { session: id.into() })
        .await
        .unwrap()
    {
        Outcome::State(s) => s.sim_time_s,
        other => panic!("unexpected {other:?}"),
    }
}

async fn run_for(engine: &Engine, id: &str, dt_s: f64) {
    let t0 = sim_time(engine, id).await;
    for _ in 0..500 {
        tokio::time::sleep(Duration::from_millis(10)).await;
        if sim_time(engine, id).await >= t0 + dt_s {
            return;
        }
    }
    panic!("simulation of {id} did not advance by {dt_s} s");
}

/// Stops the session and checks it ended `stopped`.
async fn stop(engine: &Engine, id: &str) {
    engine
        .execute(Action::StopSession { session: id.into() })
        .await
        .unwrap();
    let done = engine.wait_finished(id).await.unwrap();
    assert_eq!(done.status, SessionStatus::Stopped);
}

/// Open file descriptors of this process on the database file itself: one per SQLite
/// connection.
#[cfg(target_os = "linux")]
fn connections_to(db: &std::path::Path) -> usize {
    let db = db.canonicalize().unwrap();
    std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| std::fs::read_link(e.path()).is_ok_and(|target| target == db))
        .count()
}

fn recording_engine(dir: &std::path::Path) -> Arc<Engine> {
    Engine::new(EngineConfig {
        records: Some(Records::open(dir).unwrap()),
        ..EngineConfig::default()
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_teleop_session_leaves_its_tracks_and_streams_in_the_store() {
    let dir = tempfile::tempdir().unwrap();
    let engine = recording_engine(dir.path());
    let info = start(&engine).await;
    let record = info
        .record
        .expect("a recording engine gives the session a store id");
    engine
        .execute(Action::JogEndEffector {
            session: info.id.clone(),
            arm: "r_arm".into(),
            frame: Frame::World,
            linear_m_s: [0.05, 0.0, 0.0],
            angular_rad_s: [0.0; 3],
            duration_s: 0.4,
        })
        .await
        .unwrap();
    run_for(&engine, &info.id, 0.8).await;
    // The engine's store and the session's one writer, for every track and stream of a PR2.
    #[cfg(target_os = "linux")]
    assert_eq!(
        connections_to(&dir.path().join(mantis_store::DB_FILE_NAME)),
        2
    );
    stop(&engine, &info.id).await;

    // A second connection, as `mantis store` or the sqlite3 shell would open it.
    let store = Store::open(dir.path()).unwrap();
    let row = store.get_session(record).unwrap();
    assert_eq!(row.status, "stopped");
    assert_eq!((row.kind.as_str(), row.robot.as_str()), ("teleop", "pr2"));
    assert_eq!(row.label.as_deref(), Some(info.id.as_str()));
    assert!(row.finished_at_unix_s.is_some());
    assert!(row.sim_duration_s.unwrap() >= 0.8, "{row:?}");

    let tracks = store.list_tracks(Some(record)).unwrap();
    let names: Vec<&str> = tracks.iter().map(|t| t.name.as_str()).collect();
    for want in ["ee/r_arm", "ee/l_arm", "base"] {
        assert!(names.contains(&want), "{names:?}");
    }
    let ee = tracks.iter().find(|t| t.name == "ee/r_arm").unwrap();
    assert!(ee.complete && ee.with_orientation, "{ee:?}");
    // Every published state (at least 30 per simulated second) over the 0.8 s waited for.
    assert!(ee.samples >= 24, "{ee:?}");
    let track = store.get_track(ee.id).unwrap();
    let (first, last) = (track.samples[0], *track.samples.last().unwrap());
    let moved = (0..3)
        .map(|k| (last.position_m[k] - first.position_m[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    assert!(moved > 0.01, "the jog moved the recorded tool by {moved} m");
    assert!(last.t_s.unwrap() > first.t_s.unwrap());

    let streams = store.list_streams(record).unwrap();
    assert!(streams.len() + tracks.len() >= 6, "{tracks:?} {streams:?}");
    let q = streams
        .iter()
        .find(|s| s.name == "q")
        .expect("joint stream");
    assert!(q.complete && q.samples == ee.samples, "{q:?}");
    assert!(
        streams.iter().any(|s| s.name.starts_with("sensor/")),
        "{streams:?}"
    );
    store.integrity_check().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_broken_simulation_fails_its_session_and_keeps_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let engine = recording_engine(dir.path());
    let failures = [
        (SimFailure::PythonException, "Python"),
        (SimFailure::NanState, "diverged"),
        (SimFailure::ThreadDeath, "stopped"),
    ];
    for (failure, says) in failures {
        let info = start(&engine).await;
        run_for(&engine, &info.id, 0.3).await;
        engine
            .execute(Action::InjectFault {
                session: info.id.clone(),
                fault: Fault::SimulationFailure { failure },
            })
            .await
            .unwrap();
        let done = tokio::time::timeout(Duration::from_secs(20), engine.wait_finished(&info.id))
            .await
            .unwrap_or_else(|_| panic!("{failure:?}: the session did not end"))
            .unwrap();
        assert_eq!(done.status, SessionStatus::Failed, "{failure:?}: {done:?}");
        let message = done.message.clone().unwrap_or_default();
        assert!(message.contains(says), "{failure:?}: message {message:?}");

        let store = Store::open(dir.path()).unwrap();
        let row = store.get_session(done.record.unwrap()).unwrap();
        assert_eq!(row.status, "failed", "{failure:?}");
        assert!(row.error.unwrap().contains(says), "{failure:?}");
        let tracks = store.list_tracks(Some(row.id)).unwrap();
        let ee = tracks.iter().find(|t| t.name == "ee/r_arm").unwrap();
        assert!(ee.complete && ee.samples >= 9, "{failure:?}: {ee:?}");
        store.integrity_check().unwrap();
    }
    // The engine still serves: a new session runs and stops normally.
    let info = start(&engine).await;
    run_for(&engine, &info.id, 0.1).await;
    stop(&engine, &info.id).await;
    let store = Store::open(dir.path()).unwrap();
    let statuses: Vec<String> = store
        .list_sessions()
        .unwrap()
        .into_iter()
        .map(|s| s.status)
        .collect();
    assert_eq!(statuses, ["failed", "failed", "failed", "stopped"]);
}
