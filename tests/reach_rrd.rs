//! End to end: a reach session saved with `--rerun save=FILE.rrd` is read back with the
//! rerun-sdk Python package: robot links and tool frames under `world/…` on the `sim_time`
//! timeline, and object joint states under `metrics/…`.

use std::path::PathBuf;
use std::process::Command;

fn venv_python() -> PathBuf {
    let venv = std::env::var("MANTIS_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv"));
    venv.join("bin/python")
}

#[test]
fn reach_session_rrd_holds_world_transforms() {
    let dir = std::env::temp_dir().join(format!("mantis-reach-rrd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("reach.rrd");
    let out = Command::new(env!("CARGO_BIN_EXE_mantis"))
        .arg("--rerun")
        .arg(format!("save={}", rrd.display()))
        .args([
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
        ])
        .env("MUJOCO_GL", "egl")
        .output()
        .expect("mantis runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(report["objects"][0]["object"], "drawer");

    let script =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("crates/telemetry/tests/read_rrd.py");
    let read = Command::new(venv_python())
        .arg(&script)
        .arg(&rrd)
        .output()
        .expect("python runs");
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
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
    let _ = std::fs::remove_dir_all(&dir);
}
