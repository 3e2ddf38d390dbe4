//! Golden files for the JSON the CLI prints (`fit`, `structure`, `cluster`, `run reach`):
//! each command's output is compared with `tests/golden/NAME.json`, numbers within a
//! relative 1e-3, strings, booleans and keys exactly. Values that legitimately change from
//! run to run (paths of the data folder, wall-clock durations, store ids, simulated
//! distances) are compared by type only; see [`VOLATILE`]. `MANTIS_BLESS=1 cargo test -p
//! mantis --test golden` rewrites the files from the current output; review the diff.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// Keys whose values are compared by JSON type only.
const VOLATILE: &[&str] = &[
    // wall-clock time and store ids
    "duration_s",
    "wall_s",
    "elapsed_s",
    "record",
    // the simulated hand stops within the tolerance, not at one exact spot
    "distance_m",
    "outward",
];

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn data(rel: &str) -> String {
    mantis_testdata::data(Path::new("articulation").join(rel))
        .display()
        .to_string()
}

fn mantis_json(args: &[&str]) -> Value {
    let store = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(args)
        .env("MANTIS_DATA_DIR", store.path())
        .env("MUJOCO_GL", "egl")
        .output()
        .expect("run mantis");
    assert!(
        out.status.success(),
        "mantis {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "mantis {args:?}: {e}: {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

/// Where `actual` departs from `golden`, as `path: why` lines.
fn differences(path: &str, golden: &Value, actual: &Value, out: &mut Vec<String>) {
    let key = path.rsplit(['.', '[']).next().unwrap_or_default();
    if VOLATILE.contains(&key) {
        if std::mem::discriminant(golden) != std::mem::discriminant(actual) {
            out.push(format!("{path}: type changed: {golden} -> {actual}"));
        }
        return;
    }
    match (golden, actual) {
        (Value::Object(g), Value::Object(a)) => {
            for (k, gv) in g {
                match a.get(k) {
                    Some(av) => differences(&format!("{path}.{k}"), gv, av, out),
                    None => out.push(format!("{path}.{k}: missing")),
                }
            }
            for k in a.keys().filter(|k| !g.contains_key(*k)) {
                out.push(format!("{path}.{k}: new key"));
            }
        }
        (Value::Array(g), Value::Array(a)) => {
            if g.len() == a.len() {
                for (i, (gv, av)) in g.iter().zip(a).enumerate() {
                    differences(&format!("{path}[{i}]"), gv, av, out);
                }
            } else {
                out.push(format!("{path}: {} items, golden has {}", a.len(), g.len()));
            }
        }
        (Value::Number(g), Value::Number(a)) => {
            let (g, a) = (g.as_f64().unwrap(), a.as_f64().unwrap());
            if (g - a).abs() > 1e-3 * g.abs().max(a.abs()) + 1e-9 {
                out.push(format!("{path}: {a}, golden {g}"));
            }
        }
        _ if golden == actual => {}
        _ => out.push(format!("{path}: {actual}, golden {golden}")),
    }
}

fn check(name: &str, actual: &Value) {
    let file = golden_dir().join(format!("{name}.json"));
    if std::env::var_os("MANTIS_BLESS").is_some() {
        let text = serde_json::to_string_pretty(actual).unwrap() + "\n";
        std::fs::write(&file, text).unwrap();
        return;
    }
    let text = std::fs::read_to_string(&file).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run with MANTIS_BLESS=1 to create it",
            file.display()
        )
    });
    let golden: Value = serde_json::from_str(&text).unwrap();
    let mut diffs = Vec::new();
    differences("", &golden, actual, &mut diffs);
    assert!(
        diffs.is_empty(),
        "{name} differs from {} (MANTIS_BLESS=1 rewrites it):\n{}",
        file.display(),
        diffs.join("\n")
    );
}

#[test]
fn fit_of_a_real_door_and_drawer() {
    for (name, file) in [
        ("fit_cabinet_door", "cabinet_one/001.log"),
        ("fit_drawer", "drawer_one/001.log"),
    ] {
        check(
            name,
            &mantis_json(&["fit", "--format", "json", &data(file)]),
        );
    }
}

#[test]
fn structure_of_two_drawers() {
    let csv = golden_dir().join("two_drawers.csv");
    check(
        "structure_two_drawers",
        &mantis_json(&[
            "structure",
            "--format",
            "json",
            "--sigma-pos",
            "0.005",
            csv.to_str().unwrap(),
        ]),
    );
}

#[test]
fn cluster_of_doors_and_drawers() {
    let files: Vec<String> = [
        "cabinet_one/001.log",
        "drawer_one/001.log",
        "cabinet_one/002.log",
        "drawer_one/002.log",
    ]
    .iter()
    .map(|f| data(f))
    .collect();
    let mut args = vec!["cluster", "--format", "json", "--sigma-pos", "0.05"];
    args.extend(files.iter().map(String::as_str));
    let mut v = mantis_json(&args);
    // The data set may live anywhere: members are compared by their path inside it.
    let root = data("");
    for c in v["clusters"].as_array_mut().unwrap() {
        for m in c["members"].as_array_mut().unwrap() {
            let inside = m
                .as_str()
                .and_then(|m| m.strip_prefix(&root))
                .unwrap_or_else(|| panic!("member {m} is not one of the inputs"))
                .trim_start_matches('/')
                .to_owned();
            *m = Value::String(inside);
        }
    }
    check("cluster_doors_and_drawers", &v);
}

#[test]
fn run_reach_on_every_robot() {
    for robot in ["pr2", "cody", "zora"] {
        let v = mantis_json(&["run", "reach", "--robot", robot, "--format", "json"]);
        check(&format!("run_reach_{robot}"), &v);
    }
}
