//! The main loop, generic over the ratatui backend and the input stream so tests drive it
//! with a `TestBackend` and a channel of key events. It selects over key input, engine
//! events, replies of spawned actions, external log lines and a redraw tick; actions run
//! on their own tasks, so a slow one never stalls the screen.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crossterm::event::{Event, EventStream};
use futures_util::{Stream, StreamExt};
use mantis_engine::{Action, Engine};
use ratatui::Terminal;
use ratatui::backend::Backend;
use tokio::sync::{broadcast, mpsc};

use crate::app::{App, Effect, Reply, ServeStatus};
use crate::ui;

/// Why the console stopped abnormally.
#[derive(Debug, thiserror::Error)]
pub enum TuiError {
    #[error("terminal: {0}")]
    Terminal(String),
    #[error("keyboard input: {0}")]
    Input(#[from] std::io::Error),
}

/// How the console runs.
pub struct RunOptions {
    pub robot: String,
    pub scene: String,
    /// Redraws per second (at least 20 keeps motion smooth).
    pub redraw_hz: f64,
    /// What the header says about the HTTP listener.
    pub serve: ServeStatus,
    /// Lines from elsewhere in the process (the HTTP server's log) for the log pane.
    pub extra_log: Option<mpsc::UnboundedReceiver<String>>,
    /// Open a teleop session at start.
    pub open_teleop: bool,
}

impl RunOptions {
    pub fn new(robot: &str, scene: &str) -> RunOptions {
        RunOptions {
            robot: robot.to_owned(),
            scene: scene.to_owned(),
            redraw_hz: 25.0,
            serve: ServeStatus::Off,
            extra_log: None,
            open_teleop: true,
        }
    }
}

/// Redraw statistics of one run, for benchmarks.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunStats {
    pub frames: u64,
    pub elapsed_s: f64,
    /// Mean time spent in one `draw` (snapshot + layout + diff + write), seconds.
    pub mean_draw_s: f64,
    pub max_draw_s: f64,
}

/// Runs the console until `q` (or the input ends). Stops the sessions the console opened.
pub async fn run<B, S>(
    terminal: &mut Terminal<B>,
    engine: Arc<Engine>,
    mut opts: RunOptions,
    mut input: S,
) -> Result<(App, RunStats), TuiError>
where
    B: Backend,
    S: Stream<Item = std::io::Result<Event>> + Unpin,
{
    let mut app = App::new(&opts.robot, &opts.scene);
    app.serve = opts.serve.clone();
    if let ServeStatus::Failed(why) = &app.serve {
        app.push_log(format!("HTTP API not served: {why}"));
    }
    if let ServeStatus::Listening(addr) = &app.serve {
        app.push_log(format!("HTTP API on http://{addr}/api/v1"));
    }
    let mut events: Option<broadcast::Receiver<_>> = Some(engine.subscribe());
    let (reply_tx, mut reply_rx) = mpsc::unbounded_channel::<Reply>();
    let dispatch = |app: &mut App, effects: Vec<Effect>| {
        for effect in effects {
            match effect {
                Effect::Execute(action) => spawn_action(&engine, action, reply_tx.clone()),
                Effect::Quit => app.quit = true,
            }
        }
    };
    if opts.open_teleop {
        let effects = app.startup();
        dispatch(&mut app, effects);
    }
    let period = Duration::from_secs_f64(1.0 / opts.redraw_hz.max(1.0));
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let started = Instant::now();
    let mut stats = RunStats::default();
    let mut window = (Instant::now(), 0u64);
    let mut draw_total_s = 0.0;
    loop {
        let t0 = Instant::now();
        let snap = engine.snapshot();
        app.sync(&snap);
        let effects = app.poll_live_models();
        dispatch(&mut app, effects);
        terminal
            .draw(|f| ui::draw(f, &app, &snap))
            .map_err(|e| TuiError::Terminal(e.to_string()))?;
        let draw_s = t0.elapsed().as_secs_f64();
        draw_total_s += draw_s;
        stats.max_draw_s = stats.max_draw_s.max(draw_s);
        stats.frames += 1;
        window.1 += 1;
        let window_s = window.0.elapsed().as_secs_f64();
        if window_s >= 1.0 {
            app.redraw_hz = window.1 as f64 / window_s;
            window = (Instant::now(), 0);
        }
        if app.quit {
            break;
        }
        // Wait for the next tick, handling whatever arrives meanwhile; key presses
        // redraw at once so typing feels immediate.
        loop {
            tokio::select! {
                biased;
                ev = input.next() => match ev {
                    Some(Ok(ev)) => {
                        let effects = app.handle_event(&ev);
                        dispatch(&mut app, effects);
                        break;
                    }
                    Some(Err(e)) => return Err(TuiError::Input(e)),
                    None => {
                        app.quit = true;
                        break;
                    }
                },
                Some(reply) = reply_rx.recv() => app.on_reply(reply),
                ev = recv_event(&mut events) => match ev {
                    Ok(ev) => app.on_engine_event(&ev),
                    Err(broadcast::error::RecvError::Lagged(n)) => {
                        app.push_log(format!("(missed {n} engine events)"));
                    }
                    Err(broadcast::error::RecvError::Closed) => events = None,
                },
                Some(line) = recv_line(&mut opts.extra_log) => app.push_log(line),
                _ = tick.tick() => break,
            }
        }
    }
    stats.elapsed_s = started.elapsed().as_secs_f64();
    stats.mean_draw_s = draw_total_s / stats.frames.max(1) as f64;
    // The console's own teleop session ends with it; sessions started over HTTP stay.
    for id in app.own_sessions.clone() {
        let _ = tokio::time::timeout(
            Duration::from_secs(5),
            engine.execute(Action::StopSession { session: id }),
        )
        .await;
    }
    Ok((app, stats))
}

fn spawn_action(engine: &Arc<Engine>, action: Action, tx: mpsc::UnboundedSender<Reply>) {
    let engine = engine.clone();
    tokio::spawn(async move {
        let result = engine.execute(action.clone()).await;
        let _ = tx.send(Reply { action, result });
    });
}

async fn recv_event(
    rx: &mut Option<broadcast::Receiver<mantis_engine::EngineEvent>>,
) -> Result<mantis_engine::EngineEvent, broadcast::error::RecvError> {
    match rx {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}

async fn recv_line(rx: &mut Option<mpsc::UnboundedReceiver<String>>) -> Option<String> {
    match rx {
        Some(rx) => rx.recv().await,
        None => std::future::pending().await,
    }
}

/// Runs the console on the real terminal (raw mode, alternate screen), restoring the
/// terminal on exit and on panic.
pub async fn run_terminal(engine: Arc<Engine>, opts: RunOptions) -> Result<RunStats, TuiError> {
    let mut terminal = ratatui::try_init().map_err(|e| TuiError::Terminal(e.to_string()))?;
    let result = run(&mut terminal, engine, opts, EventStream::new()).await;
    let restored = ratatui::try_restore();
    let (_, stats) = result?;
    restored.map_err(|e| TuiError::Terminal(e.to_string()))?;
    Ok(stats)
}
