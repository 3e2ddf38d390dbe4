//! Drawing: reads the app and an engine snapshot, never changes them.
//!
//! Layout: a header line (robot, session, arm, frame, speed, stream, API, E-STOP), the
//! robot pane (joints of the selected arm as gauges between their limits, base pose,
//! tool pose, gripper, objects, sensors) beside the sessions and models panes, the log,
//! and a bottom line that is either the key hints or the `:` prompt. Overlays: help,
//! release confirmation.

use mantis_engine::{EngineSnapshot, Frame, SensorKind, SensorReading, SessionStatus, SessionView};
use ratatui::Frame as UiFrame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style, Stylize};
use ratatui::symbols;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Cell, Clear, LineGauge, Paragraph, Row, Table, Wrap};

use crate::app::{App, Mode, ServeStatus};
use crate::keymap::{BINDINGS, CTRL_BINDINGS, PROMPT_HELP};

pub fn draw(f: &mut UiFrame<'_>, app: &App, snap: &EngineSnapshot) {
    let [header, body, log, bottom] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(8),
        Constraint::Length(8),
        Constraint::Length(1),
    ])
    .areas(f.area());
    let selected = app
        .selected
        .as_ref()
        .and_then(|id| snap.sessions.iter().find(|s| &s.info.id == id));
    draw_header(f, header, app, snap, selected);
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(58), Constraint::Percentage(42)]).areas(body);
    draw_robot(f, left, app, selected);
    let [sessions, models] =
        Layout::vertical([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(right);
    draw_sessions(f, sessions, app, snap);
    draw_models(f, models, app, selected);
    draw_log(f, log, app);
    draw_bottom(f, bottom, app);
    match app.mode {
        Mode::Help => draw_help(f, f.area()),
        Mode::ConfirmRelease => draw_confirm(f, f.area(), snap),
        _ => {}
    }
}

fn any_estopped(snap: &EngineSnapshot) -> bool {
    snap.sessions
        .iter()
        .any(|s| s.info.estopped && !s.info.status.is_final())
}

fn draw_header(
    f: &mut UiFrame<'_>,
    area: Rect,
    app: &App,
    snap: &EngineSnapshot,
    selected: Option<&SessionView>,
) {
    // The stop banner comes first so no terminal width can hide it.
    let mut spans = Vec::new();
    if any_estopped(snap) {
        spans.push(Span::styled(
            " E-STOP (x releases) ",
            Style::new().bold().fg(Color::White).bg(Color::Red),
        ));
        spans.push(Span::raw(" "));
    }
    spans.push(Span::styled(" MANTIS ", Style::new().bold().reversed()));
    let session = match selected {
        Some(s) => format!(
            " {} {} {}@{} {} ",
            s.info.id, s.info.spec.kind, s.info.spec.robot, s.info.spec.scene, s.info.status
        ),
        None => format!(" {}@{} (no session) ", app.robot, app.scene),
    };
    spans.push(Span::raw(session));
    let frame = match app.frame {
        Frame::Tool => "tool",
        Frame::Base => "base",
        Frame::World => "world",
    };
    spans.push(Span::raw(format!(
        "| arm {} | frame {frame} | speed x{} | stream {} | api {} | ui {:.0} Hz ",
        app.arm().unwrap_or("-"),
        app.speed_scale(),
        snap.stream,
        match &app.serve {
            ServeStatus::Off => "off".to_owned(),
            ServeStatus::Listening(a) => a.clone(),
            ServeStatus::Failed(_) => "failed".to_owned(),
        },
        app.redraw_hz
    )));
    f.render_widget(Line::from(spans), area);
}

fn draw_robot(f: &mut UiFrame<'_>, area: Rect, app: &App, selected: Option<&SessionView>) {
    let block = Block::bordered().title(" Robot ");
    let inner = block.inner(area);
    f.render_widget(block, area);
    let Some(view) = selected else {
        f.render_widget(
            Paragraph::new("no session: n starts a reach session, `: start teleop` a teleop one"),
            inner,
        );
        return;
    };
    let (Some(desc), Some(state)) = (view.description.as_deref(), view.state.as_deref()) else {
        f.render_widget(
            Paragraph::new(format!("{}: waiting for the simulation…", view.info.status)),
            inner,
        );
        return;
    };
    // The joints of the selected arm's chain first: those are the ones the keys move.
    let chain: Vec<&str> = desc
        .end_effectors
        .iter()
        .find(|e| Some(e.arm.as_str()) == app.arm())
        .map(|e| e.chain_joints.iter().map(String::as_str).collect())
        .unwrap_or_default();
    let mut lines: Vec<Line> = Vec::new();
    let b = state.base;
    lines.push(Line::from(format!(
        "t {:8.2} s  base x {:+.3} m  y {:+.3} m  yaw {:+.3} rad",
        state.sim_time_s, b.x_m, b.y_m, b.yaw_rad
    )));
    if let Some((_, ee)) = state
        .world_from_ee
        .iter()
        .find(|(arm, _)| Some(arm.as_str()) == app.arm())
    {
        let p = ee.position_m;
        lines.push(Line::from(format!(
            "tool {} at ({:+.3}, {:+.3}, {:+.3}) m",
            app.arm().unwrap_or("-"),
            p[0],
            p[1],
            p[2]
        )));
    }
    let grippers: Vec<String> = desc
        .joints
        .iter()
        .zip(&state.q)
        .filter(|(j, _)| j.group.ends_with("gripper"))
        .map(|(j, q)| format!("{} {:.3}", j.name, q))
        .collect();
    if !grippers.is_empty() {
        lines.push(Line::from(format!("gripper {}", grippers.join("  "))));
    }
    let header_rows = lines.len() as u16;
    let gauge_rows = chain.len() as u16;
    let [top, gauges, rest] = Layout::vertical([
        Constraint::Length(header_rows),
        Constraint::Length(gauge_rows.min(inner.height.saturating_sub(header_rows))),
        Constraint::Min(0),
    ])
    .areas(inner);
    f.render_widget(Paragraph::new(lines), top);
    for (row, name) in chain.iter().enumerate() {
        let row = row as u16;
        if row >= gauges.height {
            break;
        }
        let Some(i) = desc.joints.iter().position(|j| j.name == *name) else {
            continue;
        };
        let q = state.q.get(i).copied().unwrap_or(f64::NAN);
        let (ratio, limits) = match desc.joints[i].limits {
            Some([lo, hi]) if hi > lo => (
                ((q - lo) / (hi - lo)).clamp(0.0, 1.0),
                format!("[{lo:+.2},{hi:+.2}]"),
            ),
            _ => {
                let wrapped = (q + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
                (wrapped / std::f64::consts::TAU, "continuous".to_owned())
            }
        };
        let near_limit = !(0.02..=0.98).contains(&ratio) && limits != "continuous";
        let color = if near_limit {
            Color::Yellow
        } else {
            Color::Cyan
        };
        let rect = Rect::new(gauges.x, gauges.y + row, gauges.width, 1);
        let gauge = LineGauge::default()
            .ratio(ratio)
            .label(format!("{:<22.22} {q:+7.3} {limits:<13}", name))
            .filled_style(Style::new().fg(color))
            .unfilled_style(Style::new().fg(Color::DarkGray))
            .filled_symbol(symbols::line::THICK.horizontal)
            .unfilled_symbol(symbols::line::NORMAL.horizontal);
        f.render_widget(gauge, rect);
    }
    let mut more: Vec<Line> = Vec::new();
    let others = desc.joints.len().saturating_sub(chain.len());
    more.push(Line::from(format!(
        "{} joints ({} not shown); {} links",
        desc.joints.len(),
        others,
        desc.links.len()
    )));
    if !state.objects.is_empty() {
        let objs: Vec<String> = state
            .objects
            .iter()
            .map(|o| format!("{} {:.2}", o.name, o.q))
            .collect();
        more.push(Line::from(format!("objects: {}", objs.join("  "))));
    }
    for r in &view.sensors {
        more.push(Line::from(sensor_line(r)));
    }
    // Cameras have no one-line value: name them, and what is being streamed.
    let cameras: Vec<&str> = desc
        .sensors
        .iter()
        .filter(|s| s.kind == SensorKind::RgbCamera)
        .map(|s| s.name.as_str())
        .collect();
    if !cameras.is_empty() {
        more.push(Line::from(format!("cameras: {}", cameras.join(", "))));
    }
    if !view.streams.sensors.is_empty() {
        more.push(Line::from(format!(
            "streaming @{} Hz: {}",
            view.streams.rate_hz,
            view.streams.sensors.join(", ")
        )));
    }
    f.render_widget(Paragraph::new(more).wrap(Wrap { trim: true }), rest);
}

/// One sensor's latest values in the units of its kind.
fn sensor_line(r: &SensorReading) -> String {
    let v = |i: usize| r.values.get(i).copied().unwrap_or(f64::NAN);
    match r.kind {
        SensorKind::ForceTorque => format!(
            "{} F [{:+.1} {:+.1} {:+.1}] N  T [{:+.2} {:+.2} {:+.2}] N m",
            r.name,
            v(0),
            v(1),
            v(2),
            v(3),
            v(4),
            v(5)
        ),
        SensorKind::Gripper => format!(
            "{} gripper {:.3} m  {:+.3} m/s  {:.1} N",
            r.name,
            v(0),
            v(1),
            v(2)
        ),
        SensorKind::Accelerometer => format!(
            "{} acc [{:+.2} {:+.2} {:+.2}] m/s^2",
            r.name,
            v(0),
            v(1),
            v(2)
        ),
        SensorKind::Tactile => format!(
            "{} tactile {:.2} N total, max {:.2} N, {} in contact",
            r.name,
            v(0),
            v(1),
            v(2)
        ),
        _ => format!("{} {:?}", r.name, r.values),
    }
}

fn status_style(status: SessionStatus) -> Style {
    match status {
        SessionStatus::Running => Style::new().fg(Color::Green),
        SessionStatus::Paused | SessionStatus::Starting => Style::new().fg(Color::Yellow),
        SessionStatus::Failed => Style::new().fg(Color::Red),
        SessionStatus::Completed => Style::new().fg(Color::Blue),
        SessionStatus::Stopped => Style::new().fg(Color::DarkGray),
    }
}

fn draw_sessions(f: &mut UiFrame<'_>, area: Rect, app: &App, snap: &EngineSnapshot) {
    let rows: Vec<Row> = snap
        .sessions
        .iter()
        .map(|s| {
            let i = &s.info;
            let mark = if app.selected.as_ref() == Some(&i.id) {
                ">"
            } else {
                " "
            };
            let status = if i.estopped && !i.status.is_final() {
                format!("{} E-STOP", i.status)
            } else {
                i.status.to_string()
            };
            let bar_len = 5usize;
            let filled = ((i.progress.clamp(0.0, 1.0) * bar_len as f64).round()) as usize;
            let bar = format!("{}{}", "█".repeat(filled), "░".repeat(bar_len - filled));
            Row::new(vec![
                Cell::from(format!("{mark}{}", i.id)),
                Cell::from(i.spec.kind.clone()),
                Cell::from(i.spec.robot.clone()),
                Cell::from(status).style(status_style(i.status)),
                Cell::from(format!("{bar}{:>4.0}%", i.progress * 100.0)),
                Cell::from(i.message.clone().unwrap_or_default()),
            ])
        })
        .collect();
    let table = Table::new(
        rows,
        [
            Constraint::Length(4),
            Constraint::Length(6),
            Constraint::Length(5),
            Constraint::Length(14),
            Constraint::Length(10),
            Constraint::Fill(1),
        ],
    )
    .header(
        Row::new(vec!["id", "kind", "robot", "status", "progress", "note"])
            .style(Style::new().bold()),
    )
    .block(Block::bordered().title(" Sessions (Shift-Tab selects) "));
    f.render_widget(table, area);
}

fn draw_models(f: &mut UiFrame<'_>, area: Rect, app: &App, selected: Option<&SessionView>) {
    let mut lines: Vec<Line> = Vec::new();
    if let Some(view) = selected
        && let Some(result) = &view.info.result
    {
        lines.push(Line::from("result:".bold()));
        lines.extend(summarize(result, 0));
    }
    match &app.models {
        Some((id, models)) if selected.is_some_and(|v| &v.info.id == id) => {
            lines.push(Line::from(format!("models of {id}:").bold()));
            lines.extend(summarize(models, 0));
        }
        _ => lines.push(Line::from(
            "models: m fetches the selected session's models".dark_gray(),
        )),
    }
    f.render_widget(
        Paragraph::new(lines)
            .wrap(Wrap { trim: false })
            .block(Block::bordered().title(" Models & results ")),
        area,
    );
}

/// A compact, indented view of a JSON value for a small pane.
fn summarize(v: &serde_json::Value, depth: usize) -> Vec<Line<'static>> {
    use serde_json::Value;
    let pad = "  ".repeat(depth);
    let scalar = |v: &Value| match v {
        Value::Number(n) => n.as_f64().map_or(n.to_string(), |x| {
            if x.fract() == 0.0 {
                format!("{x:.0}")
            } else {
                format!("{x:.4}")
            }
        }),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut out = Vec::new();
    match v {
        Value::Object(map) => {
            for (k, v) in map {
                match v {
                    Value::Object(_) | Value::Array(_) if depth < 3 => {
                        out.push(Line::from(format!("{pad}{k}:")));
                        out.extend(summarize(v, depth + 1));
                    }
                    _ => out.push(Line::from(format!("{pad}{k}: {}", scalar(v)))),
                }
            }
        }
        Value::Array(items) => {
            for item in items {
                match item {
                    Value::Object(map) => {
                        let parts: Vec<String> = map
                            .iter()
                            .map(|(k, v)| format!("{k}={}", scalar(v)))
                            .collect();
                        out.push(Line::from(format!("{pad}- {}", parts.join(" "))));
                    }
                    other => out.push(Line::from(format!("{pad}- {}", scalar(other)))),
                }
            }
        }
        other => out.push(Line::from(format!("{pad}{}", scalar(other)))),
    }
    out
}

fn draw_log(f: &mut UiFrame<'_>, area: Rect, app: &App) {
    let height = area.height.saturating_sub(2) as usize;
    let lines: Vec<Line> = app
        .log
        .iter()
        .skip(app.log.len().saturating_sub(height))
        .map(|l| Line::from(l.clone()))
        .collect();
    f.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" Log ")),
        area,
    );
}

fn draw_bottom(f: &mut UiFrame<'_>, area: Rect, app: &App) {
    let line = match &app.mode {
        Mode::Prompt(text) => Line::from(vec![
            Span::styled(":", Style::new().bold()),
            Span::raw(text.clone()),
            Span::styled("█", Style::new().add_modifier(Modifier::SLOW_BLINK)),
        ]),
        _ => Line::from(vec![
            Span::styled(
                " SPACE ",
                Style::new().bold().fg(Color::White).bg(Color::Red),
            ),
            Span::raw(
                " e-stop  x release  wasdrf/uoikjl jog  g/h grip  arrows base  : prompt  ? help  q quit",
            ),
            Span::raw(if app.pending > 0 {
                format!("  ({} pending)", app.pending)
            } else {
                String::new()
            }),
        ]),
    };
    f.render_widget(line, area);
}

fn centered(area: Rect, width: u16, height: u16) -> Rect {
    let w = width.min(area.width);
    let h = height.min(area.height);
    Rect::new(
        area.x + (area.width - w) / 2,
        area.y + (area.height - h) / 2,
        w,
        h,
    )
}

fn draw_help(f: &mut UiFrame<'_>, area: Rect) {
    let keys: Vec<Line> = BINDINGS
        .iter()
        .chain(CTRL_BINDINGS)
        .filter(|b| !b.label.is_empty())
        .map(|b| {
            Line::from(vec![
                Span::styled(format!("{:>12} ", b.label), Style::new().bold()),
                Span::raw(b.help),
            ])
        })
        .collect();
    let mut prompt: Vec<Line> = vec![Line::from("after : (Enter runs, Esc leaves)".bold())];
    for (cmd, what) in PROMPT_HELP {
        let mut spans = vec![Span::styled(format!(" {cmd}"), Style::new().bold())];
        if !what.is_empty() {
            spans.push(Span::styled(format!("  {what}"), Style::new().dark_gray()));
        }
        prompt.push(Line::from(spans));
    }
    prompt.push(Line::from(""));
    prompt.push(Line::from(
        "any key closes this help; SPACE still stops".dark_gray(),
    ));
    let height = keys.len().max(prompt.len()) as u16 + 2;
    let rect = centered(area, 118, height);
    f.render_widget(Clear, rect);
    let block = Block::bordered().title(" Keys ");
    let inner = block.inner(rect);
    f.render_widget(block, rect);
    let [left, right] =
        Layout::horizontal([Constraint::Length(66), Constraint::Fill(1)]).areas(inner);
    f.render_widget(Paragraph::new(keys), left);
    f.render_widget(Paragraph::new(prompt).wrap(Wrap { trim: false }), right);
}

fn draw_confirm(f: &mut UiFrame<'_>, area: Rect, snap: &EngineSnapshot) {
    let stopped: Vec<&str> = snap
        .sessions
        .iter()
        .filter(|s| s.info.estopped)
        .map(|s| s.info.id.as_str())
        .collect();
    let text = vec![
        Line::from("Release the emergency stop?".bold()),
        Line::from(format!(
            "stopped sessions: {}",
            if stopped.is_empty() {
                "none".to_owned()
            } else {
                stopped.join(", ")
            }
        )),
        Line::from(""),
        Line::from("Enter / y: release    any other key: cancel"),
    ];
    let rect = centered(area, 50, 6);
    f.render_widget(Clear, rect);
    f.render_widget(
        Paragraph::new(text).block(Block::bordered().title(" Confirm ").red()),
        rect,
    );
}
