//! End-to-end tests of `mantis fit`, `mantis structure` and `mantis cluster` on the built
//! binary: formats, JSON keys, exit codes and one-line errors (CONTRACT.md).

mod surfaces_support;

use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output};

fn mantis(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(args)
        .env(
            "MANTIS_DATA_DIR",
            std::env::temp_dir().join("mantis-articulation-cli-data"),
        )
        .output()
        .expect("run mantis")
}

use surfaces_support::articulation_data as data;

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mantis-articulation-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::File::create(&p)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    p
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("valid JSON on stdout")
}

fn assert_bad_input(out: &Output, needles: &[&str]) {
    assert_eq!(
        out.status.code(),
        Some(2),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "'{n}' missing from: {err}");
    }
}

#[test]
fn fit_json_has_the_contract_keys_and_selects_revolute_for_a_cabinet_door() {
    let v = json(&mantis(&[
        "fit",
        "--format",
        "json",
        &data("cabinet_one/001.log"),
    ]));
    assert_eq!(v["selected"], "revolute");
    assert_eq!(v["dofs"], 1);
    let p = &v["params"];
    assert_eq!(p["axis_point"].as_array().unwrap().len(), 3);
    let dir: Vec<f64> = p["axis_dir"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((dir.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    let r = p["radius"].as_f64().unwrap();
    assert!((0.3..0.5).contains(&r), "{r}");
    let range = v["config_range"].as_array().unwrap();
    assert!(range[1].as_f64().unwrap() - range[0].as_f64().unwrap() > 1.0);
    for c in v["candidates"].as_array().unwrap() {
        for key in [
            "model",
            "bic",
            "log_likelihood",
            "params_count",
            "outlier_ratio",
            "pos_error_m",
            "orient_error_deg",
        ] {
            assert!(c.get(key).is_some(), "{key} missing in {c}");
        }
    }
}

#[test]
fn fit_drawer_is_prismatic_and_text_output_names_the_model() {
    let v = json(&mantis(&[
        "fit",
        "--format",
        "json",
        &data("drawer_one/001.log"),
    ]));
    assert_eq!(v["selected"], "prismatic");
    assert_eq!(v["params"]["axis_dir"].as_array().unwrap().len(), 3);
    let out = mantis(&["fit", &data("drawer_one/001.log")]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("selected: prismatic"), "{text}");
    assert!(text.contains("BIC"), "{text}");
}

#[test]
fn fit_options_models_and_sigmas() {
    let v = json(&mantis(&[
        "fit",
        "--format",
        "json",
        "--models",
        "rigid,prismatic",
        "--sigma-pos",
        "0.05",
        "--sigma-orient",
        "5",
        &data("cabinet_one/001.log"),
    ]));
    let names: Vec<&str> = v["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["model"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["rigid", "prismatic"]);
    let out = mantis(&["fit", "--models", "door", &data("cabinet_one/001.log")]);
    assert_bad_input(&out, &["door"]);
}

#[test]
fn full_pose_csv_with_header() {
    // A door: rotation about z at 0.5 m radius, with orientation.
    let mut text = String::from("t,x,y,z,qx,qy,qz,qw\n");
    for i in 0..40 {
        let a = i as f64 * 0.04;
        let (s, c) = ((0.5 * a).sin(), (0.5 * a).cos());
        writeln!(
            text,
            "{},{},{},0.8,0,0,{s},{c}",
            i as f64 * 0.1,
            0.5 * a.cos(),
            0.5 * a.sin()
        )
        .unwrap();
    }
    let p = temp_file("door.csv", &text);
    let v = json(&mantis(&["fit", "--format", "json", p.to_str().unwrap()]));
    assert_eq!(v["selected"], "revolute");
    assert!((v["params"]["radius"].as_f64().unwrap() - 0.5).abs() < 0.01);
}

#[test]
fn bad_input_names_file_line_and_field() {
    let p = temp_file("nan.log", "0 0 0\n0.1 0 0\n0.2 nan 0\n");
    assert_bad_input(
        &mantis(&["fit", p.to_str().unwrap()]),
        &["nan.log", "line 3", "field y"],
    );
    let p = temp_file("ragged.log", "0 0 0\n0.1 0\n");
    assert_bad_input(
        &mantis(&["fit", p.to_str().unwrap()]),
        &["ragged.log", "line 2"],
    );
    let p = temp_file("quat.log", "0 0 0 0 0 0 1\n0.1 0 0 0 0 0 3\n");
    assert_bad_input(
        &mantis(&["fit", p.to_str().unwrap()]),
        &["line 2", "quaternion"],
    );
    let p = temp_file("empty.log", "# nothing\n");
    assert_bad_input(
        &mantis(&["fit", p.to_str().unwrap()]),
        &["empty.log", "no observations"],
    );
    let p = temp_file("order.csv", "y,x,z\n0,0,0\n");
    assert_bad_input(
        &mantis(&["fit", p.to_str().unwrap()]),
        &["order.csv", "line 1", "wrong order"],
    );
    assert_bad_input(
        &mantis(&["fit", "/nonexistent/track.log"]),
        &["/nonexistent/track.log"],
    );
    let p = temp_file("few.log", "0 0 0\n0.1 0 0\n");
    assert_bad_input(
        &mantis(&["fit", "--models", "revolute", p.to_str().unwrap()]),
        &["few.log", "revolute"],
    );
}

#[test]
fn too_few_samples_mark_candidates_not_applicable() {
    let p = temp_file("two.log", "0 0 0\n0.1 0 0\n");
    let v = json(&mantis(&["fit", "--format", "json", p.to_str().unwrap()]));
    let rev = v["candidates"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["model"] == "revolute")
        .unwrap();
    assert_eq!(rev["applicable"], false);
}

#[test]
fn structure_of_a_cabinet_with_two_drawers() {
    let mut text = String::from("t,part,x,y,z\n");
    for k in 0..40 {
        let (a, b) = if k < 20 {
            (0.0, 0.02 * k as f64)
        } else {
            (0.02 * (k - 20) as f64, 0.4)
        };
        let t = k as f64 * 0.1;
        writeln!(
            text,
            "{t},body,0,0,0\n{t},drawer_top,{a},0,0.8\n{t},drawer_low,{b},0.001,0.4"
        )
        .unwrap();
    }
    let p = temp_file("cabinet.csv", &text);
    let v = json(&mantis(&[
        "structure",
        "--format",
        "json",
        "--sigma-pos",
        "0.005",
        p.to_str().unwrap(),
    ]));
    let edges = v["edges"].as_array().unwrap();
    assert_eq!(edges.len(), 2);
    for e in edges {
        assert_eq!(e["model"], "prismatic");
        for key in ["parent", "child", "bic"] {
            assert!(e.get(key).is_some());
        }
    }
    assert_eq!(v["dofs"], 2);
    assert_eq!(v["loop"], false);
    // One thread gives the same document as every core.
    let one = json(&mantis(&[
        "structure",
        "--format",
        "json",
        "--sigma-pos",
        "0.005",
        "--threads",
        "1",
        p.to_str().unwrap(),
    ]));
    assert_eq!(one, v);
    let bad = temp_file("bad_structure.csv", "part,t,x,y,z\nbody,0,0,0,0\n");
    assert_bad_input(
        &mantis(&["structure", bad.to_str().unwrap()]),
        &["line 1", "header"],
    );
}

#[test]
fn cluster_groups_runs_of_the_same_object() {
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
    let v = json(&mantis(&args));
    let clusters = v["clusters"].as_array().unwrap();
    assert_eq!(clusters.len(), 2, "{v}");
    for c in clusters {
        let members: Vec<&str> = c["members"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m.as_str().unwrap())
            .collect();
        let doors = members.iter().filter(|m| m.contains("cabinet_one")).count();
        assert!(
            doors == 0 || doors == members.len(),
            "mixed cluster {members:?}"
        );
        assert!(c.get("params").is_some() && c.get("model").is_some());
    }
}

/// `mantis bench articulation` prints every reproduction table beside the thesis's numbers and
/// writes one SVG per figure; bad options exit 2 with a line naming them.
#[test]
fn bench_articulation_prints_tables_and_writes_figures() {
    let dir = std::env::temp_dir().join(format!("mantis-bench-plots-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = mantis(&[
        "bench",
        "articulation",
        "--quick",
        "--runs",
        "2",
        "--plots",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for heading in [
        "Table 4.2",
        "Outlier sweep",
        "Noise sweep",
        "Fig. 4.24",
        "Fig. 4.25",
        "Fig. 4.26",
        "Fig. 4.15",
        "Fig. 4.18",
        "full enumeration (ms)",
        "82.6 %",
    ] {
        assert!(text.contains(heading), "{heading} missing from:\n{text}");
    }
    let figures = [
        ("fig_4_15_priors.svg", "with learned priors"),
        ("fig_4_18_loop_quality.svg", "neighbourhood search"),
        ("fig_4_18_loop_time.svg", "full enumeration"),
        ("fig_4_20_noise.svg", "gp (roll-up door)"),
        ("fig_4_21_outlier_ratio.svg", "estimated"),
        ("fig_4_22_outlier_error.svg", "revolute"),
        ("fig_4_23_convergence.svg", "observations n"),
        ("fig_4_24_runtime.svg", "all candidates"),
        ("fig_4_25_rollup_sequence.svg", "prismatic"),
        ("fig_4_26_sigma_sweep.svg", "thesis"),
    ];
    for (file, expect) in figures {
        let svg = std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{file}"
        );
        assert!(svg.contains(expect), "{file} lacks {expect}");
        assert!(
            svg.contains("<polyline") || svg.contains("<line"),
            "{file} draws nothing"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);

    for (args, expect) in [
        (vec!["--runs", "0"], "--runs"),
        (vec!["--plots"], "--plots needs a directory"),
        (
            vec!["--plots", "/tmp/x", "--no-plots"],
            "exclude each other",
        ),
        (vec!["--fast"], "unknown option --fast"),
    ] {
        let mut full = vec!["bench", "articulation"];
        full.extend(args.iter().copied());
        let out = mantis(&full);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(expect), "{args:?}: {err}");
    }
}
