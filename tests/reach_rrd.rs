//! End to end: a reach session saved with `--rerun save=FILE.rrd` is read back with the
//! rerun-sdk Python package: robot links and tool frames under `world/…` on the `sim_time`
//! timeline, and object joint states under `metrics/…`. The same session, recorded in the
//! store, is exported again with `mantis store export session` and read back too. A door
//! session's live models (trajectory, model arc, prediction, BICs, force) are read back the
//! same way, with the layout (blueprint) it sends.

use std::process::Command;

mod surfaces_support;
use surfaces_support::{has_column, python_json, read_rrd};

#[test]
fn reach_session_rrd_holds_world_transforms() {
    let dir = std::env::temp_dir().join(format!("mantis-reach-rrd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("reach.rrd");
    let data_dir = dir.join("data");
    let report = run_saved(
        &rrd,
        &data_dir,
        &[
            "run",
            "reach",
            "--robot",
            "pr2",
            "--object",
            "drawer",
            "--format",
            "json",
            "--sensors",
            "head_camera,r_gripper_l_finger_tactile",
            "--sensor-rate-hz",
            "2",
        ],
    );
    assert_eq!(report["objects"][0]["object"], "drawer");

    let summary = read_rrd(&rrd);
    let entities = summary.as_object().unwrap();

    let world_transforms: Vec<_> = entities
        .iter()
        .filter(|(path, e)| {
            path.starts_with("/world/")
                && e["columns"]
                    .as_object()
                    .unwrap()
                    .keys()
                    .any(|k| k.contains("translation"))
        })
        .collect();
    assert!(
        world_transforms.len() >= 10,
        "expected robot links under /world, got {:?}",
        entities.keys().collect::<Vec<_>>()
    );
    assert!(
        entities
            .keys()
            .any(|p| p.starts_with("/metrics/s1/objects/drawer"))
    );

    // Sensors streamed on request: camera and depth images, tactile arrays.
    for (path, what) in [
        ("/sensors/s1/head_camera/rgb", "Image"),
        ("/sensors/s1/head_camera/depth_m", "DepthImage"),
        ("/sensors/s1/r_gripper_l_finger_tactile/force_n", "Tensor"),
    ] {
        let e = entities
            .get(path)
            .unwrap_or_else(|| panic!("{path} missing: {:?}", entities.keys().collect::<Vec<_>>()));
        let columns: Vec<&String> = e["columns"].as_object().unwrap().keys().collect();
        assert!(
            columns.iter().any(|c| c.contains(what)),
            "{path}: {columns:?}"
        );
        assert!(
            e["sim_time_ns"].as_array().is_some_and(|t| t.len() >= 2),
            "{path}: {e}"
        );
    }

    // The tool frame is logged over simulated time.
    let tool = entities
        .iter()
        .find(|(p, _)| p.starts_with("/world/s1/tools/"))
        .map(|(_, e)| e)
        .expect("a tool frame under /world/s1/tools");
    let times: Vec<i64> = tool["sim_time_ns"]
        .as_array()
        .expect("tool frames carry sim_time")
        .iter()
        .map(|t| t.as_i64().unwrap())
        .collect();
    assert!(times.len() >= 30, "{} tool samples", times.len());
    assert!(
        times.windows(2).all(|w| w[0] <= w[1]),
        "sim_time is monotone"
    );
    // The store kept the session: export it and read the export back.
    let store = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_mantis"))
            .env("MANTIS_DATA_DIR", &data_dir)
            .arg("store")
            .args(args)
            .output()
            .expect("mantis store runs");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, stdout, stderr) = store(&["sessions", "--format", "json"]);
    assert_eq!(code, Some(0), "{stderr}");
    let sessions: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let row = &sessions["sessions"][0];
    assert_eq!(row["status"], "completed", "{row}");
    assert_eq!(row["outcome"]["objects"][0]["object"], "drawer", "{row}");
    let id = row["id"].as_i64().unwrap().to_string();
    let export = dir.join("again.rrd");
    let to = export.display().to_string();
    let (code, _, stderr) = store(&["export", "session", &id, "--to", &to]);
    assert_eq!(code, Some(0), "{stderr}");
    // No overwrite without --force; the file is untouched.
    let len = std::fs::metadata(&export).unwrap().len();
    let (code, _, stderr) = store(&["export", "session", &id, "--to", &to]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    assert_eq!(std::fs::metadata(&export).unwrap().len(), len);

    let again = read_rrd(&export);
    let again = again.as_object().unwrap();
    let recorded = again.get("/world/s1/recorded/ee/r_arm").unwrap_or_else(|| {
        panic!(
            "no recorded tool track: {:?}",
            again.keys().collect::<Vec<_>>()
        )
    });
    assert!(
        recorded["sim_time_ns"]
            .as_array()
            .is_some_and(|t| t.len() >= 30),
        "{recorded}"
    );
    assert!(
        again.keys().any(|p| p.starts_with("/metrics/s1/q/")),
        "joint streams: {:?}",
        again.keys().collect::<Vec<_>>()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn door_session_rrd_holds_the_live_models() {
    let dir = std::env::temp_dir().join(format!("mantis-door-rrd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("door.rrd");
    let report = run_saved(
        &rrd,
        &dir.join("data"),
        &[
            "run", "door", "--robot", "cody", "--object", "drawer", "--format", "json",
        ],
    );
    assert_eq!(report["kind"], "door");
    let summary = read_rrd(&rrd);
    let entities = summary.as_object().unwrap();
    let get = |path: &str| {
        entities
            .get(path)
            .unwrap_or_else(|| panic!("{path} missing: {:?}", entities.keys().collect::<Vec<_>>()))
    };
    let has_column = |path: &str, what: &str| has_column(&summary, path, what);
    assert!(has_column("/models/s1/door/drawer/trajectory", "Points3D"));
    assert!(has_column("/models/s1/door/drawer/model", "LineStrips3D"));
    assert!(has_column(
        "/models/s1/door/drawer/prediction",
        "LineStrips3D"
    ));
    assert!(has_column(
        "/models/s1/door/drawer/equilibrium_points",
        "Points3D"
    ));
    // The BIC of the candidates and the force over simulated time.
    for path in [
        "/metrics/s1/door/drawer/bic/prismatic",
        "/metrics/s1/door/drawer/force_n",
        "/metrics/s1/door/drawer/opening",
    ] {
        assert!(
            get(path)["sim_time_ns"]
                .as_array()
                .is_some_and(|t| t.len() >= 5),
            "{path}: {}",
            get(path)
        );
    }
    // The recording carries its layout: a blueprint with the 3D view and three plots.
    let blueprint: Vec<String> = serde_json::from_value(python_json(
        &[
            "-c",
            "import json, sys\n\
             from rerun.experimental import RrdReader\n\
             r = RrdReader(sys.argv[1])\n\
             b = r.blueprints()\n\
             print(json.dumps(sorted({str(c.entity_path) for c in r.stream(store=b[0]).to_chunks()}) if b else []))",
        ],
        &rrd,
    ))
    .unwrap();
    let views = blueprint
        .iter()
        .filter(|p| p.starts_with("/view/") && p.ends_with("/ViewContents"))
        .count();
    assert_eq!(views, 4, "{blueprint:?}");
    assert!(blueprint.iter().any(|p| p == "/viewport"), "{blueprint:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `mantis ARGS` streaming to `rrd`, recording into `data_dir`; its JSON report.
fn run_saved(
    rrd: &std::path::Path,
    data_dir: &std::path::Path,
    args: &[&str],
) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_mantis"))
        .env("MANTIS_DATA_DIR", data_dir)
        .arg("--rerun")
        .arg(format!("save={}", rrd.display()))
        .args(args)
        .env("MUJOCO_GL", "egl")
        .output()
        .expect("mantis runs");
    surfaces_support::json_of(&out)
}
