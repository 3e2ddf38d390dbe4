//! The store on a real SQLite file in a temporary directory: sessions, tracks, streams,
//! models, priors, demonstrations, migrations, import/export and bad input.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use mantis_store::*;
use rusqlite::Connection;
use serde_json::json;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn session(store: &Store) -> i64 {
    store
        .begin_session(&NewSession {
            label: Some("s1".into()),
            kind: "reach".into(),
            robot: "pr2".into(),
            scene: "kitchen".into(),
            params: json!({"kind": "reach", "seed": 7, "trials": 2}),
        })
        .unwrap()
}

fn pose(t: f64, x: f64) -> TrackSample {
    TrackSample {
        t_s: Some(t),
        position_m: [x, 0.5 * x, -x],
        orientation_xyzw: Some([0.0, 0.0, (t / 2.0).sin(), (t / 2.0).cos()]),
    }
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn count(db: &Path, table: &str) -> i64 {
    Connection::open(db)
        .unwrap()
        .query_row(&format!("SELECT COUNT(*) FROM {table}"), [], |r| r.get(0))
        .unwrap()
}

#[test]
fn data_dir_is_created_and_sessions_round_trip() {
    let dir = tmp();
    let data = dir.path().join("a/b/data");
    let store = Store::open(&data).unwrap();
    assert!(data.join(DB_FILE_NAME).is_file());
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    let journal: String = Connection::open(store.path())
        .unwrap()
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(journal, "wal");

    let id = session(&store);
    let s = store.get_session(id).unwrap();
    assert_eq!((s.status.as_str(), s.kind.as_str()), ("running", "reach"));
    assert_eq!(s.params["seed"], 7);
    assert!(s.finished_at_unix_s.is_none());
    store.set_session_status(id, "paused").unwrap();
    let outcome = json!({"kind": "reach", "objects": [{"name": "drawer", "reached": true}]});
    store
        .finish_session(
            id,
            &SessionEnd {
                sim_duration_s: Some(12.5),
                ..SessionEnd::completed(outcome.clone())
            },
        )
        .unwrap();
    let failed = session(&store);
    store
        .finish_session(failed, &SessionEnd::failed("ik did not converge"))
        .unwrap();

    drop(store);
    let store = Store::open(&data).unwrap();
    let all = store.list_sessions().unwrap();
    assert_eq!(all.len(), 2);
    assert_eq!(all[0].outcome.as_ref(), Some(&outcome));
    assert_eq!(all[0].status, "completed");
    assert_eq!(all[0].sim_duration_s, Some(12.5));
    assert!(all[0].finished_at_unix_s.unwrap() >= all[0].started_at_unix_s);
    assert_eq!(all[1].error.as_deref(), Some("ik did not converge"));
    assert_eq!(all[1].status, "failed");

    let e = store.set_session_status(id, "exploded").unwrap_err();
    assert!(e.to_string().contains("'exploded' is not one of"), "{e}");
    assert!(e.to_string().ends_with("failed, interrupted"), "{e}");
    let e = store.get_session(99).unwrap_err();
    assert_eq!(e.to_string(), "session 99 not found in the store");
    assert!(matches!(
        store.finish_session(99, &SessionEnd::failed("x")),
        Err(StoreError::NotFound { .. })
    ));
}

#[test]
fn tracks_and_streams_are_recorded_and_read_back() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let sid = session(&store);

    let mut rec = store
        .track_recorder(Some(sid), "gripper_in_drawer")
        .unwrap();
    let samples: Vec<TrackSample> = (0..300)
        .map(|i| pose(i as f64 * 0.01, i as f64 * 1e-3))
        .collect();
    for s in &samples {
        rec.push(*s).unwrap();
    }
    // Refused samples do not end the recording.
    let e = rec
        .push(TrackSample {
            orientation_xyzw: None,
            ..pose(9.0, 0.0)
        })
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("mixes samples with and without orientation"),
        "{e}"
    );
    let e = rec
        .push(TrackSample {
            position_m: [0.0, f64::NAN, 0.0],
            ..pose(9.0, 0.0)
        })
        .unwrap_err();
    assert!(e.to_string().contains("sample 300 y"), "{e}");
    // Another writer on the same database while the recorder is running.
    let other = store
        .add_track(None, "other", "api", &[pose(0.0, 1.0)])
        .unwrap();
    let tid = rec.id().unwrap();
    assert_eq!(rec.finish().unwrap(), 300);

    let t = store.get_track(tid).unwrap();
    assert_eq!(t.samples, samples);
    assert!(t.info.complete && t.info.with_orientation);
    assert_eq!((t.info.samples, t.info.session_id), (300, Some(sid)));
    assert_eq!(t.info.t_first_s, Some(0.0));
    assert_eq!(t.info.t_last_s, Some(2.99));
    let listed = store.list_tracks(Some(sid)).unwrap();
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0], t.info);
    assert_eq!(store.list_tracks(None).unwrap().len(), 2);
    assert_eq!(
        store.get_track(other).unwrap().info.source.as_deref(),
        Some("api")
    );

    // A dropped recorder still commits what it had.
    let mut rec = store
        .stream_recorder(sid, "wrist_force", Some("N"))
        .unwrap();
    for i in 0..50 {
        rec.push(StreamSample {
            t_s: i as f64 * 0.1,
            values: vec![i as f64 / 3.0, -1.0, 1e-9],
        })
        .unwrap();
    }
    let e = rec
        .push(StreamSample {
            t_s: 5.0,
            values: vec![1.0],
        })
        .unwrap_err();
    assert!(
        e.to_string().contains("1 values, but the stream has 3"),
        "{e}"
    );
    let stream_id = rec.id().unwrap();
    drop(rec);
    let s = store.get_stream(stream_id).unwrap();
    assert_eq!(s.samples.len(), 50);
    assert_eq!(s.samples[7].values, vec![7.0 / 3.0, -1.0, 1e-9]);
    assert!(s.info.complete);
    assert_eq!(s.info.unit.as_deref(), Some("N"));
    assert_eq!(store.list_streams(sid).unwrap(), vec![s.info]);

    assert!(matches!(
        store.track_recorder(Some(42), "x"),
        Err(StoreError::NotFound { .. })
    ));
    assert!(store.add_track(None, " ", "api", &[]).is_err());
}

#[test]
fn models_priors_and_demonstrations_keep_provenance() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let sid = session(&store);
    let t1 = store
        .add_track(Some(sid), "a", "api", &[pose(0.0, 0.0), pose(1.0, 1.0)])
        .unwrap();
    let t2 = store
        .add_track(Some(sid), "b", "api", &[pose(0.0, 2.0)])
        .unwrap();
    let settings = json!({"sigma_pos_m": 0.005, "sigma_orient_deg": 5.0});
    let model = json!({"selected": "rotational", "dofs": 1, "params": {"radius_m": 0.31}});
    let mid = store
        .save_model(&NewModel {
            kind: "articulation".into(),
            name: Some("fridge door".into()),
            session_id: Some(sid),
            track_ids: vec![t2, t1],
            settings: settings.clone(),
            model: model.clone(),
        })
        .unwrap();
    let m = store.get_model(mid).unwrap();
    assert_eq!(
        (m.track_ids.clone(), &m.settings, &m.model),
        (vec![t1, t2], &settings, &model)
    );
    assert_eq!(
        store.list_models(Some("articulation")).unwrap(),
        vec![m.clone()]
    );
    assert!(store.list_models(Some("touch")).unwrap().is_empty());
    let bad = NewModel {
        track_ids: vec![999],
        ..store_model_like(&m)
    };
    assert!(matches!(
        store.save_model(&bad),
        Err(StoreError::NotFound {
            what: "track",
            id: 999
        })
    ));

    let out = dir.path().join("exports");
    let p = store
        .export_model_json(mid, &out, "door.json", false)
        .unwrap();
    let back: ModelRecord = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    assert_eq!(back, m);

    let prior = NewPriorSet {
        name: "kitchen".into(),
        session_id: None,
        settings: settings.clone(),
        clusters: vec![
            PriorCluster {
                model_kind: "rotational".into(),
                model: model.clone(),
                members: vec!["a".into(), "b".into()],
                observations: 3,
            },
            PriorCluster {
                model_kind: "prismatic".into(),
                model: json!({"axis": [1, 0, 0]}),
                members: vec!["c".into()],
                observations: 40,
            },
        ],
    };
    let pid = store.save_clusters(&prior).unwrap();
    let p = store.get_prior_set(pid).unwrap();
    assert_eq!(
        (p.name.clone(), p.clusters.clone(), p.settings.clone()),
        (prior.name, prior.clusters, prior.settings)
    );
    assert_eq!(store.list_prior_sets(Some("kitchen")).unwrap(), vec![p]);

    let did = store
        .save_demonstration(&NewDemonstration {
            task: "open drawer".into(),
            robot: "pr2".into(),
            session_id: Some(sid),
            track_ids: vec![t1],
            data: json!({"keyframes": [0, 1]}),
        })
        .unwrap();
    let d = store.get_demonstration(did).unwrap();
    assert_eq!(
        (d.track_ids.clone(), d.data["keyframes"][1].clone()),
        (vec![t1], json!(1))
    );
    assert_eq!(store.list_demonstrations(None).unwrap(), vec![d]);
}

fn store_model_like(m: &ModelRecord) -> NewModel {
    NewModel {
        kind: m.kind.clone(),
        name: m.name.clone(),
        session_id: m.session_id,
        track_ids: m.track_ids.clone(),
        settings: m.settings.clone(),
        model: m.model.clone(),
    }
}

/// The first released schema, frozen: the database an older mantis left behind.
const SCHEMA_V1_SQL: &str = "
CREATE TABLE schema_version (version INTEGER PRIMARY KEY, applied_at_unix_s REAL NOT NULL, description TEXT NOT NULL);
INSERT INTO schema_version VALUES (1, 1700000000.0, 'sessions, tracks, streams, models, priors');
CREATE TABLE sessions (id INTEGER PRIMARY KEY, label TEXT, kind TEXT NOT NULL, robot TEXT NOT NULL,
    scene TEXT NOT NULL, params_json TEXT NOT NULL DEFAULT '{}', status TEXT NOT NULL, outcome_json TEXT,
    error_message TEXT, started_at_unix_s REAL NOT NULL, finished_at_unix_s REAL, sim_duration_s REAL);
CREATE TABLE tracks (id INTEGER PRIMARY KEY, session_id INTEGER REFERENCES sessions(id) ON DELETE CASCADE,
    name TEXT NOT NULL, source TEXT, created_at_unix_s REAL NOT NULL, complete INTEGER NOT NULL DEFAULT 0);
CREATE INDEX tracks_by_session ON tracks(session_id);
CREATE TABLE track_samples (track_id INTEGER NOT NULL REFERENCES tracks(id) ON DELETE CASCADE,
    seq INTEGER NOT NULL, t_s REAL, x_m REAL NOT NULL, y_m REAL NOT NULL, z_m REAL NOT NULL,
    qx REAL, qy REAL, qz REAL, qw REAL, PRIMARY KEY (track_id, seq)) WITHOUT ROWID;
CREATE TABLE streams (id INTEGER PRIMARY KEY, session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    name TEXT NOT NULL, unit TEXT, created_at_unix_s REAL NOT NULL, complete INTEGER NOT NULL DEFAULT 0);
CREATE INDEX streams_by_session ON streams(session_id);
CREATE TABLE stream_samples (stream_id INTEGER NOT NULL REFERENCES streams(id) ON DELETE CASCADE,
    seq INTEGER NOT NULL, t_s REAL NOT NULL, values_json TEXT NOT NULL, PRIMARY KEY (stream_id, seq)) WITHOUT ROWID;
CREATE TABLE models (id INTEGER PRIMARY KEY, kind TEXT NOT NULL, name TEXT,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL, settings_json TEXT NOT NULL DEFAULT '{}',
    model_json TEXT NOT NULL, created_at_unix_s REAL NOT NULL);
CREATE TABLE model_tracks (model_id INTEGER NOT NULL REFERENCES models(id) ON DELETE CASCADE,
    track_id INTEGER NOT NULL REFERENCES tracks(id) ON DELETE CASCADE, PRIMARY KEY (model_id, track_id)) WITHOUT ROWID;
CREATE TABLE prior_sets (id INTEGER PRIMARY KEY, name TEXT NOT NULL,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL, settings_json TEXT NOT NULL DEFAULT '{}',
    created_at_unix_s REAL NOT NULL);
CREATE TABLE prior_clusters (prior_set_id INTEGER NOT NULL REFERENCES prior_sets(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL, model_kind TEXT NOT NULL, model_json TEXT NOT NULL, members_json TEXT NOT NULL DEFAULT '[]',
    observations INTEGER NOT NULL, PRIMARY KEY (prior_set_id, idx)) WITHOUT ROWID;

INSERT INTO sessions VALUES (1, 's1', 'reach', 'cody', 'lab', '{\"trials\":3}', 'completed', '{\"ok\":true}', NULL, 100.0, 130.0, 29.5);
INSERT INTO tracks VALUES (1, 1, 'door', 'recorded', 101.0, 1);
INSERT INTO track_samples VALUES (1, 0, 0.0, 0.1, 0.2, 0.3, 0, 0, 0, 1), (1, 1, 0.1, 0.4, 0.5, 0.6, 0, 0, 0, 1);
INSERT INTO models VALUES (1, 'articulation', 'door', 1, '{}', '{\"selected\":\"rotational\"}', 131.0);
INSERT INTO model_tracks VALUES (1, 1);
";

/// Columns, indexes and foreign keys of every table: what two schemas must agree on.
fn schema_shape(db: &Path) -> Vec<String> {
    let c = Connection::open(db).unwrap();
    let mut tables: Vec<String> = c
        .prepare("SELECT name FROM sqlite_master WHERE type = 'table' ORDER BY name")
        .unwrap()
        .query_map([], |r| r.get(0))
        .unwrap()
        .map(|r| r.unwrap())
        .collect();
    tables.sort();
    let mut out = vec![];
    for t in tables {
        for pragma in ["table_info", "index_list", "foreign_key_list"] {
            let mut stmt = c.prepare(&format!("PRAGMA {pragma}({t})")).unwrap();
            let n = stmt.column_count();
            let rows = stmt
                .query_map([], |r| {
                    (0..n)
                        .map(|i| {
                            r.get::<_, rusqlite::types::Value>(i)
                                .map(|v| format!("{v:?}"))
                        })
                        .collect::<Result<Vec<_>, _>>()
                })
                .unwrap();
            for row in rows {
                out.push(format!("{t} {pragma} {}", row.unwrap().join("|")));
            }
        }
    }
    out
}

#[test]
fn an_old_database_is_upgraded_and_keeps_its_rows() {
    let dir = tmp();
    let db = dir.path().join("old.db");
    let old = Connection::open(&db).unwrap();
    old.execute_batch(SCHEMA_V1_SQL).unwrap();
    // A session its process never closed: older builds kept no owner to tell.
    old.execute(
        "INSERT INTO sessions VALUES (2, 's2', 'teleop', 'pr2', 'kitchen', '{}', 'running', NULL, NULL, 140.0, NULL, NULL)",
        [],
    )
    .unwrap();
    drop(old);

    let store = Store::open_in(&db).unwrap();
    assert_eq!(store.schema_version().unwrap(), SCHEMA_VERSION);
    const { assert!(SCHEMA_VERSION >= 3) };
    let open = store.get_session(2).unwrap();
    assert_eq!(open.status, "interrupted");
    assert!(open.error.unwrap().contains("process ended"));
    assert!(open.finished_at_unix_s.is_none());
    let s = store.get_session(1).unwrap();
    assert_eq!(
        (s.robot.as_str(), s.params["trials"].as_i64()),
        ("cody", Some(3))
    );
    assert_eq!(s.outcome, Some(json!({"ok": true})));
    let t = store.get_track(1).unwrap();
    assert_eq!(t.samples.len(), 2);
    assert_eq!(t.samples[1].position_m, [0.4, 0.5, 0.6]);
    assert_eq!(store.get_model(1).unwrap().track_ids, vec![1]);
    // The table v2 added works on the upgraded file.
    let did = store
        .save_demonstration(&NewDemonstration {
            task: "t".into(),
            robot: "cody".into(),
            session_id: Some(1),
            track_ids: vec![1],
            data: json!({}),
        })
        .unwrap();
    assert_eq!(store.get_demonstration(did).unwrap().track_ids, vec![1]);
    store.integrity_check().unwrap();
    drop(store);

    // An upgraded database has exactly the schema of a new one.
    let fresh = dir.path().join("fresh.db");
    drop(Store::open_in(&fresh).unwrap());
    assert_eq!(schema_shape(&db), schema_shape(&fresh));
    // Reopening applies nothing twice.
    drop(Store::open_in(&db).unwrap());
    assert_eq!(count(&db, "schema_version"), SCHEMA_VERSION);
}

#[test]
fn newer_or_foreign_databases_are_refused_untouched() {
    let dir = tmp();
    let db = dir.path().join("new.db");
    drop(Store::open_in(&db).unwrap());
    Connection::open(&db)
        .unwrap()
        .execute(
            "INSERT INTO schema_version VALUES (99, 0, 'from the future')",
            [],
        )
        .unwrap();
    let e = Store::open_in(&db).err().unwrap();
    assert!(matches!(e, StoreError::TooNew { found: 99, .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("schema version 99, newer than this build of mantis knows"),
        "{msg}"
    );
    assert!(msg.contains("new.db"), "{msg}");

    let other = dir.path().join("other.db");
    Connection::open(&other)
        .unwrap()
        .execute_batch("CREATE TABLE t (x)")
        .unwrap();
    assert!(matches!(
        Store::open_in(&other),
        Err(StoreError::NotAStore { .. })
    ));
    assert_eq!(count(&other, "sqlite_master"), 1);

    let junk = write(
        dir.path(),
        "junk.db",
        &"not a database at all\n".repeat(100),
    );
    let e = Store::open_in(&junk).err().unwrap();
    assert!(e.to_string().contains("junk.db"), "{e}");
}

#[test]
fn tracks_import_and_export_round_trip() {
    let dir = tmp();
    let store = Store::open(dir.path().join("data")).unwrap();
    let csv = write(
        dir.path(),
        "door.csv",
        "t,x,y,z,qx,qy,qz,qw\n0,0.1,0.2,0.3,0,0,0,1\n0.5,0.11,0.2,0.3,0,0,0.0998334,0.9950042\n",
    );
    let id = store.import_track_file(&csv, None).unwrap();
    let t = store.get_track(id).unwrap();
    assert_eq!(t.info.name, "door");
    assert_eq!(t.samples.len(), 2);
    assert_eq!(t.samples[1].t_s, Some(0.5));

    let out = dir.path().join("out");
    let p = store
        .export_track_csv(id, &out, "door_again.csv", false)
        .unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.starts_with("t,x,y,z,qx,qy,qz,qw\n"), "{text}");
    let again = store.import_track_file(&p, None).unwrap();
    assert_eq!(
        store.get_track(again).unwrap().samples,
        t.samples,
        "CSV round trip is exact"
    );

    let p = store
        .export_track_json(id, &out, "door.json", false)
        .unwrap();
    let from_json = store
        .get_track(store.import_track_file(&p, None).unwrap())
        .unwrap();
    assert_eq!(from_json.info.name, "door");
    for (a, b) in from_json.samples.iter().zip(&t.samples) {
        for (x, y) in a.position_m.iter().zip(b.position_m) {
            assert!((x - y).abs() <= 1e-15, "{x} {y}");
        }
        assert_eq!(a.t_s, b.t_s);
    }

    // Position-only text log without times: exported without the t column.
    let log = write(dir.path(), "hook.log", "# hook\n1 2 3\n4 5 6\n");
    let id = store.import_track_file(&log, None).unwrap();
    let p = store.export_track_csv(id, &out, "hook.csv", false).unwrap();
    assert_eq!(std::fs::read_to_string(p).unwrap(), "x,y,z\n1,2,3\n4,5,6\n");
}

#[test]
fn a_real_articulation_log_imports_like_mantis_tracks_reads_it() {
    let path = mantis_testdata::data("articulation/kitchen/M2U00407.log.zero.downsampled");
    let (records, n) = mantis_tracks::read_link_track(
        std::io::BufReader::new(std::fs::File::open(&path).unwrap()),
        usize::MAX,
    )
    .unwrap();
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let t = store
        .get_track(store.import_track_file(&path, None).unwrap())
        .unwrap();
    assert_eq!(t.samples.len(), n);
    assert_eq!(
        t.info.with_orientation,
        records[0].orientation_xyzw.is_some()
    );
    for (s, r) in t.samples.iter().zip(&records) {
        assert_eq!(
            (s.position_m, s.orientation_xyzw),
            (r.position_m, r.orientation_xyzw)
        );
    }
}

#[test]
fn bad_input_is_rolled_back_and_named() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let keep = store
        .add_track(None, "keep", "api", &[pose(0.0, 1.0)])
        .unwrap();

    let mut rows = String::from("t,x,y,z\n");
    for i in 0..1000 {
        writeln!(rows, "{i},1,2,3").unwrap();
    }
    rows.push_str("1000,1,oops,3\n");
    let bad = write(dir.path(), "bad.csv", &rows);
    let e = store.import_track_file(&bad, None).unwrap_err();
    assert!(
        e.to_string()
            .contains("bad.csv: line 1002, field y: 'oops' is not a number"),
        "{e}"
    );

    let json = write(
        dir.path(),
        "bad.json",
        "{\"samples\": [{\"position_m\": [1, 2]}]}",
    );
    let e = store.import_track_file(&json, None).unwrap_err();
    assert!(
        e.to_string()
            .starts_with(&format!("{}: line 1", json.display())),
        "{e}"
    );
    let json = write(
        dir.path(),
        "q.json",
        "{\"samples\": [{\"position_m\": [1, 2, 3], \"orientation_xyzw\": [0, 0, 0, 2]}]}",
    );
    let e = store.import_track_file(&json, None).unwrap_err();
    assert!(
        e.to_string()
            .contains("samples[0] qx,qy,qz,qw: quaternion norm"),
        "{e}"
    );
    let empty = write(dir.path(), "empty.log", "# nothing\n");
    assert!(
        store
            .import_track_file(&empty, None)
            .unwrap_err()
            .to_string()
            .contains("no observations")
    );
    let missing = store
        .import_track_file(&dir.path().join("nope.csv"), None)
        .unwrap_err();
    assert!(missing.to_string().contains("nope.csv"), "{missing}");

    assert_eq!(store.list_tracks(None).unwrap().len(), 1);
    assert_eq!(count(store.path(), "track_samples"), 1);
    assert_eq!(store.get_track(keep).unwrap().samples, vec![pose(0.0, 1.0)]);
}

#[test]
fn export_names_are_checked() {
    let dir = tmp();
    let d = dir.path();
    assert_eq!(
        safe_export_path(d, "door.csv", false).unwrap(),
        d.join("door.csv")
    );
    for bad in [
        "",
        ".",
        "..",
        "../x.csv",
        "a/b.csv",
        "/etc/passwd",
        "a\\b",
        "x..csv",
        "c:x",
        "a\nb",
        "a\0b",
        " x",
    ] {
        let e = safe_export_path(d, bad, true).unwrap_err();
        assert!(
            matches!(e, StoreError::BadExportName { .. }),
            "{bad:?}: {e}"
        );
    }
    assert!(safe_export_path(d, &"a".repeat(256), true).is_err());

    let store = Store::open(d.join("data")).unwrap();
    let id = store
        .add_track(None, "t", "api", &[pose(0.0, 1.0)])
        .unwrap();
    write(d, "taken.csv", "precious\n");
    let e = store
        .export_track_csv(id, d, "taken.csv", false)
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("already exists (use --force to overwrite)"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("taken.csv")).unwrap(),
        "precious\n"
    );
    store.export_track_csv(id, d, "taken.csv", true).unwrap();
    assert!(
        std::fs::read_to_string(d.join("taken.csv"))
            .unwrap()
            .starts_with("t,x,y,z")
    );
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp-"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn default_data_dir_follows_the_environment() {
    // SAFETY: no other test of this binary reads or writes this variable.
    unsafe { std::env::set_var(DATA_DIR_ENV, "/somewhere/mantis-data") };
    assert_eq!(
        default_data_dir().unwrap(),
        PathBuf::from("/somewhere/mantis-data")
    );
    unsafe { std::env::set_var(DATA_DIR_ENV, "") };
    let d = default_data_dir().unwrap();
    assert!(d.ends_with("mantis") && d.is_absolute(), "{}", d.display());
    unsafe { std::env::remove_var(DATA_DIR_ENV) };
}

#[test]
fn a_recorder_reports_a_failed_write() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let mut rec = store.track_recorder(None, "doomed").unwrap();
    rec.push(pose(0.0, 0.0)).unwrap();
    // Someone deletes the track under the recorder: its next commit breaks a foreign key.
    let other = Connection::open(store.path()).unwrap();
    other
        .busy_timeout(std::time::Duration::from_secs(5))
        .unwrap();
    other.execute_batch("PRAGMA foreign_keys = ON").unwrap();
    std::thread::sleep(FLUSH_INTERVAL * 3);
    other
        .execute("DELETE FROM tracks WHERE id = ?1", [rec.id().unwrap()])
        .unwrap();
    rec.push(pose(1.0, 0.0)).unwrap();
    std::thread::sleep(FLUSH_INTERVAL * 4);
    let e = rec.push(pose(2.0, 0.0)).unwrap_err();
    assert!(
        e.to_string().contains("FOREIGN KEY constraint failed"),
        "{e}"
    );
    assert!(rec.push(pose(3.0, 0.0)).is_err());
    assert!(rec.finish().is_err());
}

/// Open file descriptors of this process on `db` itself: one per SQLite connection (the
/// `-wal` and `-shm` files are other paths).
#[cfg(target_os = "linux")]
fn connections_to(db: &Path) -> usize {
    let db = db.canonicalize().unwrap();
    std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| std::fs::read_link(e.path()).is_ok_and(|target| target == db))
        .count()
}

#[cfg(target_os = "linux")]
#[test]
fn a_pr2_like_session_records_through_one_writer_connection() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let sid = session(&store);
    assert_eq!(connections_to(store.path()), 1);

    let mut writer = store.session_recorder(Some(sid)).unwrap();
    let mut tracks: Vec<TrackRecorder> = ["ee/r_arm", "ee/l_arm", "base"]
        .into_iter()
        .map(|n| writer.track(n).unwrap())
        .collect();
    let mut streams: Vec<StreamRecorder> = std::iter::once("q".to_owned())
        .chain((0..8).map(|i| format!("sensor/{i}")))
        .map(|n| writer.stream(&n, Some("N")).unwrap())
        .collect();
    for i in 0..200 {
        let t = i as f64 * 1e-3;
        for r in &mut tracks {
            r.push(pose(t, t)).unwrap();
        }
        for r in &mut streams {
            r.push(StreamSample {
                t_s: t,
                values: vec![t, -t],
            })
            .unwrap();
        }
    }
    let ids: Vec<i64> = tracks.iter().map(|r| r.id().unwrap()).collect();
    streams[0].id().unwrap();
    // The store's own connection and the session's writer: 12 recordings, one connection.
    assert_eq!(connections_to(store.path()), 2);
    // What counts connections sees a writer of its own as one more.
    let alone = store.track_recorder(Some(sid), "alone").unwrap();
    alone.id().unwrap();
    assert_eq!(connections_to(store.path()), 3);
    drop(alone);

    writer.finish().unwrap();
    let e = tracks[0].push(pose(1.0, 1.0)).unwrap_err();
    assert!(e.to_string().contains("already finished"), "{e}");
    for id in ids {
        let t = store.track_info(id).unwrap();
        assert!(t.complete && t.samples == 200, "{t:?}");
    }
    let listed = store.list_streams(sid).unwrap();
    assert_eq!(listed.len(), 9);
    assert!(
        listed.iter().all(|s| s.complete && s.samples == 200),
        "{listed:?}"
    );
    assert_eq!(tracks.pop().unwrap().finish().unwrap(), 200);
    drop((tracks, streams));
    // The writer ends with its last handle. (SQLite keeps a closed connection's file open
    // while another connection of the process holds a lock on it, so count after the last.)
    let db = store.path().to_path_buf();
    drop(store);
    let waiting = std::time::Instant::now();
    while connections_to(&db) > 0 {
        assert!(
            waiting.elapsed() < std::time::Duration::from_secs(5),
            "the session's writer kept its connection"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

#[test]
fn one_refused_recording_does_not_stop_the_others_of_its_session() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let sid = session(&store);
    let mut writer = store.session_recorder(Some(sid)).unwrap();
    let mut doomed = writer.track("doomed").unwrap();
    let mut kept = writer.stream("kept", None).unwrap();
    let doomed_id = doomed.id().unwrap();
    store
        .add_track(None, "unrelated", "api", &[pose(0.0, 0.0)])
        .unwrap();
    let other = Connection::open(store.path()).unwrap();
    other
        .busy_timeout(std::time::Duration::from_secs(5))
        .unwrap();
    other.execute_batch("PRAGMA foreign_keys = ON").unwrap();
    other
        .execute("DELETE FROM tracks WHERE id = ?1", [doomed_id])
        .unwrap();
    for i in 0..20 {
        let t = f64::from(i);
        doomed.push(pose(t, 0.0)).unwrap();
        kept.push(StreamSample {
            t_s: t,
            values: vec![t],
        })
        .unwrap();
    }
    std::thread::sleep(FLUSH_INTERVAL * 4);
    let e = doomed.push(pose(99.0, 0.0)).unwrap_err();
    assert!(
        e.to_string().contains("FOREIGN KEY constraint failed"),
        "{e}"
    );
    assert!(e.to_string().contains("'doomed'"), "{e}");
    kept.push(StreamSample {
        t_s: 99.0,
        values: vec![99.0],
    })
    .unwrap();
    let kept_id = kept.id().unwrap();
    assert_eq!(kept.finish().unwrap(), 21);
    assert!(writer.finish().is_err(), "the session's first error");
    let s = store.get_stream(kept_id).unwrap();
    assert!(s.info.complete);
    assert_eq!(s.samples.len(), 21);
    assert_eq!(count(store.path(), "track_samples"), 1);
}

#[test]
fn a_stream_needs_a_session_and_a_name() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let mut writer = store.session_recorder(None).unwrap();
    assert!(writer.stream("q", None).is_err());
    assert!(writer.track(" ").is_err());
    let mut t = writer.track("free").unwrap();
    t.push(pose(0.0, 0.0)).unwrap();
    let id = t.id().unwrap();
    drop(t);
    assert_eq!(store.get_track(id).unwrap().info.session_id, None);
    assert!(matches!(
        store.session_recorder(Some(77)),
        Err(StoreError::NotFound { id: 77, .. })
    ));
}

/// Lock files (`*.lock`) in the data dir's lock folder.
fn lock_files(dir: &Path) -> usize {
    std::fs::read_dir(dir.join(LOCKS_DIR_NAME)).map_or(0, |d| {
        d.filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(".lock"))
            .count()
    })
}

#[test]
fn sessions_of_an_ended_owner_are_interrupted_and_a_live_owners_kept() {
    let dir = tmp();
    let a = Store::open(dir.path()).unwrap();
    let b = Store::open(dir.path()).unwrap();
    // A store that only reads takes no lock.
    assert_eq!(lock_files(dir.path()), 0);
    let sa = session(&a);
    let sb = session(&b);
    a.set_session_status(sa, "paused").unwrap();
    assert_eq!(lock_files(dir.path()), 2);
    let reader = Store::open(dir.path()).unwrap();
    assert_eq!(
        reader.interrupt_ended_sessions().unwrap(),
        Vec::<i64>::new()
    );
    assert_eq!(reader.get_session(sa).unwrap().status, "paused");

    // Its owner gone (a dropped store lets go of its lock as a dead process does), the
    // paused session is interrupted; the live owner's keeps running.
    drop(a);
    assert_eq!(lock_files(dir.path()), 1);
    let after = Store::open(dir.path()).unwrap();
    let s = after.get_session(sa).unwrap();
    assert_eq!(s.status, "interrupted");
    assert!(s.error.unwrap().contains("process ended"));
    assert_eq!(after.get_session(sb).unwrap().status, "running");
    assert_eq!(after.interrupt_ended_sessions().unwrap(), Vec::<i64>::new());

    b.finish_session(sb, &SessionEnd::completed(json!({})))
        .unwrap();
    drop(b);
    assert_eq!(lock_files(dir.path()), 0);
    let statuses: Vec<String> = Store::open(dir.path())
        .unwrap()
        .list_sessions()
        .unwrap()
        .into_iter()
        .map(|s| s.status)
        .collect();
    assert_eq!(statuses, ["interrupted", "completed"]);
}

#[test]
fn a_session_recorder_keeps_its_owner_alive_after_the_store_is_gone() {
    let dir = tmp();
    let store = Store::open(dir.path()).unwrap();
    let sid = session(&store);
    let mut writer = store.session_recorder(Some(sid)).unwrap();
    let mut rec = writer.track("late").unwrap();
    drop(store);
    rec.push(pose(0.0, 0.0)).unwrap();
    let other = Store::open(dir.path()).unwrap();
    assert_eq!(other.get_session(sid).unwrap().status, "running");
    drop((rec, writer));
    let waiting = std::time::Instant::now();
    while lock_files(dir.path()) > 0 {
        assert!(waiting.elapsed() < std::time::Duration::from_secs(5));
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert_eq!(other.interrupt_ended_sessions().unwrap(), vec![sid]);
}
