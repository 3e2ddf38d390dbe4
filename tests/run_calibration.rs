//! End to end: `mantis run calibration` babbles Zora in the real simulator, prints the
//! contract's calibration JSON (or its tables), and with `--rerun save=FILE.rrd` leaves the
//! body schema in the recording, read back with the rerun-sdk Python package: observed and
//! predicted parts and the learned graph under `models/<session>/body_schema/`, the errors
//! under `metrics/<session>/calibration/`. Bad options exit 2 with one line naming them.

use std::path::PathBuf;
use std::process::Output;

mod surfaces_support;
use surfaces_support::{has_column, json_of, read_rrd};

fn data_dir() -> PathBuf {
    std::env::temp_dir().join(format!("mantis-run-calibration-{}", std::process::id()))
}

fn mantis(args: &[&str]) -> Output {
    surfaces_support::mantis_in(&data_dir(), args)
}

#[test]
fn calibration_reports_the_contract_json_and_records_the_body_schema() {
    let dir = data_dir();
    std::fs::create_dir_all(&dir).unwrap();
    let rrd = dir.join("calibration.rrd");
    let r = json_of(&mantis(&[
        "--rerun",
        &format!("save={}", rrd.display()),
        "run",
        "calibration",
        "--samples",
        "30",
        "--noise-pos",
        "0.01",
        "--noise-orient",
        "1",
        "--occlude",
        "arm_3_link",
        "--fault",
        "tool_change:0.1@20",
        "--format",
        "json",
    ]));
    assert_eq!(r["kind"], "calibration");
    assert_eq!(r["robot"], "zora", "calibration's robot is zora by default");
    for key in [
        "structure",
        "samples",
        "samples_to_structure",
        "observation_noise_m",
        "prediction_error_m",
        "prediction_error_deg",
        "control_error_m",
        "recoveries",
    ] {
        assert!(r.get(key).is_some(), "{key} missing: {r}");
    }
    assert_eq!(r["samples"], 30);
    let edges = r["structure"]["edges"].as_array().unwrap();
    for e in edges {
        assert!(e["parent"].is_string() && e["child"].is_string() && e["actions"].is_array());
    }
    // The hidden marker is never in the tree: a model over two joints bridges it.
    assert!(
        edges
            .iter()
            .all(|e| e["parent"] != "arm_3_link" && e["child"] != "arm_3_link"),
        "{edges:?}"
    );
    assert_eq!(
        r["diagnostics"]["never_observed"],
        serde_json::json!(["arm_3_link"])
    );
    assert!(
        edges
            .iter()
            .any(|e| e["actions"].as_array().unwrap().len() == 2),
        "{edges:?}"
    );
    assert_eq!(r["recoveries"][0]["fault"], "tool_change:0.1@20");
    assert_eq!(r["recoveries"][0]["at_sample"], 20);
    assert!(r["recoveries"][0].get("samples_to_recover").is_some());
    assert!(r["recoveries"][0]["models_sampled"].is_u64());

    let summary = read_rrd(&rrd);
    let entities = summary.as_object().unwrap();
    let has_column = |path: &str, what: &str| has_column(&summary, path, what);
    assert!(has_column("/models/s1/body_schema/observed", "Points3D"));
    assert!(has_column("/models/s1/body_schema/predicted", "Points3D"));
    assert!(has_column(
        "/models/s1/body_schema/graph/base_link-arm_1_link",
        "LineStrips3D"
    ));
    assert!(has_column(
        "/metrics/s1/calibration/prediction_error_m",
        "Scalar"
    ));
    assert!(
        entities.keys().any(|k| k.starts_with("/world/s1/")),
        "the robot is drawn too"
    );
}

#[test]
fn text_output_is_the_trials_the_schema_and_the_faults() {
    let out = mantis(&[
        "run",
        "calibration",
        "--samples",
        "20",
        "--noise-pos",
        "0.01",
        "--start",
        "nominal",
        "--fault",
        "blocked_joint:2@10",
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    for want in [
        "calibration: zora arm from nominal",
        "body schema (first trial)",
        "faults (first trial)",
        "blocked_joint:2@10",
        "prediction_mm",
    ] {
        assert!(text.contains(want), "{want} missing:\n{text}");
    }
}

#[test]
fn bad_calibration_options_exit_2_naming_them() {
    let cases: [(&[&str], &str); 7] = [
        (
            &["run", "calibration", "--robot", "pr2"],
            "no camera that sees markers",
        ),
        (
            &["run", "calibration", "--fault", "melt:1@2"],
            "unknown kind 'melt'",
        ),
        (
            &["run", "calibration", "--fault", "blocked_joint:12@3"],
            "no joint '12'",
        ),
        (
            &[
                "run",
                "calibration",
                "--samples",
                "5",
                "--fault",
                "tool_restore@9",
            ],
            "past the last",
        ),
        (&["run", "calibration", "--occlude", "12"], "no marker '12'"),
        (
            &["run", "calibration", "--noise-pos", "NaN"],
            "calibration.noise_pos_m",
        ),
        (
            &["run", "reach", "--samples", "5"],
            "belong to calibration sessions",
        ),
    ];
    for (args, says) in cases {
        let out = mantis(args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}
