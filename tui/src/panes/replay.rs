//! A replay session: while it runs, how far through the demonstration it is and the last
//! log lines; once done, its report (how closely the arm followed, whether the task got
//! done), red when it did not.

use mantis_engine::{Models, SessionReport, SessionView};
use ratatui::style::Stylize;
use ratatui::text::Line;

use super::table::{self, cut};

const LOG_LINES: usize = 4;

pub fn lines(view: &SessionView, _models: Option<&Models>, width: usize) -> Vec<Line<'static>> {
    if let Some(SessionReport::Replay(report)) = &view.info.result {
        return table::report(&report.headline(), &report.tables(), width, |_, _| {
            report.outcome.success
        });
    }
    let mut out = vec![Line::from(
        cut(
            &format!(
                "replay {} {:.0} %: {}",
                view.info.status,
                view.info.progress * 100.0,
                view.info.message.clone().unwrap_or_default()
            ),
            width,
        )
        .bold(),
    )];
    for l in view.log.iter().rev().take(LOG_LINES).rev() {
        out.push(Line::from(cut(l, width).dark_gray()));
    }
    out
}
