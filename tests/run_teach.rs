//! End to end: `mantis run teach` learns pick-and-place from the seeded human-like
//! demonstrator and reproduces it with PR2 in MuJoCo, prints the contract's teach JSON (or
//! its table), and with `--rerun save=FILE.rrd` leaves the task in the recording, read back
//! with the rerun-sdk Python package: the demonstrations, each constraint's mean and ±σ
//! envelope and the reproduction under `models/<session>/task/`, the constraints' relevance
//! under `metrics/<session>/teach/`. The demonstrations it generated can be exported as a
//! LeRobot dataset, and one of them replayed into a recording of its own (`mantis run
//! replay`). Bad options exit 2 with one line naming them.

use std::path::PathBuf;
use std::process::Output;

mod surfaces_support;
use surfaces_support::{has_column, json_of, read_rrd};

fn data_dir(test: &str) -> PathBuf {
    std::env::temp_dir().join(format!("mantis-run-teach-{test}-{}", std::process::id()))
}

fn mantis(test: &str, args: &[&str]) -> Output {
    surfaces_support::mantis_in(&data_dir(test), args)
}

#[test]
fn teach_reports_the_contract_json_and_records_the_task() {
    let dir = data_dir("json");
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("teach.rrd");
    let r = json_of(&mantis(
        "json",
        &[
            "--rerun",
            &format!("save={}", rrd.display()),
            "run",
            "teach",
            "--task",
            "pick_place",
            "--demos",
            "4",
            "--trials",
            "2",
            "--seed",
            "1",
            "--format",
            "json",
        ],
    ));
    assert_eq!(r["kind"], "teach");
    assert_eq!(r["task"], "pick_place");
    assert_eq!(r["demos"], 4);
    assert_eq!(r["robot"], "pr2", "teach's robot is pr2 by default");
    let trials = r["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2);
    for t in trials {
        for key in [
            "seed",
            "success",
            "final_error_m",
            "min_obstacle_distance_m",
            "duration_s",
        ] {
            assert!(t.get(key).is_some(), "{key} missing: {t}");
        }
        assert!(t["min_obstacle_distance_m"].is_null(), "no obstacle: {t}");
    }
    assert!(r["success_rate"].as_f64().unwrap() >= 0.5, "{r}");
    let ok = trials.iter().find(|t| t["success"] == true).unwrap();
    assert!(ok["final_error_m"].as_f64().unwrap() < 0.05, "{ok}");

    let summary = read_rrd(&rrd);
    let has = |path: &str, what: &str| has_column(&summary, path, what);
    assert!(has("/models/s1/task/demos/0", "LineStrips3D"));
    assert!(has("/models/s1/task/mug/mean", "LineStrips3D"));
    assert!(has("/models/s1/task/table_b/minus_sigma", "LineStrips3D"));
    assert!(has("/models/s1/task/reproduction", "LineStrips3D"));
    assert!(has("/metrics/s1/teach/relevance/mug", "Scalar"));
    assert!(
        summary
            .as_object()
            .unwrap()
            .keys()
            .any(|k| k.starts_with("/world/s1/")),
        "the robot is drawn too"
    );

    // The generated demonstrations are the store's, ready for other tools.
    let out = mantis("json", &["store", "demos", "--format", "json"]);
    assert_eq!(out.status.code(), Some(0));
    let demos: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(demos["demonstrations"].as_array().unwrap().len(), 4);
    let lerobot = dir.join("lerobot");
    let out = mantis(
        "json",
        &[
            "store",
            "export-demos",
            "--task",
            "pick_place",
            "--format",
            "lerobot",
            "--to",
            lerobot.to_str().unwrap(),
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(lerobot.join("meta/info.json")).unwrap()).unwrap();
    assert_eq!(info["total_episodes"], 4);
    assert_eq!(info["codebase_version"], "v3.0");

    // One of them replayed in MuJoCo into a recording: the teacher's hand path and the
    // arm's, and the tracking error over time.
    let id = demos["demonstrations"][0]["id"]
        .as_i64()
        .unwrap()
        .to_string();
    let rrd = dir.join("replay.rrd");
    let r = json_of(&mantis(
        "json",
        &[
            "--rerun",
            &format!("save={}", rrd.display()),
            "run",
            "replay",
            "--demo",
            &id,
            "--format",
            "json",
        ],
    ));
    assert_eq!(
        (r["kind"].as_str(), r["mode"].as_str()),
        (Some("replay"), Some("hand")),
        "{r}"
    );
    assert_eq!(r["task"], "pick_place");
    assert!(r["tracking_error_median_m"].as_f64().unwrap() < 0.03, "{r}");
    let summary = read_rrd(&rrd);
    let has = |path: &str, what: &str| has_column(&summary, path, what);
    assert!(has("/models/s1/task/demos/0", "LineStrips3D"));
    assert!(has("/models/s1/task/reproduction", "LineStrips3D"));
    assert!(has("/metrics/s1/teach/replay_error_m", "Scalar"));
    let out = mantis("json", &["run", "replay"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--demo"));
}

#[test]
fn wiping_text_output_names_the_coverage_and_the_constraints() {
    let out = mantis(
        "wipe",
        &[
            "run", "teach", "--task", "wipe", "--demos", "3", "--seed", "2",
        ],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for want in [
        "teach: wipe on pr2 r_arm from 3 generated demonstrations",
        "coverage_%",
        "marker_1 tight at",
        "success rate",
    ] {
        assert!(text.contains(want), "{want} missing:\n{text}");
    }
}

#[test]
fn bad_teach_options_exit_2_naming_them() {
    let cases: [(&[&str], &str); 6] = [
        (&["run", "teach", "--task", "juggle"], "unknown task"),
        (
            &["run", "teach", "--board-scale", "1.2"],
            "teach.board_scale",
        ),
        (
            &["run", "teach", "--task", "wipe", "--swap-tables"],
            "teach.swap_tables",
        ),
        (&["run", "teach", "--demos", "0"], "teach.demos"),
        (&["run", "teach", "--scene", "kitchen"], "workshop"),
        (&["run", "teach", "--planner", "rrt"], "rrt"),
    ];
    for (args, want) in cases {
        let out = mantis("bad", args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}
