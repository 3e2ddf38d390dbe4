//! End to end: `mantis run reach` drives the real simulator through the engine and reports
//! every kitchen handle; `--trials N --seed S` runs N trials with seeds S, S+1, …; the text
//! report is a table in millimetres; bad names exit 2 with the valid names listed. `mantis
//! run door` opens objects and reports the contract's door JSON; `--scene procedural` gives
//! every trial's seed its own generated mechanism, named in the trial.

use std::process::{Command, Output};

mod surfaces_support;
use surfaces_support::json_of;

/// One store per test process, so runs never touch the user's data folder.
fn data_dir() -> std::path::PathBuf {
    std::env::temp_dir().join(format!("mantis-run-reach-data-{}", std::process::id()))
}

fn mantis(args: &[&str]) -> Output {
    surfaces_support::mantis_in(&data_dir(), args)
}

fn reach_json(robot: &str) -> serde_json::Value {
    json_of(&mantis(&[
        "run", "reach", "--robot", robot, "--format", "json",
    ]))
}

/// The CONTRACT's kitchen objects, each reached within 2 cm.
fn assert_every_object_reached(r: &serde_json::Value, robot: &str) {
    assert_eq!(r["kind"], "reach");
    assert_eq!(r["robot"], robot);
    assert_eq!(r["scene"], "kitchen");
    let objects = r["objects"].as_array().unwrap();
    for name in [
        "cabinet_door_left",
        "cabinet_door_right",
        "dishwasher_door",
        "drawer",
        "sliding_door",
        "fridge_door",
        "dishwasher_tray",
        "microwave_door",
    ] {
        let o = objects
            .iter()
            .find(|o| o["object"] == name)
            .unwrap_or_else(|| panic!("{name} missing from {r}"));
        let d = o["distance_m"].as_f64().unwrap();
        assert!(
            o["reached"] == true && d <= 0.02,
            "{robot} did not reach {name}: {o}"
        );
    }
}

#[test]
fn pr2_reaches_every_kitchen_handle() {
    assert_every_object_reached(&reach_json("pr2"), "pr2");
}

#[test]
fn zora_reaches_every_kitchen_handle() {
    assert_every_object_reached(&reach_json("zora"), "zora");
}

/// Cody has no gripper: the hook's cradle (`r_hook_tip`) must take each bar, which enters
/// over the hook's lip, so every handle is approached in the hook's own plane.
#[test]
fn cody_hooks_every_kitchen_handle() {
    let r = reach_json("cody");
    assert_every_object_reached(&r, "cody");
    for o in r["objects"].as_array().unwrap() {
        assert_eq!(o["arm"], "r_arm", "the hook arm, not the bare wrist: {o}");
        assert_eq!(o["approach"], "hook", "{o}");
    }
}

#[test]
fn text_output_is_a_table_of_objects() {
    let out = mantis(&["run", "reach", "--robot", "pr2", "--object", "drawer"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    let heading = stdout.lines().find(|l| l.starts_with("object")).unwrap();
    let columns: Vec<&str> = heading.split_whitespace().collect();
    assert_eq!(
        columns,
        [
            "object",
            "distance_mm",
            "reached",
            "arm",
            "approach",
            "outward_deg",
            "note"
        ],
        "{stdout}"
    );
    let row = stdout.lines().find(|l| l.starts_with("drawer")).unwrap();
    let cells: Vec<&str> = row.split_whitespace().collect();
    let distance_mm: f64 = cells[1].parse().unwrap();
    assert!((0.0..=20.0).contains(&distance_mm), "{stdout}");
    assert_eq!(
        cells[1],
        format!("{distance_mm:.1}"),
        "one decimal: {stdout}"
    );
    assert_eq!(cells[2], "yes", "{stdout}");
    assert!(cells[5].parse::<i32>().is_ok(), "whole degrees: {stdout}");
    assert!(stdout.contains("1/1 reached (tolerance 20 mm)"), "{stdout}");
}

#[test]
fn trials_run_with_consecutive_seeds() {
    let out = mantis(&[
        "run", "reach", "--object", "drawer", "--trials", "2", "--seed", "3", "--format", "json",
    ]);
    let r = json_of(&out);
    let trials = r["trials"].as_array().unwrap_or_else(|| panic!("{r}"));
    let seeds: Vec<u64> = trials.iter().map(|t| t["seed"].as_u64().unwrap()).collect();
    assert_eq!(seeds, [3, 4], "{r}");
    assert_eq!(r["objects"], trials[0]["objects"], "{r}");
    for t in trials {
        assert_eq!(t["objects"][0]["object"], "drawer", "{t}");
        assert_eq!(t["objects"][0]["reached"], true, "{t}");
    }
}

#[test]
fn bad_names_exit_2_listing_the_valid_ones() {
    let cases: [(&[&str], &str); 10] = [
        (&["run", "fly"], "reach, door"),
        (&["run", "teleop"], "reach, door"),
        (&["run", "door", "--handle-noise=-1"], "door.handle_noise_m"),
        (&["run", "reach", "--trials", "0"], "trials"),
        (&["run", "reach", "--robot", "r2d2"], "pr2, cody, zora"),
        (&["run", "reach", "--scene", "garage"], "kitchen"),
        (&["run", "reach", "--object", "oven"], "dishwasher_door"),
        (&["run", "reach", "--scene", "procedural-x"], "whole number"),
        (&["run", "reach", "--scene", "procedural-1-bent"], "bent"),
        (
            &["run", "door", "--scene", "procedural", "--object", "drawer"],
            "`mechanism`",
        ),
    ];
    for (args, listed) in cases {
        let out = mantis(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(listed), "{args:?}: {stderr}");
        assert!(
            !stderr.contains("panicked") && !stderr.contains("Traceback"),
            "{stderr}"
        );
    }
    let out = mantis(&["--rerun", "sideways", "run", "reach"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn a_missing_python_env_is_one_line_with_the_fix() {
    let out = Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(["run", "reach", "--object", "drawer"])
        .env("MANTIS_VENV", "/nonexistent/mantis-venv")
        .env("MANTIS_DATA_DIR", data_dir())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("scripts/dev setup"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn run_door_pulls_the_drawer_and_reports_the_contract_json() {
    let out = mantis(&[
        "run", "door", "--robot", "cody", "--object", "drawer", "--trials", "2", "--seed", "5",
        "--format", "json",
    ]);
    let r = json_of(&out);
    assert_eq!(
        (r["kind"].as_str(), r["robot"].as_str()),
        (Some("door"), Some("cody"))
    );
    let trials = r["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2, "{r}");
    for (t, seed) in trials.iter().zip([5, 6]) {
        assert_eq!(t["seed"], seed);
        assert_eq!(t["object"], "drawer");
        assert_eq!(t["opened_unit"], "m");
        for key in [
            "success",
            "opened",
            "opened_fraction",
            "model",
            "radius_error_m",
            "axis_error_deg",
            "model_error_m",
            "duration_s",
            "failure",
        ] {
            assert!(t.get(key).is_some(), "{key} missing: {t}");
        }
    }
    assert!(r["success_rate"].as_f64().unwrap() >= 0.5, "{r}");
    // Text: the table with the opening in centimetres.
    let out = mantis(&[
        "run",
        "door",
        "--robot",
        "cody",
        "--object",
        "drawer",
        "--no-priors",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.starts_with("door: cody in kitchen"), "{text}");
    assert!(
        text.lines()
            .any(|l| l.starts_with("drawer") && l.contains(" cm ")),
        "{text}"
    );
}

#[test]
fn door_trials_shard_run_as_jobs_and_merge_into_one_summary() {
    let seeds = |r: &serde_json::Value| -> Vec<u64> {
        r["trials"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t["seed"].as_u64().unwrap())
            .collect()
    };
    let base = [
        "run",
        "door",
        "--robot",
        "cody",
        "--object",
        "drawer",
        "--no-priors",
    ];
    let with = |extra: &[&str]| -> Vec<String> {
        base.iter().chain(extra).map(ToString::to_string).collect()
    };
    let run = |args: Vec<String>| mantis(&args.iter().map(String::as_str).collect::<Vec<_>>());
    // Two slices of three trials from seed 10: 10 | 11, 12.
    let first = json_of(&run(with(&[
        "--trials", "3", "--seed", "10", "--shard", "1/2", "--format", "json",
    ])));
    let second = json_of(&run(with(&[
        "--trials", "3", "--seed", "10", "--shard", "2/2", "--format", "json",
    ])));
    assert_eq!((seeds(&first), seeds(&second)), (vec![10], vec![11, 12]));
    let dir = std::env::temp_dir().join(format!("mantis-door-shards-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (dir.join("a.json"), dir.join("b.json"));
    std::fs::write(&a, first.to_string()).unwrap();
    std::fs::write(&b, second.to_string()).unwrap();
    let merged = json_of(&mantis(&[
        "run",
        "door",
        "--merge",
        b.to_str().unwrap(),
        a.to_str().unwrap(),
        "--format",
        "json",
    ]));
    assert_eq!(seeds(&merged), [10, 11, 12]);
    assert_eq!(merged["kind"], "door");
    // The same three trials as two local jobs: the same seeds and outcomes.
    let jobs = json_of(&run(with(&[
        "--trials", "3", "--seed", "10", "--jobs", "2", "--format", "json",
    ])));
    assert_eq!(seeds(&jobs), [10, 11, 12]);
    let outcome = |r: &serde_json::Value| -> Vec<(bool, String)> {
        r["trials"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| (t["success"].as_bool().unwrap(), t["model"].to_string()))
            .collect()
    };
    assert_eq!(outcome(&jobs), outcome(&merged));
    // Bad batches are named.
    for (args, listed) in [
        (with(&["--shard", "3/2"]), "K/N"),
        (with(&["--trials", "2", "--shard", "1/3"]), "cannot be cut"),
        (
            vec!["run".into(), "reach".into(), "--jobs".into(), "2".into()],
            "door",
        ),
        (
            vec![
                "run".into(),
                "door".into(),
                "--merge".into(),
                "/nonexistent.json".into(),
            ],
            "nonexistent",
        ),
    ] {
        let out = run(args.clone());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(listed), "{args:?}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn procedural_door_trials_each_meet_the_mechanism_their_seed_generates() {
    let out = mantis(&[
        "run",
        "door",
        "--robot",
        "cody",
        "--scene",
        "procedural",
        "--trials",
        "2",
        "--seed",
        "40",
        "--no-priors",
        "--format",
        "json",
    ]);
    let r = json_of(&out);
    assert_eq!(
        (r["kind"].as_str(), r["scene"].as_str()),
        (Some("door"), Some("procedural"))
    );
    let trials = r["trials"].as_array().unwrap();
    assert_eq!(trials.len(), 2, "{r}");
    for (t, seed) in trials.iter().zip([40, 41]) {
        assert_eq!(t["seed"], seed);
        assert_eq!(t["object"], "mechanism");
        let m = &t["mechanism"];
        assert_eq!(m["scene"], format!("procedural-{seed}"), "{t}");
        assert!(m["kind"].is_string() && m["handle"].is_object(), "{t}");
        // Opened is scored in the mechanism's own units.
        let unit = if m["kind"] == "cabinet_door" {
            "rad"
        } else {
            "m"
        };
        assert_eq!(t["opened_unit"], unit, "{t}");
    }
    // Two seeds, two different mechanisms.
    assert_ne!(trials[0]["mechanism"], trials[1]["mechanism"]);
}
