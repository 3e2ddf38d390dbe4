//! `mantis store export-demos` on the built binary with a store in a temporary folder:
//! demonstrations of two tasks leave as a LeRobot v3.0 dataset that pyarrow (in the
//! project's venv, an independent reader: `tests/lerobot_check.py`) reads back with the
//! schema, row counts, episode ranges, tasks, totals and rate Mantis meant; as the Mantis
//! format they read back into a fresh store unchanged; a bad `--to` writes nothing; and
//! `delete-demo` / `trim-demo` work through the CLI and refuse what they should.

mod surfaces_support;

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use serde_json::Value;

fn mantis(data_dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(args)
        .env("MANTIS_DATA_DIR", data_dir)
        .stdin(Stdio::null())
        .output()
        .expect("run mantis")
}

fn ok(out: &Output) -> String {
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn refused(out: &Output) -> String {
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A teaching demonstration of `duration_s` sampled at about 20 Hz (jittered), the hand
/// moving 0.1 m/s along x, the gripper closing halfway, the mug still; `still` idle
/// samples at each end.
fn teaching_csv(dir: &Path, name: &str, duration_s: f64, still: usize) -> String {
    let n = (duration_s / 0.05).round() as usize;
    let mut text = String::from("t,hand.x,hand.y,hand.z,gripper,mug.x,mug.y,mug.z\n");
    let mut t_all = Vec::new();
    for k in 0..still {
        t_all.push((k as f64 * 0.05, 0.0));
    }
    let t0 = still as f64 * 0.05;
    for k in 0..=n {
        let jitter = if k == 0 || k == n {
            0.0
        } else {
            0.01 * (k as f64).sin()
        };
        let t = 0.05 * k as f64 + jitter;
        t_all.push((t0 + t, 0.1 * t));
    }
    let end = t_all.last().unwrap().0;
    for k in 1..=still {
        t_all.push((end + k as f64 * 0.05, 0.1 * duration_s));
    }
    for (t, x) in t_all {
        let g = if x > 0.05 * duration_s { 1.0 } else { 0.0 };
        writeln!(text, "{t},{x},0.2,0.9,{g},0.5,0.1,0.8").unwrap();
    }
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn import(store: &Path, task: &str, files: &[String]) -> Vec<i64> {
    let mut args = vec![
        "store", "--format", "json", "import", "--demo", "--task", task, "--robot", "zora",
    ];
    args.extend(files.iter().map(String::as_str));
    let out: Value = serde_json::from_str(&ok(&mantis(store, &args))).unwrap();
    out["demonstrations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect()
}

fn demos(store: &Path) -> Vec<Value> {
    let out: Value =
        serde_json::from_str(&ok(&mantis(store, &["store", "--format", "json", "demos"]))).unwrap();
    out["demonstrations"].as_array().unwrap().clone()
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn two_tasks_export_as_a_lerobot_dataset_that_pyarrow_reads_back() {
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let pour = import(
        &store,
        "pour the mug",
        &[
            teaching_csv(tmp.path(), "p1.csv", 2.0, 0),
            teaching_csv(tmp.path(), "p2.csv", 1.5, 0),
        ],
    );
    let wipe = import(
        &store,
        "wipe",
        &[teaching_csv(tmp.path(), "w1.csv", 1.0, 0)],
    );
    assert_eq!((pour.len(), wipe.len()), (2, 1));

    let out_dir = tmp.path().join("lerobot");
    let line = ok(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--to",
            out_dir.to_str().unwrap(),
        ],
    ));
    assert!(line.contains("3 episodes, 93 frames at 20 fps"), "{line}");

    let python = surfaces_support::venv_python();
    let check = Command::new(&python)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/lerobot_check.py"))
        .arg(&out_dir)
        .output()
        .unwrap_or_else(|e| panic!("run {} (set MANTIS_VENV): {e}", python.display()));
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    let r: Value = serde_json::from_str(stdout.trim()).unwrap();
    for (name, passed) in r["checks"].as_object().unwrap() {
        assert_eq!(passed, &Value::Bool(true), "check {name} failed: {r}");
    }
    assert_eq!(r["codebase_version"], "v3.0");
    assert_eq!(r["fps"], 20);
    assert_eq!(r["robot_type"], "zora");
    assert_eq!(
        (
            &r["total_frames"],
            &r["data_rows"],
            &r["total_episodes"],
            &r["total_tasks"]
        ),
        (
            &Value::from(93),
            &Value::from(93),
            &Value::from(3),
            &Value::from(2)
        )
    );
    assert_eq!(r["episode_lengths"], serde_json::json!([41, 31, 21]));
    assert_eq!(
        r["episode_tasks"],
        serde_json::json!([["pour the mug"], ["pour the mug"], ["wipe"]])
    );
    assert_eq!(r["tasks"], serde_json::json!(["pour the mug", "wipe"]));
    if r.get("pandas_tasks_index").is_some() {
        assert_eq!(r["pandas_tasks_index"], r["tasks"]);
    }
    assert_eq!(r["state_is_fixed_size_float32"], true);
    assert_eq!(
        r["state_names"],
        serde_json::json!([
            "hand.x", "hand.y", "hand.z", "gripper", "mug.x", "mug.y", "mug.z"
        ])
    );
    assert_eq!(
        r["action_names"],
        serde_json::json!(["hand.x", "hand.y", "hand.z", "gripper"])
    );
    let schema = &r["data_schema"];
    for (col, ty) in [
        ("timestamp", "float"),
        ("frame_index", "int64"),
        ("episode_index", "int64"),
        ("index", "int64"),
        ("task_index", "int64"),
    ] {
        assert_eq!(schema[col], ty, "{schema}");
    }
    assert!(
        schema["action"]
            .as_str()
            .unwrap()
            .starts_with("fixed_size_list<item: float>[4]")
    );
    assert_eq!(r["video_path"], Value::Null);
    for col in [
        "tasks",
        "length",
        "dataset_from_index",
        "dataset_to_index",
        "data/chunk_index",
        "stats/observation.state/mean",
    ] {
        assert!(
            r["episode_columns"]
                .as_array()
                .unwrap()
                .iter()
                .any(|c| c == col),
            "{col}"
        );
    }

    // --fps resamples; one task only.
    let ten = tmp.path().join("ten");
    let line = ok(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--task",
            "pour the mug",
            "--fps",
            "10",
            "--to",
            ten.to_str().unwrap(),
        ],
    ));
    assert!(line.contains("2 episodes, 37 frames at 10 fps"), "{line}");

    // A bad --to: an existing non-empty folder without --force writes nothing.
    let taken = tmp.path().join("taken");
    std::fs::create_dir(&taken).unwrap();
    std::fs::write(taken.join("notes.txt"), "mine").unwrap();
    let before = entries(tmp.path());
    let msg = refused(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--to",
            taken.to_str().unwrap(),
        ],
    ));
    assert!(
        msg.contains("exists and is not empty") && msg.contains("--force"),
        "{msg}"
    );
    // --force does not delete a folder that is not a data set.
    let msg = refused(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--force",
            "--to",
            taken.to_str().unwrap(),
        ],
    ));
    assert!(msg.contains("not a Mantis or LeRobot dataset"), "{msg}");
    assert_eq!(entries(&taken), ["notes.txt"]);
    assert_eq!(entries(tmp.path()), before, "no partial folder left behind");
    // ... but replaces one.
    ok(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--ids",
            &wipe[0].to_string(),
            "--force",
            "--to",
            out_dir.to_str().unwrap(),
        ],
    ));
    let info: Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(info["total_episodes"], 1);
    assert_eq!(entries(tmp.path()), before);

    // Other bad input, named.
    let generic = tmp.path().join("g.csv");
    std::fs::write(&generic, "t,x1,x2\n0,1,2\n0.1,1.5,2.5\n").unwrap();
    let g = import(&store, "scribble", &[generic.display().to_string()]);
    let mixed = tmp.path().join("mixed");
    let ids = format!("{},{}", pour[0], g[0]);
    let msg = refused(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--ids",
            &ids,
            "--to",
            mixed.to_str().unwrap(),
        ],
    ));
    assert!(msg.contains("different columns"), "{msg}");
    for (args, says) in [
        (
            vec!["--format", "lerobot", "--task", "nothing"],
            "no demonstrations",
        ),
        (vec!["--format", "lerobot", "--ids", "999"], "999 not found"),
        (vec!["--format", "lerobot", "--fps", "0"], "--fps 0"),
        (
            vec!["--format", "mantis", "--fps", "10"],
            "--fps applies to --format lerobot",
        ),
        (
            vec!["--format", "json"],
            "needs --format mantis or --format lerobot",
        ),
    ] {
        let mut a = vec!["store", "export-demos", "--to", mixed.to_str().unwrap()];
        a.extend(args);
        let msg = refused(&mantis(&store, &a));
        assert!(msg.contains(says), "{a:?}: {msg}");
    }
    assert!(!mixed.exists());
    // A generic (non-teaching) demonstration's action is its next state.
    let gen_dir = tmp.path().join("generic");
    ok(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "lerobot",
            "--task",
            "scribble",
            "--to",
            gen_dir.to_str().unwrap(),
        ],
    ));
    let info: Value =
        serde_json::from_str(&std::fs::read_to_string(gen_dir.join("meta/info.json")).unwrap())
            .unwrap();
    assert_eq!(
        info["features"]["action"]["names"],
        serde_json::json!(["x1", "x2"])
    );
    assert_eq!(info["fps"], 10);
    assert_eq!(info["robot_type"], "zora");
}

#[test]
fn the_mantis_format_reads_back_into_a_fresh_store_unchanged() {
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    import(
        &store,
        "pour",
        &[teaching_csv(tmp.path(), "p1.csv", 2.0, 0)],
    );
    import(
        &store,
        "wipe",
        &[teaching_csv(tmp.path(), "w1.csv", 1.0, 0)],
    );
    let tp = tmp.path().join("demo_Data.txt");
    std::fs::write(
        &tp,
        "0,0.01,0.02\n1.25,-3.5e-7,2\n0.1,0.2,0.30000000000000004\n",
    )
    .unwrap();
    import(&store, "tpgmm", &[tp.display().to_string()]);
    let dir = tmp.path().join("archive");
    let line = ok(&mantis(
        &store,
        &[
            "store",
            "export-demos",
            "--format",
            "mantis",
            "--to",
            dir.to_str().unwrap(),
        ],
    ));
    assert!(line.contains("3 episodes"), "{line}");
    assert_eq!(
        entries(&dir),
        [
            "episode_000000.csv",
            "episode_000001.csv",
            "episode_000002.csv",
            "manifest.json"
        ]
    );
    let manifest: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["format"], "mantis-demonstrations");
    assert_eq!(manifest["version"], 1);
    assert_eq!(
        manifest["episodes"][2]["columns"],
        serde_json::json!(["x1", "x2"])
    );

    let fresh = tmp.path().join("fresh");
    for path in [dir.clone(), dir.join("manifest.json")] {
        let out = ok(&mantis(
            &fresh,
            &["store", "import", "--demo", path.to_str().unwrap()],
        ));
        assert!(out.contains("3 episodes"), "{out}");
    }
    let (a, b) = (demos(&store), demos(&fresh));
    assert_eq!(b.len(), 6);
    for (i, x) in a.iter().enumerate() {
        for y in [&b[i], &b[i + 3]] {
            for key in ["columns", "t_s", "rows"] {
                assert_eq!(x["data"][key], y["data"][key], "{key} of {i}");
            }
            assert_eq!((&x["task"], &x["robot"]), (&y["task"], &y["robot"]));
        }
    }

    // A newer version or a broken manifest is refused and stores nothing.
    let text = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    std::fs::write(
        dir.join("manifest.json"),
        text.replace("\"version\": 1", "\"version\": 2"),
    )
    .unwrap();
    let msg = refused(&mantis(
        &fresh,
        &["store", "import", "--demo", dir.to_str().unwrap()],
    ));
    assert!(msg.contains("version 2, newer"), "{msg}");
    std::fs::write(dir.join("manifest.json"), &text).unwrap();
    std::fs::write(dir.join("episode_000001.csv"), "t,x\n0,1\n").unwrap();
    let msg = refused(&mantis(
        &fresh,
        &["store", "import", "--demo", dir.to_str().unwrap()],
    ));
    assert!(msg.contains("episode_000001.csv"), "{msg}");
    assert_eq!(demos(&fresh).len(), 6);
}

#[test]
fn delete_and_trim_through_the_cli() {
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let pour = import(
        &store,
        "pour",
        &[
            teaching_csv(tmp.path(), "p1.csv", 1.0, 6),
            teaching_csv(tmp.path(), "p2.csv", 1.0, 3),
        ],
    );
    let wipe = import(&store, "wipe", &[teaching_csv(tmp.path(), "w.csv", 1.0, 0)]);

    // trim: dry run changes nothing, then the real one.
    let out = ok(&mantis(
        &store,
        &[
            "store",
            "trim-demo",
            &pour[0].to_string(),
            &pour[1].to_string(),
            "--dry-run",
        ],
    ));
    assert!(
        out.contains("would remove 6 frames at the front, 6 at the back (33 -> 21 frames)"),
        "{out}"
    );
    assert!(
        out.contains("would remove 3 frames at the front, 3 at the back (27 -> 21 frames)"),
        "{out}"
    );
    assert_eq!(
        demos(&store)[0]["data"]["t_s"].as_array().unwrap().len(),
        33
    );
    let out = ok(&mantis(
        &store,
        &["store", "trim-demo", &pour[0].to_string()],
    ));
    assert!(
        out.contains("removed 6 frames at the front, 6 at the back"),
        "{out}"
    );
    assert_eq!(
        demos(&store)[0]["data"]["t_s"].as_array().unwrap().len(),
        21
    );
    let msg = refused(&mantis(&store, &["store", "trim-demo", "77"]));
    assert!(msg.contains("77 not found"), "{msg}");
    let msg = refused(&mantis(
        &store,
        &["store", "trim-demo", "1", "--speed-threshold=-1"],
    ));
    assert!(msg.contains("--speed-threshold"), "{msg}");

    // delete: no terminal, no --yes: refused; bad ids: nothing deleted; no delete-all.
    let all = demos(&store).len();
    let msg = refused(&mantis(
        &store,
        &["store", "delete-demo", &wipe[0].to_string()],
    ));
    assert!(
        msg.contains("--yes") && msg.contains("not a terminal"),
        "{msg}"
    );
    let msg = refused(&mantis(
        &store,
        &["store", "delete-demo", &wipe[0].to_string(), "999", "--yes"],
    ));
    assert!(msg.contains("999 not found"), "{msg}");
    for args in [
        vec!["--yes"],
        vec!["--all", "--yes"],
        vec!["--task", "pour", "--yes"],
    ] {
        let mut a = vec!["store", "delete-demo"];
        a.extend(args);
        let out = mantis(&store, &a);
        assert_eq!(out.status.code(), Some(2), "{a:?}");
    }
    assert_eq!(demos(&store).len(), all);
    let out = ok(&mantis(
        &store,
        &["store", "delete-demo", &wipe[0].to_string(), "--yes"],
    ));
    assert!(
        out.contains(&format!("deleted demonstration {} (task wipe", wipe[0])),
        "{out}"
    );
    let out = ok(&mantis(
        &store,
        &["store", "delete-demo", "--task", "pour", "--all", "--yes"],
    ));
    assert_eq!(out.lines().count(), 2, "{out}");
    assert!(demos(&store).is_empty());
}
