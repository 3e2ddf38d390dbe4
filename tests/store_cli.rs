//! `mantis fit --save` and `mantis store …` on the built binary with a store in a temporary
//! folder: a fitted model keeps its track and settings, exports round-trip into `mantis
//! fit`, nothing is overwritten without `--force`, a bad import stores nothing, and a
//! file that is not a store is refused without being touched.

mod surfaces_support;

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn mantis(data_dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(args)
        .env("MANTIS_DATA_DIR", data_dir)
        .output()
        .expect("run mantis")
}

/// The command succeeded (else its stderr is the failure message).
/// `mantis store export KIND ID --to PATH [--force]` against the store in `data_dir`.
fn export(data_dir: &Path, kind: &str, id: &str, to: &Path, force: bool) -> Output {
    let mut args = vec!["store", "export", kind, id, "--to", to.to_str().unwrap()];
    if force {
        args.push("--force");
    }
    mantis(data_dir, &args)
}

fn ok(out: &Output) {
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn ok_json(out: &Output) -> Value {
    ok(out);
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

#[test]
fn a_saved_fit_keeps_its_track_and_settings_and_exports_round_trip() {
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let file = surfaces_support::articulation_data("cabinet_one/001.log");
    let fit = ok_json(&mantis(
        &store,
        &[
            "fit",
            "--save",
            "--sigma-pos",
            "0.02",
            "--format",
            "json",
            &file,
        ],
    ));
    assert_eq!(fit["selected"], "revolute");
    let (track, model) = (
        fit["stored"]["track"].as_i64().unwrap(),
        fit["stored"]["model"].as_i64().unwrap(),
    );

    let models = ok_json(&mantis(&store, &["store", "models", "--format", "json"]));
    let m = &models["models"][0];
    assert_eq!(m["id"].as_i64(), Some(model));
    assert_eq!(m["kind"], "articulation");
    assert_eq!(m["track_ids"][0].as_i64(), Some(track));
    assert_eq!(m["settings"]["sigma_pos_m"], 0.02);
    assert_eq!(m["model"]["selected"], "revolute");

    // The exported track fits to the same model.
    let csv = tmp.path().join("track.csv");
    let out = export(&store, "track", &track.to_string(), &csv, false);
    ok(&out);
    let again = ok_json(&mantis(
        &store,
        &[
            "fit",
            "--sigma-pos",
            "0.02",
            "--format",
            "json",
            csv.to_str().unwrap(),
        ],
    ));
    assert_eq!(again["selected"], "revolute");
    let r = |v: &Value| v["params"]["radius"].as_f64().unwrap();
    assert!(
        (r(&again) - r(&fit)).abs() < 1e-6,
        "{} vs {}",
        r(&again),
        r(&fit)
    );

    // A model export is not overwritten without --force.
    let json_path = tmp.path().join("model.json");
    let model_id = model.to_string();
    let export_model = |force: bool| export(&store, "model", &model_id, &json_path, force);
    assert_eq!(export_model(false).status.code(), Some(0));
    std::fs::write(&json_path, "mine").unwrap();
    let out = export_model(false);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--force"));
    assert_eq!(std::fs::read_to_string(&json_path).unwrap(), "mine");
    assert_eq!(export_model(true).status.code(), Some(0));
    let exported: Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    assert_eq!(exported["model"]["selected"], "revolute", "{exported}");

    // Clusters stored as a learned prior.
    let files: Vec<String> = [
        "cabinet_one/001.log",
        "cabinet_one/002.log",
        "drawer_one/001.log",
    ]
    .iter()
    .map(|f| surfaces_support::articulation_data(f))
    .collect();
    let mut args = vec!["cluster", "--save", "kitchen", "--format", "json"];
    args.extend(files.iter().map(String::as_str));
    let clustered = ok_json(&mantis(&store, &args));
    let prior = clustered["stored"]["prior"].as_i64().unwrap();
    let priors = ok_json(&mantis(&store, &["store", "priors", "--format", "json"]));
    let p = &priors["priors"][0];
    assert_eq!(
        (p["id"].as_i64(), p["name"].as_str()),
        (Some(prior), Some("kitchen"))
    );
    let members: usize = p["clusters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["members"].as_array().unwrap().len())
        .sum();
    assert_eq!(members, 3, "{p}");
    assert_eq!(
        p["clusters"].as_array().unwrap().len(),
        clustered["clusters"].as_array().unwrap().len()
    );

    // Unknown ids are bad input.
    let out = mantis(&store, &["store", "show", "999"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("999"));
    let check = ok_json(&mantis(&store, &["store", "check", "--format", "json"]));
    assert_eq!(check["integrity"], "ok");
}

#[test]
fn real_demonstrations_import_export_and_import_again() {
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let demo = mantis_testdata::data("demonstrations/tpgmm/sample1_Data.txt");
    let import_demo = |file: &Path| {
        mantis(
            &store,
            &[
                "store",
                "import",
                "--demo",
                "--task",
                "reach",
                "--format",
                "json",
                file.to_str().unwrap(),
            ],
        )
    };
    let out = ok_json(&import_demo(&demo));
    let id = out["demonstrations"][0].as_i64().unwrap().to_string();
    let csv = tmp.path().join("demo.csv");
    let out = export(&store, "demo", &id, &csv, false);
    ok(&out);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("t,x1,x2\n"), "{}", &text[..40]);
    assert_eq!(text.lines().count(), 201, "a header and 200 steps");
    let out = import_demo(&csv);
    ok(&out);
    let demos = ok_json(&mantis(&store, &["store", "demos", "--format", "json"]));
    let demos = demos["demonstrations"].as_array().unwrap();
    assert_eq!(demos.len(), 2);
    assert_eq!(
        demos[0]["data"]["rows"], demos[1]["data"]["rows"],
        "the round trip is exact"
    );
    assert_eq!(demos[0]["data"]["t_s"], demos[1]["data"]["t_s"]);

    // A ragged row is named and stores nothing more.
    let bad = tmp.path().join("bad.csv");
    std::fs::write(&bad, "t,x1,x2\n0,1,2\n0.1,1\n").unwrap();
    let out = import_demo(&bad);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.csv") && stderr.contains("line 3"),
        "{stderr}"
    );
    let demos = ok_json(&mantis(&store, &["store", "demos", "--format", "json"]));
    assert_eq!(demos["demonstrations"].as_array().unwrap().len(), 2);
}

#[test]
fn a_bad_import_stores_nothing_and_a_foreign_file_is_left_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let store = tmp.path().join("store");
    let good = tmp.path().join("good.csv");
    std::fs::write(&good, "t,x,y,z\n0,0,0,0\n1,0.1,0,0\n2,0.2,0,0\n").unwrap();
    let bad = tmp.path().join("bad.csv");
    std::fs::write(&bad, "t,x,y,z\n0,0,0,0\n1,nan,0,0\n").unwrap();
    let out = mantis(&store, &["store", "import", good.to_str().unwrap()]);
    ok(&out);
    let out = mantis(&store, &["store", "import", bad.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("bad.csv") && stderr.contains("line 3"),
        "{stderr}"
    );
    let tracks = ok_json(&mantis(&store, &["store", "tracks", "--format", "json"]));
    let tracks = tracks["tracks"].as_array().unwrap();
    assert_eq!(tracks.len(), 1, "{tracks:?}");
    assert_eq!(tracks[0]["samples"], 3);

    // A data dir whose database is something else: refused, and not modified.
    let foreign = tmp.path().join("foreign");
    std::fs::create_dir_all(&foreign).unwrap();
    let db = foreign.join("mantis.db");
    let bytes = b"this is my thesis draft, not a database".repeat(200);
    std::fs::write(&db, &bytes).unwrap();
    let out = mantis(&foreign, &["store", "sessions"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("mantis.db"), "{stderr}");
    assert_eq!(std::fs::read(&db).unwrap(), bytes);
}
