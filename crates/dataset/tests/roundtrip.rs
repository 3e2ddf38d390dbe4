//! The Mantis format through a real store on disk: every number and every extra key of a
//! demonstration comes back, and writing refuses to clobber a folder.

use mantis_dataset::*;
use mantis_store::{NewDemonstration, Store};
use serde_json::json;

fn demo(store: &Store, task: &str, scale: f64) -> i64 {
    let t_s: Vec<f64> = (0..25).map(|i| 0.1 * i as f64 + 1e-9 * i as f64).collect();
    let rows: Vec<Vec<f64>> = t_s
        .iter()
        .map(|t| {
            vec![
                scale * t.sin(),
                0.1 + t / 3.0,
                1.0 / 3.0,
                f64::from(*t > 1.0),
                -7.25e-12,
            ]
        })
        .collect();
    store
        .save_demonstration(&NewDemonstration {
            task: task.into(),
            robot: "cody".into(),
            session_id: None,
            track_ids: vec![],
            data: json!({
                "columns": ["hand.x", "hand.y", "hand.z", "gripper", "mug.x"],
                "t_s": t_s, "rows": rows, "source": "kinect",
                "objects": ["mug"], "rate_hz": 10.0,
                "kinematics": {"joints": [{"name": "q1", "axis": [0, 0, 1]}]},
            }),
        })
        .unwrap()
}

#[test]
fn mantis_format_round_trips_series_and_extra_data() {
    let tmp = tempfile::tempdir().unwrap();
    let a = Store::open(tmp.path().join("a")).unwrap();
    demo(&a, "pour", 0.3);
    demo(&a, "pour", 0.7);
    let episodes: Vec<Episode> = a
        .list_demonstrations(None)
        .unwrap()
        .iter()
        .map(|d| Episode::from_record(d).unwrap())
        .collect();
    let out = tmp.path().join("out");
    let s = write_mantis(&out, &episodes, false).unwrap();
    assert_eq!((s.episodes, s.frames), (2, 50));
    assert!(is_mantis_dataset(&out) && is_mantis_dataset(&out.join(MANIFEST_FILE)));

    let b = Store::open(tmp.path().join("b")).unwrap();
    b.save_demonstrations(&read_mantis(&out).unwrap()).unwrap();
    for (x, y) in a
        .list_demonstrations(None)
        .unwrap()
        .iter()
        .zip(b.list_demonstrations(None).unwrap())
    {
        let mut back = y.data.clone();
        assert!(
            std::path::Path::new(back["imported_from"].as_str().unwrap())
                .extension()
                .is_some_and(|e| e == "csv")
        );
        back.as_object_mut().unwrap().remove("imported_from");
        assert_eq!(x.data, back);
        assert_eq!((&x.task, &x.robot), (&y.task, &y.robot));
    }

    // Not again without force; force replaces a data set, and leaves no staging folder.
    assert!(matches!(
        write_mantis(&out, &episodes, false),
        Err(DatasetError::Exists { .. })
    ));
    write_mantis(&out, &episodes[..1], true).unwrap();
    assert_eq!(read_mantis(&out).unwrap().len(), 1);
    let names: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
    assert!(matches!(
        write_mantis(&out, &[], true),
        Err(DatasetError::NoEpisodes(_))
    ));
}

#[test]
fn lerobot_totals_follow_the_rate() {
    let tmp = tempfile::tempdir().unwrap();
    let a = Store::open(tmp.path().join("a")).unwrap();
    demo(&a, "pour", 0.3);
    demo(&a, "stir", 0.3);
    let episodes: Vec<Episode> = a
        .list_demonstrations(None)
        .unwrap()
        .iter()
        .map(|d| Episode::from_record(d).unwrap())
        .collect();
    let s = write_lerobot(
        &tmp.path().join("l"),
        &episodes,
        &LerobotOptions::default(),
        false,
    )
    .unwrap();
    assert_eq!(
        (s.fps, s.episodes, s.frames, s.tasks.len()),
        (10.0, 2, 50, 2)
    );
    let s = write_lerobot(
        &tmp.path().join("l5"),
        &episodes,
        &LerobotOptions { fps: Some(5.0) },
        false,
    )
    .unwrap();
    assert_eq!(s.frames, 26);
    assert_eq!(s.action_names, ACTION_COLUMNS);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = write_lerobot(
            &tmp.path().join("x"),
            &episodes,
            &LerobotOptions { fps: Some(bad) },
            false,
        );
        assert!(matches!(e, Err(DatasetError::BadFps(_))));
    }
    assert!(!tmp.path().join("x").exists());
}
