//! Shared by the end-to-end tests of the HTTP API and the console: a `mantis serve`
//! process on a free loopback port and a JSON client for it, and the JSON a CLI run printed.

#![allow(dead_code)] // each test binary uses a different part

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// The JSON a `mantis` run printed, after checking it exited 0 (its output in the message
/// if not).
pub fn json_of(out: &std::process::Output) -> Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// A file of the real articulation tracks (`articulation/` of the recorded data set).
pub fn articulation_data(rel: &str) -> String {
    mantis_testdata::data(std::path::Path::new("articulation").join(rel))
        .display()
        .to_string()
}

/// A `mantis serve --bind 127.0.0.1:0` child with its own store in a temporary folder,
/// killed on drop.
pub struct Server {
    child: Child,
    pub base: String,
    pub data_dir: tempfile::TempDir,
}

impl Server {
    pub fn start() -> Server {
        Server::start_with(&[])
    }

    /// With more `mantis serve` arguments (e.g. `--token-file F`).
    pub fn start_with(extra: &[&str]) -> Server {
        let data_dir = tempfile::tempdir().expect("a temporary store folder");
        let mut child = Command::new(env!("CARGO_BIN_EXE_mantis"))
            .args(["serve", "--bind", "127.0.0.1:0"])
            .args(extra)
            .env("MUJOCO_GL", "egl")
            .env("MANTIS_DATA_DIR", data_dir.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start mantis serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .expect("read the address line");
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("no address in {line:?}"));
        let base = url.trim_end_matches("/api/v1").to_owned();
        Server {
            child,
            base,
            data_dir,
        }
    }

    /// SIGKILL, as a crash or an OOM kill would end it; waits for the process to be gone.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A client that returns every status as data (4xx/5xx are what several tests check).
pub struct Client {
    agent: ureq::Agent,
    base: String,
}

impl Client {
    pub fn new(server: &Server) -> Client {
        Client::for_base(&server.base)
    }

    pub fn for_base(base: &str) -> Client {
        let config = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_mins(1)))
            .build();
        Client {
            agent: ureq::Agent::new_with_config(config),
            base: base.to_owned(),
        }
    }

    fn finish(
        resp: Result<ureq::http::Response<ureq::Body>, ureq::Error>,
        what: &str,
    ) -> (u16, Value) {
        let mut resp = resp.unwrap_or_else(|e| panic!("{what}: {e}"));
        let status = resp.status().as_u16();
        let text = resp.body_mut().read_to_string().unwrap_or_default();
        let value = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("{what}: {status} body is not JSON ({e}): {text}"));
        (status, value)
    }

    pub fn get(&self, path: &str) -> (u16, Value) {
        Self::finish(self.agent.get(format!("{}{path}", self.base)).call(), path)
    }

    /// `GET path` with `Authorization: Bearer token`.
    pub fn get_with_token(&self, path: &str, token: &str) -> (u16, Value) {
        Self::finish(
            self.agent
                .get(format!("{}{path}", self.base))
                .header("authorization", format!("Bearer {token}"))
                .call(),
            path,
        )
    }

    pub fn delete(&self, path: &str) -> (u16, Value) {
        Self::finish(
            self.agent.delete(format!("{}{path}", self.base)).call(),
            path,
        )
    }

    pub fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        Self::finish(
            self.agent
                .post(format!("{}{path}", self.base))
                .send_json(body),
            path,
        )
    }

    pub fn put(&self, path: &str, body: &Value) -> (u16, Value) {
        Self::finish(
            self.agent
                .put(format!("{}{path}", self.base))
                .send_json(body),
            path,
        )
    }

    /// Sends `raw` as the body, as is (for malformed JSON).
    pub fn post_raw(&self, path: &str, raw: &str) -> (u16, Value) {
        Self::finish(
            self.agent
                .post(format!("{}{path}", self.base))
                .header("content-type", "application/json")
                .send(raw),
            path,
        )
    }

    pub fn send(&self, method: &str, path: &str, body: &Value) -> (u16, Value) {
        match method {
            "get" => self.get(path),
            "delete" => self.delete(path),
            "put" => self.put(path, body),
            "post" => self.post(path, body),
            other => panic!("method {other}"),
        }
    }

    /// Polls `GET path` until `done` holds, or panics after `timeout`.
    /// Session `id` once it has ended (completed or failed), within `timeout`.
    pub fn wait_ended(&self, id: &str, timeout: Duration) -> Value {
        self.wait_for(&format!("/api/v1/sessions/{id}"), timeout, |v| {
            v["status"] == "completed" || v["status"] == "failed"
        })
    }

    pub fn wait_for(&self, path: &str, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
        let start = Instant::now();
        loop {
            let (status, v) = self.get(path);
            if status == 200 && done(&v) {
                return v;
            }
            assert!(
                start.elapsed() < timeout,
                "{path}: still {status} {v} after {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// The venv's Python (`MANTIS_VENV`, else the checkout's `.venv`).
pub fn venv_python() -> std::path::PathBuf {
    let venv = std::env::var("MANTIS_VENV").map_or_else(
        |_| std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(".venv"),
        std::path::PathBuf::from,
    );
    venv.join("bin/python")
}

/// What the venv's Python prints as JSON when run with `args` and the `.rrd` file.
pub fn python_json(args: &[impl AsRef<std::ffi::OsStr>], rrd: &std::path::Path) -> Value {
    let read = Command::new(venv_python())
        .args(args)
        .arg(rrd)
        .output()
        .expect("python runs");
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    serde_json::from_slice(&read.stdout).unwrap()
}

/// The entities of an .rrd file, summarised by rerun-sdk (`read_rrd.py`).
pub fn read_rrd(rrd: &std::path::Path) -> Value {
    let script = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("crates/telemetry/tests/read_rrd.py");
    python_json(&[script.as_os_str()], rrd)
}

/// Whether the entity at `path` of a [`read_rrd`] summary has a column naming `what`
/// (`Points3D`, `Scalars`); panics listing the entities if there is no such entity.
pub fn has_column(summary: &Value, path: &str, what: &str) -> bool {
    let entities = summary.as_object().expect("an object of entities");
    entities
        .get(path)
        .unwrap_or_else(|| panic!("{path} missing: {:?}", entities.keys().collect::<Vec<_>>()))
        ["columns"]
        .as_object()
        .is_some_and(|c| c.keys().any(|k| k.contains(what)))
}

/// `mantis ARGS` with its store in `data_dir` and Mesa rendering.
pub fn mantis_in(data_dir: &std::path::Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mantis"))
        .args(args)
        .env("MUJOCO_GL", "egl")
        .env("MANTIS_DATA_DIR", data_dir)
        .output()
        .expect("the mantis binary runs")
}
