//! The OpenAPI document as independent tools read it (both pinned in
//! `python/requirements.lock`): `openapi-spec-validator` must accept the document a real
//! `mantis serve` serves, `openapi-python-client` must generate a client from it with a
//! module for every operation and no warning, and that generated client must drive a real
//! session (`tests/openapi_client.py`: PR2 teleop in the kitchen, MuJoCo running).

mod surfaces_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;
use surfaces_support::{Client, Server};

fn venv_bin(name: &str) -> PathBuf {
    let venv = std::env::var("MANTIS_VENV").map_or_else(
        |_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv"),
        PathBuf::from,
    );
    venv.join("bin").join(name)
}

fn run(cmd: &mut Command, what: &str) -> String {
    let out: Output = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what} runs (scripts/dev setup installs it): {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{what} failed:\n{text}");
    text
}

/// The generated package's module of each operation: `api/<tag>/<operation_id>.py`.
fn operations(doc: &Value) -> Vec<(String, String)> {
    let mut ops = Vec::new();
    for item in doc["paths"].as_object().expect("paths").values() {
        for op in item.as_object().expect("a path item").values() {
            let id = op["operationId"]
                .as_str()
                .expect("every operation has an id");
            let tag = op["tags"][0].as_str().expect("every operation has a tag");
            ops.push((tag.to_owned(), id.to_owned()));
        }
    }
    ops
}

#[test]
fn a_generated_client_validates_generates_and_drives_a_session() {
    let server = Server::start();
    let (status, doc) = Client::new(&server).get("/api/v1/openapi.json");
    assert_eq!(status, 200, "{doc}");
    let work = tempfile::tempdir().unwrap();
    let doc_path = work.path().join("openapi.json");
    std::fs::write(&doc_path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();

    let validated = run(
        Command::new(venv_bin("openapi-spec-validator")).arg(&doc_path),
        "openapi-spec-validator",
    );
    assert!(validated.contains("OK"), "{validated}");

    let ops = operations(&doc);
    let mut ids: Vec<&str> = ops.iter().map(|(_, id)| id.as_str()).collect();
    ids.sort_unstable();
    let before = ids.len();
    ids.dedup();
    assert_eq!(ids.len(), before, "operation ids repeat: {ids:?}");

    let config = work.path().join("client.yaml");
    std::fs::write(
        &config,
        "package_name_override: mantis_client\npost_hooks: []\n",
    )
    .unwrap();
    let package = work.path().join("mantis_client");
    let generated = run(
        Command::new(venv_bin("openapi-python-client"))
            .current_dir(work.path())
            .args(["generate", "--meta", "none"])
            .arg("--path")
            .arg(&doc_path)
            .arg("--output-path")
            .arg(&package)
            .arg("--config")
            .arg(&config),
        "openapi-python-client",
    );
    let lower = generated.to_lowercase();
    assert!(
        !lower.contains("warning") && !lower.contains("will not be generated"),
        "the client generator skipped or changed something:\n{generated}"
    );
    for (tag, id) in &ops {
        let module = package.join("api").join(tag).join(format!("{id}.py"));
        assert!(
            module.is_file(),
            "no client function for {tag}/{id} ({})\n{generated}",
            module.display()
        );
    }

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/openapi_client.py");
    let drove = run(
        Command::new(venv_bin("python"))
            .arg(&script)
            .arg(&server.base)
            .env("PYTHONPATH", work.path())
            .env("PYTHONDONTWRITEBYTECODE", "1"),
        "the generated client's session",
    );
    assert!(drove.contains("session stopped"), "{drove}");
}
