//! The console in a real terminal: the `mantis` binary inside a detached tmux session of
//! fixed size, typed at with `send-keys` and read with `capture-pane`. Also checks that a
//! session started over the console's own HTTP listener shows up on its screen.

mod surfaces_support;

use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::json;
use surfaces_support::Client;

struct Tmux {
    name: String,
}

impl Tmux {
    fn start(command: &str) -> Tmux {
        let name = format!("mantis-tui-test-{}", std::process::id());
        let status = Command::new("tmux")
            .args([
                "new-session",
                "-d",
                "-s",
                &name,
                "-x",
                "200",
                "-y",
                "50",
                command,
            ])
            .env("MUJOCO_GL", "egl")
            .status()
            .expect("run tmux (the console test needs it: apt-get install tmux)");
        assert!(status.success(), "tmux new-session failed");
        Tmux { name }
    }

    fn keys(&self, keys: &[&str]) {
        let mut args = vec!["send-keys", "-t", &self.name];
        args.extend_from_slice(keys);
        let status = Command::new("tmux")
            .args(&args)
            .status()
            .expect("send-keys");
        assert!(status.success());
    }

    fn screen(&self) -> String {
        let out = Command::new("tmux")
            .args(["capture-pane", "-p", "-t", &self.name])
            .output()
            .expect("capture-pane");
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn wait_for(&self, what: &str, timeout: Duration, ok: impl Fn(&str) -> bool) -> String {
        let start = Instant::now();
        loop {
            let s = self.screen();
            if ok(&s) {
                return s;
            }
            assert!(
                start.elapsed() < timeout,
                "waited {timeout:?} for {what}; screen:\n{s}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = Command::new("tmux")
            .args(["kill-session", "-t", &self.name])
            .status();
    }
}

/// `name  +0.123` rows of the joint gauges.
fn joint_values(screen: &str) -> Vec<(String, f64)> {
    screen
        .lines()
        .filter_map(|l| {
            let l = l.trim_start_matches('│').trim_start();
            let mut words = l.split_whitespace();
            let name = words.next()?;
            if !name.ends_with("_joint") {
                return None;
            }
            let value = words.next()?.parse::<f64>().ok()?;
            Some((name.to_owned(), value))
        })
        .collect()
}

fn field_after<'a>(screen: &'a str, marker: &str) -> Option<&'a str> {
    let start = screen.find(marker)? + marker.len();
    screen[start..].split_whitespace().next()
}

#[test]
fn console_teleop_http_estop_and_quit_in_a_real_terminal() {
    let bin = env!("CARGO_BIN_EXE_mantis");
    let data_dir = tempfile::tempdir().unwrap();
    let tmux = Tmux::start(&format!(
        "MANTIS_DATA_DIR={} {bin} tui --robot pr2 --scene kitchen --serve 127.0.0.1:0; echo \"mantis exited $?\"; sleep 60",
        data_dir.path().display()
    ));
    let screen = tmux.wait_for("the teleop session to run", Duration::from_secs(90), |s| {
        s.contains("s1 teleop pr2@kitchen running") && !joint_values(s).is_empty()
    });
    let before = joint_values(&screen);

    // Hold "up" (r = +z) for a while, then rotate (j = yaw): key repeat as a person does.
    for _ in 0..20 {
        tmux.keys(&["r"]);
        std::thread::sleep(Duration::from_millis(50));
    }
    for _ in 0..10 {
        tmux.keys(&["j"]);
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(500));
    let after = joint_values(&tmux.screen());
    let changed: Vec<_> = before
        .iter()
        .zip(&after)
        .filter(|((na, a), (nb, b))| na == nb && (a - b).abs() > 0.005)
        .collect();
    assert!(
        !changed.is_empty(),
        "no joint moved:\nbefore {before:?}\nafter {after:?}"
    );

    // A session started over the console's own HTTP listener appears on its screen.
    let screen = tmux.screen();
    let addr = field_after(&screen, "| api ")
        .expect("api address in the header")
        .to_owned();
    let client = Client::for_base(&format!("http://{addr}"));
    let (s, v) = client.post(
        "/api/v1/sessions",
        &json!({"kind": "reach", "robot": "pr2", "object": "drawer"}),
    );
    assert_eq!(s, 201, "{v}");
    let id = v["id"].as_str().unwrap().to_owned();
    tmux.wait_for(
        "the HTTP session in the sessions pane",
        Duration::from_secs(30),
        |s| s.lines().any(|l| l.contains(&id) && l.contains("reach")),
    );

    let hz: f64 = field_after(&tmux.screen(), "| ui ")
        .and_then(|v| v.parse().ok())
        .expect("redraw rate in the header");
    println!("console redraw rate in tmux: {hz} Hz");
    assert!(hz >= 15.0, "redraws at {hz} Hz");

    tmux.keys(&["Space"]);
    tmux.wait_for("the E-STOP banner", Duration::from_secs(10), |s| {
        s.contains("E-STOP")
    });
    let (_, v) = client.get("/api/v1/sessions/s1");
    assert_eq!(v["estopped"], true, "{v}");
    // Motion keys are refused while stopped; the log says why.
    tmux.keys(&["w"]);
    tmux.wait_for("the refusal in the log", Duration::from_secs(10), |s| {
        s.contains("emergency_stopped")
    });
    tmux.keys(&["x"]);
    tmux.wait_for("the release confirmation", Duration::from_secs(10), |s| {
        s.contains("Release the emergency stop?")
    });
    tmux.keys(&["Enter"]);
    tmux.wait_for("the banner to go", Duration::from_secs(10), |s| {
        !s.lines().next().unwrap_or("").contains("E-STOP")
    });

    tmux.keys(&["?"]);
    tmux.wait_for("the help overlay", Duration::from_secs(10), |s| {
        s.contains("EMERGENCY STOP every session")
    });
    tmux.keys(&["Enter"]);
    tmux.keys(&["q"]);
    tmux.wait_for("the process to exit", Duration::from_secs(30), |s| {
        s.contains("mantis exited 0")
    });
}
