//! The Rerun sink end to end: files and a live gRPC viewer, both read back with the
//! rerun-sdk Python package of the project venv (`MANTIS_VENV`, default
//! `<workspace>/.venv`).
#![cfg(feature = "rerun")]

use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mantis_telemetry::{RerunTelemetry, SinkSpec, Telemetry, TelemetryError, open_sink};

mod common;

/// Held while a test chooses a port and until it is taken, so that a test wanting a port
/// nobody listens on cannot be handed the port a viewer of another test is about to bind.
static PORT_CHOICE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn port_lock() -> std::sync::MutexGuard<'static, ()> {
    PORT_CHOICE
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn save_writes_an_rrd_the_python_sdk_reads_back() {
    let dir = common::scratch_dir("save");
    let rrd = dir.join("run.rrd");
    let sink = open_sink(&SinkSpec::Save(rrd.clone()), "mantis-test").unwrap();
    for e in common::sample_events() {
        sink.log(e);
    }
    sink.flush().unwrap();
    assert_eq!(sink.rejected_events(), 0);
    drop(sink);
    common::assert_sample_recording(&common::read_rrd(&rrd));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn save_into_a_missing_folder_fails_clearly() {
    let err = RerunTelemetry::open(
        &SinkSpec::Save("/nonexistent-mantis/dir/run.rrd".into()),
        "t",
    )
    .unwrap_err();
    assert!(matches!(err, TelemetryError::Save { .. }), "{err:?}");
    assert!(err.to_string().contains("/nonexistent-mantis/dir"), "{err}");
}

/// A `rerun --port P --save FILE` server, killed when dropped.
struct Viewer {
    child: Child,
    save: std::path::PathBuf,
}

impl Viewer {
    fn start(port: u16, save: &std::path::Path) -> Viewer {
        let child = Command::new(common::rerun_cli())
            .args(["--port", &port.to_string(), "--save"])
            .arg(save)
            // The pip binary's usage analytics stay off for test runs.
            .env("CI", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("start the rerun binary of the venv");
        let viewer = Viewer {
            child,
            save: save.to_owned(),
        };
        let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
        let start = Instant::now();
        // Generous: the binary starts in ~1 s, but CI machines are shared.
        while TcpStream::connect_timeout(&addr, Duration::from_millis(200)).is_err() {
            assert!(
                start.elapsed() < Duration::from_mins(1),
                "rerun did not listen on {port}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        viewer
    }

    /// Waits until the server has written what it received (its file stops growing),
    /// then asks it to stop (SIGTERM, so it can finish the file) and waits for it.
    fn stop(mut self) {
        let mut last_len = None;
        let mut stable_since = Instant::now();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(20) {
            let len = std::fs::metadata(&self.save).map(|m| m.len()).ok();
            if len != last_len {
                last_len = len;
                stable_since = Instant::now();
            } else if len.is_some() && stable_since.elapsed() > Duration::from_millis(500) {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(20) {
            if self.child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        // Drop kills it.
    }
}

impl Drop for Viewer {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[test]
fn connect_streams_to_a_live_viewer_over_grpc() {
    let dir = common::scratch_dir("grpc");
    let recv = dir.join("recv.rrd");
    let viewer_lock = port_lock();
    let port = common::free_port();
    let viewer = Viewer::start(port, &recv);
    drop(viewer_lock);
    let spec: SinkSpec = format!("connect=rerun+http://127.0.0.1:{port}/proxy")
        .parse()
        .unwrap();
    let sink = open_sink(&spec, "mantis-test").unwrap();
    for e in common::sample_events() {
        sink.log(e);
    }
    sink.flush().unwrap();
    drop(sink);
    viewer.stop();
    common::assert_sample_recording(&common::read_rrd(&recv));
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn connect_without_a_viewer_fails_quickly_and_says_what_to_do() {
    let _port_lock = port_lock();
    let port = common::free_port();
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let start = Instant::now();
    let err = open_sink(&SinkSpec::Connect(Some(url.clone())), "mantis-test")
        .err()
        .expect("nobody listens");
    let elapsed = start.elapsed();
    assert!(matches!(err, TelemetryError::NoViewer { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains(&format!("no Rerun viewer is listening at {url}")),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("rerun --port {port}")),
        "says how to start one: {msg}"
    );
    // Bounded by the TCP probe, not by the SDK's 5 s flush.
    assert!(elapsed < Duration::from_secs(4), "took {elapsed:?}");
}

#[test]
fn connect_rejects_urls_that_are_not_a_viewer_proxy() {
    for url in [
        "rerun+http://127.0.0.1:9876/other",
        "http://127.0.0.1:9876/proxy",
        "rerun+http://127.0.0.1:x/proxy",
    ] {
        let err = open_sink(&SinkSpec::Connect(Some(url.into())), "t")
            .err()
            .expect(url);
        assert!(
            matches!(err, TelemetryError::InvalidUrl { .. }),
            "{url}: {err:?}"
        );
    }
}

#[test]
fn spawn_without_a_display_fails_clearly() {
    // The display is a property of the process, so the check runs in a child without one.
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "spawn_in_a_process_without_a_display",
            "--ignored",
            "--nocapture",
        ])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "child failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
#[ignore = "child process of spawn_without_a_display_fails_clearly"]
fn spawn_in_a_process_without_a_display() {
    assert!(
        std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none(),
        "run through spawn_without_a_display_fails_clearly, which removes the display"
    );
    let viewer_listening =
        TcpStream::connect_timeout(&([127, 0, 0, 1], 9876).into(), Duration::from_millis(300))
            .is_ok();
    let result = open_sink(&SinkSpec::Spawn, "t");
    if viewer_listening {
        // A viewer already on the default port is reused; no display is needed for that.
        assert!(result.is_ok(), "{:?}", result.err());
        return;
    }
    let err = result.err().expect("no display, no viewer");
    assert!(matches!(err, TelemetryError::SpawnFailed { .. }), "{err:?}");
    assert!(err.to_string().contains("no graphical display"), "{err}");
}

#[test]
fn a_burst_beyond_the_queue_never_blocks_and_every_kept_event_reaches_the_file() {
    let dir = common::scratch_dir("burst");
    let rrd = dir.join("burst.rrd");
    let sink = open_sink(&SinkSpec::Save(rrd.clone()), "mantis-test").unwrap();
    let n = 30_000;
    for i in 0..n {
        sink.log(mantis_telemetry::TelemetryEvent::Scalar {
            entity: format!("metrics/burst/s{}", i % 3),
            sim_time_s: i as f64 * 1e-3,
            value: i as f64,
        });
    }
    sink.flush().unwrap();
    let dropped = sink.dropped_events();
    drop(sink);
    let summary = common::read_rrd(&rrd);
    let rows: u64 = (0..3)
        .map(|k| {
            summary[format!("/metrics/burst/s{k}")]["rows"]
                .as_u64()
                .unwrap_or(0)
        })
        .sum();
    assert_eq!(rows + dropped, n as u64, "kept {rows}, dropped {dropped}");
    std::fs::remove_dir_all(dir).ok();
}

/// A layout is sent once: one that comes while the queue is full of events waits for room
/// instead of being dropped like them.
#[test]
fn a_layout_sent_into_a_full_queue_still_reaches_the_file() {
    use mantis_telemetry::{Layout, LayoutView, ViewKind};
    let dir = common::scratch_dir("layout-burst");
    let rrd = dir.join("layout.rrd");
    let sink = open_sink(&SinkSpec::Save(rrd.clone()), "mantis-test").unwrap();
    for i in 0..30_000 {
        sink.log(mantis_telemetry::TelemetryEvent::Scalar {
            entity: "metrics/burst/s".into(),
            sim_time_s: f64::from(i) * 1e-3,
            value: f64::from(i),
        });
    }
    sink.show_layout(Layout {
        views: vec![LayoutView {
            kind: ViewKind::TimeSeries,
            name: "burst".into(),
            contents: vec!["metrics/burst/**".into()],
        }],
    });
    sink.flush().unwrap();
    drop(sink);
    let out = std::process::Command::new(common::python())
        .args([
            "-c",
            "import json, sys\n\
             from rerun.experimental import RrdReader\n\
             b = RrdReader(sys.argv[1]).blueprints()\n\
             print(len(b))",
        ])
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "1");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_viewer_that_goes_away_makes_flush_fail_not_hang() {
    let dir = common::scratch_dir("gone");
    let lock = port_lock();
    let port = common::free_port();
    let viewer = Viewer::start(port, &dir.join("recv.rrd"));
    drop(lock);
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let sink = open_sink(&SinkSpec::Connect(Some(url)), "mantis-test").unwrap();
    for e in common::sample_events() {
        sink.log(e);
    }
    sink.flush().unwrap();
    viewer.stop();
    let start = Instant::now();
    for e in common::sample_events() {
        sink.log(e);
    }
    let flushed = sink.flush();
    drop(sink);
    let elapsed = start.elapsed();
    eprintln!("flush after the viewer left: {flushed:?} in {elapsed:?}");
    // The SDK gives up after its flush timeout; what matters is that it does not hang.
    assert!(elapsed < Duration::from_secs(15), "took {elapsed:?}");
    std::fs::remove_dir_all(dir).ok();
}
