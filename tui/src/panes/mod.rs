//! The results pane, drawn by the selected session's kind: each kind shows its report as
//! the same tables `mantis run --format text` prints (cut to the pane's width), and what it
//! models. A new kind adds its file here and its line in [`draw`].

mod calibration;
mod door;
mod reach;
mod record;
mod replay;
mod table;
mod teach;
mod teleop;

use mantis_engine::{Models, SessionKind, SessionView};
use ratatui::Frame as UiFrame;
use ratatui::layout::Rect;
use ratatui::style::Stylize;
use ratatui::text::Line;
use ratatui::widgets::{Block, Paragraph};

use crate::app::App;

/// The pane of the selected session: its kind's result and models.
pub fn draw(f: &mut UiFrame<'_>, area: Rect, app: &App, selected: Option<&SessionView>) {
    let block = Block::bordered().title(" Results & models ");
    let inner = block.inner(area);
    f.render_widget(block, area);
    let width = usize::from(inner.width);
    let lines = match selected {
        None => vec![Line::from("no session selected".dark_gray())],
        Some(view) => {
            // Models fetched for another session are not this one's.
            let models = app.models.as_ref().filter(|m| m.session == view.info.id);
            lines(view, models, width)
        }
    };
    f.render_widget(Paragraph::new(lines), inner);
}

/// The lines of `view`'s kind, at most `width` characters each.
pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    match view.info.spec.kind {
        SessionKind::Teleop => teleop::lines(view, models, width),
        SessionKind::Reach => reach::lines(view, models, width),
        SessionKind::Door => door::lines(view, models, width),
        SessionKind::Calibration => calibration::lines(view, models, width),
        SessionKind::Teach => teach::lines(view, models, width),
        SessionKind::Record => record::lines(view, models, width),
        SessionKind::Replay => replay::lines(view, models, width),
    }
}
