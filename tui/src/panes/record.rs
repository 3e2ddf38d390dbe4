//! The recording pane: the episode being recorded (or the next), its frames and length,
//! the demonstrations stored so far, what the last control did, and the controls
//! themselves, as robot-learning recorders show them.

use mantis_engine::{Models, ObjectModel, SessionView};
use ratatui::style::Stylize;
use ratatui::text::Line;

use super::table::cut;

/// The episode controls, named as the keys are.
pub const CONTROLS: &str =
    "Enter start · Right end+store · Left re-record · Backspace discard · Esc stop";

pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    let mut out = Vec::new();
    let status = models.and_then(|m| {
        m.objects.iter().find_map(|o| match o {
            ObjectModel::Episodes(e) => Some(e),
            _ => None,
        })
    });
    out.push(Line::from(
        cut(
            &format!("recording demonstrations: {}", view.info.status),
            width,
        )
        .bold(),
    ));
    match status {
        Some(s) => {
            let head = if s.recording {
                format!(
                    "● episode {} of {}: {} frames, {:.1} s",
                    s.episode, s.task, s.frames, s.duration_s
                )
            } else {
                format!("episode {} of {}: not recording", s.episode, s.task)
            };
            out.push(Line::from(if s.recording {
                cut(&head, width).red().bold()
            } else {
                cut(&head, width).into()
            }));
            out.push(Line::from(cut(
                &format!(
                    "stored {} ({}), discarded {}",
                    s.saved.len(),
                    s.saved
                        .iter()
                        .map(|i| format!("#{i}"))
                        .collect::<Vec<_>>()
                        .join(" "),
                    s.discarded
                ),
                width,
            )));
            out.push(Line::from(
                cut(&format!("last: {}", s.last), width).dark_gray(),
            ));
        }
        None => out.push(Line::from("arranging the workshop…".dark_gray())),
    }
    out.push(Line::from(cut(CONTROLS, width).cyan()));
    out.push(Line::from(
        cut(
            "jog the arm with the teleop keys (w/s a/d r/f, g/h gripper)",
            width,
        )
        .dark_gray(),
    ));
    out
}
