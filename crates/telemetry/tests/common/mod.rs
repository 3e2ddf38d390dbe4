//! Helpers shared by the integration tests: the project venv, the rerun-sdk reader
//! script, the pip package's `rerun` binary, and a fixed set of sample events.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use mantis_telemetry::{Shape, TelemetryEvent};

/// `MANTIS_VENV`, else `<workspace>/.venv`.
pub fn venv() -> PathBuf {
    std::env::var_os("MANTIS_VENV").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv"),
        PathBuf::from,
    )
}

pub fn python() -> PathBuf {
    venv().join("bin/python")
}

/// The native viewer binary inside the rerun-sdk pip package (not the Python wrapper:
/// killing the wrapper would leave the server running).
pub fn rerun_cli() -> PathBuf {
    let lib = venv().join("lib");
    let found = std::fs::read_dir(&lib)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}; set MANTIS_VENV", lib.display()))
        .filter_map(Result::ok)
        .map(|e| e.path().join("site-packages/rerun_sdk/rerun_cli/rerun"))
        .find(|p| p.is_file());
    found.unwrap_or_else(|| panic!("no rerun_sdk/rerun_cli/rerun under {}", lib.display()))
}

/// A fresh folder for one test.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("telemetry-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A port nobody listens on right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Reads `rrd` back with the rerun-sdk Python package (tests/read_rrd.py).
pub fn read_rrd(rrd: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/read_rrd.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(rrd)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}; set MANTIS_VENV", python().display()));
    assert!(
        out.status.success(),
        "read_rrd.py failed on {}:\n{}",
        rrd.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("read_rrd.py prints JSON")
}

pub const BASE: &str = "world/pr2/base_link";
pub const SCALAR: &str = "metrics/reach/distance_m";
pub const RGB: &str = "sensors/head_camera/rgb";
pub const DEPTH: &str = "sensors/head_camera/depth";
pub const TACTILE: &str = "sensors/r_finger/tactile";

/// Transforms and scalars at three times, one of each image kind, static primitives.
pub fn sample_events() -> Vec<TelemetryEvent> {
    let mut events = Vec::new();
    for i in 0..3 {
        let t = 0.25 * i as f64;
        let half = (0.3 * i as f64) / 2.0;
        events.push(TelemetryEvent::Transform {
            entity: BASE.into(),
            sim_time_s: t,
            translation_m: [i as f64, 2.0, 3.0],
            rotation_xyzw: [0.0, 0.0, half.sin(), half.cos()],
        });
        events.push(TelemetryEvent::Scalar {
            entity: SCALAR.into(),
            sim_time_s: t,
            value: 1.5 * i as f64,
        });
    }
    let (w, h) = (4usize, 3usize);
    events.push(TelemetryEvent::ImageRgb {
        entity: RGB.into(),
        sim_time_s: 0.5,
        width: w,
        height: h,
        data: (0..w * h * 3).map(|k| k as u8).collect(),
    });
    events.push(TelemetryEvent::Depth {
        entity: DEPTH.into(),
        sim_time_s: 0.5,
        width: w,
        height: h,
        data_m: (0..w * h).map(|k| 0.5 + k as f32 * 0.25).collect(),
    });
    events.push(TelemetryEvent::Tactile {
        entity: TACTILE.into(),
        sim_time_s: 0.5,
        rows: 2,
        cols: 3,
        values: vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5],
    });
    events.push(TelemetryEvent::Points {
        entity: "world/cloud".into(),
        sim_time_s: 0.5,
        points_m: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]],
        radius_m: 0.01,
    });
    events.push(TelemetryEvent::Text {
        entity: "world/log".into(),
        sim_time_s: 0.5,
        text: "grasped".into(),
    });
    events.push(TelemetryEvent::primitive(
        format!("{BASE}/box"),
        Shape::Box {
            half_size_m: [0.3, 0.2, 0.1],
        },
        [1.0, 0.0, 0.0, 1.0],
    ));
    events.push(TelemetryEvent::Primitive {
        entity: format!("{BASE}/capsule"),
        shape: Shape::Capsule {
            radius_m: 0.05,
            half_length_m: 0.2,
        },
        rgba: [0.0, 1.0, 0.0, 1.0],
        local_translation_m: [0.0, 0.0, 1.0],
        local_rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
    });
    events.push(TelemetryEvent::primitive(
        format!("{BASE}/cylinder"),
        Shape::Cylinder {
            radius_m: 0.1,
            half_length_m: 0.4,
        },
        [0.0, 0.0, 1.0, 0.5],
    ));
    events.push(TelemetryEvent::primitive(
        format!("{BASE}/sphere"),
        Shape::Sphere { radius_m: 0.07 },
        [1.0, 1.0, 1.0, 1.0],
    ));
    events.push(TelemetryEvent::primitive(
        "world/kitchen/floor",
        Shape::Plane {
            half_size_m: [2.0, 3.0],
        },
        [0.5, 0.5, 0.5, 1.0],
    ));
    events
}

pub fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// The single vector of a one-instance component row, e.g. `[[x, y, z]]`.
pub fn vec_of(row: &serde_json::Value) -> Vec<f64> {
    let inner = row.get(0).unwrap_or(row);
    let inner = if inner.is_array() { inner } else { row };
    inner
        .as_array()
        .unwrap_or_else(|| panic!("not a list: {row}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// Checks that `summary` (the JSON of read_rrd.py) holds exactly what `sample_events` logged.
pub fn assert_sample_recording(summary: &serde_json::Value) {
    let entity = |path: &str| {
        summary.get(path).unwrap_or_else(|| {
            panic!(
                "no entity {path} in {}",
                summary
                    .as_object()
                    .unwrap()
                    .keys()
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    };
    let col = |path: &str, name: &str| {
        entity(path)["columns"]
            .get(name)
            .unwrap_or_else(|| panic!("{path} has no column {name}: {}", entity(path)["columns"]))
            .as_array()
            .unwrap()
            .clone()
    };

    let base = entity(&format!("/{BASE}"));
    assert_eq!(base["rows"], 3);
    assert_eq!(
        base["sim_time_ns"],
        serde_json::json!([0, 250_000_000, 500_000_000])
    );
    assert_eq!(
        base["has_log_time"], true,
        "the wall-clock timeline is logged too"
    );
    let translations = col(&format!("/{BASE}"), "Transform3D:translation");
    let quats = col(&format!("/{BASE}"), "Transform3D:quaternion");
    for i in 0..3 {
        assert_eq!(vec_of(&translations[i]), vec![i as f64, 2.0, 3.0]);
        let half = (0.3 * i as f64) / 2.0;
        let q = vec_of(&quats[i]);
        assert!(
            close(q[2], half.sin()) && close(q[3], half.cos()) && q[0] == 0.0,
            "{q:?}"
        );
    }

    let scalar = entity(&format!("/{SCALAR}"));
    assert_eq!(
        scalar["sim_time_ns"],
        serde_json::json!([0, 250_000_000, 500_000_000])
    );
    let values: Vec<f64> = col(&format!("/{SCALAR}"), "Scalars:scalars")
        .iter()
        .map(|r| vec_of(r)[0])
        .collect();
    assert_eq!(values, vec![0.0, 1.5, 3.0]);

    let rgb = entity(&format!("/{RGB}"));
    assert_eq!(rgb["sim_time_ns"], serde_json::json!([500_000_000]));
    let buffer = &col(&format!("/{RGB}"), "Image:buffer")[0];
    let expected_sum: usize = (0..36).sum();
    let bytes: Vec<f64> = vec_of(buffer);
    assert_eq!(bytes.len(), 36);
    assert_eq!(bytes.iter().sum::<f64>(), expected_sum as f64);

    let depth_meter = col(&format!("/{DEPTH}"), "DepthImage:meter");
    assert_eq!(vec_of(&depth_meter[0]), vec![1.0]);
    let depth_bytes = vec_of(&col(&format!("/{DEPTH}"), "DepthImage:buffer")[0]);
    assert_eq!(depth_bytes.len(), 12 * 4, "f32 depth");
    let first = f32::from_le_bytes([
        depth_bytes[0] as u8,
        depth_bytes[1] as u8,
        depth_bytes[2] as u8,
        depth_bytes[3] as u8,
    ]);
    assert_eq!(first, 0.5);

    assert!(!col(&format!("/{TACTILE}"), "Tensor:data").is_empty());

    let positions = col("/world/cloud", "Points3D:positions");
    assert_eq!(
        positions[0],
        serde_json::json!([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]])
    );
    let text = col("/world/log", "TextLog:text");
    assert_eq!(text[0], serde_json::json!(["grasped"]));

    let boxes = entity(&format!("/{BASE}/box"));
    assert_eq!(
        boxes["sim_time_ns"],
        serde_json::Value::Null,
        "primitives are static"
    );
    let half = vec_of(&col(&format!("/{BASE}/box"), "Boxes3D:half_sizes")[0]);
    assert!(
        close(half[0], 0.3) && close(half[1], 0.2) && close(half[2], 0.1),
        "{half:?}"
    );
    // The capsule is centred on its local offset: Rerun's capsule starts at its origin.
    let start = vec_of(&col(&format!("/{BASE}/capsule"), "Capsules3D:translations")[0]);
    assert!(close(start[2], 0.8), "{start:?}");
    let length = vec_of(&col(&format!("/{BASE}/capsule"), "Capsules3D:lengths")[0]);
    assert!(close(length[0], 0.4));
    let cyl = vec_of(&col(&format!("/{BASE}/cylinder"), "Cylinders3D:lengths")[0]);
    assert!(close(cyl[0], 0.8));
    let sphere = vec_of(&col(&format!("/{BASE}/sphere"), "Ellipsoids3D:half_sizes")[0]);
    assert!(close(sphere[0], 0.07) && close(sphere[2], 0.07));
    let floor = vec_of(&col("/world/kitchen/floor", "Boxes3D:half_sizes")[0]);
    assert_eq!(floor, vec![2.0, 3.0, 0.0]);
}
