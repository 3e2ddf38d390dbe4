//! The console in a real terminal: the `mantis` binary inside a detached tmux session of
//! fixed size, typed at with `send-keys` and read with `capture-pane`. Also checks that a
//! session started over the console's own HTTP listener shows up on its screen, and that
//! an 80×24 terminal still shows every joint gauge of the arm and the whole key hints.

mod surfaces_support;

use std::process::Command;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use serde_json::json;
use surfaces_support::Client;

struct Tmux {
    name: String,
    /// One console at a time: the redraw rate measured is then the console's own, not
    /// what is left beside another simulation.
    _one_at_a_time: MutexGuard<'static, ()>,
}

static CONSOLES: Mutex<()> = Mutex::new(());

impl Tmux {
    /// Runs `command` in a detached session of `width`×`height` cells, named after the
    /// test process and `tag` so tests running at once do not share one.
    fn start(tag: &str, width: u16, height: u16, command: &str) -> Tmux {
        let one_at_a_time = CONSOLES.lock().unwrap_or_else(PoisonError::into_inner);
        let name = format!("mantis-tui-test-{}-{tag}", std::process::id());
        let (width, height) = (width.to_string(), height.to_string());
        let status = Command::new("tmux")
            .args([
                "new-session",
                "-d",
                "-s",
                &name,
                "-x",
                &width,
                "-y",
                &height,
                command,
            ])
            .env("MUJOCO_GL", "egl")
            .status()
            .expect("run tmux (the console test needs it: apt-get install tmux)");
        assert!(status.success(), "tmux new-session failed");
        Tmux {
            name,
            _one_at_a_time: one_at_a_time,
        }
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

/// The screen once `values` of it read the same on two captures half a second apart: the
/// robot at rest in its ready pose, so a change after keys is the keys' doing and not the
/// spawn pose giving way to the ready one.
fn settled<T: PartialEq + std::fmt::Debug>(
    tmux: &Tmux,
    values: impl Fn(&str) -> Vec<T>,
) -> (String, Vec<T>) {
    let start = Instant::now();
    let mut last = values(&tmux.screen());
    loop {
        std::thread::sleep(Duration::from_millis(500));
        let screen = tmux.screen();
        let now = values(&screen);
        if now == last && !now.is_empty() {
            return (screen, now);
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the gauges never settled: {last:?} then {now:?}"
        );
        last = now;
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

/// `name value` of the compact gauges of an 80-column robot pane (`r_shoulder_pan  -0.500
/// -2.28━━━───+0.71`): a name, a number, then a bar, all inside the pane's borders.
fn gauge_values(screen: &str) -> Vec<(String, f64)> {
    screen
        .lines()
        .filter_map(|l| {
            let pane = l.trim_start_matches('│').split('│').next()?;
            let mut words = pane.split_whitespace();
            let name = words.next()?;
            let value_text = words.next()?;
            let value = value_text.parse::<f64>().ok()?;
            let after = &pane[pane.find(value_text)? + value_text.len()..];
            (after.contains('━') || after.contains('─')).then(|| (name.to_owned(), value))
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
    let tmux = Tmux::start(
        "200x50",
        200,
        50,
        &format!(
            "MANTIS_DATA_DIR={} {bin} tui --robot pr2 --scene kitchen --serve 127.0.0.1:0; echo \"mantis exited $?\"; sleep 60",
            data_dir.path().display()
        ),
    );
    tmux.wait_for("the teleop session to run", Duration::from_secs(90), |s| {
        s.contains("s1 teleop pr2@kitchen running") && !joint_values(s).is_empty()
    });
    let (_, before) = settled(&tmux, joint_values);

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

/// The 80×24 default of many terminals: the compact gauges of every joint of the arm and
/// the whole key hints are on screen, they follow the keys, and the E-STOP banner shows.
#[test]
fn console_at_80x24_shows_every_gauge_and_the_whole_status_line() {
    const PR2_RIGHT_ARM: [&str; 7] = [
        "r_shoulder_pan",
        "r_shoulder_lift",
        "r_upper_arm_roll",
        "r_elbow_flex",
        "r_forearm_roll",
        "r_wrist_flex",
        "r_wrist_roll",
    ];
    const HINTS: &str =
        " SPACE  e-stop  x release  wasdrf/uoikjl jog  g/h grip  : prompt  ? help  q quit";
    let bin = env!("CARGO_BIN_EXE_mantis");
    let data_dir = tempfile::tempdir().unwrap();
    let tmux = Tmux::start(
        "80x24",
        80,
        24,
        &format!(
            "MANTIS_DATA_DIR={} {bin} tui --robot pr2 --scene kitchen; echo \"mantis exited $?\"; sleep 60",
            data_dir.path().display()
        ),
    );
    let gauged = |s: &str| {
        let names: Vec<String> = gauge_values(s).into_iter().map(|(n, _)| n).collect();
        PR2_RIGHT_ARM
            .iter()
            .all(|j| names.iter().any(|n| n == j || *n == format!("{j}_joint")))
    };
    let screen = tmux.wait_for(
        "the teleop session and its gauges",
        Duration::from_secs(90),
        |s| s.contains("s1 teleop pr2@kitchen running") && gauged(s),
    );
    let lines: Vec<&str> = screen.lines().collect();
    assert_eq!(lines.len(), 24, "{screen}");
    assert_eq!(lines[23].trim_end(), HINTS, "{screen}");
    assert!(
        lines[0].starts_with(" MANTIS  s1 teleop pr2@kitchen running | arm r_arm"),
        "{screen}"
    );
    assert!(
        lines[1].starts_with("┌ Robot ") && lines[1].ends_with('┐'),
        "{screen}"
    );

    let (_, before) = settled(&tmux, gauge_values);
    for _ in 0..20 {
        tmux.keys(&["r"]);
        std::thread::sleep(Duration::from_millis(50));
    }
    let moved = tmux.wait_for("a gauge to follow the keys", Duration::from_secs(10), |s| {
        before
            .iter()
            .zip(gauge_values(s))
            .any(|((na, a), (nb, b))| *na == nb && (a - b).abs() > 0.005)
    });
    assert!(gauged(&moved), "{moved}");

    tmux.keys(&["Space"]);
    let stopped = tmux.wait_for("the E-STOP banner", Duration::from_secs(10), |s| {
        s.lines()
            .next()
            .unwrap_or("")
            .starts_with(" E-STOP (x releases) ")
    });
    assert!(gauged(&stopped), "{stopped}");
    assert!(
        stopped
            .lines()
            .next()
            .unwrap_or("")
            .contains(" s1 teleop pr2@kitchen running "),
        "{stopped}"
    );
    assert_eq!(
        stopped.lines().nth(23).unwrap_or("").trim_end(),
        HINTS,
        "{stopped}"
    );
    tmux.keys(&["x"]);
    tmux.wait_for("the release confirmation", Duration::from_secs(10), |s| {
        s.contains("Release the emergency stop?")
    });
    tmux.keys(&["Enter"]);
    tmux.wait_for("the banner to go", Duration::from_secs(10), |s| {
        !s.lines().next().unwrap_or("").contains("E-STOP")
    });
    tmux.keys(&["q"]);
    tmux.wait_for("the process to exit", Duration::from_secs(30), |s| {
        s.contains("mantis exited 0")
    });
}

/// Recording demonstrations as robot-learning recorders do, over a terminal without a
/// display: `:start record` in the workshop, Enter starts an episode, the jog keys move
/// the arm, Right ends the episode early and stores it, Left re-records, Backspace
/// discards, Esc stops the recording; the stored demonstration is in the store, replays
/// from the prompt, and is deleted only once the operator says y.
#[test]
fn console_records_demonstrations_episode_by_episode_in_a_real_terminal() {
    let bin = env!("CARGO_BIN_EXE_mantis");
    let data_dir = tempfile::tempdir().unwrap();
    let tmux = Tmux::start(
        "record",
        160,
        48,
        &format!(
            "MANTIS_DATA_DIR={} {bin} tui --robot pr2 --scene workshop; echo \"mantis exited $?\"; sleep 60",
            data_dir.path().display()
        ),
    );
    tmux.wait_for(
        "the console's teleop session",
        Duration::from_secs(90),
        |s| s.contains("teleop pr2@workshop running"),
    );
    tmux.keys(&[":start record task=pick_place", "Enter"]);
    tmux.wait_for("the recording session", Duration::from_secs(90), |s| {
        s.contains("record pr2@workshop running") && s.contains("not recording")
    });
    tmux.keys(&["Enter"]);
    tmux.wait_for("episode 1 recording", Duration::from_secs(30), |s| {
        s.contains("● episode 1 of pick_place")
    });
    // Jog the hand forward and up for a while, close the gripper.
    for _ in 0..30 {
        tmux.keys(&["w"]);
        std::thread::sleep(Duration::from_millis(60));
    }
    tmux.keys(&["h"]);
    std::thread::sleep(Duration::from_millis(800));
    tmux.keys(&["Right"]);
    // The log says so at once; the pane once its models are polled again.
    tmux.wait_for("the episode stored", Duration::from_secs(30), |s| {
        s.contains("stored as demonstration") && s.contains("stored 1 (#")
    });
    // The next one: re-recorded, then discarded; nothing more is stored.
    tmux.keys(&["Enter"]);
    tmux.wait_for("episode 2 recording", Duration::from_secs(30), |s| {
        s.contains("● episode 2 of pick_place")
    });
    tmux.keys(&["Left"]);
    tmux.wait_for("episode 2 re-recording", Duration::from_secs(30), |s| {
        s.contains("re-recording")
    });
    tmux.keys(&["BSpace"]);
    tmux.wait_for("episode 2 discarded", Duration::from_secs(30), |s| {
        s.contains("episode discarded") && s.contains("discarded 2")
    });
    tmux.keys(&["Escape"]);
    tmux.wait_for("the recording stopped", Duration::from_secs(30), |s| {
        s.contains("record pr2@workshop stopped")
    });
    let stored_demos = || -> serde_json::Value {
        let out = Command::new(bin)
            .args(["--data-dir", data_dir.path().to_str().unwrap()])
            .args(["store", "demos", "--format", "json"])
            .output()
            .unwrap();
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let v = stored_demos();
    let demos = v["demonstrations"].as_array().unwrap();
    assert_eq!(demos.len(), 1, "{v}");
    assert_eq!(demos[0]["task"], "pick_place");
    assert_eq!(demos[0]["data"]["source"], "teleop");
    let id = demos[0]["id"].as_i64().unwrap();

    // The take replayed in MuJoCo from the console: its own joint angles, followed closely.
    tmux.keys(&[&format!(":replay {id}"), "Enter"]);
    tmux.wait_for("the replay's report", Duration::from_mins(2), |s| {
        s.contains(&format!("replay of demonstration {id} (pick_place) on pr2"))
            && s.contains("by joints")
    });
    // Listed, then deleted only after y: any other key keeps it.
    tmux.keys(&[":demos", "Enter"]);
    tmux.wait_for("the list", Duration::from_secs(30), |s| {
        s.contains(&format!("demo {id} pick_place pr2"))
    });
    tmux.keys(&[&format!(":demos delete {id}"), "Enter"]);
    tmux.wait_for("the question", Duration::from_secs(30), |s| {
        s.contains("Delete demonstrations?")
            && s.contains(&format!(
                "would delete 1 demonstration of pick_place (ids {id})"
            ))
    });
    tmux.keys(&["n"]);
    tmux.wait_for("kept", Duration::from_secs(30), |s| {
        s.contains("nothing deleted") && !s.contains("Delete demonstrations?")
    });
    tmux.keys(&[&format!(":demos delete {id}"), "Enter"]);
    tmux.wait_for("asked again", Duration::from_secs(30), |s| {
        s.contains("Delete demonstrations?")
    });
    tmux.keys(&["y"]);
    tmux.wait_for("deleted", Duration::from_secs(30), |s| {
        s.contains(&format!("deleted 1 demonstration: {id}"))
    });
    tmux.keys(&["q"]);
    let v = stored_demos();
    assert_eq!(v["demonstrations"], serde_json::json!([]), "{v}");
}
