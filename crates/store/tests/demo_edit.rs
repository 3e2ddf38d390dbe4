//! Deleting, rewriting and trimming demonstrations on a real SQLite file: deletes take
//! their track links and nothing else, bad ids leave the store as it was, rewritten data is
//! checked like an import, and a trimmed series stores back.

use mantis_store::*;
use rusqlite::Connection;
use serde_json::{Value, json};

fn pose(t: f64, x: f64) -> TrackSample {
    TrackSample {
        t_s: Some(t),
        position_m: [x, 0.0, 0.0],
        orientation_xyzw: None,
    }
}

/// The hand still for `still` frames, moving 0.1 m/s for 5, then still for `still` again.
fn data(still: usize) -> Value {
    let mut xs = vec![0.0; still];
    xs.extend((1..=5).map(|k| 0.01 * k as f64));
    xs.extend(vec![0.05; still]);
    json!({
        "columns": ["hand.x", "hand.y", "hand.z", "gripper", "mug.x"],
        "t_s": (0..xs.len()).map(|i| i as f64 * 0.1).collect::<Vec<_>>(),
        "rows": xs.iter().map(|x| vec![*x, 0.2, 0.3, 1.0, 0.5]).collect::<Vec<_>>(),
        "source": "test",
        "objects": ["mug"],
    })
}

fn demo(store: &Store, task: &str, tracks: Vec<i64>) -> i64 {
    store
        .save_demonstration(&NewDemonstration {
            task: task.into(),
            robot: "zora".into(),
            session_id: None,
            track_ids: tracks,
            data: data(3),
        })
        .unwrap()
}

fn count(db: &std::path::Path, table: &str) -> i64 {
    Connection::open(db)
        .unwrap()
        .query_row(&format!("SELECT COUNT(*) FROM {table}"), [], |r| r.get(0))
        .unwrap()
}

#[test]
fn deleting_takes_the_demo_and_its_links_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let t1 = store
        .add_track(None, "hand", "api", &[pose(0.0, 0.0)])
        .unwrap();
    let t2 = store
        .add_track(None, "mug", "api", &[pose(0.0, 1.0)])
        .unwrap();
    let a = demo(&store, "pour", vec![t1, t2]);
    let b = demo(&store, "pour", vec![t1]);
    let c = demo(&store, "wipe", vec![]);
    assert_eq!(count(store.path(), "demonstration_tracks"), 3);

    store.delete_demonstration(a).unwrap();
    assert!(matches!(
        store.get_demonstration(a),
        Err(StoreError::NotFound { id, .. }) if id == a
    ));
    assert_eq!(count(store.path(), "demonstration_tracks"), 1);
    assert_eq!(count(store.path(), "tracks"), 2, "tracks stay");
    assert_eq!(store.get_demonstration(b).unwrap().track_ids, [t1]);
    assert!(store.get_demonstration(c).is_ok());
    assert!(matches!(
        store.delete_demonstration(a),
        Err(StoreError::NotFound { .. })
    ));

    assert_eq!(store.delete_demonstrations(&[b, c, b]).unwrap(), 2);
    assert!(store.list_demonstrations(None).unwrap().is_empty());
    assert_eq!(count(store.path(), "demonstration_tracks"), 0);
    assert_eq!(count(store.path(), "tracks"), 2);
}

#[test]
fn a_bad_id_among_many_deletes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let t = store
        .add_track(None, "hand", "api", &[pose(0.0, 0.0)])
        .unwrap();
    let a = demo(&store, "pour", vec![t]);
    let b = demo(&store, "pour", vec![t]);
    let before = store.list_demonstrations(None).unwrap();
    for ids in [vec![a, 999, b], vec![999], vec![a, b, -1]] {
        let e = store.delete_demonstrations(&ids).unwrap_err();
        assert!(e.to_string().contains("not found"), "{e}");
        assert_eq!(store.list_demonstrations(None).unwrap(), before);
        assert_eq!(count(store.path(), "demonstration_tracks"), 2);
    }
    // Reopened from disk, the same.
    drop(store);
    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.list_demonstrations(None).unwrap(), before);
}

#[test]
fn rewritten_data_is_checked_like_an_import() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let a = demo(&store, "pour", vec![]);
    let before = store.get_demonstration(a).unwrap();
    for bad in [
        json!({"columns": ["x"], "t_s": [0.0, 1.0], "rows": [[1.0]]}),
        json!({"columns": ["x"], "t_s": [1.0, 0.5], "rows": [[1.0], [2.0]]}),
        json!({"columns": [], "t_s": [0.0], "rows": [[]]}),
        json!({"columns": ["x"], "t_s": [0.0], "rows": [[1.0, 2.0]]}),
        json!({"t_s": [0.0], "rows": [[1.0]]}),
        json!([1, 2]),
    ] {
        let e = store.update_demonstration_data(a, &bad).unwrap_err();
        assert!(matches!(e, StoreError::Invalid { .. }), "{e}");
        assert!(
            e.to_string().contains(&format!("demonstration {a} data")),
            "{e}"
        );
        assert_eq!(store.get_demonstration(a).unwrap(), before);
    }
    assert!(matches!(
        store.update_demonstration_data(77, &data(1)),
        Err(StoreError::NotFound { id: 77, .. })
    ));
    assert!(store.list_demonstrations(None).unwrap().len() == 1);
}

#[test]
fn a_trimmed_series_stores_back_with_its_other_data() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let a = demo(&store, "pour", vec![]);
    let d = store.get_demonstration(a).unwrap();
    let series = series_of(&d).unwrap();
    assert_eq!(series.t_s.len(), 11);
    let (trimmed, front, back) = trim_idle(&series, DEFAULT_IDLE_SPEED);
    // Frames 0-2 rest at 0, 3-7 move up to 0.05, 7-10 rest there: one rest frame is kept
    // at each end (2 and 7).
    assert_eq!((front, back), (2, 3));
    assert_eq!(trimmed.t_s.len(), 6);
    let mut new = d.data.clone();
    new["t_s"] = json!(trimmed.t_s);
    new["rows"] = json!(trimmed.rows);
    store.update_demonstration_data(a, &new).unwrap();
    let after = store.get_demonstration(a).unwrap();
    assert_eq!(series_of(&after).unwrap(), trimmed);
    assert_eq!(after.data["objects"], json!(["mug"]));
    assert_eq!(
        (after.task.as_str(), after.robot.as_str()),
        ("pour", "zora")
    );
    // Trimming again removes nothing.
    assert_eq!(trim_idle(&trimmed, DEFAULT_IDLE_SPEED).1, 0);
}

#[test]
fn several_demonstrations_save_all_or_none() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let new = |task: &str, data: Value| NewDemonstration {
        task: task.into(),
        robot: String::new(),
        session_id: None,
        track_ids: vec![],
        data,
    };
    let ids = store
        .save_demonstrations(&[new("a", data(1)), new("b", data(2))])
        .unwrap();
    assert_eq!(ids.len(), 2);
    let bad = json!({"columns": ["x"], "t_s": [0.0], "rows": [[f64::NAN]]});
    assert!(
        store
            .save_demonstrations(&[new("c", data(1)), new("d", bad)])
            .is_err()
    );
    assert!(store.save_demonstrations(&[new(" ", data(1))]).is_err());
    assert_eq!(store.list_demonstrations(None).unwrap().len(), 2);
}
