//! The teleop pane: a live session has no result and models nothing; the pane says so and
//! names the keys that matter.

use mantis_engine::{Models, SessionView};
use ratatui::style::Stylize;
use ratatui::text::Line;

use super::table::cut;

pub fn lines(view: &SessionView, models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    let mut out = vec![
        Line::from(cut(&format!("{} teleop: live robot", view.info.id), width).bold()),
        Line::from(cut("no result: runs until stopped", width)),
    ];
    out.push(Line::from(
        match models {
            Some(_) => cut("models: none", width),
            None => cut("m fetches its models", width),
        }
        .dark_gray(),
    ));
    out
}
