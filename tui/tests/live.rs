//! The console's loop on a real engine with a real teleop session, drawn into a
//! `TestBackend` and fed keys through a channel: keys move the robot, SPACE stops it,
//! `q` ends the loop and the console's own session.

use std::time::{Duration, Instant};

use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use mantis_engine::{Engine, EngineConfig, EngineSnapshot, SessionStatus};
use mantis_tui::{RunOptions, run};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use tokio::sync::mpsc;

fn key(c: char) -> Event {
    Event::Key(KeyEvent::new(KeyCode::Char(c), KeyModifiers::NONE))
}

async fn wait_until(
    engine: &Engine,
    what: &str,
    ok: impl Fn(&EngineSnapshot) -> bool,
) -> EngineSnapshot {
    let start = Instant::now();
    loop {
        let snap = engine.snapshot();
        if ok(&snap) {
            return snap;
        }
        assert!(
            start.elapsed() < Duration::from_mins(1),
            "timed out waiting for {what}; engine log {:?}; sessions {:#?}",
            snap.log,
            snap.sessions
                .iter()
                .map(|v| (
                    &v.info,
                    v.state.as_ref().map(|s| (s.sim_time_s, &s.world_from_ee)),
                    &v.log
                ))
                .collect::<Vec<_>>()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn tool_z(snap: &EngineSnapshot) -> f64 {
    let state = snap.sessions[0].state.as_ref().expect("state");
    state
        .world_from_ee
        .iter()
        .find(|(arm, _)| arm == "r_arm")
        .expect("r_arm tool")
        .1
        .position_m[2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn keys_move_the_robot_space_stops_it_q_quits() {
    let engine = Engine::new(EngineConfig::default());
    let (tx, rx) = mpsc::unbounded_channel::<Event>();
    let input = Box::pin(futures_util::stream::unfold(rx, |mut rx| async move {
        rx.recv().await.map(|e| (Ok(e), rx))
    }));
    let loop_engine = engine.clone();
    let console = tokio::spawn(async move {
        let mut terminal = Terminal::new(TestBackend::new(140, 40)).unwrap();
        let out = run(
            &mut terminal,
            loop_engine,
            RunOptions::new("pr2", "kitchen"),
            input,
        )
        .await;
        (terminal, out)
    });
    // The first state is the robot as it spawned; teleop then puts the arms in their ready
    // pose before it steps, so the pose to jog from is the first one after a step.
    let snap = wait_until(&engine, "the teleop session's first step", |s| {
        s.sessions.first().is_some_and(|v| {
            v.info.status == SessionStatus::Running
                && v.state
                    .as_ref()
                    .is_some_and(|st| st.sim_time_s > v.info.started_at_sim_s)
        })
    })
    .await;
    let z0 = tool_z(&snap);
    for _ in 0..15 {
        tx.send(key('r')).unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // The arm follows at its own pace: on a loaded machine the simulation runs slower.
    let z1 = tool_z(&wait_until(&engine, "the tool to rise 1 cm", |s| tool_z(s) - z0 > 0.01).await);
    assert!(z1 - z0 > 0.01, "tool z {z0} -> {z1}");

    tx.send(key(' ')).unwrap();
    wait_until(&engine, "the e-stop", |s| s.sessions[0].info.estopped).await;
    let z_stop = tool_z(&engine.snapshot());
    tx.send(key('r')).unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let z_after = tool_z(&engine.snapshot());
    assert!(
        (z_after - z_stop).abs() < 0.005,
        "moved while stopped: {z_stop} -> {z_after}"
    );

    tx.send(key('q')).unwrap();
    let (terminal, out) = tokio::time::timeout(Duration::from_secs(20), console)
        .await
        .expect("q ends the loop")
        .unwrap();
    let (app, stats) = out.unwrap();
    assert!(app.quit);
    let buf = terminal.backend().buffer();
    let header: String = (0..buf.area.width).map(|x| buf[(x, 0)].symbol()).collect();
    assert!(header.contains("E-STOP"), "{header}");
    assert!(stats.frames > 10 && stats.elapsed_s > 0.0, "{stats:?}");
    let snap = engine.snapshot();
    assert_eq!(
        snap.sessions[0].info.status,
        SessionStatus::Stopped,
        "quit stops the console's session"
    );
    println!(
        "redraw: {:.1} Hz over {:.1} s, draw mean {:.2} ms max {:.2} ms",
        stats.frames as f64 / stats.elapsed_s,
        stats.elapsed_s,
        stats.mean_draw_s * 1e3,
        stats.max_draw_s * 1e3
    );
}
