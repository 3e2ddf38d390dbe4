//! Schemathesis (from PyPI, pinned in `python/requirements.lock`) against the OpenAPI
//! document a real `mantis serve` serves: generated valid and invalid requests to every
//! operation must never get a 5xx, must get only documented status codes, and must answer
//! JSON of the documented schema. `PUT /api/v1/stream` is left out: a valid body there
//! (`spawn`) starts a viewer.

mod surfaces_support;

use std::path::PathBuf;
use std::process::Command;

use surfaces_support::Server;

fn venv_bin(name: &str) -> PathBuf {
    let venv = std::env::var("MANTIS_VENV").map_or_else(
        |_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv"),
        PathBuf::from,
    );
    venv.join("bin").join(name)
}

#[test]
fn schemathesis_finds_no_server_error_and_no_undocumented_answer() {
    // One simulation at most: generated session requests must not load the machine.
    let server = Server::start_with(&["--max-sessions", "1"]);
    let workdir = tempfile::tempdir().unwrap();
    let out = Command::new(venv_bin("schemathesis"))
        .current_dir(workdir.path())
        .args(["run", &server.url("/api/v1/openapi.json")])
        .args(["--url", &server.base])
        .args([
            "--checks",
            "not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance",
        ])
        .args(["--exclude-path", "/api/v1/stream"])
        .args(["--phases", "examples,coverage,fuzzing"])
        .args(["--max-examples", "30", "--seed", "7"])
        .args(["--request-timeout", "30"])
        .args(["--generation-database", "none"])
        .env("NO_COLOR", "1")
        .env("SCHEMATHESIS_TELEMETRY", "false")
        .output()
        .expect("schemathesis runs (scripts/dev setup installs it)");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "schemathesis failed:\n{stdout}\n{stderr}"
    );
    // It really exercised the API.
    assert!(stdout.contains("passed"), "{stdout}");
}
