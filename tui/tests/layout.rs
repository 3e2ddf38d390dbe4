//! The console's layout at the terminal sizes people have, from the 80×24 default of many
//! terminals up: every pane keeps its essentials (the selected arm's joint gauges, the
//! header with the E-STOP banner and the session, the key hints, never cut mid-word), and
//! a terminal below 80×24 gets a clear message. Hand-built snapshots fix every number;
//! the last test draws real sessions of each robot with their volatile values filtered.

use std::fmt::Write as _;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use mantis_engine::{
    Engine, EngineConfig, EngineSnapshot, RobotDescription, RobotState, SessionInfo, SessionStatus,
    SessionView,
};
use mantis_tui::{App, RunOptions, ServeStatus, run, ui};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use serde_json::json;
use tokio::sync::mpsc;

/// The right arm of a PR2: continuous joints have no limits.
const PR2_ARM: &[(&str, Option<[f64; 2]>)] = &[
    ("r_shoulder_pan_joint", Some([-2.28, 0.71])),
    ("r_shoulder_lift_joint", Some([-0.52, 1.39])),
    ("r_upper_arm_roll_joint", Some([-3.9, 0.8])),
    ("r_elbow_flex_joint", Some([-2.32, 0.0])),
    ("r_forearm_roll_joint", None),
    ("r_wrist_flex_joint", Some([-2.18, 0.0])),
    ("r_wrist_roll_joint", None),
];

/// Joint `i` of a chain sits at this position, so each gauge shows a distinct value.
#[allow(clippy::cast_precision_loss, reason = "a joint index")]
fn q_of(i: usize) -> f64 {
    -0.75 + 0.125 * i as f64
}

fn description(robot: &str, arm: &str, chain: &[(&str, Option<[f64; 2]>)]) -> RobotDescription {
    let mut joints: Vec<_> = chain
        .iter()
        .map(|(name, limits)| {
            json!({"name": name, "kind": "revolute", "group": arm, "limits": limits,
                   "max_velocity": 1.0, "max_effort": 10.0})
        })
        .collect();
    joints.push(
        json!({"name": "gripper_joint", "kind": "prismatic", "group": "gripper",
                       "limits": [0.0, 0.09], "max_velocity": 0.1, "max_effort": 50.0}),
    );
    let chain_joints: Vec<&str> = chain.iter().map(|(name, _)| *name).collect();
    serde_json::from_value(json!({
        "robot": robot,
        "scene": "kitchen",
        "base": "holonomic",
        "joints": joints,
        "links": ["base_link", "tool_link"],
        "end_effectors": [{"arm": arm, "tool": "gripper", "chain_joints": chain_joints}],
        "sensors": [],
        "objects": [],
        "geoms": [],
        "timestep_s": 0.002,
    }))
    .expect("a robot description")
}

fn state(arm: &str, joints: usize) -> RobotState {
    let identity = json!({"position_m": [0.0, 0.0, 0.0], "orientation_xyzw": [0.0, 0.0, 0.0, 1.0]});
    let mut q: Vec<f64> = (0..joints).map(q_of).collect();
    q.push(0.045);
    let n = q.len();
    serde_json::from_value(json!({
        "sim_time_s": 12.5,
        "q": q,
        "qd": vec![0.0; n],
        "effort": vec![0.0; n],
        "base": {"x_m": 0.25, "y_m": -0.5, "yaw_rad": 0.1},
        "world_from_links": [],
        "world_from_bodies": [],
        "world_from_ee": [[arm, {"position_m": [0.6, -0.2, 0.9],
                                 "orientation_xyzw": [0.0, 0.0, 0.0, 1.0]}]],
        "objects": [{"name": "drawer", "q": 0.12, "world_from_handle": identity}],
    }))
    .expect("a robot state")
}

fn info(id: &str, kind: &str, robot: &str, status: &str, estopped: bool) -> SessionInfo {
    serde_json::from_value(json!({
        "id": id,
        "spec": {"kind": kind, "robot": robot, "scene": "kitchen"},
        "status": status,
        "progress": if status == "completed" { 1.0 } else { 0.0 },
        "message": if status == "completed" { Some("done") } else { None },
        "estopped": estopped,
        "result": null,
        "started_at_sim_s": 0.0,
        "sim_time_s": 12.5,
        "wall_elapsed_s": 13.0,
    }))
    .expect("a session info")
}

fn snapshot(robot: &str, chain: &[(&str, Option<[f64; 2]>)], estopped: bool) -> EngineSnapshot {
    let arm = "r_arm";
    let d = Arc::new(description(robot, arm, chain));
    let s = Arc::new(state(arm, chain.len()));
    let view = |info: SessionInfo| SessionView {
        info,
        state: Some(s.clone()),
        description: Some(d.clone()),
        log: vec![],
        sensors: vec![],
        streams: mantis_engine::SensorStreams::default(),
    };
    EngineSnapshot {
        sessions: vec![
            view(info("s1", "teleop", robot, "running", estopped)),
            view(info("s2", "reach", robot, "completed", false)),
        ],
        stream: "off".into(),
        log: vec![],
    }
}

fn app(robot: &str, snap: &EngineSnapshot) -> App {
    let mut app = App::new(robot, "kitchen");
    app.serve = ServeStatus::Listening("127.0.0.1:7878".into());
    app.redraw_hz = 25.0;
    app.sync(snap);
    app.selected = Some("s1".into());
    app.sync(snap);
    app.push_log(format!("teleop s1 on {robot}: running"));
    app.push_log(
        "[s2] reach drawer: reached at 0.004 m from the handle after 3 approaches, \
         the arm's model within 0.002 m of the simulator",
    );
    app
}

fn render(app: &App, snap: &EngineSnapshot, width: u16, height: u16) -> Vec<String> {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
    terminal.draw(|f| ui::draw(f, app, snap)).unwrap();
    rows(terminal.backend().buffer())
}

fn rows(buf: &ratatui::buffer::Buffer) -> Vec<String> {
    (0..buf.area.height)
        .map(|y| {
            let row: String = (0..buf.area.width).map(|x| buf[(x, y)].symbol()).collect();
            row.trim_end().to_owned()
        })
        .collect()
}

/// The gauge row of joint `name`: the name (or the name without `_joint`, or its start
/// before `…`), the value, then a bar.
fn gauge_row<'a>(screen: &'a [String], name: &str) -> Option<(&'a str, f64)> {
    let short = name.strip_suffix("_joint").unwrap_or(name);
    screen.iter().find_map(|row| {
        let cells = row.trim_start_matches('│').trim_start();
        let mut words = cells.split_whitespace();
        let shown = words.next()?;
        let named = shown == name
            || shown == short
            || shown
                .strip_suffix('…')
                .is_some_and(|start| !start.is_empty() && name.starts_with(start));
        if !named {
            return None;
        }
        let value: f64 = words.next()?.parse().ok()?;
        let after = &cells[cells.find(&format!("{value:+.3}"))?..];
        (after.contains('━') || after.contains('─')).then_some((row.as_str(), value))
    })
}

/// What the bottom line may show, in its order: it is always a run of these, whole.
const HINTS: &[&str] = &[
    "e-stop",
    "x release",
    "wasdrf/uoikjl jog",
    "g/h grip",
    "arrows base",
    ": prompt",
    "? help",
    "q quit",
];

fn assert_whole_screen(screen: &[String], chain: &[(&str, Option<[f64; 2]>)], estopped: bool) {
    let all = screen.join("\n");
    for (i, (name, _)) in chain.iter().enumerate() {
        let (row, value) =
            gauge_row(screen, name).unwrap_or_else(|| panic!("no gauge of {name}:\n{all}"));
        assert!(
            (value - q_of(i)).abs() < 1e-9,
            "{name} shows {value}: {row}"
        );
    }
    let header = &screen[0];
    assert!(
        header.contains(" s1 teleop pr2@kitchen running "),
        "the session is cut from the header:\n{all}"
    );
    assert_eq!(
        header.starts_with(" E-STOP (x releases) "),
        estopped,
        "the E-STOP banner:\n{all}"
    );
    for piece in header.split('|').skip(1) {
        let piece = piece.trim();
        let whole = ["arm r_arm", "r_arm", "frame base", "speed x1", "x1"]
            .iter()
            .chain(&["stream off", "api 127.0.0.1:7878", "ui 25 Hz"])
            .any(|p| *p == piece);
        assert!(whole, "header piece '{piece}' is cut:\n{all}");
    }
    let bottom = screen.last().unwrap();
    let hints = bottom
        .strip_prefix(" SPACE  ")
        .unwrap_or_else(|| panic!("no SPACE on the bottom line:\n{all}"));
    let shown: Vec<&str> = hints.split("  ").collect();
    assert!(
        shown.iter().all(|h| HINTS.contains(h)),
        "bottom line cut: {bottom}"
    );
    for needed in ["e-stop", "x release", "? help", "q quit"] {
        assert!(
            shown.contains(&needed),
            "bottom line lacks {needed}: {bottom}"
        );
    }
    // The frame of every pane is closed: nothing drew over another pane's border.
    assert!(
        screen[1].starts_with("┌ Robot ") && screen[1].ends_with('┐'),
        "{all}"
    );
    let log_bottom = &screen[screen.len() - 2];
    assert!(
        log_bottom.starts_with('└') && log_bottom.ends_with('┘'),
        "{all}"
    );
}

#[test]
fn from_80x24_up_every_pane_keeps_its_essentials() {
    for (width, height) in [
        (80, 24),
        (81, 25),
        (90, 27),
        (100, 30),
        (120, 40),
        (200, 50),
    ] {
        for estopped in [false, true] {
            let snap = snapshot("pr2", PR2_ARM, estopped);
            let screen = render(&app("pr2", &snap), &snap, width, height);
            assert_eq!(screen.len(), usize::from(height));
            assert_whole_screen(&screen, PR2_ARM, estopped);
        }
    }
}

#[test]
fn the_80x24_screen() {
    let snap = snapshot("pr2", PR2_ARM, true);
    let screen = render(&app("pr2", &snap), &snap, 80, 24).join("\n");
    assert!(
        screen.contains("approaches, the │\n│arm's model within 0.002 m of the simulator"),
        "the log wraps at spaces:\n{screen}"
    );
    insta::assert_snapshot!("80x24", screen);
}

#[test]
fn the_100x30_screen() {
    let snap = snapshot("pr2", PR2_ARM, false);
    insta::assert_snapshot!(
        "100x30",
        render(&app("pr2", &snap), &snap, 100, 30).join("\n")
    );
}

#[test]
fn the_120x40_screen_keeps_the_full_gauges() {
    let snap = snapshot("pr2", PR2_ARM, false);
    let screen = render(&app("pr2", &snap), &snap, 120, 40);
    let (row, _) = gauge_row(&screen, "r_shoulder_pan_joint").unwrap();
    assert!(row.contains("[-2.28,+0.71]"), "{row}");
    let (row, _) = gauge_row(&screen, "r_forearm_roll_joint").unwrap();
    assert!(row.contains("continuous"), "{row}");
    insta::assert_snapshot!("120x40", screen.join("\n"));
}

#[test]
fn a_chain_longer_than_the_pane_shows_what_fits_and_how_many_more() {
    let names: Vec<String> = (1..=16).map(|i| format!("link_{i}_joint")).collect();
    let chain: Vec<(&str, Option<[f64; 2]>)> = names
        .iter()
        .map(|n| (n.as_str(), Some([-1.5, 1.5])))
        .collect();
    let snap = snapshot("snake", &chain, false);
    let screen = render(&app("snake", &snap), &snap, 80, 24);
    let all = screen.join("\n");
    let shown = names
        .iter()
        .filter(|n| gauge_row(&screen, n).is_some())
        .count();
    assert!(shown >= 8, "only {shown} gauges at 80×24:\n{all}");
    assert!(
        all.contains(&format!("+{} more joints", names.len() - shown)),
        "{all}"
    );
    // The gauges shown are the chain's first joints, in order.
    for name in &names[..shown] {
        assert!(gauge_row(&screen, name).is_some(), "{name} missing:\n{all}");
    }
}

#[test]
fn below_80x24_the_console_says_it_is_too_small() {
    for (width, height) in [(60, 20), (79, 24), (80, 23), (30, 8)] {
        for estopped in [false, true] {
            let snap = snapshot("pr2", PR2_ARM, estopped);
            let screen = render(&app("pr2", &snap), &snap, width, height).join("\n");
            assert!(
                screen.contains(&format!("terminal too small: {width}×{height}")),
                "{screen}"
            );
            assert!(screen.contains("needs 80×24"), "{screen}");
            assert_eq!(screen.contains("E-STOP"), estopped, "{screen}");
            assert!(!screen.contains("r_shoulder"), "{screen}");
        }
    }
    let snap = snapshot("pr2", PR2_ARM, true);
    insta::assert_snapshot!(
        "60x20",
        render(&app("pr2", &snap), &snap, 60, 20).join("\n")
    );
}

#[test]
fn the_help_of_an_80x24_terminal_lists_every_key_and_command() {
    let snap = snapshot("pr2", PR2_ARM, false);
    let mut app = app("pr2", &snap);
    app.handle_key(&KeyEvent::new(KeyCode::Char('?'), KeyModifiers::NONE));
    let rows = render(&app, &snap, 80, 24);
    let screen = rows.join("\n");
    for b in mantis_tui::keymap::BINDINGS
        .iter()
        .chain(mantis_tui::keymap::CTRL_BINDINGS)
        .filter(|b| !b.label.is_empty())
    {
        assert!(
            rows.iter()
                .any(|r| r.contains(&format!("{} {}", b.label, b.brief))),
            "help lacks '{} {}'\n{screen}",
            b.label,
            b.brief
        );
    }
    let verbs: Vec<&str> = screen
        .split(|c: char| c.is_whitespace() || c == '│')
        .collect();
    for verb in mantis_tui::keymap::prompt_verbs() {
        assert!(verbs.contains(&verb), "help lacks `{verb}`\n{screen}");
    }
    assert!(screen.contains("any key closes this help"), "{screen}");
    insta::assert_snapshot!("help_80x24", screen);
}

fn key(c: char) -> Event {
    Event::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE))
}

/// A gauge row with its volatile parts filtered: the value becomes `±#.###` and the bar
/// unfilled, so the gauges of a live simulation compare equal from one run to the next.
fn filter_volatile(row: &str, value: f64) -> String {
    row.replacen(&format!("{value:+.3}"), "±#.###", 1)
        .replace('━', "─")
}

/// The console of a real teleop session on each robot at 80×24: every joint of the
/// selected arm has its gauge (or is counted in `+N more`), header and hints are whole.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_sessions_of_every_robot_fit_80x24() {
    let mut gauges = String::new();
    for robot in ["pr2", "cody", "zora"] {
        let engine = Engine::new(EngineConfig::default());
        let (tx, rx) = mpsc::unbounded_channel::<Event>();
        let input = Box::pin(futures_util::stream::unfold(rx, |mut rx| async move {
            rx.recv().await.map(|e| (Ok(e), rx))
        }));
        let loop_engine = engine.clone();
        let console = tokio::spawn(async move {
            let mut terminal = Terminal::new(TestBackend::new(80, 24)).unwrap();
            let out = run(
                &mut terminal,
                loop_engine,
                RunOptions::new(robot, "kitchen"),
                input,
            )
            .await;
            (terminal, out)
        });
        let start = Instant::now();
        let snap = loop {
            let snap = engine.snapshot();
            if snap.sessions.first().is_some_and(|v| {
                v.info.status == SessionStatus::Running
                    && v.state.is_some()
                    && v.description.is_some()
            }) {
                break snap;
            }
            assert!(
                start.elapsed() < Duration::from_secs(90),
                "{robot}: no running teleop session"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        };
        // A few redraws with the session running.
        tokio::time::sleep(Duration::from_millis(300)).await;
        tx.send(key('q')).unwrap();
        let (terminal, out) = tokio::time::timeout(Duration::from_secs(30), console)
            .await
            .expect("q ends the loop")
            .unwrap();
        out.unwrap();
        let screen = rows(terminal.backend().buffer());
        let all = screen.join("\n");
        let desc = snap.sessions[0].description.as_deref().unwrap();
        let chain = &desc.end_effectors[0].chain_joints;
        let shown: Vec<(&str, f64)> = chain
            .iter()
            .filter_map(|name| gauge_row(&screen, name))
            .collect();
        if shown.len() < chain.len() {
            assert!(
                all.contains(&format!("+{} more joints", chain.len() - shown.len())),
                "{robot}: {} of {} gauges:\n{all}",
                shown.len(),
                chain.len()
            );
        }
        assert!(shown.len() >= chain.len().min(6), "{robot}:\n{all}");
        assert!(
            screen[0].contains(&format!(" s1 teleop {robot}@kitchen running ")),
            "{robot}:\n{all}"
        );
        let bottom = screen.last().unwrap();
        assert!(
            bottom.starts_with(" SPACE  e-stop  x release") && bottom.ends_with("? help  q quit"),
            "{robot}: {bottom}"
        );
        writeln!(gauges, "{robot}").unwrap();
        for (row, value) in shown {
            // The robot pane's part of the row: the panes beside it are not under test.
            let pane = row.trim_start_matches('│').split('│').next().unwrap_or("");
            writeln!(gauges, "{}", filter_volatile(pane, value)).unwrap();
        }
    }
    insta::assert_snapshot!("live_gauges_80x24", gauges);
}
